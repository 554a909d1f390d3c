// DESIGN A2-A3.
#include "model/earth_radar_model.hpp"

#include <cmath>
#include <numbers>

namespace biasreg::model {

EarthReportPrediction predict_earth_report(const EarthFrame& frame, const SiteFrame& site,
                                           const EarthTrack& track, double stamp_s,
                                           const RadarBiases& biases) {
  const double dr = biases[0], dth = biases[1], g = biases[2], tau = biases[3];
  const double t = stamp_s - tau;  // the measured time
  const MotionState m = evaluate_motion(track.kind, track.theta, t);
  const double height = track.height_m + track.climb_mps * t;
  Eigen::Matrix3d J_p_xyh;
  const Eigen::Vector3d p = frame.ecef_at(m.position_m, height, &J_p_xyh);
  Eigen::Matrix<double, 2, 3> J_za_p;
  const Eigen::Vector2d za = site.slant_azimuth(p, &J_za_p);

  EarthReportPrediction out;
  double azimuth = za[1] + dth;
  azimuth -= 2.0 * std::numbers::pi * std::floor(azimuth / (2.0 * std::numbers::pi));
  if (azimuth >= 2.0 * std::numbers::pi) azimuth = 0.0;
  out.z << (1.0 + g) * za[0] + dr, azimuth, height;

  // d (range, azimuth) / d (x, y, h), the range row scaled by the gain.
  Eigen::Matrix<double, 2, 3> J_za_xyh = J_za_p * J_p_xyh;
  J_za_xyh.row(0) *= 1.0 + g;
  out.J_z_theta.setZero();
  out.J_z_theta.topRows<2>() = J_za_xyh.leftCols<2>() * m.J_p_theta;
  out.J_z_vertical.topRows<2>() << J_za_xyh.col(2), t * J_za_xyh.col(2);
  out.J_z_vertical.row(2) << 1.0, t;
  // The time bias moves the measured time back: -d z / d t'.
  const Eigen::Vector3d rate_xyh(m.velocity_mps.x(), m.velocity_mps.y(), track.climb_mps);
  out.J_z_b.setZero();
  out.J_z_b(0, 0) = 1.0;
  out.J_z_b(1, 1) = 1.0;
  out.J_z_b(0, 2) = za[0];
  out.J_z_b.col(3).head<2>() = -J_za_xyh * rate_xyh;
  out.J_z_b(2, 3) = -track.climb_mps;
  return out;
}

}  // namespace biasreg::model
