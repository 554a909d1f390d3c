// Running mean and (co)variance: updated sample by sample (Welford) or set
// from a block's two-pass moments, and blocks merged in block order (Chan,
// Golub and LeVeque's pairwise update), so the result depends on the block
// boundaries alone, never on how trials and blocks were spread over threads
// and processes.  DESIGN 5.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <span>
#include <stdexcept>
#include <vector>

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
  /// The accumulator of n samples with this mean and co-moment (sum of the
  /// outer products of the deviations from the mean), as a block of samples
  /// folded in two passes gives them.
  static RunningMoments of(long n, const Vector& mean, const Matrix& comoment) {
    RunningMoments m;
    m.count_ = n;
    m.mean_ = mean;
    m.comoment_ = comoment;
    return m;
  }
  /// Adds the samples another accumulator has seen (they come after this
  /// one's).  An empty side is an exact copy of the other.
  void merge(const RunningMoments& other) {
    if (other.count_ == 0) return;
    if (count_ == 0) {
      *this = other;
      return;
    }
    const double n_a = static_cast<double>(count_), n_b = static_cast<double>(other.count_);
    const double n = n_a + n_b;
    const Vector delta = other.mean_ - mean_;
    mean_ += delta * (n_b / n);
    comoment_ += other.comoment_ + delta * delta.transpose() * (n_a * n_b / n);
    count_ += other.count_;
  }
  /// The state as numbers, exactly (count, mean, comoment), and back.
  template <class Sink>
  void save(Sink& out) const {
    out(static_cast<double>(count_));
    for (int i = 0; i < Dim; ++i) out(mean_[i]);
    for (int i = 0; i < Dim * Dim; ++i) out(comoment_.data()[i]);
  }
  template <class Source>
  void load(Source& in) {
    count_ = static_cast<long>(in());
    for (int i = 0; i < Dim; ++i) mean_[i] = in();
    for (int i = 0; i < Dim * Dim; ++i) comoment_.data()[i] = in();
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

/// Statistics as a flat array of doubles: what a block of trials sends and a
/// checkpoint holds.  Every value is stored exactly (counts below 2^53).
class FlatWriter {
 public:
  explicit FlatWriter(std::vector<double>& out) : out_(out) { out_.clear(); }
  void operator()(double value) { out_.push_back(value); }

 private:
  std::vector<double>& out_;
};

class FlatReader {
 public:
  explicit FlatReader(std::span<const double> in) : in_(in) {}
  double operator()() {
    if (next_ >= in_.size()) throw std::runtime_error("statistics shorter than their layout");
    return in_[next_++];
  }
  /// Throws unless every value was read.
  void finish() const {
    if (next_ != in_.size()) throw std::runtime_error("statistics longer than their layout");
  }

 private:
  std::span<const double> in_;
  std::size_t next_ = 0;
};

}  // namespace biasreg::app
