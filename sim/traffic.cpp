// docs/DESIGN.md T7.
#include "sim/traffic.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <string>

#include "model/earth.hpp"
#include "sim/random_stream.hpp"

namespace biasreg::sim {
namespace {

constexpr double kGravity_mps2 = 9.80665;
constexpr double kFoot_m = 0.3048;
constexpr double kDegree = std::numbers::pi / 180.0;
constexpr int kMaxLegs = 4;
constexpr std::uint64_t kBlocksPerAircraft = 4;
constexpr double kMaxDrawnAircraft = 1e5;

double wrapped_deg(double angle) {  // to (-180, 180]
  angle = std::remainder(angle, 360.0);
  return angle <= -180.0 ? angle + 360.0 : angle;
}

void check(const TrafficSpec& spec, double duration_s) {
  auto fail = [](const char* what) { throw std::invalid_argument(what); };
  if (!(spec.aircraft_per_hour > 0.0 && spec.aircraft_per_hour <= 1e5)) {
    fail("aircraft_per_hour must be in (0, 1e5]");
  }
  if (!(spec.width_m >= 1e3 && spec.width_m <= 5e6 && spec.height_m >= 1e3 &&
        spec.height_m <= 5e6)) {
    fail("the region's sides must be in [1, 5000] km");
  }
  if (!(std::abs(spec.centre_lat_deg) <= 80.0 && std::abs(spec.centre_lon_deg) <= 180.0)) {
    fail("the region's centre must be within 80 degrees of the equator, longitude in "
         "[-180, 180]");
  }
  if (!(spec.min_altitude_ft >= 0.0 && spec.max_altitude_ft <= 60000.0 &&
        std::floor(spec.max_altitude_ft / 1000.0) >= std::ceil(spec.min_altitude_ft / 1000.0))) {
    fail("the altitudes must be in [0, 60000] ft, the lower first, with a whole thousand feet "
         "between them");
  }
  if (!(spec.min_speed_mps >= 30.0 && spec.max_speed_mps <= 700.0 &&
        spec.max_speed_mps >= spec.min_speed_mps)) {
    fail("the speeds must be in [30, 700] m/s, the lower first");
  }
  if (!(spec.bank_deg >= 5.0 && spec.bank_deg <= 60.0)) fail("the bank must be in [5, 60] degrees");
  if (!(spec.max_legs >= 1 && spec.max_legs <= kMaxLegs)) fail("max_legs must be in [1, 4]");
  if (!(spec.adsb_fraction >= 0.0 && spec.adsb_fraction <= 1.0)) {
    fail("adsb_fraction must be in [0, 1]");
  }
  if (!(duration_s >= 0.0 && std::isfinite(duration_s))) fail("the duration must be finite");
  // Bounded work: the aircraft drawn, from one longest crossing before t = 0.
  const double longest_s = 2.0 * std::hypot(spec.width_m, spec.height_m) / spec.min_speed_mps;
  if (spec.aircraft_per_hour / 3600.0 * (duration_s + longest_s) > kMaxDrawnAircraft) {
    fail("that rate over the run and one crossing of the region before it draws more than "
         "100 000 aircraft");
  }
}

// A point on the region's boundary: side 0 south, 1 east, 2 north, 3 west,
// at a fraction u along it.
Eigen::Vector2d on_side(int side, double u, double half_w, double half_h) {
  switch (side) {
    case 0:
      return {(2.0 * u - 1.0) * half_w, -half_h};
    case 1:
      return {half_w, (2.0 * u - 1.0) * half_h};
    case 2:
      return {(1.0 - 2.0 * u) * half_w, half_h};
    default:
      return {-half_w, (1.0 - 2.0 * u) * half_h};
  }
}

// Flies the waypoints from the first: each leg the geodesic to the next
// waypoint, the heading turned toward it at the coordinated rate, and the
// turn onto the next leg begun its lead r tan(turn / 2) before the waypoint.
std::vector<model::ReplayTrack::Fix> fly(const std::vector<model::Geodetic>& waypoints,
                                         double entry_s, double speed_mps, double bank_deg,
                                         std::size_t max_steps) {
  const double rate_deg_s = kGravity_mps2 * std::tan(bank_deg * kDegree) / speed_mps / kDegree;
  const double radius_m = speed_mps / (rate_deg_s * kDegree);
  const double step_m = speed_mps * kTrafficFix_s;
  const double height = waypoints.front().height_m;
  // The lead of the turn at each inner waypoint.
  std::vector<double> lead(waypoints.size(), 0.0);
  for (std::size_t w = 1; w + 1 < waypoints.size(); ++w) {
    const model::Geodetic &a = waypoints[w - 1], &b = waypoints[w], &c = waypoints[w + 1];
    const double arriving =
        model::geodesic_inverse(a.lat_deg, a.lon_deg, b.lat_deg, b.lon_deg).arriving_azimuth_deg;
    const double onward = model::geodesic_inverse(b.lat_deg, b.lon_deg, c.lat_deg, c.lon_deg)
                              .azimuth_deg;
    const double turn = std::min(std::abs(wrapped_deg(onward - arriving)), 150.0);
    lead[w] = radius_m * std::tan(0.5 * turn * kDegree);
  }
  std::vector<model::ReplayTrack::Fix> fixes;
  model::Geodetic at = waypoints.front();
  std::size_t next = 1;
  double heading =
      model::geodesic_inverse(at.lat_deg, at.lon_deg, waypoints[1].lat_deg, waypoints[1].lon_deg)
          .azimuth_deg;
  fixes.push_back({entry_s, at});
  for (std::size_t k = 1; k <= max_steps; ++k) {
    model::GeodesicLeg to = model::geodesic_inverse(at.lat_deg, at.lon_deg,
                                                    waypoints[next].lat_deg,
                                                    waypoints[next].lon_deg);
    if (next + 1 < waypoints.size()) {
      if (to.distance_m <= std::max(lead[next], 0.5 * step_m)) {
        ++next;
        to = model::geodesic_inverse(at.lat_deg, at.lon_deg, waypoints[next].lat_deg,
                                     waypoints[next].lon_deg);
      }
    } else if (to.distance_m <= step_m) {  // the exit, reached within this step
      if (to.distance_m > 1.0) {
        fixes.push_back({fixes.back().time_s + to.distance_m / speed_mps, waypoints.back()});
      }
      return fixes;
    }
    const double limit = rate_deg_s * kTrafficFix_s;
    const double change = std::clamp(wrapped_deg(to.azimuth_deg - heading), -limit, limit);
    const model::GeodesicPoint moved =
        model::geodesic_direct(at.lat_deg, at.lon_deg, heading + 0.5 * change, step_m);
    at = {moved.lat_deg, moved.lon_deg, height};
    heading = moved.azimuth_deg + 0.5 * change;
    fixes.push_back({entry_s + static_cast<double>(k) * kTrafficFix_s, at});
  }
  return fixes;  // (a path that has not reached its exit by then ends there)
}

}  // namespace

std::vector<TrafficAircraft> draw_traffic(const TrafficSpec& spec, double duration_s) {
  check(spec, duration_s);
  const model::EarthFrame region(spec.centre_lat_deg, spec.centre_lon_deg);
  const double half_w = 0.5 * spec.width_m, half_h = 0.5 * spec.height_m;
  const double longest_m = 2.0 * std::hypot(spec.width_m, spec.height_m);
  const double longest_s = longest_m / spec.min_speed_mps;
  const auto max_steps = static_cast<std::size_t>(std::ceil(longest_s / kTrafficFix_s));
  const double rate_per_s = spec.aircraft_per_hour / 3600.0;
  // The whole thousands of feet in [min, max] (check: at least one).
  const double lowest_level_ft = 1000.0 * std::ceil(spec.min_altitude_ft / 1000.0);
  const int levels =
      static_cast<int>(std::floor(spec.max_altitude_ft / 1000.0) -
                       std::ceil(spec.min_altitude_ft / 1000.0)) + 1;

  RandomStream stream(spec.seed, 0, spec.block, RandomStream::kTrafficDomain);
  std::vector<TrafficAircraft> traffic;
  double entry_s = -longest_s;
  for (std::uint64_t k = 0;; ++k) {
    std::array<double, 4 * kBlocksPerAircraft> u{};
    for (std::uint64_t b = 0; b < kBlocksPerAircraft; ++b) {
      stream.uniforms4(k * kBlocksPerAircraft + b, u.data() + 4 * b);
    }
    entry_s += -std::log(u[0]) / rate_per_s;
    if (entry_s > duration_s) break;
    const int entry_side = std::min(static_cast<int>(u[1] * 4.0), 3);
    const int exit_side = (entry_side + 1 + std::min(static_cast<int>(u[3] * 3.0), 2)) % 4;
    const Eigen::Vector2d entry = on_side(entry_side, u[2], half_w, half_h);
    const Eigen::Vector2d exit = on_side(exit_side, u[4], half_w, half_h);
    const int legs = 1 + std::min(static_cast<int>(u[5] * spec.max_legs), spec.max_legs - 1);
    const double speed = spec.min_speed_mps + u[9] * (spec.max_speed_mps - spec.min_speed_mps);
    const int level = std::min(static_cast<int>(u[10] * levels), levels - 1);
    const double height_m = (lowest_level_ft + 1000.0 * level) * kFoot_m;

    // The route: the chord from entry to exit, its inner waypoints moved
    // across it by up to a quarter of a leg's length, kept in the region.
    const Eigen::Vector2d chord = exit - entry;
    const Eigen::Vector2d across = Eigen::Vector2d(-chord.y(), chord.x()).normalized();
    std::vector<model::Geodetic> waypoints{region.geodetic_at(entry, height_m)};
    for (int j = 1; j < legs; ++j) {
      Eigen::Vector2d p = entry + chord * (static_cast<double>(j) / legs) +
                          across * ((2.0 * u[5 + static_cast<std::size_t>(j)] - 1.0) * 0.25 *
                                    chord.norm() / legs);
      p.x() = std::clamp(p.x(), -half_w, half_w);
      p.y() = std::clamp(p.y(), -half_h, half_h);
      waypoints.push_back(region.geodetic_at(p, height_m));
    }
    waypoints.push_back(region.geodetic_at(exit, height_m));

    std::vector<model::ReplayTrack::Fix> fixes =
        fly(waypoints, entry_s, speed, spec.bank_deg, max_steps);
    if (fixes.back().time_s < 0.0 || fixes.size() < 2) continue;  // gone before the run
    TrafficAircraft aircraft;
    aircraft.target.name = spec.name;
    aircraft.target.name.append(std::to_string(traffic.size() + 1));
    aircraft.target.kind = model::MotionKind::constant_velocity;
    aircraft.target.replay = std::make_shared<const model::ReplayTrack>(fixes);
    aircraft.target.start_s = fixes.front().time_s;
    aircraft.target.end_s = fixes.back().time_s;
    aircraft.adsb = u[11] <= spec.adsb_fraction;  // (uniforms on (0, 1]: 0 none, 1 all)
    aircraft.waypoints = std::move(waypoints);
    traffic.push_back(std::move(aircraft));
  }
  return traffic;
}

}  // namespace biasreg::sim
