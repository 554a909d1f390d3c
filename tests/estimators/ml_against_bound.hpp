// A Monte Carlo of trajectory ML against the bound G4, shared by the plane's
// and the earth's tests (DESIGN G3, G4, A5).
#pragma once

#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cmath>
#include <cstdint>
#include <vector>

#include "estimators/registration_bound.hpp"
#include "estimators/trajectory_ml.hpp"
#include "model/registration_setup.hpp"
#include "sim/registration_world.hpp"

namespace biasreg::test {

struct AgainstBound {
  Eigen::VectorXd efficiency;  ///< per estimated bias, sqrt(mean squared error / G4)
  double nees = 0.0;           ///< mean over the trials, against each fit's own covariance
  int not_converged = 0;
  int trials = 0;
};

/// `trials` trials of `truth` over [0, duration], the estimator told what
/// model::known_to_estimators tells it.
inline AgainstBound trajectory_ml_against_bound(const model::RegistrationSetup& truth,
                                                double duration_s, std::uint64_t seed,
                                                int trials) {
  const auto schedule = sim::report_schedule(truth, duration_s);
  const Eigen::MatrixXd bound = est::registration_bound(truth, schedule);
  const model::ParameterLayout layout(truth);
  const int nb = layout.bias_count();
  const Eigen::VectorXd beta = layout.pack(truth).head(nb);
  const model::RegistrationSetup known = model::known_to_estimators(truth);
  std::vector<model::Report> reports(schedule.size());
  Eigen::VectorXd squared = Eigen::VectorXd::Zero(nb);
  AgainstBound out;
  out.trials = trials;
  for (int trial = 0; trial < trials; ++trial) {
    sim::generate_reports(truth, schedule, seed, 0, static_cast<std::uint64_t>(trial), reports);
    const est::RegistrationEstimate r = est::estimate_trajectory_ml(known, reports, {});
    if (r.summary.status != est::Status::converged) ++out.not_converged;
    const Eigen::VectorXd error = r.x.head(nb) - beta;
    squared += error.cwiseProduct(error) / trials;
    out.nees += error.dot(r.bias_covariance.inverse() * error) / trials;
  }
  out.efficiency = (squared.array() / bound.diagonal().array()).sqrt();
  return out;
}

/// Over M = 60 trials: every fit converged, RMSE^2 / G4 per bias ~
/// chi2(60)/60 (1e-4 quantiles 0.32 and 1.68: efficiency in [0.57, 1.30]),
/// the mean NEES over n biases within 3.9 sd, sqrt(2 n / M), of n.
inline void expect_at_bound(const AgainstBound& r, const model::ParameterLayout& layout) {
  ASSERT_EQ(r.trials, 60) << "the efficiency band is for 60 trials";
  EXPECT_EQ(r.not_converged, 0);
  for (int i = 0; i < layout.bias_count(); ++i) {
    EXPECT_GE(r.efficiency[i], 0.57) << layout.name(i);
    EXPECT_LE(r.efficiency[i], 1.30) << layout.name(i);
  }
  const double n = layout.bias_count();
  EXPECT_NEAR(r.nees, n, 3.9 * std::sqrt(2.0 * n / r.trials));
}

}  // namespace biasreg::test
