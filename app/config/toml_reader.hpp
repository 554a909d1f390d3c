// Reading TOML tables with one clear error per problem: every key checked for
// type and range, unknown keys rejected, each error naming the file, the line
// and the key path (e.g. `radar[1].site_m`).  DESIGN 6 (bad input).
#pragma once

#include <fmt/format.h>
#include <toml++/toml.h>

#include <Eigen/Core>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "app/io/input_error.hpp"

namespace biasreg::app {

/// The smallest noise sigma a config or the command line may give (m, rad).
inline constexpr double kMinSigma = 1e-9;

inline long line_of(const toml::node& node) { return static_cast<long>(node.source().begin.line); }

/// A TOML number as a double: integers are taken only while a double holds
/// them exactly (|i| <= 2^53); nullopt otherwise (the caller names the key).
inline std::optional<double> exact_number(const toml::node& node) {
  if (const auto* integer = node.as_integer()) {
    const long long i = integer->get();
    constexpr long long kExact = 1LL << 53;
    if (i > kExact || i < -kExact) return std::nullopt;
    return static_cast<double>(i);
  }
  if (const auto* floating = node.as_floating_point()) return floating->get();
  return std::nullopt;
}

inline constexpr const char* kNameRule =
    "use letters, digits, '-', '_' and '.' only, at most 100 characters, and not summary.json, "
    "sweep.csv, config.toml, report.html or figures (names become files and folders of the "
    "output)";

/// Names that become file or folder names of the output.
inline bool valid_name(const std::string& name) {
  if (name.empty() || name == "." || name == ".." || name.size() > 100) return false;
  for (const char* reserved : {"summary.json", "sweep.csv", "config.toml", "report.html", "figures"}) {
    if (name == reserved) return false;
  }
  for (char c : name) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.')) {
      return false;
    }
  }
  return true;
}

// Reads the keys of one table, remembering which were used, so that finish()
// can reject the rest as unknown.
class TableReader {
 public:
  TableReader(const std::string& file, const toml::table& table, std::string prefix)
      : file_(file), table_(table), prefix_(std::move(prefix)) {}

  const toml::node* find(const std::string& key) {
    used_.insert(key);
    return table_.get(key);
  }

  [[noreturn]] void fail(const std::string& key, const std::string& message) const {
    const toml::node* node = table_.get(key);
    throw InputError(file_, node ? line_of(*node) : line_of(table_), prefix_ + key, message);
  }

  std::optional<double> number(const std::string& key) {
    const toml::node* node = find(key);
    if (!node) return std::nullopt;
    if (!node->is_number()) fail(key, fmt::format("expected a number, found {}", type_name(*node)));
    const std::optional<double> exact = exact_number(*node);
    if (!exact) fail(key, "an integer beyond 2^53 is not exact as a number; write it as a float");
    const double value = *exact;
    if (!std::isfinite(value)) fail(key, "expected a finite number");
    return value;
  }

  double number(const std::string& key, double fallback) { return number(key).value_or(fallback); }

  double positive(const std::string& key, double fallback) {
    const double value = number(key, fallback);
    if (!(value > 0.0)) fail(key, fmt::format("must be > 0, found {}", value));
    return value;
  }

  /// A noise sigma: from 1e-9 (below it the whitened residuals and the
  /// information overflow) up to `max`, written `max_text` with its unit.
  double sigma(const std::string& key, double fallback, double max, const char* max_text) {
    const double value = number(key, fallback);
    if (!(value >= kMinSigma && value <= max)) {
      fail(key, fmt::format("must be between 1e-9 and {}, found {}", max_text, value));
    }
    return value;
  }

  double non_negative(const std::string& key, double fallback) {
    const double value = number(key, fallback);
    if (value < 0.0) fail(key, fmt::format("must be >= 0, found {}", value));
    return value;
  }

  std::optional<long long> integer(const std::string& key) {
    const toml::node* node = find(key);
    if (!node) return std::nullopt;
    if (!node->is_integer())
      fail(key, fmt::format("expected an integer, found {}", type_name(*node)));
    return node->as_integer()->get();
  }

  long long integer_at_least(const std::string& key, long long fallback, long long minimum,
                             long long maximum) {
    const long long value = integer(key).value_or(fallback);
    if (value < minimum || value > maximum) {
      fail(key, fmt::format("must be between {} and {}, found {}", minimum, maximum, value));
    }
    return value;
  }

  std::optional<std::string> string(const std::string& key) {
    const toml::node* node = find(key);
    if (!node) return std::nullopt;
    if (!node->is_string()) fail(key, fmt::format("expected a string, found {}", type_name(*node)));
    return node->as_string()->get();
  }

  std::string required_string(const std::string& key) {
    auto value = string(key);
    if (!value) fail(key, "missing (required)");
    return *value;
  }

  std::optional<Eigen::Vector2d> vector2(const std::string& key) {
    const toml::node* node = find(key);
    if (!node) return std::nullopt;
    const toml::array* array = node->as_array();
    if (!array || array->size() != 2 || !(*array)[0].is_number() || !(*array)[1].is_number()) {
      fail(key, "expected an array of two numbers");
    }
    const auto a = exact_number((*array)[0]), b = exact_number((*array)[1]);
    if (!a || !b) fail(key, "an integer beyond 2^53 is not exact as a number; write it as a float");
    Eigen::Vector2d v(*a, *b);
    if (!v.allFinite()) fail(key, "expected finite numbers");
    return v;
  }

  /// An array of strings (each checked by the caller); nullopt when absent.
  std::optional<std::vector<std::string>> string_array(const std::string& key) {
    const toml::node* node = find(key);
    if (!node) return std::nullopt;
    const toml::array* array = node->as_array();
    if (!array) fail(key, "expected an array of strings");
    std::vector<std::string> out;
    for (const toml::node& element : *array) {
      if (!element.is_string()) fail(key, "expected an array of strings");
      out.push_back(element.as_string()->get());
    }
    return out;
  }

  void finish() const {
    for (auto&& [key, node] : table_) {
      const std::string name(key.str());
      if (!used_.count(name)) {
        throw InputError(file_, static_cast<long>(key.source().begin.line), prefix_ + name,
                         "unknown key");
      }
    }
  }

  long line() const { return line_of(table_); }
  /// The line of a key, or of the table when the key is absent.
  long line(const std::string& key) const {
    const toml::node* node = table_.get(key);
    return node ? line_of(*node) : line_of(table_);
  }

 private:
  static std::string type_name(const toml::node& node) {
    switch (node.type()) {
      case toml::node_type::string:
        return "a string";
      case toml::node_type::integer:
        return "an integer";
      case toml::node_type::floating_point:
        return "a float";
      case toml::node_type::boolean:
        return "a boolean";
      case toml::node_type::array:
        return "an array";
      case toml::node_type::table:
        return "a table";
      default:
        return "a date or time";
    }
  }

  const std::string& file_;
  const toml::table& table_;
  std::string prefix_;
  std::set<std::string> used_;
};

inline const toml::table* sub_table(const std::string& file, const toml::table& root,
                                    const char* key) {
  const toml::node* node = root.get(key);
  if (!node) return nullptr;
  if (!node->is_table()) throw InputError(file, line_of(*node), key, "expected a table");
  return node->as_table();
}

inline std::vector<const toml::table*> table_array(const std::string& file, const toml::table& root,
                                                   const char* key) {
  std::vector<const toml::table*> tables;
  const toml::node* node = root.get(key);
  if (!node) return tables;
  const toml::array* array = node->as_array();
  if (!array)
    throw InputError(file, line_of(*node), key, fmt::format("expected [[{}]] tables", key));
  for (const toml::node& element : *array) {
    if (!element.is_table()) {
      throw InputError(file, line_of(element), key, fmt::format("expected [[{}]] tables", key));
    }
    tables.push_back(element.as_table());
  }
  return tables;
}

/// Message text on one line: control characters (a newline, a NUL) written
/// as escapes, at most 300 characters.
inline std::string one_line(std::string_view text) {
  std::string out;
  for (const char c : text.substr(0, 300)) {
    const auto byte = static_cast<unsigned char>(c);
    if (c == '\n') {
      out += "\\n";
    } else if (c == '\t') {
      out += "\\t";
    } else if (byte < 0x20 || byte == 0x7f) {
      out += fmt::format("\\x{:02x}", byte);
    } else {
      out += c;
    }
  }
  return out;
}

/// Where a TOML syntax error is: the key being parsed, guessed from the text
/// of its line (`table.key` from the last table header before it and the text
/// before '=' on that line, `table[i].key` under the i-th `[[table]]`, or the
/// header itself when the line is one; "toml" when the text names no key), and
/// the first control character of that line that TOML does not allow.
struct SyntaxErrorPlace {
  std::string field;
  std::optional<std::pair<unsigned char, std::size_t>> control;  ///< (byte, column)
};

namespace detail {

/// A text that may be a TOML key (bare or quoted, dotted).
inline bool is_key(std::string_view key) {
  if (key.empty()) return false;
  for (const char c : key) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.' ||
          c == '"' || c == '\'' || c == ' ' || c == '\t')) {
      return false;
    }
  }
  return true;
}

inline std::string_view trim(std::string_view s) {
  const auto first = s.find_first_not_of(" \t\r");
  if (first == std::string_view::npos) return std::string_view{};
  return s.substr(first, s.find_last_not_of(" \t\r") - first + 1);
}

/// The table the keys of the next line belong to, from the header lines
/// seen so far: "scenario.target" under the i-th [[scenario]] is
/// "scenario[i].target", and the i-th [[a]] is "a[i]".
class TableTracker {
 public:
  void take(std::string_view line) {
    const std::string_view t = trim(line);
    if (t.substr(0, 2) == "[[" && t.find("]]") != std::string_view::npos) {
      const std::string name(trim(t.substr(2, t.find("]]") - 2)));
      if (is_key(name)) {
        const long index = arrays_[name]++;
        std::erase_if(arrays_, [&](const auto& a) { return a.first.rfind(name + ".", 0) == 0; });
        table_ = fmt::format("{}[{}]", qualify(name), index);
      } else {
        table_.clear();
      }
    } else if (t.substr(0, 1) == "[" && t.find(']') != std::string_view::npos) {
      const std::string name(trim(t.substr(1, t.find(']') - 1)));
      table_ = is_key(name) ? qualify(name) : "";
    }
  }
  const std::string& table() const { return table_; }

 private:
  std::string qualify(const std::string& name) const {
    for (auto dot = name.rfind('.'); dot != std::string::npos && dot > 0;
         dot = name.rfind('.', dot - 1)) {
      const auto found = arrays_.find(name.substr(0, dot));
      if (found != arrays_.end()) {
        return fmt::format("{}[{}]{}", found->first, found->second - 1, name.substr(dot));
      }
    }
    return name;
  }
  std::map<std::string, long> arrays_;  // [[name]] headers seen so far
  std::string table_;
};

}  // namespace detail

inline SyntaxErrorPlace syntax_error_place(std::string_view document, long line) {
  constexpr std::size_t kKeep = 256;  // characters kept of each line
  detail::TableTracker tables;
  std::string text;
  long number = 1;
  for (const char c : document) {
    if (c != '\n') {
      if (text.size() < kKeep) text += c;
      continue;
    }
    if (number == line) break;
    tables.take(text);  // a header line: the table the next keys belong to
    text.clear();
    ++number;
  }
  SyntaxErrorPlace place{"toml", std::nullopt};
  for (std::size_t i = 0; i < text.size(); ++i) {
    const auto byte = static_cast<unsigned char>(text[i]);
    const bool crlf = byte == '\r' && i + 1 == text.size();
    if ((byte < 0x20 && byte != '\t' && !crlf) || byte == 0x7f) {
      place.control = std::make_pair(byte, i + 1);
      break;
    }
  }
  const std::string_view t = detail::trim(text);
  std::string_view key;
  if (!t.empty() && t[0] == '[') {  // the header itself
    key = t.substr(t.substr(0, 2) == "[[" ? 2 : 1);
    key = detail::trim(key.substr(0, key.find(']')));
    if (detail::is_key(key)) place.field = key;
    return place;
  }
  if (const auto equals = t.find('='); equals != std::string_view::npos) {
    key = detail::trim(t.substr(0, equals));
  }
  const std::string& table = tables.table();
  if (detail::is_key(key)) {
    place.field = table.empty() ? std::string(key) : fmt::format("{}.{}", table, key);
  }
  return place;
}

/// The first byte of a TOML text that toml++ must not see, with its line
/// (from 1), the offset of that line's start and why.  TOML allows no control
/// character but tab anywhere (CR only before LF), and non-ASCII characters
/// only inside strings and comments; toml++'s parser asserts on some control
/// characters (one inside a table header) and reaches an unreachable branch
/// of its own on some non-ASCII ones (U+00A1 to U+0499 right after a value).
struct ForbiddenByte {
  std::size_t offset;
  long line;
  std::size_t line_start;
  std::string why;
};

namespace detail {

/// Where a TOML text is, for first_forbidden_byte: outside any string or
/// comment, or inside one of them.
enum class TomlSpan { bare, comment, basic, literal, multi_basic, multi_literal };

/// The span after byte i of `text` (not a line feed) in span `in`; i moves
/// past a three-quote delimiter or an escaped quote or backslash.
inline TomlSpan next_span(std::string_view text, std::size_t& i, TomlSpan in) {
  using enum TomlSpan;
  const char c = text[i];
  const auto starts = [&](std::string_view what) { return text.substr(i, 3) == what; };
  switch (in) {
    case bare:
      if (c == '#') return comment;
      if (starts("\"\"\"")) {
        i += 2;
        return multi_basic;
      }
      if (starts("'''")) {
        i += 2;
        return multi_literal;
      }
      if (c == '"') return basic;
      if (c == '\'') return literal;
      return bare;
    case basic:
    case multi_basic:
      if (c == '\\' && i + 1 < text.size() && (text[i + 1] == '"' || text[i + 1] == '\\')) {
        ++i;  // an escaped quote or backslash
        return in;
      }
      if (in == basic && c == '"') return bare;
      if (in == multi_basic && starts("\"\"\"")) {
        i += 2;
        return bare;
      }
      return in;
    case literal:
      return c == '\'' ? bare : literal;
    case multi_literal:
      if (starts("'''")) {
        i += 2;
        return bare;
      }
      return multi_literal;
    case comment:
      return comment;
  }
  return in;
}

}  // namespace detail

inline std::optional<ForbiddenByte> first_forbidden_byte(std::string_view text) {
  using detail::TomlSpan;
  TomlSpan in = TomlSpan::bare;
  long line = 1;
  std::size_t line_start = 0;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const auto byte = static_cast<unsigned char>(text[i]);
    if (byte == '\n') {
      if (in == TomlSpan::comment || in == TomlSpan::basic || in == TomlSpan::literal) {
        in = TomlSpan::bare;
      }
      ++line;
      line_start = i + 1;
      continue;
    }
    const bool crlf = byte == '\r' && i + 1 < text.size() && text[i + 1] == '\n';
    if ((byte < 0x20 && byte != '\t' && !crlf) || byte == 0x7f) {
      return ForbiddenByte{i, line, line_start,
                           fmt::format("control character 0x{:02x} at column {} (TOML allows "
                                       "none but tab)",
                                       byte, i - line_start + 1)};
    }
    if (in == TomlSpan::bare && byte >= 0x80) {
      return ForbiddenByte{i, line, line_start,
                           fmt::format("non-ASCII character at column {} (TOML allows them "
                                       "only in strings and comments)",
                                       i - line_start + 1)};
    }
    in = detail::next_span(text, i, in);
  }
  return std::nullopt;
}

/// Parses a TOML text read from `source` (a file's path, or a name for text
/// given otherwise); a syntax error is an InputError naming the source, the
/// line and the key being parsed (`toml` when unknown), on one line.
inline toml::table parse_toml_text(const std::string& text, const std::string& source) {
  // toml++ never sees a forbidden byte (first_forbidden_byte).  The text
  // before its line is parsed alone, so that an earlier error is still the
  // one reported.
  if (const auto forbidden = first_forbidden_byte(text)) {
    try {
      (void)toml::parse(std::string_view(text).substr(0, forbidden->line_start), source);
    } catch (const toml::parse_error& e) {
      const long line = std::max(1L, static_cast<long>(e.source().begin.line));
      if (line < forbidden->line) {
        throw InputError(source, line, one_line(syntax_error_place(text, line).field),
                         "TOML syntax error: " + one_line(e.description()));
      }
    }
    throw InputError(source, forbidden->line,
                     one_line(syntax_error_place(text, forbidden->line).field),
                     "TOML syntax error: " + forbidden->why);
  }
  try {
    return toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    // toml++'s text ends at a NUL it quotes: name the control character instead.
    const long line = std::max(1L, static_cast<long>(e.source().begin.line));
    const SyntaxErrorPlace place = syntax_error_place(text, line);
    const std::string message =
        place.control ? fmt::format("control character 0x{:02x} at column {} (TOML allows "
                                    "none but tab)",
                                    place.control->first, place.control->second)
                      : one_line(e.description());
    throw InputError(source, line, one_line(place.field), "TOML syntax error: " + message);
  }
}

/// The most a config file may hold: a stream such as /dev/zero is refused
/// after this much, not read until memory runs out.
inline constexpr std::size_t kMaxConfigBytes = 16u << 20;

/// The same of a file; a missing one, a folder, or one over 16 MiB is an
/// InputError too.
inline toml::table parse_toml_file(const std::string& path) {
  std::error_code error;
  if (std::filesystem::is_directory(path, error)) {
    throw InputError(path, 0, "", "is a folder, not a TOML file");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, 0, "", "cannot open the file");
  std::string text;
  char chunk[1 << 16];
  while (text.size() <= kMaxConfigBytes && in.read(chunk, sizeof chunk).gcount() > 0) {
    text.append(chunk, static_cast<std::size_t>(in.gcount()));
  }
  if (in.bad()) throw InputError(path, 0, "", "cannot read the file");
  if (text.size() > kMaxConfigBytes) {
    throw InputError(path, 0, "", "holds more than 16 MiB: not a config (a config is a few KiB)");
  }
  return parse_toml_text(text, path);
}

}  // namespace biasreg::app
