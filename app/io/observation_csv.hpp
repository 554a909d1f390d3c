// Reads recorded data for `biasreg estimate`.  DESIGN 6:
// header `time_s,range_m,bearing_rad,gps_x_m,gps_y_m`, one row per step.
// Any defect (missing file, wrong header or column count, text, NaN or inf,
// range <= 0, no rows) throws InputError naming the file, line and field.
#pragma once

#include <string>
#include <vector>

#include "estimators/observation.hpp"

namespace biasreg::app {

inline constexpr const char* kObservationHeader = "time_s,range_m,bearing_rad,gps_x_m,gps_y_m";

std::vector<est::Observation> read_observations(const std::string& path);

}  // namespace biasreg::app
