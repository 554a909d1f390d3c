// DESIGN G5 on the earth (A5): what radars without a reference can tell, as
// docs/reference.md ("What the earth's radars can tell") states it.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <cmath>

#include "app/config/observability.hpp"
#include "estimators/registration_bound.hpp"
#include "estimators/trajectory_ml.hpp"
#include "registration_test_helpers.hpp"

namespace biasreg::app {
namespace {

// The earth setup without its ADS-B, the radars estimating `estimated`
// (range, azimuth, gain, time), SSRs or PSRs, the first `radars` of them.
model::RegistrationSetup without_reference(std::array<bool, 4> estimated, bool ssr,
                                           std::size_t radars) {
  model::RegistrationSetup setup = test::earth_setup();
  setup.references.clear();
  setup.radars.resize(radars);
  for (model::RadarSetup& radar : setup.radars) {
    radar.estimated = estimated;
    radar.reports_altitude = ssr;
  }
  return setup;
}

std::string problem_of(const model::RegistrationSetup& setup) {
  int radar = 0;
  return observability_problem(setup, sim::report_schedule(setup, test::kEarthDuration), radar);
}

TEST(EarthObservability, WithoutAReferenceACommonTimeBiasIsTheTracks) {
  // Every bias of one radar, or a time bias on every radar: not observable
  // (a common time shift or turn of the picture is the targets' motion).
  EXPECT_NE(problem_of(without_reference({true, true, true, true}, true, 1)).find("time_bias"),
            std::string::npos);
  EXPECT_NE(problem_of(without_reference({true, true, true, true}, true, 2)).find("time_bias"),
            std::string::npos);
  // One radar's azimuth bias alone: a turn about its site of tracks that
  // are straight on the centre's plane bends them only by the projection;
  // its bound is over a radian: the data do not tell it.
  {
    const model::RegistrationSetup setup = without_reference({false, true, false, false}, true, 1);
    const Eigen::MatrixXd bound =
        est::registration_bound(setup, sim::report_schedule(setup, test::kEarthDuration));
    EXPECT_GT(std::sqrt(bound(0, 0)), 1.0);
  }
  // Two SSRs: range bias, azimuth bias and gain of each are observable.
  EXPECT_EQ(problem_of(without_reference({true, true, true, false}, true, 2)), "");
}

TEST(EarthObservability, OneRadarWithoutAReferenceStillTellsItsRangeBias) {
  // The slant range of straight tracks at altitude is not a ground range
  // plus a constant: one SSR or PSR alone determines its range bias.
  for (const bool ssr : {true, false}) {
    const model::RegistrationSetup setup = without_reference({true, false, false, false}, ssr, 1);
    EXPECT_EQ(problem_of(setup), "") << (ssr ? "ssr" : "psr");
    const Eigen::MatrixXd bound =
        est::registration_bound(setup, sim::report_schedule(setup, test::kEarthDuration));
    EXPECT_LT(std::sqrt(bound(0, 0)), 100.0) << (ssr ? "ssr" : "psr");
  }
}

// Two PSRs without a reference: the heights come from the slant ranges
// alone, and each radar's range bias, azimuth bias and gain are still told,
// each fit consistent with its own covariance (NEES over 6 biases below
// chi2_6's 1e-4 quantile, 27.9, in each of 5 trials).
TEST(EarthObservability, PsrsWithoutAReferenceTellTheirBiases) {
  const model::RegistrationSetup truth = without_reference({true, true, true, false}, false, 2);
  const auto schedule = sim::report_schedule(truth, test::kEarthDuration);
  const model::ParameterLayout layout(truth);
  const Eigen::VectorXd beta = layout.pack(truth).head(layout.bias_count());
  std::vector<model::Report> reports(schedule.size());
  for (std::uint64_t trial = 0; trial < 5; ++trial) {
    sim::generate_reports(truth, schedule, 3, 0, trial, reports);
    const est::RegistrationEstimate r =
        est::estimate_trajectory_ml(model::known_to_estimators(truth), reports, {});
    ASSERT_EQ(r.summary.status, est::Status::converged) << trial;
    const Eigen::VectorXd error = r.x.head(layout.bias_count()) - beta;
    EXPECT_LT(error.dot(r.bias_covariance.ldlt().solve(error)), 27.9) << trial;
  }
}

}  // namespace
}  // namespace biasreg::app
