// Two-parameter problems (the paper's beta = (dr, dth)) on the project's one
// solver (least_squares_solver.hpp).  DESIGN 3 (solvers).
//
// A two-parameter problem returns, at any beta, its cost and its Gauss-Newton
// normal equations in closed form:
//   static constexpr bool kReweighted;           // weights depend on beta (IRLS)
//   void relinearize(const Bias& beta);          // re-evaluates them (IRLS only)
//   NormalEquations normal(const Bias& beta) const;
//   double cost(const Bias& beta) const;
// solve_bias wraps it for the solver.  Everything is a fixed-size Eigen type,
// so no solve allocates.  For fixed weights the normal equations of an
// accepted trial point are those of the next iteration, so a trial evaluates
// them instead of the cost alone and the next linearisation reuses them.
#pragma once

#include <Eigen/Core>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>

#include "estimators/least_squares_solver.hpp"
#include "estimators/observation.hpp"

namespace biasreg::est {

using SolverOptions = LeastSquaresOptions;

struct NormalEquations {
  Eigen::Matrix2d hessian;   ///< sum J^T W J
  Eigen::Vector2d gradient;  ///< sum J^T W eps (half the gradient of J)
  double cost;               ///< J(beta)
  double cost_noise;         ///< rounding bound of J(beta)
};

inline bool invertible(const Eigen::Matrix2d& m) {
  const double det = m.determinant();
  return std::isfinite(det) && det > 1e-300 * std::max(1.0, m.cwiseAbs().maxCoeff());
}

namespace detail {

template <class Problem>
class TwoParameterProblem {
 public:
  explicit TwoParameterProblem(Problem& problem) : problem_(problem) {}

  double linearize(const Bias& beta) {
    if (!Problem::kReweighted && have_trial_ && trial_beta_ == beta) {
      current_ = trial_;
    } else {
      problem_.relinearize(beta);
      current_ = problem_.normal(beta);
    }
    return current_.cost;
  }
  double cost_noise() const { return current_.cost_noise; }
  bool step(double damping, Bias& delta) const {
    if (!invertible(current_.hessian)) return false;
    if (damping == 0.0) {
      delta = -current_.hessian.inverse() * current_.gradient;
    } else {
      const Eigen::Matrix2d diag = current_.hessian.diagonal().asDiagonal();
      delta = -(current_.hessian + damping * diag).inverse() * current_.gradient;
    }
    return true;
  }
  // The paper's "direction which drops most rapidly", measured in the
  // parameter scaling diag(H) (metres and radians differ by 10^3 or more, so
  // the unscaled gradient would crawl); the first trial is the minimum of the
  // Gauss-Newton model along it.
  bool descent_step(Bias& delta) const {
    if (!invertible(current_.hessian)) return false;
    const Eigen::Vector2d direction =
        -current_.gradient.cwiseQuotient(current_.hessian.diagonal());
    const double curvature = direction.dot(current_.hessian * direction);
    const double slope = -direction.dot(current_.gradient);
    delta = (curvature > 0.0 ? slope / curvature : 1.0) * direction;
    return true;
  }
  double trial_cost(const Bias& beta) {
    if constexpr (Problem::kReweighted) {
      return problem_.cost(beta);
    } else {
      trial_ = problem_.normal(beta);
      trial_beta_ = beta;
      have_trial_ = true;
      return trial_.cost;
    }
  }
  /// The normal equations at `beta` if they were evaluated there, else at the
  /// last linearisation (within one step tolerance of `beta`).
  const NormalEquations& at(const Bias& beta) const {
    return !Problem::kReweighted && have_trial_ && trial_beta_ == beta ? trial_ : current_;
  }

 private:
  Problem& problem_;
  NormalEquations current_{};
  NormalEquations trial_{};
  Bias trial_beta_ = Bias::Zero();
  bool have_trial_ = false;
};

}  // namespace detail

namespace detail {

template <class Problem>
BiasEstimate bias_estimate(const TwoParameterProblem<Problem>& adapted, const Bias& beta,
                           const LeastSquaresSummary& summary) {
  BiasEstimate result;
  result.bias = beta;
  result.iterations = summary.iterations;
  result.status = summary.status;
  result.final_cost = summary.final_cost;
  if (summary.status != Status::singular) result.covariance = adapted.at(beta).hessian.inverse();
  return result;
}

}  // namespace detail

/// Minimises the problem's J from `initial`; the covariance is (sum J^T W J)^-1
/// at the solution (fixed weights) or at the last linearisation (reweighted).
template <class Problem>
BiasEstimate solve_bias(Problem& problem, const Bias& initial, const SolverOptions& options) {
  detail::TwoParameterProblem<Problem> adapted(problem);
  Bias beta = initial, delta, trial;
  const LeastSquaresSummary summary = solve_least_squares(adapted, beta, delta, trial, options);
  return detail::bias_estimate(adapted, beta, summary);
}

/// Two problems' solve_bias, interleaved (solve_least_squares_two).
template <class Problem>
void solve_bias_two(Problem& a, const Bias& initial_a, Problem& b, const Bias& initial_b,
                    const SolverOptions& options, BiasEstimate& out_a, BiasEstimate& out_b) {
  detail::TwoParameterProblem<Problem> adapted_a(a), adapted_b(b);
  Bias beta_a = initial_a, beta_b = initial_b;
  LeastSquaresSummary summary_a, summary_b;
  solve_least_squares_two(adapted_a, beta_a, adapted_b, beta_b, options, summary_a, summary_b);
  out_a = detail::bias_estimate(adapted_a, beta_a, summary_a);
  out_b = detail::bias_estimate(adapted_b, beta_b, summary_b);
}

}  // namespace biasreg::est
