// docs/DESIGN.md T1-T4: coverage, line of sight, missed plots, lifetimes.
#include "sim/coverage.hpp"

#include <GeographicLib/Geocentric.hpp>
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "../estimators/registration_test_helpers.hpp"
#include "estimators/registration_bound.hpp"
#include "sim/registration_world.hpp"
#include "test_helpers.hpp"

namespace biasreg::sim {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// T2 written out on the effective sphere: the antenna at the top of a circle
// of radius Re + h_s, the target at Re + h_t, gamma of arc away; the
// elevation is the angle of the chord over the antenna's horizontal.
TEST(Coverage, ElevationIsTheGeometryOfTheEffectiveEarth) {
  const double re = effective_earth_radius_m();
  EXPECT_NEAR(re, 4.0 / 3.0 * 6371008.77, 0.5);
  for (const double hs : {0.0, 30.0, 600.0}) {
    for (const double ht : {0.0, 300.0, 3000.0, 12000.0}) {
      for (const double gamma : {1e-4, 3e-3, 0.02, 0.05}) {
        const Eigen::Vector2d site(0.0, re + hs);
        const Eigen::Vector2d target((re + ht) * std::sin(gamma), (re + ht) * std::cos(gamma));
        const Eigen::Vector2d d = target - site;
        const double elevation = std::atan2(d.y(), d.x());
        EXPECT_NEAR(effective_elevation_rad(d.norm(), hs, ht), elevation, 1e-9)
            << hs << " " << ht << " " << gamma;
      }
    }
  }
}

// The horizon: the two tangents' lengths, sqrt((Re + h)^2 - Re^2), added;
// a target a kilometre short of that is above it, one a kilometre beyond is not.
TEST(Coverage, TheHorizonIsWhereTheRayGrazesTheEffectiveEarth) {
  const double re = effective_earth_radius_m();
  for (const double hs : {10.0, 300.0}) {
    for (const double ht : {500.0, 10000.0}) {
      const double tangent = std::sqrt((re + hs) * (re + hs) - re * re) +
                             std::sqrt((re + ht) * (re + ht) - re * re);
      // The straight slant range at a given arc, as in the test above.
      auto slant = [&](double gamma) {
        const Eigen::Vector2d site(0.0, re + hs);
        const Eigen::Vector2d t((re + ht) * std::sin(gamma), (re + ht) * std::cos(gamma));
        return (t - site).norm();
      };
      // The arc of the grazing ray: each tangent's half-angle acos(Re / (Re + h)).
      const double grazing = std::acos(re / (re + hs)) + std::acos(re / (re + ht));
      EXPECT_NEAR(slant(grazing), tangent, 1e-3 * tangent);
      EXPECT_TRUE(above_effective_horizon(slant(grazing - 1000.0 / re), hs, ht));
      EXPECT_FALSE(above_effective_horizon(slant(grazing + 1000.0 / re), hs, ht));
      EXPECT_LT(effective_elevation_rad(slant(grazing), hs, ht), 0.0);  // seen from above
    }
  }
}

// Three radars on the earth with coverage limits, targets coming and going.
model::RegistrationSetup network() {
  model::RegistrationSetup setup;
  setup.world = {true, 46.0, 15.0};
  const model::EarthFrame frame = setup.world.frame();
  const double sites[3][3] = {{46.0, 15.0, 400.0}, {46.8, 16.9, 30.0}, {45.1, 13.6, 1200.0}};
  for (int i = 0; i < 3; ++i) {
    model::RadarSetup r;
    r.name = fmt::format("r{}", i);
    r.site = {sites[i][0], sites[i][1], sites[i][2]};
    r.site_m = frame.plane_of(r.site.lat_deg, r.site.lon_deg);
    r.reports_altitude = true;
    r.sigma_range_m = 40.0;
    r.sigma_bearing_rad = 0.05 * kDeg;
    r.sigma_altitude_m = 30.0;
    r.scan_period_s = 4.0 + i;
    r.max_range_m = 150000.0 + 50000.0 * i;
    r.min_elevation_deg = i == 2 ? 0.5 : 0.0;
    r.biases << 50.0, 0.05 * kDeg, 0.0, 0.0;
    setup.radars.push_back(r);
  }
  model::ReferenceSetup adsb{"adsb", 1.0, 0.0, 15.0, {}};
  for (int j = 0; j < 8; ++j) {
    const double a = 0.8 * j;
    model::TargetSetup t{fmt::format("t{}", j), model::MotionKind::constant_velocity,
                         test::motion({-250000.0 * std::cos(a) - 20000.0 * std::sin(a),
                                       -250000.0 * std::sin(a) + 20000.0 * std::cos(a),
                                       250.0 * std::cos(a), 250.0 * std::sin(a),
                                       600.0 + 1500.0 * j, j % 2 == 0 ? 2.0 : -0.5})};
    t.start_s = 60.0 * j;
    t.end_s = t.start_s + 900.0;
    setup.targets.push_back(t);
    if (j % 2 == 0) adsb.targets.push_back(j);
  }
  setup.references = {adsb};
  return setup;
}

// What a direct computation says radar i sees of target j at stamp t:
// GeographicLib's ECEF of both, the straight range, and the elevation on the
// 4/3 sphere by the law of cosines.
bool seen_directly(const model::RegistrationSetup& s, int i, int j, double t,
                   bool* near_edge = nullptr) {
  const model::RadarSetup& r = s.radars[static_cast<std::size_t>(i)];
  const model::TargetSetup& target = s.targets[static_cast<std::size_t>(j)];
  const Eigen::Vector2d track = model::motion_position(target.kind, target.theta, t);
  const double height = target.theta[4] + target.theta[5] * t;
  const model::Geodetic g = s.world.frame().geodetic_at(track, height);
  const GeographicLib::Geocentric& earth = GeographicLib::Geocentric::WGS84();
  double x, y, z, u, v, w;
  earth.Forward(g.lat_deg, g.lon_deg, g.height_m, x, y, z);
  earth.Forward(r.site.lat_deg, r.site.lon_deg, r.site.height_m, u, v, w);
  const double range = std::hypot(x - u, y - v, z - w);
  const double re = 4.0 / 3.0 * 6371008.7714;
  const double a = re + r.site.height_m, b = re + height;
  const double sine = (b * b - a * a - range * range) / (2.0 * range * a);
  const double elevation = std::asin(std::clamp(sine, -1.0, 1.0)), lowest = r.min_elevation_deg * kDeg;
  // Where two computations may round to different sides.
  if (near_edge) {
    *near_edge = std::abs(range - r.max_range_m) < 1e-3 || std::abs(elevation - lowest) < 1e-9;
  }
  return range <= r.max_range_m && elevation >= lowest;
}

// No plot outside coverage, none missing inside it, none outside a lifetime;
// fixes only while their target exists.
TEST(Coverage, TheScheduleHoldsExactlyThePlotsInCoverage) {
  const model::RegistrationSetup truth = network();
  const double duration = 1200.0;
  const std::vector<model::Report> schedule = report_schedule(truth, duration);
  const std::vector<model::Report> everything = report_schedule(truth, duration, false);
  int in = 0, out = 0, near_edge = 0;
  for (const model::Report& r : everything) {
    const model::TargetSetup& target = truth.targets[static_cast<std::size_t>(r.target)];
    EXPECT_GE(r.time_s, target.start_s);
    EXPECT_LE(r.time_s, target.end_s);
    if (truth.radar_of(r.sensor) < 0) continue;
    bool edge = false;
    const bool seen = seen_directly(truth, r.sensor, r.target, r.time_s, &edge);
    const bool scheduled =
        std::any_of(schedule.begin(), schedule.end(), [&](const model::Report& q) {
          return q.time_s == r.time_s && q.sensor == r.sensor && q.target == r.target;
        });
    near_edge += edge ? 1 : 0;
    if (!edge) {
      EXPECT_EQ(scheduled, seen) << r.sensor << " " << r.target << " " << r.time_s;
    }
    (seen ? in : out) += 1;
  }
  // Both sides are well populated: coverage does cut.
  EXPECT_GT(in, 500);
  EXPECT_GT(out, 500);
  EXPECT_LE(near_edge, 1);
  for (const model::Report& r : schedule) {
    const model::TargetSetup& target = truth.targets[static_cast<std::size_t>(r.target)];
    EXPECT_TRUE(target.exists_at(r.time_s)) << r.target << " " << r.time_s;
  }
}

// reported_targets says of each target what the schedule says: whether it
// has any report, over runs short enough to leave some targets unreported.
TEST(Coverage, ReportedTargetsAreTheSchedulesTargets) {
  const model::RegistrationSetup truth = network();
  int reported = 0, unreported = 0;
  for (const double duration : {0.0, 20.0, 120.0, 400.0, 1200.0}) {
    std::vector<char> expected(truth.targets.size(), 0);
    for (const model::Report& r : report_schedule(truth, duration)) {
      expected[static_cast<std::size_t>(r.target)] = 1;
    }
    const std::vector<char> got = reported_targets(truth, duration);
    EXPECT_EQ(got, expected) << duration;
    for (char e : expected) (e != 0 ? reported : unreported) += 1;
  }
  EXPECT_GT(reported, 0);
  EXPECT_GT(unreported, 0);
}

// T3: the kept fraction of plots is binomial; fixes are never dropped; the
// same trial drops the same plots; another trial others.
TEST(Detection, KeepsItsProbabilityOfPlotsWithinTheBinomialBand) {
  model::RegistrationSetup truth = network();
  for (model::RadarSetup& r : truth.radars) r.detection_probability = 0.9;
  const std::vector<model::Report> schedule = report_schedule(truth, 1200.0);
  std::size_t plots = 0, fixes = 0;
  for (const model::Report& r : schedule) (truth.radar_of(r.sensor) >= 0 ? plots : fixes) += 1;
  const std::vector<model::Report> a = trial_reports(truth, schedule, 4, 0, 7);
  const std::vector<model::Report> b = trial_reports(truth, schedule, 4, 0, 7);
  const std::vector<model::Report> c = trial_reports(truth, schedule, 4, 0, 8);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) EXPECT_EQ(a[k].value, b[k].value);
  std::size_t kept_plots = 0, kept_fixes = 0;
  for (const model::Report& r : a) (truth.radar_of(r.sensor) >= 0 ? kept_plots : kept_fixes) += 1;
  EXPECT_EQ(kept_fixes, fixes);
  // Five binomial standard deviations of n p (1 - p).
  const double n = static_cast<double>(plots);
  EXPECT_NEAR(static_cast<double>(kept_plots), 0.9 * n, 5.0 * std::sqrt(n * 0.9 * 0.1));
  EXPECT_NE(a.size(), c.size());
  // The kept reports keep their noise: each equals the undropped trial's.
  std::vector<model::Report> all(schedule.size());
  generate_reports(truth, schedule, 4, 0, 7, all);
  std::size_t k = 0;
  for (const model::Report& r : a) {
    while (k < all.size() && !(all[k].time_s == r.time_s && all[k].sensor == r.sensor &&
                               all[k].target == r.target)) {
      ++k;
    }
    ASSERT_LT(k, all.size());
    EXPECT_EQ(all[k].value, r.value);
  }
}

// The prefixes of a trial move with the plots dropped before them.
TEST(Detection, PrefixesCountTheKeptReports) {
  model::RegistrationSetup truth = network();
  truth.radars[1].detection_probability = 0.5;
  const std::vector<model::Report> schedule = report_schedule(truth, 600.0);
  std::vector<model::Report> reports(schedule.size());
  generate_reports(truth, schedule, 2, 0, 1, reports);
  std::vector<std::size_t> prefixes = {0, schedule.size() / 3, schedule.size() / 2,
                                       schedule.size()};
  const std::vector<std::size_t> before = prefixes;
  const std::size_t kept = drop_missed_plots(truth, 2, 0, 1, reports, prefixes);
  const std::vector<model::Report> expected = trial_reports(truth, schedule, 2, 0, 1);
  ASSERT_EQ(kept, expected.size());
  EXPECT_LT(kept, schedule.size());
  // Each kept report's index in the schedule (the order is kept).
  std::vector<std::size_t> index;
  std::size_t k = 0;
  for (std::size_t m = 0; m < kept; ++m) {
    while (!(schedule[k].time_s == reports[m].time_s && schedule[k].sensor == reports[m].sensor &&
             schedule[k].target == reports[m].target)) {
      ++k;
    }
    index.push_back(k++);
  }
  for (std::size_t p = 0; p < prefixes.size(); ++p) {
    const auto count = std::count_if(index.begin(), index.end(),
                                     [&](std::size_t i) { return i < before[p]; });
    EXPECT_EQ(prefixes[p], static_cast<std::size_t>(count)) << p;
  }
}

// T3's bound: a plot detected with probability p carries p of its
// information, as a plot with its sigmas divided by sqrt(p) does.
TEST(Detection, TheBoundCountsAPlotWithItsProbability) {
  model::RegistrationSetup missed = network(), wider = network();
  missed.radars[0].detection_probability = 0.64;
  wider.radars[0].sigma_range_m /= 0.8;
  wider.radars[0].sigma_bearing_rad /= 0.8;
  wider.radars[0].sigma_altitude_m /= 0.8;
  const std::vector<model::Report> schedule = report_schedule(missed, 1200.0);
  const Eigen::MatrixXd a = est::registration_bound(missed, schedule);
  const Eigen::MatrixXd b = est::registration_bound(wider, schedule);
  const Eigen::MatrixXd all = est::registration_bound(network(), schedule);
  ASSERT_EQ(a.rows(), 6);
  ASSERT_EQ(b.rows(), 6);
  EXPECT_LT((a - b).norm(), 1e-9 * b.norm());
  EXPECT_GT(a(0, 0), all(0, 0) * 1.05);  // the missed plots cost information
}

}  // namespace
}  // namespace biasreg::sim
