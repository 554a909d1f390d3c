// General-model setups shared by the registration tests (DESIGN 8).
#pragma once

#include <numbers>

#include "model/registration_setup.hpp"
#include "sim/registration_world.hpp"

namespace biasreg::test {

inline model::MotionParameters motion(std::initializer_list<double> values) {
  model::MotionParameters theta = model::MotionParameters::Zero();
  int i = 0;
  for (double v : values) theta[i++] = v;
  return theta;
}

/// The paper's case in the general form: one radar at the origin with the
/// paper's noise and offsets, scanning every second, a GPS on the same
/// stamps, 50 steps (t = 0..49 s), one of the paper's three targets.
inline model::RegistrationSetup paper_setup(int target) {
  model::RegistrationSetup setup;
  model::RadarSetup radar;
  radar.name = "radar";
  radar.biases << 15.0, 0.3, 0.0, 0.0;
  setup.radars.push_back(radar);
  setup.references.push_back({"gps", 1.0, 0.0, 10.0, {0}});
  if (target == 0) {
    setup.targets.push_back(
        {"stationary", model::MotionKind::stationary, motion({2000.0, 2000.0})});
  } else if (target == 1) {
    setup.targets.push_back(
        {"cv", model::MotionKind::constant_velocity, motion({3000.0, 500.0, -40.0, 20.0})});
  } else {
    setup.targets.push_back({"ct", model::MotionKind::constant_turn,
                             motion({2500.0, 2500.0, 30.0, std::numbers::pi, 0.05})});
  }
  return setup;
}
inline constexpr double kPaperDuration = 49.0;

/// Two radars 40 km apart with all four biases, ADS-B at 1 s on two of three
/// aircraft (one turning), 240 s: an air-traffic case.
inline model::RegistrationSetup atc_setup() {
  model::RegistrationSetup setup;
  model::RadarSetup west, east;
  west.name = "west";
  west.site_m = {-20000.0, 0.0};
  west.scan_period_s = 4.0;
  west.sigma_range_m = 20.0;
  west.sigma_bearing_rad = 1e-3;
  west.biases << 40.0, 0.004, 3e-4, 0.8;
  west.estimated = {true, true, true, true};
  east = west;
  east.name = "east";
  east.site_m = {20000.0, -3000.0};
  east.scan_period_s = 5.0;
  east.scan_phase_s = 0.5;
  east.biases << -25.0, -0.003, -2e-4, -0.4;
  setup.radars = {west, east};
  setup.references.push_back({"adsb", 1.0, 0.0, 12.0, {0, 1}});
  setup.targets.push_back(
      {"a1", model::MotionKind::constant_velocity, motion({30000.0, 20000.0, -180.0, 40.0})});
  setup.targets.push_back(
      {"a2", model::MotionKind::constant_turn, motion({-10000.0, 30000.0, 200.0, -0.5, 0.004})});
  setup.targets.push_back(
      {"a3", model::MotionKind::constant_velocity, motion({0.0, -25000.0, 150.0, 160.0})});
  return setup;
}

/// Relative registration with a large angle: two radars 30 km apart, no
/// reference, radar a's bearing bias `bearing_bias_rad`, range and bearing
/// offsets estimated on both, three aircraft (one turning), 200 s.  From zero
/// biases the solve falls into a far local minimum (DESIGN G8).
inline model::RegistrationSetup relative_setup(double bearing_bias_rad) {
  model::RegistrationSetup setup;
  model::RadarSetup a, b;
  a.name = "a";
  a.site_m = {-15000.0, 0.0};
  a.scan_period_s = 4.0;
  a.sigma_range_m = 20.0;
  a.sigma_bearing_rad = 1e-3;
  a.biases << 30.0, bearing_bias_rad, 0.0, 0.0;
  b = a;
  b.name = "b";
  b.site_m = {15000.0, 2000.0};
  b.scan_period_s = 5.0;
  b.scan_phase_s = 1.0;
  b.sigma_range_m = 25.0;
  b.sigma_bearing_rad = 1.2e-3;
  b.biases << -20.0, 0.01, 0.0, 0.0;
  setup.radars = {a, b};
  setup.targets.push_back(
      {"t1", model::MotionKind::constant_velocity, motion({20000.0, 25000.0, -150.0, 30.0})});
  setup.targets.push_back(
      {"t2", model::MotionKind::constant_turn, motion({-5000.0, 30000.0, 200.0, -0.5, 0.01})});
  setup.targets.push_back(
      {"t3", model::MotionKind::constant_velocity, motion({0.0, -20000.0, 120.0, 150.0})});
  return setup;
}
inline constexpr double kRelativeDuration = 200.0;

}  // namespace biasreg::test
