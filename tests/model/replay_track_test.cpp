// docs/DESIGN.md T6: the replayed flight path.
#include "model/replay_track.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <stdexcept>

#include "app/io/trajectory_csv.hpp"
#include "model/registration_setup.hpp"
#include "test_helpers.hpp"

namespace biasreg::model {
namespace {

std::vector<ReplayTrack::Fix> munich(std::size_t every = 1) {
  const std::vector<app::TrajectoryFix> rows =
      app::read_trajectory_csv(BIASREG_TEST_DATA_DIR "/munich_calibration_flight.csv");
  std::vector<ReplayTrack::Fix> fixes;
  for (std::size_t k = 0; k < rows.size(); k += every) {
    fixes.push_back({rows[k].time_s, {rows[k].lat_deg, rows[k].lon_deg, rows[k].altitude_ft * 0.3048}});
  }
  return fixes;
}

// The spline passes through every fix, and its velocity is the derivative
// of its position (central differences).
TEST(ReplayTrack, PassesThroughEveryFixWithItsDerivativeAsVelocity) {
  const std::vector<ReplayTrack::Fix> fixes = munich();
  ASSERT_EQ(fixes.size(), 3060u);
  const ReplayTrack track(fixes);
  for (std::size_t k = 0; k < fixes.size(); k += 7) {
    Eigen::Vector3d p, v;
    track.state(fixes[k].time_s, p, v);
    EXPECT_LT((p - ecef_of(fixes[k].point)).norm(), 1e-6) << k;
  }
  for (const double t : {100.3, 4000.0, 7777.7, 12001.2}) {
    Eigen::Vector3d p, v, a, b, ignored;
    track.state(t, p, v);
    track.state(t - 1e-3, a, ignored);
    track.state(t + 1e-3, b, ignored);
    EXPECT_LT((v - (b - a) / 2e-3).norm(), 1e-4) << t;
  }
}

// What the interpolation adds, on a path known exactly: a turn of 3 deg/s
// at 100 m/s (radius 1.9 km, 9 km up) sampled every 5 s.  A cubic spline's
// error is about 5 / 384 h^4 |p''''| = 5 / 384 5^4 v^4 / R^3 = 0.12 m; the
// test allows 0.3 m between the fixes, away from the natural ends.
TEST(ReplayTrack, InterpolationAddsATenthOfAMetreInATurn) {
  const WorldSetup world{true, 48.35, 11.8};
  const EarthFrame frame = world.frame();
  const double speed = 100.0, rate = 3.0 * std::numbers::pi / 180.0, radius = speed / rate;
  auto at = [&](double t) {
    const Eigen::Vector2d xy(radius * std::cos(rate * t), radius * std::sin(rate * t));
    return frame.geodetic_at(xy, 9000.0);
  };
  std::vector<ReplayTrack::Fix> fixes;
  for (int k = 0; k <= 120; ++k) fixes.push_back({5.0 * k, at(5.0 * k)});
  const ReplayTrack track(fixes);
  double largest = 0.0;
  for (double t = 50.0; t < 550.0; t += 0.7) {
    Eigen::Vector3d p, v;
    track.state(t, p, v);
    largest = std::max(largest, (p - ecef_of(at(t))).norm());
  }
  EXPECT_LT(largest, 0.3);
  EXPECT_GT(largest, 0.01);  // an interpolation, not the path itself
}

// The truth a replayed target gives the simulator: a constant velocity
// through its recorded state, on the centre's plane with height and climb.
TEST(ReplayTrack, TruthMotionIsTheStateAtItsTime) {
  const ReplayTrack track(munich());
  TargetSetup target;
  target.kind = MotionKind::constant_velocity;
  target.replay = std::make_shared<const ReplayTrack>(track);
  const WorldSetup world{true, 48.35, 11.8};
  const EarthFrame frame = world.frame();
  for (const double t : {2000.0, 6000.0}) {
    const TruthMotion m = truth_motion(world, target, t);
    Eigen::Vector3d p, v;
    track.state(t, p, v);
    const Eigen::Vector2d xy = motion_position(m.kind, m.theta, t);
    EXPECT_LT((frame.ecef_at(xy, m.theta[4] + m.theta[5] * t) - p).norm(), 1e-4) << t;
    // One second on, the constant velocity is within the turn's bending.
    Eigen::Vector3d p1, v1;
    track.state(t + 1.0, p1, v1);
    const Eigen::Vector2d xy1 = motion_position(m.kind, m.theta, t + 1.0);
    EXPECT_LT((frame.ecef_at(xy1, m.theta[4] + m.theta[5] * (t + 1.0)) - p1).norm(), 5.0) << t;
  }
}

// The simulator measures a replayed target at its recorded point
// (measure_point): what the sensors' models predict for the constant
// velocity through that state, without the round trip through the plane.
TEST(ReplayTrack, MeasuringThePointIsPredictingItsTruthMotion) {
  const ReplayTrack track(munich());
  TargetSetup target;
  target.kind = MotionKind::constant_velocity;
  target.replay = std::make_shared<const ReplayTrack>(track);
  RegistrationSetup setup;
  setup.world = {true, 48.35, 11.8};
  RadarSetup radar;
  radar.name = "ssr";
  radar.site = {48.1, 11.2, 600.0};
  radar.reports_altitude = true;
  radar.sigma_altitude_m = 8.0;
  radar.biases << 40.0, 0.002, 1e-4, 0.0;
  setup.radars.push_back(radar);
  ReferenceSetup reference;
  reference.name = "adsb";
  setup.references.push_back(reference);
  setup.targets.push_back(target);
  const Sensors sensors(setup);
  for (const double t : {1500.0, 7000.0, 12000.0}) {
    Eigen::Vector3d p, v;
    track.state(t, p, v);
    const TruthMotion m = truth_motion(setup.world, target, t);
    for (int sensor = 0; sensor < 2; ++sensor) {
      const RadarBiases& b = sensor == 0 ? radar.biases : RadarBiases::Zero();
      const Measurement direct = sensors[sensor].measure_point(p, geodetic_of(p), b);
      const Measurement through = sensors[sensor].predict(m.kind, m.theta, t, b);
      ASSERT_EQ(direct.size(), 3);
      EXPECT_NEAR(direct[0], through[0], 1e-4) << sensor << " " << t;
      EXPECT_NEAR(direct[1], through[1], sensor == 0 ? 1e-10 : 1e-4) << sensor << " " << t;
      EXPECT_NEAR(direct[2], through[2], 1e-4) << sensor << " " << t;
    }
  }
  // The plane's sensors have no point on the earth to measure.
  RegistrationSetup plane = setup;
  plane.world = {};
  plane.radars[0].site_m = Eigen::Vector2d(1e3, 2e3);
  const Sensors flat(plane);
  EXPECT_THROW(flat[0].measure_point(Eigen::Vector3d::Zero(), {}, RadarBiases::Zero()),
               std::logic_error);
}

}  // namespace
}  // namespace biasreg::model
