// Mean and covariance of the polar-to-Cartesian systematic error e = p_m - p:
// given the truth (M1-M2) and given the measurement (M3-M4, Lerro & Bar-Shalom's
// "average true" statistics with biases).  DESIGN 2.
//
// M2 and M4 subtract terms of size r^2 to leave r^2 s_th^2.  Every formula here is
// rearranged so that the subtraction happens inside expm1(), which keeps them
// accurate to a few ulps for s_th down to 1e-6 rad and below:
//   C = g I + h [[cos 2a, sin 2a], [sin 2a, -cos 2a]]
// with an isotropic part g and an anisotropic part h given below.
#pragma once

#include <Eigen/Core>

#include "estimators/observation.hpp"

namespace biasreg::est {

/// The exponential factors of a bearing noise s_th, computed once.  DESIGN 1.
struct BearingNoiseFactors {
  explicit BearingNoiseFactors(double sigma_bearing_rad);
  double variance;       ///< s = s_th^2
  double lambda;         ///< exp(-s/2)
  double lambda2;        ///< exp(-s)
  double lambda_m1;      ///< lambda - 1 = expm1(-s/2)
  double one_m_lambda2;  ///< 1 - lambda^2 = -expm1(-s)
  double e2;             ///< exp(-2s)
  double e3;             ///< exp(-3s)
};

/// M1: E[e] given the true range and bearing and the biases.
Eigen::Vector2d true_error_mean(double range_m, double bearing_rad, const Bias& bias,
                                const BearingNoiseFactors& f);

/// M2: Cov[e] given the biased polar position rho = r + dr, phi = th + dth.
/// (The covariance of p_m is that of e: the truth is a constant.)
Eigen::Matrix2d true_error_covariance(double rho_m, double phi_rad, double sigma_range_m,
                                      const BearingNoiseFactors& f);

/// M3: mu(beta), the mean of e given the measurement and the biases.
Eigen::Vector2d conditional_error_mean(double range_m, double bearing_rad, const Bias& bias,
                                       const BearingNoiseFactors& f);

/// M3 with the trigonometry given: u_bearing = u(th_m), u_bias = u(dth).
Eigen::Vector2d conditional_error_mean(double range_m, const Eigen::Vector2d& u_bearing,
                                       double range_bias_m, const Eigen::Vector2d& u_bias,
                                       const BearingNoiseFactors& f);

/// M4: P, the covariance of e given the measurement (independent of beta).
Eigen::Matrix2d conditional_error_covariance(double range_m, double bearing_rad,
                                             double sigma_range_m, const BearingNoiseFactors& f);
/// M4 with u_bearing = u(th_m) given (the double angle is taken from it).
Eigen::Matrix2d conditional_error_covariance(double range_m, const Eigen::Vector2d& u_bearing,
                                             double sigma_range_m, const BearingNoiseFactors& f);

/// First-order covariance G R G^T of the conversion at (r, th), R = diag(s_r^2, s_th^2).
/// DESIGN 3, the `classical` conversion.
Eigen::Matrix2d first_order_covariance(double range_m, double bearing_rad, double sigma_range_m,
                                       double sigma_bearing_rad);

}  // namespace biasreg::est
