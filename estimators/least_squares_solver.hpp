// Gauss-Newton and Levenberg-Marquardt for a least-squares problem of any size
// whose normal equations the problem builds and solves itself (so it can use
// its structure: the arrowhead of DESIGN G3).  DESIGN 3 (solvers).
//
// A Problem provides
//   int size() const;
//   double linearize(const Eigen::VectorXd& x);   // builds the normal equations at x, returns J(x)
//   double cost_noise() const;                    // rounding bound of J at the last linearize
//   bool step(double damping, Eigen::VectorXd& delta);  // (H + damping diag H) delta = -g
//   double cost(const Eigen::VectorXd& x) const;
//
// Acceptance and stopping, as for the two-parameter solver (bias_solver.hpp):
// a trial point is accepted when J(trial) <= J(x) + cost_noise; the solve ends
// converged when an accepted step has |delta_i| <= step_tolerance max(1, |x_i|)
// in every component, when no step lowers J, or after kStalledSteps accepted
// steps in a row that each lowered J by no more than cost_noise.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "estimators/bias_solver.hpp"
#include "estimators/observation.hpp"

namespace biasreg::est {

struct LeastSquaresOptions {
  SolverKind kind = SolverKind::gauss_newton;  ///< or levenberg_marquardt
  int max_iterations = 200;                    ///< normal-equation evaluations
  double step_tolerance = 1e-10;               ///< |delta_i| <= tol max(1, |x_i|)
  double initial_damping = 1e-3;               ///< LM mu, relative to diag(H)
};

struct LeastSquaresSummary {
  double initial_cost = 0.0;
  double final_cost = 0.0;
  int iterations = 0;
  Status status = Status::max_iterations;
};

template <class Problem>
LeastSquaresSummary solve_least_squares(Problem& problem, Eigen::VectorXd& x,
                                        const LeastSquaresOptions& options) {
  LeastSquaresSummary summary;
  const bool lm = options.kind == SolverKind::levenberg_marquardt;
  double damping = lm ? options.initial_damping : 0.0;
  double cost = problem.linearize(x);
  summary.initial_cost = cost;
  if (!std::isfinite(cost)) {
    summary.status = Status::singular;
    summary.final_cost = cost;
    return summary;
  }
  Eigen::VectorXd delta, trial;
  int stalled = 0;
  while (summary.iterations < options.max_iterations) {
    ++summary.iterations;
    const double accept_bound = cost + problem.cost_noise();
    bool accepted = false;
    double trial_cost = cost;
    for (int attempt = 0; attempt < 60 && !accepted; ++attempt) {
      if (lm || attempt == 0) {
        if (lm && attempt > 0) damping *= 10.0;
        if (!problem.step(damping, delta)) {
          if (lm && attempt < 59) continue;  // more damping regularises the blocks
          summary.status = Status::singular;
          summary.final_cost = cost;
          return summary;
        }
      } else {
        delta *= 0.5;  // Gauss-Newton: halve until J does not rise
      }
      trial = x + delta;
      trial_cost = problem.cost(trial);
      accepted = trial_cost <= accept_bound;
    }
    if (!accepted) {  // no step lowers J: x is the optimum to rounding
      summary.status = Status::converged;
      break;
    }
    if (lm) damping = std::max(damping * 0.1, 1e-12);
    stalled = trial_cost >= cost - problem.cost_noise() ? stalled + 1 : 0;
    bool small = true;
    for (Eigen::Index i = 0; i < x.size(); ++i) {
      if (std::abs(delta[i]) > options.step_tolerance * std::max(1.0, std::abs(trial[i]))) {
        small = false;
        break;
      }
    }
    x = trial;
    cost = problem.linearize(x);
    if (small || stalled >= detail::kStalledSteps) {
      summary.status = Status::converged;
      break;
    }
  }
  summary.final_cost = cost;
  return summary;
}

}  // namespace biasreg::est
