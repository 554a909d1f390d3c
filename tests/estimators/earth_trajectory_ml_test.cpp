// Trajectory ML on the earth (DESIGN A5): noise-free reports give every
// bias back, and a Monte Carlo of noisy ones reaches the bound G4.
#include <cmath>

#include "ml_against_bound.hpp"
#include "estimators/trajectory_ml.hpp"
#include "registration_test_helpers.hpp"
#include "test_helpers.hpp"

namespace biasreg::est {
namespace {

TEST(EarthTrajectoryMl, RecoversEveryBiasFromNoiseFreeReports) {
  const model::RegistrationSetup truth = test::earth_setup();
  const auto reports = sim::report_schedule(truth, test::kEarthDuration);
  const RegistrationEstimate r =
      estimate_trajectory_ml(model::known_to_estimators(truth), reports, {});
  const model::ParameterLayout layout(truth);
  const Eigen::VectorXd x = layout.pack(truth);
  ASSERT_EQ(layout.bias_count(), 8);
  for (int i = 0; i < layout.size(); ++i) {
    EXPECT_NEAR(r.x[i], x[i], 1e-6 * (1.0 + std::abs(x[i]))) << layout.name(i);
  }
}

// Two PSRs (no altitude), two of the four aircraft without ADS-B: their
// heights come from the slant ranges alone.  Started level with the radar
// the solve sits on a saddle (the slant range does not change with the
// height there); started at the referenced traffic's height it finds every
// bias and both heights.
TEST(EarthTrajectoryMl, PsrOnlyTargetsStartAtTheTrafficsHeight) {
  model::RegistrationSetup truth = test::earth_setup();
  for (model::RadarSetup& radar : truth.radars) radar.reports_altitude = false;
  const auto reports = sim::report_schedule(truth, test::kEarthDuration);
  const RegistrationEstimate r =
      estimate_trajectory_ml(model::known_to_estimators(truth), reports, {});
  EXPECT_EQ(r.summary.status, Status::converged);
  const model::ParameterLayout layout(truth);
  const Eigen::VectorXd x = layout.pack(truth);
  for (int i = 0; i < layout.size(); ++i) {
    EXPECT_NEAR(r.x[i], x[i], 1e-5 * (1.0 + std::abs(x[i]))) << layout.name(i);
  }
}

// M = 60 trials: RMSE^2 / G4 per parameter ~ chi2(60)/60, whose 1e-4
// quantiles are 0.32 and 1.68, so the efficiency lies in [0.57, 1.30]; the
// mean NEES over 8 parameters has sd sqrt(2 x 8 / 60) = 0.52, band
// 8 +- 3.9 x 0.52.
TEST(EarthTrajectoryMl, ReachesTheBound) {
  constexpr int kTrials = 60;
  const model::RegistrationSetup truth = test::earth_setup();
  const model::ParameterLayout layout(truth);
  ASSERT_EQ(layout.bias_count(), 8);
  const test::AgainstBound r =
      test::trajectory_ml_against_bound(truth, test::kEarthDuration, 23, kTrials);
  test::expect_at_bound(r, layout);
}

}  // namespace
}  // namespace biasreg::est
