// DESIGN S, S2-S4, 5.
#include "sim/trial_generator.hpp"

#include <cassert>
#include <cmath>

#include "model/radar_model.hpp"
#include "sim/random_stream.hpp"

namespace biasreg::sim {

std::vector<TruthSample> make_truth(const TargetMotion& motion, int steps, double sample_time_s) {
  std::vector<TruthSample> truth;
  truth.reserve(static_cast<std::size_t>(steps));
  for (int k = 1; k <= steps; ++k) {
    const double t = step_time(k, sample_time_s);
    const Eigen::Vector2d p = motion.position_at(t);
    // The unbiased, noise-free radar measurement (DESIGN G1 at the origin);
    // measure_radar adds the offsets and the noise.
    const Eigen::Vector2d z = model::predict_radar(Eigen::Vector2d::Zero(), p, Eigen::Vector2d::Zero(),
                                                   model::RadarBiases::Zero())
                                  .z;
    truth.push_back({t, p, z[0], z[1]});
  }
  return truth;
}

void generate_trial(std::span<const TruthSample> truth, const RadarParams& radar,
                    const GpsParams& gps, std::uint64_t seed, std::uint64_t scenario_index,
                    std::uint64_t trial_index, std::span<SensorSample> out) {
  assert(out.size() == truth.size());
  RandomStream stream(seed, scenario_index, trial_index);
  // One block per step: the draws of step k never move.
  stream.for_each_block(truth.size(), [&](std::size_t k, const double* z) {
    const PolarMeasurement m =
        measure_radar(truth[k].range_m, truth[k].bearing_rad, radar, z[0], z[1]);
    out[k] = {m.range_m, m.bearing_rad, measure_gps(truth[k].position_m, gps, z[2], z[3])};
  });
}

}  // namespace biasreg::sim
