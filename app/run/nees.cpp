// DESIGN R2.
#include "app/run/nees.hpp"

#include <Eigen/LU>
#include <cmath>
#include <limits>

namespace biasreg::app {

double nees(const Eigen::VectorXd& error, const Eigen::MatrixXd& covariance, NeesWork& work) {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  if (covariance.rows() != error.size() || covariance.cols() != error.size()) return kNaN;
  if (error.size() == 2) {
    return nees(Eigen::Vector2d(error), Eigen::Matrix2d(covariance));
  }
  work.scale = covariance.diagonal().cwiseSqrt();
  if (!work.scale.allFinite() || !(work.scale.minCoeff() > 0.0)) return kNaN;
  work.unit =
      work.scale.cwiseInverse().asDiagonal() * covariance * work.scale.cwiseInverse().asDiagonal();
  work.ldlt.compute(work.unit);
  if (work.ldlt.info() != Eigen::Success || !(work.ldlt.vectorD().minCoeff() > 0.0)) return kNaN;
  work.z = error.cwiseQuotient(work.scale);
  return work.z.dot(work.ldlt.solve(work.z));
}

}  // namespace biasreg::app
