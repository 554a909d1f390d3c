// Exact maximum likelihood over the biases and every target position.  DESIGN X1.
//
// Unknowns x = (beta, p_1..p_n); whitened residuals per step
//   f_k = ((r_m - |p_k| - dr) / s_r,  wrap(th_m - atan2(p_k) - dth) / s_th,  (p_g - p_k) / s_g).
// Each Gauss-Newton (or Levenberg-Marquardt) step eliminates the per-step 2x2
// position blocks by Schur complement, so one iteration costs O(n) and no dense
// (2n+2)-square matrix is formed:
//   S = sum_k (C_k - B_k^T A_k^-1 B_k),   S d_beta = -(g_beta - sum_k B_k^T A_k^-1 g_k),
//   d_p_k = -A_k^-1 (g_k + B_k d_beta).
// The radar is model::predict_radar (DESIGN G1) at the origin with offsets
// only; the solve is the project's one solver (least_squares_solver.hpp).
// Started from P1 (batch) or warm (recursive).  Covariance: S^-1 at the
// solution, the inverse Fisher information of beta with the positions eliminated.
#pragma once

#include <Eigen/Core>
#include <span>
#include <vector>

#include "estimators/estimator_registry.hpp"
#include "estimators/least_squares_solver.hpp"
#include "estimators/observation.hpp"
#include "estimators/recursive_estimator.hpp"

namespace biasreg::est {

struct ExactMlOptions {
  LeastSquaresOptions solver;  ///< gauss-newton or levenberg-marquardt
};

/// The joint problem over stored observations and positions, on the
/// project's solver (least_squares_solver.hpp).  Unknowns x = (beta, p_1..p_n)
/// in storage reserved once, so a solve within the capacity allocates nothing.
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

  std::vector<Eigen::Vector2d> positions() const;
  /// The stacked whitened residuals f (4 per step); allocates (tests, tools).
  Eigen::VectorXd residuals(const Bias& beta, std::span<const Eigen::Vector2d> positions) const;

  /// One undamped Gauss-Newton step by Schur complement from (beta, the stored
  /// positions), without applying it; allocates (tests, tools).
  struct Step {
    Eigen::Vector2d delta_beta;
    std::vector<Eigen::Vector2d> delta_positions;
  };
  Step gauss_newton_step(const Bias& beta);

  // The solver's interface (least_squares_solver.hpp) over x = (beta, p_1..p_n).
  using Vector = Eigen::Map<Eigen::VectorXd>;
  double linearize(const Vector& x);
  double cost_noise() const { return cost_noise_; }
  bool step(double damping, Vector& delta);
  double trial_cost(const Vector& x) const;

 private:
  struct Block {              // one step's terms at the last linearisation
    Eigen::Matrix2d A;        // J_p^T J_p
    Eigen::Matrix2d B;        // J_p^T J_beta
    Eigen::Vector2d g;        // J_p^T f
    Eigen::Matrix2d a_inv_b;  // (A + mu diag A)^-1 B at the last step()
    Eigen::Vector2d a_inv_g;  // (A + mu diag A)^-1 g
  };
  Vector view(std::vector<double>& storage) {
    return {storage.data(), static_cast<Eigen::Index>(storage.size())};
  }

  SensorNoise noise_;
  ExactMlOptions options_;
  std::vector<Observation> observations_;
  std::vector<double> x_, delta_, trial_;  // 2 + 2n each
  std::vector<Block> blocks_;
  Eigen::Matrix2d C_ = Eigen::Matrix2d::Zero();  // sum J_beta^T J_beta
  Eigen::Vector2d g_beta_ = Eigen::Vector2d::Zero();
  Eigen::Matrix2d schur_ = Eigen::Matrix2d::Zero();  // S at the last step()
  double cost_noise_ = 0.0;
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
  Bias first_start_ = Bias::Zero();  // step 1's start, for a step after a poor fit
  bool first_ = true;
};

/// The registry entry `exact-ml` (estimator_registry.hpp).
extern const EstimatorEntry kExactMlEstimator;

}  // namespace biasreg::est
