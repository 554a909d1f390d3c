// Where a radar sees a target (docs/DESIGN.md 11, T1-T3): within its
// maximum slant range and, on the earth, in its line of sight on the 4/3
// effective earth; and which of those plots a trial's radar detects.
//
// T2, the line of sight: refraction bends a radar's rays down about a
// quarter as much as the earth curves, which is as if the rays were straight
// over a sphere of k = 4/3 the earth's radius (Re = 4/3 R1, R1 the WGS-84
// mean radius a (1 - f / 3)).  With the straight slant range r and the
// heights of the antenna (h_s) and the target (h_t) above the ellipsoid, the
// target's elevation e on that sphere is
//   sin e = ((Re + h_t)^2 - (Re + h_s)^2 - r^2) / (2 r (Re + h_s)),
// the law of cosines in the triangle of the sphere's centre, the antenna and
// the target.  The target is above the horizon when that straight ray stays
// above the sphere, and in the line of sight when it is above the horizon and
// e >= min_elevation_deg.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "model/earth.hpp"
#include "model/registration_setup.hpp"

namespace biasreg::sim {

/// Re = 4/3 R1 (m).
double effective_earth_radius_m();

/// T2: the elevation (rad) of a target at straight slant range r from an
/// antenna, both heights above the ellipsoid, on the 4/3 effective earth.
double effective_elevation_rad(double slant_range_m, double site_height_m,
                               double target_height_m);
/// T2: whether the straight ray from the antenna to the target stays above
/// the 4/3 effective earth.
bool above_effective_horizon(double slant_range_m, double site_height_m,
                             double target_height_m);

/// T1-T2 for every radar of a setup: which (radar, target, time) it can see.
class Coverage {
 public:
  explicit Coverage(const model::RegistrationSetup& truth);
  /// Whether radar i has any coverage limit at all (none: it sees everything).
  bool limited(int radar) const { return limited_[static_cast<std::size_t>(radar)] != 0; }
  /// Whether radar i sees target j, existing or not, at the stamp t (the
  /// target's position at the radar's measured time t - time_bias).
  bool sees(int radar, int target, double stamp_s) const;

 private:
  const model::RegistrationSetup* truth_;
  std::vector<model::SiteFrame> sites_;  ///< on the earth
  std::vector<char> limited_;
};

/// T3: a trial's missed plots.  Report k of the schedule (a radar's plot)
/// is detected when the first uniform of block k / 4 (lane k % 4) of the
/// trial's detection stream is at most its radar's detection_probability.
/// Compacts `reports` (a trial's, in schedule order) to the detected ones and
/// returns their number; each entry of `prefixes` (counts of schedule
/// reports) becomes the count of kept reports among them.  Nothing changes
/// when every probability is 1.  Does not allocate.
std::size_t drop_missed_plots(const model::RegistrationSetup& truth, std::uint64_t seed,
                              std::uint64_t scenario_index, std::uint64_t trial_index,
                              std::span<model::Report> reports,
                              std::span<std::size_t> prefixes = {});
/// Whether any radar of a setup misses plots.
bool misses_plots(const model::RegistrationSetup& truth);

}  // namespace biasreg::sim
