#include "python/support.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <filesystem>

#include "app/config/run_config.hpp"
#include "app/io/provenance.hpp"
#include "app/config/toml_path.hpp"
#include "app/config/toml_reader.hpp"
#include "app/io/csv_lines.hpp"

namespace biasreg::python {
namespace {

namespace fs = std::filesystem;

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

}  // namespace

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

std::size_t scenario_index(const py::object& scenario, const app::GeneralConfig& config) {
  const std::size_t count = config.scenarios.size();
  if (py::isinstance<py::str>(scenario)) {
    const auto name = py::cast<std::string>(scenario);
    std::vector<std::string> names;
    for (std::size_t i = 0; i < count; ++i) {
      if (config.scenarios[i].name == name) return i;
      names.push_back(fmt::format("'{}'", config.scenarios[i].name));
    }
    throw py::value_error(
        fmt::format("scenario '{}': not a scenario of the config (its scenarios: {})",
                    app::CsvLines::printable(name), fmt::join(names, ", ")));
  }
  if (!py::isinstance<py::int_>(scenario) || py::isinstance<py::bool_>(scenario)) {
    throw py::type_error("scenario: expected a scenario's name (str) or its index (int)");
  }
  const auto index = py::cast<long>(scenario);
  if (index < 0 || static_cast<std::size_t>(index) >= count) {
    throw py::value_error(fmt::format("scenario {}: the config has {} scenario(s), 0 to {}", index,
                                      count, count - 1));
  }
  return static_cast<std::size_t>(index);
}

app::GeneralConfig load(const py::object& config) {
  return load(config_document(config, "config"));
}

app::GeneralConfig load(const Document& d) {
  try {
    return app::load_run_config(d.source, d.root);
  } catch (const app::InputError& e) {
    throw py::value_error(e.what());
  }
}


std::string config_text(const Document& d) {
  if (d.source != "config") return app::config_bytes(d.source);
  return app::toml_text(d.root);
}

Array as_array(const py::object& values, const std::string& name) {
  try {
    return py::cast<Array>(values);
  } catch (py::error_already_set& e) {  // numpy's own words, e.g. a string that is no number
    throw py::value_error(fmt::format("{}: {}", name, e.value().attr("__str__")().cast<std::string>()));
  }
}

Array column(const py::object& values, const std::string& name, py::ssize_t n,
             py::ssize_t width) {
  Array a = as_array(values, name);
  const bool shape_ok = width == 1 ? a.ndim() == 1 && a.shape(0) == n
                                   : a.ndim() == 2 && a.shape(0) == n && a.shape(1) == width;
  if (!shape_ok) {
    std::string found;
    for (py::ssize_t d = 0; d < a.ndim(); ++d) {
      found += fmt::format("{}{}", d == 0 ? "" : ", ", a.shape(d));
    }
    const std::string expected =
        width == 1 ? fmt::format("({},)", n) : fmt::format("({}, {})", n, width);
    throw py::value_error(fmt::format("{} must have shape {}, found shape ({}{})", name, expected,
                                      found, a.ndim() == 1 ? "," : ""));
  }
  return a;
}

std::string number(double v) { return fmt::format("{:.17g}", v); }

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


py::list parameter_names(const model::RegistrationSetup& setup) {
  const model::ParameterLayout layout(setup);
  py::list names;
  for (const model::BiasParameter& b : layout.biases()) {
    names.append(py::make_tuple(setup.radars[static_cast<std::size_t>(b.radar)].name,
                                std::string(setup.bias_name(b.kind))));
  }
  return names;
}

namespace {

// A row of the paper form's arrays: the observation CSV's column as the argument.
std::string paper_cell(const std::string& field, long row) {
  if (field == "gps_x_m") return fmt::format("gps_xy[{}, 0]", row);
  if (field == "gps_y_m") return fmt::format("gps_xy[{}, 1]", row);
  return fmt::format("{}[{}]", field, row);
}

// A flag as its keyword argument: `--set solver` as 'solver', `--max-iter` as 'max_iter'.
std::string argument_of(std::string flag) {
  if (flag.starts_with("--set ")) return flag.substr(6);
  while (flag.starts_with("-")) flag.erase(0, 1);
  std::replace(flag.begin(), flag.end(), '-', '_');
  return flag;
}

}  // namespace

std::string python_message(const app::InputError& e, const char* function) {
  if (e.file() == "command line") {
    if (e.field().empty()) return fmt::format("{}(): {}", function, e.message());
    return fmt::format("{}(): argument '{}': {}", function, argument_of(e.field()), e.message());
  }
  if (e.file() != "arrays") return e.what();
  const bool paper = std::string_view(function) == "estimate";
  if (e.line() >= 2 && !e.field().empty()) {  // row k is line k + 2
    const long row = e.line() - 2;
    return fmt::format(
        "{}(): {}: {}", function,
        paper ? paper_cell(e.field(), row) : fmt::format("reports['{}'][{}]", e.field(), row),
        e.message());
  }
  return fmt::format("{}(): {}: {}", function, paper ? "arrays" : "reports", e.message());
}

py::dict sensors_dict(const model::RegistrationSetup& setup) {
  py::list radars, references;
  for (const model::RadarSetup& r : setup.radars) {
    py::list estimated;
    py::dict known;
    for (int i = 0; i < model::kBiasKinds; ++i) {
      const auto kind = static_cast<model::BiasKind>(i);
      const std::string name(setup.bias_name(kind));
      if (r.estimated[static_cast<std::size_t>(i)]) {
        estimated.append(name);
      } else {
        known[py::str(name)] = r.biases[i];
      }
    }
    py::dict d;
    d["name"] = r.name;
    d["site_m"] = Array(2, r.site_m.data());
    d["sigma_range_m"] = r.sigma_range_m;
    d["sigma_bearing_rad"] = r.sigma_bearing_rad;
    if (setup.world.earth) d["sigma_altitude_m"] = r.sigma_altitude_m;
    d["estimated"] = estimated;
    d["known_biases"] = known;
    radars.append(d);
  }
  for (const model::ReferenceSetup& r : setup.references) {
    py::dict d;
    d["name"] = r.name;
    d["sigma_m"] = r.sigma_m;
    if (setup.world.earth) d["sigma_height_m"] = r.sigma_height_m;
    references.append(d);
  }
  py::dict out;
  out["radars"] = radars;
  out["references"] = references;
  out["parameters"] = parameter_names(setup);
  out["earth"] = setup.world.earth;
  return out;
}

}  // namespace biasreg::python
