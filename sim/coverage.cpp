// docs/DESIGN.md 11, T1-T3.
#include "sim/coverage.hpp"

#include <GeographicLib/Constants.hpp>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "model/motion_model.hpp"
#include "sim/random_stream.hpp"

namespace biasreg::sim {

double effective_earth_radius_m() {
  const double a = GeographicLib::Constants::WGS84_a();
  const double f = GeographicLib::Constants::WGS84_f();
  return 4.0 / 3.0 * a * (1.0 - f / 3.0);
}

double effective_elevation_rad(double slant_range_m, double site_height_m,
                               double target_height_m) {
  const double re = effective_earth_radius_m();
  const double s = re + site_height_m, t = re + target_height_m, r = slant_range_m;
  // (t^2 - s^2 - r^2) with t^2 - s^2 = (t - s)(t + s), which keeps its digits.
  const double sine = ((t - s) * (t + s) - r * r) / (2.0 * r * s);
  return std::asin(std::clamp(sine, -1.0, 1.0));
}

bool above_effective_horizon(double slant_range_m, double site_height_m,
                             double target_height_m) {
  const double re = effective_earth_radius_m();
  const double s = re + site_height_m;
  if (target_height_m < 0.0 || site_height_m < 0.0) {
    // Below the sphere itself: seen only along a rising ray.
    return effective_elevation_rad(slant_range_m, site_height_m, target_height_m) >= 0.0;
  }
  const double e = effective_elevation_rad(slant_range_m, site_height_m, target_height_m);
  if (e >= 0.0) return true;
  // A falling ray is nearest the centre (at s cos e) after s sin(-e) of it;
  // beyond the target, the target itself is nearest, above the sphere.
  if (s * std::sin(-e) >= slant_range_m) return true;
  return s * std::cos(e) >= re;
}

Coverage::Coverage(const model::RegistrationSetup& truth) : truth_(&truth) {
  for (const model::RadarSetup& radar : truth.radars) {
    if (truth.world.earth) sites_.emplace_back(radar.site);
    limited_.push_back(std::isfinite(radar.max_range_m) || truth.world.earth ? 1 : 0);
  }
}

bool Coverage::sees(int radar, int target, double stamp_s) const {
  const std::size_t i = static_cast<std::size_t>(radar);
  if (limited_[i] == 0) return true;
  const model::RadarSetup& r = truth_->radars[i];
  const model::TargetSetup& j = truth_->targets[static_cast<std::size_t>(target)];
  const double t = stamp_s - r.biases[static_cast<int>(model::BiasKind::time_bias)];
  Eigen::Vector3d p;
  double height = 0.0;
  if (j.replay && truth_->world.earth) {  // T6: the recorded point itself
    Eigen::Vector3d v;
    j.replay->state(t, p, v);
    const double range = (p - sites_[i].ecef_m()).norm();
    if (!(range <= r.max_range_m)) return false;
    height = model::geodetic_of(p).height_m;
  } else {
    const Eigen::Vector2d track = model::motion_position(j.kind, j.theta, t);
    if (!truth_->world.earth) return (track - r.site_m).norm() <= r.max_range_m;
    const int n = model::parameter_count(j.kind);
    const double climb = j.kind == model::MotionKind::stationary ? 0.0 : j.theta[n + 1];
    height = j.theta[n] + climb * t;
    p = truth_->world.frame().ecef_at(track, height);
  }
  const double range = (p - sites_[i].ecef_m()).norm();
  if (!(range <= r.max_range_m)) return false;
  const double site_height = r.site.height_m;
  return above_effective_horizon(range, site_height, height) &&
         effective_elevation_rad(range, site_height, height) >=
             r.min_elevation_deg * std::numbers::pi / 180.0;
}

bool misses_plots(const model::RegistrationSetup& truth) {
  return std::any_of(truth.radars.begin(), truth.radars.end(),
                     [](const model::RadarSetup& r) { return r.detection_probability < 1.0; });
}

std::size_t drop_missed_plots(const model::RegistrationSetup& truth, std::uint64_t seed,
                              std::uint64_t scenario_index, std::uint64_t trial_index,
                              std::span<model::Report> reports, std::span<std::size_t> prefixes) {
  if (!misses_plots(truth)) return reports.size();
  RandomStream stream(seed, scenario_index, trial_index, RandomStream::kDetectionDomain);
  double u[4];
  std::size_t kept = 0, next_prefix = 0;
  for (std::size_t k = 0; k < reports.size(); ++k) {
    for (; next_prefix < prefixes.size() && prefixes[next_prefix] == k; ++next_prefix) {
      prefixes[next_prefix] = kept;
    }
    if (k % 4 == 0) stream.uniforms4(k / 4, u);
    const int radar = truth.radar_of(reports[k].sensor);
    const bool detected =
        radar < 0 ||
        u[k % 4] <= truth.radars[static_cast<std::size_t>(radar)].detection_probability;
    if (!detected) continue;
    if (kept != k) reports[kept] = reports[k];
    ++kept;
  }
  for (; next_prefix < prefixes.size(); ++next_prefix) prefixes[next_prefix] = kept;
  return kept;
}

}  // namespace biasreg::sim
