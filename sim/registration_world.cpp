// DESIGN G1, G2, 5.
#include "sim/registration_world.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <numbers>

#include "model/radar_model.hpp"
#include "sim/coverage.hpp"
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

namespace {

// The schedule, each report measured when `measured` (T1-T4, T6).
std::vector<model::Report> schedule(const model::RegistrationSetup& truth, double duration_s,
                                    bool coverage_limits, bool measured) {
  const model::Sensors sensors(truth);
  const Coverage coverage(truth);  // T1, T2
  std::vector<model::Report> reports;
  auto add = [&](int sensor, int target, double t, const model::RadarBiases& biases) {
    if (!measured) {
      reports.push_back({t, sensor, target, {}});
      return;
    }
    const model::SensorModel& model = sensors[sensor];
    const model::TargetSetup& setup = truth.targets[static_cast<std::size_t>(target)];
    model::Measurement z;
    if (setup.replay && truth.world.earth) {  // T6: the recorded point itself
      Eigen::Vector3d p, v;
      setup.replay->state(t - biases[3], p, v);
      z = model.measure_point(p, model::geodetic_of(p), biases);
    } else {
      z = model.predict(setup.kind, setup.theta, t, biases);  // DESIGN G1, G2
    }
    model.noise().wrap(z);
    reports.push_back({t, sensor, target, z});
  };
  for (std::size_t i = 0; i < truth.radars.size(); ++i) {
    const model::RadarSetup& radar = truth.radars[i];
    const int sensor = truth.radar_sensor(static_cast<int>(i));
    for_each_stamp(radar.scan_period_s, radar.scan_phase_s, duration_s, [&](double t) {
      for (std::size_t j = 0; j < truth.targets.size(); ++j) {
        const int target = static_cast<int>(j);
        if (truth.targets[j].exists_at(t) &&
            (!coverage_limits || coverage.sees(static_cast<int>(i), target, t))) {
          add(sensor, target, t, radar.biases);
        }
      }
    });
  }
  for (std::size_t l = 0; l < truth.references.size(); ++l) {
    const model::ReferenceSetup& reference = truth.references[l];
    const int sensor = truth.reference_sensor(static_cast<int>(l));
    for_each_stamp(reference.period_s, reference.phase_s, duration_s, [&](double t) {
      for (int j : reference.targets) {
        if (truth.targets[static_cast<std::size_t>(j)].exists_at(t)) {
          add(sensor, j, t, model::RadarBiases::Zero());
        }
      }
    });
  }
  std::stable_sort(
      reports.begin(), reports.end(),
      [](const model::Report& a, const model::Report& b) { return a.time_s < b.time_s; });
  return reports;
}

}  // namespace

std::vector<model::Report> report_schedule(const model::RegistrationSetup& truth,
                                           double duration_s, bool coverage_limits) {
  return schedule(truth, duration_s, coverage_limits, true);
}

std::vector<model::Report> schedule_stamps(const model::RegistrationSetup& truth,
                                           double duration_s, bool coverage) {
  return schedule(truth, duration_s, coverage, false);
}

std::vector<char> reported_targets(const model::RegistrationSetup& truth, double duration_s) {
  std::vector<char> reported(truth.targets.size(), 0);
  for (const model::ReferenceSetup& reference : truth.references) {
    for_each_stamp(reference.period_s, reference.phase_s, duration_s, [&](double t) {
      for (int j : reference.targets) {
        if (truth.targets[static_cast<std::size_t>(j)].exists_at(t)) {
          reported[static_cast<std::size_t>(j)] = 1;
        }
      }
    });
  }
  const Coverage coverage(truth);  // T1, T2
  for (std::size_t j = 0; j < truth.targets.size(); ++j) {
    const model::TargetSetup& target = truth.targets[j];
    for (std::size_t i = 0; i < truth.radars.size() && reported[j] == 0; ++i) {
      const model::RadarSetup& radar = truth.radars[i];
      // The stamps of report_schedule's for_each_stamp, until the first report.
      for (long n = 0; reported[j] == 0; ++n) {
        const double t = radar.scan_phase_s + static_cast<double>(n) * radar.scan_period_s;
        if (t > duration_s + 1e-9 * radar.scan_period_s) break;
        if (t >= 0.0 && target.exists_at(t) &&
            coverage.sees(static_cast<int>(i), static_cast<int>(j), t)) {
          reported[j] = 1;
        }
      }
    }
  }
  return reported;
}

void generate_reports(const model::Sensors& sensors, std::span<const model::Report> schedule,
                      std::uint64_t seed, std::uint64_t scenario_index,
                      std::uint64_t trial_index, std::span<model::Report> out) {
  assert(out.size() == schedule.size());
  // The trial's normals as one sequence, each report taking its sensor's
  // dimension of them in schedule order.  The paper's case (a radar report
  // and a reference fix at each stamp) so draws the four numbers of step k
  // from block k, as the paper's world does (DESIGN S).
  std::size_t blocks = 0;  // of four normals
  for (const model::Report& r : schedule) blocks += static_cast<std::size_t>(r.value.size());
  blocks = (blocks + 3) / 4;
  RandomStream stream(seed, scenario_index, trial_index);
  constexpr std::size_t kBatch = 32;  // blocks drawn together
  double z[4 * kBatch + model::kMaxMeasurement];
  std::size_t next = 0, end = 0;  // the undrawn normals are z[next, end)
  for (std::size_t k = 0; k < schedule.size(); ++k) {
    const std::size_t dimension = static_cast<std::size_t>(schedule[k].value.size());
    if (end - next < dimension) {
      std::copy(z + next, z + end, z);
      end -= next;
      next = 0;
      const std::size_t n = std::min(kBatch, blocks);
      stream.normals({z + end, 4 * n});
      end += 4 * n;
      blocks -= n;
    }
    const model::Report& h = schedule[k];
    model::Report& r = out[k];
    r.time_s = h.time_s;
    r.sensor = h.sensor;
    r.target = h.target;
    sensors[h.sensor].noise().perturb(h.value, z + next, r.value);
    next += dimension;
  }
}

void generate_reports(const model::RegistrationSetup& truth,
                      std::span<const model::Report> schedule, std::uint64_t seed,
                      std::uint64_t scenario_index, std::uint64_t trial_index,
                      std::span<model::Report> out) {
  const model::Sensors sensors(truth);
  generate_reports(sensors, schedule, seed, scenario_index, trial_index, out);
  inject_outliers(outlier_plan(truth, schedule), sensors, seed, scenario_index, trial_index, out);
}

std::vector<model::Report> trial_reports(const model::RegistrationSetup& truth,
                                         std::span<const model::Report> schedule,
                                         std::uint64_t seed, std::uint64_t scenario_index,
                                         std::uint64_t trial_index) {
  std::vector<model::Report> reports(schedule.size());
  generate_reports(truth, schedule, seed, scenario_index, trial_index, reports);
  reports.resize(drop_missed_plots(truth, seed, scenario_index, trial_index, reports));
  return reports;
}

bool OutlierPlan::any() const {
  return std::any_of(fraction.begin(), fraction.end(), [](double f) { return f > 0.0; });
}

OutlierPlan outlier_plan(const model::RegistrationSetup& truth,
                         std::span<const model::Report> schedule) {
  OutlierPlan plan;
  plan.fraction.assign(static_cast<std::size_t>(truth.sensor_count()), 0.0);
  plan.max_range_m.assign(plan.fraction.size(), 0.0);
  plan.targets = static_cast<int>(truth.targets.size());
  for (std::size_t i = 0; i < truth.radars.size(); ++i) {
    plan.fraction[static_cast<std::size_t>(truth.radar_sensor(static_cast<int>(i)))] =
        truth.radars[i].outlier_fraction;
  }
  for (std::size_t l = 0; l < truth.references.size(); ++l) {
    // A wrong address needs another target to name.
    plan.fraction[static_cast<std::size_t>(truth.reference_sensor(static_cast<int>(l)))] =
        plan.targets > 1 ? truth.references[l].outlier_fraction : 0.0;
  }
  for (const model::Report& r : schedule) {
    if (truth.radar_of(r.sensor) < 0) continue;
    double& farthest = plan.max_range_m[static_cast<std::size_t>(r.sensor)];
    farthest = std::max(farthest, r.value[0]);
  }
  return plan;
}

void inject_outliers(const OutlierPlan& plan, const model::Sensors& sensors,
                     std::uint64_t seed, std::uint64_t scenario_index, std::uint64_t trial_index,
                     std::span<model::Report> reports) {
  if (!plan.any()) return;
  RandomStream stream(seed, scenario_index, trial_index, RandomStream::kOutlierDomain);
  for (std::size_t k = 0; k < reports.size(); ++k) {
    model::Report& r = reports[k];
    const auto sensor = static_cast<std::size_t>(r.sensor);
    if (!(plan.fraction[sensor] > 0.0)) continue;
    double u[4];
    stream.uniforms4(k, u);
    if (!(u[0] <= plan.fraction[sensor])) continue;
    if (plan.max_range_m[sensor] > 0.0) {  // a radar: clutter anywhere in its coverage
      r.value[0] = u[1] * plan.max_range_m[sensor];
      r.value[1] = 2.0 * std::numbers::pi * u[2];
      sensors[r.sensor].noise().wrap(r.value);
    } else {  // a reference: another target's identity
      const int others = plan.targets - 1;
      int other = std::min(static_cast<int>(u[1] * others), others - 1);
      if (other >= r.target) ++other;
      r.target = other;
    }
  }
}

}  // namespace biasreg::sim
