// The one Monte-Carlo runner (DESIGN 8, 4, 5): every scenario x estimator of a
// general config over M trials, each estimator evaluated at every multiple of
// the report period on the reports stamped up to then, warm-started from its
// previous evaluation.  A paper-form config runs as its general form
// (general_form), with the step view of its moments beside the estimators.
// Trials run in fixed blocks, each trial from its own stream, folded in trial
// order and the blocks merged in block order: every statistic is
// bit-identical for any thread or process count.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "app/config/general_config.hpp"
#include "app/run/blocked_run.hpp"
#include "app/run/running_stats.hpp"
#include "app/run/step_moments.hpp"
#include "estimators/observation.hpp"

namespace biasreg::app {

struct GeneralEvaluationStats {
  std::vector<RunningMoments<1>> error;  ///< per estimated bias: estimate - truth
  RunningMoments<1> nees;                ///< DESIGN R2 over all estimated biases
  /// The same over the trials whose status is converged (DESIGN G8).
  std::vector<RunningMoments<1>> error_converged;
  RunningMoments<1> nees_converged;
  long converged = 0;
  double iterations = 0.0;
};

struct GeneralEstimatorResult {
  std::string name;
  std::vector<GeneralEvaluationStats> evaluations;
  double seconds = 0.0;  ///< time inside the estimator, summed over threads
};

/// DESIGN G9: a direction the data see only weakly (scaled eigenvalue below
/// kWeakEigenvalue at the last evaluation) and the parameters leading it.
struct WeakDirection {
  double eigenvalue = 0.0;
  std::vector<std::string> parameters;  ///< "radar 'a' bearing_bias", largest share first
};
inline constexpr double kWeakEigenvalue = 1e-4;

struct GeneralScenarioResult {
  std::string name;
  long trials = 0;
  long block_trials = 0;  ///< trials per block (DESIGN 5)
  model::RegistrationSetup truth;
  std::size_t reports = 0;                      ///< reports per trial
  std::vector<double> times_s;                  ///< evaluation times
  std::vector<Eigen::VectorXd> bound_variance;  ///< DESIGN G4 per evaluation
  std::vector<WeakDirection> weak;              ///< DESIGN G9
  std::vector<GeneralEstimatorResult> estimators;
  /// The paper form's step view (config.step_moments), evaluation k being step k.
  std::optional<StepMoments> steps;
  double seconds = 0.0;
};

/// Where a trial's estimate was made: scenario, trial, estimator (index into
/// config.estimators) and evaluation (0-based, evaluation time k + 1).
struct TrialPoint {
  std::size_t scenario = 0;
  long trial = 0;
  int estimator = 0;
  int evaluation = 0;
};

/// Sees every trial's estimates as they are made, for keeping them by trial
/// index (nothing is kept per trial without one).  Called from the trial
/// threads, once per point, in evaluation order within a trial; a point's
/// arguments live for the call only.
class TrialObserver {
 public:
  virtual ~TrialObserver() = default;
  /// `x` the estimated biases (P), `covariance` the estimator's P x P claim,
  /// `nees` DESIGN R2 (NaN without a usable covariance).
  virtual void estimated(const TrialPoint& at, const Eigen::Ref<const Eigen::VectorXd>& x,
                         const Eigen::Ref<const Eigen::MatrixXd>& covariance, est::Status status,
                         double nees) = 0;
};

struct RunOptions {
  int threads = 0;  ///< 0: OpenMP's default
  /// Given every trial's estimates when set (the run in this process only).
  TrialObserver* observer = nullptr;
  /// Called after each block with (trials done, trials in all); may throw to stop.
  std::function<void(long, long)> on_progress;
  /// Non-zero asks the run to stop: trials check it between evaluations (the
  /// paper's estimators between steps), so a long trial ends soon; the
  /// results are then incomplete.
  const std::atomic<int>* stop = nullptr;
};

/// The runner's blocks: block b is trials [j B, (j + 1) B) of scenario b / J
/// (B trials per block, J blocks per scenario).
class GeneralRun final : public BlockedRun {
 public:
  /// threads 0: OpenMP's default; `observer` (may be null) sees every trial's estimates.
  GeneralRun(const GeneralConfig& config, int threads, const std::atomic<int>* stop,
             TrialObserver* observer = nullptr);
  ~GeneralRun() override;
  GeneralRun(const GeneralRun&) = delete;
  GeneralRun& operator=(const GeneralRun&) = delete;
  std::size_t blocks() const override { return plan_.blocks(); }
  long trials_in(std::size_t block) const override { return plan_.trials_in(block); }
  void compute(std::size_t block, std::vector<double>& statistics) override;
  void merge(std::size_t block, std::span<const double> statistics) override;
  void save(std::vector<double>& totals) const override;
  void restore(std::span<const double> totals) override;
  void idle() override;
  /// The threads its trials run on.
  int threads() const { return threads_; }
  /// Every scenario's bounds and, once every block is merged, its statistics.
  std::vector<GeneralScenarioResult>& results() { return results_; }

 private:
  struct Scenario;
  struct Work;
  GeneralConfig config_;
  int threads_;
  const std::atomic<int>* stop_;
  TrialObserver* observer_;
  BlockPlan plan_;
  std::vector<GeneralScenarioResult> results_;
  std::vector<std::unique_ptr<Scenario>> scenarios_;
  std::unique_ptr<Work> work_;  // buffers for computing scenario work_for_'s blocks
  std::size_t work_for_ = 0;
  GeneralScenarioResult merged_block_;  // a block's statistics, as merged
  std::size_t merged_for_ = 0;
};

/// The G9 warning of a scenario's weak directions, one line, or empty.
std::string weak_direction_warning(const GeneralScenarioResult& scenario);

/// Each scenario before any trial: its truth, evaluation times, the bound
/// G4 per evaluation and its weak directions (statistics empty).
std::vector<GeneralScenarioResult> general_scenario_bounds(const GeneralConfig& config);

/// How many reports of `schedule` an estimator gets at each evaluation time:
/// those stamped up to it (with a 1 ns tolerance for the stamps' rounding).
std::vector<std::size_t> evaluation_prefixes(const GeneralConfig& config,
                                             std::span<const model::Report> schedule);

/// The whole run in this process.
std::vector<GeneralScenarioResult> run_general_monte_carlo(const GeneralConfig& config,
                                                           const RunOptions& options);

/// Bytes the run will hold at its peak (every scenario's statistics, one
/// block of trial records, one scenario's output text): an upper estimate for
/// refusing what the machine cannot hold.
double estimated_memory_bytes(const GeneralConfig& config);
/// Refuses (InputError at the field that sizes it: run.steps in the paper
/// form, run.duration_s in the general) a run whose largest part needs more
/// than half of this machine's memory.
void check_memory(const std::vector<GeneralConfig>& runs);

}  // namespace biasreg::app
