#include "estimators/crlb.hpp"

#include <Eigen/Dense>

#include "test_helpers.hpp"

namespace biasreg::est {
namespace {

// Build the Fisher matrix of x = (p_1..p_n, dr, dth) numerically from the
// measurement model z_k = (|p_k| + dr, atan2(p_k) + dth, p_k) with
// R = diag(s_r^2, s_th^2, s_g^2, s_g^2), eliminate the positions by Schur
// complement, and compare the inverse with DESIGN C1.
TEST(Crlb, MatchesSchurComplementOfNumericFisher) {
  const SensorNoise noise{1.5, 0.02, 7.0};
  const std::vector<Eigen::Vector2d> positions = {
      {2000.0, 2000.0}, {150.0, -80.0}, {-3000.0, 5.0}, {40.0, 9000.0}, {-700.0, -700.0}};
  const int n = static_cast<int>(positions.size());
  Eigen::VectorXd x(2 * n + 2);
  for (int k = 0; k < n; ++k) x.segment<2>(2 * k) = positions[k];
  x.tail<2>() << 15.0, 0.3;
  auto model = [n](const Eigen::VectorXd& v) -> Eigen::VectorXd {
    Eigen::VectorXd z(4 * n);
    for (int k = 0; k < n; ++k) {
      const Eigen::Vector2d p = v.segment<2>(2 * k);
      z.segment<4>(4 * k) << test::paper_radar(p, v.tail<2>()), p;
    }
    return z;
  };
  const Eigen::MatrixXd H =
      test::central_difference(model, x, Eigen::VectorXd::Constant(x.size(), 1e-5));
  Eigen::VectorXd r_inv(4 * n);
  for (int k = 0; k < n; ++k) {
    r_inv.segment<4>(4 * k) << 1 / (noise.sigma_range_m * noise.sigma_range_m),
        1 / (noise.sigma_bearing_rad * noise.sigma_bearing_rad),
        1 / (noise.sigma_gps_m * noise.sigma_gps_m), 1 / (noise.sigma_gps_m * noise.sigma_gps_m);
  }
  const Eigen::MatrixXd fisher = H.transpose() * r_inv.asDiagonal() * H;
  const Eigen::MatrixXd Jpp = fisher.topLeftCorner(2 * n, 2 * n);
  const Eigen::MatrixXd Jpb = fisher.topRightCorner(2 * n, 2);
  const Eigen::Matrix2d Jbb = fisher.bottomRightCorner(2, 2);
  const Eigen::Matrix2d schur = Jbb - Jpb.transpose() * Jpp.ldlt().solve(Jpb);
  const Eigen::Matrix2d bound = schur.inverse();

  std::vector<double> ranges;
  for (const auto& p : positions) ranges.push_back(p.norm());
  const Eigen::Vector2d c1 = crlb_variance(ranges, noise);
  EXPECT_NEAR(bound(0, 0), c1[0], 1e-6 * c1[0]);
  EXPECT_NEAR(bound(1, 1), c1[1], 1e-6 * c1[1]);
  EXPECT_NEAR(bound(0, 1), 0.0, 1e-6 * std::sqrt(c1[0] * c1[1]));
}

TEST(Crlb, RunningSumsShrinkLikeOneOverN) {
  const SensorNoise noise{1.0, 0.01, 10.0};
  CrlbAccumulator acc(noise);
  acc.add(3000.0);
  const Eigen::Vector2d one = acc.variance();
  EXPECT_NEAR(one[0], 101.0, 1e-12);
  EXPECT_NEAR(one[1], 1e-4 + 100.0 / 9e6, 1e-15);
  for (int k = 1; k < 50; ++k) acc.add(3000.0);
  EXPECT_VEC_NEAR(acc.variance(), Eigen::Vector2d(one / 50.0), 1e-15);
}

}  // namespace
}  // namespace biasreg::est
