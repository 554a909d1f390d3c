#include "python/support.hpp"

#include <fmt/format.h>

#include <filesystem>

#include "app/config/run_config.hpp"
#include "app/io/provenance.hpp"
#include "app/config/toml_path.hpp"
#include "app/config/toml_reader.hpp"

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

void check_scenario(long scenario, std::size_t scenarios) {
  if (scenario < 0 || static_cast<std::size_t>(scenario) >= scenarios) {
    throw py::value_error(fmt::format("scenario {}: the config has {} scenario(s), 0 to {}",
                                      scenario, scenarios, scenarios - 1));
  }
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

Array column(const py::object& values, const char* name, py::ssize_t n, py::ssize_t width) {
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

}  // namespace biasreg::python
