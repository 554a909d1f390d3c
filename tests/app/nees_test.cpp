// DESIGN R2: one NEES for every runner, against a direct solve.
#include "app/run/nees.hpp"

#include <Eigen/LU>
#include <cmath>

#include "test_helpers.hpp"

namespace biasreg::app {
namespace {

// A covariance whose entries span 1e-8 (a gain's variance) to 1e4 (metres
// squared), with correlations; the reference solve is in long double: the scaled LDLT and the written-out 2 x 2
// inverse both agree with a plain solve to rounding.
Eigen::MatrixXd wide_covariance(int n) {
  Eigen::MatrixXd A = Eigen::MatrixXd::Identity(n, n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < i; ++j) A(i, j) = 0.3 / (1 + i + j);
  }
  Eigen::VectorXd scale(n);
  for (int i = 0; i < n; ++i) scale[i] = std::pow(10.0, 2.0 - i);
  return scale.asDiagonal() * (A * A.transpose()) * scale.asDiagonal();
}

TEST(Nees, EqualsTheDirectSolveForEverySize) {
  NeesWork work;
  for (int n : {1, 2, 3, 4, 8}) {
    const Eigen::MatrixXd C = wide_covariance(n);
    Eigen::VectorXd e(n);
    for (int i = 0; i < n; ++i) e[i] = std::sqrt(C(i, i)) * (0.5 + 0.25 * i);
    using LongMatrix = Eigen::Matrix<long double, Eigen::Dynamic, Eigen::Dynamic>;
    using LongVector = Eigen::Matrix<long double, Eigen::Dynamic, 1>;
    const LongVector el = e.cast<long double>();
    const LongMatrix Cl = C.cast<long double>();
    const LongVector solved = Cl.fullPivLu().solve(el);
    const auto direct = static_cast<double>(el.dot(solved));
    EXPECT_NEAR(nees(e, C, work), direct, 1e-12 * direct) << n;
  }
  const Eigen::Matrix2d C2 = wide_covariance(2);
  const Eigen::Vector2d e2(3.0, -0.02);
  EXPECT_EQ(nees(e2, C2), nees(Eigen::VectorXd(e2), Eigen::MatrixXd(C2), work));
}

TEST(Nees, IsNaNWithoutAPositiveDefiniteCovariance) {
  NeesWork work;
  Eigen::Matrix2d negative = -Eigen::Matrix2d::Identity();
  EXPECT_TRUE(std::isnan(nees(Eigen::Vector2d(1.0, 1.0), negative)));  // det > 0, not PD
  Eigen::Matrix3d singular = Eigen::Matrix3d::Ones();
  EXPECT_TRUE(std::isnan(nees(Eigen::VectorXd::Ones(3), Eigen::MatrixXd(singular), work)));
  Eigen::MatrixXd infinite = Eigen::MatrixXd::Identity(3, 3);
  infinite(1, 1) = INFINITY;
  EXPECT_TRUE(std::isnan(nees(Eigen::VectorXd::Ones(3), infinite, work)));
  EXPECT_TRUE(std::isnan(nees(Eigen::VectorXd::Ones(3), Eigen::MatrixXd::Identity(2, 2), work)));
}

}  // namespace
}  // namespace biasreg::app
