// DIR/report.html: one page that says what a run found, readable without the
// design document and whole by itself (no network, no script; the figures are
// inline SVG).  What made the run (its provenance and config text), every
// scenario's table of efficiency and NEES per estimator and parameter with a
// mark against the NEES band, the RMSE and NEES over time, and the run's
// warnings.  docs/reference.md describes it.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "app/run/general_monte_carlo.hpp"

namespace biasreg::app {

/// The 95 % interval of a mean NEES over `trials` trials of `dof` biases, as
/// chi2_{trials dof} / trials quantiles (DESIGN R2); NaN bounds for no trial.
std::pair<double, double> nees_band(long trials, int dof);

/// The page of a run: `summary` is summary.json's document (with its
/// provenance), `results` the base run's scenarios.
std::string html_report(const nlohmann::ordered_json& summary,
                        const std::vector<GeneralScenarioResult>& results);

}  // namespace biasreg::app
