// Polar-domain weighted least squares.  DESIGN P1: the GPS position converted
// to polar, differenced with the radar report (angle differences wrapped), and
// averaged with the diagonal weights (R + s_g^2 diag(1, 1/r_g^2))^-1.
// Closed form, O(1) per step; covariance diag(1 / sum w_r, 1 / sum w_th).
//
// Angle differences are wrapped about the first step's difference, so a bias
// near +-pi does not split the average between +pi and -pi.
#pragma once

#include <span>

#include "estimators/estimator_registry.hpp"
#include "estimators/observation.hpp"
#include "estimators/recursive_estimator.hpp"

namespace biasreg::est {

class PolarWlsSums {
 public:
  void clear() { *this = PolarWlsSums(); }
  void add(const Observation& observation, const SensorNoise& noise);
  BiasEstimate estimate() const;

 private:
  int count_ = 0;
  double reference_rad_ = 0.0;     // the first step's wrapped angle difference
  double range_weight_ = 0.0;      // sum w_r
  double range_weighted_ = 0.0;    // sum w_r (r_m - r_g)
  double bearing_weight_ = 0.0;    // sum w_th
  double bearing_weighted_ = 0.0;  // sum w_th (th_m - th_g - reference), wrapped
  double range_squares_ = 0.0;     // sum w_r (r_m - r_g)^2, for the fit (DESIGN G8)
  double bearing_squares_ = 0.0;   // sum w_th (th_m - th_g - reference)^2, wrapped
};

BiasEstimate estimate_polar_wls(std::span<const Observation> observations,
                                const SensorNoise& noise);

class RecursivePolarWls final : public RecursiveEstimator {
 public:
  explicit RecursivePolarWls(const SensorNoise& noise) : noise_(noise) {}
  void reset() override { sums_.clear(); }
  BiasEstimate update(const Observation& observation) override;

 private:
  SensorNoise noise_;
  PolarWlsSums sums_;
};

/// The registry entry `polar-wls` (estimator_registry.hpp).
extern const EstimatorEntry kPolarWlsEstimator;

}  // namespace biasreg::est
