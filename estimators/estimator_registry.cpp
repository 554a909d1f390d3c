#include "estimators/estimator_registry.hpp"

#include <cmath>

#include "estimators/ekf.hpp"
#include "estimators/exact_ml.hpp"
#include "estimators/polar_wls.hpp"
#include "estimators/taylor_ls.hpp"
#include "estimators/wnls.hpp"

namespace biasreg::est {

double OptionReader::positive(std::string_view key, double fallback) {
  const double value = number(key).value_or(fallback);
  if (!(value > 0.0)) fail(key, "must be > 0, found " + std::to_string(value));
  return value;
}

double OptionReader::non_negative(std::string_view key, double fallback) {
  const double value = number(key).value_or(fallback);
  if (!(value >= 0.0)) fail(key, "must be >= 0, found " + std::to_string(value));
  return value;
}

int OptionReader::integer_in(std::string_view key, int fallback, int minimum, int maximum) {
  const long long value = integer(key).value_or(fallback);
  if (value < minimum || value > maximum) {
    fail(key, "must be between " + std::to_string(minimum) + " and " + std::to_string(maximum) +
                  ", found " + std::to_string(value));
  }
  return static_cast<int>(value);
}

std::span<const EstimatorEntry* const> estimator_registry() {
  // One line per estimator.
  static const EstimatorEntry* const kEntries[] = {
      &kWnlsEstimator, &kTaylorEstimator, &kPolarWlsEstimator, &kExactMlEstimator, &kEkfEstimator,
  };
  return kEntries;
}

const EstimatorEntry* find_estimator(std::string_view name) {
  for (const EstimatorEntry* entry : estimator_registry()) {
    if (entry->name == name) return entry;
  }
  return nullptr;
}

std::string estimator_names(std::string_view separator) {
  std::string out;
  for (const EstimatorEntry* entry : estimator_registry()) {
    if (!out.empty()) out += separator;
    out += entry->name;
  }
  return out;
}

}  // namespace biasreg::est
