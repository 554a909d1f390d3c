// The general form of the run configuration (DESIGN 8): several radars
// anywhere with up to four biases each, references at their own rates, several
// targets per scenario.  Told apart from the paper form by `[[radar]]` (an
// array of tables), `[[reference]]` or `run.duration_s`.  Every key is checked
// as in the paper form (file, line, key path); a configuration that asks for a
// bias the data cannot determine (DESIGN G5) is refused before any trial.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "app/config/estimator_spec.hpp"
#include "model/registration_setup.hpp"

namespace toml {
inline namespace v3 {
class table;
}
}  // namespace toml

namespace biasreg::app {

struct GeneralScenario {
  std::string name;
  std::vector<model::TargetSetup> targets;  ///< its [[scenario.target]]s, then its traffic
  long line = 0;
  /// docs/DESIGN.md T7, by target: the [[scenario.traffic]] that drew it (-1
  /// for a listed target) and whether it carries ADS-B; by traffic, the
  /// reference its ADS-B aircraft report to (empty: none).
  std::vector<int> drawn_by;
  std::vector<char> adsb;
  std::vector<std::string> adsb_reference;
  /// The report schedule the load checked (sim::report_schedule of its
  /// truth), kept when the load was asked to keep it (`simulate` draws its
  /// trial on it); null otherwise.
  std::shared_ptr<const std::vector<model::Report>> schedule;
};

struct GeneralEstimatorSpec {
  EstimatorSpec estimator;  ///< its name is the label in the outputs
  /// True for an estimator of the paper model only, run on the paired reports
  /// where DESIGN 8's last point allows it (one radar with offsets only, a
  /// reference fix on its stamps); false for a general-model estimator.
  bool paired = false;
  /// DESIGN A6: `earth = "flat"`, the estimator run on the naive flat view
  /// of the earth's data (estimators/flat_earth.hpp).
  bool flat_earth = false;
  long line = 0;
  const std::string& name() const { return estimator.name; }
};

/// The paper's case inside a general setup: each radar report paired with the
/// reference fix of the same target and stamp, in stamp order.
struct PaperPairs {
  std::vector<std::pair<std::size_t, std::size_t>> pairs;  ///< (radar, reference) report indices
  double sigma_reference_m = 0.0;                          ///< the paired fixes' sigma
};

/// The pairs of a scenario's schedule for a paper-model estimator, or an
/// error text saying why the paper model does not apply (DESIGN 8, last point).
std::string paper_pairs(const model::RegistrationSetup& truth,
                        std::span<const model::Report> schedule,
                        PaperPairs& out);

struct GeneralConfig {
  std::string path;
  long trials = 200;
  double duration_s = 0.0;       ///< reports stamped 0 <= t <= duration
  double report_period_s = 0.0;  ///< estimates at every multiple of it up to duration
  /// The paper form's steps: a first evaluation at t = 0 too (step 1), so
  /// duration / period + 1 evaluations.
  bool evaluate_at_start = false;
  /// The paper form's step view (DESIGN M1-M4, C1; app/run/step_moments.hpp)
  /// beside the estimators: set only for the paper's case.
  bool step_moments = false;
  std::uint64_t seed = 2016;
  long block_trials = 0;  ///< trials per block (DESIGN 5); 0: about 256 KiB of records
  model::WorldSetup world;  ///< [world] (DESIGN A1): the plane unless frame = "wgs84"
  std::vector<model::RadarSetup> radars;                    ///< biases: the truth
  std::vector<model::ReferenceSetup> references;            ///< targets resolved per scenario
  std::vector<std::vector<std::string>> reference_targets;  ///< empty: every target
  std::vector<long> estimate_lines;   ///< line of each radar's `estimate` (or table)
  std::vector<long> reference_lines;  ///< line of each reference's `targets` (or table)
  std::vector<GeneralScenario> scenarios;
  std::vector<GeneralEstimatorSpec> estimators;
  /// [sweep]: the dotted path of a numeric key (e.g. radar[0].time_bias_s,
  /// scenario[0].target[1].speed_mps), its values, and the whole config at
  /// each value (every one loaded and checked like this one).
  std::string sweep_parameter;
  std::vector<double> sweep_values;
  std::vector<GeneralConfig> sweep_configs;

  /// Number of evaluation times, duration / report period.
  int evaluations() const;
  /// Evaluation time k = 1..evaluations(): k periods (k - 1 with
  /// evaluate_at_start), the last one the duration.
  double evaluation_time(int k) const;
  /// Radars, references and the scenario's targets, at the true values.
  model::RegistrationSetup truth(std::size_t scenario) const;
};

/// `biasreg estimate --config SENSORS.toml`: [[radar]] (name, site_m, sigmas,
/// estimate, the known values of the other biases, optionally scan_period_s),
/// [[reference]] (name, sigma_m), [[target]] (name, motion).  The reports
/// carry their stamps; a radar without scan_period_s gets 0 here, for the
/// caller to take from its reports.  `lines` receives each radar's line.
model::RegistrationSetup load_sensors_config(const std::string& path, std::vector<long>& lines);
/// The same of a parsed document (`source` names it in messages).
model::RegistrationSetup load_sensors_config(const std::string& source, const toml::table& root,
                                             std::vector<long>& lines);

/// True when a document is in the general form (told, not validated).
bool is_general_form(const toml::table& root);

/// The general form's document, its sweep expanded.  `keep_schedules`: each
/// base scenario keeps the schedule its check made (GeneralScenario::schedule).
GeneralConfig load_general_config(const std::string& source, const toml::table& root,
                                  bool keep_schedules = false);

/// The one sweep mechanism of both forms (DESIGN 4, 8): `[sweep]`'s parameter
/// and values (at most 1000), and at each value the config that `load` reads
/// from the document with that value set by `edit` (which returns an error
/// text, empty on success; `integer`: the value was written as an integer).
/// A value that makes the config wrong is refused at `sweep.values`.
using SweepEdit = std::function<std::string(toml::table& document, const std::string& parameter,
                                            double value, bool integer)>;
void read_sweep(const std::string& path, const toml::table& root, const SweepEdit& edit,
                const std::function<GeneralConfig(const toml::table&)>& load,
                GeneralConfig& config);

/// A run config of either form, its sweep expanded: the paper form read as
/// shorthand for its general form (run_config.hpp, general_form).  The file,
/// or a parsed document (`source` names it in messages: the Python module's
/// dicts and texts).
/// `keep_schedules` as load_general_config's (the paper form keeps none).
GeneralConfig load_run_config(const std::string& path, bool keep_schedules = false);
GeneralConfig load_run_config(const std::string& source, const toml::table& root,
                              bool keep_schedules = false);

}  // namespace biasreg::app
