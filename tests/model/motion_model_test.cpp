#include "model/motion_model.hpp"

#include <numbers>

#include "sim/target_motion.hpp"
#include "test_helpers.hpp"

namespace biasreg::model {
namespace {

struct MotionCase {
  const char* name;
  MotionKind kind;
  MotionParameters theta;
};

void PrintTo(const MotionCase& c, std::ostream* os) { *os << c.name; }

MotionParameters params(std::initializer_list<double> values) {
  MotionParameters theta = MotionParameters::Zero();
  int i = 0;
  for (double v : values) theta[i++] = v;
  return theta;
}

class MotionJacobian : public ::testing::TestWithParam<MotionCase> {};

// d p / d theta against central differences, and the velocity against the
// time derivative of the position, at several times.
TEST_P(MotionJacobian, MatchesCentralDifferences) {
  const MotionCase c = GetParam();
  const int n = parameter_count(c.kind);
  for (double t : {0.0, 1.0, 37.5, 240.0}) {
    const MotionState s = evaluate_motion(c.kind, c.theta, t);
    const Eigen::MatrixXd numeric = test::central_difference(
        [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
          MotionParameters theta = c.theta;
          theta.head(n) = x;
          return motion_position(c.kind, theta, t);
        },
        c.theta.head(n), Eigen::VectorXd::Constant(n, 1e-6));
    // Truncation ~ h^2 |p'''| with |p'''| up to v t^3 (turn rate): 1e-12 * 250 * 1.4e7.
    EXPECT_VEC_NEAR(s.J_p_theta.leftCols(n), numeric, 1e-5 * (1.0 + numeric.cwiseAbs().maxCoeff()))
        << "t=" << t;
    EXPECT_TRUE(s.J_p_theta.rightCols(kMaxPlaneParameters - n).isZero()) << "t=" << t;
    const Eigen::Vector2d velocity =
        (motion_position(c.kind, c.theta, t + 1e-4) - motion_position(c.kind, c.theta, t - 1e-4)) /
        2e-4;
    EXPECT_VEC_NEAR(s.velocity_mps, velocity, 1e-6) << "t=" << t;
  }
}

INSTANTIATE_TEST_SUITE_P(
    Kinds, MotionJacobian,
    ::testing::Values(MotionCase{"stationary", MotionKind::stationary, params({2000.0, -300.0})},
                      MotionCase{"constant_velocity", MotionKind::constant_velocity,
                                 params({3000.0, 500.0, -40.0, 20.0})},
                      MotionCase{"constant_turn", MotionKind::constant_turn,
                                 params({2500.0, 2500.0, 30.0, std::numbers::pi, 0.05})},
                      MotionCase{"tiny_turn", MotionKind::constant_turn,
                                 params({-1000.0, 800.0, 220.0, 0.3, 1e-7})},
                      MotionCase{"zero_turn", MotionKind::constant_turn,
                                 params({0.0, 0.0, 150.0, -2.0, 0.0})}),
    [](const auto& test_info) { return std::string(test_info.param.name); });

// A turn rate of 1e-12 rad/s is, to rounding, the straight line at the same
// speed and heading (DESIGN S1: w = 0 must fall back to constant velocity).
TEST(MotionModel, TurnRateZeroIsContinuous) {
  const MotionParameters straight = params({100.0, 200.0, 250.0, 0.7, 0.0});
  MotionParameters nearly = straight;
  nearly[4] = 1e-12;
  for (double t : {1.0, 100.0, 1000.0}) {
    EXPECT_VEC_NEAR(motion_position(MotionKind::constant_turn, nearly, t),
                    motion_position(MotionKind::constant_turn, straight, t), 1e-9 * 250.0 * t);
    const Eigen::Matrix<double, 2, 5> a =
        evaluate_motion(MotionKind::constant_turn, nearly, t).J_p_theta;
    const Eigen::Matrix<double, 2, 5> b =
        evaluate_motion(MotionKind::constant_turn, straight, t).J_p_theta;
    EXPECT_VEC_NEAR(a, b, 1e-9 * (1.0 + b.cwiseAbs().maxCoeff()));
  }
}

// The paper's targets are the same motions, bit for bit.
TEST(MotionModel, PaperTargetsEvaluateThroughTheModel) {
  const sim::TargetMotion ct{
      sim::MotionKind::constant_turn, {2500.0, 2500.0}, {0.0, 0.0}, 30.0, std::numbers::pi, 0.05};
  for (double t : {0.0, 3.0, 49.0}) {
    EXPECT_EQ(ct.position_at(t), motion_position(MotionKind::constant_turn, ct.parameters(), t));
  }
  EXPECT_EQ(parameter_count(MotionKind::constant_velocity), 4);
  EXPECT_EQ(parameter_names(MotionKind::constant_turn)[4], "turn_rate_radps");
}

}  // namespace
}  // namespace biasreg::model
