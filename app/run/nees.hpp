// DESIGN R2: the normalised estimation error squared, e^T C^-1 e, one
// implementation for every runner and every estimator.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <cmath>
#include <limits>

namespace biasreg::app {

/// What nees() works in, sized by its first call: later calls of the same
/// size allocate nothing.
struct NeesWork {
  Eigen::VectorXd scale, z;
  Eigen::MatrixXd unit;
  Eigen::LDLT<Eigen::MatrixXd> ldlt;
};

/// e^T C^-1 e, or NaN when C is not positive definite or not finite.
/// Two biases (the paper's offsets): the 2 x 2 inverse written out, one
/// division.  More: in unit-diagonal scaling and LDLT, since the biases span
/// 1e-4 (gains) to 1e2 (metres), too wide for an unscaled pivoting test.
double nees(const Eigen::VectorXd& error, const Eigen::MatrixXd& covariance, NeesWork& work);
/// The 2 x 2 case alone (no work needed), inline: the paper's runs take it
/// at every step of every trial.
inline double nees(const Eigen::Vector2d& error, const Eigen::Matrix2d& covariance) {
  const double det = covariance.determinant();
  if (!(det > 0.0) || !std::isfinite(det) || !(covariance(0, 0) > 0.0)) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  const double e0 = error[0], e1 = error[1];
  return (covariance(1, 1) * e0 * e0 - (covariance(0, 1) + covariance(1, 0)) * e0 * e1 +
          covariance(0, 0) * e1 * e1) /
         det;
}

}  // namespace biasreg::app
