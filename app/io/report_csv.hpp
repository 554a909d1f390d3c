// Recorded reports of the general model (`biasreg estimate --input`): header
// `time_s,sensor,target,range_m,bearing_rad,x_m,y_m`; a radar row fills
// range_m and bearing_rad and leaves x_m, y_m empty, a reference row the
// reverse; rows in any order (they are sorted by stamp, stably).  DESIGN G1, G2.
#pragma once

#include <string>
#include <vector>

#include "model/registration_setup.hpp"

namespace biasreg::app {

inline constexpr const char* kReportHeader = "time_s,sensor,target,range_m,bearing_rad,x_m,y_m";

/// Reads and checks every row against the setup's sensor and target names;
/// any problem is an InputError naming the file, line and column.
std::vector<model::Report> read_reports(const std::string& path,
                                        const model::RegistrationSetup& setup);

}  // namespace biasreg::app
