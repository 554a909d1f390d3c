// The whitened least-squares problem of the general model and its arrowhead
// normal equations.  DESIGN G3, G4.
//
// Residuals, whitened by the report's sensor's noise model: a radar report
// gives (r_m - h_r, wrap(th_m - h_th)) / (s_r, s_th) with h from DESIGN G1; a
// reference fix gives (p_g - p_j(t)) / s_l.  A report depends on its radar's
// estimated biases and on one target's motion parameters, so the normal matrix
// H = A^T A is an arrowhead:
//   [ U    W_1 ... W_m ]      U   = sum over reports of A_b^T A_b
//   [ W_1' V_1         ]      V_j = sum over target j's reports of A_j^T A_j
//   [ ...       ...    ]      W_j = the bias-target coupling
// and the Schur complement S = U - sum_j W_j V_j^-1 W_j^T eliminates each
// target's block, so building and solving a step costs O(reports) plus the
// bias block's cube.  S^-1 is the bias block of H^-1 (the covariance of G3,
// the bound of G4 at the truth).
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <span>
#include <vector>

#include "estimators/robust_loss.hpp"
#include "model/registration_setup.hpp"

namespace biasreg::est {

/// A target's block: at most kMaxMotionParameters square, never on the heap.
using TargetMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0,
                                   model::kMaxMotionParameters, model::kMaxMotionParameters>;
using TargetVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, model::kMaxMotionParameters, 1>;

struct ArrowheadSystem {
  Eigen::MatrixXd bias_bias;                  ///< U
  Eigen::VectorXd bias_gradient;              ///< A_b^T residual
  std::vector<TargetMatrix> target_target;    ///< V_j
  std::vector<Eigen::MatrixXd> bias_target;   ///< W_j
  std::vector<TargetVector> target_gradient;  ///< A_j^T residual
  double cost = 0.0;                          ///< sum of rho(|whitened residual|^2)
  double cost_noise = 0.0;                    ///< a bound on the rounding of cost
};

class RegistrationProblem {
 public:
  RegistrationProblem(const model::RegistrationSetup& setup,
                      std::span<const model::Report> reports);
  const model::ParameterLayout& layout() const { return layout_; }
  const model::RegistrationSetup& setup() const { return setup_; }
  std::span<const model::Report> reports() const { return reports_; }
  /// Other reports of the same setup (e.g. a longer prefix of a trial); none
  /// of them dropped.
  void set_reports(std::span<const model::Report> reports) {
    reports_ = reports;
    dropped_.clear();
  }

  /// DESIGN D6: each report's loss (squared by default) and the gate.
  void set_loss(const RobustLoss& loss) { loss_ = loss; }
  const RobustLoss& loss() const { return loss_; }
  /// Drops every report beyond the loss's gate at x, on top of those
  /// already dropped; returns how many are dropped in all.
  int gate(const Eigen::VectorXd& x);
  bool dropped(std::size_t report) const { return !dropped_.empty() && dropped_[report] != 0; }
  /// The sum of squared whitened residuals of the reports kept, and their rows
  /// (DESIGN G8's cost and residual count).
  double squared_cost(const Eigen::VectorXd& x) const;
  double kept_rows() const;
  /// The unknowns those reports determine: every estimated bias and the
  /// parameters of each target with a report kept (G8's degrees of freedom
  /// are kept_rows() less these).
  int seen_unknowns() const;

  /// The models of the setup's sensors (a report's `sensor` indexes them).
  const model::Sensors& sensors() const { return sensors_; }

  /// The whitened residual of one report and its Jacobians with respect to
  /// the report's sensor's four biases (zero for a sensor without biases)
  /// and its target's motion parameters.
  /// Rows past the sensor's dimension are zero.
  struct Whitened {
    model::WhitenedResidual residual;
    model::BiasJacobian J_res_b;
    model::MotionJacobian J_res_theta;
  };
  Whitened whiten(const model::Report& report, const Eigen::VectorXd& x) const;
  /// Its residual alone (no Jacobians), to the same bits.
  model::WhitenedResidual residual(const model::Report& report, const Eigen::VectorXd& x) const;

  /// Cost and normal equations at x.
  void linearize(const Eigen::VectorXd& x, ArrowheadSystem& system) const;
  /// A system of the right shape with nothing in it.
  void clear(ArrowheadSystem& system) const;
  /// Adds one report's terms at x to the system, weighted by its loss
  /// (linearize() is clear() and accumulate() over every report kept) and
  /// by `weight` (the bound's detection probability, T3).
  void accumulate(const model::Report& report, const Eigen::VectorXd& x,
                  ArrowheadSystem& system, double weight = 1.0) const;
  double cost(const Eigen::VectorXd& x) const;

  /// The dense H = A^T A and A^T residual (tests, observability).
  void dense(const ArrowheadSystem& system, Eigen::MatrixXd& H, Eigen::VectorXd& g) const;

 private:
  const model::RegistrationSetup& setup_;
  std::span<const model::Report> reports_;
  model::ParameterLayout layout_;
  model::Sensors sensors_;
  RobustLoss loss_;
  std::vector<char> dropped_;  ///< by report; empty: none
  mutable std::vector<char> seen_;  ///< seen_unknowns' scratch
};

/// What solve_arrowhead works in, sized by its first solve: later solves of
/// the same shape allocate nothing.
struct ArrowheadWorkspace {
  Eigen::MatrixXd schur;                          ///< S
  Eigen::VectorXd rhs;                            ///< -(g_b - sum W_j V_j^-1 g_j)
  std::vector<Eigen::LDLT<TargetMatrix>> blocks;  ///< of V_j (damped)
  std::vector<Eigen::MatrixXd> v_inv_wt;          ///< V_j^-1 W_j^T
  Eigen::LDLT<Eigen::MatrixXd> schur_ldlt;
  TargetMatrix damped;
  TargetVector target_rhs;
  std::vector<char> unseen;  ///< by target: its block is zero (no report)
  /// By target: its block is singular, solved by a generalized inverse.
  std::vector<char> deficient;
  std::vector<TargetMatrix> generalized;
  int rank_deficiency = 0;  ///< the directions those blocks leave undetermined
  /// S has every target eliminated from it: false when the solve stopped at
  /// a block it could not invert (neither semi-definite nor finite), so S is
  /// the complement of only the targets before it.
  bool schur_complete = false;
};

/// Solves (H + damping diag(H)) delta = -g by the Schur complement; false
/// when the biases' block is singular.  A target whose block is exactly zero
/// (no report of it) is left out: its delta is 0 and it couples to nothing.
/// A target its reports determine only in part (a few plots: T1-T4) is
/// solved by a generalized inverse of its block, which leaves the biases'
/// information exact (W_j's rows lie in V_j's range) and moves its
/// parameters only where its reports see them.  `bias_covariance` receives S^-1 (undamped when
/// damping is 0).  delta must have the layout's size.
bool solve_arrowhead(const ArrowheadSystem& system, const model::ParameterLayout& layout,
                     double damping, Eigen::VectorXd& delta, Eigen::MatrixXd* bias_covariance,
                     ArrowheadWorkspace& work);
/// The same with a workspace of its own (allocates; delta is resized).
bool solve_arrowhead(const ArrowheadSystem& system, const model::ParameterLayout& layout,
                     double damping, Eigen::VectorXd& delta, Eigen::MatrixXd* bias_covariance);

}  // namespace biasreg::est
