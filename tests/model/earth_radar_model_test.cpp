#include "model/earth_radar_model.hpp"

#include <cmath>
#include <numbers>

#include "test_helpers.hpp"

namespace biasreg::model {
namespace {

const EarthFrame kFrame(45.8, 16.0);
const SiteFrame kSite({45.55, 15.7, 420.0});

EarthTrack track(MotionKind kind) {
  EarthTrack t;
  t.kind = kind;
  t.height_m = 9500.0;
  t.climb_mps = 7.5;
  switch (kind) {
    case MotionKind::stationary:
      t.theta.head<2>() << 21000.0, -14000.0;
      t.climb_mps = 0.0;
      break;
    case MotionKind::constant_velocity:
      t.theta.head<4>() << -35000.0, 60000.0, 180.0, -95.0;
      break;
    case MotionKind::constant_turn:
      t.theta.head<5>() << 42000.0, 18000.0, 210.0, 2.1, 0.02;
      break;
  }
  return t;
}

// The pieces by their definitions: the target at the measured time on the
// earth, seen from the site, the biases applied as DESIGN A3 writes them.
TEST(EarthRadarModel, IsTheGeometryAtTheMeasuredTime) {
  const EarthTrack cv = track(MotionKind::constant_velocity);
  const RadarBiases b(35.0, 0.002, 2e-4, 0.8);
  const double stamp = 40.0, t = stamp - b[3];
  const Eigen::Vector3d p = kFrame.ecef_at(motion_position(cv.kind, cv.theta, t),
                                           cv.height_m + cv.climb_mps * t);
  const Eigen::Vector2d za = kSite.slant_azimuth(p);
  const EarthReportPrediction h = predict_earth_report(kFrame, kSite, cv, stamp, b);
  EXPECT_NEAR(h.z[0], (1.0 + b[2]) * za[0] + b[0], 1e-8);
  EXPECT_NEAR(h.z[1], za[1] + b[1], 1e-14);
  EXPECT_NEAR(h.z[2], cv.height_m + cv.climb_mps * t, 1e-9);
}

// An azimuth a hair's breadth west of north, -1 ulp, is 2 pi - 1 ulp, which
// rounds to 2 pi: it is reported as 0, inside [0, 2 pi).
TEST(EarthRadarModel, AnAzimuthRoundingToTwoPiIsNorth) {
  EarthTrack east_of_north;
  east_of_north.height_m = 8000.0;
  east_of_north.theta.head<2>() = kFrame.plane_of(46.2, 15.7001);
  const Eigen::Vector3d p = kFrame.ecef_at(east_of_north.theta.head<2>(), 8000.0);
  const double az = kSite.slant_azimuth(p)[1];
  ASSERT_GT(az, 0.0);
  ASSERT_LT(az, 0.01);
  const double bias = -std::nextafter(az, 1.0);  // az + bias = -1 ulp of az
  const double z = predict_earth_report(kFrame, kSite, east_of_north, 0.0,
                                        RadarBiases(0, bias, 0, 0)).z[1];
  EXPECT_GE(z, 0.0);
  EXPECT_LT(z, 2.0 * std::numbers::pi);
}

// Azimuths stay in [0, 2 pi) however the bias carries them past north.
TEST(EarthRadarModel, AzimuthWrapsClockwiseFromNorth) {
  EarthTrack north;
  north.height_m = 8000.0;
  north.theta.head<2>() = kFrame.plane_of(46.2, 15.7);  // due north of the site
  const double az = predict_earth_report(kFrame, kSite, north, 0.0, RadarBiases::Zero()).z[1];
  EXPECT_NEAR(std::remainder(az, 2.0 * std::numbers::pi), 0.0, 2e-3);
  for (double bias : {-0.01, 0.01, 2.0 * std::numbers::pi - 0.001}) {
    const double z = predict_earth_report(kFrame, kSite, north, 0.0, RadarBiases(0, bias, 0, 0)).z[1];
    EXPECT_GE(z, 0.0);
    EXPECT_LT(z, 2.0 * std::numbers::pi);
    EXPECT_NEAR(std::remainder(z - az - bias, 2.0 * std::numbers::pi), 0.0, 1e-12);
  }
}

// Every Jacobian against central differences: motion parameters, h0 and
// climb, and the four biases (steps of at least 0.1 m, DESIGN A2).
TEST(EarthRadarModel, JacobiansMatchCentralDifferences) {
  const RadarBiases b(35.0, 0.002, 2e-4, 0.8);
  for (MotionKind kind :
       {MotionKind::stationary, MotionKind::constant_velocity, MotionKind::constant_turn}) {
    const EarthTrack base = track(kind);
    const int n = parameter_count(kind);
    Eigen::VectorXd x(n + 2 + kBiasKinds), step(n + 2 + kBiasKinds);
    x << base.theta.head(n), base.height_m, base.climb_mps, b;
    step.head(n).setConstant(1.0);
    if (kind != MotionKind::stationary) step.segment(2, 2).setConstant(0.01);
    if (kind == MotionKind::constant_turn) step.segment(3, 2) << 1e-6, 1e-7;
    step.segment(n, 2) << 1.0, 0.01;
    step.tail(kBiasKinds) << 1.0, 1e-7, 1e-7, 1e-3;
    const auto f = [&](const Eigen::VectorXd& v) -> Eigen::VectorXd {
      EarthTrack t = base;
      t.theta.head(n) = v.head(n);
      t.height_m = v[n];
      t.climb_mps = v[n + 1];
      Eigen::Vector3d z = predict_earth_report(kFrame, kSite, t, 55.0, v.tail(kBiasKinds)).z;
      return z;
    };
    const Eigen::MatrixXd numeric = test::central_difference(f, x, step);
    const EarthReportPrediction h = predict_earth_report(kFrame, kSite, base, 55.0, b);
    Eigen::MatrixXd analytic(3, x.size());
    analytic << h.J_z_theta.leftCols(n), h.J_z_vertical, h.J_z_b;
    // Scaled by the step: the change over one step, to 1e-7 of a metre or
    // 1e-9 rad (rounding of 6.4e6 m coordinates over steps of 1 m).
    for (Eigen::Index c = 0; c < x.size(); ++c) {
      EXPECT_NEAR(analytic(0, c) * step[c], numeric(0, c) * step[c], 1e-7) << "range, column " << c;
      EXPECT_NEAR(analytic(1, c) * step[c], numeric(1, c) * step[c], 1e-11)
          << "azimuth, column " << c;
      EXPECT_NEAR(analytic(2, c) * step[c], numeric(2, c) * step[c], 1e-9)
          << "altitude, column " << c;
    }
    EXPECT_TRUE(h.J_z_theta.rightCols(kMaxPlaneParameters - n).isZero());
  }
}

}  // namespace
}  // namespace biasreg::model
