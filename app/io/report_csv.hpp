// Recorded reports of the general model (`biasreg estimate --input`), rows in
// any order (they are sorted by stamp, stably).
// In the plane (DESIGN G1, G2): header `time_s,sensor,target,range_m,
// bearing_rad,x_m,y_m`; a radar row fills range_m and bearing_rad and leaves
// x_m, y_m empty, a reference row the reverse.
// On the earth (DESIGN A3, A4): header `time_s,sensor,target,range_m,
// azimuth_deg,altitude_m,lat_deg,lon_deg,height_m`; a radar row fills the
// slant range, the azimuth (degrees clockwise from north) and an SSR's
// altitude (a PSR leaves it empty), a reference row the last three.
#pragma once

#include <string>
#include <vector>

#include "model/registration_setup.hpp"

namespace biasreg::app {

inline constexpr const char* kReportHeader = "time_s,sensor,target,range_m,bearing_rad,x_m,y_m";
inline constexpr const char* kEarthReportHeader =
    "time_s,sensor,target,range_m,azimuth_deg,altitude_m,lat_deg,lon_deg,height_m";

/// Reads and checks every row against the setup's sensor and target names
/// (the setup's world tells the format); any problem is an InputError naming
/// the file, line and column.
std::vector<model::Report> read_reports(const std::string& path,
                                        const model::RegistrationSetup& setup);

}  // namespace biasreg::app
