// DESIGN G8.
#include "estimators/goodness_of_fit.hpp"

#include <array>
#include <atomic>
#include <boost/math/distributions/chi_squared.hpp>
#include <boost/math/distributions/fisher_f.hpp>
#include <cmath>
#include <limits>

namespace biasreg::est {
double chi2_upper_quantile(double degrees_of_freedom, double tail) {
  if (!(degrees_of_freedom >= 1.0)) return std::numeric_limits<double>::quiet_NaN();
  const boost::math::chi_squared distribution(degrees_of_freedom);
  return boost::math::quantile(boost::math::complement(distribution, tail));
}

double f_upper_quantile(double d1, double d2, double tail) {
  if (!(d1 >= 1.0) || !(d2 >= 1.0)) return std::numeric_limits<double>::quiet_NaN();
  const boost::math::fisher_f distribution(d1, d2);
  return boost::math::quantile(boost::math::complement(distribution, tail));
}

namespace detail {

// Constant-initialised (zero): no guard of a local static on a lookup.
constinit std::array<std::atomic<double>, kCachedThresholds> g_thresholds{};

double compute_threshold(double degrees_of_freedom) {
  if (!(degrees_of_freedom >= 1.0)) return std::numeric_limits<double>::quiet_NaN();
  const double value = chi2_upper_quantile(degrees_of_freedom, kFitFalseAlarm);
  if (degrees_of_freedom < static_cast<double>(kCachedThresholds)) {
    const auto whole = static_cast<std::size_t>(degrees_of_freedom);
    if (static_cast<double>(whole) == degrees_of_freedom) {
      g_thresholds[whole].store(value, std::memory_order_relaxed);
    }
  }
  return value;
}

}  // namespace detail
}  // namespace biasreg::est
