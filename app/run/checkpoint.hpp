// A run's merged statistics on disk (`biasreg run --checkpoint FILE`), so
// that a run stopped by anything, SIGKILL included, resumes after the last
// block saved and ends with the outputs an uninterrupted run writes.  DESIGN 5.
//
// The file is replaced atomically (written beside, synced, renamed): it is
// always one whole checkpoint.  It names what the totals depend on (the
// config's text, trials, seed, block plan, this program's version and build);
// a file from any other run is refused.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "app/io/file_lock.hpp"
#include "app/run/blocked_run.hpp"

namespace biasreg::app {

/// A hash (FNV-1a) of this program's own file: its build.
std::uint64_t program_file_hash();

/// What a run's totals depend on, as the checkpoint records it.
struct RunIdentity {
  std::string config_path;
  std::string config_text;  ///< the config file's bytes
  long trials = 0;
  std::uint64_t seed = 0;
  std::size_t blocks = 0;  ///< the block plan, with the statistics' size
  std::size_t values = 0;
};

class Checkpoint {
 public:
  /// Before any work: FILE must be a regular file or absent, in a folder this
  /// process can write; it is locked for the run (a second run with the same
  /// FILE is refused) and what killed runs left beside it is removed.
  /// Throws InputError (exit 2) otherwise.
  Checkpoint(std::string path, RunIdentity identity, double interval_s);
  /// 0 without a file; else restores `run`'s totals from it and returns the
  /// blocks merged.  Throws InputError (exit 2) when the file is not a
  /// checkpoint of this run, or is damaged.
  std::size_t resume(BlockedRun& run);
  /// Saves the totals of the first `merged` blocks when `interval_s` has
  /// passed since the last save, or at once with `now`.  A failed save is
  /// reported once on stderr and the run goes on (its outputs are unharmed).
  void save(const BlockedRun& run, std::size_t merged, bool now);
  const std::string& path() const { return path_; }

 private:
  std::string header(std::size_t merged) const;
  std::string path_;
  RunIdentity identity_;
  std::string program_;  // a hash of this program's file: its build
  std::string fingerprint_;
  std::chrono::steady_clock::duration interval_;
  std::chrono::steady_clock::time_point last_;
  bool warned_ = false;
  std::unique_ptr<FileLock> lock_;
};

}  // namespace biasreg::app
