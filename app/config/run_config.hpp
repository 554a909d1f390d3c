// The Monte-Carlo run configuration (TOML) and its validation.  DESIGN 6 (config),
// DESIGN 4 (sweeps).  Every key is checked for type and range; unknown keys are
// rejected; every problem is an InputError naming the file, line and key.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "app/config/estimator_spec.hpp"
#include "app/config/general_config.hpp"
#include "estimators/observation.hpp"
#include "sim/gps.hpp"
#include "sim/radar.hpp"
#include "sim/target_motion.hpp"

namespace biasreg::app {

struct ScenarioConfig {
  std::string name;
  sim::TargetMotion motion;
  /// Set when the start is given as range_m/bearing_rad (sweepable as scenario.range_m).
  std::optional<double> start_range_m, start_bearing_rad;
};

struct RunConfig {
  std::string path;
  long trials = 1000;
  int steps = 50;
  double sample_time_s = 1.0;
  std::uint64_t seed = 2016;
  /// Trials per block (DESIGN 5); 0: about 256 KiB of records.  The statistics
  /// depend on it (in their last bits), never on threads or processes.
  long block_trials = 0;
  sim::RadarParams radar;
  sim::GpsParams gps;
  std::vector<ScenarioConfig> scenarios;
  std::vector<EstimatorSpec> estimators;

  est::SensorNoise noise() const {
    return {radar.sigma_range_m, radar.sigma_bearing_rad, gps.sigma_m};
  }
};

/// The paper form's file, without its [sweep] (load_run_config expands that).
RunConfig load_paper_config(const std::string& path);

/// The general form the paper form is shorthand for (DESIGN 8, last point):
/// one radar "radar" at the origin with the offsets estimated, scanning every
/// sample time from t = 0; a reference "gps" fixing the target at every scan;
/// each scenario's target alone; evaluations at every step (the first at
/// t = 0) with the step view of the moments; the estimators on the pairs.
GeneralConfig general_form(const RunConfig& config);

/// Sets a paper-form sweep parameter in the document: `run.KEY`, `radar.KEY`
/// or `gps.KEY` (the table added if absent), `scenario.KEY` in every scenario
/// that has KEY, `scenario.NAME.KEY` in the one named.  Returns an error text.
std::string set_paper_key(toml::table& document, const std::string& parameter, double value,
                          bool integer);

}  // namespace biasreg::app
