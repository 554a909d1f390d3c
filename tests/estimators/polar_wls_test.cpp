#include "estimators/polar_wls.hpp"

#include <numbers>

#include "test_helpers.hpp"

namespace biasreg::est {
namespace {

const SensorNoise kPaperNoise{1.0, 0.01, 10.0};

TEST(PolarWls, NoiseFreeRecoversBiasesExactly) {
  const Bias beta(15.0, 0.3);
  const auto rows = test::noise_free(test::straight_path({3000.0, 500.0}, {-40.0, 20.0}, 50), beta);
  const BiasEstimate r = estimate_polar_wls(rows, kPaperNoise);
  EXPECT_NEAR(r.bias[0], 15.0, 1e-9);
  EXPECT_NEAR(r.bias[1], 0.3, 1e-12);
}

TEST(PolarWls, BiasNearPiDoesNotSplitTheAverage) {
  const Bias beta(2.0, std::numbers::pi - 1e-3);
  auto rows = test::noise_free(test::straight_path({1000.0, 10.0}, {0.0, -1.0}, 20), beta);
  // Perturb the bearings so that half the differences land beyond +pi.
  for (std::size_t k = 0; k < rows.size(); ++k) rows[k].bearing_rad += (k % 2 ? 2e-3 : -2e-3);
  const BiasEstimate r = estimate_polar_wls(rows, kPaperNoise);
  EXPECT_NEAR(std::abs(wrap_angle(r.bias[1] - beta[1])), 0.0, 1e-3);
}

TEST(PolarWls, SingleStepAndRecursionAgreeWithBatch) {
  const auto rows =
      test::noise_free(test::straight_path({-2000.0, -2000.0}, {3.0, 1.0}, 10), Bias(-4.0, -0.2));
  RecursivePolarWls recursive(kPaperNoise);
  BiasEstimate last;
  for (const auto& obs : rows) last = recursive.update(obs);
  EXPECT_VEC_NEAR(last.bias, estimate_polar_wls(rows, kPaperNoise).bias, 1e-12);
  EXPECT_VEC_NEAR(estimate_polar_wls(std::span(rows.data(), 1), kPaperNoise).bias,
                  Eigen::Vector2d(-4.0, -0.2), 1e-9);
}

}  // namespace
}  // namespace biasreg::est
