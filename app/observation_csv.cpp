#include "app/observation_csv.hpp"

#include <fmt/format.h>

#include <array>
#include <charconv>
#include <cmath>
#include <fstream>
#include <string_view>

#include "app/input_error.hpp"

namespace biasreg::app {
namespace {

std::string_view trim(std::string_view s) {
  const auto first = s.find_first_not_of(" \t\r");
  if (first == std::string_view::npos) return {};
  const auto last = s.find_last_not_of(" \t\r");
  return s.substr(first, last - first + 1);
}

constexpr std::array<const char*, 5> kColumns = {"time_s", "range_m", "bearing_rad", "gps_x_m",
                                                 "gps_y_m"};

}  // namespace

std::vector<est::Observation> read_observations(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, "", "cannot open the file");
  std::string line;
  long line_number = 0;
  if (!std::getline(in, line))
    throw InputError(path, 1, "", "the file is empty (expected a header)");
  ++line_number;
  if (trim(line) != kObservationHeader) {
    throw InputError(path, 1, "header",
                     fmt::format("expected '{}', found '{}'", kObservationHeader, trim(line)));
  }
  std::vector<est::Observation> rows;
  while (std::getline(in, line)) {
    ++line_number;
    const std::string_view text = trim(line);
    if (text.empty()) continue;
    std::array<double, 5> values{};
    std::size_t field = 0;
    std::size_t start = 0;
    while (true) {
      const std::size_t comma = text.find(',', start);
      const std::string_view raw = trim(text.substr(
          start, comma == std::string_view::npos ? std::string_view::npos : comma - start));
      if (field < values.size()) {
        double value = 0.0;
        const auto [end, ec] = std::from_chars(raw.data(), raw.data() + raw.size(), value);
        if (raw.empty() || ec != std::errc() || end != raw.data() + raw.size()) {
          throw InputError(path, line_number, kColumns[field],
                           fmt::format("not a number: '{}'", raw));
        }
        if (!std::isfinite(value)) {
          throw InputError(path, line_number, kColumns[field],
                           fmt::format("not a finite number: '{}'", raw));
        }
        values[field] = value;
      }
      ++field;
      if (comma == std::string_view::npos) break;
      start = comma + 1;
    }
    if (field != values.size()) {
      throw InputError(
          path, line_number, field < values.size() ? kColumns[field] : "row",
          fmt::format("expected {} comma-separated fields, found {}", values.size(), field));
    }
    if (values[1] <= 0.0) {
      throw InputError(path, line_number, "range_m",
                       fmt::format("range must be positive, found {}", values[1]));
    }
    rows.push_back({values[0], values[1], values[2], {values[3], values[4]}});
  }
  if (rows.empty()) throw InputError(path, line_number, "", "no data rows after the header");
  return rows;
}

}  // namespace biasreg::app
