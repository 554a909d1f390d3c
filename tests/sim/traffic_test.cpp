// docs/DESIGN.md T7: drawn traffic.  The same seed draws the same aircraft;
// they enter at the given rate (Poisson), stay in their region, fly level
// at whole flight levels and their speed, along geodesics between
// waypoints, turning no faster than the coordinated rate of their bank.
#include "sim/traffic.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <stdexcept>

#include "model/earth.hpp"

namespace biasreg::sim {
namespace {

constexpr double kDegree = std::numbers::pi / 180.0;

TrafficSpec spec() {
  TrafficSpec s;
  s.name = "ac";
  s.seed = 17;
  s.aircraft_per_hour = 300.0;
  s.centre_lat_deg = 49.5;
  s.centre_lon_deg = 10.5;
  s.width_m = 600e3;
  s.height_m = 400e3;
  s.min_speed_mps = 150.0;
  s.max_speed_mps = 250.0;
  s.adsb_fraction = 0.6;
  return s;
}

// The velocity's heading (deg, clockwise from north) and its speed on the
// local horizontal, and the point, at a time on a drawn path.
struct Sample {
  model::Geodetic point;
  double heading_deg;
  double speed_mps;
  double climb_mps;
};
Sample sample(const model::TargetSetup& target, double t) {
  Eigen::Vector3d p, v;
  target.replay->state(t, p, v);
  const model::Geodetic g = model::geodetic_of(p);
  const Eigen::Vector3d enu = model::enu_axes_in_ecef(g.lat_deg, g.lon_deg).transpose() * v;
  return {g, std::atan2(enu.x(), enu.y()) / kDegree, enu.head<2>().norm(), enu.z()};
}

TEST(Traffic, TheSameSeedDrawsTheSameAircraft) {
  const auto a = draw_traffic(spec(), 3600.0);
  const auto b = draw_traffic(spec(), 3600.0);
  TrafficSpec other = spec();
  other.seed = 18;
  const auto c = draw_traffic(other, 3600.0);
  ASSERT_EQ(a.size(), b.size());
  ASSERT_GT(a.size(), 100u);
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].target.name, "ac" + std::to_string(k + 1));
    EXPECT_EQ(a[k].target.name, b[k].target.name);
    EXPECT_EQ(a[k].target.start_s, b[k].target.start_s);
    EXPECT_EQ(a[k].target.end_s, b[k].target.end_s);
    EXPECT_EQ(a[k].adsb, b[k].adsb);
  }
  EXPECT_NE(a.front().target.start_s, c.front().target.start_s);
}

// Entries in [0, D] are Poisson with mean rate * D: four standard deviations.
TEST(Traffic, AircraftEnterAtTheirRate) {
  const double duration = 4.0 * 3600.0;
  const auto traffic = draw_traffic(spec(), duration);
  double entered = 0.0, before = 0.0, adsb = 0.0;
  for (const TrafficAircraft& a : traffic) {
    EXPECT_LE(a.target.start_s, duration);
    EXPECT_GE(a.target.end_s, 0.0);  // each is in the region some time in the run
    EXPECT_LT(a.target.start_s, a.target.end_s);
    (a.target.start_s >= 0.0 ? entered : before) += 1.0;
    adsb += a.adsb ? 1.0 : 0.0;
  }
  const double mean = 300.0 * 4.0;
  EXPECT_NEAR(entered, mean, 4.0 * std::sqrt(mean));
  EXPECT_GT(before, 0.0);  // in its steady state at t = 0
  const double n = static_cast<double>(traffic.size());
  EXPECT_NEAR(adsb / n, 0.6, 4.0 * std::sqrt(0.6 * 0.4 / n));
}

TEST(Traffic, PathsStayInTheRegionLevelAtTheirSpeed) {
  const TrafficSpec s = spec();
  const model::EarthFrame region(s.centre_lat_deg, s.centre_lon_deg);
  const auto traffic = draw_traffic(s, 3600.0);
  for (std::size_t k = 0; k < traffic.size(); k += 5) {
    const model::TargetSetup& target = traffic[k].target;
    const Sample first = sample(target, target.start_s);
    const double feet = first.point.height_m / 0.3048;
    EXPECT_NEAR(feet, 1000.0 * std::round(feet / 1000.0), 1e-3) << target.name;
    EXPECT_GE(feet, s.min_altitude_ft - 1e-6);
    EXPECT_LE(feet, s.max_altitude_ft + 1e-6);
    for (double t = target.start_s; t <= target.end_s; t += 37.0) {
      const Sample at = sample(target, t);
      const Eigen::Vector2d xy = region.plane_of(at.point.lat_deg, at.point.lon_deg);
      // (a geodesic along an edge bows out of the plane's straight side by metres)
      EXPECT_LE(std::abs(xy.x()), 0.5 * s.width_m + 100.0) << target.name << " t " << t;
      EXPECT_LE(std::abs(xy.y()), 0.5 * s.height_m + 100.0) << target.name << " t " << t;
      EXPECT_NEAR(at.point.height_m, first.point.height_m, 0.05) << target.name;
      EXPECT_NEAR(at.climb_mps, 0.0, 0.05) << target.name;
      // The spline through fixes at speed v: its speed within 1 % in turns.
      EXPECT_GE(at.speed_mps, 0.99 * s.min_speed_mps) << target.name;
      EXPECT_LE(at.speed_mps, 1.01 * s.max_speed_mps) << target.name;
    }
  }
}

// The heading turns at most at g tan(bank) / v, and between turns the path
// keeps to the geodesic toward its next waypoint.
TEST(Traffic, TurnsAreCoordinatedAndLegsAreGeodesics) {
  TrafficSpec s = spec();
  s.bank_deg = 20.0;
  const auto traffic = draw_traffic(s, 3600.0);
  int turning = 0;
  for (std::size_t k = 0; k < traffic.size(); k += 3) {
    const model::TargetSetup& target = traffic[k].target;
    const std::vector<model::Geodetic>& w = traffic[k].waypoints;
    ASSERT_GE(w.size(), 2u);
    double fastest = 0.0;
    const double dt = 2.0;
    for (double t = target.start_s + dt; t + dt <= target.end_s; t += dt) {
      const Sample a = sample(target, t - dt), b = sample(target, t);
      const double turn = std::abs(std::remainder(b.heading_deg - a.heading_deg, 360.0)) / dt;
      const double rate = 9.80665 * std::tan(s.bank_deg * kDegree) / b.speed_mps / kDegree;
      fastest = std::max(fastest, turn / rate);
    }
    // The spline through the fixes overshoots a step in the turn rate (its
    // onset) by under 10 %.
    EXPECT_LE(fastest, 1.12) << target.name;
    turning += fastest > 0.5 ? 1 : 0;
    // The last leg: from halfway along it, the heading is the geodesic's
    // toward the exit.
    const Sample end = sample(target, target.end_s);
    const double last_leg_s =
        model::geodesic_inverse(w[w.size() - 2].lat_deg, w[w.size() - 2].lon_deg,
                                w.back().lat_deg, w.back().lon_deg)
            .distance_m /
        end.speed_mps;
    const double t = target.end_s - 0.4 * last_leg_s;
    // (after a turn onto the leg, which takes at most a few minutes)
    if (t <= target.start_s || (w.size() > 2 && last_leg_s < 600.0)) continue;
    const Sample at = sample(target, t);
    const double toward = model::geodesic_inverse(at.point.lat_deg, at.point.lon_deg,
                                                  w.back().lat_deg, w.back().lon_deg)
                              .azimuth_deg;
    EXPECT_NEAR(std::remainder(at.heading_deg - toward, 360.0), 0.0, 0.05) << target.name;
  }
  EXPECT_GT(turning, 10);  // the test sees turns
}

// A turn begins its lead r tan(turn / 2) before the waypoint, so that it
// ends on the next leg: 40 % of the last leg before the exit, past a last
// turn of 30 to 150 degrees, the path lies within 350 m of that leg's
// geodesic (measured here: at most 168 m; begun at the waypoint, the turns
// overshoot the leg and home onto the exit from there: 629 to 1495 m).
TEST(Traffic, ATurnEndsOnTheNextLeg) {
  TrafficSpec s = spec();
  s.bank_deg = 20.0;
  const auto traffic = draw_traffic(s, 3600.0);
  int checked = 0;
  for (const TrafficAircraft& aircraft : traffic) {
    const model::TargetSetup& target = aircraft.target;
    const std::vector<model::Geodetic>& w = aircraft.waypoints;
    if (w.size() < 3) continue;
    const model::Geodetic &a = w[w.size() - 3], &b = w[w.size() - 2], &c = w.back();
    const model::GeodesicLeg in = model::geodesic_inverse(a.lat_deg, a.lon_deg, b.lat_deg, b.lon_deg);
    const model::GeodesicLeg leg = model::geodesic_inverse(b.lat_deg, b.lon_deg, c.lat_deg, c.lon_deg);
    const double turn = std::abs(std::remainder(leg.azimuth_deg - in.arriving_azimuth_deg, 360.0));
    if (turn < 30.0 || turn > 150.0) continue;
    const double t = target.end_s - 0.4 * leg.distance_m / sample(target, target.end_s).speed_mps;
    if (t <= target.start_s) continue;
    const Sample at = sample(target, t);
    const model::GeodesicLeg to = model::geodesic_inverse(b.lat_deg, b.lon_deg, at.point.lat_deg,
                                                          at.point.lon_deg);
    const double across_m = to.distance_m * std::sin((to.azimuth_deg - leg.azimuth_deg) * kDegree);
    EXPECT_LT(std::abs(across_m), 350.0) << target.name << " after a turn of " << turn << " deg";
    ++checked;
  }
  EXPECT_GT(checked, 10);  // the test sees turns
}

// The flight levels are the whole thousands of feet inside the range.
TEST(Traffic, FlightLevelsKeepInsideTheirRange) {
  TrafficSpec s = spec();
  s.min_altitude_ft = 10500.0;
  s.max_altitude_ft = 11600.0;
  const auto traffic = draw_traffic(s, 1800.0);
  ASSERT_GT(traffic.size(), 50u);
  for (const TrafficAircraft& a : traffic) {
    EXPECT_NEAR(a.waypoints.front().height_m, 11000.0 * 0.3048, 1e-6) << a.target.name;
  }
  s.adsb_fraction = 1.0;
  for (const TrafficAircraft& a : draw_traffic(s, 1800.0)) EXPECT_TRUE(a.adsb);
}

TEST(Traffic, RefusesASpecOutOfItsRanges) {
  for (auto edit : std::vector<void (*)(TrafficSpec&)>{
           [](TrafficSpec& s) { s.aircraft_per_hour = 0.0; },
           [](TrafficSpec& s) { s.width_m = 10.0; },
           [](TrafficSpec& s) { s.max_legs = 5; },
           [](TrafficSpec& s) { s.min_speed_mps = 300.0; },
           [](TrafficSpec& s) { s.adsb_fraction = 1.5; },
           [](TrafficSpec& s) { s.bank_deg = 80.0; },
           [](TrafficSpec& s) {  // no whole thousand feet in the range
             s.min_altitude_ft = 10500.0;
             s.max_altitude_ft = 10900.0;
           },
       }) {
    TrafficSpec s = spec();
    edit(s);
    EXPECT_THROW(draw_traffic(s, 600.0), std::invalid_argument);
  }
}

}  // namespace
}  // namespace biasreg::sim
