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
#include <string>
#include <string_view>

#include "model/angles.hpp"
#include "model/motion_model.hpp"

namespace biasreg::model {

/// The four biases of a radar, in this order everywhere (parameter vectors,
/// names, outputs).
enum class BiasKind { range_bias = 0, bearing_bias = 1, range_gain = 2, time_bias = 3 };
inline constexpr int kBiasKinds = 4;

/// The bias table: each kind once, with what loaders, messages, outputs and
/// estimators need of it.  Everything sized by a bias count takes it from
/// kBiasKinds; a new kind is a row here, an enumerator above, and its
/// column in the measurement function.
struct BiasKindInfo {
  BiasKind kind;
  std::string_view name;        ///< in `estimate` lists and outputs
  std::string_view config_key;  ///< its true or known value in a config
  std::string_view unit;
  bool wraps;          ///< an angle: differences wrapped to (-pi, pi]
  double prior_sigma;  ///< a filter's default prior (DESIGN G7)
  /// On the earth (DESIGN A3, A7): its name, its config key and the factor
  /// from that key's unit to SI (the angle is the azimuth's, in degrees).
  std::string_view earth_name;
  std::string_view earth_config_key;
  double earth_config_to_si;
};
inline constexpr std::array<BiasKindInfo, kBiasKinds> kBiasTable{{
    {BiasKind::range_bias, "range_bias", "range_bias_m", "m", false, 100.0, "range_bias",
     "range_bias_m", 1.0},
    {BiasKind::bearing_bias, "bearing_bias", "bearing_bias_rad", "rad", true, 1.0, "azimuth_bias",
     "azimuth_bias_deg", 3.14159265358979323846 / 180.0},
    {BiasKind::range_gain, "range_gain", "range_gain", "", false, 1e-2, "range_gain", "range_gain",
     1.0},
    {BiasKind::time_bias, "time_bias", "time_bias_s", "s", false, 2.0, "time_bias", "time_bias_s",
     1.0},
}};
inline constexpr const BiasKindInfo& bias_info(BiasKind kind) {
  return kBiasTable[static_cast<std::size_t>(kind)];
}
/// The names alone, in table order.
inline constexpr std::array<std::string_view, kBiasKinds> kBiasNames = [] {
  std::array<std::string_view, kBiasKinds> names{};
  for (std::size_t k = 0; k < names.size(); ++k) names[k] = kBiasTable[k].name;
  return names;
}();
/// A kind's name in the plane or, with `earth`, on the earth (azimuth_bias).
inline constexpr std::string_view bias_name(BiasKind kind, bool earth) {
  return earth ? bias_info(kind).earth_name : bias_info(kind).name;
}
/// "range_bias, bearing_bias, ...", for messages (the earth's names with `earth`).
std::string bias_names_text(bool earth = false);
/// A kind by its name in the plane, or on the earth with `earth`.
bool parse_bias_kind(std::string_view name, BiasKind& kind, bool earth = false);

using RadarBiases = Eigen::Matrix<double, kBiasKinds, 1>;  ///< (dr m, dth rad, g, tau s)

/// h(q, b) without noise, the bearing not wrapped, and its Jacobians with
/// respect to the target position (at the measured time) and the biases.
struct RadarPrediction {
  Eigen::Vector2d z;                           ///< (range m, bearing rad)
  Eigen::Matrix2d J_z_p;                       ///< d z / d p(t - tau)
  Eigen::Matrix<double, 2, kBiasKinds> J_z_b;  ///< d z / d b (the tau column through -v)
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
  Eigen::Matrix<double, 2, kMaxPlaneParameters> J_z_theta;
  Eigen::Matrix<double, 2, kBiasKinds> J_z_b;
};
ReportPrediction predict_report(const Eigen::Vector2d& site_m, MotionKind kind,
                                const MotionParameters& theta, double stamp_s,
                                const RadarBiases& biases);
/// Its z alone, to the same bits.
Eigen::Vector2d report_measurement(const Eigen::Vector2d& site_m, MotionKind kind,
                                   const MotionParameters& theta, double stamp_s,
                                   const RadarBiases& biases);

}  // namespace biasreg::model
