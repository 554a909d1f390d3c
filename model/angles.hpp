// Angle conventions (DESIGN 1): bearings counter-clockwise from +x, reported
// wrapped to (-pi, pi].
#pragma once

#include <cmath>
#include <numbers>

namespace biasreg::model {

/// Wraps an angle to (-pi, pi].
inline double wrap_angle(double angle_rad) {
  constexpr double two_pi = 2.0 * std::numbers::pi;
  if (angle_rad > -std::numbers::pi && angle_rad <= std::numbers::pi) return angle_rad;
  double wrapped = std::remainder(angle_rad, two_pi);  // in [-pi, pi]
  if (wrapped <= -std::numbers::pi) wrapped += two_pi;
  return wrapped;
}

}  // namespace biasreg::model
