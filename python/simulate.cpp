// biasreg.simulate and biasreg.bound: one trial as `run` draws it, and the
// bounds, in the terms of the config's form.
#include <fmt/format.h>

#include "app/run/general_monte_carlo.hpp"
#include "estimators/registration_bound.hpp"
#include "python/commands.hpp"
#include "python/support.hpp"
#include "sim/registration_world.hpp"

namespace biasreg::python {
namespace {

// The paper form's trial in its own columns: drawn by the general world from
// the config's general form (a radar report and a GPS fix per step).
py::dict simulate_paper(const app::GeneralConfig& c, std::size_t scenario, long trial) {
  const model::RegistrationSetup truth = c.truth(scenario);
  const std::vector<model::Report> schedule = sim::report_schedule(truth, c.duration_s);
  std::vector<model::Report> reports(schedule.size());
  sim::generate_reports(truth, schedule, c.seed, scenario, static_cast<std::uint64_t>(trial),
                        reports);
  const auto n = static_cast<py::ssize_t>(reports.size() / 2);
  Array time(n), range(n), bearing(n), gps({n, py::ssize_t{2}}), truth_xy({n, py::ssize_t{2}});
  const model::TargetSetup& target = truth.targets.front();
  for (py::ssize_t k = 0; k < n; ++k) {
    const model::Report& radar = reports[2 * static_cast<std::size_t>(k)];
    const model::Report& fix = reports[2 * static_cast<std::size_t>(k) + 1];
    const Eigen::Vector2d p = model::motion_position(target.kind, target.theta, radar.time_s);
    time.mutable_at(k) = radar.time_s;
    range.mutable_at(k) = radar.value[0];
    bearing.mutable_at(k) = radar.value[1];
    gps.mutable_at(k, 0) = fix.value[0];
    gps.mutable_at(k, 1) = fix.value[1];
    truth_xy.mutable_at(k, 0) = p.x();
    truth_xy.mutable_at(k, 1) = p.y();
  }
  py::dict out;
  out["time_s"] = time;
  out["range_m"] = range;
  out["bearing_rad"] = bearing;
  out["gps_xy"] = gps;
  out["truth_xy"] = truth_xy;
  return out;
}

py::dict bound_paper(const app::GeneralConfig& c) {
  py::dict out;
  py::list scenarios;
  for (const app::GeneralScenarioResult& s : app::general_scenario_bounds(c)) {
    const auto n = static_cast<py::ssize_t>(s.times_s.size());
    Array time(n), crlb({n, py::ssize_t{2}}), g4({n, py::ssize_t{2}});
    for (py::ssize_t k = 0; k < n; ++k) {
      const std::size_t i = static_cast<std::size_t>(k);
      time.mutable_at(k) = s.times_s[i];
      for (int j = 0; j < 2; ++j) {
        crlb.mutable_at(k, j) = std::sqrt(s.steps->crlb_variance[i][j]);
        g4.mutable_at(k, j) = std::sqrt(s.bound_variance[i][j]);
      }
    }
    py::dict d;
    d["name"] = s.name;
    d["time_s"] = time;
    d["crlb_sqrt"] = crlb;  // C1: (range m, bearing rad) per step
    d["g4_sqrt"] = g4;      // G4, the motion model known
    scenarios.append(d);
  }
  out["parameters"] = py::make_tuple("range_bias", "bearing_bias");
  out["scenarios"] = scenarios;
  return out;
}

// DESIGN G1, G2, 5: the trial the runner draws, from the same schedule and stream.
py::dict simulate_general(const app::GeneralConfig& c, std::size_t scenario, long trial) {
  const model::RegistrationSetup truth = c.truth(scenario);
  const std::vector<model::Report> schedule = sim::report_schedule(truth, c.duration_s);
  const std::vector<model::Report> reports =
      sim::trial_reports(truth, schedule, c.seed, scenario, static_cast<std::uint64_t>(trial));
  py::dict out = ReportColumns(truth)(reports);
  const auto n = static_cast<py::ssize_t>(reports.size());
  Array truth_xy({n, py::ssize_t{2}});
  auto xy = truth_xy.mutable_unchecked<2>();
  for (py::ssize_t k = 0; k < n; ++k) {
    const model::Report& r = reports[static_cast<std::size_t>(k)];
    const model::TargetSetup& target = truth.targets[static_cast<std::size_t>(r.target)];
    const model::TruthMotion m = model::truth_motion(truth.world, target, r.time_s);  // T6
    const Eigen::Vector2d p = model::motion_position(m.kind, m.theta, r.time_s);
    xy(k, 0) = p.x();
    xy(k, 1) = p.y();
  }
  const model::ParameterLayout layout(truth);
  const Eigen::VectorXd beta = layout.pack(truth).head(layout.bias_count());
  const std::vector<std::size_t> prefix = app::evaluation_prefixes(c, reports);  // those kept
  const auto evaluations = static_cast<py::ssize_t>(prefix.size());
  Array times(evaluations);
  py::array_t<std::int64_t> counts(evaluations);
  for (py::ssize_t k = 0; k < evaluations; ++k) {
    times.mutable_at(k) = c.evaluation_time(static_cast<int>(k) + 1);
    counts.mutable_at(k) = static_cast<std::int64_t>(prefix[static_cast<std::size_t>(k)]);
  }
  out["truth_xy"] = truth_xy;  // the report's target at the report's stamp
  out["parameters"] = parameter_names(truth);
  out["bias"] = Array(beta.size(), beta.data());
  out["evaluation_time_s"] = times;
  out["evaluation_reports"] = counts;  // reports stamped up to each evaluation time
  return out;
}

// DESIGN G4 per evaluation time, report by report as in the runner; infinite
// while the information is singular.
py::dict bound_general(const app::GeneralConfig& c) {
  py::list scenarios;
  py::list parameters;
  const std::vector<app::GeneralScenarioResult> bounds = app::general_scenario_bounds(c);
  for (std::size_t s = 0; s < bounds.size(); ++s) {
    const app::GeneralScenarioResult& r = bounds[s];
    const auto evaluations = static_cast<py::ssize_t>(r.times_s.size());
    const auto biases = evaluations > 0 ? r.bound_variance[0].size() : 0;
    Array time(evaluations), g4({evaluations, static_cast<py::ssize_t>(biases)});
    for (py::ssize_t k = 0; k < evaluations; ++k) {
      const std::size_t i = static_cast<std::size_t>(k);
      time.mutable_at(k) = r.times_s[i];
      for (Eigen::Index b = 0; b < biases; ++b) {
        g4.mutable_at(k, b) = std::sqrt(r.bound_variance[i][b]);
      }
    }
    py::dict d;
    d["name"] = r.name;
    d["time_s"] = time;
    d["g4_sqrt"] = g4;
    scenarios.append(d);
    parameters = parameter_names(r.truth);  // the radars', the same in every scenario
  }
  py::dict out;
  out["parameters"] = parameters;
  out["scenarios"] = scenarios;
  return out;
}

}  // namespace

// Every function dispatches on the form of its config (DESIGN 8).
py::dict simulate(const py::object& config, const py::object& scenario, long trial) {
  if (trial < 0) {
    throw py::value_error(
        fmt::format("simulate(): argument 'trial' must be >= 0, found {}", trial));
  }
  const app::GeneralConfig c = load(config);
  const std::size_t index = scenario_index(scenario, c);
  return c.step_moments ? simulate_paper(c, index, trial) : simulate_general(c, index, trial);
}

py::dict bound(const py::object& config) {
  const app::GeneralConfig c = load(config);
  return c.step_moments ? bound_paper(c) : bound_general(c);
}

}  // namespace biasreg::python
