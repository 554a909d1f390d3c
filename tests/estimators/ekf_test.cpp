#include "estimators/ekf.hpp"

#include <Eigen/Dense>

#include "test_helpers.hpp"

namespace biasreg::est {
namespace {

const SensorNoise kPaperNoise{1.0, 0.01, 10.0};

// With zero process noise, the velocity pinned at zero and noise-free data, the
// filter stays at the truth, where it is linear, and equals the batch
// linear-Gaussian solution over (p, dr, dth):
//   info = P0^-1 + n H_r^T R_r^-1 H_r + (n - 1) H_g^T R_g^-1 H_g,
//   x_hat = info^-1 (P0^-1 x0 + n H_r^T R_r^-1 H_r x + (n - 1) H_g^T R_g^-1 H_g x),
// H_r the radar Jacobian at the truth (the GPS starts the filter at the truth).
TEST(Ekf, LinearCaseEqualsBatchInformationSolution) {
  EkfOptions options;
  options.accel_sigma_mps2 = 0.0;
  options.initial_velocity_sigma_mps = 1e-9;
  options.prior_range_bias_sigma_m = 30.0;
  options.prior_bearing_bias_sigma_rad = 0.1;
  options.initial = Bias(14.9, 0.299);  // near the truth: the linearisation point barely moves
  const Eigen::Vector2d p(2000.0, 1500.0);
  const Bias beta(15.0, 0.3);
  const int n = 20;
  const auto rows = test::noise_free(std::vector<Eigen::Vector2d>(n, p), beta);
  RecursiveEkf filter(kPaperNoise, options);
  BiasEstimate r;
  for (const auto& obs : rows) r = filter.update(obs);

  const double range = p.norm();
  const Eigen::Vector2d u = p / range;
  Eigen::Matrix4d Hr_info = Eigen::Matrix4d::Zero(), Hg_info = Eigen::Matrix4d::Zero();
  Eigen::Matrix<double, 2, 4> Hr, Hg;
  Hr << u.transpose(), 1.0, 0.0, Eigen::RowVector2d(-u.y(), u.x()) / range, 0.0, 1.0;
  Hg << 1, 0, 0, 0, 0, 1, 0, 0;
  Hr_info = Hr.transpose() * Eigen::Vector2d(1.0, 1e4).asDiagonal() * Hr;
  Hg_info = Hg.transpose() * Hg / 100.0;
  const Eigen::Vector4d P0_inv(1 / 100.0, 1 / 100.0, 1 / 900.0, 100.0);
  const Eigen::Vector4d x0(p.x(), p.y(), 14.9, 0.299), x(p.x(), p.y(), beta[0], beta[1]);
  const Eigen::Matrix4d info =
      Eigen::Matrix4d(P0_inv.asDiagonal()) + n * Hr_info + (n - 1) * Hg_info;
  const Eigen::Vector4d expected =
      info.ldlt().solve(P0_inv.cwiseProduct(x0) + (n * Hr_info + (n - 1) * Hg_info) * x);
  const Eigen::Matrix4d expected_cov = info.inverse();
  // The prior pulls the estimate visibly off the truth ...
  EXPECT_GT(std::abs(expected[2] - beta[0]), 1e-5);
  // ... and the filter lands where the batch solution says.
  EXPECT_NEAR(r.bias[0], expected[2], 1e-6);
  EXPECT_NEAR(r.bias[1], expected[3], 1e-9);
  EXPECT_NEAR(r.covariance(0, 0), expected_cov(2, 2), 1e-6 * expected_cov(2, 2));
  EXPECT_NEAR(r.covariance(1, 1), expected_cov(3, 3), 1e-6 * expected_cov(3, 3));
}

TEST(Ekf, NoiseFreeConstantVelocityRecoversBiases) {
  const Bias beta(15.0, 0.3);
  const auto rows = test::noise_free(test::straight_path({3000.0, 500.0}, {-40.0, 20.0}, 50), beta);
  const BiasEstimate r = estimate_ekf(rows, kPaperNoise, {});
  // The diffuse prior (100 m, 1 rad) against 50 steps of information ~0.5/m^2
  // moves the range estimate by ~15 * 1e-4 / 0.5 = 3e-3 m at most.
  EXPECT_NEAR(r.bias[0], 15.0, 1e-2);
  EXPECT_NEAR(r.bias[1], 0.3, 1e-5);
}

TEST(Ekf, BearingInnovationsWrapAtPi) {
  const Bias beta(-8.0, test::kWrappingBearingBias);
  const auto rows = test::noise_free(test::wrapping_path(), beta);
  ASSERT_TRUE(test::bearings_jump(rows));
  const BiasEstimate r = estimate_ekf(rows, kPaperNoise, {});
  EXPECT_NEAR(r.bias[0], beta[0], 1e-2);
  EXPECT_NEAR(r.bias[1], beta[1], 1e-5);
}

TEST(Ukf, NoiseFreeRecoversBiasesIncludingWrap) {
  EkfOptions options;
  options.unscented = true;
  const auto cv =
      test::noise_free(test::straight_path({3000.0, 500.0}, {-40.0, 20.0}, 50), Bias(15.0, 0.3));
  const BiasEstimate r = estimate_ekf(cv, kPaperNoise, options);
  // Besides the prior's pull (as for the EKF), the unscented transform adds the
  // curvature of |p| over the position spread, s_g^2 / (2 r) ~ 0.02 m at the
  // first step; the sum stays below 0.05 m.
  EXPECT_NEAR(r.bias[0], 15.0, 5e-2);
  EXPECT_NEAR(r.bias[1], 0.3, 1e-5);
  const auto wrap = test::noise_free(test::wrapping_path(), Bias(-8.0, test::kWrappingBearingBias));
  ASSERT_TRUE(test::bearings_jump(wrap));
  const BiasEstimate w = estimate_ekf(wrap, kPaperNoise, options);
  EXPECT_NEAR(w.bias[0], -8.0, 5e-2);
  EXPECT_NEAR(w.bias[1], test::kWrappingBearingBias, 1e-5);
}

// On noisy data the unscented and the linearised updates agree to a small
// fraction of the CRLB sigma (the radar model is nearly linear at 10 m of
// position uncertainty) but are not the same computation.
TEST(Ukf, AgreesWithTheEkfOnNoisyData) {
  const auto rows = test::noisy(test::straight_path({2500.0, 2500.0}, {-30.0, 10.0}, 50),
                                Bias(15.0, 0.3), kPaperNoise, 77);
  EkfOptions unscented;
  unscented.unscented = true;
  const BiasEstimate e = estimate_ekf(rows, kPaperNoise, {});
  const BiasEstimate u = estimate_ekf(rows, kPaperNoise, unscented);
  EXPECT_NEAR(u.bias[0], e.bias[0], 0.1 * std::sqrt(101.0 / 50.0));
  EXPECT_NEAR(u.bias[1], e.bias[1], 0.1 * 1.5e-3);
  EXPECT_NE(u.bias[0], e.bias[0]);
  EXPECT_NEAR(u.covariance(0, 0), e.covariance(0, 0), 0.05 * e.covariance(0, 0));
}

}  // namespace
}  // namespace biasreg::est
