// DESIGN M1-M4, in cancellation-free form (see the header).
#include "estimators/error_model.hpp"

#include <cmath>

namespace biasreg::est {
namespace {

// g I + h [[c2, s2], [s2, -c2]] with (c2, s2) = u(2a) computed from u(a).
Eigen::Matrix2d isotropic_plus_anisotropic(double g, double h, const Eigen::Vector2d& u) {
  const double c2 = (u.x() - u.y()) * (u.x() + u.y());
  const double s2 = 2.0 * u.x() * u.y();
  Eigen::Matrix2d c;
  c << g + h * c2, h * s2, h * s2, g - h * c2;
  return c;
}

}  // namespace

BearingNoiseFactors::BearingNoiseFactors(double sigma_bearing_rad)
    : variance(sigma_bearing_rad * sigma_bearing_rad),
      lambda(std::exp(-0.5 * variance)),
      lambda2(std::exp(-variance)),
      lambda_m1(std::expm1(-0.5 * variance)),
      one_m_lambda2(-std::expm1(-variance)),
      e2(std::exp(-2.0 * variance)),
      e3(std::exp(-3.0 * variance)) {}

Eigen::Vector2d true_error_mean(double range_m, double bearing_rad, const Bias& bias,
                                const BearingNoiseFactors& f) {
  // DESIGN M1: lambda rho u(phi) - r u(th) = (lambda - 1) rho u(phi) + (rho u(phi) - r u(th)).
  const double rho = range_m + bias[0];
  const Eigen::Vector2d u_phi = unit(bearing_rad + bias[1]);
  return f.lambda_m1 * rho * u_phi + (rho * u_phi - range_m * unit(bearing_rad));
}

Eigen::Matrix2d true_error_covariance(double rho_m, double phi_rad, double sigma_range_m,
                                      const BearingNoiseFactors& f) {
  // DESIGN M2 with A = rho^2 + s_r^2 and lambda^2 = e^-s:
  //   g = (A - e^-s rho^2) / 2    = (s_r^2 - rho^2 expm1(-s)) / 2
  //   h = (A e^-2s - e^-s rho^2)/2 = (s_r^2 e^-2s + rho^2 e^-s expm1(-s)) / 2
  const double sr2 = sigma_range_m * sigma_range_m;
  const double rho2 = rho_m * rho_m;
  const double g = 0.5 * (sr2 + rho2 * f.one_m_lambda2);
  const double h = 0.5 * (sr2 * f.e2 - rho2 * f.lambda2 * f.one_m_lambda2);
  return isotropic_plus_anisotropic(g, h, unit(phi_rad));
}

Eigen::Vector2d conditional_error_mean(double range_m, double bearing_rad, const Bias& bias,
                                       const BearingNoiseFactors& f) {
  return conditional_error_mean(range_m, unit(bearing_rad), bias[0], unit(bias[1]), f);
}

Eigen::Vector2d conditional_error_mean(double range_m, const Eigen::Vector2d& u_bearing,
                                       double range_bias_m, const Eigen::Vector2d& u_bias,
                                       const BearingNoiseFactors& f) {
  // DESIGN M3: lambda^2 p_m - lambda q, q = (r_m - dr) u(th_m - dth), written as
  // lambda ((lambda - 1) p_m + (p_m - q)) so that beta = 0 leaves no cancellation.
  const Eigen::Vector2d p_m = range_m * u_bearing;
  const Eigen::Vector2d u_corrected(u_bias.x() * u_bearing.x() + u_bias.y() * u_bearing.y(),
                                    u_bias.x() * u_bearing.y() - u_bias.y() * u_bearing.x());
  const Eigen::Vector2d q = (range_m - range_bias_m) * u_corrected;
  return f.lambda * (f.lambda_m1 * p_m + (p_m - q));
}

Eigen::Matrix2d conditional_error_covariance(double range_m, double bearing_rad,
                                             double sigma_range_m, const BearingNoiseFactors& f) {
  return conditional_error_covariance(range_m, unit(bearing_rad), sigma_range_m, f);
}

Eigen::Matrix2d conditional_error_covariance(double range_m, const Eigen::Vector2d& u_bearing,
                                             double sigma_range_m, const BearingNoiseFactors& f) {
  // DESIGN M4 with a = r_m^2 + 2 s_r^2, b = r_m^2 + s_r^2, lambda^2 = e^-s, m = expm1(-s):
  //   g = (a - e^-s b) / 2        = (-r_m^2 m + s_r^2 (1 - m)) / 2
  //   h = (e^-4s a - e^-3s b) / 2 = e^-3s (r_m^2 m + s_r^2 (1 + 2 m)) / 2
  const double sr2 = sigma_range_m * sigma_range_m;
  const double r2 = range_m * range_m;
  const double m = -f.one_m_lambda2;
  const double g = 0.5 * (-r2 * m + sr2 * (1.0 - m));
  const double h = 0.5 * f.e3 * (r2 * m + sr2 * (1.0 + 2.0 * m));
  return isotropic_plus_anisotropic(g, h, u_bearing);
}

Eigen::Matrix2d first_order_covariance(double range_m, double bearing_rad, double sigma_range_m,
                                       double sigma_bearing_rad) {
  const Eigen::Vector2d u = unit(bearing_rad);
  const Eigen::Vector2d u_perp = unit_normal(bearing_rad);
  const double cross_m = range_m * sigma_bearing_rad;
  return sigma_range_m * sigma_range_m * u * u.transpose() +
         cross_m * cross_m * u_perp * u_perp.transpose();
}

}  // namespace biasreg::est
