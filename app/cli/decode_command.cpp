// DESIGN D1-D4.
#include "app/cli/decode_command.hpp"

#include <fmt/format.h>

#include <cstdint>
#include <cstdio>
#include <memory>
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

// CSV rows of target reports, formatted in place and written out in
// pieces of about a megabyte.
class CsvWriter {
 public:
  explicit CsvWriter(std::FILE* file) : file_(file) {}
  void row(const asterix::TargetReport& r) {
    auto out = std::back_inserter(buffer_);
    fmt::format_to(out, "{},{},{},", r.category, r.sac, r.sic);
    cell(r.time_of_day_s);
    if (r.aircraft_address) fmt::format_to(out, "{:06X}", *r.aircraft_address);
    buffer_.push_back(',');
    if (r.mode_3a) fmt::format_to(out, "{:04o}", *r.mode_3a);
    buffer_.push_back(',');
    cell(r.track_number);
    cell(r.flight_level);
    cell(r.range_nm);
    cell(r.azimuth_deg);
    cell(r.lat_deg);
    cell(r.lon_deg);
    cell(r.geometric_height_ft);
    if (r.nacp) fmt::format_to(out, "{}", *r.nacp);
    buffer_.push_back('\n');
    if (buffer_.size() > (1u << 20)) flush();
  }
  void text(std::string_view s) { buffer_.append(s.data(), s.data() + s.size()); }
  /// False when a write failed.
  bool flush() {
    if (buffer_.size() > 0 && std::fwrite(buffer_.data(), 1, buffer_.size(), file_) != buffer_.size()) {
      failed_ = true;
    }
    buffer_.clear();
    return !failed_;
  }

 private:
  template <class T>
  void cell(const std::optional<T>& value) {
    if (value) fmt::format_to(std::back_inserter(buffer_), "{}", *value);
    buffer_.push_back(',');
  }
  std::FILE* file_;
  fmt::memory_buffer buffer_;
  bool failed_ = false;
};

// Decodes `data` block run by block run (about a megabyte each, cut at
// block boundaries while the lengths hold) and writes each run's rows.
void decode_in_runs(std::span<const std::uint8_t> data, asterix::DecodeCounts& counts,
                    std::vector<asterix::TargetReport>& reports, CsvWriter& csv, long& rows) {
  std::size_t at = 0;
  while (at < data.size()) {
    std::size_t end = at;
    while (end - at < (1u << 20) && data.size() - end >= 3) {
      const std::size_t length = (std::size_t{data[end + 1]} << 8) | data[end + 2];
      if (length < 3 || length > data.size() - end) {
        end = data.size();  // the rest, damaged: decode_blocks counts it
        break;
      }
      end += length;
    }
    if (end == at) end = data.size();
    reports.clear();
    asterix::decode_blocks(data.subspan(at, end - at), reports, counts);
    for (const asterix::TargetReport& r : reports) csv.row(r);
    rows += static_cast<long>(reports.size());
    at = end;
  }
}

// The reports of one recording: a pcap or pcapng capture's UDP datagrams
// that are whole data blocks, or a raw stream of blocks.  Returns what the
// summary says of the capture.
std::string decode_recording(const std::string& path, asterix::DecodeCounts& counts,
                             CsvWriter& csv, long& rows) {
  std::vector<asterix::TargetReport> reports;
  std::vector<std::uint8_t> bytes = read_recording(path);
  if (!is_capture(bytes)) {
    decode_in_runs(bytes, counts, reports, csv, rows);
    return {};
  }
  bytes = {};
  CaptureCounts capture;
  long other_datagrams = 0;
  for_each_udp_datagram(
      path,
      [&](std::span<const std::uint8_t> datagram) {
        if (asterix::is_block_stream(datagram)) {
          decode_in_runs(datagram, counts, reports, csv, rows);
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
  // Rows go to a file beside --out (renamed over it at the end) or, for
  // stdout, to an anonymous one copied out at the end: bad input found in
  // a later recording leaves no partial output.
  namespace fs = std::filesystem;
  const fs::path out = request.out_path ? fs::path(*request.out_path) : fs::path();
  const fs::path temporary = request.out_path ? fs::path(out.string() + ".partial") : fs::path();
  struct Close {
    void operator()(std::FILE* f) const { std::fclose(f); }
  };
  std::unique_ptr<std::FILE, Close> file(request.out_path ? std::fopen(temporary.c_str(), "wb")
                                                          : std::tmpfile());
  const auto fail = [&] {
    file.reset();
    std::error_code ignored;
    if (request.out_path) fs::remove(temporary, ignored);
    std::cerr << "biasreg: error: cannot write "
              << (request.out_path ? out.string() : std::string("the output")) << "\n";
    return 1;
  };
  if (!file) return fail();
  std::string messages;
  try {
    CsvWriter csv(file.get());
    csv.text(kDecodeHeader);
    csv.text("\n");
    for (const std::string& path : request.recordings) {
      asterix::DecodeCounts counts;
      long rows = 0;
      const std::string capture = decode_recording(path, counts, csv, rows);
      messages += summary(path, counts, rows, capture);
    }
    if (!csv.flush() || std::fflush(file.get()) != 0) return fail();
  } catch (...) {
    file.reset();
    std::error_code ignored;
    if (request.out_path) fs::remove(temporary, ignored);
    throw;
  }
  if (request.out_path) {
    if (std::fclose(file.release()) != 0) return fail();
    std::error_code error;
    fs::rename(temporary, out, error);
    if (error) return fail();
  } else {
    std::rewind(file.get());
    char piece[1 << 16];
    std::size_t n = 0;
    while ((n = std::fread(piece, 1, sizeof piece, file.get())) > 0) {
      if (std::fwrite(piece, 1, n, stdout) != n) return fail();
    }
    if (std::fflush(stdout) != 0) return fail();
  }
  std::cerr << messages;
  return 0;
}

}  // namespace biasreg::app
