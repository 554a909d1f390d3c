// DESIGN D6: the robust losses, their weights and options.
#include "estimators/robust_loss.hpp"

#include <cmath>

#include "test_helpers.hpp"

namespace biasreg::est {
namespace {

// rho(s) is s within the scale, continuous with a continuous slope at c^2,
// and its weight is rho'(s) (central differences), decreasing beyond c^2.
TEST(RobustLoss, WeightIsTheLossSlope) {
  for (LossKind kind : {LossKind::squared, LossKind::huber, LossKind::cauchy}) {
    RobustLoss loss;
    loss.kind = kind;
    loss.scale = 2.0;
    for (double s : {0.01, 0.5, 3.9, 4.0, 4.1, 10.0, 400.0, 1e6}) {
      const double h = 1e-6 * s;
      const double slope = (loss.rho(s + h) - loss.rho(s - h)) / (2.0 * h);
      EXPECT_NEAR(loss.weight(s), slope, 1e-6) << to_string(kind) << " s " << s;
      EXPECT_LE(loss.rho(s), s * (1.0 + 1e-15)) << to_string(kind);
    }
  }
  RobustLoss huber;
  huber.kind = LossKind::huber;
  huber.scale = 2.0;
  EXPECT_EQ(huber.rho(3.0), 3.0);
  EXPECT_EQ(huber.weight(3.0), 1.0);
  EXPECT_DOUBLE_EQ(huber.rho(16.0), 2.0 * 2.0 * 4.0 - 4.0);
  EXPECT_DOUBLE_EQ(huber.weight(16.0), 0.5);
  RobustLoss cauchy;
  cauchy.kind = LossKind::cauchy;
  cauchy.scale = 2.0;
  EXPECT_DOUBLE_EQ(cauchy.rho(4.0), 4.0 * std::log(2.0));
  EXPECT_DOUBLE_EQ(cauchy.weight(4.0), 0.5);
}

TEST(RobustLoss, GateIsASquaredNormBound) {
  RobustLoss loss;
  loss.kind = LossKind::huber;
  EXPECT_FALSE(loss.beyond_gate(1e9)) << "no gate by default in the struct";
  loss.gate_sigma = 5.0;
  EXPECT_FALSE(loss.beyond_gate(25.0));
  EXPECT_TRUE(loss.beyond_gate(25.0001));
  EXPECT_TRUE(loss.beyond_gate(std::nan("")));
  EXPECT_TRUE(RobustLoss::plausible_drops(20, 100));
  EXPECT_FALSE(RobustLoss::plausible_drops(21, 100));
}

TEST(RobustLoss, NamesRoundTrip) {
  for (LossKind kind : {LossKind::squared, LossKind::huber, LossKind::cauchy}) {
    LossKind parsed = LossKind::squared;
    ASSERT_TRUE(parse_loss_kind(to_string(kind), parsed));
    EXPECT_EQ(parsed, kind);
  }
  LossKind parsed;
  EXPECT_FALSE(parse_loss_kind("l1", parsed));
}

}  // namespace
}  // namespace biasreg::est
