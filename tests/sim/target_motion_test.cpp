#include "sim/target_motion.hpp"

#include <cmath>
#include <numbers>

#include "sim/trial_generator.hpp"
#include "test_helpers.hpp"

namespace biasreg::sim {
namespace {

TEST(TargetMotion, StationaryStaysPut) {
  TargetMotion m{MotionKind::stationary, {2000.0, 2000.0}};
  EXPECT_VEC_NEAR(m.position_at(0.0), Eigen::Vector2d(2000.0, 2000.0), 0.0);
  EXPECT_VEC_NEAR(m.position_at(49.0), Eigen::Vector2d(2000.0, 2000.0), 0.0);
}

TEST(TargetMotion, ConstantVelocityIsLinear) {
  TargetMotion m{MotionKind::constant_velocity, {3000.0, 500.0}, {-40.0, 20.0}};
  EXPECT_VEC_NEAR(m.position_at(10.0), Eigen::Vector2d(2600.0, 700.0), 1e-12);
}

// DESIGN S1 as written: x0 + (v/w)(sin h - sin h0), y0 - (v/w)(cos h - cos h0).
TEST(TargetMotion, ConstantTurnMatchesS1) {
  TargetMotion m{MotionKind::constant_turn, {2500.0, 2500.0},
                 Eigen::Vector2d::Zero(),   30.0,
                 std::numbers::pi,          0.05};
  for (double t : {0.0, 1.0, 17.0, 49.0}) {
    const double h = std::numbers::pi + 0.05 * t;
    const Eigen::Vector2d expected(
        2500.0 + 30.0 / 0.05 * (std::sin(h) - std::sin(std::numbers::pi)),
        2500.0 - 30.0 / 0.05 * (std::cos(h) - std::cos(std::numbers::pi)));
    EXPECT_VEC_NEAR(m.position_at(t), expected, 1e-9);
  }
}

TEST(TargetMotion, ConstantTurnKeepsSpeedAndRadius) {
  TargetMotion m{MotionKind::constant_turn, {0.0, 0.0}, Eigen::Vector2d::Zero(), 30.0, 0.4, 0.05};
  const double dt = 1e-4;
  const double speed = (m.position_at(10.0 + dt) - m.position_at(10.0 - dt)).norm() / (2 * dt);
  EXPECT_NEAR(speed, 30.0, 1e-5);
  // Centre of the turn: p0 + (v/w) u'(h0); every point is v/w from it.
  const Eigen::Vector2d centre = 30.0 / 0.05 * Eigen::Vector2d(-std::sin(0.4), std::cos(0.4));
  EXPECT_NEAR((m.position_at(33.0) - centre).norm(), 600.0, 1e-9);
}

TEST(TargetMotion, ZeroTurnRateFallsBackToConstantVelocity) {
  TargetMotion ct{
      MotionKind::constant_turn, {100.0, -50.0}, Eigen::Vector2d::Zero(), 30.0, 0.7, 0.0};
  TargetMotion cv{MotionKind::constant_velocity,
                  {100.0, -50.0},
                  30.0 * Eigen::Vector2d(std::cos(0.7), std::sin(0.7))};
  EXPECT_VEC_NEAR(ct.position_at(20.0), cv.position_at(20.0), 1e-9);
  // A tiny turn rate is continuous with w = 0 (no cancellation in v/w).
  ct.turn_rate_radps = 1e-12;
  EXPECT_VEC_NEAR(ct.position_at(20.0), cv.position_at(20.0), 1e-6);
}

TEST(TargetMotion, FirstSampleIsAtTimeZero) {
  EXPECT_DOUBLE_EQ(step_time(1, 1.0), 0.0);
  EXPECT_DOUBLE_EQ(step_time(50, 0.5), 24.5);
  TargetMotion m{MotionKind::constant_velocity, {3000.0, 500.0}, {-40.0, 20.0}};
  const auto truth = make_truth(m, 50, 1.0);
  ASSERT_EQ(truth.size(), 50u);
  EXPECT_VEC_NEAR(truth.front().position_m, Eigen::Vector2d(3000.0, 500.0), 0.0);
  EXPECT_NEAR(truth.back().time_s, 49.0, 0.0);
  EXPECT_NEAR(truth[3].range_m, truth[3].position_m.norm(), 1e-12);
}

TEST(TargetMotion, ParsesMotionNames) {
  MotionKind kind;
  EXPECT_TRUE(parse_motion_kind("constant-turn", kind));
  EXPECT_EQ(kind, MotionKind::constant_turn);
  EXPECT_FALSE(parse_motion_kind("spiral", kind));
}

}  // namespace
}  // namespace biasreg::sim
