// Baseline: Taylor-linearised least-squares sensor alignment (paper ref. [6]).
// DESIGN B1-B2.  The neglected second-order term, about r dth^2 / 2, biases the
// range estimate by ~100 m at a few km for dth = 0.3 rad: that is the paper's
// point and is kept.
//
// Covariance reported: the OLS sandwich with the linearised noise of d_k,
// Cov(d_k) = G R G^T + s_g^2 I at the measurement, which is diagonal in (u, u'):
//   var(dr) = (s_r^2 + s_g^2) / n,
//   var(dth) = sum r^2 (r^2 s_th^2 + s_g^2) / (sum r^2)^2.
// It ignores the linearisation bias, so its NEES is far above 2: by design.
// Its fit (DESIGN G8) is the residual of B1 whitened by that same noise.
#pragma once

#include <span>

#include "estimators/estimator_registry.hpp"
#include "estimators/observation.hpp"
#include "estimators/recursive_estimator.hpp"

namespace biasreg::est {

/// Running sums of B2: O(1) per step.
class TaylorSums {
 public:
  void clear() { *this = TaylorSums(); }
  void add(const Observation& observation, const SensorNoise& noise);
  BiasEstimate estimate() const;

 private:
  int count_ = 0;
  double along_ = 0.0;       // sum u^T d
  double across_ = 0.0;      // sum r_m u'^T d
  double range2_ = 0.0;      // sum r_m^2
  double across_var_ = 0.0;  // sum r_m^2 (r_m^2 s_th^2 + s_g^2)
  double range_var_ = 0.0;   // s_r^2 + s_g^2
  double range_weight_ = 0.0;  // its inverse (G8's cost takes no division)
  // DESIGN G8: the residual whitened in the beam frame, u^T d - dr over
  // s_r^2 + s_g^2 and u'^T d - r_m dth over r_m^2 s_th^2 + s_g^2.
  double along2_ = 0.0;      // sum (u^T d)^2
  double across_w_ = 0.0;    // sum w r_m^2
  double across_wd_ = 0.0;   // sum w r_m u'^T d
  double across_wdd_ = 0.0;  // sum w (u'^T d)^2
};

BiasEstimate estimate_taylor(std::span<const Observation> observations, const SensorNoise& noise);

class RecursiveTaylor final : public RecursiveEstimator {
 public:
  explicit RecursiveTaylor(const SensorNoise& noise) : noise_(noise) {}
  void reset() override { sums_.clear(); }
  BiasEstimate update(const Observation& observation) override;

 private:
  SensorNoise noise_;
  TaylorSums sums_;
};

/// The registry entry `taylor` (estimator_registry.hpp).
extern const EstimatorEntry kTaylorEstimator;

}  // namespace biasreg::est
