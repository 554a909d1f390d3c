// The earth's sensors behind the seam (DESIGN A2-A4): every Jacobian of
// predict against central differences for each motion and sensor kind, the
// value alone the same bits, a PSR's missing altitude row zero, locate and
// the layout's height and climb.
#include <cmath>
#include <memory>

#include "model/earth_radar_model.hpp"
#include "model/registration_setup.hpp"
#include "model/sensor_model.hpp"
#include "test_helpers.hpp"

namespace biasreg::model {
namespace {

const EarthFrame kFrame(45.8, 16.0);
const Geodetic kSite{45.9, 15.96, 1030.0};

struct EarthCase {
  const char* name;
  std::unique_ptr<SensorModel> model;
  RadarBiases biases;
};

std::vector<EarthCase> earth_cases() {
  std::vector<EarthCase> all;
  all.push_back({"ssr", std::make_unique<EarthRadarModel>(kFrame, kSite, 40.0, 1e-3, true, 10.0),
                 RadarBiases(60.0, 0.0017, 3e-4, 0.5)});
  all.push_back({"psr", std::make_unique<EarthRadarModel>(kFrame, kSite, 40.0, 1e-3, false, 0.0),
                 RadarBiases(-30.0, -0.002, -1e-4, -0.2)});
  all.push_back({"reference", std::make_unique<EarthReferenceModel>(kFrame, 15.0, 10.0),
                 RadarBiases::Zero()});
  return all;
}

struct Track {
  MotionKind kind;
  MotionParameters theta;
};

std::vector<Track> tracks() {
  MotionParameters still = MotionParameters::Zero(), line = still, turn = still;
  still.head<3>() << 30000.0, -42000.0, 8000.0;
  line.head<6>() << -60000.0, 20000.0, 200.0, -30.0, 9000.0, 5.0;
  turn << -20000.0, -60000.0, 220.0, 1.05, -0.0035, 10500.0, -3.0;
  return {{MotionKind::stationary, still},
          {MotionKind::constant_velocity, line},
          {MotionKind::constant_turn, turn}};
}

// Steps of 1 m for lengths (DESIGN A2: ECEF is 6.4e6 m), small ones for
// angles, rates and the gain.
Eigen::VectorXd steps(MotionKind kind) {
  const int n = parameter_count(kind) + vertical_parameter_count(kind);
  Eigen::VectorXd h = Eigen::VectorXd::Constant(n, 1.0);
  if (kind == MotionKind::constant_velocity) h.segment<2>(2).setConstant(1e-2);
  if (kind == MotionKind::constant_turn) h.segment<3>(2) << 1e-2, 1e-6, 1e-8;
  if (kind != MotionKind::stationary) h[n - 1] = 1e-2;  // the climb
  return h;
}

void expect_columns_near(const Eigen::MatrixXd& analytic, const Eigen::MatrixXd& numeric,
                         const std::string& what) {
  ASSERT_EQ(analytic.cols(), numeric.cols());
  for (Eigen::Index c = 0; c < numeric.cols(); ++c) {
    EXPECT_VEC_NEAR(analytic.col(c), numeric.col(c),
                    2e-6 * (1e-3 + numeric.col(c).cwiseAbs().maxCoeff()))
        << what << " column " << c;
  }
}

TEST(EarthSensorModel, PredictJacobiansMatchCentralDifferences) {
  for (const EarthCase& c : earth_cases()) {
    for (const Track& track : tracks()) {
      const SensorModel& model = *c.model;
      const std::string what = std::string(c.name) + " " + std::string(to_string(track.kind));
      const int n = parameter_count(track.kind) + vertical_parameter_count(track.kind);
      const double stamp = 37.5;
      MotionJacobian J_theta;
      BiasJacobian J_b;
      const Measurement h = model.predict(track.kind, track.theta, stamp, c.biases, &J_theta, &J_b);
      ASSERT_EQ(h.size(), model.dimension()) << what;
      const Measurement alone = model.predict(track.kind, track.theta, stamp, c.biases);
      for (int i = 0; i < model.dimension(); ++i) EXPECT_EQ(alone[i], h[i]) << what;

      const Eigen::MatrixXd numeric_theta = test::central_difference(
          [&](const Eigen::VectorXd& y) -> Eigen::VectorXd {
            MotionParameters theta = track.theta;
            theta.head(n) = y;
            return model.predict(track.kind, theta, stamp, c.biases);
          },
          track.theta.head(n), steps(track.kind));
      expect_columns_near(J_theta.topLeftCorner(model.dimension(), n), numeric_theta, what);
      EXPECT_TRUE(J_theta.rightCols(kMaxMotionParameters - n).isZero(0.0)) << what;

      const Eigen::MatrixXd numeric_b = test::central_difference(
          [&](const Eigen::VectorXd& y) -> Eigen::VectorXd {
            return model.predict(track.kind, track.theta, stamp, RadarBiases(y));
          },
          Eigen::VectorXd(c.biases), Eigen::Vector4d(1e-2, 1e-8, 1e-8, 1e-4));
      expect_columns_near(J_b.topRows(model.dimension()), numeric_b, what);
      EXPECT_TRUE(J_theta.bottomRows(kJacobianRows - model.dimension()).isZero(0.0)) << what;
      EXPECT_TRUE(J_b.bottomRows(kJacobianRows - model.dimension()).isZero(0.0)) << what;
    }
  }
}

// The SSR's report is predict_earth_report's (slant range, azimuth from
// north, altitude); the PSR's the same without the altitude; the fix the
// track's plane point and height.
TEST(EarthSensorModel, ReportsAreTheEarthModelsMeasurement) {
  const auto all = earth_cases();
  const Track track = tracks()[2];
  const EarthTrack earth{track.kind, track.theta, track.theta[5], track.theta[6]};
  const EarthReportPrediction p =
      predict_earth_report(kFrame, SiteFrame(kSite), earth, 20.0, all[0].biases);
  const Measurement ssr = all[0].model->predict(track.kind, track.theta, 20.0, all[0].biases);
  ASSERT_EQ(ssr.size(), 3);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(ssr[i], p.z[i]);
  const Measurement psr = all[1].model->predict(track.kind, track.theta, 20.0, all[0].biases);
  ASSERT_EQ(psr.size(), 2);
  EXPECT_EQ(psr[0], p.z[0]);
  const Measurement fix = all[2].model->predict(track.kind, track.theta, 20.0, all[2].biases);
  ASSERT_EQ(fix.size(), 3);
  EXPECT_VEC_NEAR(fix.head<2>(), motion_position(track.kind, track.theta, 20.0), 0.0);
  EXPECT_DOUBLE_EQ(fix[2], 10500.0 - 3.0 * 20.0);
  EXPECT_EQ(all[0].model->angle_sense(), -1.0);  // the azimuth turns clockwise
}

// An SSR's noise-free plot, biases removed, goes back to its target's plane
// point (the ray ends at the reported altitude), the altitude its height.
TEST(EarthSensorModel, LocateInvertsAnSsrPlot) {
  const auto all = earth_cases();
  const SensorModel& ssr = *all[0].model;
  for (const Track& track : tracks()) {
    const Measurement z = ssr.predict(track.kind, track.theta, 12.0, all[0].biases);
    const double t = ssr.measured_time(12.0, all[0].biases);
    EXPECT_VEC_NEAR(ssr.locate(z, all[0].biases), motion_position(track.kind, track.theta, t),
                    1e-3)
        << to_string(track.kind);
    ASSERT_TRUE(ssr.located_height(z).has_value());
    EXPECT_EQ(*ssr.located_height(z), z[2]);
  }
  EXPECT_FALSE(all[1].model->located_height(Eigen::Vector2d(5e4, 1.0)).has_value());
}

// The filters' view (DESIGN A5): `measure` at the track's place and rate at
// the measured time (x, y, height) is `predict`, its Jacobians against
// central differences (the time bias's column through the rate).
TEST(EarthSensorModel, MeasureAgreesWithPredict) {
  for (const EarthCase& c : earth_cases()) {
    const SensorModel& model = *c.model;
    const Track track = tracks()[1];  // constant velocity, climbing
    const double stamp = 30.0, t = model.measured_time(stamp, c.biases);
    const Place position(track.theta[0] + track.theta[2] * t, track.theta[1] + track.theta[3] * t,
                         track.theta[4] + track.theta[5] * t);
    const Place velocity(track.theta[2], track.theta[3], track.theta[5]);
    PositionJacobian J_p;
    BiasJacobian J_b;
    const Measurement z = model.measure(position, velocity, c.biases, &J_p, &J_b);
    const Measurement h = model.predict(track.kind, track.theta, stamp, c.biases);
    ASSERT_EQ(z.size(), h.size()) << c.name;
    EXPECT_VEC_NEAR(z, h, 1e-6) << c.name;
    const Eigen::MatrixXd numeric = test::central_difference(
        [&](const Eigen::VectorXd& y) -> Eigen::VectorXd {
          return model.measure(Place(y), velocity, c.biases);
        },
        Eigen::VectorXd(position), Eigen::Vector3d::Constant(1.0));
    expect_columns_near(J_p.topRows(model.dimension()), numeric, c.name);
    if (!model.has_biases()) continue;
    // The time bias: the report of the place at t - tau, tau moved.
    const Eigen::MatrixXd numeric_tau = test::central_difference(
        [&](const Eigen::VectorXd& y) -> Eigen::VectorXd {
          RadarBiases b = c.biases;
          b[3] = y[0];
          return model.measure(position - velocity * (y[0] - c.biases[3]), velocity, b);
        },
        Eigen::VectorXd::Constant(1, c.biases[3]), Eigen::VectorXd::Constant(1, 1e-4));
    expect_columns_near(J_b.col(3).head(model.dimension()), numeric_tau, c.name);
  }
}

// On the earth a target's parameters gain its height (and a moving one's
// climb), named so; the sensors are the earth's, an SSR of 3 rows, a PSR of 2.
TEST(EarthSensorModel, EarthSetupHasHeightsAndEarthSensors) {
  RegistrationSetup setup;
  setup.world = {true, 45.8, 16.0};
  RadarSetup ssr, psr;
  ssr.name = "ssr";
  ssr.site = kSite;
  ssr.reports_altitude = true;
  ssr.sigma_altitude_m = 10.0;
  psr.name = "psr";
  psr.site = kSite;
  setup.radars = {ssr, psr};
  setup.references.push_back({"adsb", 1.0, 0.0, 15.0, {0}});
  for (const Track& t : tracks()) setup.targets.push_back({"t", t.kind, t.theta});
  const Sensors sensors(setup);
  EXPECT_EQ(sensors[0].dimension(), 3);
  EXPECT_EQ(sensors[1].dimension(), 2);
  EXPECT_EQ(sensors[2].dimension(), 3);
  const ParameterLayout layout(setup);
  EXPECT_EQ(layout.target_size(0), 3);
  EXPECT_EQ(layout.target_size(1), 6);
  EXPECT_EQ(layout.target_size(2), 7);
  EXPECT_EQ(layout.name(layout.target_offset(0) + 2), "target 't' height_m");
  EXPECT_EQ(layout.name(layout.target_offset(2) + 6), "target 't' climb_mps");
  EXPECT_EQ(layout.name(1), "radar 'ssr' azimuth_bias");
  EXPECT_VEC_NEAR(layout.pack(setup).segment(layout.target_offset(1), 6), tracks()[1].theta.head(6),
                  0.0);
}

}  // namespace
}  // namespace biasreg::model
