// The two sources of an estimator's options (est::OptionReader): a config's
// [[estimator]] table, and key = value text from the command line.  Both name
// the file (or "command line"), line and key of a bad value.  DESIGN 6.
#pragma once

#include <fmt/format.h>

#include <charconv>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "app/config/toml_reader.hpp"
#include "app/io/input_error.hpp"
#include "estimators/estimator_registry.hpp"

namespace biasreg::app {

/// Reads from a config table; the caller's TableReader::finish() then rejects
/// every key the estimator did not read as unknown.
class TomlOptionReader final : public est::OptionReader {
 public:
  explicit TomlOptionReader(TableReader& table) : table_(table) {}
  std::optional<std::string> string(std::string_view key) override {
    return table_.string(std::string(key));
  }
  std::optional<double> number(std::string_view key) override {
    return table_.number(std::string(key));
  }
  std::optional<long long> integer(std::string_view key) override {
    return table_.integer(std::string(key));
  }
  std::optional<Eigen::Vector2d> vector2(std::string_view key) override {
    return table_.vector2(std::string(key));
  }
  [[noreturn]] void fail(std::string_view key, const std::string& message) override {
    table_.fail(std::string(key), message);
  }

 private:
  TableReader& table_;
};

/// Reads key = value text (`--solver gauss-newton`, `--set step_tolerance=1e-12`);
/// `finish()` rejects every given key the estimator did not read.
class TextOptionReader final : public est::OptionReader {
 public:
  struct Option {
    std::string key, value, flag;  ///< flag: how the user wrote it, e.g. "--solver"
  };
  explicit TextOptionReader(std::vector<Option> options) : options_(std::move(options)) {
    for (std::size_t i = 0; i < options_.size(); ++i) {
      for (std::size_t k = 0; k < i; ++k) {
        if (options_[k].key == options_[i].key) {
          throw InputError("command line", 0, options_[i].flag,
                           fmt::format("option '{}' given twice ({} and {})", options_[i].key,
                                       options_[k].flag, options_[i].flag));
        }
      }
    }
  }

  std::optional<std::string> string(std::string_view key) override {
    const Option* o = find(key);
    return o ? std::optional<std::string>(o->value) : std::nullopt;
  }
  std::optional<double> number(std::string_view key) override {
    const Option* o = find(key);
    if (!o) return std::nullopt;
    double value = 0.0;
    if (!parse(o->value, value) || !std::isfinite(value)) {
      fail(key, fmt::format("expected a finite number, found '{}'", o->value));
    }
    return value;
  }
  std::optional<long long> integer(std::string_view key) override {
    const Option* o = find(key);
    if (!o) return std::nullopt;
    long long value = 0;
    if (!parse(o->value, value))
      fail(key, fmt::format("expected an integer, found '{}'", o->value));
    return value;
  }
  std::optional<Eigen::Vector2d> vector2(std::string_view key) override {
    const Option* o = find(key);
    if (!o) return std::nullopt;
    std::string text = o->value;
    for (char& c : text) {
      if (c == '[' || c == ']') c = ' ';
    }
    const auto comma = text.find(',');
    double a = 0.0, b = 0.0;
    if (comma == std::string::npos || !parse(trimmed(text.substr(0, comma)), a) ||
        !parse(trimmed(text.substr(comma + 1)), b) || !std::isfinite(a) || !std::isfinite(b)) {
      fail(key, fmt::format("expected two finite numbers 'a,b', found '{}'", o->value));
    }
    return Eigen::Vector2d(a, b);
  }
  [[noreturn]] void fail(std::string_view key, const std::string& message) override {
    const Option* o = find(key);
    throw InputError("command line", 0, o ? o->flag : "--" + std::string(key), message);
  }
  /// Every option given must have been read by the estimator.
  void finish(std::string_view estimator, std::string_view takes) const {
    for (const Option& o : options_) {
      if (!used_.count(o.key)) {
        throw InputError("command line", 0, o.flag,
                         fmt::format("estimator '{}' takes no option '{}' (it takes: {})",
                                     estimator, o.key, takes.empty() ? "none" : takes));
      }
    }
  }

 private:
  const Option* find(std::string_view key) {
    used_.insert(std::string(key));
    for (const Option& o : options_) {
      if (o.key == key) return &o;
    }
    return nullptr;
  }
  static std::string trimmed(const std::string& s) {
    const auto first = s.find_first_not_of(" \t");
    if (first == std::string::npos) return {};
    return s.substr(first, s.find_last_not_of(" \t") - first + 1);
  }
  template <class T>
  static bool parse(const std::string& text, T& value) {
    const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
    return !text.empty() && ec == std::errc() && end == text.data() + text.size();
  }

  std::vector<Option> options_;
  std::set<std::string> used_;
};

}  // namespace biasreg::app
