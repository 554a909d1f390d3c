// The Python module's shared pieces (python/): configs as parsed documents,
// arrays as checked columns, options as the command's text, the command's
// bad-input errors as ValueError, and reports as the report CSV's columns.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include <toml++/toml.h>

#include "app/config/estimator_spec.hpp"
#include "app/config/general_config.hpp"
#include "app/io/input_error.hpp"
#include "model/registration_setup.hpp"

namespace biasreg::python {

namespace py = pybind11;

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

inline py::list as_list(const py::handle& h) {
  return py::list(py::reinterpret_borrow<py::object>(h));
}

/// A config given as a path, TOML text or a dict, parsed: `source` names it in
/// messages (the path, or `name` for a text or a dict, whose messages then
/// give the text's line or the dict's key path).
struct Document {
  std::string source;
  toml::table root;
};
Document config_document(const py::object& config, const char* name);
/// A run config of either form, loaded (bad input as ValueError).
app::GeneralConfig load(const py::object& config);
app::GeneralConfig load(const Document& document);
/// The config's text for provenance: a file's bytes, or a text or a dict as
/// the TOML it was read as.
std::string config_text(const Document& document);
/// A scenario chosen by index or by name (a bad one: ValueError listing the names).
std::size_t scenario_index(const py::object& scenario, const app::GeneralConfig& config);

/// `values` as an array, or a ValueError naming it (`name`: e.g. "estimate(): argument
/// 'range_m'").
Array as_array(const py::object& values, const std::string& name);
/// `values` as an array of shape (n,) or (n, width), or a ValueError naming it
/// and the shape found.
Array column(const py::object& values, const std::string& name, py::ssize_t n,
             py::ssize_t width = 1);
/// A double as text that reads back to the same bits.
std::string number(double v);
/// Keyword options as the command's option text.
std::vector<app::OptionText> option_text(const py::kwargs& options);
/// A JSON document as Python objects.
py::object json(const std::string& text);

/// The command's bad-input message in the terms of `function`'s arguments:
/// a flag (`--set solver`, `--trials`) as "function(): argument 'solver'",
/// a row of the arrays as "function(): reports['range_m'][k]" (or the paper
/// form's "range_m[k]", "gps_xy[k, 0]"); a config's message as it is.
std::string python_message(const app::InputError& e, const char* function);

/// Runs `f`, turning the command's bad-input errors into ValueError in the
/// terms of `function`'s arguments.
template <class F>
auto checked(const char* function, F&& f) {
  try {
    return f();
  } catch (const app::InputError& e) {
    throw py::value_error(python_message(e, function));
  }
}

/// What an estimator knows of the sensors, for a user estimator:
/// {'radars': [{'name', 'site_m' (2), 'sigma_range_m', 'sigma_bearing_rad',
/// 'estimated' [bias names], 'known_biases' {name: value}}], 'references':
/// [{'name', 'sigma_m'}], 'parameters' [(radar, bias)], 'earth' (bool)}.
py::dict sensors_dict(const model::RegistrationSetup& setup);

/// The estimated biases as errors.csv names them, (radar, parameter), in the
/// order of x (model::ParameterLayout).
py::list parameter_names(const model::RegistrationSetup& setup);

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

}  // namespace biasreg::python
