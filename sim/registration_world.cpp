// DESIGN G1, G2, 5.
#include "sim/registration_world.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>

#include "model/radar_model.hpp"
#include "sim/random_stream.hpp"

namespace biasreg::sim {
namespace {

// Stamps phase + n period in [0, duration]; a tolerance of 1e-9 of a period
// keeps the last stamp when duration is a multiple of the period.
template <class F>
void for_each_stamp(double period_s, double phase_s, double duration_s, F&& f) {
  for (long n = 0;; ++n) {
    const double t = phase_s + static_cast<double>(n) * period_s;
    if (t > duration_s + 1e-9 * period_s) break;
    if (t >= 0.0) f(t);
  }
}

}  // namespace

std::vector<model::Report> report_schedule(const model::RegistrationSetup& truth,
                                           double duration_s) {
  std::vector<model::Report> reports;
  for (std::size_t i = 0; i < truth.radars.size(); ++i) {
    const model::RadarSetup& radar = truth.radars[i];
    for_each_stamp(radar.scan_period_s, radar.scan_phase_s, duration_s, [&](double t) {
      for (std::size_t j = 0; j < truth.targets.size(); ++j) {
        const model::TargetSetup& target = truth.targets[j];
        const model::ReportPrediction h = model::predict_report(
            radar.site_m, target.kind, target.theta, t, radar.biases);  // DESIGN G1
        reports.push_back({t,
                           true,
                           static_cast<int>(i),
                           static_cast<int>(j),
                           {h.z[0], model::wrap_angle(h.z[1])}});
      }
    });
  }
  for (std::size_t l = 0; l < truth.references.size(); ++l) {
    const model::ReferenceSetup& reference = truth.references[l];
    for_each_stamp(reference.period_s, reference.phase_s, duration_s, [&](double t) {
      for (int j : reference.targets) {
        const model::TargetSetup& target = truth.targets[static_cast<std::size_t>(j)];
        reports.push_back({t, false, static_cast<int>(l), j,
                           model::motion_position(target.kind, target.theta, t)});  // DESIGN G2
      }
    });
  }
  std::stable_sort(
      reports.begin(), reports.end(),
      [](const model::Report& a, const model::Report& b) { return a.time_s < b.time_s; });
  return reports;
}

void generate_reports(const model::RegistrationSetup& truth,
                      std::span<const model::Report> schedule, std::uint64_t seed,
                      std::uint64_t scenario_index, std::uint64_t trial_index,
                      std::span<model::Report> out) {
  assert(out.size() == schedule.size());
  RandomStream stream(seed, scenario_index, trial_index);
  // One block per report: the draws of report k never move.
  stream.for_each_block(schedule.size(), [&](std::size_t k, const double* z) {
    model::Report r = schedule[k];
    if (r.from_radar) {
      const model::RadarSetup& radar = truth.radars[static_cast<std::size_t>(r.sensor)];
      r.value[0] += radar.sigma_range_m * z[0];
      r.value[1] = model::wrap_angle(r.value[1] + radar.sigma_bearing_rad * z[1]);
    } else {
      r.value += truth.references[static_cast<std::size_t>(r.sensor)].sigma_m *
                 Eigen::Vector2d(z[0], z[1]);
    }
    out[k] = r;
  });
}

}  // namespace biasreg::sim
