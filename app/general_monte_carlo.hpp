// The Monte-Carlo runner of the general model (DESIGN 8, 4, 5): every scenario
// x estimator of a general config over M trials, each estimator evaluated at
// every multiple of the report period on the reports stamped up to then,
// warm-started from its previous evaluation.  As in the paper runner, trials
// run in blocks, each trial from its own stream, folded in trial order: every
// statistic is bit-identical for any thread count.
#pragma once

#include <string>
#include <vector>

#include "app/general_config.hpp"
#include "app/monte_carlo.hpp"
#include "app/running_stats.hpp"

namespace biasreg::app {

struct GeneralEvaluationStats {
  std::vector<RunningMoments<1>> error;  ///< per estimated bias: estimate - truth
  RunningMoments<1> nees;                ///< DESIGN R2 over all estimated biases
  long converged = 0;
  double iterations = 0.0;
};

struct GeneralEstimatorResult {
  std::string name;
  std::vector<GeneralEvaluationStats> evaluations;
  double seconds = 0.0;  ///< time inside the estimator, summed over threads
};

struct GeneralScenarioResult {
  std::string name;
  long trials = 0;
  model::RegistrationSetup truth;
  std::size_t reports = 0;                      ///< reports per trial
  std::vector<double> times_s;                  ///< evaluation times
  std::vector<Eigen::VectorXd> bound_variance;  ///< DESIGN G4 per evaluation
  std::vector<GeneralEstimatorResult> estimators;
  double seconds = 0.0;
};

std::vector<GeneralScenarioResult> run_general_monte_carlo(const GeneralConfig& config,
                                                           const RunOptions& options);

}  // namespace biasreg::app
