#include "model/radar_model.hpp"

#include <cmath>

#include "test_helpers.hpp"

namespace biasreg::model {
namespace {

// DESIGN G1 by hand: a target moving at (-100, 50) m/s from (5000, 3000),
// stamped t = 10.5 by a radar 0.5 s late, was at (4000, 3500) when measured;
// seen from the site (1000, -500) that is q = (3000, 4000), |q| = 5000, so
// r = 1.001 x 5000 + 10 = 5015 and th = atan2(4, 3) + 0.01.
TEST(RadarModel, MatchesHandComputedReport) {
  MotionParameters theta = MotionParameters::Zero();
  theta.head<4>() << 5000.0, 3000.0, -100.0, 50.0;
  const RadarBiases b(10.0, 0.01, 1e-3, 0.5);
  const ReportPrediction h =
      predict_report({1000.0, -500.0}, MotionKind::constant_velocity, theta, 10.5, b);
  EXPECT_NEAR(h.z[0], 5015.0, 1e-9);
  EXPECT_NEAR(h.z[1], std::atan2(4.0, 3.0) + 0.01, 1e-15);
  // d r / d tau = -(1 + g) q^T v / |q| = -1.001 (3000 x -100 + 4000 x 50) / 5000 = +20.02.
  EXPECT_NEAR(h.J_z_b(0, 3), 20.02, 1e-9);
  // d r / d g = |q|; d th / d tau = -(q_x v_y - q_y v_x) / |q|^2 = -(150000 + 400000) / 25e6.
  EXPECT_NEAR(h.J_z_b(0, 2), 5000.0, 1e-9);
  EXPECT_NEAR(h.J_z_b(1, 3), -0.022, 1e-15);
}

// The paper's radar (DESIGN S2) is G1 with the site at the origin, g = tau = 0.
TEST(RadarModel, ReducesToThePaperRadar) {
  const RadarPrediction h =
      predict_radar(Eigen::Vector2d::Zero(), {2000.0, 2000.0}, Eigen::Vector2d::Zero(),
                    RadarBiases(15.0, 0.3, 0.0, 0.0));
  EXPECT_DOUBLE_EQ(h.z[0], std::hypot(2000.0, 2000.0) + 15.0);
  EXPECT_DOUBLE_EQ(h.z[1], std::atan2(2000.0, 2000.0) + 0.3);
}

TEST(RadarModel, JacobiansMatchCentralDifferences) {
  const Eigen::Vector2d site(-4000.0, 7000.0);
  for (MotionKind kind :
       {MotionKind::stationary, MotionKind::constant_velocity, MotionKind::constant_turn}) {
    MotionParameters theta;
    theta.setZero();
    theta.head<5>() << 30000.0, 20000.0, -180.0, 40.0, 0.0;
    if (kind == MotionKind::constant_turn) theta.segment<3>(2) << 220.0, 2.5, 0.01;
    const int n = parameter_count(kind);
    const RadarBiases b(40.0, 0.004, 3e-4, 0.8);
    const double stamp = 61.0;
    const ReportPrediction h = predict_report(site, kind, theta, stamp, b);
    const Eigen::MatrixXd J_theta = test::central_difference(
        [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
          MotionParameters t = theta;
          t.head(n) = x;
          return predict_report(site, kind, t, stamp, b).z;
        },
        theta.head(n), Eigen::Matrix<double, 5, 1>(1e-3, 1e-3, 1e-4, 1e-7, 1e-9).head(n));
    const Eigen::MatrixXd J_b = test::central_difference(
        [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
          return predict_report(site, kind, theta, stamp, RadarBiases(x)).z;
        },
        b, Eigen::Vector4d(1e-3, 1e-7, 1e-9, 1e-5));
    EXPECT_VEC_NEAR(h.J_z_theta.leftCols(n), J_theta, 1e-6 * (1.0 + J_theta.cwiseAbs().maxCoeff()))
        << to_string(kind);
    EXPECT_VEC_NEAR(h.J_z_b, J_b, 1e-6 * (1.0 + J_b.cwiseAbs().maxCoeff())) << to_string(kind);
  }
}

TEST(RadarModel, BiasNamesRoundTrip) {
  for (int k = 0; k < kBiasKinds; ++k) {
    BiasKind kind;
    ASSERT_TRUE(parse_bias_kind(kBiasNames[static_cast<std::size_t>(k)], kind));
    EXPECT_EQ(static_cast<int>(kind), k);
  }
  BiasKind kind;
  EXPECT_FALSE(parse_bias_kind("gain", kind));
}

}  // namespace
}  // namespace biasreg::model
