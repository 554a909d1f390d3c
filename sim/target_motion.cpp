// DESIGN S, S1.
#include "sim/target_motion.hpp"

#include <cmath>

namespace biasreg::sim {

bool parse_motion_kind(std::string_view name, MotionKind& kind) {
  if (name == "stationary") {
    kind = MotionKind::stationary;
  } else if (name == "constant-velocity") {
    kind = MotionKind::constant_velocity;
  } else if (name == "constant-turn") {
    kind = MotionKind::constant_turn;
  } else {
    return false;
  }
  return true;
}

std::string_view to_string(MotionKind kind) {
  switch (kind) {
    case MotionKind::stationary:
      return "stationary";
    case MotionKind::constant_velocity:
      return "constant-velocity";
    case MotionKind::constant_turn:
      return "constant-turn";
  }
  return "unknown";
}

Eigen::Vector2d TargetMotion::position_at(double time_s) const {
  switch (kind) {
    case MotionKind::stationary:
      return position_m;
    case MotionKind::constant_velocity:
      return position_m + velocity_mps * time_s;
    case MotionKind::constant_turn: {
      const double h0 = heading_rad;
      if (turn_rate_radps == 0.0) {  // DESIGN S1: w = 0 is constant velocity
        return position_m + speed_mps * time_s * Eigen::Vector2d(std::cos(h0), std::sin(h0));
      }
      // DESIGN S1, written with sin(a) - sin(b) = 2 cos((a+b)/2) sin((a-b)/2) so a
      // tiny turn rate does not lose the displacement to cancellation.
      const double half_turn = 0.5 * turn_rate_radps * time_s;
      const double mid_heading = h0 + half_turn;
      const double chord = 2.0 * speed_mps / turn_rate_radps * std::sin(half_turn);
      return position_m + chord * Eigen::Vector2d(std::cos(mid_heading), std::sin(mid_heading));
    }
  }
  return position_m;
}

}  // namespace biasreg::sim
