// DESIGN S, S1: the paper's targets, evaluated by the general motion model.
#include "sim/target_motion.hpp"

namespace biasreg::sim {

model::MotionParameters TargetMotion::parameters() const {
  model::MotionParameters theta = model::MotionParameters::Zero();
  theta.head<2>() = position_m;
  if (kind == MotionKind::constant_velocity) {
    theta.segment<2>(2) = velocity_mps;
  } else if (kind == MotionKind::constant_turn) {
    theta.segment<3>(2) << speed_mps, heading_rad, turn_rate_radps;
  }
  return theta;
}

Eigen::Vector2d TargetMotion::position_at(double time_s) const {
  return model::motion_position(kind, parameters(), time_s);
}

}  // namespace biasreg::sim
