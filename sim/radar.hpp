// The radar: range and bearing of the target with constant biases and white
// Gaussian noise, bearing counter-clockwise from +x.  DESIGN S2, S3.
#pragma once

#include <Eigen/Core>
#include <cmath>

namespace biasreg::sim {

struct RadarParams {
  double range_bias_m = 15.0;
  double bearing_bias_rad = 0.3;
  double sigma_range_m = 1.0;
  double sigma_bearing_rad = 0.01;
};

struct PolarMeasurement {
  double range_m;
  double bearing_rad;
};

/// DESIGN S2: r_m = r + dr + w_r, th_m = th + dth + w_th, given unit normals.
inline PolarMeasurement measure_radar(double true_range_m, double true_bearing_rad,
                                      const RadarParams& radar, double normal_range,
                                      double normal_bearing) {
  return {true_range_m + radar.range_bias_m + radar.sigma_range_m * normal_range,
          true_bearing_rad + radar.bearing_bias_rad + radar.sigma_bearing_rad * normal_bearing};
}

/// DESIGN S3: p_m = r_m (cos th_m, sin th_m).
inline Eigen::Vector2d to_cartesian(const PolarMeasurement& m) {
  return m.range_m * Eigen::Vector2d(std::cos(m.bearing_rad), std::sin(m.bearing_rad));
}

}  // namespace biasreg::sim
