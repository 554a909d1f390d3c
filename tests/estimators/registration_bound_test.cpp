#include "estimators/registration_bound.hpp"

#include <fmt/format.h>

#include <limits>

#include "estimators/crlb.hpp"
#include "registration_test_helpers.hpp"
#include "test_helpers.hpp"

namespace biasreg::est {
namespace {

Eigen::Vector2d bound_sqrt(const model::RegistrationSetup& setup, double duration_s) {
  const auto schedule = sim::report_schedule(setup, duration_s);
  const Eigen::MatrixXd bound = registration_bound(setup, schedule);
  EXPECT_EQ(bound.rows(), 2);
  return bound.diagonal().cwiseSqrt();
}

// DESIGN G4 on the paper's targets: with the motion model known the bound is
// below C1 for moving targets; the DESIGN values are given to 6 digits.
TEST(RegistrationBound, PaperTargetsMatchTheDesignValues) {
  const Eigen::Vector2d expected[3] = {
      {1.42127, 1.50000e-3}, {1.41110, 1.54021e-3}, {1.41746, 1.49422e-3}};
  for (int target = 0; target < 3; ++target) {
    const Eigen::Vector2d got = bound_sqrt(test::paper_setup(target), test::kPaperDuration);
    EXPECT_NEAR(got[0], expected[target][0], 5e-6 * expected[target][0]) << target;
    EXPECT_NEAR(got[1], expected[target][1], 5e-6 * expected[target][1]) << target;
  }
}

// For the stationary target G4 and C1 are the same bound.
TEST(RegistrationBound, StationaryTargetEqualsC1) {
  const model::RegistrationSetup setup = test::paper_setup(0);
  const Eigen::Vector2d g4 = bound_sqrt(setup, test::kPaperDuration);
  const std::vector<double> ranges(50, std::hypot(2000.0, 2000.0));
  const Eigen::Vector2d c1 = crlb_variance(ranges, {1.0, 0.01, 10.0}).cwiseSqrt();
  EXPECT_NEAR(g4[0], c1[0], 1e-10 * c1[0]);
  EXPECT_NEAR(g4[1], c1[1], 1e-10 * c1[1]);
}

bool names_bias(const model::ParameterLayout& layout, const UnobservableDirection& d,
                model::BiasKind kind) {
  for (int i : d.parameters) {
    if (i < layout.bias_count() && layout.biases()[static_cast<std::size_t>(i)].kind == kind) {
      return true;
    }
  }
  return false;
}

// DESIGN G5's typical cases are refused, and an observable setup is not.
TEST(Observability, TimeBiasWithOnlyStationaryTargets) {
  model::RegistrationSetup setup = test::paper_setup(0);
  setup.radars[0].estimated = {true, true, false, true};
  const auto schedule = sim::report_schedule(setup, test::kPaperDuration);
  const auto found = unobservable_directions(setup, schedule);
  ASSERT_EQ(found.size(), 1u);
  EXPECT_TRUE(names_bias(model::ParameterLayout(setup), found[0], model::BiasKind::time_bias));
}

TEST(Observability, GainAndOffsetWithEveryTargetAtOneRange) {
  model::RegistrationSetup setup = test::paper_setup(0);
  setup.radars[0].estimated = {true, true, true, false};
  const auto schedule = sim::report_schedule(setup, test::kPaperDuration);
  const auto found = unobservable_directions(setup, schedule);
  ASSERT_EQ(found.size(), 1u);
  const model::ParameterLayout layout(setup);
  EXPECT_TRUE(names_bias(layout, found[0], model::BiasKind::range_bias));
  EXPECT_TRUE(names_bias(layout, found[0], model::BiasKind::range_gain));
  // A second target at another range makes them observable.
  setup.targets.push_back({"far", model::MotionKind::stationary, test::motion({9000.0, -4000.0})});
  setup.references[0].targets = {0, 1};
  EXPECT_TRUE(unobservable_directions(setup, sim::report_schedule(setup, 49.0)).empty());
}

// Beyond kDenseObservability unknowns G5 looks at the biases' Schur
// complement: a thousand targets all at one range leave gain and offset
// as one (found, naming both), one more at another range separates them.
TEST(Observability, ManyTargetsAreEliminatedFirst) {
  model::RegistrationSetup setup = test::paper_setup(0);
  setup.radars[0].estimated = {true, true, true, false};
  const double range = std::hypot(2000.0, 2000.0);
  for (int k = 1; k <= 1000; ++k) {
    const double a = 0.001 * k;
    setup.targets.push_back({fmt::format("t{}", k), model::MotionKind::stationary,
                             test::motion({range * std::cos(a), range * std::sin(a)})});
  }
  setup.references[0].targets.clear();
  for (std::size_t j = 0; j < setup.targets.size(); ++j) {
    setup.references[0].targets.push_back(static_cast<int>(j));
  }
  const model::ParameterLayout layout(setup);
  ASSERT_GT(layout.size(), kDenseObservability);
  const auto found = unobservable_directions(setup, sim::report_schedule(setup, 9.0));
  ASSERT_EQ(found.size(), 1u);
  EXPECT_TRUE(names_bias(layout, found[0], model::BiasKind::range_bias));
  EXPECT_TRUE(names_bias(layout, found[0], model::BiasKind::range_gain));
  EXPECT_FALSE(names_bias(layout, found[0], model::BiasKind::bearing_bias));
  EXPECT_LT(found[0].eigenvalue, 1e-9);
  setup.targets.push_back({"far", model::MotionKind::stationary, test::motion({9000.0, -4000.0})});
  setup.references[0].targets.push_back(static_cast<int>(setup.targets.size()) - 1);
  EXPECT_TRUE(unobservable_directions(setup, sim::report_schedule(setup, 9.0)).empty());
}

// The Schur form on a system it cannot eliminate.  Twenty targets the
// reference does not see, at ranges from 3 to 13 km, tell gain from offset
// only through their positions, which the radar alone must fix: eliminated,
// they say nothing and the one referenced target leaves the gain
// unobservable.  A block that is not finite stops the elimination at the first of
// them, and the complement of the target before it alone would call them
// observable.  Nothing can be said: one direction of eigenvalue 0 on
// parameter 0.
TEST(Observability, ATargetBlockNotFiniteLeavesNothingToSay) {
  model::RegistrationSetup setup = test::paper_setup(0);
  setup.radars[0].estimated = {true, true, true, false};
  for (int k = 1; k <= 20; ++k) {
    const double r = 2500.0 + 500.0 * k, a = 0.1 * k;
    setup.targets.push_back({fmt::format("t{}", k), model::MotionKind::stationary,
                             test::motion({r * std::cos(a), r * std::sin(a)})});
  }
  const auto reports = sim::report_schedule(setup, 9.0);
  const RegistrationProblem problem(setup, reports);
  ArrowheadSystem system;
  problem.linearize(problem.layout().pack(setup), system);
  const model::ParameterLayout& layout = problem.layout();
  const auto found = bias_directions(system, layout, kUnobservableEigenvalue);
  const auto dense = unobservable_directions(setup, reports);
  ASSERT_EQ(found.size(), 1u);
  ASSERT_EQ(dense.size(), 1u);
  EXPECT_EQ(found[0].parameters, dense[0].parameters);
  EXPECT_TRUE(names_bias(layout, found[0], model::BiasKind::range_gain));
  EXPECT_LT(found[0].eigenvalue, kUnobservableEigenvalue);
  system.target_target[1](0, 0) = std::numeric_limits<double>::quiet_NaN();
  const auto unknown = bias_directions(system, layout, kUnobservableEigenvalue);
  ASSERT_EQ(unknown.size(), 1u);
  EXPECT_EQ(unknown[0].eigenvalue, 0.0);
  EXPECT_EQ(unknown[0].parameters, std::vector<int>{0});
}

// G5 of an estimator's own information of the biases (polar regression's
// normal matrix): scaled to unit diagonal as G3's.  Range offset and gain
// from two ranges 0.1 m apart (eigenvalue ~3e-10) are not observable (refused,
// naming both), 1 km apart observable; a bias no row touches has
// eigenvalue 0; a matrix not of the biases' size leaves nothing to say.
TEST(Observability, AnEstimatorsOwnInformationIsAskedAsG3s) {
  model::RegistrationSetup setup = test::paper_setup(0);
  setup.radars[0].estimated = {true, true, true, false};
  const model::ParameterLayout layout(setup);
  ASSERT_EQ(layout.bias_count(), 3);
  const int range = layout.bias_index(0, model::BiasKind::range_bias);
  const int bearing = layout.bias_index(0, model::BiasKind::bearing_bias);
  const int gain = layout.bias_index(0, model::BiasKind::range_gain);
  auto information = [&](double apart_m, bool with_bearing) {
    Eigen::MatrixXd N = Eigen::MatrixXd::Zero(3, 3);
    for (const double r : {2828.0, 2828.0 + apart_m}) {
      Eigen::VectorXd a = Eigen::VectorXd::Zero(3);
      a[range] = 1.0;
      a[gain] = r;
      N += a * a.transpose();
    }
    if (with_bearing) N(bearing, bearing) = 1e6;
    return N;
  };
  EXPECT_TRUE(information_directions(information(1000.0, true), layout,
                                     kUnobservableEigenvalue).empty());
  const auto close = information_directions(information(0.1, true), layout,
                                            kUnobservableEigenvalue);
  ASSERT_EQ(close.size(), 1u);
  EXPECT_LT(close[0].eigenvalue, kUnobservableEigenvalue);
  EXPECT_TRUE(names_bias(layout, close[0], model::BiasKind::range_bias));
  EXPECT_TRUE(names_bias(layout, close[0], model::BiasKind::range_gain));
  const auto untouched = information_directions(information(1000.0, false), layout,
                                                kUnobservableEigenvalue);
  ASSERT_EQ(untouched.size(), 1u);
  EXPECT_EQ(untouched[0].eigenvalue, 0.0);
  EXPECT_EQ(untouched[0].parameters, std::vector<int>{bearing});
  const auto unknown =
      information_directions(Eigen::MatrixXd::Identity(2, 2), layout, kUnobservableEigenvalue);
  ASSERT_EQ(unknown.size(), 1u);
  EXPECT_EQ(unknown[0].eigenvalue, 0.0);
}

// G5's threshold, 1e-9 of the unit-diagonal information, where it lies: a
// second target 10 m beyond the first on its bearing separates gain from
// offset barely (smallest eigenvalue ~8e-9: accepted, and G9's weak direction
// below 1e-4); 1 m beyond (~8e-11, the eigenvalue going as the range
// difference squared) it does not: refused, naming both.
TEST(Observability, TheThresholdLiesBetweenBarelyAndNotObservable) {
  for (const double beyond : {10.0, 1.0}) {
    model::RegistrationSetup setup = test::paper_setup(0);
    setup.radars[0].estimated = {true, true, true, false};
    const double scale = 1.0 + beyond / std::hypot(2000.0, 2000.0);
    setup.targets.push_back(
        {"beyond", model::MotionKind::stationary, test::motion({2000.0 * scale, 2000.0 * scale})});
    setup.references[0].targets = {0, 1};
    const auto schedule = sim::report_schedule(setup, test::kPaperDuration);
    const auto weak = unobservable_directions(setup, schedule, 1e-4);
    ASSERT_EQ(weak.size(), 1u) << beyond;
    const auto refused = unobservable_directions(setup, schedule);
    if (beyond == 10.0) {
      EXPECT_GT(weak[0].eigenvalue, 2e-9);
      EXPECT_LT(weak[0].eigenvalue, 3e-8);
      EXPECT_TRUE(refused.empty()) << weak[0].eigenvalue;
    } else {
      EXPECT_LT(weak[0].eigenvalue, 5e-10);
      ASSERT_EQ(refused.size(), 1u) << weak[0].eigenvalue;
      const model::ParameterLayout layout(setup);
      EXPECT_TRUE(names_bias(layout, refused[0], model::BiasKind::range_bias));
      EXPECT_TRUE(names_bias(layout, refused[0], model::BiasKind::range_gain));
    }
  }
}

TEST(Observability, CommonTimeBiasWithoutReference) {
  model::RegistrationSetup setup = test::atc_setup();
  setup.references.clear();
  for (model::RadarSetup& radar : setup.radars) radar.estimated = {false, false, false, true};
  const auto found = unobservable_directions(setup, sim::report_schedule(setup, 240.0));
  ASSERT_EQ(found.size(), 1u);
  // The direction moves both time biases together (the targets absorb it).
  const model::ParameterLayout layout(setup);
  EXPECT_GT(std::abs(found[0].direction[0]), 1e-3);
  EXPECT_GT(found[0].direction[0] * found[0].direction[1], 0.0);
}

TEST(Observability, AtcSetupIsObservable) {
  const model::RegistrationSetup setup = test::atc_setup();
  EXPECT_TRUE(unobservable_directions(setup, sim::report_schedule(setup, 240.0)).empty());
}

}  // namespace
}  // namespace biasreg::est
