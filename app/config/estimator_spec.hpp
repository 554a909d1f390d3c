// A named estimator as a config or the command line gives it: a registry
// entry with its options read (estimators/estimator_registry.hpp).  DESIGN 3, 6.
#pragma once

#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "estimators/estimator_registry.hpp"

namespace biasreg::app {

struct EstimatorSpec {
  std::string name;  ///< the label in the outputs
  const est::EstimatorEntry* entry = nullptr;
  std::shared_ptr<const est::ConfiguredEstimator> estimator;
  std::string_view kind() const { return entry->name; }
};

/// One option as text, and where it came from for messages (the command
/// line's flag; empty: `--set KEY`).
struct OptionText {
  std::string key, value;
  std::string source = {};
};

/// The estimator `kind` with options given as text, e.g.
/// {{"weights", "corrected"}}; throws InputError on a bad or unknown option.
EstimatorSpec make_estimator(std::string_view kind, std::string name = {},
                             const std::vector<OptionText>& options = {});

/// The command-line flag of an option key: "--" and the key, '_' as '-'.
std::string option_flag(std::string_view key);

/// All rows at once (`biasreg estimate`).
est::BiasEstimate estimate_batch(const EstimatorSpec& spec,
                                 std::span<const est::Observation> observations,
                                 const est::SensorNoise& noise);

/// Steps 1..n, warm-started (the Monte-Carlo runner); sized for `steps`.
std::unique_ptr<est::RecursiveEstimator> make_recursive(const EstimatorSpec& spec,
                                                        const est::SensorNoise& noise, int steps);

/// "solver, conversion, ...": the option keys an entry takes.
std::string option_keys(const est::EstimatorEntry& entry);

}  // namespace biasreg::app
