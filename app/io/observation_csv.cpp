#include "app/io/observation_csv.hpp"

#include <fmt/format.h>

#include <array>
#include <charconv>
#include <cmath>
#include <fstream>
#include <string_view>

#include "app/io/csv_lines.hpp"
#include "app/io/input_error.hpp"

namespace biasreg::app {
namespace {

constexpr auto trim = &CsvLines::trim;

constexpr double kMaxDistance = 1e7;  // m
constexpr double kMaxTime = 1e9;      // s

constexpr std::array<const char*, 5> kColumns = {"time_s", "range_m", "bearing_rad", "gps_x_m",
                                                 "gps_y_m"};

// The five numbers of a data row, each finite.
std::array<double, 5> parse_fields(const std::string& path, long line_number,
                                   std::string_view text) {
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
                         fmt::format("not a number: '{}'", CsvLines::printable(raw)));
      }
      if (!std::isfinite(value)) {
        throw InputError(path, line_number, kColumns[field],
                         fmt::format("not a finite number: '{}'", CsvLines::printable(raw)));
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
  return values;
}

}  // namespace

// Finite numbers, within bounds that keep every estimator's arithmetic
// finite, at times that do not decrease.
void ObservationRows::add(long line, const std::array<double, 5>& values) {
  for (std::size_t c = 0; c < values.size(); ++c) {
    if (!std::isfinite(values[c])) {
      throw InputError(source_, line, kColumns[c],
                       fmt::format("not a finite number: '{}'", values[c]));
    }
  }
  if (values[1] <= 0.0 || values[1] > kMaxDistance) {
    throw InputError(source_, line, "range_m",
                     fmt::format("range must be in (0, 1e7] m, found {}", values[1]));
  }
  if (std::abs(values[0]) > kMaxTime) {
    throw InputError(source_, line, "time_s",
                     fmt::format("|time| must be at most 1e9 s, found {}", values[0]));
  }
  if (!rows_.empty() && values[0] < rows_.back().time_s) {
    throw InputError(
        source_, line, "time_s",
        fmt::format("times must not decrease ({} after {})", values[0], rows_.back().time_s));
  }
  if (std::abs(values[2]) > 100.0) {
    throw InputError(source_, line, "bearing_rad",
                     fmt::format("|bearing| must be at most 100 rad, found {}", values[2]));
  }
  for (std::size_t c : {3u, 4u}) {
    if (std::abs(values[c]) > kMaxDistance) {
      throw InputError(source_, line, kColumns[c],
                       fmt::format("|position| must be at most 1e7 m, found {}", values[c]));
    }
  }
  rows_.push_back({values[0], values[1], values[2], {values[3], values[4]}});
}

std::vector<est::Observation> ObservationRows::finish(long last_line) && {
  if (rows_.empty()) throw InputError(source_, last_line, "", "no data rows after the header");
  return std::move(rows_);
}

std::vector<est::Observation> read_observations(const std::string& path) {
  CsvLines lines(path);
  std::string_view line;
  if (!lines.next(line)) throw InputError(path, 1, "", "the file is empty (expected a header)");
  if (trim(line) != kObservationHeader) {
    throw InputError(path, 1, "header",
                     fmt::format("expected '{}', found '{}'", kObservationHeader,
                                 CsvLines::printable(trim(line))));
  }
  ObservationRows rows(path);
  while (lines.next(line)) {
    const std::string_view text = trim(line);
    if (!text.empty()) rows.add(lines.number(), parse_fields(path, lines.number(), text));
  }
  return std::move(rows).finish(lines.number());
}

}  // namespace biasreg::app
