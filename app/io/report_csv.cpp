#include "app/io/report_csv.hpp"

#include <fmt/format.h>

#include <algorithm>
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

constexpr std::array<const char*, 7> kColumns = {"time_s",      "sensor", "target", "range_m",
                                                 "bearing_rad", "x_m",    "y_m"};

template <class Names>
int index_of(const Names& items, std::string_view name) {
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (items[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

using Fields = std::array<std::string_view, 7>;

// The seven comma-separated fields of a data row.
Fields split_fields(const std::string& path, long line_number, std::string_view text) {
  Fields fields;
  std::size_t field = 0, start = 0;
  while (true) {
    const std::size_t comma = text.find(',', start);
    const std::string_view raw = trim(text.substr(
        start, comma == std::string_view::npos ? std::string_view::npos : comma - start));
    if (field < fields.size()) fields[field] = raw;
    ++field;
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  if (field != fields.size()) {
    throw InputError(path, line_number, field < fields.size() ? kColumns[field] : "row",
                     fmt::format("expected 7 comma-separated fields, found {}", field));
  }
  return fields;
}

// Field `column` as a finite number.
double number_at(const std::string& path, long line_number, const Fields& fields,
                 std::size_t column) {
  const std::string_view raw = fields[column];
  double value = 0.0;
  const auto [end, ec] = std::from_chars(raw.data(), raw.data() + raw.size(), value);
  if (raw.empty() || ec != std::errc() || end != raw.data() + raw.size()) {
    throw InputError(path, line_number, kColumns[column],
                     fmt::format("not a number: '{}'", raw));
  }
  if (!std::isfinite(value)) {
    throw InputError(path, line_number, kColumns[column],
                     fmt::format("not a finite number: '{}'", CsvLines::printable(raw)));
  }
  return value;
}

// One row as a report of the setup's sensors and targets, its values in range.
model::Report parse_row(const std::string& path, long line_number, const Fields& fields,
                        const model::RegistrationSetup& setup) {
  auto number = [&](std::size_t column) { return number_at(path, line_number, fields, column); };
  model::Report r;
  r.time_s = number(0);
  const int radar = index_of(setup.radars, fields[1]);
  const int reference = index_of(setup.references, fields[1]);
  if (radar < 0 && reference < 0) {
    throw InputError(path, line_number, "sensor",
                     fmt::format("unknown sensor '{}'", CsvLines::printable(fields[1])));
  }
  r.target = index_of(setup.targets, fields[2]);
  if (r.target < 0) {
    throw InputError(path, line_number, "target",
                     fmt::format("unknown target '{}'", CsvLines::printable(fields[2])));
  }
  // The file's two kinds of row are the plane's two sensors: a radar row
  // fills range and bearing, a reference row x and y.
  const bool radar_row = radar >= 0;
  r.sensor = radar_row ? setup.radar_sensor(radar) : setup.reference_sensor(reference);
  const std::size_t filled = radar_row ? 3 : 5, empty = radar_row ? 5 : 3;
  for (std::size_t c = empty; c < empty + 2; ++c) {
    if (!fields[c].empty()) {
      throw InputError(
          path, line_number, kColumns[c],
          fmt::format("must be empty for a {} row", radar_row ? "radar" : "reference"));
    }
  }
  r.value = Eigen::Vector2d(number(filled), number(filled + 1));
  if (std::abs(r.time_s) > 1e9) {
    throw InputError(path, line_number, "time_s",
                     fmt::format("|time| must be at most 1e9 s, found {}", r.time_s));
  }
  for (std::size_t i = 0; i < 2; ++i) {  // the column that is out of range is named
    const bool bearing = radar_row && i == 1;
    if (std::abs(r.value[static_cast<int>(i)]) > (bearing ? 100.0 : 1e7)) {
      throw InputError(path, line_number, kColumns[filled + i],
                       "beyond the model's range (|distances| <= 1e7 m, |bearings| <= 100 rad)");
    }
  }
  if (radar_row && !(r.value[0] > 0.0)) {
    throw InputError(path, line_number, "range_m",
                     fmt::format("range must be positive, found {}", r.value[0]));
  }
  return r;
}

}  // namespace

std::vector<model::Report> read_reports(const std::string& path,
                                        const model::RegistrationSetup& setup) {
  CsvLines lines(path);
  std::string_view line;
  if (!lines.next(line)) throw InputError(path, 1, "", "the file is empty (expected a header)");
  if (trim(line) != kReportHeader) {
    throw InputError(
        path, 1, "header",
        fmt::format("expected '{}', found '{}'", kReportHeader, CsvLines::printable(trim(line))));
  }
  std::vector<model::Report> reports;
  std::vector<long> counts(setup.targets.size(), 0);
  long line_number = 1;
  while (lines.next(line)) {
    line_number = lines.number();
    const std::string_view text = trim(line);
    if (text.empty()) continue;
    const model::Report r = parse_row(path, line_number, split_fields(path, line_number, text), setup);
    ++counts[static_cast<std::size_t>(r.target)];
    reports.push_back(r);
  }
  if (reports.empty()) throw InputError(path, line_number, "", "no data rows after the header");
  for (std::size_t j = 0; j < setup.targets.size(); ++j) {
    const int needed = model::parameter_count(setup.targets[j].kind);
    if (counts[j] < needed) {
      throw InputError(path, line_number, "target",
                       fmt::format("target '{}' has {} report(s), fewer than the {} parameters of "
                                   "its motion",
                                   setup.targets[j].name, counts[j], needed));
    }
  }
  std::stable_sort(
      reports.begin(), reports.end(),
      [](const model::Report& a, const model::Report& b) { return a.time_s < b.time_s; });
  return reports;
}

}  // namespace biasreg::app
