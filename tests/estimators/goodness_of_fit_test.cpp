// DESIGN G8: the chi-square threshold and what it does to a status.
#include "estimators/goodness_of_fit.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace biasreg::est {
namespace {

// Two degrees of freedom: P(chi2_2 > x) = exp(-x / 2), so the threshold is
// -2 ln(1e-4).  Four: exp(-x / 2) (1 + x / 2).
TEST(GoodnessOfFit, ThresholdIsTheChiSquareQuantile) {
  EXPECT_NEAR(fit_threshold(2.0), -2.0 * std::log(kFitFalseAlarm), 1e-12);
  const double x4 = fit_threshold(4.0);
  EXPECT_NEAR(std::exp(-x4 / 2.0) * (1.0 + x4 / 2.0), kFitFalseAlarm, 1e-14);
  // One: P(chi2_1 > x) = erfc(sqrt(x / 2)).
  EXPECT_NEAR(std::erfc(std::sqrt(fit_threshold(1.0) / 2.0)), kFitFalseAlarm, 1e-14);
  // Many: the Wilson-Hilferty form, z = 3.719 (the normal's 1 - 1e-4
  // quantile), is good to about 1e-4 relative at 10^4.
  const double k = 1e4, z = 3.7190164854556804;
  const double wh = k * std::pow(1.0 - 2.0 / (9.0 * k) + z * std::sqrt(2.0 / (9.0 * k)), 3);
  EXPECT_NEAR(fit_threshold(k) / wh, 1.0, 1e-4);
  // Beyond the cached range and between integers: the same function, monotone.
  EXPECT_LT(fit_threshold(16383.0), fit_threshold(16384.0));
  EXPECT_LT(fit_threshold(2.0), fit_threshold(2.5));
  EXPECT_LT(fit_threshold(2.5), fit_threshold(3.0));
  // Asked twice (the second from the cache): the same bits.
  EXPECT_EQ(fit_threshold(98.0), fit_threshold(98.0));
}

TEST(GoodnessOfFit, NothingToTestWithoutADegreeOfFreedom) {
  EXPECT_TRUE(std::isnan(fit_threshold(0.0)));
  EXPECT_TRUE(std::isnan(fit_threshold(-3.0)));
  const FitTest none = fit_test(1e9, 0.0);
  EXPECT_FALSE(fails(none));
  EXPECT_EQ(judged(Status::converged, none), Status::converged);
}

TEST(GoodnessOfFit, OnlyAConvergedSolveBecomesPoorFit) {
  const FitTest good = fit_test(10.0, 10.0), bad = fit_test(60.0, 10.0);
  EXPECT_FALSE(fails(good));
  EXPECT_TRUE(fails(bad));
  EXPECT_TRUE(fails(fit_test(std::nan(""), 10.0)));  // an unknown cost never passes
  EXPECT_EQ(judged(Status::converged, good), Status::converged);
  EXPECT_EQ(judged(Status::converged, bad), Status::poor_fit);
  EXPECT_EQ(judged(Status::singular, bad), Status::singular);
  EXPECT_EQ(judged(Status::max_iterations, bad), Status::max_iterations);
  EXPECT_EQ(to_string(Status::poor_fit), "poor-fit");
  EXPECT_EQ(to_string(Status::weak_geometry), "weak-geometry");
}

}  // namespace
}  // namespace biasreg::est
