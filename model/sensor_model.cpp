// DESIGN G1-G3: the plane's sensors as measurement models.
#include "model/sensor_model.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "model/angles.hpp"
#include "model/earth_radar_model.hpp"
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

Measurement PlaneRadarModel::measure(const Place& position, const Place& velocity,
                                     const RadarBiases& biases, PositionJacobian* J_h_p,
                                     BiasJacobian* J_h_b) const {
  const Eigen::Vector2d position_m = position.head<2>();
  if (J_h_p == nullptr && J_h_b == nullptr) {
    return radar_measurement(site_m_, position_m, biases);
  }
  const RadarPrediction h =
      predict_radar(site_m_, position_m, Eigen::Vector2d(velocity.head<2>()), biases);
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

Measurement PlaneReferenceModel::measure(const Place& position, const Place&,
                                         const RadarBiases&, PositionJacobian* J_h_p,
                                         BiasJacobian* J_h_b) const {
  if (J_h_p != nullptr) {
    J_h_p->setZero();
    J_h_p->topLeftCorner<2, 2>().setIdentity();
  }
  if (J_h_b != nullptr) J_h_b->setZero();
  return position.head<2>();
}

Eigen::Vector2d PlaneReferenceModel::locate(const Measurement& z, const RadarBiases&) const {
  return z;
}

namespace {

// A height and climb of theta after the track's n parameters (DESIGN A2).
double climb_of(MotionKind kind, const MotionParameters& theta) {
  return kind == MotionKind::stationary ? 0.0 : theta[parameter_count(kind) + 1];
}

// [0, 2 pi), as predict_earth_report reports an azimuth.
double azimuth_in_circle(double azimuth) {
  azimuth -= 2.0 * std::numbers::pi * std::floor(azimuth / (2.0 * std::numbers::pi));
  return azimuth >= 2.0 * std::numbers::pi ? 0.0 : azimuth;
}

}  // namespace

EarthRadarModel::EarthRadarModel(const EarthFrame& frame, const Geodetic& site,
                                 double sigma_range_m, double sigma_azimuth_rad,
                                 bool reports_altitude, double sigma_altitude_m)
    : SensorModel(reports_altitude
                      ? DiagonalNoise(Eigen::Vector3d(sigma_range_m, sigma_azimuth_rad,
                                                      sigma_altitude_m),
                                      {false, true, false})
                      : DiagonalNoise(Eigen::Vector2d(sigma_range_m, sigma_azimuth_rad),
                                      {false, true})),
      frame_(frame),
      site_(site),
      site_height_m_(site.height_m) {}

Measurement EarthRadarModel::predict(MotionKind kind, const MotionParameters& theta,
                                     double stamp_s, const RadarBiases& biases,
                                     MotionJacobian* J_h_theta, BiasJacobian* J_h_b) const {
  const int n = parameter_count(kind);
  const int rows = dimension();
  if (J_h_theta == nullptr && J_h_b == nullptr) {  // a cost: the same arithmetic, no Jacobians
    const double t = measured_time(stamp_s, biases);
    const double height = theta[n] + climb_of(kind, theta) * t;
    const Eigen::Vector2d za =
        site_.slant_azimuth(frame_.ecef_at(motion_position(kind, theta, t), height));
    Measurement z(rows);
    z[0] = (1.0 + biases[2]) * za[0] + biases[0];
    z[1] = azimuth_in_circle(za[1] + biases[1]);
    if (rows == 3) z[2] = height;
    return z;
  }
  const EarthTrack track{kind, theta, theta[n], climb_of(kind, theta)};
  const EarthReportPrediction p = predict_earth_report(frame_, site_, track, stamp_s, biases);
  if (J_h_theta != nullptr) {
    J_h_theta->setZero();
    J_h_theta->topLeftCorner<3, kMaxPlaneParameters>() = p.J_z_theta;
    J_h_theta->block<3, 1>(0, n) = p.J_z_vertical.col(0);
    if (kind != MotionKind::stationary) J_h_theta->block<3, 1>(0, n + 1) = p.J_z_vertical.col(1);
    if (rows == 2) J_h_theta->row(2).setZero();
  }
  if (J_h_b != nullptr) {
    J_h_b->setZero();
    J_h_b->topRows<3>() = p.J_z_b;
    if (rows == 2) J_h_b->row(2).setZero();
  }
  return p.z.head(rows);
}

Measurement EarthRadarModel::measure_point(const Eigen::Vector3d& ecef_m, const Geodetic& point,
                                           const RadarBiases& biases) const {
  const Eigen::Vector2d za = site_.slant_azimuth(ecef_m);
  const int rows = dimension();
  Measurement z(rows);
  z[0] = (1.0 + biases[2]) * za[0] + biases[0];  // DESIGN A3
  z[1] = azimuth_in_circle(za[1] + biases[1]);
  if (rows == 3) z[2] = point.height_m;
  return z;
}

Measurement EarthRadarModel::measure(const Place& position, const Place& velocity,
                                     const RadarBiases& biases, PositionJacobian* J_h_p,
                                     BiasJacobian* J_h_b) const {
  const double dr = biases[0], dth = biases[1], g = biases[2];
  const bool jacobians = J_h_p != nullptr || J_h_b != nullptr;
  Eigen::Matrix3d J_p_xyh;
  const Eigen::Vector3d p =
      frame_.ecef_at(position.head<2>(), position[2], jacobians ? &J_p_xyh : nullptr);
  Eigen::Matrix<double, 2, 3> J_za_p;
  const Eigen::Vector2d za = site_.slant_azimuth(p, jacobians ? &J_za_p : nullptr);
  const int rows = dimension();
  Measurement z(rows);
  z[0] = (1.0 + g) * za[0] + dr;  // DESIGN A3
  z[1] = azimuth_in_circle(za[1] + dth);
  if (rows == 3) z[2] = position[2];
  if (!jacobians) return z;
  Eigen::Matrix3d J_z_xyh = Eigen::Matrix3d::Zero();
  J_z_xyh.topRows<2>() = J_za_p * J_p_xyh;
  J_z_xyh.row(0) *= 1.0 + g;
  J_z_xyh(2, 2) = 1.0;
  if (rows == 2) J_z_xyh.row(2).setZero();
  if (J_h_p != nullptr) {
    J_h_p->setZero();
    J_h_p->topRows<3>() = J_z_xyh;
  }
  if (J_h_b != nullptr) {
    J_h_b->setZero();
    (*J_h_b)(0, 0) = 1.0;
    (*J_h_b)(1, 1) = 1.0;
    (*J_h_b)(0, 2) = za[0];
    J_h_b->block<3, 1>(0, 3) = -J_z_xyh * velocity;  // the time bias moves the measured time back
  }
  return z;
}

Eigen::Vector2d EarthRadarModel::locate(const Measurement& z, const RadarBiases& biases) const {
  return locate_at_height(z, biases, site_height_m_);
}

Eigen::Vector2d EarthRadarModel::locate_at_height(const Measurement& z, const RadarBiases& biases,
                                                  double height_m) const {
  const double range = std::max((z[0] - biases[0]) / (1.0 + biases[2]), 0.0);
  const double azimuth = z[1] - biases[1];
  const double height = dimension() == 3 ? z[2] : height_m;
  // The ray that ends at that height: the earth's curvature takes the
  // target below its up component, so a few passes on it.
  double up = height - site_height_m_;
  Geodetic g;  // of the last pass's point
  for (int pass = 0; pass < 4; ++pass) {
    const double u = std::clamp(up, -range, range);
    const double ground = std::sqrt(range * range - u * u);
    g = geodetic_of(site_.ecef_of_enu({ground * std::sin(azimuth), ground * std::cos(azimuth), u}));
    up += height - g.height_m;
  }
  return frame_.plane_of(g.lat_deg, g.lon_deg);
}

std::optional<double> EarthRadarModel::located_height(const Measurement& z) const {
  if (dimension() == 3) return z[2];
  return std::nullopt;
}

EarthReferenceModel::EarthReferenceModel(const EarthFrame& frame, double sigma_m,
                                         double sigma_height_m)
    : SensorModel(DiagonalNoise(Eigen::Vector3d(sigma_m, sigma_m, sigma_height_m),
                                {false, false, false})),
      frame_(frame) {}

Measurement EarthReferenceModel::measure_point(const Eigen::Vector3d&, const Geodetic& point,
                                               const RadarBiases&) const {
  Measurement z(3);
  z << frame_.plane_of(point.lat_deg, point.lon_deg), point.height_m;  // DESIGN A4
  return z;
}

Measurement EarthReferenceModel::predict(MotionKind kind, const MotionParameters& theta,
                                         double stamp_s, const RadarBiases&,
                                         MotionJacobian* J_h_theta, BiasJacobian* J_h_b) const {
  const int n = parameter_count(kind);
  const double height = theta[n] + climb_of(kind, theta) * stamp_s;  // DESIGN A2, A4
  if (J_h_b != nullptr) J_h_b->setZero();
  Measurement z(3);
  if (J_h_theta == nullptr) {
    z << motion_position(kind, theta, stamp_s), height;
    return z;
  }
  const MotionState state = evaluate_motion(kind, theta, stamp_s);
  J_h_theta->setZero();
  J_h_theta->topLeftCorner<2, kMaxPlaneParameters>() = state.J_p_theta;
  (*J_h_theta)(2, n) = 1.0;
  if (kind != MotionKind::stationary) (*J_h_theta)(2, n + 1) = stamp_s;
  z << state.position_m, height;
  return z;
}

Measurement EarthReferenceModel::measure(const Place& position, const Place&,
                                         const RadarBiases&, PositionJacobian* J_h_p,
                                         BiasJacobian* J_h_b) const {
  if (J_h_p != nullptr) {
    J_h_p->setZero();
    J_h_p->topRows<3>().setIdentity();
  }
  if (J_h_b != nullptr) J_h_b->setZero();
  return position;
}

Eigen::Vector2d EarthReferenceModel::locate(const Measurement& z, const RadarBiases&) const {
  return z.head<2>();
}

Measurement SensorModel::measure_point(const Eigen::Vector3d&, const Geodetic&,
                                       const RadarBiases&) const {
  throw std::logic_error("a point on the earth is measured by the earth's sensors only");
}

Sensors::Sensors(const RegistrationSetup& setup) {
  models_.reserve(static_cast<std::size_t>(setup.sensor_count()));
  if (setup.world.earth) {
    const EarthFrame frame = setup.world.frame();
    for (const RadarSetup& radar : setup.radars) {
      models_.push_back(std::make_unique<EarthRadarModel>(
          frame, radar.site, radar.sigma_range_m, radar.sigma_bearing_rad,
          radar.reports_altitude, radar.sigma_altitude_m));
    }
    for (const ReferenceSetup& reference : setup.references) {
      models_.push_back(
          std::make_unique<EarthReferenceModel>(frame, reference.sigma_m,
                                                reference.sigma_height_m));
    }
    return;
  }
  for (const RadarSetup& radar : setup.radars) {
    models_.push_back(std::make_unique<PlaneRadarModel>(radar.site_m, radar.sigma_range_m,
                                                        radar.sigma_bearing_rad));
  }
  for (const ReferenceSetup& reference : setup.references) {
    models_.push_back(std::make_unique<PlaneReferenceModel>(reference.sigma_m));
  }
}

}  // namespace biasreg::model
