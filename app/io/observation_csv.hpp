// Reads recorded data for `biasreg estimate`.  DESIGN 6:
// header `time_s,range_m,bearing_rad,gps_x_m,gps_y_m`, one row per step.
// Any defect (missing file, wrong header or column count, text, NaN or inf,
// range <= 0, no rows) throws InputError naming the file, line and field.
#pragma once

#include <array>
#include <string>
#include <utility>
#include <vector>

#include "estimators/observation.hpp"

namespace biasreg::app {

inline constexpr const char* kObservationHeader = "time_s,range_m,bearing_rad,gps_x_m,gps_y_m";

std::vector<est::Observation> read_observations(const std::string& path);

/// The checks of read_observations on rows from anywhere (the Python
/// module's arrays): each row's numbers in the header's order, its line
/// naming it in messages.
class ObservationRows {
 public:
  explicit ObservationRows(std::string source) : source_(std::move(source)) {}
  /// Checks and keeps one row (time_s, range_m, bearing_rad, gps_x_m, gps_y_m).
  void add(long line, const std::array<double, 5>& values);
  /// The rows; none is bad input, named at `last_line`.
  std::vector<est::Observation> finish(long last_line) &&;

 private:
  std::string source_;
  std::vector<est::Observation> rows_;
};

}  // namespace biasreg::app
