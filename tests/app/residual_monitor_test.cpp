// DESIGN D6: quality monitoring, each radar's residuals by azimuth sector and
// range band after the registration.
#include "app/run/residual_monitor.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "../estimators/registration_test_helpers.hpp"
#include "estimators/polar_regression.hpp"
#include "estimators/trajectory_ml.hpp"
#include "test_helpers.hpp"

namespace biasreg::app {
namespace {

struct Monitored {
  model::RegistrationSetup truth = test::atc_setup(), known = model::known_to_estimators(truth);
  std::vector<model::Report> reports;
  explicit Monitored(double wobble_rad) {
    const auto schedule = sim::report_schedule(truth, 600.0);
    reports.resize(schedule.size());
    sim::generate_reports(truth, schedule, 17, 0, 0, reports);
    // An error the model lacks on radar 0: its azimuth off by a sine of itself.
    for (model::Report& r : reports) {
      if (r.sensor == 0) r.value[1] = model::wrap_angle(r.value[1] + wobble_rad * std::sin(2.0 * r.value[1]));
    }
  }
  // The largest |z| of radar i's cells, over both rows.
  static double largest(const ResidualTable& t, int radar, const model::RegistrationSetup& s) {
    double z = 0.0;
    for (const ResidualCell& c : t.cells) {
      if (c.radar != radar || c.plots == 0) continue;
      const double n = static_cast<double>(c.plots);
      const model::RadarSetup& r = s.radars[static_cast<std::size_t>(radar)];
      z = std::max(z, std::abs(c.range_sum / n) / (r.sigma_range_m / std::sqrt(n)));
      z = std::max(z, std::abs(c.azimuth_sum / n) / (r.sigma_bearing_rad / std::sqrt(n)));
    }
    return z;
  }
};

// Clean reports: every cell's mean within 4.5 standard errors (each z is
// N(0, 1) at most, the fit absorbing a little; a few tens of cells exceed it
// with probability below 1e-3).  With a wobble of 2 sigmas in radar 0's
// azimuth, its cells show it (|z| beyond 8) and radar 1's do not.
TEST(ResidualMonitor, ShowsAnAzimuthDependentErrorTheModelLacks) {
  const ResidualOptions options{15.0, 20e3, 5.0};
  const Monitored clean(0.0);
  const est::RegistrationEstimate fit = est::estimate_trajectory_ml(clean.known, clean.reports, {});
  ASSERT_EQ(fit.summary.status, est::Status::converged);
  const ResidualTable quiet = residual_table(clean.known, clean.reports, fit, options);
  ASSERT_GT(quiet.cells.size(), 6u);
  long plots = 0;
  for (const ResidualCell& c : quiet.cells) plots += c.plots + c.outliers;
  long radar_reports = 0;
  for (const model::Report& r : clean.reports) radar_reports += clean.known.radar_of(r.sensor) >= 0;
  EXPECT_EQ(plots, radar_reports) << "every plot in one cell";
  EXPECT_LT(Monitored::largest(quiet, 0, clean.known), 4.5);
  EXPECT_LT(Monitored::largest(quiet, 1, clean.known), 4.5);

  const Monitored wobbly(2.0 * clean.truth.radars[0].sigma_bearing_rad);
  const est::RegistrationEstimate wobbly_fit =
      est::estimate_trajectory_ml(wobbly.known, wobbly.reports, {});
  const ResidualTable loud = residual_table(wobbly.known, wobbly.reports, wobbly_fit, options);
  EXPECT_GT(Monitored::largest(loud, 0, wobbly.known), 8.0);
  EXPECT_LT(Monitored::largest(loud, 1, wobbly.known), 4.5);
}

// An estimate without motions (polar regression's) gets them fitted with its
// biases: the same cells, and on clean reports the same quiet.
TEST(ResidualMonitor, FitsTheMotionsOfAnEstimateWithoutThem) {
  const Monitored clean(0.0);
  est::PolarRegression regression(clean.known, clean.reports.size());
  for (const model::Report& r : clean.reports) regression.add(r);
  const est::RegistrationEstimate biases = regression.estimate();
  ASSERT_EQ(biases.summary.status, est::Status::converged);
  ASSERT_EQ(biases.x.size(), model::ParameterLayout(clean.known).bias_count());
  const ResidualTable table = residual_table(clean.known, clean.reports, biases);
  ASSERT_FALSE(table.cells.empty());
  EXPECT_LT(Monitored::largest(table, 0, clean.known), 4.5);
  const std::string csv = residual_csv(table, clean.known);
  EXPECT_EQ(csv.substr(0, csv.find('\n')), kResidualHeader);
  EXPECT_EQ(static_cast<std::size_t>(std::count(csv.begin(), csv.end(), '\n')),
            table.cells.size() + 1);
  // Each row's numbers are its cell's: the means, RMS and each mean's z, its
  // standard error sigma / sqrt(n) (12 numbers after the radar's name).
  std::istringstream rows(csv);
  std::string row;
  std::getline(rows, row);
  for (const ResidualCell& c : table.cells) {
    ASSERT_TRUE(std::getline(rows, row));
    if (c.plots == 0) continue;
    std::vector<double> v;
    std::istringstream cells(row.substr(row.find(',') + 1));
    for (std::string cell; std::getline(cells, cell, ',');) v.push_back(std::stod(cell));
    ASSERT_EQ(v.size(), 12u) << row;
    const model::RadarSetup& r = clean.known.radars[static_cast<std::size_t>(c.radar)];
    const double n = static_cast<double>(c.plots);
    EXPECT_DOUBLE_EQ(v[4], static_cast<double>(c.plots));
    EXPECT_NEAR(v[6], c.range_sum / n, 1e-9);
    EXPECT_NEAR(v[8], c.range_sum / n / (r.sigma_range_m / std::sqrt(n)), 1e-9) << row;
    EXPECT_NEAR(v[11], c.azimuth_sum / n / (r.sigma_bearing_rad / std::sqrt(n)), 1e-9) << row;
  }
}

}  // namespace
}  // namespace biasreg::app
