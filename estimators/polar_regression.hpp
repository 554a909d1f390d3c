// Polar regression on the general model.  DESIGN G6 (generalises P1).
//
// For each radar report stamped t of a target that a reference reports, a
// weighted straight line through the target's reference fixes within half the
// radar's scan period of t (and at least the fixes bracketing t) gives the
// reference position p_g and velocity v_g at t, and the variance v of p_g per
// axis.  In the radar's polar frame (r_g, th_g, rdot_g, thdot_g) the radar's
// biases enter linearly,
//   r_m - r_g        = dr + g r_g - rdot_g tau   (weight 1 / (s_r^2 + v)),
//   wrap(th_m - th_g) = dth - thdot_g tau         (weight 1 / (s_th^2 + v / r_g^2)),
// with the known biases moved to the left.  Each radar's estimated biases are
// the weighted least-squares solution of its 4 x 4 normal equations: closed
// form, O(1) per report.  A report is used once a fix later than t + T/2
// exists (its window is complete) and a fix at or before t does; reports of
// targets no reference reports are not used.  The approximations
// (interpolation, the neglected g tau and errors in v_g) are what the harness
// measures against G4.
#pragma once

#include <Eigen/Core>
#include <span>
#include <string>
#include <vector>

#include "estimators/estimator_registry.hpp"
#include "model/registration_setup.hpp"

namespace biasreg::est {

/// Why polar regression does not apply to `setup` (empty when it does): a
/// radar with an estimated bias must see a target that a reference reports.
std::string polar_regression_unsupported(const model::RegistrationSetup& setup);

/// The estimator over reports in stamp order, fed report by report.
class PolarRegression {
 public:
  /// Buffers for up to `reports` reports.  The setup's biases are the known
  /// values (estimated ones are ignored).
  PolarRegression(const model::RegistrationSetup& setup, std::size_t reports);
  PolarRegression(const PolarRegression&) = delete;
  PolarRegression& operator=(const PolarRegression&) = delete;
  void reset();
  /// The next report; stamps must not decrease.
  void add(const model::Report& report);
  /// The estimate from the reports so far: x holds the biases only.
  const RegistrationEstimate& estimate();

 private:
  struct Fix {
    double time_s;
    Eigen::Vector2d position_m;
    double weight;  // 1 / sigma^2
  };
  struct Pending {  // one (radar, target) pair's radar reports awaiting their window
    std::vector<model::Report> reports;
    std::size_t next = 0;  // the first not yet used or dropped
    std::size_t left = 0;  // a fix index at or before the window's start
  };
  void drain(int radar, int target);
  void use(int radar, const model::Report& report, Pending& pending);

  model::RegistrationSetup setup_;
  model::ParameterLayout layout_;
  std::vector<std::vector<Fix>> fixes_;  // per target, in stamp order
  std::vector<bool> referenced_;         // per target
  std::vector<Pending> pending_;         // radar-major
  // Per radar: sum A^T W A, sum A^T W y, sum y^T W y over the four biases,
  // the known ones already moved into y.
  std::vector<Eigen::Matrix4d> normal_;
  std::vector<Eigen::Vector4d> rhs_;
  std::vector<double> yy_;
  std::vector<int> used_;
  RegistrationEstimate result_;
};

/// The registry entry `polar-regression` (estimator_registry.hpp).
extern const EstimatorEntry kPolarRegressionEstimator;

}  // namespace biasreg::est
