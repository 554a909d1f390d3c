// The one nonlinear least-squares solver of the project: Gauss-Newton,
// Levenberg-Marquardt and (for problems that offer it) steepest descent,
// for a cost J(x) = sum of squared whitened residuals whose normal equations
// the problem builds and solves itself, so each problem can use its own
// structure: two unknowns in closed form (WNLS, bias_problem.hpp), the per-step
// position blocks of exact ML (DESIGN X1), the per-target arrowhead of
// trajectory ML (DESIGN G3).  DESIGN 3 (solvers).
//
// A Problem provides, for its vector type V (Eigen::Vector2d, Eigen::VectorXd,
// or an Eigen::Map over storage the problem owns, so a solve need not allocate):
//   double linearize(const V& x);          // normal equations H, g at x; returns J(x)
//   double cost_noise() const;             // rounding bound of J at the last linearize
//   bool step(double damping, V& delta);   // (H + damping diag H) delta = -g; false if singular
//   double trial_cost(const V& x);         // J(x); may keep what it computed for linearize(x)
//   bool descent_step(V& delta);           // optional: steepest descent in the diag(H) scaling
//
// One iteration (DESIGN 3):
//   Gauss-Newton: the full step, halved until J(x + delta) <= J(x) + cost_noise.
//     A full step already below the step tolerance is taken without its cost:
//     it cannot change J beyond rounding.
//   Levenberg-Marquardt: damping mu (relative to diag H) times 10 until the step
//     is accepted, then divided by 10 (never below 1e-12).
//   Steepest descent: the minimum of the Gauss-Newton model along
//     -diag(H)^-1 g, then halved as Gauss-Newton.
// The solve ends converged when an accepted step has |delta_i| <= step_tolerance
// max(1, |x_i|) in every component; when no step lowers J (x is the optimum to
// rounding); or (Gauss-Newton, LM) after kStalledSteps accepted steps in a row
// that each lowered J by no more than cost_noise.  The last test matters for an
// ill-conditioned J whose rounding (~eps r^2 sum W for the running-sum form at
// tens of km) makes the model's steps wander just above the step tolerance: the
// model's best step no longer changes J, so x is the optimum to working
// precision.  One or two such steps are common in a normal convergence; four
// in a row are not.  (Steepest descent lowers J by less than cost_noise per
// step long before the optimum, so the test is left out for it.)  A trial
// point is accepted within cost_noise of J(x) so that rounding alone never
// rejects a step near the optimum.
//
// The problem is linearised at the start of every iteration after the first,
// not after the last accepted step: `linearize` is where an iteratively
// reweighted problem re-evaluates its weights, and the solution of a
// converged solve is the accepted point.  A caller that needs the normal
// equations at the solution (a covariance) asks its problem for them.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <string_view>

#include "estimators/observation.hpp"

namespace biasreg::est {

enum class SolverKind { gauss_newton, levenberg_marquardt, steepest_descent };
bool parse_solver_kind(std::string_view name, SolverKind& kind);
std::string_view to_string(SolverKind kind);

struct LeastSquaresOptions {
  SolverKind kind = SolverKind::gauss_newton;
  int max_iterations = 200;       ///< iterations (normal-equation evaluations)
  double step_tolerance = 1e-10;  ///< |delta_i| <= tol max(1, |x_i|)
  double initial_damping = 1e-3;  ///< LM mu, relative to diag(H)
};

struct LeastSquaresSummary {
  double initial_cost = 0.0;
  double final_cost = 0.0;  ///< J at the returned x
  int iterations = 0;
  Status status = Status::max_iterations;
  FitTest fit;       ///< DESIGN G8, filled by the estimator (goodness_of_fit.hpp)
  int attempts = 0;  ///< starts tried (trajectory ML restarts, DESIGN G8); 0: no restarts
  int dropped = 0;   ///< reports beyond the gate of a first fit (DESIGN D6)
};

inline constexpr int kStalledSteps = 4;

/// |delta_i| <= tolerance max(1, |x_i|) for every i.
template <class A, class B>
bool step_is_small(const Eigen::MatrixBase<A>& delta, const Eigen::MatrixBase<B>& x,
                   double tolerance) {
  for (Eigen::Index i = 0; i < delta.size(); ++i) {
    if (std::abs(delta[i]) > tolerance * std::max(1.0, std::abs(x[i]))) return false;
  }
  return true;
}

namespace detail {

// A solve between two iterations.
struct SolveState {
  LeastSquaresSummary summary;
  double cost = 0.0;
  double damping = 0.0;
  int stalled = 0;
};

template <class Problem, class Vector>
[[gnu::always_inline]] inline SolveState start_solve(Problem& problem, const Vector& x,
                                                     const LeastSquaresOptions& options) {
  SolveState s;
  s.damping = options.initial_damping;
  s.cost = problem.linearize(x);
  s.summary.initial_cost = s.cost;
  s.summary.final_cost = s.cost;
  return s;
}

// One iteration (the file comment); true when the solve has ended, its
// summary then complete.
template <class Problem, class Vector>
[[gnu::always_inline]] inline bool iterate_solve(Problem& problem, Vector& x, Vector& delta,
                                                 Vector& trial, const LeastSquaresOptions& options,
                                                 SolveState& s) {
  LeastSquaresSummary& summary = s.summary;
  const bool lm = options.kind == SolverKind::levenberg_marquardt;
  const bool descent = options.kind == SolverKind::steepest_descent;
  const auto end = [&] {
    summary.final_cost = s.cost;
    return true;
  };
  if (summary.iterations >= options.max_iterations) return end();
  ++summary.iterations;
  if (summary.iterations > 1) s.cost = problem.linearize(x);
  if (!std::isfinite(s.cost)) {
    summary.status = Status::singular;
    return end();
  }
  const double accept_bound = s.cost + problem.cost_noise();
  bool accepted = false;
  int small = -1;  // step_is_small(delta, trial) once known, else -1
  double trial_cost = s.cost;
  if (lm) {
    bool solvable = false;
    for (int attempt = 0; attempt < 60 && !accepted; ++attempt) {
      if (attempt > 0) s.damping *= 10.0;
      if (!problem.step(s.damping, delta)) continue;  // more damping regularises
      solvable = true;
      trial = x + delta;
      trial_cost = problem.trial_cost(trial);
      accepted = trial_cost <= accept_bound;
    }
    if (!solvable) {
      summary.status = Status::singular;
      return end();
    }
    if (accepted) s.damping = std::max(s.damping * 0.1, 1e-12);
  } else {
    bool solvable;
    if constexpr (requires { problem.descent_step(delta); }) {
      solvable = descent ? problem.descent_step(delta) : problem.step(0.0, delta);
    } else {
      solvable = !descent && problem.step(0.0, delta);
    }
    if (!solvable) {
      summary.status = Status::singular;
      return end();
    }
    trial = x + delta;
    if (!descent) {
      small = step_is_small(delta, trial, options.step_tolerance) ? 1 : 0;
      accepted = small == 1;  // below the tolerance: J cannot change beyond rounding
    }
    for (int halving = 0; halving < 60 && !accepted; ++halving) {
      if (halving > 0) {
        delta *= 0.5;
        trial = x + delta;
        small = -1;
      }
      trial_cost = problem.trial_cost(trial);
      accepted = trial_cost <= accept_bound;
    }
  }
  if (!accepted) {  // no step lowers J: x is the optimum to rounding
    summary.status = Status::converged;
    return end();
  }
  s.stalled = !descent && trial_cost >= s.cost - problem.cost_noise() ? s.stalled + 1 : 0;
  x = trial;
  s.cost = trial_cost;
  if (s.stalled >= kStalledSteps ||
      (small >= 0 ? small == 1 : step_is_small(delta, x, options.step_tolerance))) {
    summary.status = Status::converged;
    return end();
  }
  return false;
}

}  // namespace detail

/// Minimises the problem's J from x (overwritten with the solution).  `delta`
/// and `trial` are work vectors of x's size; with Map vectors over reserved
/// storage the solve allocates nothing.
template <class Problem, class Vector>
LeastSquaresSummary solve_least_squares(Problem& problem, Vector& x, Vector& delta, Vector& trial,
                                        const LeastSquaresOptions& options) {
  detail::SolveState s = detail::start_solve(problem, x, options);
  while (!detail::iterate_solve(problem, x, delta, trial, options, s)) {
  }
  return s.summary;
}

/// Two independent solves, their iterations interleaved: each gives what
/// solve_least_squares would, to the bit, while the other's arithmetic
/// fills the time one waits on its own (a small problem's iteration is one
/// long chain of dependent operations).
template <class Problem, class Vector>
void solve_least_squares_two(Problem& a, Vector& xa, Problem& b, Vector& xb,
                             const LeastSquaresOptions& options, LeastSquaresSummary& out_a,
                             LeastSquaresSummary& out_b) {
  typename Vector::PlainObject delta_a(xa.size()), trial_a(xa.size());
  typename Vector::PlainObject delta_b(xb.size()), trial_b(xb.size());
  detail::SolveState sa = detail::start_solve(a, xa, options);
  detail::SolveState sb = detail::start_solve(b, xb, options);
  bool done_a = false, done_b = false;
  while (!done_a || !done_b) {
    if (!done_a) done_a = detail::iterate_solve(a, xa, delta_a, trial_a, options, sa);
    if (!done_b) done_b = detail::iterate_solve(b, xb, delta_b, trial_b, options, sb);
  }
  out_a = sa.summary;
  out_b = sb.summary;
}

/// The same with work vectors of its own (allocates for dynamic sizes).
template <class Problem, class Vector>
LeastSquaresSummary solve_least_squares(Problem& problem, Vector& x,
                                        const LeastSquaresOptions& options) {
  typename Vector::PlainObject delta(x.size()), trial(x.size());
  return solve_least_squares(problem, x, delta, trial, options);
}

}  // namespace biasreg::est
