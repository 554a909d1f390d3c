// A Monte-Carlo run as a fixed sequence of blocks of trials.  DESIGN 5.
//
// A block's statistics come from its own trials alone, folded in trial order;
// the totals are the blocks' statistics merged in block order.  The block
// boundaries are a function of the config, never of the number of threads or
// processes, so the totals are bit-identical however the blocks were spread,
// and a run can stop after any merged block and resume from there.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <utility>
#include <vector>

namespace biasreg::app {

class Cluster;
class Checkpoint;

class BlockedRun {
 public:
  virtual ~BlockedRun() = default;
  virtual std::size_t blocks() const = 0;
  virtual long trials_in(std::size_t block) const = 0;
  /// Runs the block's trials (over this process's threads) and writes their
  /// statistics, flat.  With the stop flag raised the result is incomplete.
  virtual void compute(std::size_t block, std::vector<double>& statistics) = 0;
  /// Adds a block's statistics to the totals; blocks come in order.
  virtual void merge(std::size_t block, std::span<const double> statistics) = 0;
  /// The totals of the blocks merged so far, flat, and back (checkpoints).
  virtual void save(std::vector<double>& totals) const = 0;
  virtual void restore(std::span<const double> totals) = 0;
  /// This process will compute no more of this run's blocks: it may free
  /// what it holds for computing them.
  virtual void idle() {}
};

/// Where the blocks of a run of S scenarios x M trials lie: block b is trials
/// [j B, (j + 1) B) of scenario b / J, with B trials per block and J =
/// ceil(M / B) blocks per scenario (the last one of a scenario may be short).
class BlockPlan {
 public:
  BlockPlan(std::size_t scenarios, long trials, long trials_per_block)
      : scenarios_(scenarios),
        trials_(trials),
        per_block_(trials_per_block),
        per_scenario_(
            static_cast<std::size_t>((trials + trials_per_block - 1) / trials_per_block)) {}
  std::size_t blocks() const { return per_scenario_ * scenarios_; }
  long trials_per_block() const { return per_block_; }
  std::size_t scenario(std::size_t block) const { return block / per_scenario_; }
  long first_trial(std::size_t block) const {
    return static_cast<long>(block % per_scenario_) * per_block_;
  }
  long trials_in(std::size_t block) const {
    return std::min(per_block_, trials_ - first_trial(block));
  }

 private:
  std::size_t scenarios_;
  long trials_;
  long per_block_;
  std::size_t per_scenario_;
};

/// Runs one after the other as one run: a config and each of its sweep values.
class RunSequence final : public BlockedRun {
 public:
  explicit RunSequence(std::vector<BlockedRun*> runs);
  std::size_t blocks() const override { return offsets_.back(); }
  long trials_in(std::size_t block) const override;
  void compute(std::size_t block, std::vector<double>& statistics) override;
  void merge(std::size_t block, std::span<const double> statistics) override;
  void save(std::vector<double>& totals) const override;
  void restore(std::span<const double> totals) override;
  void idle() override;

 private:
  std::size_t part(std::size_t block) const;
  std::size_t computing_ = 0;  // the run whose blocks were computed last
  std::vector<BlockedRun*> runs_;
  std::vector<std::size_t> offsets_;  // first block of each run, then the total
};

struct ExecuteOptions {
  /// Called on the first process after each merged block with (trials merged,
  /// trials in all); may throw to stop.
  std::function<void(long, long)> on_progress;
  /// Non-zero asks the run to stop (checked between blocks and inside trials).
  const std::atomic<int>* stop = nullptr;
  /// The processes sharing the run; null for this process alone.
  Cluster* cluster = nullptr;
  /// Saved by the first process every few seconds and at the end; null for none.
  Checkpoint* checkpoint = nullptr;
  /// What every process of a job must agree on (e.g. the config's bytes, the
  /// trials, the seed, the build), each a number exact in a double: a worker
  /// whose values differ from the first process's refuses, naming the first
  /// that differs.  The block plan is compared besides.
  std::vector<std::pair<std::string, double>> identity;
};

enum class Outcome {
  complete,        ///< every block merged (on the first process: the totals are whole)
  stopped,         ///< this process's stop flag, or (first process) a worker stopped
  ended_by_first,  ///< a worker the first process ended: it refused to start, or
                   ///< stopped; the first process reports why
  failed,          ///< a worker's error (printed by it)
};

/// Runs every block not yet merged (after a checkpoint's) and merges them in
/// order on the first process, which alone then holds the totals.  Blocks are
/// dealt round-robin over the processes; the others send each block's
/// statistics to the first and keep nothing.  A stop saves the checkpoint of
/// what is merged.  Throws what on_progress or a checkpoint throws, and (first
/// process) when a worker failed, after telling the other processes to stop.
Outcome execute(BlockedRun& run, const ExecuteOptions& options);

/// What the first process calls instead of execute() when it will not run:
/// the others' execute() then returns Outcome::ended_by_first at once.
void refuse_start(Cluster& cluster);

/// What a worker calls instead of execute() when it fails before the start
/// (its own input refused, or another error): it takes the first process's
/// start and, when that process did start, prints `message` naming itself
/// and tells it, which then ends the job, as bad input or as a failure (it
/// would wait for this worker's blocks for ever).  False when the first
/// process refused too (and says why).
bool refuse_as_worker(Cluster& cluster, const std::string& message, bool bad_input);

/// The first exception any thread of an OpenMP region threw, to throw again
/// after the region (an exception must not leave one: std::terminate).
class RegionErrors {
 public:
  /// Runs `body`, keeping its exception if it is the first by `order` (a
  /// trial's number: the same error whatever the threads' timing).
  template <class Body>
  void run(Body&& body, long order = 0) noexcept {
    try {
      body();
    } catch (...) {
      const std::lock_guard<std::mutex> lock(mutex_);
      if (!first_ || order < first_order_) {
        first_ = std::current_exception();
        first_order_ = order;
      }
    }
  }
  void rethrow() const {
    if (first_) std::rethrow_exception(first_);
  }

 private:
  std::mutex mutex_;
  std::exception_ptr first_;
  long first_order_ = 0;
};

/// Trials per block: `configured` when non-zero, else about 256 KiB of one
/// trial's records (`record_bytes`) within [minimum, maximum]; at most the run.
long trials_per_block(long configured, std::size_t record_bytes, long trials, long minimum,
                      long maximum);

}  // namespace biasreg::app
