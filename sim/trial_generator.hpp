// One Monte-Carlo trial of the world: the target's truth and what the radar and
// the GPS report at every step.  DESIGN S, S2-S4, 5.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <span>
#include <vector>

#include "sim/gps.hpp"
#include "sim/radar.hpp"
#include "sim/target_motion.hpp"

namespace biasreg::sim {

/// The truth at one step, computed once per scenario (it is the same in every trial).
struct TruthSample {
  double time_s;
  Eigen::Vector2d position_m;
  double range_m;
  double bearing_rad;
};

/// What the sensors report at one step.
struct SensorSample {
  double range_m;
  double bearing_rad;
  Eigen::Vector2d gps_m;
};

/// The truth at steps 1..steps, t_k = (k - 1) T.
std::vector<TruthSample> make_truth(const TargetMotion& motion, int steps, double sample_time_s);

/// Fills `out` (one entry per truth sample) from the trial's own random stream.
/// Does not allocate.
void generate_trial(std::span<const TruthSample> truth, const RadarParams& radar,
                    const GpsParams& gps, std::uint64_t seed, std::uint64_t scenario_index,
                    std::uint64_t trial_index, std::span<SensorSample> out);

}  // namespace biasreg::sim
