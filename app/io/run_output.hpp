// Writes the results of `biasreg run` in the formats of DESIGN 6 (and the sweep
// table of DESIGN 4).  Only the `seconds` and rate fields depend on the machine.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "app/config/general_config.hpp"
#include "app/io/provenance.hpp"
#include "app/run/general_monte_carlo.hpp"

namespace biasreg::app {

/// The final numbers of one scenario x estimator (summary.json, sweep.csv).
struct FinalMetrics {
  Eigen::Vector2d rmse, mean_error, crlb_sqrt, efficiency;
  double nees;
  double converged_fraction;
  double mean_iterations;
};
FinalMetrics final_metrics(const GeneralScenarioResult& scenario,
                           const GeneralEstimatorResult& estimator);

/// A paper-model estimator's numbers at one evaluation (its two biases:
/// range, bearing).
struct PaperStep {
  Eigen::Vector2d rmse, mean_error, sd;
  double nees;  ///< NaN when no trial had a usable covariance
};
PaperStep paper_step(const GeneralEvaluationStats& evaluation);

/// summary.json's document of a paper-form run (its results carry the step
/// view; throws when a statistic overflowed).
nlohmann::ordered_json run_summary(const GeneralConfig& config,
                                   const std::vector<GeneralScenarioResult>& results,
                                   double wall_seconds);
/// The general form's.
nlohmann::ordered_json general_run_summary(const GeneralConfig& config,
                                           const std::vector<GeneralScenarioResult>& results,
                                           double wall_seconds);

/// summary.json and `DIR/<scenario>/{rmse,moments,estimates,trajectory,errors,nees}.csv`.
/// Also, in both forms, DIR/config.toml (the config's text, as in summary.json's
/// "provenance") and DIR/report.html (app/io/html_report.hpp).
void write_run(const std::filesystem::path& dir, const GeneralConfig& config,
               const std::vector<GeneralScenarioResult>& results, double wall_seconds,
               const ProvenanceInputs& provenance);

/// The general form: summary.json and `DIR/<scenario>/{errors,nees,geometry}.csv`.
void write_general_run(const std::filesystem::path& dir, const GeneralConfig& config,
                       const std::vector<GeneralScenarioResult>& results, double wall_seconds,
                       const ProvenanceInputs& provenance);

/// One value of a sweep and its results (`seconds`: the scenarios' sum).
struct SweepPoint {
  double value;
  std::vector<GeneralScenarioResult> results;
  double seconds;
};
/// DIR/sweep.csv of a paper-form sweep.
void write_sweep(const std::filesystem::path& dir, const std::vector<SweepPoint>& points);
/// DIR/sweep.csv of a general-form sweep: a row per value, scenario, estimator
/// and estimated parameter at the final evaluation.
void write_general_sweep(const std::filesystem::path& dir, const std::vector<SweepPoint>& points);

}  // namespace biasreg::app
