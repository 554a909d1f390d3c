#include "app/io/report_csv.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <string_view>
#include <tuple>
#include <unordered_map>
#include <utility>

#include "app/io/csv_lines.hpp"
#include "app/io/input_error.hpp"

namespace biasreg::app {
namespace {

constexpr auto trim = &CsvLines::trim;

constexpr double kDegree = 3.14159265358979323846 / 180.0;

// A format's columns: the first three shared, then the radar's values, then
// the reference's.
struct Format {
  std::array<const char*, 9> columns;
  std::size_t count;      ///< of columns
  std::size_t per_kind;   ///< values of a radar row, and of a reference row
  bool earth;
};
constexpr Format kPlane{{"time_s", "sensor", "target", "range_m", "bearing_rad", "x_m", "y_m"},
                        7, 2, false};
constexpr Format kEarth{{"time_s", "sensor", "target", "range_m", "azimuth_deg", "altitude_m",
                         "lat_deg", "lon_deg", "height_m"},
                        9, 3, true};

template <class Names>
std::unordered_map<std::string_view, int> index_of_names(const Names& items) {
  std::unordered_map<std::string_view, int> index;
  for (std::size_t i = 0; i < items.size(); ++i) index.emplace(items[i].name, static_cast<int>(i));
  return index;
}

int index_of(const std::unordered_map<std::string_view, int>& index, std::string_view name) {
  const auto at = index.find(name);
  return at == index.end() ? -1 : at->second;
}

using Fields = std::array<std::string_view, 9>;

// The comma-separated fields of a data row.
Fields split_fields(const Format& format, const std::string& path, long line_number,
                    std::string_view text) {
  Fields fields;
  std::size_t field = 0, start = 0;
  while (true) {
    const std::size_t comma = text.find(',', start);
    const std::string_view raw = trim(text.substr(
        start, comma == std::string_view::npos ? std::string_view::npos : comma - start));
    if (field < format.count) fields[field] = raw;
    ++field;
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  if (field != format.count) {
    throw InputError(path, line_number, field < format.count ? format.columns[field] : "row",
                     fmt::format("expected {} comma-separated fields, found {}", format.count,
                                 field));
  }
  return fields;
}

// The text of field `column` as a finite number.
double number_in(const Format& format, const std::string& path, long line_number,
                 std::string_view raw, std::size_t column) {
  double value = 0.0;
  const auto [end, ec] = std::from_chars(raw.data(), raw.data() + raw.size(), value);
  if (raw.empty() || ec != std::errc() || end != raw.data() + raw.size()) {
    throw InputError(path, line_number, format.columns[column],
                     fmt::format("not a number: '{}'", raw));
  }
  if (!std::isfinite(value)) {
    throw InputError(path, line_number, format.columns[column],
                     fmt::format("not a finite number: '{}'", CsvLines::printable(raw)));
  }
  return value;
}

double number_at(const Format& format, const std::string& path, long line_number,
                 const Fields& fields, std::size_t column) {
  return number_in(format, path, line_number, fields[column], column);
}

// A value's bounds, by column: what recorded data may hold.
struct Bounds {
  double low, high;
  const char* text;
};
Bounds bounds_of(const Format& format, std::size_t column) {
  const std::string_view name = format.columns[column];
  if (name == "range_m") return {0.0, 1e7, "(0, 1e7] m"};
  if (name == "bearing_rad") return {-100.0, 100.0, "|bearings| <= 100 rad"};
  if (name == "azimuth_deg") return {-360.0, 360.0, "|azimuths| <= 360 deg"};
  if (name == "lat_deg") return {-90.0, 90.0, "[-90, 90] deg"};
  if (name == "lon_deg") return {-180.0, 360.0, "[-180, 360] deg"};
  if (name == "altitude_m" || name == "height_m") return {-2000.0, 1e5, "[-2000, 1e5] m"};
  return {-1e7, 1e7, "|distances| <= 1e7 m"};
}

// A row's values: a radar row fills the radar's, a reference row the
// reference's; a PSR (no altitude) leaves its last value empty.  Each in the
// model's range.
model::Measurement row_values(const Format& format, const std::string& path, long line,
                              const ReportRow& row, bool radar_row, bool ssr) {
  auto empty = [&](std::size_t column) {
    return row.text[column - 3].empty() && std::isnan(row.values[column - 3]);
  };
  const std::size_t first = radar_row ? 3 : 3 + format.per_kind;
  const std::size_t other = radar_row ? 3 + format.per_kind : 3;
  for (std::size_t c = other; c < other + format.per_kind; ++c) {
    if (!empty(c)) {
      throw InputError(path, line, format.columns[c],
                       fmt::format("must be empty for a {} row", radar_row ? "radar" : "reference"));
    }
  }
  std::size_t values = format.per_kind;
  if (format.earth && radar_row) {
    if (!ssr && !empty(5)) {
      throw InputError(path, line, "altitude_m", "must be empty for a psr's row");
    }
    if (ssr && empty(5)) {
      throw InputError(path, line, "altitude_m", "missing (an ssr reports the altitude)");
    }
    values = ssr ? 3 : 2;
  }
  model::Measurement value(static_cast<Eigen::Index>(values));
  for (std::size_t i = 0; i < values; ++i) {  // the column that is out of range is named
    const std::size_t c = first + i;
    if (empty(c) && !row.from_text) {
      throw InputError(path, line, format.columns[c],
                       fmt::format("missing (a {} row fills it)", radar_row ? "radar" : "reference"));
    }
    const double v = row.from_text ? number_in(format, path, line, row.text[c - 3], c)
                                   : row.values[c - 3];
    const Bounds b = bounds_of(format, c);
    if (!(v >= b.low && v <= b.high) || (b.low == 0.0 && !(v > 0.0))) {
      throw InputError(path, line, format.columns[c],
                       fmt::format("beyond the model's range ({}), found {}", b.text, v));
    }
    value[static_cast<Eigen::Index>(i)] = v;
  }
  return value;
}

// A data row: its time read, its values kept as text for the row's checks.
ReportRow parse_fields(const Format& format, const std::string& path, long line_number,
                       const Fields& fields) {
  ReportRow row;
  row.from_text = true;
  row.time_s = number_at(format, path, line_number, fields, 0);
  row.sensor = fields[1];
  row.target = fields[2];
  row.values.fill(std::numeric_limits<double>::quiet_NaN());
  for (std::size_t c = 3; c < format.count; ++c) row.text[c - 3] = fields[c];
  return row;
}

}  // namespace

SetupFromReports::SetupFromReports(const model::RegistrationSetup& setup)
    : setup_(&setup),
      last_(setup.radars.size() * setup.targets.size(),
            -std::numeric_limits<double>::infinity()),
      intervals_(setup.radars.size()),
      seen_(setup.references.size(), std::vector<bool>(setup.targets.size(), false)),
      reported_(setup.references.size()) {}

void SetupFromReports::add(const model::Report& r) {
  const model::RegistrationSetup& setup = *setup_;
  const std::size_t j = static_cast<std::size_t>(r.target);
  if (const int radar = setup.radar_of(r.sensor); radar >= 0) {
    const std::size_t i = static_cast<std::size_t>(radar);
    if (setup.radars[i].scan_period_s > 0.0) return;
    double& last = last_[i * setup.targets.size() + j];
    if (r.time_s > last && std::isfinite(last)) {
      // (At least one tick: a period is never 0, "not given".)
      ++intervals_[i][std::max(1LL, std::llround((r.time_s - last) * kTicksPerSecond))];
    }
    last = r.time_s;
  } else if (const int l = setup.reference_of(r.sensor); l >= 0) {
    const std::size_t at = static_cast<std::size_t>(l);
    if (!seen_[at][j]) reported_[at].push_back(r.target);
    seen_[at][j] = true;
  }
}

void SetupFromReports::apply(model::RegistrationSetup& setup) const {
  for (std::size_t i = 0; i < setup.radars.size(); ++i) {
    if (setup.radars[i].scan_period_s > 0.0) continue;
    long count = 0;
    for (const auto& [interval, n] : intervals_[i]) count += n;
    setup.radars[i].scan_period_s = 1.0;
    long below = 0;  // the interval of rank count / 2, ascending
    for (const auto& [interval, n] : intervals_[i]) {
      below += n;
      if (below > count / 2) {
        setup.radars[i].scan_period_s = static_cast<double>(interval) / kTicksPerSecond;
        break;
      }
    }
  }
  for (std::size_t l = 0; l < setup.references.size(); ++l) {
    setup.references[l].targets = reported_[l];
  }
}

ReportRows::ReportRows(std::string source, const model::RegistrationSetup& setup)
    : source_(std::move(source)),
      setup_(&setup),
      sensors_(index_of_names(setup.radars)),
      targets_(index_of_names(setup.targets)) {
  // The references after the radars, by sensor index (a radar's name first).
  for (std::size_t l = 0; l < setup.references.size(); ++l) {
    sensors_.emplace(setup.references[l].name, setup.reference_sensor(static_cast<int>(l)));
  }
}

void ReportRows::add(long line, const ReportRow& row) {
  reports_.push_back(checked(line, row));
  lines_.push_back(line);
}

// One row as a report of the setup's sensors and targets, its values in range.
model::Report ReportRows::checked(long line, const ReportRow& row, bool convert) const {
  const model::RegistrationSetup& setup = *setup_;
  const Format& format = setup.world.earth ? kEarth : kPlane;
  const std::string& path = source_;
  model::Report r;
  r.time_s = row.time_s;
  if (!std::isfinite(r.time_s)) {
    throw InputError(path, line, "time_s", fmt::format("not a finite number: '{}'", r.time_s));
  }
  if (std::abs(r.time_s) > 1e9) {
    throw InputError(path, line, "time_s",
                     fmt::format("|time| must be at most 1e9 s, found {}", r.time_s));
  }
  r.sensor = index_of(sensors_, row.sensor);
  if (r.sensor < 0) {
    throw InputError(path, line, "sensor",
                     fmt::format("unknown sensor '{}'", CsvLines::printable(row.sensor)));
  }
  r.target = index_of(targets_, row.target);
  if (r.target < 0) {
    throw InputError(path, line, "target",
                     fmt::format("unknown target '{}'", CsvLines::printable(row.target)));
  }
  const int radar = setup.radar_of(r.sensor);
  const bool radar_row = radar >= 0;
  const bool ssr = radar_row && setup.radars[static_cast<std::size_t>(radar)].reports_altitude;
  r.value = row_values(format, path, line, row, radar_row, ssr);
  if (format.earth && radar_row) {
    r.value[1] *= kDegree;
  } else if (format.earth && convert) {  // the fix on the centre's plane (DESIGN A4)
    const Eigen::Vector2d xy = setup.world.frame().plane_of(r.value[0], r.value[1]);
    r.value.head<2>() = xy;
  }
  return r;
}

void check_report_counts(const std::string& path, long last_line,
                         const model::RegistrationSetup& setup, std::span<const long> counts) {
  long rows = 0;
  for (const long n : counts) rows += n;
  if (rows == 0) throw InputError(path, last_line, "", "no data rows after the header");
  // A target with fewer reports than its motion has parameters (an aircraft
  // seen at the edge of coverage or of the recording) is determined only in
  // part: the solvers take a generalized inverse of its block (T1-T4).  One
  // without any has nothing to estimate.
  for (std::size_t j = 0; j < setup.targets.size(); ++j) {
    if (counts[j] == 0) {
      throw InputError(path, last_line, "target",
                       fmt::format("target '{}' has no report", setup.targets[j].name));
    }
  }
}

std::vector<model::Report> ReportRows::finish(long last_line) && {
  const model::RegistrationSetup& setup = *setup_;
  std::vector<model::Report>& reports = reports_;
  const std::string& path = source_;
  std::vector<long> counts(setup.targets.size(), 0);
  for (const model::Report& r : reports) ++counts[static_cast<std::size_t>(r.target)];
  check_report_counts(path, last_line, setup, counts);
  // In stamp, sensor and target order already (the simulator's files): no
  // sort, and no report twice.
  bool ordered = true;
  for (std::size_t k = 1; k < reports.size() && ordered; ++k) {
    ordered = model::stamp_order(reports[k - 1], reports[k]);
  }
  if (ordered) return std::move(reports_);
  // One report per (stamp, sensor, target): a repeated row would count twice
  // and shrink every sigma.
  std::vector<std::size_t> order(reports.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
  auto key = [&](std::size_t k) {
    return std::tuple(reports[k].time_s, reports[k].sensor, reports[k].target, lines_[k]);
  };
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return key(a) < key(b); });
  for (std::size_t k = 1; k < order.size(); ++k) {
    const model::Report &a = reports[order[k - 1]], &b = reports[order[k]];
    if (a.time_s == b.time_s && a.sensor == b.sensor && a.target == b.target) {
      throw InputError(path, lines_[order[k]], "time_s",
                       fmt::format("a second report of '{}' on '{}' at t = {} s (the first is on "
                                   "line {})",
                                   setup.sensor_name(b.sensor),
                                   setup.targets[static_cast<std::size_t>(b.target)].name,
                                   b.time_s, lines_[order[k - 1]]));
    }
  }
  // The order of sorted_by_stamp (a stable sort on stamp, sensor, target).
  std::vector<model::Report> sorted;
  sorted.reserve(reports.size());
  for (const std::size_t k : order) sorted.push_back(std::move(reports[k]));
  return sorted;
}

namespace {

// The table's header checked, then each data row given to `row` with its
// line number; returns the last line's number.
template <class Row>
long read_rows(const std::string& path, const model::RegistrationSetup& setup, Row&& row) {
  CsvLines lines(path);
  std::string_view line;
  if (!lines.next(line)) throw InputError(path, 1, "", "the file is empty (expected a header)");
  const Format& format = setup.world.earth ? kEarth : kPlane;
  const char* header = setup.world.earth ? kEarthReportHeader : kReportHeader;
  if (trim(line) != header) {
    throw InputError(path, 1, "header",
                     fmt::format("expected '{}'{}, found '{}'", header,
                                 setup.world.earth ? " (the sensors are in wgs84)" : "",
                                 CsvLines::printable(trim(line))));
  }
  while (lines.next(line)) {
    const long number = lines.number();
    const std::string_view text = trim(line);
    if (text.empty()) continue;
    row(number, parse_fields(format, path, number, split_fields(format, path, number, text)));
  }
  return lines.number();
}

}  // namespace

std::vector<model::Report> read_reports(const std::string& path,
                                        const model::RegistrationSetup& setup) {
  ReportRows rows(path, setup);
  const long last = read_rows(path, setup, [&](long line, const ReportRow& row) {
    rows.add(line, row);
  });
  return std::move(rows).finish(last);
}

long for_each_report(const std::string& path, const model::RegistrationSetup& setup, bool convert,
                     const std::function<void(const model::Report&)>& take) {
  const ReportRows rows(path, setup);
  return read_rows(path, setup, [&](long line, const ReportRow& row) {
    take(rows.checked(line, row, convert));
  });
}

}  // namespace biasreg::app
