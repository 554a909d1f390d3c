#include "app/config/run_config.hpp"

#include <fmt/format.h>
#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <set>
#include <utility>

#include "app/config/option_readers.hpp"
#include "app/config/toml_path.hpp"
#include "app/config/toml_reader.hpp"
#include "app/io/input_error.hpp"

namespace biasreg::app {
namespace {

ScenarioConfig read_scenario(const std::string& file, const toml::table& table, std::size_t index) {
  TableReader t(file, table, fmt::format("scenario[{}].", index));
  ScenarioConfig s;
  s.name = t.required_string("name");
  if (!valid_name(s.name)) t.fail("name", kNameRule);
  const std::string motion = t.required_string("motion");
  if (!sim::parse_motion_kind(motion, s.motion.kind)) {
    t.fail("motion", fmt::format("unknown motion '{}' (expected stationary, constant-velocity, "
                                 "constant-turn)",
                                 motion));
  }
  const auto position = t.vector2("position_m");
  s.start_range_m = t.number("range_m");
  s.start_bearing_rad = t.number("bearing_rad");
  if (position && (s.start_range_m || s.start_bearing_rad)) {
    t.fail("range_m", "give either position_m or range_m and bearing_rad, not both");
  }
  if (position) {
    s.motion.position_m = *position;
  } else if (s.start_range_m && s.start_bearing_rad) {
    if (*s.start_range_m <= 0.0) t.fail("range_m", "must be > 0");
  } else {
    t.fail("position_m", "missing (required: position_m, or range_m and bearing_rad)");
  }
  switch (s.motion.kind) {
    case sim::MotionKind::stationary:
      break;
    case sim::MotionKind::constant_velocity: {
      const auto velocity = t.vector2("velocity_mps");
      if (!velocity) t.fail("velocity_mps", "missing (required for constant-velocity)");
      s.motion.velocity_mps = *velocity;
      break;
    }
    case sim::MotionKind::constant_turn: {
      for (const char* key : {"speed_mps", "heading_rad", "turn_rate_radps"}) {
        if (!table.get(key)) t.fail(key, "missing (required for constant-turn)");
      }
      s.motion.speed_mps = t.non_negative("speed_mps", 0.0);
      s.motion.heading_rad = t.number("heading_rad", 0.0);
      s.motion.turn_rate_radps = t.number("turn_rate_radps", 0.0);
      break;
    }
  }
  t.finish();
  return s;
}

EstimatorSpec read_estimator(const std::string& file, const toml::table& table, std::size_t index) {
  TableReader t(file, table, fmt::format("estimator[{}].", index));
  EstimatorSpec spec;
  spec.name = t.required_string("name");
  if (!valid_name(spec.name)) t.fail("name", kNameRule);
  const std::string kind = t.required_string("kind");
  spec.entry = est::find_estimator(kind);
  if (!spec.entry) {
    t.fail("kind",
           fmt::format("unknown estimator '{}' (expected {})", kind, est::estimator_names()));
  }
  if (!spec.entry->solves_paper_model()) {
    t.fail("kind", fmt::format("'{}' solves the {} only: write the config in the general form "
                               "([[radar]], [[reference]], run.duration_s; see configs/atc.toml)",
                               kind, spec.entry->models_text()));
  }
  TomlOptionReader options(t);
  spec.estimator = spec.entry->configure(options);
  t.finish();  // every key the estimator did not read is unknown
  return spec;
}

void place_polar_starts(RunConfig& config) {
  for (ScenarioConfig& s : config.scenarios) {
    if (s.start_range_m && s.start_bearing_rad) {
      s.motion.position_m = *s.start_range_m * est::unit(*s.start_bearing_rad);
    }
  }
}

// The nearest and farthest a target comes to the radar over t in [0, end]:
// a segment's for constant velocity; for a turn the tighter of its circle's
// and of the distance it travels.  Every step lies on that path.
std::pair<double, double> path_range_bounds(const sim::TargetMotion& m, double end_s) {
  const Eigen::Vector2d& p0 = m.position_m;
  const double r0 = p0.norm();
  switch (m.kind) {
    case sim::MotionKind::stationary:
      return {r0, r0};
    case sim::MotionKind::constant_velocity: {
      const Eigen::Vector2d& v = m.velocity_mps;
      const double vv = v.squaredNorm();
      const double closest = vv > 0.0 ? std::clamp(-p0.dot(v) / vv, 0.0, end_s) : 0.0;
      return {(p0 + closest * v).norm(), std::max(r0, (p0 + end_s * v).norm())};
    }
    case sim::MotionKind::constant_turn: {
      const double travelled = std::abs(m.speed_mps) * end_s;
      double nearest = r0 - travelled, farthest = r0 + travelled;
      const double w = m.turn_rate_radps;
      if (std::abs(w) >= 1e-300) {  // DESIGN S1: below that it is CV
        const double radius = std::abs(m.speed_mps / w);
        const double centre = (p0 + m.speed_mps / w * est::unit_normal(m.heading_rad)).norm();
        nearest = std::max(nearest, std::abs(centre - radius));
        farthest = std::min(farthest, centre + radius);
      }
      return {nearest, farthest};
    }
  }
  return {0.0, std::numeric_limits<double>::infinity()};
}

// What keeps the model's arithmetic finite (the sigmas are read in range): the
// sample time below 1e6, and every target between 1 mm and 1e7 m from the
// radar at every step.  Empty when the world is sound, else
// (field, message).
std::pair<std::string, std::string> world_problem(const RunConfig& c) {
  if (c.sample_time_s > 1e6) {
    return {"run.sample_time_s", fmt::format("must be at most 1e6, found {}", c.sample_time_s)};
  }
  for (std::size_t i = 0; i < c.scenarios.size(); ++i) {
    // A path well inside the limits has every step inside: no pass over up
    // to 1e7 steps per scenario (and per sweep value).  Near a limit, or
    // beyond it, the steps decide, one by one.
    const auto [nearest, farthest] =
        path_range_bounds(c.scenarios[i].motion, sim::step_time(c.steps, c.sample_time_s));
    const double margin = 1e-9 * (c.scenarios[i].motion.position_m.norm() + farthest);
    if (nearest > 1e-3 + margin && farthest < 1e7 - margin) continue;
    for (int k = 1; k <= c.steps; ++k) {
      const double t = sim::step_time(k, c.sample_time_s);
      const double range = c.scenarios[i].motion.position_at(t).norm();
      if (!(range >= 1e-3 && range <= 1e7)) {
        return {fmt::format("scenario[{}].position_m", i),
                fmt::format("the target is {} m from the radar at step {} (t = {} s); the model "
                            "needs 1 mm to 1e7 m",
                            range, k, t)};
      }
    }
  }
  return {};
}

// [run], [radar], [gps]: each optional, each key with its default.
void read_run_radar_gps(const std::string& path, const toml::table& root, RunConfig& config) {
  if (const toml::table* run = sub_table(path, root, "run")) {
    TableReader t(path, *run, "run.");
    config.trials = static_cast<long>(t.integer_at_least("trials", config.trials, 1, 1000000000));
    config.steps = static_cast<int>(t.integer_at_least("steps", config.steps, 1, 10000000));
    config.sample_time_s = t.positive("sample_time_s", config.sample_time_s);
    config.seed = static_cast<std::uint64_t>(t.integer_at_least(
        "seed", static_cast<long long>(config.seed), 0, std::numeric_limits<long long>::max()));
    if (run->get("block_trials")) {
      config.block_trials =
          static_cast<long>(t.integer_at_least("block_trials", 1, 1, 1000000000));
    }
    t.finish();
  }
  if (const toml::table* radar = sub_table(path, root, "radar")) {
    TableReader t(path, *radar, "radar.");
    config.radar.range_bias_m = t.number("range_bias_m", config.radar.range_bias_m);
    config.radar.bearing_bias_rad = t.number("bearing_bias_rad", config.radar.bearing_bias_rad);
    config.radar.sigma_range_m = t.sigma("sigma_range_m", config.radar.sigma_range_m, 1e6, "1e6 m");
    config.radar.sigma_bearing_rad =
        t.sigma("sigma_bearing_rad", config.radar.sigma_bearing_rad, 10.0, "10 rad");
    t.finish();
  }
  if (const toml::table* gps = sub_table(path, root, "gps")) {
    TableReader t(path, *gps, "gps.");
    config.gps.sigma_m = t.sigma("sigma_m", config.gps.sigma_m, 1e6, "1e6 m");
    t.finish();
  }
}

// [[scenario]]s, then the world they make (a target at the radar, ...).
void read_scenarios(const std::string& path, const toml::table& root, RunConfig& config) {
  std::set<std::string> names;
  const auto scenarios = table_array(path, root, "scenario");
  // A missing table has no line of its own: report line 1, the document.
  if (scenarios.empty())
    throw InputError(path, 1, "scenario", "missing: at least one [[scenario]]");
  for (std::size_t i = 0; i < scenarios.size(); ++i) {
    config.scenarios.push_back(read_scenario(path, *scenarios[i], i));
    if (!names.insert(config.scenarios.back().name).second) {
      throw InputError(path, line_of(*scenarios[i]), fmt::format("scenario[{}].name", i),
                       fmt::format("duplicate scenario name '{}'", config.scenarios.back().name));
    }
  }
  place_polar_starts(config);
  if (const auto [field, message] = world_problem(config); !field.empty()) {
    const std::size_t bracket = field.find('[');
    long line = 1;
    if (bracket != std::string::npos) {
      const toml::table& table = *scenarios[std::stoul(field.substr(bracket + 1))];
      const toml::node* key =
          table.get("position_m") ? table.get("position_m") : table.get("range_m");
      line = line_of(key ? *key : static_cast<const toml::node&>(table));
    } else if (const toml::node* node = root.at_path(field).node()) {
      line = line_of(*node);
    }
    throw InputError(path, line, field, message);
  }
}

// [[estimator]]s, named apart.
void read_estimators(const std::string& path, const toml::table& root, RunConfig& config) {
  std::set<std::string> names;
  const auto estimators = table_array(path, root, "estimator");
  if (estimators.empty())
    throw InputError(path, 1, "estimator", "missing: at least one [[estimator]]");
  for (std::size_t i = 0; i < estimators.size(); ++i) {
    config.estimators.push_back(read_estimator(path, *estimators[i], i));
    if (!names.insert(config.estimators.back().name).second) {
      throw InputError(path, line_of(*estimators[i]), fmt::format("estimator[{}].name", i),
                       fmt::format("duplicate estimator name '{}'", config.estimators.back().name));
    }
  }
}

RunConfig read_paper_table(const std::string& path, const toml::table& root) {
  RunConfig config;
  config.path = path;
  TableReader top(path, root, "");
  for (const char* key : {"run", "radar", "gps", "scenario", "estimator", "sweep"}) top.find(key);
  top.finish();
  read_run_radar_gps(path, root, config);
  read_scenarios(path, root, config);
  read_estimators(path, root, config);
  return config;
}

}  // namespace

std::string set_paper_key(toml::table& document, const std::string& parameter, double value,
                          bool integer) {
  const std::string table = parameter.substr(0, parameter.find('.'));
  if (parameter.rfind("scenario.", 0) != 0) {
    if ((table == "run" || table == "radar" || table == "gps") && !document.get(table)) {
      document.insert(table, toml::table{});
    }
    return set_numeric_key(document, parameter, value, integer);
  }
  // scenario.KEY (every scenario that has it) or scenario.NAME.KEY (one).
  std::string key = parameter.substr(9);
  std::string only;
  if (const auto dot = key.rfind('.'); dot != std::string::npos) {  // names may hold dots
    only = key.substr(0, dot);
    key = key.substr(dot + 1);
  }
  toml::array* scenarios = document.get("scenario") ? document.get("scenario")->as_array() : nullptr;
  bool matched = false;
  for (std::size_t i = 0; scenarios && i < scenarios->size(); ++i) {
    const toml::table* s = (*scenarios)[i].as_table();
    if (!s || !s->get(key) || (!only.empty() && s->get("name") &&
                               s->get("name")->value<std::string>() != only)) {
      continue;
    }
    std::string error =
        set_numeric_key(document, fmt::format("scenario[{}].{}", i, key), value, integer);
    if (!error.empty()) return error;
    matched = true;
  }
  if (!matched) {
    return fmt::format("no scenario{} has the numeric key '{}' (scenario.KEY or "
                       "scenario.NAME.KEY: a key the scenario sets)",
                       only.empty() ? std::string() : fmt::format(" named '{}'", only), key);
  }
  return {};
}

RunConfig load_paper_config(const std::string& path) {
  return read_paper_table(path, parse_toml_file(path));
}

GeneralConfig load_run_config(const std::string& path, bool keep_schedules) {
  return load_run_config(path, parse_toml_file(path), keep_schedules);
}

GeneralConfig load_run_config(const std::string& path, const toml::table& root,
                              bool keep_schedules) {
  if (is_general_form(root)) return load_general_config(path, root, keep_schedules);
  GeneralConfig config = general_form(read_paper_table(path, root));
  read_sweep(path, root, set_paper_key,
             [&](const toml::table& document) {
               return general_form(read_paper_table(path, document));
             },
             config);
  return config;
}

GeneralConfig general_form(const RunConfig& config) {
  GeneralConfig g;
  g.path = config.path;
  g.trials = config.trials;
  g.seed = config.seed;
  g.block_trials = config.block_trials;
  g.duration_s = static_cast<double>(config.steps - 1) * config.sample_time_s;
  g.report_period_s = config.sample_time_s;
  g.evaluate_at_start = true;
  g.step_moments = true;
  model::RadarSetup radar;
  radar.name = "radar";
  radar.scan_period_s = config.sample_time_s;
  radar.sigma_range_m = config.radar.sigma_range_m;
  radar.sigma_bearing_rad = config.radar.sigma_bearing_rad;
  radar.biases << config.radar.range_bias_m, config.radar.bearing_bias_rad, 0.0, 0.0;
  g.radars.push_back(radar);
  g.references.push_back({"gps", config.sample_time_s, 0.0, config.gps.sigma_m, {}});
  g.reference_targets.emplace_back();  // every target
  g.estimate_lines.push_back(0);
  g.reference_lines.push_back(0);
  for (const ScenarioConfig& s : config.scenarios) {
    g.scenarios.push_back(
        {s.name, {{s.name, s.motion.kind, s.motion.parameters()}}, 0, {}, {}, {}, nullptr});
  }
  for (const EstimatorSpec& spec : config.estimators) g.estimators.push_back({spec, true, 0});
  return g;
}

}  // namespace biasreg::app
