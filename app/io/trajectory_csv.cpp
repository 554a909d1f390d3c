// docs/DESIGN.md T6.
#include "app/io/trajectory_csv.hpp"

#include <fmt/format.h>

#include <array>
#include <charconv>
#include <cmath>

#include "app/io/csv_lines.hpp"
#include "app/io/input_error.hpp"

namespace biasreg::app {
namespace {

constexpr std::array<const char*, 4> kColumns = {"time_s", "lat_deg", "lon_deg", "altitude_ft"};

std::vector<std::string_view> cells_of(std::string_view line) {
  std::vector<std::string_view> cells;
  for (std::size_t start = 0;;) {
    const std::size_t comma = line.find(',', start);
    cells.push_back(CsvLines::trim(line.substr(start, comma - start)));
    if (comma == std::string_view::npos) return cells;
    start = comma + 1;
  }
}

}  // namespace

std::vector<TrajectoryFix> read_trajectory_csv(const std::string& path) {
  CsvLines lines(path);
  std::string_view line;
  if (!lines.next(line)) throw InputError(path, 1, "", "empty: expected a header line");
  std::array<std::size_t, 4> at{};
  {
    const std::vector<std::string_view> header = cells_of(line);
    for (std::size_t c = 0; c < kColumns.size(); ++c) {
      std::size_t found = header.size();
      for (std::size_t k = 0; k < header.size(); ++k) {
        if (header[k] == kColumns[c]) found = k;
      }
      if (found == header.size()) {
        throw InputError(path, 1, kColumns[c],
                         "missing column (needs time_s, lat_deg, lon_deg, altitude_ft)");
      }
      at[c] = found;
    }
  }
  std::vector<TrajectoryFix> fixes;
  while (lines.next(line)) {
    if (CsvLines::trim(line).empty()) continue;
    const std::vector<std::string_view> cells = cells_of(line);
    std::array<double, 4> v{};
    for (std::size_t c = 0; c < kColumns.size(); ++c) {
      if (at[c] >= cells.size()) {
        throw InputError(path, lines.number(), kColumns[c], "missing value (too few columns)");
      }
      const std::string_view text = cells[at[c]];
      const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), v[c]);
      if (error != std::errc() || end != text.data() + text.size() || !std::isfinite(v[c])) {
        throw InputError(path, lines.number(), kColumns[c],
                         fmt::format("expected a finite number, found '{}'",
                                     CsvLines::printable(text)));
      }
    }
    if (!(std::abs(v[1]) <= 90.0)) {
      throw InputError(path, lines.number(), "lat_deg", "must be in [-90, 90] degrees");
    }
    if (!(std::abs(v[2]) <= 180.0)) {
      throw InputError(path, lines.number(), "lon_deg", "must be in [-180, 180] degrees");
    }
    if (!(v[3] >= -3000.0 && v[3] <= 3e5)) {
      throw InputError(path, lines.number(), "altitude_ft", "must be in [-3000, 300000] ft");
    }
    if (!(std::abs(v[0]) <= 1e9)) {
      throw InputError(path, lines.number(), "time_s", "must be within 1e9 s");
    }
    if (!fixes.empty() && !(v[0] >= fixes.back().time_s + 1e-3)) {
      throw InputError(path, lines.number(), "time_s",
                       fmt::format("must increase by 1 ms or more (the row before is at {} s)",
                                   fixes.back().time_s));
    }
    fixes.push_back({v[0], v[1], v[2], v[3]});
  }
  if (fixes.size() < 2) throw InputError(path, lines.number(), "", "needs two rows or more");
  return fixes;
}

}  // namespace biasreg::app
