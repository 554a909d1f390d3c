#include "estimators/taylor_ls.hpp"

#include "test_helpers.hpp"

namespace biasreg::est {
namespace {

const SensorNoise kPaperNoise{1.0, 0.01, 10.0};

// Noise-free data: u(th_m)^T d = dr + r (1 - cos dth), so the range estimate is
// off by mean(r_k)(1 - cos dth) ~ r dth^2 / 2 (DESIGN B1-B2), and
// u'(th_m)^T d = r sin dth, so the bearing estimate is
// sum r_m r sin dth / sum r_m^2.  The test predicts both and checks them.
TEST(TaylorLs, NoiseFreeErrorIsTheKnownLinearisationError) {
  for (double dth : {0.3, 0.05, -0.2}) {
    const Bias beta(15.0, dth);
    const auto path = test::straight_path({3000.0, 500.0}, {-40.0, 20.0}, 50);
    const auto rows = test::noise_free(path, beta);
    const BiasEstimate r = estimate_taylor(rows, kPaperNoise);
    double mean_range = 0.0, num = 0.0, den = 0.0;
    for (const auto& p : path) {
      mean_range += p.norm() / static_cast<double>(path.size());
      num += (p.norm() + beta[0]) * p.norm() * std::sin(dth);
      den += (p.norm() + beta[0]) * (p.norm() + beta[0]);
    }
    const double predicted_range_error = mean_range * dth * dth / 2.0;
    EXPECT_NEAR(r.bias[0] - beta[0], predicted_range_error,
                1.5 * mean_range * std::pow(dth, 4) / 24.0 + 1e-9);  // next term of 1 - cos
    EXPECT_NEAR(r.bias[1], num / den, 1e-12);
    if (dth == 0.3) {
      EXPECT_GT(r.bias[0] - beta[0], 90.0);  // the paper's ~100 m: not "fixed"
    }
  }
}

TEST(TaylorLs, ZeroBearingBiasIsExact) {
  const auto rows =
      test::noise_free(test::straight_path({2000.0, 2000.0}, {0.0, 0.0}, 5), Bias(15.0, 0.0));
  const BiasEstimate r = estimate_taylor(rows, kPaperNoise);
  EXPECT_NEAR(r.bias[0], 15.0, 1e-9);
  EXPECT_NEAR(r.bias[1], 0.0, 1e-15);
}

TEST(TaylorLs, RecursiveEqualsBatchAndSingleStepWorks) {
  const auto rows =
      test::noise_free(test::straight_path({-3000.0, 10.0}, {0.0, -2.0}, 20), Bias(5.0, 0.1));
  RecursiveTaylor recursive(kPaperNoise);
  const BiasEstimate first = recursive.update(rows[0]);
  EXPECT_EQ(first.status, Status::converged);
  EXPECT_VEC_NEAR(first.bias, estimate_taylor(std::span(rows.data(), 1), kPaperNoise).bias, 0.0);
  BiasEstimate last;
  for (std::size_t k = 1; k < rows.size(); ++k) last = recursive.update(rows[k]);
  EXPECT_VEC_NEAR(last.bias, estimate_taylor(rows, kPaperNoise).bias, 1e-12);
}

TEST(TaylorLs, CovarianceIsTheSandwich) {
  const auto rows =
      test::noise_free(test::straight_path({2000.0, 0.0}, {0.0, 0.0}, 4), Bias(0.0, 0.0));
  const BiasEstimate r = estimate_taylor(rows, kPaperNoise);
  EXPECT_NEAR(r.covariance(0, 0), 101.0 / 4.0, 1e-12);
  const double r2 = 2000.0 * 2000.0;
  EXPECT_NEAR(r.covariance(1, 1), (r2 * 1e-4 + 100.0) / (4.0 * r2), 1e-15);
}

// DESIGN G8: the fit is B1's residual d - H beta at the estimate, whitened in
// the beam frame by the same noise as the covariance (s_r^2 + s_g^2 along
// u, r^2 s_th^2 + s_g^2 along u'), written out row by row here.
TEST(TaylorLs, FitIsTheWhitenedResidualOfB1) {
  const SensorNoise noise{1.0, 0.01, 10.0};
  const auto rows = test::noisy(test::straight_path({3000.0, 500.0}, {-40.0, 20.0}, 50),
                                Bias(15.0, 0.3), noise, 4);
  const BiasEstimate r = estimate_taylor(rows, noise);
  double cost = 0.0;
  for (const Observation& obs : rows) {
    const Eigen::Vector2d u = unit(obs.bearing_rad), u_perp = unit_normal(obs.bearing_rad);
    const Eigen::Vector2d d = obs.range_m * u - obs.gps_m;
    const Eigen::Vector2d e = d - u * r.bias[0] - obs.range_m * u_perp * r.bias[1];
    const double g2 = noise.sigma_gps_m * noise.sigma_gps_m;
    cost +=
        u.dot(e) * u.dot(e) / (noise.sigma_range_m * noise.sigma_range_m + g2) +
        u_perp.dot(e) * u_perp.dot(e) /
            (obs.range_m * obs.range_m * noise.sigma_bearing_rad * noise.sigma_bearing_rad + g2);
  }
  EXPECT_NEAR(r.final_cost, cost, 1e-8 * cost);
  EXPECT_EQ(r.fit.degrees_of_freedom, 2.0 * 50 - 2.0);
  // The moving target's linearisation error (r dth^2 / 2 changes with r) is
  // far beyond the noise: the baseline's fit is poor, as its answer is off.
  EXPECT_EQ(r.status, Status::poor_fit);
  // Without a bearing bias the linearisation is exact and the fit passes.
  const auto exact = test::noisy(test::straight_path({3000.0, 500.0}, {-40.0, 20.0}, 50),
                                 Bias(15.0, 0.0), noise, 4);
  EXPECT_EQ(estimate_taylor(exact, noise).status, Status::converged);
}

}  // namespace
}  // namespace biasreg::est
