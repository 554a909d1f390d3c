// `biasreg estimate`: the biases from all rows of a recorded CSV, as JSON.  DESIGN 6.
#pragma once

#include <memory>
#include <ostream>
#include <string>

#include "app/config/estimator_spec.hpp"
#include "app/run/residual_monitor.hpp"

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

/// The general model (DESIGN G3): `--config SENSORS.toml --input REPORTS.csv
/// --estimator trajectory-ml`.
struct GeneralEstimateRequest {
  std::string config_path;  ///< the sensors file, or the name of `sensors`
  /// The sensors' document when it is already parsed (the Python module):
  /// then config_path only names it.
  std::shared_ptr<const toml::table> sensors;
  std::string input_path;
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
