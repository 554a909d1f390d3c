#include "estimators/estimator_registry.hpp"

#include <sstream>

#include <cmath>
#include <stdexcept>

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

double OptionReader::sigma(std::string_view key, double fallback, bool zero_allowed) {
  const double value = number(key).value_or(fallback);
  if (!((value >= 1e-9 || (zero_allowed && value == 0.0)) && value <= 1e6)) {
    std::ostringstream found;
    found << value;
    fail(key, std::string("must be ") + (zero_allowed ? "0 or " : "") +
                  "between 1e-9 and 1e6, found " + found.str());
  }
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

LeastSquaresOptions read_solver_options(OptionReader& reader, LeastSquaresOptions o,
                                        bool steepest_descent) {
  const auto parse = steepest_descent ? +[](std::string_view name, SolverKind& kind) {
    return parse_solver_kind(name, kind);
  } : +[](std::string_view name, SolverKind& kind) {
    return parse_solver_kind(name, kind) && kind != SolverKind::steepest_descent;
  };
  o.kind = reader.choice("solver", o.kind, parse,
                         steepest_descent ? "gauss-newton, levenberg-marquardt, steepest-descent"
                                          : "gauss-newton, levenberg-marquardt");
  o.max_iterations = reader.integer_in("max_iterations", o.max_iterations, 1, 1000000);
  o.step_tolerance = reader.positive("step_tolerance", o.step_tolerance);
  return o;
}


std::string_view EstimatorEntry::models_text() const {
  if (solves_paper_model() && solves_general_model()) return "paper and general models";
  return solves_general_model() ? "general model" : "paper model";
}

// The registered entries, from the list the build generates.
#define BIASREG_ENTRY(entry) extern const EstimatorEntry entry;
#include "estimators/estimator_list.inc"
#undef BIASREG_ENTRY

std::span<const EstimatorEntry* const> estimator_registry() {
#define BIASREG_ENTRY(entry) &(entry),
  static const EstimatorEntry* const kEntries[] = {
#include "estimators/estimator_list.inc"
  };
#undef BIASREG_ENTRY
  return kEntries;
}

const EstimatorEntry* find_estimator(std::string_view name) {
  for (const EstimatorEntry* entry : estimator_registry()) {
    if (entry->name == name) return entry;
  }
  return nullptr;
}

std::string estimator_names(std::string_view separator, unsigned models) {
  std::string out;
  for (const EstimatorEntry* entry : estimator_registry()) {
    if ((entry->models & models) == 0) continue;
    if (!out.empty()) out += separator;
    out += entry->name;
  }
  return out;
}

}  // namespace biasreg::est
