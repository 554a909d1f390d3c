// One table per enum gives both directions of its names (the spellings of
// DESIGN 6: `gauss-newton`, `conditional`, ...).
#pragma once

#include <array>
#include <cstddef>
#include <string>
#include <string_view>

namespace biasreg::est {

template <class Enum>
struct Named {
  std::string_view name;
  Enum value;
};

template <class Enum, std::size_t N>
bool parse_named(const std::array<Named<Enum>, N>& table, std::string_view name, Enum& value) {
  for (const Named<Enum>& entry : table) {
    if (entry.name == name) {
      value = entry.value;
      return true;
    }
  }
  return false;
}

template <class Enum, std::size_t N>
std::string_view name_of(const std::array<Named<Enum>, N>& table, Enum value) {
  for (const Named<Enum>& entry : table) {
    if (entry.value == value) return entry.name;
  }
  return "unknown";
}

/// "a, b, c": the names of a table, for messages and help text.
template <class Enum, std::size_t N>
std::string joined_names(const std::array<Named<Enum>, N>& table,
                         std::string_view separator = ", ") {
  std::string out;
  for (const Named<Enum>& entry : table) {
    if (!out.empty()) out += separator;
    out += entry.name;
  }
  return out;
}

}  // namespace biasreg::est
