// ASTERIX recordings (DESIGN D4, D5): a raw stream of data blocks (.ast,
// .raw) or a pcap / pcapng capture of UDP datagrams, decoded run by run;
// and their target reports as the general model's reports, plots and fixes
// paired by aircraft address.
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "app/io/asterix.hpp"
#include "app/io/capture.hpp"
#include "model/registration_setup.hpp"

namespace biasreg::app {

/// What a recording held besides its reports.
struct RecordingCounts {
  asterix::DecodeCounts decode;
  bool capture = false;
  CaptureCounts packets;      ///< a capture's
  long other_datagrams = 0;   ///< UDP datagrams that are not whole data blocks
  /// One line: records per category and SAC/SIC, blocks skipped, damaged,
  /// SIM and TST dropped, and a capture's packets.
  std::string summary(const std::string& path, long reports) const;
};

/// Whether the file at `path` is a recording rather than a CSV of reports:
/// a capture, or anything that does not start with the CSV's `time_s`.
bool is_recording(const std::string& path);

/// Decodes the recording at `path`, handing its target reports over in runs
/// of about a megabyte of blocks each.  Throws InputError when the file
/// cannot be read or a capture is damaged.
void for_each_report_run(const std::string& path,
                         const std::function<void(std::span<const asterix::TargetReport>)>& run,
                         RecordingCounts& counts);

/// DESIGN D5: what the association made of a recording.
struct Association {
  long plots = 0, fixes = 0;  ///< CAT048 and CAT021 reports read
  long used_plots = 0, used_fixes = 0;
  long unknown_source = 0;     ///< a SAC/SIC the sensors file does not map
  long without_address = 0;    ///< no aircraft address (PSR plots, say): not associated
  long unknown_address = 0;    ///< an address no [[target]] has
  long without_time = 0;       ///< no time of day
  long without_position = 0;   ///< a plot without I048/040, a fix without a position
  long without_altitude = 0;   ///< an SSR plot without a valid flight level
  long without_height = 0;     ///< a fix without I021/140
  long without_sigma = 0;      ///< a fix without a NACp, its reference without sigma_m
  int midnights = 0;           ///< times of day that went on into the next day
  double time_origin_s = 0.0;  ///< the time of day of stamp 0 (the first report's)
};

/// DESIGN D5: the recording's plots and fixes as reports of `setup` (on the
/// earth; every radar and reference with its sac_sic, every target with its
/// address).  A plot is its radar's slant range (NM), azimuth and, for an
/// SSR, its flight level taken as the altitude (100 ft each); a fix is its
/// position on the centre's plane and its geometric height, with the sigma
/// of its NACp (D3): a reference's fixes of one NACp become a reference of
/// their own, `NAME/nacpN`, appended to `setup` with that sigma (fixes
/// without one keep sigma_m).  Times of day go on across midnight; stamps
/// count from the first report's.  Throws InputError naming `sensors_path`
/// for a setup that does not map a sensor or target, or a radar with
/// estimated biases that none of the recording's plots reaches.
std::vector<model::Report> read_recording_reports(const std::string& path,
                                                  const std::string& sensors_path,
                                                  model::RegistrationSetup& setup,
                                                  Association& association,
                                                  RecordingCounts& counts);

}  // namespace biasreg::app
