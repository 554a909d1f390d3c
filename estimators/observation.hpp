// The data every estimator consumes and the result every estimator returns.
// DESIGN 1 (units and conventions), 3 (pseudo-measurements), 6 (estimate output).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <limits>
#include <numbers>
#include <string_view>

#include "model/angles.hpp"

namespace biasreg::est {

/// One synchronous step: the radar's biased polar report and the GPS position.
struct Observation {
  double time_s = 0.0;
  double range_m = 0.0;      ///< r_m
  double bearing_rad = 0.0;  ///< th_m, counter-clockwise from +x, may wrap at +-pi
  Eigen::Vector2d gps_m = Eigen::Vector2d::Zero();  ///< p_g
  /// u(th_m) = (cos th_m, sin th_m) when the producer already has it (the
  /// Monte-Carlo runner does), so that the estimators of a step share one
  /// evaluation; NaN when not given.  See bearing_unit().
  Eigen::Vector2d bearing_unit{std::numeric_limits<double>::quiet_NaN(), 0.0};
};

/// Standard deviations of the radar and GPS noise (DESIGN S2, S4).
struct SensorNoise {
  double sigma_range_m = 1.0;
  double sigma_bearing_rad = 0.01;
  double sigma_gps_m = 10.0;
};

/// beta = (range bias in m, bearing bias in rad).
using Bias = Eigen::Vector2d;

/// `non_physical`: the solver stopped at a point that puts a target at or behind
/// the radar (some r_m - dr <= 0), i.e. a mirror of the physical optimum (DESIGN E3).
/// `poor_fit`: the solve stopped, but its fit fails the goodness-of-fit test
/// of DESIGN G8 (a local minimum, a diverged filter, a model that does not fit
/// the data): never counted as converged (goodness_of_fit.hpp).
/// `weak_geometry`: the setup has a weak direction (DESIGN G9) along which this
/// estimator's covariance is not trustworthy (EstimatorEntry); not converged.
enum class Status { converged, max_iterations, singular, non_physical, poor_fit, weak_geometry };
std::string_view to_string(Status status);

/// DESIGN G8: the final whitened cost of a fit (for a filter, the sum of its
/// normalised innovations squared), its degrees of freedom, and the test's
/// threshold chi2_dof^-1(1 - 1e-4); NaN threshold when there is nothing to
/// test (no degree of freedom, or no cost).
struct FitTest {
  double cost = std::numeric_limits<double>::quiet_NaN();
  double degrees_of_freedom = 0.0;
  double threshold = std::numeric_limits<double>::quiet_NaN();
};

/// What every estimator returns, batch or recursive.
struct BiasEstimate {
  Bias bias = Bias::Zero();
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();  ///< the estimator's own claim
  int iterations = 0;
  double final_cost = 0.0;
  Status status = Status::converged;
  FitTest fit;  ///< DESIGN G8 (goodness_of_fit.hpp)
};

using model::wrap_angle;  // (-pi, pi], DESIGN 1

/// Unit vector u(a) = (cos a, sin a) and its left normal u'(a) = (-sin a, cos a).
inline Eigen::Vector2d unit(double angle_rad) { return {std::cos(angle_rad), std::sin(angle_rad)}; }
inline Eigen::Vector2d unit_normal(double angle_rad) {
  return {-std::sin(angle_rad), std::cos(angle_rad)};
}

/// u(th_m) of an observation: the producer's, or evaluated here.
inline Eigen::Vector2d bearing_unit(const Observation& observation) {
  return std::isnan(observation.bearing_unit.x()) ? unit(observation.bearing_rad)
                                                  : observation.bearing_unit;
}

}  // namespace biasreg::est
