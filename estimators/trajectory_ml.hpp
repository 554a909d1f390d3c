// Trajectory maximum likelihood on the general model.  DESIGN G3.
//
// Unknowns: every estimated bias and every target's motion parameters.  Cost:
// the sum of squared whitened residuals of all reports (registration_problem.hpp),
// minimised by Gauss-Newton or Levenberg-Marquardt (least_squares_solver.hpp)
// with each target's block eliminated by Schur complement: O(reports) per
// iteration.  Covariance: the bias block of the inverse Gauss-Newton
// information at the solution.
//
// The start uses no truth: estimated biases 0, known ones at their values;
// each target's motion fitted to its reference fixes, or, for a target no
// reference reports, to its radar plots converted with those biases.
#pragma once

#include <Eigen/Core>
#include <span>
#include <vector>

#include "estimators/estimator_registry.hpp"
#include "estimators/least_squares_solver.hpp"
#include "estimators/registration_problem.hpp"

namespace biasreg::est {

struct TrajectoryMlOptions {
  LeastSquaresOptions solver;
};

/// The start described above.
Eigen::VectorXd initial_guess(const RegistrationProblem& problem);
/// The same into x, with buffers kept between calls.
struct StartScratch {
  std::vector<double> times;
  std::vector<Eigen::Vector2d> points;
};
void initial_guess(const RegistrationProblem& problem, Eigen::VectorXd& x, StartScratch& scratch);

/// Fits a motion of `kind` to positions p_k at times t_k (least squares; for a
/// constant turn an approximate closed form that the solver refines).
model::MotionParameters fit_motion(model::MotionKind kind, std::span<const double> times_s,
                                   std::span<const Eigen::Vector2d> positions_m);

/// Every report at once.  `setup`'s biases are the known values; estimated
/// ones are ignored and start at 0 (or at `start`, a full x, when given).
RegistrationEstimate estimate_trajectory_ml(const model::RegistrationSetup& setup,
                                            std::span<const model::Report> reports,
                                            const TrajectoryMlOptions& options,
                                            const Eigen::VectorXd* start = nullptr);

/// One setup's solves, with every buffer kept between them: after the first
/// solve of a given number of reports or fewer, a solve allocates nothing.
/// Not copyable (the problem refers to the setup it holds).
class TrajectoryMlSolver {
 public:
  TrajectoryMlSolver(const model::RegistrationSetup& setup, const TrajectoryMlOptions& options);
  TrajectoryMlSolver(const TrajectoryMlSolver&) = delete;
  TrajectoryMlSolver& operator=(const TrajectoryMlSolver&) = delete;
  /// From `start` (a full x) or, when null, from initial_guess().
  const RegistrationEstimate& solve(std::span<const model::Report> reports,
                                    const Eigen::VectorXd* start);

  // The solver's interface (least_squares_solver.hpp).
  double linearize(const Eigen::VectorXd& x);
  double cost_noise() const { return system_.cost_noise; }
  bool step(double damping, Eigen::VectorXd& delta);
  double trial_cost(const Eigen::VectorXd& x) const;

 private:
  model::RegistrationSetup setup_;
  TrajectoryMlOptions options_;
  RegistrationProblem problem_;
  ArrowheadSystem system_;
  ArrowheadWorkspace work_;
  Eigen::VectorXd delta_, trial_;
  StartScratch scratch_;
  RegistrationEstimate result_;
};

/// The registry entry `trajectory-ml` (estimator_registry.hpp).  Its runner
/// starts each evaluation from the previous one's estimate.
extern const EstimatorEntry kTrajectoryMlEstimator;

}  // namespace biasreg::est
