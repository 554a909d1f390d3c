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

#include "estimators/estimator_registry.hpp"
#include "estimators/least_squares_solver.hpp"
#include "estimators/registration_problem.hpp"

namespace biasreg::est {

struct TrajectoryMlOptions {
  LeastSquaresOptions solver;
};

/// The start described above.
Eigen::VectorXd initial_guess(const RegistrationProblem& problem);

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

/// The registry entry `trajectory-ml` (estimator_registry.hpp).  Its runner
/// starts each evaluation from the previous one's estimate.
extern const EstimatorEntry kTrajectoryMlEstimator;

}  // namespace biasreg::est
