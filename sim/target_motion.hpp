// Target motion models of the scenario: stationary, constant velocity and
// constant turn, sampled at t_k = (k - 1) T.  DESIGN S, S1.
#pragma once

#include <Eigen/Core>
#include <string_view>

#include "model/motion_model.hpp"

namespace biasreg::sim {

using model::MotionKind;
using model::parse_motion_kind;
using model::to_string;

struct TargetMotion {
  MotionKind kind = MotionKind::stationary;
  Eigen::Vector2d position_m = Eigen::Vector2d::Zero();    ///< position at t = 0
  Eigen::Vector2d velocity_mps = Eigen::Vector2d::Zero();  ///< constant-velocity only
  double speed_mps = 0.0;                                  ///< constant-turn only
  double heading_rad = 0.0;                                ///< constant-turn: heading at t = 0
  double turn_rate_radps = 0.0;  ///< constant-turn: w (0 falls back to CV)

  /// Position at time t (seconds since the first sample).
  Eigen::Vector2d position_at(double time_s) const;
  /// The same motion as the general model's parameter vector (DESIGN 8).
  model::MotionParameters parameters() const;
};

/// Time of step k (1-based): t_k = (k - 1) T.  DESIGN S.
inline double step_time(int step, double sample_time_s) { return (step - 1) * sample_time_s; }

}  // namespace biasreg::sim
