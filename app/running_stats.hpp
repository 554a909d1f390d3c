// Welford's running mean and (co)variance, updated in trial order so the result
// does not depend on how trials were spread over threads.  DESIGN 5.
#pragma once

#include <Eigen/Core>

namespace biasreg::app {

template <int Dim>
class RunningMoments {
 public:
  using Vector = Eigen::Matrix<double, Dim, 1>;
  using Matrix = Eigen::Matrix<double, Dim, Dim>;

  void add(const Vector& x) {
    ++count_;
    const Vector delta = x - mean_;
    mean_ += delta / static_cast<double>(count_);
    comoment_ += delta * (x - mean_).transpose();
  }
  long count() const { return count_; }
  const Vector& mean() const { return mean_; }
  /// Sample covariance (divides by n - 1); zero for n < 2.
  Matrix covariance() const {
    return count_ > 1 ? Matrix(comoment_ / static_cast<double>(count_ - 1)) : Matrix::Zero();
  }
  /// Mean of the squares per component: mean^2 + (n - 1)/n * variance.
  Vector mean_square() const {
    return count_ > 0 ? Vector(mean_.cwiseProduct(mean_) +
                               comoment_.diagonal() / static_cast<double>(count_))
                      : Vector::Zero();
  }

 private:
  long count_ = 0;
  Vector mean_ = Vector::Zero();
  Matrix comoment_ = Matrix::Zero();
};

}  // namespace biasreg::app
