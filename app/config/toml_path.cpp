// The sweep's TOML path editor.
#include "app/config/toml_path.hpp"

#include <fmt/format.h>

#include <cmath>
#include <cstdint>

namespace biasreg::app {

std::string set_numeric_key(toml::table& root, const std::string& path, double value,
                            bool integer) {
  toml::table* table = &root;
  std::size_t begin = 0;
  while (true) {
    const std::size_t dot = path.find('.', begin);
    std::string segment =
        path.substr(begin, dot == std::string::npos ? std::string::npos : dot - begin);
    long index = -1;
    if (const auto open = segment.find('['); open != std::string::npos) {
      const auto close = segment.find(']', open);
      const std::string digits = segment.substr(open + 1, close - open - 1);
      if (close != segment.size() - 1 || digits.empty() ||
          digits.find_first_not_of("0123456789") != std::string::npos || digits.size() > 6 ||
          (digits.size() > 1 && digits[0] == '0')) {
        return fmt::format("'{}' is not a key path (key or key[index] between dots)", path);
      }
      index = std::stol(digits);
      segment = segment.substr(0, open);
    }
    if (segment.empty()) return fmt::format("'{}' is not a key path", path);
    if (dot == std::string::npos) {  // the key itself
      if (index >= 0) return fmt::format("'{}' does not end in a numeric key", path);
      toml::node* existing = table->get(segment);
      if (existing && !existing->is_number()) {
        return fmt::format("'{}' is not a numeric key", path);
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
      if (!array || index >= static_cast<long>(array->size()) ||
          !(*array)[static_cast<std::size_t>(index)].is_table()) {
        return fmt::format("'{}': there is no [[{}]] number {} (counting from 0)", path, segment,
                           index);
      }
      table = (*array)[static_cast<std::size_t>(index)].as_table();
    } else {
      table = node ? node->as_table() : nullptr;
      if (!table) return fmt::format("'{}': there is no table [{}]", path, segment);
    }
    begin = dot + 1;
  }
}

}  // namespace biasreg::app
