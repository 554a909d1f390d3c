// Trajectory maximum likelihood on the general model.  DESIGN G3.
//
// Unknowns: every estimated bias and every target's motion parameters.  Cost:
// the sum of squared whitened residuals of all reports (registration_problem.hpp),
// minimised by Gauss-Newton or Levenberg-Marquardt (least_squares_solver.hpp)
// with each target's block eliminated by Schur complement: O(reports) per
// iteration.  Covariance: the bias block of the inverse Gauss-Newton
// information at the solution.
//
// The start uses no truth (DESIGN G8): estimated biases 0, known ones at
// their values, but each estimated bearing bias from a closed-form alignment
// of the radar's plots to the reference (a rotation about its site) or to the
// first radar's picture (a 2-D rigid fit); each target's motion fitted to its
// reference fixes, or, for a target no reference reports, to its radar plots
// converted with those biases.  A solve whose fit fails the test of G8 starts
// again from there (when it was warm-started) and, when a radar with an
// estimated bearing bias met no reference, from rotated starts, and keeps
// the lowest cost; it ends `poor_fit` when none passes.
#pragma once

#include <Eigen/Core>
#include <array>
#include <span>
#include <vector>

#include "estimators/estimator_registry.hpp"
#include "estimators/least_squares_solver.hpp"
#include "estimators/registration_problem.hpp"
#include "estimators/robust_loss.hpp"

namespace biasreg::est {

struct TrajectoryMlOptions {
  LeastSquaresOptions solver;
  RobustLoss loss;  ///< DESIGN D6
  /// docs/DESIGN.md T5: each target's track in segments of at most this
  /// length, each with motion parameters of its own (0: one motion a target).
  double segment_s = 0.0;
  /// T5: while the fit fails G8, each segment whose own fit fails it is cut
  /// in halves, down to this length (0: never).
  double min_segment_s = 5.0;
};

/// A track as (measured time, position) points in time order.
struct TrackPoint {
  double time_s;
  Eigen::Vector2d position_m;
};

/// The start described above.
Eigen::VectorXd initial_guess(const RegistrationProblem& problem);
/// The same into x, with buffers kept between calls.
struct StartScratch {
  std::vector<double> times;
  std::vector<Eigen::Vector2d> points;
  std::vector<std::vector<TrackPoint>> fixes, plots;
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> pairs;
  std::vector<double> rotation, psi;
  std::vector<char> aligned, fitted;
  std::vector<double> height_times, heights;
  std::vector<double> distances, sorted;  // the robust start's trimming
  /// The reports' indices grouped by target (target j's are
  /// by_target[first[j]] .. by_target[first[j + 1]] - 1, in report order).
  std::vector<std::size_t> by_target, first, next;
};
void initial_guess(const RegistrationProblem& problem, Eigen::VectorXd& x, StartScratch& scratch);
/// Its parts: the estimated bearing biases aligned in closed form (added to
/// x's), then every target's motion fitted with x's biases.
void align_bearings(const RegistrationProblem& problem, Eigen::VectorXd& x, StartScratch& scratch);
void fit_targets(const RegistrationProblem& problem, Eigen::VectorXd& x, StartScratch& scratch);
/// After align_bearings: whether some estimated bearing bias belongs to a
/// radar no reference met (its alignment leaves the common rotation of the
/// bearings unseen, so the solve also tries the turned starts).
bool rotation_unseen(const RegistrationProblem& problem, const StartScratch& scratch);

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
  /// From `start` (a full x) or, when null, from initial_guess(); then, while
  /// the fit fails G8, from the restarts described above (with `restart`
  /// false, a solve from `start` is the only attempt).
  const RegistrationEstimate& solve(std::span<const model::Report> reports,
                                    const Eigen::VectorXd* start, bool restart = true);

  /// The common turns of the bearing biases tried after the aligned start.
  static constexpr std::array<double, 3> kTurns{1.5707963267948966, -1.5707963267948966,
                                                3.141592653589793};

  // The solver's interface (least_squares_solver.hpp).
  double linearize(const Eigen::VectorXd& x);
  double cost_noise() const { return system_.cost_noise; }
  bool step(double damping, Eigen::VectorXd& delta);
  double trial_cost(const Eigen::VectorXd& x);

 private:
  void solve_from_x();  // result_ from result_.x, judged by G8
  void turn_bearings(Eigen::VectorXd& x, double angle) const;
  model::RegistrationSetup setup_;
  TrajectoryMlOptions options_;
  RegistrationProblem problem_;
  ArrowheadSystem system_, trial_system_;
  Eigen::VectorXd trial_x_;  // where trial_system_ was built, while have_trial_
  bool have_trial_ = false;
  ArrowheadWorkspace work_;
  Eigen::VectorXd delta_, trial_;
  StartScratch scratch_;
  RegistrationEstimate result_, best_;
};

/// The registry entry `trajectory-ml` (estimator_registry.hpp).  Its runner
/// starts each evaluation from the previous one's estimate.
extern const EstimatorEntry kTrajectoryMlEstimator;

}  // namespace biasreg::est
