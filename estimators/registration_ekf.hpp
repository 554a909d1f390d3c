// The augmented-state filter on the general model.  DESIGN G7.
//
// State: every target's (p, v) at the current time, then every estimated bias
// (model::ParameterLayout's order).  In the plane p = (x, y); on the earth
// (DESIGN A5) p = (x, y, h), the target's point on the centre's plane and its
// height, the coordinates of its track (the centre's plane is its east and
// north to within the projection's scale), v their rates.  Reports are processed in stamp order:
//   predict  every target to the stamp, nearly constant velocity with white
//            acceleration sigma_a per axis (stationary targets keep v = 0 and
//            no process noise);
//   radar    DESIGN G1 (A3) with p(t - tau) = p - v tau (exact for constant
//            velocity), range gain and offsets; angle innovation wrapped;
//   reference  z = p + n, linear.
// The radar update is the EKF's linearisation or, with `unscented`, the
// unscented transform over the states the report depends on (the target's and
// the radar's estimated biases) with the rest updated through their
// covariance with those.
//
// A target enters the filter at its second report from the sensor of its
// first, with a later measured time (a stationary one at its first report);
// a target that a reference reports enters from the reference's fixes alone
// (its earlier radar reports are not used), so that a large bias does not
// make its entry nonlinear: position and velocity from the two reports'
// positions at their measured times (a radar report converted with the
// current bias estimate), v = (g2 - g1) / (t2 - tau2 - t1 + tau1), p = g2 + v
// tau2, with the covariance of that map (numerical Jacobians) over the two
// reports' noise and the bias states, cross-covariances included.  On the
// earth the height comes from the reports (a fix's, an SSR's altitude) or,
// from a PSR's alone, is 9 km with a sigma of 3 km (the plot located at it,
// the sigma carried through that location) and its climb 0 with a sigma of
// 15 m/s.  The biases start at 0
// (known ones are not states) with the prior sigmas.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <array>
#include <span>
#include <vector>

#include "estimators/estimator_registry.hpp"
#include "estimators/robust_loss.hpp"
#include "model/registration_setup.hpp"

namespace biasreg::est {

struct RegistrationEkfOptions {
  bool unscented = false;
  double accel_sigma_mps2 = 1.5;
  /// Prior sigmas of the bias kinds (range_bias m, bearing_bias rad, ...),
  /// by default the bias table's.
  model::RadarBiases prior_bias_sigma = default_prior();
  /// DESIGN D6: an innovation nu with d^2 = nu' S^-1 nu beyond the gate is
  /// not used (and counted); a robust loss scales the update's gain by
  /// w = rho'(d^2), with the covariance of that gain, P -= (2 w - w^2) K S K'.
  RobustLoss loss;

  static model::RadarBiases default_prior() {
    model::RadarBiases sigma;
    for (const model::BiasKindInfo& info : model::kBiasTable) {
      sigma[static_cast<int>(info.kind)] = info.prior_sigma;
    }
    return sigma;
  }
};

class RegistrationEkf {
 public:
  RegistrationEkf(const model::RegistrationSetup& setup, const RegistrationEkfOptions& options);
  RegistrationEkf(const RegistrationEkf&) = delete;
  RegistrationEkf& operator=(const RegistrationEkf&) = delete;
  void reset();
  /// The next report; stamps must not decrease.
  void add(const model::Report& report);
  /// The biases (x holds them alone) and their covariance after the reports so far.
  const RegistrationEstimate& estimate();

  int state_size() const { return static_cast<int>(x_.size()); }
  const Eigen::VectorXd& state() const { return x_; }
  const Eigen::MatrixXd& covariance() const { return P_; }

 private:
  int target_offset(int target) const { return target_states_ * target; }
  int bias_state(int bias) const { return bias_offset_ + bias; }
  /// A sensor's biases at the filter's state (a sensor without biases: 0).
  model::RadarBiases sensor_biases(int sensor) const;
  /// The report's noise covariance (R rows), from its sensor's noise model.
  template <int R>
  Eigen::Matrix<double, R, R> noise(const model::Report& report) const;
  void predict_to(double time_s);
  void initialize(int target, const model::Report& first, const model::Report& second);
  /// The update by one report of a target in the filter, through its
  /// sensor's measurement model, for a sensor of R rows.
  template <int R>
  void update(const model::Report& report);
  /// x += K nu, P -= K S K' for an R-row measurement, P H' in `PHt`.
  template <int R>
  void correct(const Eigen::Matrix<double, R, 1>& innovation, const Eigen::Matrix<double, R, R>& S,
               Eigen::MatrixXd& PHt, Eigen::MatrixXd& K);

  model::RegistrationSetup setup_;
  model::ParameterLayout layout_;
  model::Sensors sensors_;
  RegistrationEkfOptions options_;
  int axes_ = 2;           ///< of p: 2 in the plane, 3 on the earth
  int target_states_ = 4;  ///< p and v
  int bias_offset_ = 0;
  Eigen::VectorXd x_;
  Eigen::MatrixXd P_;
  double time_s_ = 0.0;
  bool started_ = false;
  long biased_updates_ = 0;  // updates by reports that carry biases
  double innovation_cost_ = 0.0;  // sum of nu' S^-1 nu over the updates
  double innovation_dof_ = 0.0;   // their dimensions
  int dropped_ = 0;               // innovations beyond the gate (DESIGN D6)
  long innovations_ = 0;          // every innovation, used or dropped
  std::vector<int> stage_;        // per target: 0 no report yet, 1 one report held, 2 in the filter
  std::vector<bool> referenced_;  // per target: a reference reports it
  std::vector<model::Report> first_;
  // One update's work: the states it touches (a target's p and v, its
  // radar's estimated biases), P H' and the gain (2 and 3 rows).
  static constexpr int kMaxTouched = 6 + model::kBiasKinds;
  int index_[kMaxTouched] = {};
  int count_ = 0;
  Eigen::MatrixXd PHt_, K_, PHt3_, K3_;
  RegistrationEstimate result_;
};

/// The general form of the `ekf` entry (ekf.hpp).
std::unique_ptr<RegistrationRunner> make_registration_ekf_runner(
    const model::RegistrationSetup& setup, const RegistrationEkfOptions& options);
RegistrationEstimate estimate_registration_ekf(const model::RegistrationSetup& setup,
                                               std::span<const model::Report> reports,
                                               const RegistrationEkfOptions& options);

}  // namespace biasreg::est
