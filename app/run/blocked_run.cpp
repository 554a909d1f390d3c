// DESIGN 5: fixed blocks, merged in block order, over threads and processes.
#include "app/run/blocked_run.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <stdexcept>
#include <thread>

#include "app/io/input_error.hpp"
#include "app/run/checkpoint.hpp"
#include "app/run/cluster.hpp"
#include "sim/vector_math.hpp"

namespace biasreg::app {
namespace {

// Messages between processes.  A worker sends each block's statistics (its
// index last), then one kEnd with its status; the first process may send kStop.
constexpr int kData = 1, kEnd = 2, kStop = 3;
constexpr double kEndComplete = 0.0, kEndStopped = 1.0, kEndFailed = 2.0;
constexpr double kEndBadInput = 3.0;  // the worker refused its own input before the start

}  // namespace

RunSequence::RunSequence(std::vector<BlockedRun*> runs) : runs_(std::move(runs)) {
  offsets_.push_back(0);
  for (const BlockedRun* run : runs_) offsets_.push_back(offsets_.back() + run->blocks());
}

std::size_t RunSequence::part(std::size_t block) const {
  return static_cast<std::size_t>(std::upper_bound(offsets_.begin(), offsets_.end(), block) -
                                  offsets_.begin()) -
         1;
}

long RunSequence::trials_in(std::size_t block) const {
  const std::size_t i = part(block);
  return runs_[i]->trials_in(block - offsets_[i]);
}

void RunSequence::compute(std::size_t block, std::vector<double>& statistics) {
  const std::size_t i = part(block);
  if (i != computing_) {
    runs_[computing_]->idle();
    computing_ = i;
  }
  runs_[i]->compute(block - offsets_[i], statistics);
}

void RunSequence::merge(std::size_t block, std::span<const double> statistics) {
  const std::size_t i = part(block);
  runs_[i]->merge(block - offsets_[i], statistics);
}

void RunSequence::save(std::vector<double>& totals) const {
  std::vector<double> part_totals;
  totals.clear();
  for (const BlockedRun* run : runs_) {
    run->save(part_totals);
    totals.push_back(static_cast<double>(part_totals.size()));
    totals.insert(totals.end(), part_totals.begin(), part_totals.end());
  }
}

void RunSequence::restore(std::span<const double> totals) {
  std::size_t at = 0;
  for (BlockedRun* run : runs_) {
    if (at >= totals.size()) throw std::runtime_error("statistics shorter than their layout");
    const auto n = static_cast<std::size_t>(totals[at++]);
    if (at + n > totals.size()) throw std::runtime_error("statistics shorter than their layout");
    run->restore(totals.subspan(at, n));
    at += n;
  }
  if (at != totals.size()) throw std::runtime_error("statistics longer than their layout");
}

void RunSequence::idle() {
  for (BlockedRun* run : runs_) run->idle();
}

long trials_per_block(long configured, std::size_t record_bytes, long trials, long minimum,
                      long maximum) {
  if (configured > 0) return std::min(configured, std::max(trials, 1L));
  const long by_size =
      static_cast<long>((std::size_t{1} << 18) / std::max<std::size_t>(record_bytes, 1));
  return std::min(std::clamp<long>(by_size, minimum, maximum), std::max(trials, 1L));
}

void refuse_start(Cluster& cluster) {
  std::vector<double> start{-1.0};
  cluster.broadcast(start);
}

bool refuse_as_worker(Cluster& cluster, const std::string& message, bool bad_input) {
  std::vector<double> start;
  cluster.broadcast(start);  // the first process's start
  if (start.empty() || start[0] < 0.0) return false;
  std::fprintf(stderr, "biasreg: process %d of %d: %s\n", cluster.rank(), cluster.size(),
               message.c_str());
  const double end[] = {bad_input ? kEndBadInput : kEndFailed};
  cluster.send(0, kEnd, end);
  cluster.flush();
  return true;
}

namespace {

bool stop_asked(const ExecuteOptions& options) {
  return options.stop != nullptr && options.stop->load(std::memory_order_relaxed) != 0;
}

// The first block not merged: the first process resumes its checkpoint and
// tells the others (-1: it refused, and says why), with its vector math path
// (every process must share it: its kernels' last bits differ), its block
// count and its identity values.  Returns {first block, path, blocks,
// identity...}, or an empty vector when the first process refused.
std::vector<double> agree_on_start(BlockedRun& run, const ExecuteOptions& options, int rank) {
  const auto math = sim::vector_math_in_use();
  std::vector<double> start{0.0, static_cast<double>(math), static_cast<double>(run.blocks())};
  for (const auto& entry : options.identity) start.push_back(entry.second);
  const std::size_t size = start.size();
  std::exception_ptr refused;
  if (rank == 0 && options.checkpoint != nullptr) {
    try {
      start[0] = static_cast<double>(options.checkpoint->resume(run));
    } catch (...) {
      refused = std::current_exception();
      start[0] = -1.0;
    }
  }
  if (options.cluster != nullptr) options.cluster->broadcast(start);
  if (refused) std::rethrow_exception(refused);
  if (start.empty() || start[0] < 0.0) return {};
  if (start.size() != size) start.resize(size, std::nan(""));  // compared by the worker
  return start;
}

// Why this worker's run is not the first process's (empty when it is).
std::string disagreement(BlockedRun& run, const ExecuteOptions& options,
                         const std::vector<double>& start) {
  const auto math = sim::vector_math_in_use();
  if (start[1] != static_cast<double>(math)) {
    return fmt::format(
        "its vector math path is {}, the first process's {}: blocks of two paths differ in "
        "their last bits; set BIASREG_VECTOR_MATH to one path for every process",
        sim::to_string(math), sim::to_string(static_cast<sim::VectorMath>(static_cast<int>(start[1]))));
  }
  for (std::size_t i = 0; i < options.identity.size(); ++i) {
    if (start[3 + i] != options.identity[i].second) {
      return fmt::format("its {} is not the first process's: every process of a job must run "
                         "the same config, trials and seed with the same build",
                         options.identity[i].first);
    }
  }
  if (start[2] != static_cast<double>(run.blocks())) {
    return fmt::format("its run has {} blocks, the first process's {}: every process of a job "
                       "must run the same config, trials and seed",
                       run.blocks(), start[2]);
  }
  return {};
}

// A worker: blocks first + rank, + size, ..., each sent to the first process
// with its number; then its end status.
Outcome run_worker(BlockedRun& run, const ExecuteOptions& options,
                   const std::vector<double>& start) {
  Cluster& cluster = *options.cluster;
  const int rank = cluster.rank(), size = cluster.size();
  const auto first = static_cast<std::size_t>(start[0]);
  std::vector<double> statistics, message;
  int tag = 0;
  double status = kEndComplete;
  bool told = false;  // the first process said stop
  try {
    if (const std::string why = disagreement(run, options, start); !why.empty()) {
      throw std::runtime_error(why);
    }
    for (std::size_t b = first + static_cast<std::size_t>(rank); b < run.blocks();
         b += static_cast<std::size_t>(size)) {
      if (cluster.poll(0, tag, message) && tag == kStop) told = true;
      if (told || stop_asked(options)) {
        status = kEndStopped;
        break;
      }
      run.compute(b, statistics);
      if (stop_asked(options)) {
        status = kEndStopped;
        break;
      }
      statistics.push_back(static_cast<double>(b));
      cluster.send(0, kData, statistics);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "biasreg: process %d of %d: error: %s\n", rank, size, e.what());
    status = kEndFailed;
  }
  const double end[] = {status};
  cluster.send(0, kEnd, end);
  cluster.flush();
  run.idle();
  if (status == kEndFailed) return Outcome::failed;
  if (status == kEndStopped) return told ? Outcome::ended_by_first : Outcome::stopped;
  return Outcome::complete;
}

// The first process: its own blocks and the workers', merged in block order.
class FirstProcess {
 public:
  FirstProcess(BlockedRun& run, const ExecuteOptions& options)
      : run_(run),
        options_(options),
        cluster_(options.cluster),
        size_(cluster_ ? cluster_->size() : 1),
        ended_(static_cast<std::size_t>(size_), -1.0) {}

  Outcome merge_from(std::size_t first) {
    long total = 0, done = 0;
    for (std::size_t b = 0; b < run_.blocks(); ++b) {
      total += run_.trials_in(b);
      if (b < first) done += run_.trials_in(b);
    }
    std::size_t merged = first;
    bool complete = true;
    try {
      for (std::size_t b = first; b < run_.blocks() && complete; ++b) {
        complete = block(b, first);
        if (!complete) break;
        run_.merge(b, statistics_);
        merged = b + 1;
        done += run_.trials_in(b);
        if (options_.checkpoint != nullptr) options_.checkpoint->save(run_, merged, false);
        if (options_.on_progress) options_.on_progress(done, total);
      }
    } catch (...) {
      save(merged);
      finish_workers(false);
      throw;
    }
    if (!complete) save(merged);
    finish_workers(complete);
    run_.idle();
    for (int w = 1; w < size_; ++w) {
      if (ended_[static_cast<std::size_t>(w)] == kEndBadInput) {
        throw InputError(fmt::format("process {} of {}", w, size_), 0, "",
                         "its input was refused (its message is above): every process of a "
                         "job must read the same config and command line");
      }
      if (ended_[static_cast<std::size_t>(w)] == kEndFailed) {
        throw std::runtime_error(
            fmt::format("process {} of {} failed (its message is above)", w, size_));
      }
    }
    if (!complete) return Outcome::stopped;
    if (options_.checkpoint != nullptr) options_.checkpoint->save(run_, run_.blocks(), true);
    return Outcome::complete;
  }

 private:
  // Block b's statistics, computed here or received from its owner; false
  // when the run stops first.
  bool block(std::size_t b, std::size_t first) {
    const int owner = static_cast<int>((b - first) % static_cast<std::size_t>(size_));
    if (stop_asked(options_)) return false;
    if (owner == 0) {
      run_.compute(b, statistics_);
      return !stop_asked(options_);
    }
    if (!receive(owner, statistics_)) return false;
    if (statistics_.empty() || statistics_.back() != static_cast<double>(b)) {
      throw std::logic_error(fmt::format("process {} sent another block than {}", owner, b));
    }
    statistics_.pop_back();
    return true;
  }

  // What is merged, kept (a stop loses no finished block).
  void save(std::size_t merged) {
    if (options_.checkpoint != nullptr) options_.checkpoint->save(run_, merged, true);
  }

  bool receive(int from, std::vector<double>& out) {
    for (;;) {
      if (cluster_->poll(from, tag_, out)) {
        if (tag_ == kData) return true;
        if (tag_ == kEnd) {
          ended_[static_cast<std::size_t>(from)] = out.empty() ? kEndFailed : out[0];
          return false;
        }
      }
      if (stop_asked(options_)) return false;
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  }

  // Every worker told to stop (unless done) and heard to its end.
  void finish_workers(bool complete) {
    for (int w = 1; w < size_; ++w) {
      if (ended_[static_cast<std::size_t>(w)] >= 0.0) continue;
      if (!complete) cluster_->send(w, kStop, {});
      while (ended_[static_cast<std::size_t>(w)] < 0.0) {
        if (cluster_->poll(w, tag_, message_)) {
          if (tag_ == kEnd) {
            ended_[static_cast<std::size_t>(w)] = message_.empty() ? kEndFailed : message_[0];
          }
        } else {
          std::this_thread::sleep_for(std::chrono::microseconds(200));
        }
      }
    }
    if (cluster_ != nullptr) cluster_->flush();
  }

  BlockedRun& run_;
  const ExecuteOptions& options_;
  Cluster* cluster_;
  int size_;
  std::vector<double> ended_;  // each worker's kEnd status, -1 until heard
  std::vector<double> statistics_, message_;
  int tag_ = 0;
};

}  // namespace

Outcome execute(BlockedRun& run, const ExecuteOptions& options) {
  const int rank = options.cluster ? options.cluster->rank() : 0;
  const std::vector<double> start = agree_on_start(run, options, rank);
  if (start.empty()) return Outcome::ended_by_first;
  if (rank != 0) return run_worker(run, options, start);
  return FirstProcess(run, options).merge_from(static_cast<std::size_t>(start[0]));
}

}  // namespace biasreg::app
