// WGS-84 by its defining constants and the textbook formulas for geodetic to
// ECEF and a point's east-north-up axes: an independent computation, written
// in the tests, of what the model takes from GeographicLib.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <numbers>

namespace biasreg::test {

inline constexpr double kWgs84A = 6378137.0;
inline constexpr double kWgs84F = 1.0 / 298.257223563;
inline constexpr double kWgs84E2 = kWgs84F * (2.0 - kWgs84F);
inline constexpr double kDegree = std::numbers::pi / 180.0;

inline Eigen::Vector3d textbook_ecef(double lat_deg, double lon_deg, double h) {
  const double phi = lat_deg * kDegree, lambda = lon_deg * kDegree;
  const double N = kWgs84A / std::sqrt(1.0 - kWgs84E2 * std::sin(phi) * std::sin(phi));
  return {(N + h) * std::cos(phi) * std::cos(lambda), (N + h) * std::cos(phi) * std::sin(lambda),
          (N * (1.0 - kWgs84E2) + h) * std::sin(phi)};
}

/// Columns east, north, up.
inline Eigen::Matrix3d textbook_enu_axes(double lat_deg, double lon_deg) {
  const double phi = lat_deg * kDegree, lambda = lon_deg * kDegree;
  Eigen::Matrix3d R;
  R.col(0) << -std::sin(lambda), std::cos(lambda), 0.0;
  R.col(1) << -std::sin(phi) * std::cos(lambda), -std::sin(phi) * std::sin(lambda), std::cos(phi);
  R.col(2) << std::cos(phi) * std::cos(lambda), std::cos(phi) * std::sin(lambda), std::sin(phi);
  return R;
}

}  // namespace biasreg::test
