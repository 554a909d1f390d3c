// Exact maximum likelihood over the biases and every target position.  DESIGN X1.
//
// Unknowns x = (beta, p_1..p_n); whitened residuals per step
//   f_k = ((r_m - |p_k| - dr) / s_r,  wrap(th_m - atan2(p_k) - dth) / s_th,  (p_g - p_k) / s_g).
// Each Gauss-Newton (or Levenberg-Marquardt) step eliminates the per-step 2x2
// position blocks by Schur complement, so one iteration costs O(n) and no dense
// (2n+2)-square matrix is formed:
//   S = sum_k (C_k - B_k^T A_k^-1 B_k),   S d_beta = -(g_beta - sum_k B_k^T A_k^-1 g_k),
//   d_p_k = -A_k^-1 (g_k + B_k d_beta).
// Started from P1 (batch) or warm (recursive).  Covariance: S^-1 at the
// solution, the inverse Fisher information of beta with the positions eliminated.
#pragma once

#include <Eigen/Core>
#include <span>
#include <vector>

#include "estimators/bias_solver.hpp"
#include "estimators/estimator_registry.hpp"
#include "estimators/observation.hpp"
#include "estimators/recursive_estimator.hpp"

namespace biasreg::est {

struct ExactMlOptions {
  SolverKind solver = SolverKind::gauss_newton;  ///< gauss-newton or levenberg-marquardt
  int max_iterations = 200;
  double step_tolerance = 1e-10;  ///< relative step on every unknown, as in bias_solver.hpp
};

/// The joint problem over stored observations and positions; reusable buffers.
class ExactMlProblem {
 public:
  ExactMlProblem(const SensorNoise& noise, const ExactMlOptions& options);
  void reserve(std::size_t steps);
  void clear();
  /// Adds a step with its starting position: the radar point corrected by `beta`
  /// fused with the GPS point by their covariances.
  void add(const Observation& observation, const Bias& beta);
  /// Solves from `beta` and the stored positions (updated in place).
  BiasEstimate solve(const Bias& beta);

  /// sum_k |f_k|^2 at (beta, positions).
  double cost(const Bias& beta, std::span<const Eigen::Vector2d> positions) const;
  std::span<const Eigen::Vector2d> positions() const { return positions_; }

  /// The stacked whitened residuals f (4 per step); allocates (tests, tools).
  Eigen::VectorXd residuals(const Bias& beta, std::span<const Eigen::Vector2d> positions) const;

  /// One undamped Gauss-Newton step by Schur complement, without applying it;
  /// allocates (tests, tools).
  struct Step {
    Eigen::Vector2d delta_beta;
    std::vector<Eigen::Vector2d> delta_positions;
  };
  Step gauss_newton_step(const Bias& beta);

 private:
  struct Linearization {
    Eigen::Matrix2d schur;  // S (damped if mu > 0)
    Eigen::Vector2d rhs;    // -(g_beta - sum B^T A^-1 g)
    double cost;
    double cost_noise;
  };
  Linearization linearize(const Bias& beta, double mu);

  SensorNoise noise_;
  ExactMlOptions options_;
  std::vector<Observation> observations_;
  std::vector<Eigen::Vector2d> positions_;
  std::vector<Eigen::Vector2d> trial_positions_;
  std::vector<Eigen::Matrix2d> a_inv_b_;  // A_k^-1 B_k
  std::vector<Eigen::Vector2d> a_inv_g_;  // A_k^-1 g_k
};

BiasEstimate estimate_exact_ml(std::span<const Observation> observations, const SensorNoise& noise,
                               const ExactMlOptions& options);

class RecursiveExactMl final : public RecursiveEstimator {
 public:
  RecursiveExactMl(const SensorNoise& noise, const ExactMlOptions& options, int capacity);
  void reset() override;
  BiasEstimate update(const Observation& observation) override;

 private:
  SensorNoise noise_;
  ExactMlProblem problem_;
  Bias previous_ = Bias::Zero();
  bool first_ = true;
};

/// The registry entry `exact-ml` (estimator_registry.hpp).
extern const EstimatorEntry kExactMlEstimator;

}  // namespace biasreg::est
