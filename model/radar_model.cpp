// DESIGN G1.
#include "model/radar_model.hpp"

#include <cmath>

namespace biasreg::model {

// The table's rows are in enumerator order (bias_info indexes it).
static_assert([] {
  for (std::size_t k = 0; k < kBiasTable.size(); ++k) {
    if (static_cast<std::size_t>(kBiasTable[k].kind) != k) return false;
  }
  return true;
}());

std::string bias_names_text(bool earth) {
  std::string text;
  for (const BiasKindInfo& info : kBiasTable) {
    if (!text.empty()) text += ", ";
    text += bias_name(info.kind, earth);
  }
  return text;
}

bool parse_bias_kind(std::string_view name, BiasKind& kind, bool earth) {
  for (int i = 0; i < kBiasKinds; ++i) {
    if (bias_name(static_cast<BiasKind>(i), earth) == name) {
      kind = static_cast<BiasKind>(i);
      return true;
    }
  }
  return false;
}

Eigen::Vector2d radar_measurement(const Eigen::Vector2d& site_m, const Eigen::Vector2d& position_m,
                                  const RadarBiases& biases) {
  const Eigen::Vector2d q = position_m - site_m;
  return {(1.0 + biases[2]) * q.norm() + biases[0],
          std::atan2(q.y(), q.x()) + biases[1]};  // DESIGN G1
}

RadarPrediction predict_radar(const Eigen::Vector2d& site_m, const Eigen::Vector2d& position_m,
                              const Eigen::Vector2d& velocity_mps, const RadarBiases& biases) {
  const Eigen::Vector2d q = position_m - site_m;
  const double range = q.norm();
  const double gain = 1.0 + biases[2];
  RadarPrediction out;
  out.z = radar_measurement(site_m, position_m, biases);
  // d|q|/dq = q^T / |q|,  d atan2 / dq = (-q_y, q_x) / |q|^2.
  out.J_z_p.row(0) = gain * q.transpose() / range;
  out.J_z_p.row(1) = Eigen::RowVector2d(-q.y(), q.x()) / (range * range);
  out.J_z_b.setZero();
  out.J_z_b(0, 0) = 1.0;                         // range_bias
  out.J_z_b(1, 1) = 1.0;                         // bearing_bias
  out.J_z_b(0, 2) = range;                       // range_gain
  out.J_z_b.col(3) = -out.J_z_p * velocity_mps;  // time_bias: p(t - tau)
  return out;
}

ReportPrediction predict_report(const Eigen::Vector2d& site_m, MotionKind kind,
                                const MotionParameters& theta, double stamp_s,
                                const RadarBiases& biases) {
  const MotionState state = evaluate_motion(kind, theta, stamp_s - biases[3]);
  const RadarPrediction radar = predict_radar(site_m, state.position_m, state.velocity_mps, biases);
  return {radar.z, radar.J_z_p * state.J_p_theta, radar.J_z_b};
}

Eigen::Vector2d report_measurement(const Eigen::Vector2d& site_m, MotionKind kind,
                                   const MotionParameters& theta, double stamp_s,
                                   const RadarBiases& biases) {
  return radar_measurement(site_m, motion_position(kind, theta, stamp_s - biases[3]), biases);
}

}  // namespace biasreg::model
