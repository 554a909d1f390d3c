// DESIGN D1-D4.
#include "app/cli/decode_command.hpp"

#include <fmt/format.h>

#include <sys/stat.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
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
    if (r.sac >= 0) {
      fmt::format_to(out, "{},{},{},", r.category, r.sac, r.sic);
    } else {
      fmt::format_to(out, "{},,,", r.category);
    }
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

namespace fs = std::filesystem;

// --out checked before any work, resolved through a link to what it names.
fs::path checked_out(const DecodeRequest& request) {
  if (request.out_path->empty()) throw InputError("command line", 0, "--out", "an empty name");
  fs::path out = *request.out_path;
  std::error_code error;
  if (fs::is_symlink(out, error)) out = fs::weakly_canonical(out, error);  // write its target
  const fs::file_status status = fs::status(out, error);
  if (fs::exists(status) && !fs::is_regular_file(status)) {
    throw InputError("command line", 0, "--out",
                     fmt::format("'{}' exists and is not a regular file", out.string()));
  }
  for (const std::string& recording : request.recordings) {
    if (fs::exists(status) && fs::equivalent(out, recording, error)) {
      throw InputError("command line", 0, "--out",
                       fmt::format("'{}' is also a recording to decode", recording));
    }
  }
  return out;
}

struct CloseFile {
  void operator()(std::FILE* f) const { std::fclose(f); }
};
using File = std::unique_ptr<std::FILE, CloseFile>;

// A fresh file beside `out` (its name in `temporary`), made as fopen would
// make it (not mkstemp's 0600); null when it cannot be made.
File partial_beside(const fs::path& out, fs::path& temporary) {
  std::string name = out.string() + ".partial-XXXXXX";
  const int descriptor = ::mkstemp(name.data());
  if (descriptor < 0) return nullptr;
  const mode_t mask = ::umask(0);
  ::umask(mask);
  ::fchmod(descriptor, 0666 & ~mask);
  temporary = name;
  File file(::fdopen(descriptor, "wb"));
  if (!file) ::close(descriptor);
  return file;
}

// Every recording's rows into `file`; its summaries returned for stderr.
std::string decode_into(const DecodeRequest& request, std::FILE* file, bool& written) {
  std::string messages;
  CsvWriter csv(file);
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
  written = csv.flush() && std::fflush(file) == 0;
  return messages;
}

// The anonymous file's rows to stdout.
bool copy_to_stdout(std::FILE* file) {
  std::rewind(file);
  char piece[1 << 16];
  std::size_t n = 0;
  while ((n = std::fread(piece, 1, sizeof piece, file)) > 0) {
    if (std::fwrite(piece, 1, n, stdout) != n) return false;
  }
  return std::fflush(stdout) == 0;
}

}  // namespace

int run_decode_command(const DecodeRequest& request) {
  // Rows go to a fresh file beside --out (renamed over it at the end) or,
  // for stdout, to an anonymous one copied out at the end: bad input found
  // in a later recording leaves no partial output.
  const fs::path out = request.out_path ? checked_out(request) : fs::path();
  fs::path temporary;
  File file = request.out_path ? partial_beside(out, temporary) : File(std::tmpfile());
  const auto discard = [&] {
    file.reset();
    std::error_code ignored;
    if (!temporary.empty()) fs::remove(temporary, ignored);
  };
  const auto fail = [&] {
    discard();
    std::cerr << "biasreg: error: cannot write "
              << (request.out_path ? out.string() : std::string("the output")) << "\n";
    return 1;
  };
  if (!file) return fail();
  std::string messages;
  try {
    bool written = false;
    messages = decode_into(request, file.get(), written);
    if (!written) return fail();
  } catch (...) {
    discard();
    throw;
  }
  if (request.out_path) {
    if (std::fclose(file.release()) != 0) return fail();
    std::error_code error;
    fs::rename(temporary, out, error);
    if (error) return fail();
  } else if (!copy_to_stdout(file.get())) {
    return fail();
  }
  std::cerr << messages;
  return 0;
}

}  // namespace biasreg::app
