// The radar measurement function of the general model and its Jacobians.
// DESIGN G1: a report stamped t is measured at the true time t - tau,
//   q    = p(t - tau) - s,
//   r_m  = (1 + g) |q| + dr + w_r,
//   th_m = wrap(atan2(q_y, q_x) + dth + w_th),
// with the radar's biases b = (dr `range_bias`, dth `bearing_bias`,
// g `range_gain`, tau `time_bias`).  The paper's radar (DESIGN S2) is the case
// s = 0, g = 0, tau = 0.  One function serves the simulator, trajectory ML,
// the bound and the tests.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string_view>

#include "model/angles.hpp"
#include "model/motion_model.hpp"

namespace biasreg::model {

/// The four biases of a radar, in this order everywhere (parameter vectors,
/// names, outputs).
enum class BiasKind { range_bias = 0, bearing_bias = 1, range_gain = 2, time_bias = 3 };
inline constexpr int kBiasKinds = 4;
inline constexpr std::array<std::string_view, kBiasKinds> kBiasNames{"range_bias", "bearing_bias",
                                                                     "range_gain", "time_bias"};
bool parse_bias_kind(std::string_view name, BiasKind& kind);

using RadarBiases = Eigen::Vector4d;  ///< (dr m, dth rad, g, tau s)

/// h(q, b) without noise, the bearing not wrapped, and its Jacobians with
/// respect to the target position (at the measured time) and the biases.
struct RadarPrediction {
  Eigen::Vector2d z;                  ///< (range m, bearing rad)
  Eigen::Matrix2d J_z_p;              ///< d z / d p(t - tau)
  Eigen::Matrix<double, 2, 4> J_z_b;  ///< d z / d b (the tau column through -v)
};

/// DESIGN G1 for a target at `position_m` moving at `velocity_mps` at the
/// measured time t - tau, seen from `site_m`.
RadarPrediction predict_radar(const Eigen::Vector2d& site_m, const Eigen::Vector2d& position_m,
                              const Eigen::Vector2d& velocity_mps, const RadarBiases& biases);

/// The z of predict_radar alone (no Jacobians), to the same bits: for costs.
Eigen::Vector2d radar_measurement(const Eigen::Vector2d& site_m, const Eigen::Vector2d& position_m,
                                  const RadarBiases& biases);

/// A whole report: the target's motion evaluated at t - tau, then G1.
struct ReportPrediction {
  Eigen::Vector2d z;
  Eigen::Matrix<double, 2, kMaxMotionParameters> J_z_theta;
  Eigen::Matrix<double, 2, 4> J_z_b;
};
ReportPrediction predict_report(const Eigen::Vector2d& site_m, MotionKind kind,
                                const MotionParameters& theta, double stamp_s,
                                const RadarBiases& biases);
/// Its z alone, to the same bits.
Eigen::Vector2d report_measurement(const Eigen::Vector2d& site_m, MotionKind kind,
                                   const MotionParameters& theta, double stamp_s,
                                   const RadarBiases& biases);

}  // namespace biasreg::model
