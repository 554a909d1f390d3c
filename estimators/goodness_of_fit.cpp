// DESIGN G8.
#include "estimators/goodness_of_fit.hpp"

#include <array>
#include <atomic>
#include <boost/math/distributions/chi_squared.hpp>
#include <cmath>
#include <limits>

namespace biasreg::est {
namespace {

double chi2_upper_quantile(double degrees_of_freedom) {
  const boost::math::chi_squared distribution(degrees_of_freedom);
  return boost::math::quantile(boost::math::complement(distribution, kFitFalseAlarm));
}

// Thresholds of integer degrees of freedom, each computed on first use (a
// race computes the same value twice and stores it twice).
constexpr std::size_t kCached = 16384;
std::array<std::atomic<double>, kCached>& cache() {
  static std::array<std::atomic<double>, kCached> values{};  // 0: not yet computed
  return values;
}

}  // namespace

double fit_threshold(double degrees_of_freedom) {
  if (!(degrees_of_freedom >= 1.0)) return std::numeric_limits<double>::quiet_NaN();
  const double whole = std::round(degrees_of_freedom);
  if (whole != degrees_of_freedom || whole >= static_cast<double>(kCached)) {
    return chi2_upper_quantile(degrees_of_freedom);
  }
  std::atomic<double>& slot = cache()[static_cast<std::size_t>(whole)];
  double value = slot.load(std::memory_order_relaxed);
  if (value == 0.0) {
    value = chi2_upper_quantile(whole);
    slot.store(value, std::memory_order_relaxed);
  }
  return value;
}

FitTest fit_test(double cost, double degrees_of_freedom) {
  return {cost, degrees_of_freedom, fit_threshold(degrees_of_freedom)};
}

}  // namespace biasreg::est
