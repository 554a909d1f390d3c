// docs/DESIGN.md T5: trajectory ML on tracks cut into segments.
#include <gtest/gtest.h>

#include <cmath>

#include "estimators/trajectory_ml.hpp"
#include "registration_test_helpers.hpp"
#include "sim/registration_world.hpp"

namespace biasreg::est {
namespace {

// A turn-free air-traffic case: both aircraft fly straight, ADS-B on one.
model::RegistrationSetup straight_setup() {
  model::RegistrationSetup setup = test::atc_setup();
  setup.targets[1] = {"a2", model::MotionKind::constant_velocity,
                      test::motion({-10000.0, 30000.0, 170.0, -90.0})};
  for (model::RadarSetup& r : setup.radars) r.estimated = {true, true, false, false};
  return setup;
}

TEST(Segmentation, EachSegmentHoldsItsTargetsReportsOfItsWindow) {
  const model::RegistrationSetup truth = straight_setup();
  const auto schedule = sim::report_schedule(truth, 240.0);
  const model::Segmentation cut = model::segmented(truth, schedule, 50.0);
  // Three targets over [0, 240]: windows 0..4 each.
  ASSERT_EQ(cut.setup.targets.size(), 15u);
  ASSERT_EQ(cut.reports.size(), schedule.size());
  for (std::size_t k = 0; k < schedule.size(); ++k) {
    const int segment = cut.reports[k].target;
    EXPECT_EQ(cut.target_of[static_cast<std::size_t>(segment)], schedule[k].target);
    const std::string& name = cut.setup.targets[static_cast<std::size_t>(segment)].name;
    const long window = static_cast<long>(std::floor(schedule[k].time_s / 50.0));
    EXPECT_EQ(name, truth.targets[static_cast<std::size_t>(schedule[k].target)].name + "#" +
                        std::to_string(window));
    EXPECT_EQ(cut.reports[k].value, schedule[k].value);
  }
  // The reference reports the segments of its targets.
  EXPECT_EQ(cut.setup.references[0].targets.size(), 10u);
}

// A segment as long as the run is the one model: the same biases to the bit.
TEST(TrajectoryMlSegments, OneSegmentIsTheWholeTrack) {
  const model::RegistrationSetup truth = straight_setup();
  const auto schedule = sim::report_schedule(truth, 240.0);
  std::vector<model::Report> reports(schedule.size());
  sim::generate_reports(truth, schedule, 21, 0, 0, reports);
  const model::RegistrationSetup known = model::known_to_estimators(truth);
  TrajectoryMlOptions whole, cut;
  cut.segment_s = 1000.0;
  const RegistrationEstimate a = estimate_trajectory_ml(known, reports, whole);
  const RegistrationEstimate b = estimate_trajectory_ml(known, reports, cut);
  ASSERT_EQ(a.summary.status, Status::converged);
  ASSERT_EQ(b.x.size(), 4);
  EXPECT_EQ(a.x.head(4), b.x);
  EXPECT_EQ(a.bias_covariance, b.bias_covariance);
  EXPECT_EQ(a.summary.fit.degrees_of_freedom, b.summary.fit.degrees_of_freedom);
}

// Short segments of a straight track: every segment's own motion costs
// information (wider sigmas), but the estimate stays within 4 of them over
// trials and the fit passes its test.
TEST(TrajectoryMlSegments, ShortSegmentsFindTheBiasesAtWiderSigmas) {
  const model::RegistrationSetup truth = straight_setup();
  const auto schedule = sim::report_schedule(truth, 240.0);
  const model::RegistrationSetup known = model::known_to_estimators(truth);
  const Eigen::Vector4d beta(truth.radars[0].biases[0], truth.radars[0].biases[1],
                             truth.radars[1].biases[0], truth.radars[1].biases[1]);
  TrajectoryMlOptions whole, cut;
  cut.segment_s = 40.0;
  int converged = 0;
  double nees = 0.0;
  constexpr int kTrials = 30;
  for (int trial = 0; trial < kTrials; ++trial) {
    std::vector<model::Report> reports(schedule.size());
    sim::generate_reports(truth, schedule, 22, 0, static_cast<std::uint64_t>(trial), reports);
    const RegistrationEstimate a = estimate_trajectory_ml(known, reports, whole);
    const RegistrationEstimate b = estimate_trajectory_ml(known, reports, cut);
    converged += b.summary.status == Status::converged ? 1 : 0;
    ASSERT_EQ(b.bias_covariance.rows(), 4);
    const Eigen::Vector4d error = b.x - beta;
    nees += error.dot(b.bias_covariance.ldlt().solve(error)) / kTrials;
    for (int i = 0; i < 4; ++i) {
      EXPECT_GE(b.bias_covariance(i, i), a.bias_covariance(i, i) * (1.0 - 1e-9)) << i;
      EXPECT_LT(std::abs(error[i]), 4.0 * std::sqrt(b.bias_covariance(i, i))) << trial << " " << i;
    }
  }
  // Most fits pass G8 at its 1 % level; the mean NEES of 4 dimensions over 30
  // trials has a standard deviation sqrt(8 / 30) = 0.52.
  EXPECT_GE(converged, kTrials - 3);
  EXPECT_NEAR(nees, 4.0, 4 * 0.52);
}

// The air-traffic case with range and bearing biases estimated, its second
// aircraft turning at `turn_rate` (rad/s, at 200 m/s); the estimators told
// the truth's motions, or every track a constant velocity.
struct TurningCase {
  model::RegistrationSetup truth;
  std::vector<model::Report> schedule;
  model::RegistrationSetup true_model, straight;
  explicit TurningCase(double turn_rate) : truth(test::atc_setup()) {
    truth.targets[1].theta[4] = turn_rate;
    for (model::RadarSetup& r : truth.radars) r.estimated = {true, true, false, false};
    schedule = sim::report_schedule(truth, 240.0);
    true_model = model::known_to_estimators(truth);
    straight = true_model;
    for (model::TargetSetup& t : straight.targets) t.kind = model::MotionKind::constant_velocity;
  }
};

// T5's cuts: one aircraft of three turns (0.01 rad/s at 200 m/s, 2 m/s^2),
// which 120 s constant-velocity segments bend by 2.4 km (a T^2 / 12).  Uncut, the
// fit fails G8 in every trial (cost ~1000 times its degrees of freedom);
// with the cuts (the default min_segment_s of 5 s) the turning aircraft's
// segments are halved down to 7.5 s, and the fit passes as often as the
// true model's (its turn, one motion for the track) does, give or take the
// trial where the true model is itself at the edge of its test (the 7.5 s
// segments leave a few metres of bend); every bias within 4 sigmas.
TEST(TrajectoryMlSegments, MisfitSegmentsAreHalvedUntilTheFitPasses) {
  const TurningCase turning(0.01);
  const auto& [truth, schedule, true_model, straight] = turning;
  const Eigen::Vector4d beta(truth.radars[0].biases[0], truth.radars[0].biases[1],
                             truth.radars[1].biases[0], truth.radars[1].biases[1]);
  TrajectoryMlOptions uncut, cut;
  uncut.segment_s = cut.segment_s = 120.0;
  uncut.min_segment_s = 0.0;
  constexpr int kTrials = 10;
  int passed_true = 0, passed_cut = 0;
  for (std::uint64_t trial = 0; trial < kTrials; ++trial) {
    std::vector<model::Report> reports(schedule.size());
    sim::generate_reports(truth, schedule, 23, 0, trial, reports);
    const RegistrationEstimate a = estimate_trajectory_ml(straight, reports, uncut);
    EXPECT_EQ(a.summary.status, Status::poor_fit) << trial;
    EXPECT_EQ(a.segments, 9) << trial;  // windows 0, 1 and the stamp 240 s
    const RegistrationEstimate b = estimate_trajectory_ml(straight, reports, cut);
    // Cut, but not every track to the least (3 tracks of 33 windows of 7.5 s).
    EXPECT_GT(b.segments, 9) << trial;
    EXPECT_LT(b.segments, 3 * 33) << trial;
    for (int i = 0; i < 4; ++i) {
      EXPECT_LT(std::abs(b.x[i] - beta[i]), 4.0 * std::sqrt(b.bias_covariance(i, i)))
          << trial << " " << i;
    }
    passed_cut += b.summary.status == Status::converged ? 1 : 0;
    const RegistrationEstimate c = estimate_trajectory_ml(true_model, reports, {});
    passed_true += c.summary.status == Status::converged ? 1 : 0;
  }
  EXPECT_GE(passed_true, kTrials - 1);
  EXPECT_GE(passed_cut, passed_true - 1);
}

// A gentle turn (0.002 rad/s at 200 m/s, 0.4 m/s^2) bends 120 s segments by
// 480 m but is spread so thin over its halves that no single one fails its
// test while the whole fit still fails G8: the track's segments together
// fail theirs, and all its segments are cut.  The fit then passes where the
// true model's does (10 trials; the true model's own failures at 1e-4 are
// allowed one).
TEST(TrajectoryMlSegments, ABendSpreadThinIsCutByItsTrack) {
  const TurningCase turning(0.002);
  const auto& [truth, schedule, true_model, straight] = turning;
  TrajectoryMlOptions cut;
  cut.segment_s = 120.0;
  int passed_true = 0, passed_cut = 0;
  for (std::uint64_t trial = 0; trial < 10; ++trial) {
    std::vector<model::Report> reports(schedule.size());
    sim::generate_reports(truth, schedule, 23, 0, trial, reports);
    passed_cut += estimate_trajectory_ml(straight, reports, cut).summary.status == Status::converged;
    passed_true += estimate_trajectory_ml(true_model, reports, {}).summary.status == Status::converged;
  }
  EXPECT_GE(passed_true, 9);
  EXPECT_GE(passed_cut, passed_true - 1);
}

// Noise understated 1.5 times on straight tracks fails G8 in every segment;
// halving them lowers the cost by about what the new unknowns absorb, so the
// cut is refused (the F test) and the 120 s segments stand, poor_fit.
TEST(TrajectoryMlSegments, UnderstatedNoiseIsNotCutAway) {
  const model::RegistrationSetup truth = straight_setup();
  const auto schedule = sim::report_schedule(truth, 240.0);
  model::RegistrationSetup known = model::known_to_estimators(truth);
  for (model::RadarSetup& r : known.radars) {
    r.sigma_range_m /= 1.5;
    r.sigma_bearing_rad /= 1.5;
  }
  for (model::ReferenceSetup& reference : known.references) reference.sigma_m /= 1.5;
  TrajectoryMlOptions cut;
  cut.segment_s = 120.0;
  for (std::uint64_t trial = 0; trial < 5; ++trial) {
    std::vector<model::Report> reports(schedule.size());
    sim::generate_reports(truth, schedule, 24, 0, trial, reports);
    const RegistrationEstimate r = estimate_trajectory_ml(known, reports, cut);
    EXPECT_EQ(r.summary.status, Status::poor_fit) << trial;
    EXPECT_EQ(r.segments, 9) << trial;
  }
}

}  // namespace
}  // namespace biasreg::est
