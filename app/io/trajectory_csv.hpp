// A recorded flight path for `motion = "replay"` (docs/DESIGN.md T6): a CSV
// with a header naming at least time_s, lat_deg, lon_deg and altitude_ft, in
// any order (other columns are ignored), times increasing.
#pragma once

#include <string>
#include <vector>

namespace biasreg::app {

struct TrajectoryFix {
  double time_s;
  double lat_deg;
  double lon_deg;
  double altitude_ft;
};

/// Throws InputError (file, line, column) for a missing column, a value that
/// is not a finite number or out of range, times that do not increase, or
/// fewer than two rows.
std::vector<TrajectoryFix> read_trajectory_csv(const std::string& path);

}  // namespace biasreg::app
