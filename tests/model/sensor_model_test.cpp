// The sensor seam: each model's prediction and Jacobians, its noise model's
// whitening and wrapping, and the sensor indices of a setup.
#include "model/sensor_model.hpp"

#include <cmath>
#include <memory>
#include <numbers>

#include "model/registration_setup.hpp"
#include "test_helpers.hpp"

namespace biasreg::model {
namespace {

constexpr double kPi = std::numbers::pi;

MotionParameters turning() {
  MotionParameters theta = MotionParameters::Zero();
  theta.head<5>() << 4000.0, -2500.0, 180.0, 0.7, 0.02;  // x0, y0, speed, heading, turn rate
  return theta;
}

struct Case {
  std::unique_ptr<SensorModel> model;
  RadarBiases biases;
};

// Column by column, relative to the column's size (entries span 1 to 1e5).
void expect_columns_near(const Eigen::MatrixXd& analytic, const Eigen::MatrixXd& numeric) {
  ASSERT_EQ(analytic.cols(), numeric.cols());
  for (Eigen::Index c = 0; c < numeric.cols(); ++c) {
    EXPECT_VEC_NEAR(analytic.col(c), numeric.col(c),
                    1e-6 * (1e-3 + numeric.col(c).cwiseAbs().maxCoeff()))
        << "column " << c;
  }
}

std::vector<Case> cases() {
  std::vector<Case> all;
  all.push_back({std::make_unique<PlaneRadarModel>(Eigen::Vector2d(-800.0, 300.0), 30.0, 1e-3),
                 RadarBiases(25.0, 0.004, 2e-4, 0.3)});
  all.push_back({std::make_unique<PlaneReferenceModel>(12.0), RadarBiases::Zero()});
  return all;
}

// Every analytic Jacobian of predict against central differences, and the
// value without Jacobians the same bits as with them.
TEST(SensorModel, PredictJacobiansMatchCentralDifferences) {
  for (const Case& c : cases()) {
    const SensorModel& model = *c.model;
    const double stamp = 37.5;
    MotionJacobian J_theta;
    BiasJacobian J_b;
    const Measurement h =
        model.predict(MotionKind::constant_turn, turning(), stamp, c.biases, &J_theta, &J_b);
    ASSERT_EQ(h.size(), model.dimension());
    const Measurement alone = model.predict(MotionKind::constant_turn, turning(), stamp, c.biases);
    for (int i = 0; i < model.dimension(); ++i) EXPECT_EQ(alone[i], h[i]);

    const Eigen::VectorXd theta0 = turning();
    const Eigen::MatrixXd numeric_theta = test::central_difference(
        [&](const Eigen::VectorXd& y) -> Eigen::VectorXd {
          return model.predict(MotionKind::constant_turn, MotionParameters(y), stamp, c.biases);
        },
        theta0, Eigen::VectorXd::Constant(kMaxMotionParameters, 1e-6).cwiseMax(
                    1e-7 * theta0.cwiseAbs()));
    expect_columns_near(J_theta.topRows(model.dimension()), numeric_theta);

    const Eigen::VectorXd b0 = c.biases;
    const Eigen::MatrixXd numeric_b = test::central_difference(
        [&](const Eigen::VectorXd& y) -> Eigen::VectorXd {
          return model.predict(MotionKind::constant_turn, turning(), stamp, RadarBiases(y));
        },
        b0, Eigen::Vector4d(1e-3, 1e-7, 1e-7, 1e-5));
    expect_columns_near(J_b.topRows(model.dimension()), numeric_b);
    // Rows past the dimension are zero.
    EXPECT_TRUE(J_theta.bottomRows(kJacobianRows - model.dimension()).isZero(0.0));
  }
}

// `measure` at the motion's state at the measured time is `predict`, and
// `locate` takes a noise-free measurement back to that position.
TEST(SensorModel, MeasureAndLocateAgreeWithPredict) {
  for (const Case& c : cases()) {
    const SensorModel& model = *c.model;
    const double stamp = 12.0, time = model.measured_time(stamp, c.biases);
    const MotionState state = evaluate_motion(MotionKind::constant_turn, turning(), time);
    PositionJacobian J_p;
    const Place position(state.position_m.x(), state.position_m.y(), 0.0);
    const Place velocity(state.velocity_mps.x(), state.velocity_mps.y(), 0.0);
    const Measurement z = model.measure(position, velocity, c.biases, &J_p);
    const Measurement h = model.predict(MotionKind::constant_turn, turning(), stamp, c.biases);
    EXPECT_VEC_NEAR(z, h, 1e-9);
    EXPECT_VEC_NEAR(model.locate(z, c.biases), state.position_m, 1e-7);
    const Eigen::MatrixXd numeric = test::central_difference(
        [&](const Eigen::VectorXd& p) -> Eigen::VectorXd {
          return model.measure(Place(p), velocity, c.biases);
        },
        Eigen::VectorXd(position), Eigen::Vector3d::Constant(1e-3));
    expect_columns_near(J_p.topRows(model.dimension()), numeric);  // the height's column zero
  }
}

// The radar's time bias moves the measured time; a reference has none.
TEST(SensorModel, TimeBiasShiftsOnlyTheRadarsMeasuredTime) {
  const auto all = cases();
  EXPECT_DOUBLE_EQ(all[0].model->measured_time(10.0, all[0].biases), 9.7);
  EXPECT_TRUE(all[0].model->has_biases());
  EXPECT_DOUBLE_EQ(all[1].model->measured_time(10.0, RadarBiases(1.0, 1.0, 1.0, 5.0)), 10.0);
  EXPECT_FALSE(all[1].model->has_biases());
}

// Bearings either side of +-pi differ by a small angle, not by 2 pi; the
// range does not wrap; whitening divides by sigma and the Jacobian too.
TEST(DiagonalNoise, WhitensAndWrapsOnlyTheAngle) {
  const PlaneRadarModel radar(Eigen::Vector2d::Zero(), 20.0, 0.002);
  const DiagonalNoise& noise = radar.noise();
  const Measurement z = Eigen::Vector2d(5000.0 + 7 * kPi, kPi - 0.001);
  const Measurement h = Eigen::Vector2d(5000.0, -kPi + 0.001);
  const Measurement d = noise.difference(z, h);
  EXPECT_NEAR(d[0], 7 * kPi, 1e-9);
  EXPECT_NEAR(d[1], -0.002, 1e-12);
  const WhitenedResidual w = noise.whiten(z, h);
  EXPECT_NEAR(w[0], 7 * kPi / 20.0, 1e-12);
  EXPECT_NEAR(w[1], -1.0, 1e-9);
  BiasJacobian J = BiasJacobian::Zero();
  J.topRows<2>() << 1.0, 0.0, 5000.0, 0.0, 0.0, 1.0, 0.0, 0.0;
  const BiasJacobian Jw = noise.whitened_jacobian(J);
  EXPECT_DOUBLE_EQ(Jw(0, 2), -250.0);
  EXPECT_DOUBLE_EQ(Jw(1, 1), -500.0);
  // A draw past +pi comes back wrapped; the range takes sigma times the normal.
  Measurement noisy = Eigen::Vector2d(4000.0, kPi - 1e-4);
  const double normals[4] = {1.5, 1.0, 0.0, 0.0};
  noise.perturb(noisy, normals);
  EXPECT_DOUBLE_EQ(noisy[0], 4030.0);
  EXPECT_NEAR(noisy[1], -kPi + 0.0019, 1e-12);
}

// Reports index the radars, then the references, and Sensors holds their
// models in that order.
TEST(Sensors, IndexRadarsThenReferences) {
  RegistrationSetup setup;
  setup.radars.resize(2);
  setup.radars[0].name = "west";
  setup.radars[1].name = "east";
  setup.references.push_back({"adsb", 1.0, 0.0, 12.0, {}});
  ASSERT_EQ(setup.sensor_count(), 3);
  EXPECT_EQ(setup.radar_of(setup.radar_sensor(1)), 1);
  EXPECT_EQ(setup.reference_of(setup.reference_sensor(0)), 0);
  EXPECT_EQ(setup.radar_of(2), -1);
  EXPECT_EQ(setup.reference_of(1), -1);
  EXPECT_EQ(setup.reference_of(3), -1);
  EXPECT_EQ(setup.sensor_name(2), "adsb");
  const Sensors sensors(setup);
  ASSERT_EQ(sensors.size(), 3);
  EXPECT_TRUE(sensors[1].has_biases());
  EXPECT_FALSE(sensors[2].has_biases());
  EXPECT_DOUBLE_EQ(sensors[2].noise().sigma()[1], 12.0);
}

}  // namespace
}  // namespace biasreg::model
