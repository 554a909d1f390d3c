// The estimator registry: the extension point of estimators/ (STYLE 3b).
//
// Every estimator of the paper model (DESIGN 3, 6) is an entry: a name, a
// one-line summary citing its DESIGN tags, an options schema (key, default,
// meaning) and a configure function that reads its options through an
// OptionReader and returns a configured estimator with a batch and a
// recursive form.  The config loader, the command line, `biasreg
// estimators`, the benchmarks and the all-estimators tests iterate the
// registry; none of them names an estimator.
//
// Adding an estimator: one file pair that defines its EstimatorEntry (the
// smallest is polar_wls.cpp), one line in estimator_registry.cpp, one test.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "estimators/observation.hpp"
#include "estimators/recursive_estimator.hpp"

namespace biasreg::est {

/// An estimator's options, key by key, from wherever they come (a config
/// table, the command line).  A read marks the key as taken; a value of the
/// wrong type, or out of range, ends in fail(), which does not return.
class OptionReader {
 public:
  virtual ~OptionReader() = default;
  virtual std::optional<std::string> string(std::string_view key) = 0;
  virtual std::optional<double> number(std::string_view key) = 0;
  virtual std::optional<long long> integer(std::string_view key) = 0;
  virtual std::optional<Eigen::Vector2d> vector2(std::string_view key) = 0;
  [[noreturn]] virtual void fail(std::string_view key, const std::string& message) = 0;

  /// Checked reads built on the above.
  double positive(std::string_view key, double fallback);
  double non_negative(std::string_view key, double fallback);
  int integer_in(std::string_view key, int fallback, int minimum, int maximum);
  /// A name parsed by `parse` (e.g. parse_conversion); `expected` lists the names.
  template <class Enum>
  Enum choice(std::string_view key, Enum fallback, bool (*parse)(std::string_view, Enum&),
              std::string_view expected) {
    const auto name = string(key);
    if (!name) return fallback;
    Enum value = fallback;
    if (!parse(*name, value)) {
      fail(key, "unknown value '" + *name + "' (expected " + std::string(expected) + ")");
    }
    return value;
  }
};

/// An estimator with its options read: makes batch solves and recursive runners.
class ConfiguredEstimator {
 public:
  virtual ~ConfiguredEstimator() = default;
  /// All observations at once (`biasreg estimate`).
  virtual BiasEstimate estimate(std::span<const Observation> observations,
                                const SensorNoise& noise) const = 0;
  /// Steps 1..n, warm-started (the Monte-Carlo runner); sized for `steps`.
  virtual std::unique_ptr<RecursiveEstimator> recursive(const SensorNoise& noise,
                                                        int steps) const = 0;
  /// The variant settings worth printing with a result, e.g. ("solver", "gauss-newton").
  virtual std::vector<std::pair<std::string, std::string>> settings() const { return {}; }
};

struct OptionHelp {
  std::string_view key;
  std::string_view default_value;
  std::string_view meaning;
};

struct EstimatorEntry {
  std::string_view name;     ///< the config's `kind`, the command's `--estimator`
  std::string_view summary;  ///< one line, with its DESIGN tags
  std::span<const OptionHelp> options;
  std::unique_ptr<ConfiguredEstimator> (*configure)(OptionReader& options);
};

/// Every registered estimator, in the order of DESIGN 6.
std::span<const EstimatorEntry* const> estimator_registry();
/// nullptr when no estimator has that name.
const EstimatorEntry* find_estimator(std::string_view name);
/// "wnls, taylor, ...": for messages and help.
std::string estimator_names(std::string_view separator = ", ");

}  // namespace biasreg::est
