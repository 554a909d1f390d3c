// The GPS reference: the target position with isotropic white noise, no bias.
// DESIGN S4.
#pragma once

#include <Eigen/Core>

namespace biasreg::sim {

struct GpsParams {
  double sigma_m = 10.0;
};

/// DESIGN S4: p_g = p + n_g, n_g ~ N(0, s_g^2 I), given two unit normals.
inline Eigen::Vector2d measure_gps(const Eigen::Vector2d& position_m, const GpsParams& gps,
                                   double normal_x, double normal_y) {
  return position_m + gps.sigma_m * Eigen::Vector2d(normal_x, normal_y);
}

}  // namespace biasreg::sim
