// Cramer-Rao lower bound for beta with the target positions as deterministic
// nuisance parameters.  DESIGN C1:
//   CRLB(dr)_n  = (s_r^2 + s_g^2) / n
//   CRLB(dth)_n = 1 / sum_k 1 / (s_th^2 + s_g^2 / r_k^2),  r_k the true range.
#pragma once

#include <Eigen/Core>
#include <span>

#include "estimators/observation.hpp"

namespace biasreg::est {

/// Running sums of C1: add one true range per step, O(1).
class CrlbAccumulator {
 public:
  explicit CrlbAccumulator(const SensorNoise& noise) : noise_(noise) {}
  void clear() {
    count_ = 0;
    bearing_information_ = 0.0;
  }
  void add(double true_range_m);
  /// Diagonal of the bound (variances; the off-diagonal terms are zero).
  Eigen::Vector2d variance() const;

 private:
  SensorNoise noise_;
  int count_ = 0;
  double bearing_information_ = 0.0;
};

/// C1 over the given true ranges.
Eigen::Vector2d crlb_variance(std::span<const double> true_ranges_m, const SensorNoise& noise);

}  // namespace biasreg::est
