// Recorded reports of the general model (`biasreg estimate --input`), rows in
// any order (they are sorted by stamp, sensor and target).
// In the plane (DESIGN G1, G2): header `time_s,sensor,target,range_m,
// bearing_rad,x_m,y_m`; a radar row fills range_m and bearing_rad and leaves
// x_m, y_m empty, a reference row the reverse.
// On the earth (DESIGN A3, A4): header `time_s,sensor,target,range_m,
// azimuth_deg,altitude_m,lat_deg,lon_deg,height_m`; a radar row fills the
// slant range, the azimuth (degrees clockwise from north) and an SSR's
// altitude (a PSR leaves it empty), a reference row the last three.
#pragma once

#include <array>
#include <functional>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <unordered_map>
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

/// The same reading and checks of each row, each report given to `take` in
/// the file's order and not kept; returns the last line's number.  With
/// `convert` false a fix on the earth keeps its latitude and longitude (a
/// pass that only looks at stamps, sensors and targets).
long for_each_report(const std::string& path, const model::RegistrationSetup& setup, bool convert,
                     const std::function<void(const model::Report&)>& take);

/// read_reports's checks of a whole table from each target's report count:
/// a row at all, and a report of every target.
void check_report_counts(const std::string& path, long last_line,
                         const model::RegistrationSetup& setup, std::span<const long> counts);

/// What a setup takes from its reports, fed in stamp order: each radar's
/// scan period where SENSORS.toml leaves it out, the median interval between
/// its successive reports of the same target to the microsecond (1 s without
/// any); and the targets each reference reports, in the order first
/// reported.  It keeps a stamp per radar and target and each distinct
/// interval once, not the reports.
class SetupFromReports {
 public:
  explicit SetupFromReports(const model::RegistrationSetup& setup);
  void add(const model::Report& report);
  /// Fills in the setup (the one given, or a copy of it).
  void apply(model::RegistrationSetup& setup) const;

 private:
  static constexpr double kTicksPerSecond = 1e6;  // the intervals' resolution
  const model::RegistrationSetup* setup_;
  std::vector<double> last_;                          // radar-major; -inf: none yet
  std::vector<std::map<long long, long>> intervals_;  // per radar: each interval's count
  std::vector<std::vector<bool>> seen_;               // per reference and target
  std::vector<std::vector<int>> reported_;            // per reference
};

/// One row of the report table: after time, sensor and target, the
/// header's value columns in order (4 in the plane, 6 on the earth), each
/// as a number (NaN: empty) or, from a CSV, as its text, read as a number
/// when the row's check comes to it (so each defect is named as it is met).
struct ReportRow {
  double time_s = 0.0;
  std::string_view sensor, target;
  std::array<double, 6> values{};
  std::array<std::string_view, 6> text{};  ///< a CSV's fields; empty: `values` holds it
  bool from_text = false;                  ///< the row is a CSV's
};

/// The checks of read_reports on rows from anywhere (the Python module's
/// arrays), `source` and each row's line naming them in messages.
class ReportRows {
 public:
  ReportRows(std::string source, const model::RegistrationSetup& setup);
  /// Checks one row against the setup's sensors and targets and keeps it.
  void add(long line, const ReportRow& row);
  /// The report of one row, checked, not kept (`convert`: for_each_report).
  model::Report checked(long line, const ReportRow& row, bool convert = true) const;
  /// Every report, in model::sorted_by_stamp's order; refused: no row, a
  /// target without any, and a second report of a sensor on a target at one
  /// stamp.
  std::vector<model::Report> finish(long last_line) &&;

 private:
  std::string source_;
  const model::RegistrationSetup* setup_;
  // The sensors' indices (RegistrationSetup's: a radar's name before a
  // reference's) and the targets', the first of a name, looked up per row.
  std::unordered_map<std::string_view, int> sensors_, targets_;
  std::vector<model::Report> reports_;
  std::vector<long> lines_;  ///< each report's line, for messages
};

}  // namespace biasreg::app
