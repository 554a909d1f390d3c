// Minimises a two-parameter least-squares cost J(beta) given by a problem that
// returns, at any beta, the cost and the Gauss-Newton normal equations.
// DESIGN 3 (solvers: gauss-newton, levenberg-marquardt, steepest-descent).
//
// No allocation while solving: everything is a fixed-size Eigen type.
//
// A Problem provides
//   static constexpr bool kReweighted;           // weights depend on beta (IRLS)
//   void relinearize(const Bias& beta);          // re-evaluates them (IRLS only)
//   NormalEquations normal(const Bias& beta) const;
//   double cost(const Bias& beta) const;
// For a problem with fixed weights the normal equations of an accepted trial
// point are those of the next iteration, so Gauss-Newton evaluates them there
// instead of the cost alone and saves one evaluation per iteration.
//
// Stopping tests (all solvers): an accepted step delta with
//   |delta_i| <= step_tolerance * max(1, |beta_i|) for both components,
// or (Gauss-Newton and LM) kStalledSteps accepted steps in a row none of which
// lowered J by more than its rounding bound cost_noise: the model's best step
// no longer changes J beyond rounding, so beta is the optimum to working
// precision.  (Steepest descent is left out: its zig-zag lowers J by less than
// cost_noise per step long before the optimum.)  Without the second test an ill-
// conditioned J (the running-sum form at tens of km, whose J and gradient carry
// rounding of ~eps r^2 sum W) wanders by rounding-sized steps just above the
// step tolerance until max_iterations.  One or two such steps are common in a
// normal convergence (the step tolerance then ends it); four in a row are not.
// A trial point is accepted when J(trial) <= J(beta) + cost_noise, where cost_noise
// is the problem's bound on the rounding error of J; without it a step near the
// optimum could be rejected for rounding alone and the solve would stop short.
#pragma once

#include <Eigen/Core>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <string_view>

#include "estimators/observation.hpp"

namespace biasreg::est {

enum class SolverKind { gauss_newton, levenberg_marquardt, steepest_descent };
bool parse_solver_kind(std::string_view name, SolverKind& kind);
std::string_view to_string(SolverKind kind);

struct SolverOptions {
  SolverKind kind = SolverKind::gauss_newton;
  int max_iterations = 500;       ///< normal-equation evaluations
  double step_tolerance = 1e-10;  ///< see the stopping test above
};

struct NormalEquations {
  Eigen::Matrix2d hessian;   ///< sum J^T W J
  Eigen::Vector2d gradient;  ///< sum J^T W eps (half the gradient of J)
  double cost;               ///< J(beta)
  double cost_noise;         ///< rounding bound of J(beta)
};

namespace detail {

inline constexpr int kStalledSteps = 4;

inline bool step_is_small(const Eigen::Vector2d& delta, const Bias& beta, double tolerance) {
  for (int i = 0; i < 2; ++i) {
    if (std::abs(delta[i]) > tolerance * std::max(1.0, std::abs(beta[i]))) return false;
  }
  return true;
}

inline bool invertible(const Eigen::Matrix2d& m) {
  const double det = m.determinant();
  return std::isfinite(det) && det > 1e-300 * std::max(1.0, m.cwiseAbs().maxCoeff());
}

}  // namespace detail

template <class Problem>
BiasEstimate solve_bias(Problem& problem, const Bias& initial, const SolverOptions& options) {
  BiasEstimate result;
  Bias beta = initial;
  double damping = 1e-3;  // Levenberg-Marquardt mu, relative to diag(H)
  result.status = Status::max_iterations;

  problem.relinearize(beta);
  NormalEquations ne = problem.normal(beta);
  NormalEquations next = ne;
  bool have_next = false;  // `next` holds the normal equations at the new beta

  int iteration = 0;
  int stalled = 0;  // accepted steps in a row that lowered J by <= cost_noise
  while (iteration < options.max_iterations) {
    ++iteration;
    if (have_next) {
      ne = next;
    } else if (iteration > 1) {
      problem.relinearize(beta);
      ne = problem.normal(beta);
    }
    have_next = false;
    if (!detail::invertible(ne.hessian) || !std::isfinite(ne.cost)) {
      result.status = Status::singular;
      break;
    }
    const double accept_bound = ne.cost + ne.cost_noise;
    // Cost at a trial point; for fixed weights the full normal equations there.
    auto try_point = [&](const Bias& trial_beta) {
      if constexpr (Problem::kReweighted) {
        return problem.cost(trial_beta);
      } else {
        next = problem.normal(trial_beta);
        return next.cost;
      }
    };

    Eigen::Vector2d delta;
    bool accepted = false;
    double trial_cost = ne.cost;
    switch (options.kind) {
      case SolverKind::gauss_newton: {
        // Gauss-Newton step, halved until the cost does not rise.  A full step
        // already below the tolerance is taken without evaluating its cost:
        // it cannot change J beyond rounding, and beta moves by <= tolerance.
        delta = -ne.hessian.inverse() * ne.gradient;
        if (detail::step_is_small(delta, beta + delta, options.step_tolerance)) {
          accepted = true;
          break;
        }
        for (int halving = 0; halving < 60 && !accepted; ++halving) {
          if (halving > 0) delta *= 0.5;
          trial_cost = try_point(beta + delta);
          accepted = trial_cost <= accept_bound;
        }
        break;
      }
      case SolverKind::levenberg_marquardt: {
        // (H + mu diag(H)) delta = -g; mu shrinks after a success, grows after a failure.
        const Eigen::Matrix2d diag = ne.hessian.diagonal().asDiagonal();
        for (int attempt = 0; attempt < 60 && !accepted; ++attempt) {
          if (attempt > 0) damping *= 10.0;
          delta = -(ne.hessian + damping * diag).inverse() * ne.gradient;
          trial_cost = try_point(beta + delta);
          accepted = trial_cost <= accept_bound;
        }
        if (accepted) damping = std::max(damping * 0.1, 1e-12);
        break;
      }
      case SolverKind::steepest_descent: {
        // The paper's "direction which drops most rapidly", measured in the
        // parameter scaling diag(H) (metres and radians differ by 10^3 or more,
        // so the unscaled gradient would crawl).  First trial step: the minimum
        // of the Gauss-Newton model along that direction; then backtracking.
        const Eigen::Vector2d direction = -ne.gradient.cwiseQuotient(ne.hessian.diagonal());
        const double curvature = direction.dot(ne.hessian * direction);
        const double slope = -direction.dot(ne.gradient);
        delta = (curvature > 0.0 ? slope / curvature : 1.0) * direction;
        for (int halving = 0; halving < 60 && !accepted; ++halving) {
          if (halving > 0) delta *= 0.5;
          trial_cost = try_point(beta + delta);
          accepted = trial_cost <= accept_bound;
        }
        break;
      }
    }
    if (!accepted) {  // no step lowers the cost: beta is the optimum to rounding
      result.status = Status::converged;
      break;
    }
    const bool model_step = options.kind != SolverKind::steepest_descent;
    stalled = model_step && trial_cost >= ne.cost - ne.cost_noise ? stalled + 1 : 0;
    beta += delta;
    ne.cost = trial_cost;
    have_next = !Problem::kReweighted;
    if (stalled >= detail::kStalledSteps ||
        detail::step_is_small(delta, beta, options.step_tolerance)) {
      result.status = Status::converged;
      break;
    }
  }
  result.bias = beta;
  result.iterations = iteration;
  if (result.status != Status::singular) {
    // Covariance (sum J^T W J)^-1 at the solution when the weights are fixed,
    // else at the last linearisation (within one step tolerance of it).
    const NormalEquations& at_solution = have_next ? next : ne;
    result.covariance = at_solution.hessian.inverse();
    result.final_cost = at_solution.cost;
  } else {
    result.final_cost = ne.cost;
  }
  return result;
}

}  // namespace biasreg::est
