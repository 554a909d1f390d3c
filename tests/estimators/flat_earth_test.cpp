// DESIGN A6: the naive flat view of earth data, and what it costs.
#include "estimators/flat_earth.hpp"

#include <cmath>
#include <numbers>

#include "estimators/trajectory_ml.hpp"
#include "registration_test_helpers.hpp"
#include "test_helpers.hpp"

namespace biasreg::est {
namespace {

// One SSR at the centre with range, azimuth and gain biases, ADS-B on two
// aircraft `range_m` and twice that out at `height_m`, flying across the
// line of sight at `speed_mps`, 300 s.
model::RegistrationSetup one_ssr(double range_m, double height_m, double speed_mps) {
  model::RegistrationSetup setup;
  setup.world = {true, 45.8, 16.0};
  model::RadarSetup ssr;
  ssr.name = "ssr";
  ssr.site = {45.8, 16.0, 300.0};
  ssr.reports_altitude = true;
  ssr.scan_period_s = 4.0;
  ssr.sigma_range_m = 30.0;
  ssr.sigma_bearing_rad = 1e-3;
  ssr.sigma_altitude_m = 8.0;
  ssr.min_elevation_deg = -1.0;  // a target at the antenna's height is seen
  ssr.biases << 60.0, 0.0017, 3e-4, 0.0;
  ssr.estimated = {true, true, true, false};
  setup.radars = {ssr};
  model::ReferenceSetup adsb{"adsb", 1.0, 0.0, 15.0, {0, 1}};
  adsb.sigma_height_m = 10.0;
  setup.references = {adsb};
  setup.targets.push_back({"north", model::MotionKind::constant_velocity,
                           test::motion({-0.3 * range_m, range_m, speed_mps, 0.0, height_m, 0.0})});
  setup.targets.push_back({"east", model::MotionKind::constant_velocity,
                           test::motion({2.0 * range_m, 0.6 * range_m, 0.0, -speed_mps, height_m, 0.0})});
  return setup;
}

// The view: slant range kept, the azimuth turned to the plane's bearing,
// the fix without height; the known angle bias negated.
TEST(FlatEarth, ViewTakesSlantRangeAsGroundRange) {
  model::RegistrationSetup earth = one_ssr(1e5, 9000.0, 200.0);
  earth.radars[0].estimated[1] = false;  // the azimuth bias known
  const model::RegistrationSetup flat = flat_earth_setup(earth);
  EXPECT_FALSE(flat.world.earth);
  EXPECT_DOUBLE_EQ(flat.radars[0].biases[1], -0.0017);
  EXPECT_EQ(model::Sensors(flat)[0].dimension(), 2);
  EXPECT_EQ(model::ParameterLayout(flat).target_size(0), 4);
  const model::Report plot{1.0, 0, 0, Eigen::Vector3d(1e5, 0.25 * std::numbers::pi, 9000.0)};
  const model::Report f = flat_earth_report(earth, plot);
  ASSERT_EQ(f.value.size(), 2);
  EXPECT_EQ(f.value[0], 1e5);
  EXPECT_NEAR(f.value[1], 0.25 * std::numbers::pi, 1e-15);
  const model::Report fix{1.0, 1, 0, Eigen::Vector3d(3e4, -2e4, 9000.0)};
  EXPECT_EQ(flat_earth_report(earth, fix).value, Eigen::Vector2d(3e4, -2e4));
}

// Noise-free reports at 100 and 200 km, 9 km up: the earth's model gives
// every bias back, the flat view a range bias more than 100 m off, with its
// fit passing the test of G8 (the bias absorbs the geometry): converged and
// wrong.
TEST(FlatEarth, CostsHundredsOfMetresOfRangeBiasAtAltitude) {
  model::RegistrationSetup truth = one_ssr(1e5, 9000.0, 200.0);
  truth.radars[0].biases[2] = 0.0;  // range and azimuth biases alone
  truth.radars[0].estimated = {true, true, false, false};
  const auto reports = sim::report_schedule(truth, 300.0);
  const model::RegistrationSetup known = model::known_to_estimators(truth);
  const RegistrationEstimate model_fit = estimate_trajectory_ml(known, reports, {});
  const RegistrationEstimate flat_fit =
      from_flat_earth(known, estimate_trajectory_ml(flat_earth_setup(known),
                                                    [&] {
                                                      std::vector<model::Report> flat;
                                                      for (const auto& r : reports)
                                                        flat.push_back(flat_earth_report(known, r));
                                                      return flat;
                                                    }(),
                                                    {}));
  EXPECT_NEAR(model_fit.x[0], 60.0, 1e-4);
  EXPECT_NEAR(model_fit.x[1], 0.0017, 1e-9);
  EXPECT_GT(std::abs(flat_fit.x[0] - 60.0), 100.0) << flat_fit.x[0];
  EXPECT_EQ(flat_fit.summary.status, Status::converged);
  ASSERT_EQ(flat_fit.x.size(), 2);
}

// The plane as the limit: 1 and 2 km out level with the antenna, the flat
// view's biases are the model's to within a tenth of their sigmas (the
// flat-earth error there is below a millimetre).
TEST(FlatEarth, IsTheModelAtShortRangeAndLowHeight) {
  const model::RegistrationSetup truth = one_ssr(1000.0, 300.0, 2.0);
  const auto schedule = sim::report_schedule(truth, 300.0);
  std::vector<model::Report> reports(schedule.size());
  sim::generate_reports(truth, schedule, 5, 0, 0, reports);
  const model::RegistrationSetup known = model::known_to_estimators(truth);
  const RegistrationEstimate model_fit = estimate_trajectory_ml(known, reports, {});
  std::vector<model::Report> flat;
  for (const auto& r : reports) flat.push_back(flat_earth_report(known, r));
  const RegistrationEstimate flat_fit =
      from_flat_earth(known, estimate_trajectory_ml(flat_earth_setup(known), flat, {}));
  for (int i = 0; i < 3; ++i) {
    const double sigma = std::sqrt(model_fit.bias_covariance(i, i));
    EXPECT_LT(std::abs(flat_fit.x[i] - model_fit.x[i]), 0.1 * sigma) << i;
  }
}

}  // namespace
}  // namespace biasreg::est
