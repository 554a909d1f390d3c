// DESIGN 5: fixed blocks, merged in block order, over threads and processes.
#include "app/run/blocked_run.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cstdio>
#include <numeric>
#include <stdexcept>
#include <thread>

#include "app/run/checkpoint.hpp"
#include "app/run/cluster.hpp"
#include "sim/vector_math.hpp"

namespace biasreg::app {
namespace {

// Messages between processes.  A worker sends each block's statistics (its
// index last), then one kEnd with its status; the first process may send kStop.
constexpr int kData = 1, kEnd = 2, kStop = 3;
constexpr double kEndComplete = 0.0, kEndStopped = 1.0, kEndFailed = 2.0;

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

Outcome execute(BlockedRun& run, const ExecuteOptions& options) {
  Cluster* cluster = options.cluster;
  const int rank = cluster ? cluster->rank() : 0;
  const int size = cluster ? cluster->size() : 1;
  const auto stopped = [&] {
    return options.stop != nullptr && options.stop->load(std::memory_order_relaxed) != 0;
  };
  const std::size_t blocks = run.blocks();

  // The first block not merged: the first process resumes its checkpoint and
  // tells the others (-1: it refused, and says why), with its vector math
  // path, which every process must share (its kernels' last bits differ).
  const auto math = sim::vector_math_in_use();
  std::vector<double> start{0.0, static_cast<double>(math)};
  std::exception_ptr refused;
  if (rank == 0 && options.checkpoint != nullptr) {
    try {
      start[0] = static_cast<double>(options.checkpoint->resume(run));
    } catch (...) {
      refused = std::current_exception();
      start[0] = -1.0;
    }
  }
  if (cluster != nullptr) cluster->broadcast(start);
  if (refused) std::rethrow_exception(refused);
  if (start.size() != 2 || start[0] < 0.0) return Outcome::ended_by_first;
  const auto first = static_cast<std::size_t>(start[0]);

  std::vector<double> statistics, message;
  int tag = 0;
  if (rank != 0) {  // a worker: blocks first + rank, + size, ...
    double status = kEndComplete;
    bool told = false;  // the first process said stop
    try {
      if (start[1] != static_cast<double>(math)) {
        throw std::runtime_error(fmt::format(
            "its vector math path is {}, the first process's {}: blocks of two paths differ in "
            "their last bits; set BIASREG_VECTOR_MATH to one path for every process",
            sim::to_string(math), sim::to_string(static_cast<sim::VectorMath>(static_cast<int>(start[1])))));
      }
      for (std::size_t b = first + static_cast<std::size_t>(rank); b < blocks;
           b += static_cast<std::size_t>(size)) {
        if (cluster->poll(0, tag, message) && tag == kStop) told = true;
        if (told || stopped()) {
          status = kEndStopped;
          break;
        }
        run.compute(b, statistics);
        if (stopped()) {
          status = kEndStopped;
          break;
        }
        statistics.push_back(static_cast<double>(b));
        cluster->send(0, kData, statistics);
      }
    } catch (const std::exception& e) {
      std::fprintf(stderr, "biasreg: process %d of %d: error: %s\n", rank, size, e.what());
      status = kEndFailed;
    }
    const double end[] = {status};
    cluster->send(0, kEnd, end);
    cluster->flush();
    run.idle();
    if (status == kEndFailed) return Outcome::failed;
    if (status == kEndStopped) return told ? Outcome::ended_by_first : Outcome::stopped;
    return Outcome::complete;
  }

  // The first process: its own blocks and the workers', merged in block order.
  std::vector<double> ended(static_cast<std::size_t>(size), -1.0);  // each worker's kEnd
  const auto receive = [&](int from, std::vector<double>& out) {
    for (;;) {
      if (cluster->poll(from, tag, out)) {
        if (tag == kData) return true;
        if (tag == kEnd) {
          ended[static_cast<std::size_t>(from)] = out.empty() ? kEndFailed : out[0];
          return false;
        }
      }
      if (stopped()) return false;
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  };
  // Every worker told to stop (unless done) and heard to its end.
  const auto finish_workers = [&](bool complete) {
    for (int w = 1; w < size; ++w) {
      if (ended[static_cast<std::size_t>(w)] >= 0.0) continue;
      if (!complete) cluster->send(w, kStop, {});
      while (ended[static_cast<std::size_t>(w)] < 0.0) {
        if (cluster->poll(w, tag, message)) {
          if (tag == kEnd)
            ended[static_cast<std::size_t>(w)] = message.empty() ? kEndFailed : message[0];
        } else {
          std::this_thread::sleep_for(std::chrono::microseconds(200));
        }
      }
    }
    if (cluster != nullptr) cluster->flush();
  };

  long total = 0, done = 0;
  for (std::size_t b = 0; b < blocks; ++b) {
    total += run.trials_in(b);
    if (b < first) done += run.trials_in(b);
  }
  std::size_t merged = first;
  const auto save_now = [&] {  // what is merged, kept (a stop loses no finished block)
    if (options.checkpoint != nullptr) options.checkpoint->save(run, merged, true);
  };
  bool complete = true;
  try {
    for (std::size_t b = first; b < blocks; ++b) {
      const int owner = static_cast<int>((b - first) % static_cast<std::size_t>(size));
      if (stopped()) {
        complete = false;
        break;
      }
      if (owner == 0) {
        run.compute(b, statistics);
        if (stopped()) {
          complete = false;
          break;
        }
      } else {
        if (!receive(owner, statistics)) {
          complete = false;
          break;
        }
        if (statistics.empty() || statistics.back() != static_cast<double>(b)) {
          throw std::logic_error(fmt::format("process {} sent another block than {}", owner, b));
        }
        statistics.pop_back();
      }
      run.merge(b, statistics);
      merged = b + 1;
      done += run.trials_in(b);
      if (options.checkpoint != nullptr) options.checkpoint->save(run, merged, false);
      if (options.on_progress) options.on_progress(done, total);
    }
  } catch (...) {
    save_now();
    finish_workers(false);
    throw;
  }
  if (!complete) save_now();
  finish_workers(complete);
  run.idle();
  for (int w = 1; w < size; ++w) {
    if (ended[static_cast<std::size_t>(w)] == kEndFailed) {
      throw std::runtime_error(
          fmt::format("process {} of {} failed (its message is above)", w, size));
    }
  }
  if (!complete) return Outcome::stopped;
  if (options.checkpoint != nullptr) options.checkpoint->save(run, blocks, true);
  return Outcome::complete;
}

}  // namespace biasreg::app
