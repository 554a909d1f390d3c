// `import biasreg`: the harness from Python (pybind11).  The same loaders,
// checks and estimators as the command, in memory: arrays go row by row
// through the checks of the command's CSV readers (ObservationRows,
// ReportRows), configs are parsed as documents, so bad input raises
// ValueError with the command's message (arrays named `arrays`, line N
// being row N - 1; a config given as text or a dict named `config` or
// `sensors`).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "app/cli/estimate_command.hpp"
#include "app/config/estimator_spec.hpp"
#include "app/config/general_config.hpp"
#include "app/config/toml_reader.hpp"
#include "app/io/csv_lines.hpp"
#include "app/io/file_lock.hpp"
#include "app/io/input_error.hpp"
#include "app/io/observation_csv.hpp"
#include "app/io/report_csv.hpp"
#include "app/io/run_output.hpp"
#include "app/io/staged_directory.hpp"
#include "app/run/general_monte_carlo.hpp"
#include "estimators/estimator_registry.hpp"
#include "estimators/observation.hpp"
#include "estimators/registration_bound.hpp"
#include "sim/registration_world.hpp"

namespace py = pybind11;
namespace fs = std::filesystem;
using namespace biasreg;

namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

py::list as_list(const py::handle& h) { return py::list(py::reinterpret_borrow<py::object>(h)); }

// ------------------------------------------------------- config as a document

void put(toml::table& table, const std::string& key, const py::handle& value);

// A Python int as TOML's (64-bit) integer, or a ValueError naming where.
std::int64_t checked_integer(const py::handle& value, const std::string& where) {
  try {
    return py::cast<std::int64_t>(value);
  } catch (const py::cast_error&) {
    throw py::value_error(fmt::format("config: {} in '{}' is beyond a 64-bit integer",
                                      py::cast<std::string>(py::repr(value)), where));
  }
}

toml::array to_array(const py::list& list) {
  toml::array array;
  for (const py::handle& item : list) {
    if (py::isinstance<py::dict>(item)) {
      toml::table t;
      for (const auto& [k, v] : py::reinterpret_borrow<py::dict>(item)) {
        put(t, py::str(k), v);
      }
      array.push_back(std::move(t));
    } else if (py::isinstance<py::bool_>(item)) {
      array.push_back(py::cast<bool>(item));
    } else if (py::isinstance<py::int_>(item)) {
      array.push_back(checked_integer(item, "an array"));
    } else if (py::isinstance<py::float_>(item)) {
      array.push_back(py::cast<double>(item));
    } else if (py::isinstance<py::str>(item)) {
      array.push_back(py::cast<std::string>(item));
    } else if (py::isinstance<py::list>(item) || py::isinstance<py::tuple>(item)) {
      array.push_back(to_array(as_list(item)));
    } else {
      throw py::type_error("config: unsupported value " + py::cast<std::string>(py::repr(item)));
    }
  }
  return array;
}

void put(toml::table& table, const std::string& key, const py::handle& value) {
  if (py::isinstance<py::dict>(value)) {
    toml::table t;
    for (const auto& [k, v] : py::reinterpret_borrow<py::dict>(value)) {
      put(t, py::str(k), v);
    }
    table.insert_or_assign(key, std::move(t));
  } else if (py::isinstance<py::bool_>(value)) {
    table.insert_or_assign(key, py::cast<bool>(value));
  } else if (py::isinstance<py::int_>(value)) {
    table.insert_or_assign(key, checked_integer(value, key));
  } else if (py::isinstance<py::float_>(value)) {
    table.insert_or_assign(key, py::cast<double>(value));
  } else if (py::isinstance<py::str>(value)) {
    table.insert_or_assign(key, py::cast<std::string>(value));
  } else if (py::isinstance<py::list>(value) || py::isinstance<py::tuple>(value)) {
    table.insert_or_assign(key, to_array(as_list(value)));
  } else {
    throw py::type_error("config: unsupported value for '" + key +
                         "': " + py::cast<std::string>(py::repr(value)));
  }
}

// A config given as a path, TOML text or a dict, parsed: `source` names it in
// messages (the path, or `name` for a text or a dict, whose messages then
// give the text's line or the dict's key path).
struct Document {
  std::string source;
  toml::table root;
};
Document config_document(const py::object& config, const char* name) {
  if (py::isinstance<py::dict>(config)) {
    Document d{name, {}};
    for (const auto& [k, v] : py::reinterpret_borrow<py::dict>(config)) {
      put(d.root, py::str(k), v);
    }
    return d;
  }
  if (py::isinstance<py::str>(config) || py::hasattr(config, "__fspath__")) {
    const bool path_object = !py::isinstance<py::str>(config);  // a pathlib.Path: a path
    std::string text = py::cast<std::string>(
        path_object ? py::module_::import("os").attr("fspath")(config) : py::str(config));
    try {
      // A path names a file (even `a=b.toml`); text has a line break or a key.
      std::error_code error;
      const bool file = path_object || (text.find('\n') == std::string::npos &&
                                        (fs::exists(text, error) || text.find('=') == std::string::npos));
      if (file) return {text, app::parse_toml_file(text)};
      return {name, app::parse_toml_text(text, name)};
    } catch (const app::InputError& e) {
      throw py::value_error(e.what());
    }
  }
  throw py::type_error("config: expected a path, TOML text or a dict");
}

// ------------------------------------------------------------------ arrays

Array column(const py::object& values, const char* name, py::ssize_t n, py::ssize_t width = 1) {
  Array a = py::cast<Array>(values);
  const bool shape_ok = width == 1 ? a.ndim() == 1 && a.shape(0) == n
                                   : a.ndim() == 2 && a.shape(0) == n && a.shape(1) == width;
  if (!shape_ok) {
    throw py::value_error(fmt::format("{}: expected shape ({}{}), found {} dimension(s)", name, n,
                                      width == 1 ? "" : fmt::format(", {}", width), a.ndim()));
  }
  return a;
}

std::string number(double v) { return fmt::format("{:.17g}", v); }

// The paper form's arrays as the rows of the command's observations CSV,
// checked as its reader checks them (row k is line k + 2).
std::vector<est::Observation> observation_rows(const py::object& time_s, const py::object& range_m,
                                               const py::object& bearing_rad,
                                               const py::object& gps_xy) {
  const Array t = py::cast<Array>(time_s);
  if (t.ndim() != 1) throw py::value_error("time_s: expected a one-dimensional array");
  const py::ssize_t n = t.shape(0);
  const Array r = column(range_m, "range_m", n), b = column(bearing_rad, "bearing_rad", n);
  const Array g = column(gps_xy, "gps_xy", n, 2);
  app::ObservationRows rows("arrays");
  for (py::ssize_t k = 0; k < n; ++k) {
    rows.add(k + 2, {t.at(k), r.at(k), b.at(k), g.at(k, 0), g.at(k, 1)});
  }
  return std::move(rows).finish(n + 1);
}

std::vector<app::OptionText> option_text(const py::kwargs& options) {
  std::vector<app::OptionText> out;
  for (const auto& [key, value] : options) {
    std::string text;
    if (py::isinstance<py::list>(value) || py::isinstance<py::tuple>(value) ||
        py::isinstance<py::array>(value)) {
      for (const py::handle& v : as_list(value)) {
        if (!text.empty()) text += ",";
        text += number(py::cast<double>(v));
      }
    } else if (py::isinstance<py::float_>(value)) {
      text = number(py::cast<double>(value));
    } else {
      text = py::cast<std::string>(py::str(value));
    }
    out.push_back({py::cast<std::string>(key), text});
  }
  return out;
}

py::object json(const std::string& text) { return py::module_::import("json").attr("loads")(text); }

// Runs `f`, turning the command's bad-input errors into ValueError.
template <class F>
auto checked(F&& f) {
  try {
    return f();
  } catch (const app::InputError& e) {
    throw py::value_error(e.what());
  }
}

// ---------------------------------------------------------------- estimate

py::object estimate(const py::object& time_s, const py::object& range_m,
                    const py::object& bearing_rad, const py::object& gps_xy,
                    const std::string& estimator, double sigma_range, double sigma_bearing,
                    double sigma_gps, const py::kwargs& options) {
  app::EstimateRequest request;
  request.input_path = "arrays";
  request.noise = {sigma_range, sigma_bearing, sigma_gps};
  for (double s : {sigma_range, sigma_bearing, sigma_gps}) {
    if (!(s >= app::kMinSigma && s <= 1e6)) {
      throw py::value_error(fmt::format("sigmas must be from 1e-9 to 1e6, found {}", s));
    }
  }
  return json(checked([&] {
    request.estimator = app::make_estimator(estimator, estimator, option_text(options));
    if (!request.estimator.entry->solves_paper_model()) {
      throw app::InputError("estimator", 0, "estimator",
                            fmt::format("'{}' solves the {} only: use estimate_reports", estimator,
                                        request.estimator.entry->models_text()));
    }
    return app::estimate_document(request,
                                  observation_rows(time_s, range_m, bearing_rad, gps_xy));
  }));
}

py::object estimate_reports(const py::dict& reports, const py::object& sensors,
                            const std::string& estimator, const py::kwargs& options) {
  const Array t = py::cast<Array>(reports["time_s"]);
  if (t.ndim() != 1) throw py::value_error("reports['time_s']: expected a one-dimensional array");
  const py::ssize_t n = t.shape(0);
  const py::list sensor = as_list(reports["sensor"]), target = as_list(reports["target"]);
  if (static_cast<py::ssize_t>(sensor.size()) != n || static_cast<py::ssize_t>(target.size()) != n) {
    throw py::value_error("reports: 'sensor' and 'target' must have one name per report");
  }
  // The value columns of the report CSV (report_csv.hpp), the earth's when
  // the reports have them, else the plane's; a column left out is empty.
  const bool earth = reports.contains("azimuth_deg") || reports.contains("lat_deg");
  const std::vector<const char*> keys =
      earth ? std::vector<const char*>{"range_m", "azimuth_deg", "altitude_m", "lat_deg",
                                       "lon_deg", "height_m"}
            : std::vector<const char*>{"range_m", "bearing_rad", "x_m", "y_m"};
  std::vector<std::optional<Array>> values;
  for (const char* key : keys) {
    values.push_back(reports.contains(key) ? std::optional(column(reports[key], key, n))
                                           : std::nullopt);
  }
  std::vector<std::string> sensor_names, target_names;
  for (py::ssize_t k = 0; k < n; ++k) {
    sensor_names.push_back(py::str(sensor[static_cast<std::size_t>(k)]));
    target_names.push_back(py::str(target[static_cast<std::size_t>(k)]));
  }
  app::GeneralEstimateRequest request;
  request.input_path = "arrays";
  // Row k as line k + 2 of the report CSV, NaN (or inf) an empty value.
  request.reports = [&](const model::RegistrationSetup& setup) {
    app::ReportRows rows("arrays", setup);
    app::ReportRow row;
    for (py::ssize_t k = 0; k < n; ++k) {
      row.time_s = t.at(k);
      row.sensor = sensor_names[static_cast<std::size_t>(k)];
      row.target = target_names[static_cast<std::size_t>(k)];
      row.values.fill(std::numeric_limits<double>::quiet_NaN());
      for (std::size_t c = 0; c < keys.size(); ++c) {
        if (values[c] && std::isfinite(values[c]->at(k))) row.values[c] = values[c]->at(k);
      }
      rows.add(k + 2, row);
    }
    return std::move(rows).finish(n + 1);
  };
  Document document = config_document(sensors, "sensors");
  request.config_path = document.source;
  request.sensors = std::make_shared<const toml::table>(std::move(document.root));
  return json(checked([&] {
    request.estimator = app::make_estimator(estimator, estimator, option_text(options));
    return app::general_estimate_document(request);
  }));
}

// -------------------------------------------------------- simulate, bound

void check_scenario(long scenario, std::size_t scenarios) {
  if (scenario < 0 || static_cast<std::size_t>(scenario) >= scenarios) {
    throw py::value_error(fmt::format("scenario {}: the config has {} scenario(s), 0 to {}",
                                      scenario, scenarios, scenarios - 1));
  }
}

app::GeneralConfig load(const py::object& config) {
  const Document d = config_document(config, "config");
  try {
    return app::load_run_config(d.source, d.root);
  } catch (const app::InputError& e) {
    throw py::value_error(e.what());
  }
}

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

// ------------------------------------------- the general form (DESIGN 8)

// The estimated biases as errors.csv names them, (radar, parameter), in the
// order of x (model::ParameterLayout).
py::list parameter_names(const model::RegistrationSetup& setup) {
  const model::ParameterLayout layout(setup);
  py::list names;
  for (const model::BiasParameter& b : layout.biases()) {
    names.append(py::make_tuple(setup.radars[static_cast<std::size_t>(b.radar)].name,
                                std::string(setup.bias_name(b.kind))));
  }
  return names;
}

// Reports as arrays: the columns of the report CSV (app/io/report_csv.hpp), NaN
// where a row has no value, and beside the names the indices of model::Report.
// Made and used with the GIL held.
class ReportColumns {
 public:
  explicit ReportColumns(const model::RegistrationSetup& setup)
      : radars_(static_cast<std::int64_t>(setup.radars.size())),
        earth_(setup.world.earth),
        frame_(setup.world.frame()) {
    py::list sensors, targets;
    for (const model::RadarSetup& r : setup.radars) sensors.append(r.name);
    for (const model::ReferenceSetup& r : setup.references) sensors.append(r.name);
    for (const model::TargetSetup& t : setup.targets) targets.append(t.name);
    py::module_ numpy = py::module_::import("numpy");
    sensor_names_ = numpy.attr("array")(sensors);
    target_names_ = numpy.attr("array")(targets);
    kind_names_ = numpy.attr("array")(py::make_tuple("radar", "reference"));
  }

  py::dict operator()(std::span<const model::Report> reports) const {
    if (earth_) return earth_columns(reports);
    const auto n = static_cast<py::ssize_t>(reports.size());
    constexpr double none = std::numeric_limits<double>::quiet_NaN();
    Array time(n), range(n), bearing(n), x(n), y(n);
    py::array_t<std::int64_t> sensor(n), target(n), kind(n);
    auto t = time.mutable_unchecked<1>(), r = range.mutable_unchecked<1>(),
         b = bearing.mutable_unchecked<1>(), xs = x.mutable_unchecked<1>(),
         ys = y.mutable_unchecked<1>();
    auto s = sensor.mutable_unchecked<1>(), j = target.mutable_unchecked<1>(),
         k_of = kind.mutable_unchecked<1>();
    for (py::ssize_t k = 0; k < n; ++k) {
      const model::Report& report = reports[static_cast<std::size_t>(k)];
      // The report CSV's columns: a radar's two values, or a reference's.
      const bool radar = report.sensor < radars_;
      t(k) = report.time_s;
      s(k) = report.sensor;
      k_of(k) = radar ? 0 : 1;
      j(k) = report.target;
      r(k) = radar ? report.value[0] : none;
      b(k) = radar ? report.value[1] : none;
      xs(k) = radar ? none : report.value[0];
      ys(k) = radar ? none : report.value[1];
    }
    py::dict out;
    out["time_s"] = time;
    out["sensor"] = sensor_names_.attr("take")(sensor);
    out["target"] = target_names_.attr("take")(target);
    out["range_m"] = range;
    out["bearing_rad"] = bearing;
    out["x_m"] = x;
    out["y_m"] = y;
    out["sensor_kind"] = kind_names_.attr("take")(kind);
    out["sensor_index"] = sensor;  // into the radars, then the references
    out["target_index"] = target;
    return out;
  }

 private:
  // On the earth (DESIGN A3, A4) the columns of its report CSV: a radar's
  // slant range, azimuth in degrees [0, 360) and an SSR's altitude, a fix's
  // latitude, longitude and height.
  py::dict earth_columns(std::span<const model::Report> reports) const {
    const auto n = static_cast<py::ssize_t>(reports.size());
    constexpr double none = std::numeric_limits<double>::quiet_NaN();
    constexpr double degree = 3.14159265358979323846 / 180.0;
    std::array<Array, 7> columns{Array(n), Array(n), Array(n), Array(n),
                                 Array(n), Array(n), Array(n)};
    py::array_t<std::int64_t> sensor(n), target(n), kind(n);
    for (py::ssize_t k = 0; k < n; ++k) {
      const model::Report& report = reports[static_cast<std::size_t>(k)];
      const bool radar = report.sensor < radars_;
      std::array<double, 7> row{report.time_s, none, none, none, none, none, none};
      if (radar) {
        double azimuth = std::fmod(report.value[1] / degree, 360.0);
        if (azimuth < 0.0) azimuth += 360.0;
        row[1] = report.value[0];
        row[2] = azimuth >= 360.0 ? 0.0 : azimuth;
        if (report.value.size() > 2) row[3] = report.value[2];
      } else {
        const model::Geodetic g = frame_.geodetic_at(report.value.head<2>(), report.value[2]);
        row[4] = g.lat_deg;
        row[5] = g.lon_deg;
        row[6] = g.height_m;
      }
      for (std::size_t c = 0; c < row.size(); ++c) columns[c].mutable_at(k) = row[c];
      sensor.mutable_at(k) = report.sensor;
      target.mutable_at(k) = report.target;
      kind.mutable_at(k) = radar ? 0 : 1;
    }
    py::dict out;
    out["time_s"] = columns[0];
    out["sensor"] = sensor_names_.attr("take")(sensor);
    out["target"] = target_names_.attr("take")(target);
    const char* names[] = {"range_m", "azimuth_deg", "altitude_m", "lat_deg", "lon_deg",
                           "height_m"};
    for (std::size_t c = 0; c < 6; ++c) out[names[c]] = columns[c + 1];
    out["sensor_kind"] = kind_names_.attr("take")(kind);
    out["sensor_index"] = sensor;
    out["target_index"] = target;
    return out;
  }

  std::int64_t radars_;
  bool earth_;
  model::EarthFrame frame_;
  py::object sensor_names_, target_names_;  // radars, then references
  py::object kind_names_;
};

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

// Every function dispatches on the form of its config (DESIGN 8).
py::dict simulate(const py::object& config, long scenario, long trial) {
  if (trial < 0) throw py::value_error(fmt::format("trial {}: must be >= 0", trial));
  const app::GeneralConfig c = load(config);
  check_scenario(scenario, c.scenarios.size());
  const auto index = static_cast<std::size_t>(scenario);
  return c.step_moments ? simulate_paper(c, index, trial) : simulate_general(c, index, trial);
}

py::dict bound(const py::object& config) {
  const app::GeneralConfig c = load(config);
  return c.step_moments ? bound_paper(c) : bound_general(c);
}

// -------------------------------------------------------------------- run

// One run()'s stop flag and first error: its own, so that runs in several
// Python threads, or a run inside a user estimator, never see each other's.
struct RunState {
  std::atomic<int> stop{0};  // 1: Ctrl-C, 2: a user estimator failed
  std::mutex mutex;
  std::exception_ptr first;  // the first exception a user estimator raised
  /// Called with the GIL held from inside a user estimator's catch: keeps
  /// the error and stops the run.
  void keep_failure() {
    {
      const std::lock_guard<std::mutex> lock(mutex);
      if (!first) first = std::current_exception();
    }
    stop.store(2);
  }
};

// The runs under way, for Ctrl-C to stop them all: slots a signal handler
// may read (lock-free atomics), taken and given back by ActiveRun.
constexpr std::size_t kRunSlots = 64;
std::array<std::atomic<RunState*>, kRunSlots> g_active_runs{};
extern "C" void on_interrupt(int) {
  for (std::atomic<RunState*>& slot : g_active_runs) {
    if (RunState* run = slot.load()) run->stop.store(1);
  }
}

// A run registered for Ctrl-C; the first installs the handler, the last puts
// the one before it back (whatever order overlapping runs end in).
class ActiveRun {
 public:
  explicit ActiveRun(RunState* run) : run_(run) {
    const std::lock_guard<std::mutex> lock(mutex_);
    for (slot_ = 0; slot_ < kRunSlots; ++slot_) {
      RunState* empty = nullptr;
      if (g_active_runs[slot_].compare_exchange_strong(empty, run)) break;
    }
    if (slot_ == kRunSlots) throw std::runtime_error("more than 64 runs at once");
    if (users_++ == 0) previous_ = std::signal(SIGINT, on_interrupt);
  }
  ~ActiveRun() {
    const std::lock_guard<std::mutex> lock(mutex_);
    g_active_runs[slot_].store(nullptr);
    if (--users_ == 0) std::signal(SIGINT, previous_);
  }
  ActiveRun(const ActiveRun&) = delete;
  ActiveRun& operator=(const ActiveRun&) = delete;

 private:
  RunState* run_;
  std::size_t slot_ = 0;
  static inline std::mutex mutex_;
  static inline int users_ = 0;
  static inline void (*previous_)(int) = SIG_DFL;
};

// A user estimator's callable, copied and freed by the runners while the GIL
// is released: both take it.
class Callable {
 public:
  Callable(py::object fn, std::shared_ptr<RunState> run) : fn_(std::move(fn)), run_(std::move(run)) {}
  Callable(const Callable& other) : run_(other.run_) {
    py::gil_scoped_acquire gil;
    fn_ = other.fn_;
  }
  Callable& operator=(const Callable&) = delete;
  ~Callable() {
    try {
      py::gil_scoped_acquire gil;
      fn_ = py::object();
    } catch (...) {  // no thread state to be had: leak the reference rather than race on it
      fn_.release();
    }
  }
  /// With the GIL held.
  const py::object& get() const { return fn_; }
  /// The run it is called in.
  RunState& run() const { return *run_; }

 private:
  py::object fn_;
  std::shared_ptr<RunState> run_;
};

// A Python callable as a paper-model estimator: at step n it gets the first n
// steps as arrays and returns (bias, covariance).
class PythonRecursive final : public est::RecursiveEstimator {
 public:
  PythonRecursive(const Callable& fn, int steps) : fn_(fn) {
    rows_.reserve(static_cast<std::size_t>(steps));
  }
  void reset() override { rows_.clear(); }
  est::BiasEstimate update(const est::Observation& observation) override {
    rows_.push_back(observation);
    py::gil_scoped_acquire gil;
    try {
      return call();
    } catch (...) {  // never out of the trial loop's threads: stop the run, keep the error
      fn_.run().keep_failure();
      est::BiasEstimate failed;
      failed.bias.setConstant(std::numeric_limits<double>::quiet_NaN());
      failed.status = est::Status::singular;
      return failed;
    }
  }

 private:
  est::BiasEstimate call() {
    const auto n = static_cast<py::ssize_t>(rows_.size());
    Array t(n), r(n), b(n), g({n, py::ssize_t{2}});
    for (py::ssize_t k = 0; k < n; ++k) {
      const est::Observation& o = rows_[static_cast<std::size_t>(k)];
      t.mutable_at(k) = o.time_s;
      r.mutable_at(k) = o.range_m;
      b.mutable_at(k) = o.bearing_rad;
      g.mutable_at(k, 0) = o.gps_m.x();
      g.mutable_at(k, 1) = o.gps_m.y();
    }
    const py::tuple answer = py::cast<py::tuple>(fn_.get()(t, r, b, g));
    if (answer.size() != 2) throw py::value_error("a user estimator returns (bias, covariance)");
    const Array bias = column(answer[0], "bias", 2);
    const Array cov = column(answer[1], "covariance", 2, 2);
    est::BiasEstimate e;
    e.bias << bias.at(0), bias.at(1);
    e.covariance << cov.at(0, 0), cov.at(0, 1), cov.at(1, 0), cov.at(1, 1);
    e.status = e.bias.allFinite() ? est::Status::converged : est::Status::singular;
    e.iterations = 1;
    return e;
  }

  Callable fn_;
  std::vector<est::Observation> rows_;
};

std::string shape_text(const py::array& a) {
  std::string text = "(";
  for (py::ssize_t d = 0; d < a.ndim(); ++d) {
    text += fmt::format("{}{}", d > 0 ? ", " : "", a.shape(d));
  }
  return text + (a.ndim() == 1 ? ",)" : ")");
}

// A Python callable as a general-model estimator (DESIGN 8): at each
// evaluation it gets the reports stamped up to then, as simulate() gives
// them, and returns (biases, covariance) in the order of parameter_names().
class PythonRunner final : public est::RegistrationRunner {
 public:
  PythonRunner(const Callable& fn, std::string name, const model::RegistrationSetup& setup)
      : fn_(fn), name_(std::move(name)), biases_(model::ParameterLayout(setup).bias_count()) {
    py::gil_scoped_acquire gil;
    columns_ = std::make_unique<ReportColumns>(setup);
    estimate_.x.resize(biases_);
    estimate_.bias_covariance.resize(biases_, biases_);
  }
  PythonRunner(const PythonRunner&) = delete;
  PythonRunner& operator=(const PythonRunner&) = delete;
  ~PythonRunner() override {
    try {
      py::gil_scoped_acquire gil;
      columns_.reset();
    } catch (...) {  // as in ~Callable
      static_cast<void>(columns_.release());
    }
  }
  void reset() override {}
  const est::RegistrationEstimate& update(std::span<const model::Report> reports) override {
    py::gil_scoped_acquire gil;
    try {
      call(reports);
    } catch (...) {  // as in PythonRecursive
      fn_.run().keep_failure();
      estimate_.x.setConstant(std::numeric_limits<double>::quiet_NaN());
      estimate_.summary.status = est::Status::singular;
    }
    return estimate_;
  }

 private:
  void call(std::span<const model::Report> reports) {
    const py::object answer = fn_.get()((*columns_)(reports));
    if (!py::isinstance<py::tuple>(answer) || py::len(answer) != 2) {
      throw py::value_error(fmt::format("estimator '{}': returns (biases, covariance), found {}",
                                        name_, py::cast<std::string>(py::repr(answer))));
    }
    const auto x = py::cast<Array>(answer.attr("__getitem__")(0));
    const auto cov = py::cast<Array>(answer.attr("__getitem__")(1));
    const py::ssize_t p = biases_;
    if (x.ndim() != 1 || x.shape(0) != p) {
      throw py::value_error(
          fmt::format("estimator '{}': biases of shape {}, expected ({},): one per estimated bias",
                      name_, shape_text(x), p));
    }
    if (cov.ndim() != 2 || cov.shape(0) != p || cov.shape(1) != p) {
      throw py::value_error(fmt::format("estimator '{}': covariance of shape {}, expected ({}, {})",
                                        name_, shape_text(cov), p, p));
    }
    for (py::ssize_t i = 0; i < p; ++i) {
      estimate_.x[i] = x.at(i);
      for (py::ssize_t k = 0; k < p; ++k) estimate_.bias_covariance(i, k) = cov.at(i, k);
    }
    estimate_.summary.status =
        estimate_.x.allFinite() ? est::Status::converged : est::Status::singular;
    estimate_.summary.iterations = 1;
  }

  Callable fn_;
  std::string name_;
  Eigen::Index biases_;
  std::unique_ptr<ReportColumns> columns_;  // freed with the GIL held
  est::RegistrationEstimate estimate_;
};

class PythonEstimator final
    : public est::EstimatorForms<est::PaperModelForms, est::GeneralModelForms> {
 public:
  PythonEstimator(py::object fn, std::string name, std::shared_ptr<RunState> run)
      : fn_(std::move(fn), std::move(run)), name_(std::move(name)) {}
  est::BiasEstimate estimate(std::span<const est::Observation> rows,
                             const est::SensorNoise& noise) const override {
    PythonRecursive r(fn_, static_cast<int>(rows.size()));
    est::BiasEstimate e;
    for (const est::Observation& o : rows) e = r.update(o);
    (void)noise;
    return e;
  }
  std::unique_ptr<est::RecursiveEstimator> recursive(const est::SensorNoise&,
                                                     int steps) const override {
    return std::make_unique<PythonRecursive>(fn_, steps);
  }
  est::RegistrationEstimate estimate_general(
      const model::RegistrationSetup& setup,
      std::span<const model::Report> reports) const override {
    PythonRunner r(fn_, name_, setup);
    r.reset();
    return r.update(reports);
  }
  std::unique_ptr<est::RegistrationRunner> runner(const model::RegistrationSetup& setup,
                                                  std::size_t) const override {
    return std::make_unique<PythonRunner>(fn_, name_, setup);
  }

 private:
  Callable fn_;
  std::string name_;
};

std::unique_ptr<est::ConfiguredEstimator> no_configure(est::OptionReader&) { return nullptr; }
const est::EstimatorEntry kPythonEntry{"python", "an estimator written in Python", {},
                                       no_configure, PythonEstimator::kModels};

// The user estimators beside the config's, named apart from them; on the
// paired reports in the paper form.
void add_user_estimators(const py::dict& estimators, app::GeneralConfig& config,
                         const std::shared_ptr<RunState>& run) {
  std::vector<app::GeneralEstimatorSpec>& specs = config.estimators;
  for (const auto& [key, fn] : estimators) {
    if (!PyCallable_Check(fn.ptr())) throw py::type_error("estimators: values must be callables");
    const std::string name = py::str(key);
    if (!app::valid_name(name)) {  // before the run, not when its outputs are written
      throw py::value_error(fmt::format("estimators: '{}': {}", app::CsvLines::printable(name),
                                        app::kNameRule));
    }
    for (const app::GeneralEstimatorSpec& spec : specs) {
      if (spec.name() == name) {
        throw py::value_error(
            fmt::format("estimators: '{}' is already an estimator of the config", name));
      }
    }
    app::GeneralEstimatorSpec spec;
    spec.estimator = {
        name, &kPythonEntry,
        std::make_shared<PythonEstimator>(py::reinterpret_borrow<py::object>(fn), name, run)};
    spec.paired = config.step_moments;
    specs.push_back(std::move(spec));
  }
}

// Runs `monte_carlo(options)` with the GIL released, Ctrl-C caught and the
// stop flag given to the trials; then raises a user estimator's error, with
// its traceback, or KeyboardInterrupt.
template <class Results, class F>
Results run_stoppable(std::optional<int> threads, RunState& run, F&& monte_carlo) {
  app::RunOptions options;
  if (threads && (*threads < 1 || *threads > 1024)) throw py::value_error("threads: 1 to 1024");
  options.threads = threads.value_or(0);
  options.stop = &run.stop;
  struct Stopped {};
  options.on_progress = [&run](long, long) {  // between blocks: end the run, not just the trials
    if (run.stop.load() != 0) throw Stopped{};
  };
  Results results;
  std::exception_ptr failure;
  {
    const ActiveRun active(&run);
    py::gil_scoped_release released;
    try {
      results = monte_carlo(options);
    } catch (const Stopped&) {  // run.stop says why
    } catch (...) {
      failure = std::current_exception();
    }
  }
  if (run.first) failure = run.first;
  if (failure) std::rethrow_exception(failure);
  if (run.stop.load() != 0) {  // Ctrl-C (a failure was raised above)
    PyErr_SetNone(PyExc_KeyboardInterrupt);
    throw py::error_already_set();
  }
  return results;
}

constexpr double kNone = std::numeric_limits<double>::quiet_NaN();

// summary.json's document with, per estimator, the RMSE per step (N x 2) and
// the NEES per step (N; NaN where no trial had a usable covariance): the
// numbers of rmse.csv and nees.csv, taken from the results themselves.
py::dict paper_results(const app::GeneralConfig& config,
                       const std::vector<app::GeneralScenarioResult>& results) {
  py::dict summary = py::cast<py::dict>(json(app::run_summary(config, results, 0.0).dump()));
  const py::list scenarios = as_list(summary["scenarios"]);
  for (std::size_t i = 0; i < results.size(); ++i) {
    py::dict estimators = py::reinterpret_borrow<py::dict>(scenarios[i])["estimators"];
    for (const app::GeneralEstimatorResult& e : results[i].estimators) {
      const auto steps = static_cast<py::ssize_t>(e.evaluations.size());
      Array rmse({steps, py::ssize_t{2}}), nees(steps);
      auto r = rmse.mutable_unchecked<2>();
      auto n = nees.mutable_unchecked<1>();
      for (py::ssize_t k = 0; k < steps; ++k) {
        const app::PaperStep st = app::paper_step(e.evaluations[static_cast<std::size_t>(k)]);
        r(k, 0) = st.rmse[0];
        r(k, 1) = st.rmse[1];
        n(k) = st.nees;  // NaN: none
      }
      py::dict d = estimators[py::str(e.name)];
      d["rmse"] = rmse;
      d["nees"] = nees;
    }
  }
  return summary;
}

// The general summary.json with, per scenario, the evaluation times and, per
// estimator, errors.csv's rmse (E x P; NaN before the data tell a bias) and
// nees.csv's nees (E; NaN where no trial had a usable covariance).
py::dict general_results(const app::GeneralConfig& config,
                         const std::vector<app::GeneralScenarioResult>& results) {
  py::dict summary =
      py::cast<py::dict>(json(app::general_run_summary(config, results, 0.0).dump()));
  const py::list scenarios = as_list(summary["scenarios"]);
  for (std::size_t s = 0; s < results.size(); ++s) {
    const app::GeneralScenarioResult& result = results[s];
    py::dict scenario = py::reinterpret_borrow<py::dict>(scenarios[s]);
    const auto evaluations = static_cast<py::ssize_t>(result.times_s.size());
    scenario["time_s"] = Array(evaluations, result.times_s.data());
    py::dict estimators = scenario["estimators"];
    for (const app::GeneralEstimatorResult& e : result.estimators) {
      const auto biases = static_cast<py::ssize_t>(e.evaluations.front().error.size());
      Array rmse({evaluations, biases}), nees(evaluations);
      auto r = rmse.mutable_unchecked<2>();
      auto n = nees.mutable_unchecked<1>();
      for (py::ssize_t k = 0; k < evaluations; ++k) {
        const app::GeneralEvaluationStats& st = e.evaluations[static_cast<std::size_t>(k)];
        for (py::ssize_t b = 0; b < biases; ++b) {
          const bool valued =
              std::isfinite(std::sqrt(result.bound_variance[static_cast<std::size_t>(k)][b]));
          r(k, b) = valued ? std::sqrt(st.error[static_cast<std::size_t>(b)].mean_square()[0])
                           : kNone;
        }
        n(k) = st.nees.count() > 0 ? st.nees.mean()[0] : kNone;
      }
      py::dict d = estimators[py::str(e.name)];
      d["rmse"] = rmse;
      d["nees"] = nees;
    }
  }
  return summary;
}

// DESIGN 8.  The base run of the config: a [sweep] runs in the command only.
py::dict run_config(app::GeneralConfig c, std::optional<long> trials, std::optional<int> threads,
                    std::optional<std::uint64_t> seed, const py::dict& estimators,
                    const std::optional<std::string>& out) {
  if (trials) c.trials = *trials;
  if (seed) c.seed = *seed;
  // Refused as the command refuses them, before any work: what memory cannot
  // hold, and an `out` the command would not replace.
  fs::path target;
  try {
    app::check_memory({c});
    if (out) {
      target = app::checked_out_dir(*out, false);
      if (!c.path.empty()) app::check_outside(target, *out, c.path, "the config");
    }
  } catch (const app::InputError& e) {
    throw py::value_error(e.what());
  }
  const auto run = std::make_shared<RunState>();
  add_user_estimators(estimators, c, run);
  const auto results = run_stoppable<std::vector<app::GeneralScenarioResult>>(
      threads, *run,
      [&](const app::RunOptions& options) { return app::run_general_monte_carlo(c, options); });
  if (out) {  // staged and exchanged in one step, as the command writes DIR
    std::unique_ptr<app::FileLock> lock;  // one writer of DIR at a time, as the command
    try {
      lock = std::make_unique<app::FileLock>(
          target.parent_path() / fmt::format(".{}.lock", target.filename().string()), "out",
          fmt::format("another biasreg run is writing '{}'", target.string()));
    } catch (const app::InputError& e) {
      throw py::value_error(e.what());
    }
    app::StagedDirectory staged(target);
    if (c.step_moments) {
      app::write_run(staged.path(), c, results, 0.0);
    } else {
      app::write_general_run(staged.path(), c, results, 0.0);
    }
    staged.commit();
  }
  return c.step_moments ? paper_results(c, results) : general_results(c, results);
}

py::dict run(const py::object& config, std::optional<long> trials, std::optional<int> threads,
             std::optional<std::uint64_t> seed, const py::dict& estimators,
             const std::optional<std::string>& out) {
  if (trials && (*trials < 1 || *trials > 1000000000)) throw py::value_error("trials: 1 to 1e9");
  return run_config(load(config), trials, threads, seed, estimators, out);
}

}  // namespace

PYBIND11_MODULE(biasreg, m) {
  m.doc() =
      "biasreg: radar bias estimation (range and bearing offsets, the general registration "
      "model), its Monte Carlo and its bounds.  The same estimators, checks and messages as "
      "the `biasreg` command; bad input raises ValueError with the command's message.  "
      "simulate, bound and run take a config of either form (the paper's one radar, or the "
      "general form's [[radar]], [[reference]] and run.duration_s) and answer in its terms.";
  m.def("estimate", &estimate, py::arg("time_s"), py::arg("range_m"), py::arg("bearing_rad"),
        py::arg("gps_xy"), py::arg("estimator") = "wnls", py::arg("sigma_range") = 1.0,
        py::arg("sigma_bearing") = 0.01, py::arg("sigma_gps") = 10.0,
        "Biases of the paper model from N steps: time_s, range_m, bearing_rad (length N) and\n"
        "gps_xy (N x 2).  `estimator` is any paper-model estimator of `estimators()`, with its\n"
        "options as keywords (e.g. solver='levenberg-marquardt').  Returns the dict of\n"
        "`biasreg estimate`'s JSON: range_bias_m, bearing_bias_rad, covariance, converged,\n"
        "status, iterations, final_cost, steps.");
  m.def("estimate_reports", &estimate_reports, py::arg("reports"), py::arg("sensors"),
        py::arg("estimator") = "trajectory-ml",
        "Biases of the general model from recorded reports: `reports` is a dict of arrays\n"
        "time_s, sensor and target (names), range_m and bearing_rad (radar rows; NaN elsewhere),\n"
        "x_m and y_m (reference rows); on the earth range_m, azimuth_deg and altitude_m (radar\n"
        "rows), lat_deg, lon_deg and height_m (fixes).  `sensors` is SENSORS.toml as a path,\n"
        "TOML text or a dict.\n"
        "Returns the dict of `biasreg estimate --config`'s JSON.");
  m.def("simulate", &simulate, py::arg("config"), py::arg("scenario") = 0, py::arg("trial") = 0,
        "One trial of a config (path, TOML text or dict), exactly the one `run` draws.\n"
        "Paper form: {'time_s', 'range_m', 'bearing_rad', 'gps_xy', 'truth_xy'} (N, N, N,\n"
        "N x 2, N x 2).\n"
        "General form: the N reports in stamp order as the columns of the report CSV,\n"
        "'time_s', 'sensor', 'target' (names), 'range_m', 'bearing_rad' (radar rows, NaN\n"
        "elsewhere), 'x_m', 'y_m' (reference rows), with 'sensor_kind' ('radar' or\n"
        "'reference'), 'sensor_index' (into the radars, then the references) and\n"
        "'target_index'; the truth: 'truth_xy' (N x 2, the\n"
        "report's target at its stamp), 'parameters' [(radar, bias)] and 'bias' (P, their\n"
        "true values); 'evaluation_time_s' and 'evaluation_reports' (E: how many reports an\n"
        "estimator gets at each evaluation).  The report columns suit estimate_reports.");
  m.def("bound", &bound, py::arg("config"),
        "The bounds of a config per scenario.\n"
        "Paper form, per step: 'crlb_sqrt' (C1) and 'g4_sqrt' (G4, the motion model known),\n"
        "each N x 2 (range m, bearing rad).\n"
        "General form, per evaluation time 'time_s' (E): 'g4_sqrt' (E x P, G4 per estimated\n"
        "bias in the order of 'parameters' [(radar, bias)]; inf while not yet determined).");
  m.def("run", &run, py::arg("config"), py::arg("trials") = py::none(),
        py::arg("threads") = py::none(), py::arg("seed") = py::none(),
        py::arg("estimators") = py::dict(), py::arg("out") = py::none(),
        "The Monte Carlo of a config (path, TOML text or dict), the base run without a\n"
        "[sweep].  `estimators` adds estimators written in Python, {'name': fn}, scored on\n"
        "the same trials as the config's:\n"
        "Paper form: fn(time_s, range_m, bearing_rad, gps_xy) called with the first n steps\n"
        "at each step n, returning (bias, covariance) (2, 2 x 2).\n"
        "General form: fn(reports) called at each evaluation time with the reports stamped\n"
        "up to it (a dict of arrays, the report columns of simulate), returning (biases,\n"
        "covariance) (P, P x P) in the order of bound()'s 'parameters'.\n"
        "Returns a dict shaped like summary.json with arrays added to each estimator: paper\n"
        "form 'rmse' (N x 2) and 'nees' (N) per step; general form 'rmse' (E x P) and 'nees'\n"
        "(E, NaN where no trial had a usable covariance) per evaluation, at the scenario's\n"
        "'time_s' (E), taken from the results in memory.  `out` also writes the output folder\n"
        "as `biasreg run --out` does (nothing is written without it).  Releases the GIL;\n"
        "Ctrl-C stops\n"
        "it with KeyboardInterrupt; a user estimator's exception stops it and is raised.");
  m.def(
      "estimators",
      [] {
        py::dict out;
        for (const est::EstimatorEntry* e : est::estimator_registry()) {
          py::dict options;
          for (const est::OptionHelp& o : e->options) {
            options[py::str(std::string(o.key))] =
                py::make_tuple(std::string(o.default_value), std::string(o.meaning));
          }
          out[py::str(std::string(e->name))] = py::dict(
              py::arg("summary") = std::string(e->summary),
              py::arg("models") = std::string(e->models_text()), py::arg("options") = options);
        }
        return out;
      },
      "Every registered estimator: its summary, models and options (default, meaning).");
}
