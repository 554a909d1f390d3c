// docs/DESIGN.md T6.
#include "model/replay_track.hpp"

#include <algorithm>
#include <stdexcept>

namespace biasreg::model {

ReplayTrack::ReplayTrack(const std::vector<Fix>& fixes) {
  if (fixes.size() < 2) throw std::invalid_argument("a replayed track needs two fixes or more");
  for (const Fix& f : fixes) {
    if (!t_.empty() && !(f.time_s > t_.back())) {
      throw std::invalid_argument("a replayed track's times must increase");
    }
    t_.push_back(f.time_s);
    p_.push_back(ecef_of(f.point));
  }
  index_rate_ = static_cast<double>(t_.size() - 1) / (t_.back() - t_.front());
  // The natural spline's second derivatives M: for i = 1 .. n-2,
  // h_{i-1} M_{i-1} + 2 (h_{i-1} + h_i) M_i + h_i M_{i+1} = 6 (d_i - d_{i-1}),
  // d_i = (p_{i+1} - p_i) / h_i, M_0 = M_{n-1} = 0 (Thomas' algorithm).
  const std::size_t n = t_.size();
  second_.assign(n, Eigen::Vector3d::Zero());
  std::vector<double> diagonal(n, 1.0), upper(n, 0.0);
  std::vector<Eigen::Vector3d> rhs(n, Eigen::Vector3d::Zero());
  for (std::size_t i = 1; i + 1 < n; ++i) {
    const double h0 = t_[i] - t_[i - 1], h1 = t_[i + 1] - t_[i];
    const Eigen::Vector3d d = (p_[i + 1] - p_[i]) / h1 - (p_[i] - p_[i - 1]) / h0;
    const double a = h0;  // below the diagonal
    const double m = i > 1 ? a / diagonal[i - 1] : 0.0;
    diagonal[i] = 2.0 * (h0 + h1) - m * upper[i - 1];
    upper[i] = h1;
    rhs[i] = 6.0 * d - m * rhs[i - 1];
  }
  for (std::size_t i = n - 2; i >= 1; --i) {
    second_[i] = (rhs[i] - upper[i] * second_[i + 1]) / diagonal[i];
  }
}

void ReplayTrack::state(double time_s, Eigen::Vector3d& position_m,
                        Eigen::Vector3d& velocity_mps) const {
  const double t = std::clamp(time_s, t_.front(), t_.back());
  // The interval t_i <= t < t_{i+1} (the last one at the end): first where
  // evenly spaced fixes would put it (most traces and every drawn path),
  // else by bisection.
  const std::size_t last = t_.size() - 2;
  const double guess = (t - t_.front()) * index_rate_;
  std::size_t i = guess >= 0.0 && guess < static_cast<double>(last)
                      ? static_cast<std::size_t>(guess)
                      : last;
  if (!(t_[i] <= t && (t < t_[i + 1] || i == last))) {
    const auto upper = std::upper_bound(t_.begin(), t_.end(), t);
    i = std::min(static_cast<std::size_t>(std::max<std::ptrdiff_t>(upper - t_.begin() - 1, 0)),
                 last);
  }
  const double h = t_[i + 1] - t_[i];
  const double a = (t_[i + 1] - t) / h, b = (t - t_[i]) / h;
  const Eigen::Vector3d& m0 = second_[i];
  const Eigen::Vector3d& m1 = second_[i + 1];
  position_m = a * p_[i] + b * p_[i + 1] +
               ((a * a * a - a) * m0 + (b * b * b - b) * m1) * (h * h / 6.0);
  velocity_mps = (p_[i + 1] - p_[i]) / h +
                 ((1.0 - 3.0 * a * a) * m0 + (3.0 * b * b - 1.0) * m1) * (h / 6.0);
}

}  // namespace biasreg::model
