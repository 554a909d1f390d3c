// What made a result: the program's version and build, the config's text,
// the seed, trials, threads and processes, the vector-math path, the date and
// the host.  Every summary.json and estimate JSON carries it as "provenance"
// (docs/reference.md), so a result can be traced to what made it.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

namespace biasreg::app {

/// The project's version (CMake's PROJECT_VERSION), e.g. "0.1.0".
const char* program_version();
/// The build: `git describe --tags --always --dirty` of the sources it was
/// built from, or "<version> (not built from a git checkout)".
const char* program_build();
/// `biasreg --version`'s line: "biasreg 0.1.0 (build v0.1.0-3-gabc1234)".
std::string version_line();

/// What the caller knows of a run or an estimate; the rest (version, build,
/// vector math, date, host) the program knows itself.
struct ProvenanceInputs {
  std::string config_path;  ///< as given; empty when there is none
  std::string config_text;  ///< its bytes (a config given from Python: its TOML)
  std::string input_path;   ///< an estimate's data (a file, or `arrays`); empty in a run
  long trials = 0;          ///< 0: not a Monte Carlo (an estimate)
  std::uint64_t seed = 0;
  int threads = 0;          ///< the threads used (0: not a Monte Carlo)
  int processes = 1;        ///< MPI processes, 1 without MPI
  /// The config's values the run was told otherwise (the command line's
  /// --trials or --seed, Python's arguments): key to value, e.g.
  /// {"run.trials", 20}.  The config's text is as given; these replace its
  /// values.
  std::vector<std::pair<std::string, nlohmann::ordered_json>> overrides;
};

/// The "provenance" object.  `date` is the UTC time of the call, ISO 8601.
/// Fields that do not apply (trials, seed, threads of an estimate) are left
/// out rather than given a number that would stand for "none".
nlohmann::ordered_json provenance_json(const ProvenanceInputs& inputs);

/// The config's bytes read for provenance: the file at `path`, or "" where it
/// cannot be read (it was read moments before to be loaded).
std::string config_bytes(const std::string& path);

}  // namespace biasreg::app
