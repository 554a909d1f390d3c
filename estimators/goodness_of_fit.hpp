// What `converged` means: the goodness-of-fit test of DESIGN G8.
//
// A solve that stopped is `converged` only when its fit is plausible: the
// final whitened cost J of n residuals and p unknowns (for a filter, the sum
// of its normalised innovations squared over the run, with the innovations'
// dimensions as its degrees of freedom) passes
//   J <= chi2_{n-p}^{-1}(1 - 1e-4).
// A consistent estimator fails it once in 10^4 solves; a local minimum, a
// diverged filter or a model that does not describe the data fails it by
// orders of magnitude.  A failed fit has status `poor_fit`: it is not counted
// as converged and is never used to warm-start another solve.  With no degree
// of freedom (n <= p) or no cost there is nothing to test: the status stands.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>

#include "estimators/observation.hpp"

namespace biasreg::est {

/// The test's false-alarm probability per solve.
inline constexpr double kFitFalseAlarm = 1e-4;

namespace detail {
/// Thresholds of integer degrees of freedom below kCachedThresholds, each
/// computed on first use (0: not yet; a race computes one twice, the same).
inline constexpr std::size_t kCachedThresholds = 16384;
extern std::array<std::atomic<double>, kCachedThresholds> g_thresholds;
double compute_threshold(double degrees_of_freedom);  // and cache it
}  // namespace detail

/// chi2_dof^-1(1 - kFitFalseAlarm); NaN for dof < 1.  Integer degrees of
/// freedom up to 16383 are computed once per process and kept (thread-safe);
/// a lookup is inline, for the per-step tests of the paper's recursions.
inline double fit_threshold(double degrees_of_freedom) {
  if (degrees_of_freedom >= 1.0 &&
      degrees_of_freedom < static_cast<double>(detail::kCachedThresholds)) {
    const auto whole = static_cast<std::size_t>(degrees_of_freedom);
    if (static_cast<double>(whole) == degrees_of_freedom) {
      const double value = detail::g_thresholds[whole].load(std::memory_order_relaxed);
      if (value != 0.0) return value;
    }
  }
  return detail::compute_threshold(degrees_of_freedom);
}

/// chi2_dof^-1(1 - tail), uncached (NaN for dof < 1).
double chi2_upper_quantile(double degrees_of_freedom, double tail);
/// F_{d1, d2}^-1(1 - tail), uncached (NaN for d1 or d2 below 1).
double f_upper_quantile(double d1, double d2, double tail);

/// The test of a fit with this cost and these degrees of freedom.
inline FitTest fit_test(double cost, double degrees_of_freedom) {
  return {cost, degrees_of_freedom, fit_threshold(degrees_of_freedom)};
}

/// True when the test fails (a threshold exists and the cost, or a NaN cost,
/// does not stay below it).
inline bool fails(const FitTest& fit) {
  return fit.threshold == fit.threshold && !(fit.cost <= fit.threshold);
}

/// Applies the test to a status: `converged` becomes `poor_fit` when the fit fails.
inline Status judged(Status status, const FitTest& fit) {
  return status == Status::converged && fails(fit) ? Status::poor_fit : status;
}

}  // namespace biasreg::est
