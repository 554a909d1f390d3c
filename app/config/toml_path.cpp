// The sweep's TOML path editor.
#include "app/config/toml_path.hpp"

#include <fmt/format.h>

#include <cmath>
#include <cstdint>
#include <sstream>

namespace biasreg::app {

namespace {

// The path from `begin` on, in `table`; `whole` names it in messages.
std::string set_from(toml::table& root_table, const std::string& whole, std::size_t begin,
                     double value, bool integer) {
  toml::table* table = &root_table;
  while (true) {
    const std::size_t dot = whole.find('.', begin);
    std::string segment =
        whole.substr(begin, dot == std::string::npos ? std::string::npos : dot - begin);
    long index = -1;
    bool every = false;
    if (const auto open = segment.find('['); open != std::string::npos) {
      const auto close = segment.find(']', open);
      const std::string digits = segment.substr(open + 1, close - open - 1);
      every = digits == "*";
      if (close != segment.size() - 1 || digits.empty() ||
          (!every && (digits.find_first_not_of("0123456789") != std::string::npos ||
                      digits.size() > 6 || (digits.size() > 1 && digits[0] == '0')))) {
        return fmt::format("'{}' is not a key path (key, key[index] or key[*] between dots)",
                           whole);
      }
      index = every ? 0 : std::stol(digits);
      segment = segment.substr(0, open);
    }
    if (segment.empty()) return fmt::format("'{}' is not a key path", whole);
    if (dot == std::string::npos) {  // the key itself
      if (index >= 0) return fmt::format("'{}' does not end in a numeric key", whole);
      toml::node* existing = table->get(segment);
      if (existing && !existing->is_number()) {
        return fmt::format("'{}' is not a numeric key", whole);
      }
      if ((integer || (existing && existing->is_integer())) && value == std::floor(value) &&
          std::abs(value) < 9007199254740992.0) {
        table->insert_or_assign(segment, static_cast<std::int64_t>(value));
      } else {
        table->insert_or_assign(segment, value);
      }
      return {};
    }
    toml::node* node = table->get(segment);
    if (index >= 0) {
      toml::array* array = node ? node->as_array() : nullptr;
      if (every) {  // each element, the rest of the path in each
        if (!array || array->empty()) {
          return fmt::format("'{}': there is no [[{}]]", whole, segment);
        }
        for (toml::node& element : *array) {
          if (!element.is_table()) {
            return fmt::format("'{}': [[{}]] holds a non-table", whole, segment);
          }
          std::string error = set_from(*element.as_table(), whole, dot + 1, value, integer);
          if (!error.empty()) return error;
        }
        return {};
      }
      if (!array || index >= static_cast<long>(array->size()) ||
          !(*array)[static_cast<std::size_t>(index)].is_table()) {
        return fmt::format("'{}': there is no [[{}]] number {} (counting from 0)", whole, segment,
                           index);
      }
      table = (*array)[static_cast<std::size_t>(index)].as_table();
    } else {
      table = node ? node->as_table() : nullptr;
      if (!table) return fmt::format("'{}': there is no table [{}]", whole, segment);
    }
    begin = dot + 1;
  }
}

}  // namespace

std::string set_numeric_key(toml::table& root, const std::string& path, double value,
                            bool integer) {
  return set_from(root, path, 0, value, integer);
}

std::string toml_text(const toml::table& root) {
  std::ostringstream text;
  text << toml::toml_formatter{root} << "\n";
  return text.str();
}

}  // namespace biasreg::app
