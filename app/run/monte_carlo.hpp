// The Monte-Carlo runner: every scenario x estimator of a config over M trials,
// each estimator used recursively over steps 1..N.  DESIGN 4, 5.
//
// Trials run in fixed blocks (blocked_run.hpp): OpenMP spreads a block's trials
// over threads, each trial drawing from its own stream (seed, scenario, trial)
// and writing its per-step record into its own slot; the block is then folded
// into statistics in trial order (two passes: means, then co-moments), and the
// blocks merged in block order.
// So every statistic is identical, bit for bit, for any thread or process
// count, and memory depends on the block size, not on the number of trials.
#pragma once

#include <Eigen/Core>
#include <atomic>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "app/config/run_config.hpp"
#include "app/run/blocked_run.hpp"
#include "app/run/running_stats.hpp"
#include "sim/trial_generator.hpp"

namespace biasreg::app {

struct EstimatorStepStats {
  RunningMoments<2> error;  ///< beta_hat - beta (bearing wrapped)
  RunningMoments<1> nees;   ///< DESIGN R2, over trials with a usable covariance
  long converged = 0;
  double iterations = 0.0;  ///< summed over trials
};

struct MomentStepStats {
  RunningMoments<2> error;            ///< e = p_m - p over trials
  RunningMoments<2> cond_mean;        ///< M3 at the measurements, true beta
  RunningMoments<3> cond_covariance;  ///< M4 (xx, xy, yy)
};

struct EstimatorResult {
  std::string name;
  std::vector<EstimatorStepStats> steps;
  double seconds = 0.0;  ///< time inside this estimator, summed over threads
};

struct ScenarioResult {
  std::string name;
  long trials = 0;
  long block_trials = 0;  ///< trials per block (DESIGN 5)
  std::vector<sim::TruthSample> truth;
  std::vector<Eigen::Vector2d> crlb_variance;  ///< C1 per step
  /// G4 per step (the motion model known; inf where the data do not yet
  /// determine the biases and the target's motion).
  std::vector<Eigen::Vector2d> bound_variance;
  std::vector<Eigen::Vector2d> model_mean;        ///< M1 per step
  std::vector<Eigen::Matrix2d> model_covariance;  ///< M2 per step
  std::vector<MomentStepStats> moments;
  std::vector<EstimatorResult> estimators;
  double seconds = 0.0;  ///< wall time of the scenario
};

struct RunOptions {
  int threads = 0;  ///< 0: OpenMP's default
  /// Called after each block with (trials done, trials in all); may throw to stop.
  std::function<void(long, long)> on_progress;
  /// Non-zero asks the run to stop: trials check it between steps, so even a
  /// long trial ends within a step; the results are then incomplete.
  const std::atomic<int>* stop = nullptr;
};

/// One step of one trial: the systematic error and its conditional model
/// (DESIGN M3-M4 at the true beta).
struct MomentRecord {
  Eigen::Vector2d error;            ///< p_m - p
  Eigen::Vector2d cond_mean;        ///< M3
  Eigen::Vector3d cond_covariance;  ///< M4 as (xx, xy, yy)
};

/// One estimator at one step of one trial.
struct EstimateRecord {
  Eigen::Vector2d error;  ///< estimate - truth, the bearing wrapped
  double nees;            ///< DESIGN R2; NaN without a usable covariance
  bool converged;
  int iterations;
};

/// One trial's records: views into a TrialRecords block.
struct TrialRecord {
  std::span<MomentRecord> moments;      ///< per step
  std::span<EstimateRecord> estimates;  ///< estimator-major
  std::span<double> seconds;            ///< per estimator: time inside it
  EstimateRecord& estimate(int estimator, int step) const {
    return estimates[static_cast<std::size_t>(estimator) * moments.size() +
                     static_cast<std::size_t>(step)];
  }
};

/// The records of a block of trials, allocated once.
class TrialRecords {
 public:
  TrialRecords(int steps, int estimators, long trials);
  TrialRecord trial(long i);
  /// Trial i's record of step k, and of estimator j at step k.
  const MomentRecord& moment(long i, int k) const {
    return moments_[static_cast<std::size_t>(i) * steps_ + static_cast<std::size_t>(k)];
  }
  const EstimateRecord& estimate(long i, int j, int k) const {
    return estimates_[(static_cast<std::size_t>(i) * estimators_ + static_cast<std::size_t>(j)) *
                          steps_ +
                      static_cast<std::size_t>(k)];
  }
  static std::size_t bytes_per_trial(int steps, int estimators);

 private:
  std::size_t steps_, estimators_;
  std::vector<MomentRecord> moments_;
  std::vector<EstimateRecord> estimates_;
  std::vector<double> seconds_;
};

/// One thread's machinery for trials (sample buffers, one recursive estimator
/// per config entry), allocated once.  run() fills one trial's record and
/// allocates nothing.
class TrialRunner {
 public:
  explicit TrialRunner(const RunConfig& config);
  ~TrialRunner();
  TrialRunner(TrialRunner&&) noexcept;
  void run(std::size_t scenario_index, std::span<const sim::TruthSample> truth, long trial,
           const TrialRecord& record);
  /// A flag checked between steps: non-zero ends run() early (RunOptions::stop).
  void set_stop(const std::atomic<int>* stop);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The paper runner's blocks: block b is trials [j B, (j + 1) B) of scenario
/// b / J (B trials per block, J blocks per scenario).
class PaperRun final : public BlockedRun {
 public:
  /// threads 0: OpenMP's default.
  PaperRun(const RunConfig& config, int threads, const std::atomic<int>* stop);
  ~PaperRun() override;
  PaperRun(const PaperRun&) = delete;
  PaperRun& operator=(const PaperRun&) = delete;
  std::size_t blocks() const override { return plan_.blocks(); }
  long trials_in(std::size_t block) const override { return plan_.trials_in(block); }
  void compute(std::size_t block, std::vector<double>& statistics) override;
  void merge(std::size_t block, std::span<const double> statistics) override;
  void save(std::vector<double>& totals) const override;
  void restore(std::span<const double> totals) override;
  void idle() override;
  /// Every scenario's bounds and, once every block is merged, its statistics.
  std::vector<ScenarioResult>& results() { return results_; }

 private:
  RunConfig config_;
  int threads_;
  const std::atomic<int>* stop_;
  BlockPlan plan_;
  std::vector<ScenarioResult> results_;
  ScenarioResult block_result_;  // one block's statistics
  std::unique_ptr<TrialRecords> records_;
  std::vector<std::unique_ptr<TrialRunner>> runners_;  // per thread
};

/// The whole run in this process.
std::vector<ScenarioResult> run_monte_carlo(const RunConfig& config, const RunOptions& options);

/// Each scenario before any trial: its truth, the bounds C1 and G4 and the
/// model moments M1-M2 per step (statistics empty).
std::vector<ScenarioResult> scenario_bounds(const RunConfig& config);

/// Bytes the run will hold at its peak (per-step statistics of every scenario,
/// one block of trial records, one scenario's output text): an upper estimate
/// for refusing what the machine cannot hold.
double estimated_memory_bytes(const RunConfig& config, int threads);

}  // namespace biasreg::app
