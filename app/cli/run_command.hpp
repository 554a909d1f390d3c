// `biasreg run CONFIG --out DIR`: validate, run, write atomically.  DESIGN 6.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

namespace biasreg::app {

struct RunRequest {
  std::string config_path;
  std::string out_dir;
  std::optional<long long> trials;
  std::optional<long long> threads;
  std::optional<std::uint64_t> seed;
  bool force = false;  ///< replace an existing folder that is not a biasreg output
  /// Save the merged statistics to this file and resume from it (DESIGN 5).
  std::optional<std::string> checkpoint;
  double checkpoint_interval_s = 5.0;  ///< seconds of work between saves
  /// Run even when the first block says the run would take over a day (without
  /// it, and without a checkpoint, such a run stops there, exit 2).
  bool yes = false;
};

/// Returns the exit status: 0; 1 when a write failed (an earlier DIR is left as
/// it was) or the old DIR could not be removed; 128 + the signal (130, 143,
/// 129) when SIGINT, SIGTERM or SIGHUP stopped it (nothing is left behind).
/// Throws InputError for a bad config or option before anything is written.
/// Started by an MPI launcher, every process runs its share of the blocks and
/// the first one alone writes DIR (and the checkpoint).
int run_monte_carlo_command(const RunRequest& request);

}  // namespace biasreg::app
