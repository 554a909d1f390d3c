// `biasreg decode RECORDING... [--out FILE.csv]`: the ASTERIX target reports
// of recordings (DESIGN D1-D4: raw streams of data blocks, or pcap and
// pcapng captures of UDP datagrams), one CSV row each, in the recordings'
// order, with the columns of kDecodeHeader; a cell is empty where the record
// lacks the item.  A summary goes to stderr: records per category and per
// SAC/SIC, blocks of other categories skipped, damaged blocks, SIM and TST
// reports dropped, and for a capture its packets and datagrams.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace biasreg::app {

inline constexpr const char* kDecodeHeader =
    "category,sac,sic,time_of_day_s,aircraft_address,mode_3a,track_number,flight_level,range_nm,"
    "azimuth_deg,lat_deg,lon_deg,geometric_height_ft,nacp";

struct DecodeRequest {
  std::vector<std::string> recordings;
  std::optional<std::string> out_path;  ///< stdout when not given
};

/// Returns the exit status (0; 1 when the output could not be written, an
/// existing FILE left as it was).  Throws InputError for a recording that
/// cannot be read.
int run_decode_command(const DecodeRequest& request);

}  // namespace biasreg::app
