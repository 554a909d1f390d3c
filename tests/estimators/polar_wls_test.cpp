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

// DESIGN G8: the fit is the weighted residual of the polar differences at
// the estimate (2 n - 2 degrees of freedom), written out here.
TEST(PolarWls, FitIsTheWeightedResidual) {
  const SensorNoise noise{1.0, 0.01, 10.0};
  const auto rows = test::noisy(test::straight_path({3000.0, 500.0}, {-40.0, 20.0}, 50),
                                Bias(15.0, 0.3), noise, 9);
  const BiasEstimate r = estimate_polar_wls(rows, noise);
  double cost = 0.0;
  for (const Observation& obs : rows) {
    const double rg = obs.gps_m.norm(), thg = std::atan2(obs.gps_m.y(), obs.gps_m.x());
    const double g2 = noise.sigma_gps_m * noise.sigma_gps_m;
    const double er = obs.range_m - rg - r.bias[0];
    const double eth = wrap_angle(obs.bearing_rad - thg - r.bias[1]);
    cost += er * er / (noise.sigma_range_m * noise.sigma_range_m + g2) +
            eth * eth / (noise.sigma_bearing_rad * noise.sigma_bearing_rad + g2 / (rg * rg));
  }
  EXPECT_NEAR(r.final_cost, cost, 1e-8 * cost);
  EXPECT_EQ(r.fit.degrees_of_freedom, 98.0);
  EXPECT_EQ(r.status, Status::converged);
  // Told a tenth of the GPS noise, the same data do not fit.
  EXPECT_EQ(estimate_polar_wls(rows, {1.0, 0.01, 1.0}).status, Status::poor_fit);
}

}  // namespace
}  // namespace biasreg::est
