// `biasreg estimate`: the biases from all rows of a recorded CSV, as JSON.  DESIGN 6.
#pragma once

#include <functional>
#include <memory>
#include <ostream>
#include <span>
#include <string>
#include <vector>

#include "app/config/estimator_spec.hpp"
#include "app/run/residual_monitor.hpp"
#include "estimators/observation.hpp"
#include "model/registration_setup.hpp"

namespace toml {
inline namespace v3 {
class table;
}
}  // namespace toml

namespace biasreg::app {

struct EstimateRequest {
  std::string input_path;
  EstimatorSpec estimator;
  est::SensorNoise noise;
};

/// Reads, estimates and prints the JSON document.  Throws InputError on bad input.
void run_estimate(const EstimateRequest& request, std::ostream& out);
/// The same document as text (two-space indent, no final newline).
std::string estimate_document(const EstimateRequest& request);
/// The document of rows already read and checked (ObservationRows); the
/// request's input_path names them in messages.
std::string estimate_document(const EstimateRequest& request,
                              std::span<const est::Observation> rows);

/// The general model (DESIGN G3): `--config SENSORS.toml --input REPORTS.csv
/// --estimator trajectory-ml`.
struct GeneralEstimateRequest {
  std::string config_path;  ///< the sensors file, or the name of `sensors`
  /// The sensors' document when it is already parsed (the Python module):
  /// then config_path only names it.
  std::shared_ptr<const toml::table> sensors;
  std::string input_path;
  /// The reports when they are not read from input_path (the Python
  /// module's arrays): made for the loaded sensors and checked as
  /// read_reports checks them (ReportRows); input_path then only names them.
  std::function<std::vector<model::Report>(const model::RegistrationSetup&)> reports;
  EstimatorSpec estimator;  ///< one of the general model
  /// DESIGN A6 (`--earth flat`): the estimator on the flat view of earth data.
  bool flat_earth = false;
  /// `--residuals FILE.csv` (DESIGN D6): each radar's residuals after the
  /// registration by azimuth sector and range band; empty: none.
  std::string residuals_path;
  ResidualOptions residuals;
};
void run_general_estimate(const GeneralEstimateRequest& request, std::ostream& out);
/// The JSON document; with `residual_csv`, also the residual table's CSV.
std::string general_estimate_document(const GeneralEstimateRequest& request,
                                      std::string* residual_csv = nullptr);

}  // namespace biasreg::app
