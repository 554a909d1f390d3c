// DESIGN D1-D4.
#include "app/cli/decode_command.hpp"

#include <fmt/format.h>

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <sstream>

#include "app/io/asterix.hpp"
#include "app/io/capture.hpp"
#include "app/io/input_error.hpp"

namespace biasreg::app {

namespace {

std::vector<std::uint8_t> read_recording(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, 0, "", "cannot open the recording");
  std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                                  std::istreambuf_iterator<char>());
  if (in.bad()) throw InputError(path, 0, "", "cannot read the recording");
  return bytes;
}

// The reports of one recording: a pcap or pcapng capture's UDP datagrams
// that are whole data blocks, or a raw stream of blocks.
std::string decode_recording(const std::string& path, std::vector<asterix::TargetReport>& reports,
                             asterix::DecodeCounts& counts) {
  std::vector<std::uint8_t> bytes = read_recording(path);
  if (!is_capture(bytes)) {
    asterix::decode_blocks(bytes, reports, counts);
    return {};
  }
  bytes = {};
  CaptureCounts capture;
  long other_datagrams = 0;
  for_each_udp_datagram(
      path,
      [&](std::span<const std::uint8_t> datagram) {
        if (asterix::is_block_stream(datagram)) {
          asterix::decode_blocks(datagram, reports, counts);
        } else {
          ++other_datagrams;
        }
      },
      capture);
  return fmt::format(
      "; {} packets, {} UDP datagrams ({} not ASTERIX), {} other packets, {} IP fragments, {} "
      "cut short",
      capture.packets, capture.udp_datagrams, other_datagrams, capture.other_packets,
      capture.fragments, capture.truncated);
}

template <class T>
std::string cell(const std::optional<T>& value) {
  return value ? fmt::format("{}", *value) : std::string();
}

void write_row(std::string& csv, const asterix::TargetReport& r) {
  csv += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n", r.category, r.sac, r.sic,
                     cell(r.time_of_day_s),
                     r.aircraft_address ? fmt::format("{:06X}", *r.aircraft_address) : "",
                     r.mode_3a ? fmt::format("{:04o}", *r.mode_3a) : "", cell(r.track_number),
                     cell(r.flight_level), cell(r.range_nm), cell(r.azimuth_deg), cell(r.lat_deg),
                     cell(r.lon_deg), cell(r.geometric_height_ft), cell(r.nacp));
}

std::string summary(const std::string& path, const asterix::DecodeCounts& c, long rows,
                    const std::string& capture) {
  std::string s = fmt::format("biasreg decode: {}: {} target reports{}", path, rows, capture);
  for (const auto& [category, n] : c.records) s += fmt::format("; CAT{:03} records {}", category, n);
  for (const auto& [source, n] : c.records_by_source) {
    s += fmt::format("; SAC/SIC {}/{}: {}", source.first, source.second, n);
  }
  for (const auto& [category, n] : c.skipped_blocks) {
    s += fmt::format("; CAT{:03} blocks skipped {}", category, n);
  }
  s += fmt::format("; damaged blocks {}; dropped {} simulated, {} test", c.damaged_blocks,
                   c.dropped_simulated, c.dropped_test);
  if (c.trailing_bytes > 0) s += fmt::format("; {} bytes after the last whole block", c.trailing_bytes);
  return s + "\n";
}

}  // namespace

int run_decode_command(const DecodeRequest& request) {
  std::string csv = std::string(kDecodeHeader) + "\n", messages;
  std::vector<asterix::TargetReport> reports;
  for (const std::string& path : request.recordings) {
    asterix::DecodeCounts counts;
    reports.clear();
    const std::string capture = decode_recording(path, reports, counts);
    for (const asterix::TargetReport& r : reports) write_row(csv, r);
    messages += summary(path, counts, static_cast<long>(reports.size()), capture);
  }
  if (!request.out_path) {
    std::cout << csv << std::flush;
    std::cerr << messages;
    return std::cout ? 0 : 1;
  }
  // Written beside and renamed: a failed write leaves an existing FILE as it was.
  const std::filesystem::path out(*request.out_path);
  const std::filesystem::path temporary = out.string() + ".partial";
  {
    std::ofstream file(temporary, std::ios::binary | std::ios::trunc);
    file << csv;
    file.close();
    if (!file) {
      std::error_code ignored;
      std::filesystem::remove(temporary, ignored);
      std::cerr << "biasreg: error: cannot write " << out.string() << "\n";
      return 1;
    }
  }
  std::error_code error;
  std::filesystem::rename(temporary, out, error);
  if (error) {
    std::filesystem::remove(temporary, error);
    std::cerr << "biasreg: error: cannot write " << out.string() << "\n";
    return 1;
  }
  std::cerr << messages;
  return 0;
}

}  // namespace biasreg::app
