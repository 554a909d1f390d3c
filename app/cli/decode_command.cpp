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

#include "app/io/input_error.hpp"
#include "app/io/recording.hpp"

namespace biasreg::app {

namespace {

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
      RecordingCounts counts;
      long rows = 0;
      for_each_report_run(
          path,
          [&](std::span<const asterix::TargetReport> run) {
            for (const asterix::TargetReport& r : run) csv.row(r);
            rows += static_cast<long>(run.size());
          },
          counts);
      messages += "biasreg decode: " + counts.summary(path, rows) + "\n";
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
