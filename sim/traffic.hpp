// Traffic drawn for a scenario (docs/DESIGN.md T7): aircraft that enter a
// region at a given rate, cross it on great-circle legs joined by coordinated
// turns, level at a flight level and a speed of their own, and leave.  The
// traffic comes from its own seed, so it is the same in every trial; each
// aircraft is a replayed target (model/replay_track.hpp) through its path's
// fixes, and the estimators' model of it is constant velocity.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "model/registration_setup.hpp"

namespace biasreg::sim {

struct TrafficSpec {
  std::string name;  ///< aircraft are named name1, name2, ... in order of entry
  std::uint64_t seed = 1;
  /// Its index among the scenario's traffic: blocks with one seed draw apart.
  std::uint64_t block = 0;
  double aircraft_per_hour = 0.0;
  /// The region: a rectangle of width_m (east-west) by height_m (north-south)
  /// on the azimuthal equidistant plane of its centre.
  double centre_lat_deg = 0.0;
  double centre_lon_deg = 0.0;
  double width_m = 0.0;
  double height_m = 0.0;
  /// Flight levels uniform in whole thousands of feet in the range.
  double min_altitude_ft = 10000.0;
  double max_altitude_ft = 40000.0;
  double min_speed_mps = 180.0;  ///< ground speed, uniform in the range
  double max_speed_mps = 250.0;
  double bank_deg = 25.0;  ///< of the coordinated turns: rate g tan(bank) / v
  int max_legs = 3;        ///< each route has 1 .. max_legs legs (at most 4)
  double adsb_fraction = 0.0;  ///< the share of aircraft that carry ADS-B
};

struct TrafficAircraft {
  model::TargetSetup target;  ///< replayed; its lifetime is its time in the region
  bool adsb = false;
  std::vector<model::Geodetic> waypoints;  ///< entry, turns, exit
};

/// Step of the fixes along each path.
inline constexpr double kTrafficFix_s = 4.0;

/// The aircraft of a spec that are in the region at some time in
/// [0, duration_s]: those that entered before t = 0 at the same rate (the
/// traffic is in its steady state from the start) and those entering up to
/// duration_s.  Throws std::invalid_argument for a spec out of its ranges.
std::vector<TrafficAircraft> draw_traffic(const TrafficSpec& spec, double duration_s);

}  // namespace biasreg::sim
