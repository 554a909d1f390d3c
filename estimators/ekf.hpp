// Augmented-state extended Kalman filter.  DESIGN X2.
//
// State x = (p_x, p_y, v_x, v_y, dr, dth).  Motion: nearly constant velocity,
// discrete white-noise acceleration of standard deviation sigma_a per axis:
//   F = [I T I 0; 0 I 0; 0 0 I],  Q = sigma_a^2 [T^4/4 I, T^3/2 I; T^3/2 I, T^2 I] (0 on the
//   biases).
// At every step: predict, GPS update (linear), radar update
//   h(x) = (|p| + dr, atan2(p) + dth), bearing innovation wrapped; Joseph form.
// Step 1 initialises the position from the GPS report, the velocity at zero with
// `initial_velocity_sigma_mps`, the biases at `initial` with the prior sigmas,
// then applies the radar update.
//
// Option `unscented`: the radar update by the unscented transform (13 sigma
// points, alpha = 1, beta = 2, kappa = 0; bearing differences wrapped about the
// predicted bearing) instead of the linearisation; predict and GPS stay linear.
//
// Default sigma_a = 1.5 m/s^2 is the paper's constant-turn centripetal
// acceleration v w = 30 * 0.05: a smaller value makes the filter trust a wrong
// motion model and biases the estimate on that target.
#pragma once

#include <Eigen/Core>
#include <span>

#include "estimators/estimator_registry.hpp"
#include "estimators/robust_loss.hpp"
#include "estimators/observation.hpp"
#include "estimators/recursive_estimator.hpp"

namespace biasreg::est {

struct EkfOptions {
  bool unscented = false;  ///< unscented radar update (UKF) instead of the EKF's
  double accel_sigma_mps2 = 1.5;
  double initial_velocity_sigma_mps = 50.0;  ///< paper model
  double prior_range_bias_sigma_m = 100.0;
  double prior_bearing_bias_sigma_rad = 1.0;
  double prior_range_gain_sigma = 1e-2;  ///< general model
  double prior_time_bias_sigma_s = 2.0;  ///< general model
  Bias initial = Bias::Zero();           ///< paper model
  RobustLoss loss;                       ///< general model (DESIGN D6)
};

class RecursiveEkf final : public RecursiveEstimator {
 public:
  using State = Eigen::Matrix<double, 6, 1>;
  using Covariance = Eigen::Matrix<double, 6, 6>;

  RecursiveEkf(const SensorNoise& noise, const EkfOptions& options);
  void reset() override { steps_ = 0; }
  BiasEstimate update(const Observation& observation) override;

  const State& state() const { return x_; }
  const Covariance& covariance() const { return P_; }

 private:
  void predict(double dt_s);
  void correct_radar_unscented(const Observation& observation);
  BiasEstimate finish_step(const Observation& observation);
  template <int Rows>
  void correct(const Eigen::Matrix<double, Rows, 1>& innovation,
               const Eigen::Matrix<double, Rows, 6>& H, const Eigen::Matrix<double, Rows, Rows>& R);

  SensorNoise noise_;
  EkfOptions options_;
  State x_ = State::Zero();
  Covariance P_ = Covariance::Zero();
  double last_time_s_ = 0.0;
  int steps_ = 0;
  double innovation_cost_ = 0.0;  // sum of nu' S^-1 nu over the run (DESIGN G8)
  double innovation_dof_ = 0.0;
};

BiasEstimate estimate_ekf(std::span<const Observation> observations, const SensorNoise& noise,
                          const EkfOptions& options);

/// The registry entry `ekf`: the paper model (this file) and the general
/// model (registration_ekf.hpp, DESIGN G7) (estimator_registry.hpp).
extern const EstimatorEntry kEkfEstimator;

}  // namespace biasreg::est
