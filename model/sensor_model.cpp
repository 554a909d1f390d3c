// DESIGN G1-G3: the plane's sensors as measurement models.
#include "model/sensor_model.hpp"

#include <cassert>
#include <cmath>

#include "model/angles.hpp"
#include "model/registration_setup.hpp"

namespace biasreg::model {
namespace {

// A plane sensor's 2-row Jacobian into the seam's kMaxMeasurement rows (and
// its first columns).
template <class Jacobian, class Rows>
void set_plane_rows(Jacobian& J, const Rows& rows) {
  J.setZero();
  J.template topLeftCorner<2, Rows::ColsAtCompileTime>() = rows;
}

}  // namespace

DiagonalNoise::DiagonalNoise(const Measurement& sigma,
                             const std::array<bool, kMaxMeasurement>& wraps)
    : sigma_(sigma), wraps_(wraps) {
  for (Eigen::Index i = 0; i < sigma.size(); ++i) inverse_sigma_[i] = 1.0 / sigma[i];
}

void DiagonalNoise::wrap(Measurement& z) const {
  for (Eigen::Index i = 0; i < z.size(); ++i) {
    if (wraps_[static_cast<std::size_t>(i)]) z[i] = wrap_angle(z[i]);
  }
}

PlaneRadarModel::PlaneRadarModel(const Eigen::Vector2d& site_m, double sigma_range_m,
                                 double sigma_bearing_rad)
    : SensorModel(DiagonalNoise(Eigen::Vector2d(sigma_range_m, sigma_bearing_rad),
                                {false, true})),
      site_m_(site_m) {}

Measurement PlaneRadarModel::predict(MotionKind kind, const MotionParameters& theta,
                                     double stamp_s, const RadarBiases& biases,
                                     MotionJacobian* J_h_theta, BiasJacobian* J_h_b) const {
  const double time_s = measured_time(stamp_s, biases);  // DESIGN G1: p(t - tau)
  if (J_h_theta == nullptr && J_h_b == nullptr) {
    return radar_measurement(site_m_, motion_position(kind, theta, time_s), biases);
  }
  const MotionState state = evaluate_motion(kind, theta, time_s, J_h_theta != nullptr);
  const RadarPrediction h = predict_radar(site_m_, state.position_m, state.velocity_mps, biases);
  if (J_h_theta != nullptr) {
    set_plane_rows(*J_h_theta, h.J_z_p * state.J_p_theta);
  }
  if (J_h_b != nullptr) {
    set_plane_rows(*J_h_b, h.J_z_b);
  }
  return h.z;
}

Measurement PlaneRadarModel::measure(const Eigen::Vector2d& position_m,
                                     const Eigen::Vector2d& velocity_mps,
                                     const RadarBiases& biases, PositionJacobian* J_h_p,
                                     BiasJacobian* J_h_b) const {
  if (J_h_p == nullptr && J_h_b == nullptr) {
    return radar_measurement(site_m_, position_m, biases);
  }
  const RadarPrediction h = predict_radar(site_m_, position_m, velocity_mps, biases);
  if (J_h_p != nullptr) {
    set_plane_rows(*J_h_p, h.J_z_p);
  }
  if (J_h_b != nullptr) {
    set_plane_rows(*J_h_b, h.J_z_b);
  }
  return h.z;
}

Eigen::Vector2d PlaneRadarModel::locate(const Measurement& z, const RadarBiases& biases) const {
  const double range = (z[0] - biases[0]) / (1.0 + biases[2]);
  const double bearing = z[1] - biases[1];
  return site_m_ + range * Eigen::Vector2d(std::cos(bearing), std::sin(bearing));
}

PlaneReferenceModel::PlaneReferenceModel(double sigma_m)
    : SensorModel(DiagonalNoise(Eigen::Vector2d(sigma_m, sigma_m), {false, false})) {}

Measurement PlaneReferenceModel::predict(MotionKind kind, const MotionParameters& theta,
                                         double stamp_s, const RadarBiases&,
                                         MotionJacobian* J_h_theta, BiasJacobian* J_h_b) const {
  if (J_h_b != nullptr) J_h_b->setZero();
  if (J_h_theta == nullptr) return motion_position(kind, theta, stamp_s);  // DESIGN G2
  const MotionState state = evaluate_motion(kind, theta, stamp_s);
  set_plane_rows(*J_h_theta, state.J_p_theta);
  return state.position_m;
}

Measurement PlaneReferenceModel::measure(const Eigen::Vector2d& position_m,
                                         const Eigen::Vector2d&, const RadarBiases&,
                                         PositionJacobian* J_h_p, BiasJacobian* J_h_b) const {
  if (J_h_p != nullptr) {
    J_h_p->setZero();
    J_h_p->topRows<2>().setIdentity();
  }
  if (J_h_b != nullptr) J_h_b->setZero();
  return position_m;
}

Eigen::Vector2d PlaneReferenceModel::locate(const Measurement& z, const RadarBiases&) const {
  return z;
}

Sensors::Sensors(const RegistrationSetup& setup) {
  models_.reserve(static_cast<std::size_t>(setup.sensor_count()));
  for (const RadarSetup& radar : setup.radars) {
    models_.push_back(std::make_unique<PlaneRadarModel>(radar.site_m, radar.sigma_range_m,
                                                        radar.sigma_bearing_rad));
  }
  for (const ReferenceSetup& reference : setup.references) {
    models_.push_back(std::make_unique<PlaneReferenceModel>(reference.sigma_m));
  }
}

}  // namespace biasreg::model
