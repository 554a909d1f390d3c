// `biasreg run CONFIG --out DIR`: validate, run, write atomically.  DESIGN 6.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

namespace biasreg::app {

struct RunRequest {
  std::string config_path;
  std::string out_dir;
  std::optional<long> trials;
  std::optional<long> threads;
  std::optional<std::uint64_t> seed;
};

/// Returns the exit status: 0, or 130 when interrupted (nothing is left behind).
/// Throws InputError for a bad config or option before anything is written.
int run_monte_carlo_command(const RunRequest& request);

}  // namespace biasreg::app
