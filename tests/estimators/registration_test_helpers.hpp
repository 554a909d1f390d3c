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

/// DESIGN A: two SSRs on the earth about 45.8 N 16.0 E (150 km apart, on
/// hills), all four biases each, ADS-B at 1 s on two of four aircraft at
/// 7-11 km, climbing, descending and turning, 300 s.  Heading and turn rate
/// are the plane's (counter-clockwise from east, positive to the left).
inline model::RegistrationSetup earth_setup() {
  model::RegistrationSetup setup;
  setup.world = {true, 45.8, 16.0};
  const model::EarthFrame frame = setup.world.frame();
  model::RadarSetup north, south;
  north.name = "north";
  north.site = {45.90, 15.96, 1030.0};
  north.reports_altitude = true;
  north.scan_period_s = 4.0;
  north.sigma_range_m = 40.0;
  north.sigma_bearing_rad = 1e-3;
  north.sigma_altitude_m = 10.0;
  north.biases << 60.0, 0.0017, 3e-4, 0.5;
  north.estimated = {true, true, true, true};
  south = north;
  south.name = "south";
  south.site = {45.28, 14.20, 1390.0};
  south.scan_period_s = 5.0;
  south.scan_phase_s = 1.0;
  south.biases << -40.0, -0.0009, -2e-4, -0.3;
  for (model::RadarSetup* r : {&north, &south}) {
    r->site_m = frame.plane_of(r->site.lat_deg, r->site.lon_deg);
  }
  setup.radars = {north, south};
  model::ReferenceSetup adsb{"adsb", 1.0, 0.0, 15.0, {0, 1}};
  adsb.sigma_height_m = 10.0;
  setup.references.push_back(adsb);
  setup.targets.push_back({"a1", model::MotionKind::constant_velocity,
                           motion({-60000.0, 20000.0, 200.0, -30.0, 9000.0, 5.0})});
  setup.targets.push_back({"a2", model::MotionKind::constant_turn,
                           motion({-20000.0, -60000.0, 220.0, 1.05, -0.0035, 10500.0, 0.0})});
  setup.targets.push_back({"a3", model::MotionKind::constant_velocity,
                           motion({30000.0, 40000.0, -180.0, -120.0, 7000.0, -4.0})});
  setup.targets.push_back({"a4", model::MotionKind::constant_turn,
                           motion({-90000.0, -10000.0, 190.0, -0.52, 0.0026, 11000.0, 0.0})});
  return setup;
}
inline constexpr double kEarthDuration = 300.0;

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

/// DESIGN D6: the ATC case over 240 s with `clutter` of each radar's plots
/// and `wrong` of the fixes made outliers, the same trial without them, and
/// how many reports differ.
struct OutlierCase {
  model::RegistrationSetup truth = atc_setup(), known;
  std::vector<model::Report> reports, clean;
  int clutter = 0, wrong = 0;  ///< plots replaced, fixes given another target
  OutlierCase(double clutter_fraction, double wrong_fraction, std::uint64_t seed) {
    for (model::RadarSetup& radar : truth.radars) radar.outlier_fraction = clutter_fraction;
    truth.references[0].outlier_fraction = wrong_fraction;
    known = model::known_to_estimators(truth);
    const auto schedule = sim::report_schedule(truth, 240.0);
    reports.resize(schedule.size());
    clean.resize(schedule.size());
    sim::generate_reports(truth, schedule, seed, 0, 0, reports);
    sim::generate_reports(model::Sensors(truth), schedule, seed, 0, 0, clean);  // no outliers
    for (std::size_t k = 0; k < reports.size(); ++k) {
      if (truth.radar_of(reports[k].sensor) >= 0) {
        clutter += reports[k].value != clean[k].value ? 1 : 0;
      } else {
        wrong += reports[k].target != clean[k].target ? 1 : 0;
      }
    }
  }
};

}  // namespace biasreg::test
