// DESIGN 5 (checkpoints).
#include "app/run/checkpoint.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "app/io/input_error.hpp"
#include "sim/vector_math.hpp"

#ifndef BIASREG_VERSION
#define BIASREG_VERSION "unknown"
#endif

namespace biasreg::app {
namespace {

constexpr const char* kMagic = "biasreg checkpoint 1";

// The vector math path of the draws (sim/vector_math.hpp): its kernels differ
// in their last bits, so blocks of one path may not be merged with another's.
std::string_view math() { return sim::to_string(sim::vector_math_in_use()); }

// FNV-1a, 64 bits: a fingerprint against accidents, not against tampering.
std::uint64_t fnv1a(const void* data, std::size_t size,
                    std::uint64_t hash = 14695981039346656037ull) {
  const auto* bytes = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < size; ++i) {
    hash ^= bytes[i];
    hash *= 1099511628211ull;
  }
  return hash;
}

std::string hex(std::uint64_t value) { return fmt::format("{:016x}", value); }

// Writes all of `text`, then syncs; false with errno on failure.
bool write_all(int fd, const char* data, std::size_t size) {
  while (size > 0) {
    const ssize_t n = ::write(fd, data, size);
    if (n < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    data += n;
    size -= static_cast<std::size_t>(n);
  }
  return ::fsync(fd) == 0;
}

// A checkpoint written by another build (whose numbers may differ in their
// last bits) is refused.
std::string program_hash() { return hex(program_file_hash()); }

}  // namespace

std::uint64_t program_file_hash() {
  std::ifstream in("/proc/self/exe", std::ios::binary);
  std::vector<char> chunk(std::size_t{1} << 20);
  std::uint64_t hash = 14695981039346656037ull;
  while (in) {
    in.read(chunk.data(), static_cast<std::streamsize>(chunk.size()));
    hash = fnv1a(chunk.data(), static_cast<std::size_t>(in.gcount()), hash);
  }
  return hash;
}

Checkpoint::Checkpoint(std::string path, RunIdentity identity, double interval_s)
    : path_(std::move(path)),
      identity_(std::move(identity)),
      program_(program_hash()),
      interval_(std::chrono::duration_cast<std::chrono::steady_clock::duration>(
          std::chrono::duration<double>(interval_s))),
      last_(std::chrono::steady_clock::now()) {
  namespace fs = std::filesystem;
  std::error_code error;
  const fs::path file = fs::absolute(path_, error);
  if (fs::exists(file, error) && !fs::is_regular_file(file, error)) {
    throw InputError(path_, 0, "--checkpoint", "is not a regular file (a folder?)");
  }
  lock_ = std::make_unique<FileLock>(
      fs::path(file.string() + ".lock"), "--checkpoint",
      fmt::format("another biasreg run is using the checkpoint '{}'", path_));
  remove_leftovers(file.parent_path(), file.filename().string() + ".partial-");
  // A save must be possible: write and remove a file where the saves go.
  const std::string probe = fmt::format("{}.partial-{}", file.string(), ::getpid());
  ::unlink(probe.c_str());  // a name planted there (a link) goes, never its target
  const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0600);
  if (fd < 0) {
    throw InputError(path_, 0, "--checkpoint",
                     fmt::format("cannot be written: {}", std::strerror(errno)));
  }
  ::close(fd);
  ::unlink(probe.c_str());
}

std::string Checkpoint::header(std::size_t merged) const {
  return fmt::format(
      "{}\nversion {}\nbuild {}\nmath {}\nconfig {}\ntrials {}\nseed {}\nfingerprint {}\n"
      "merged {} of {}\nvalues {}\n",
      kMagic, BIASREG_VERSION, program_, math(), identity_.config_path, identity_.trials,
      identity_.seed, fingerprint_, merged, identity_.blocks, identity_.values);
}

namespace {

// "key value" lines of a checkpoint's header, by key.
std::map<std::string, std::string> header_fields(const std::string& header) {
  std::map<std::string, std::string> fields;
  std::istringstream lines(header);
  for (std::string line; std::getline(lines, line);) {
    const std::size_t space = line.find(' ');
    if (space != std::string::npos) fields[line.substr(0, space)] = line.substr(space + 1);
  }
  return fields;
}

std::string whole_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw InputError(path, 0, "--checkpoint",
                     fmt::format("cannot be read: {}", std::strerror(errno)));
  }
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

}  // namespace

std::size_t Checkpoint::resume(BlockedRun& run) {
  std::vector<double> totals;
  run.save(totals);
  identity_.blocks = run.blocks();
  identity_.values = totals.size();
  {
    const std::string id =
        fmt::format("{}\n{}\n{}\n{}\n{}\n{}\n{}\n", BIASREG_VERSION, program_, math(),
                    identity_.trials, identity_.seed, identity_.blocks, identity_.values);
    fingerprint_ = hex(fnv1a(identity_.config_text.data(), identity_.config_text.size(),
                             fnv1a(id.data(), id.size())));
  }
  last_ = std::chrono::steady_clock::now();
  std::error_code error;
  if (!std::filesystem::exists(path_, error)) return 0;

  const auto damaged = [&](const std::string& why) {
    return InputError(path_, 0, "--checkpoint",
                      fmt::format("is not a whole biasreg checkpoint ({}); remove it to start "
                                  "the run again",
                                  why));
  };
  const std::string bytes = whole_file(path_);
  const std::size_t end = bytes.find("\n\n");
  if (bytes.rfind(kMagic, 0) != 0) {
    throw InputError(path_, 0, "--checkpoint",
                     "is not a biasreg checkpoint (it does not begin with the checkpoint "
                     "header); give another --checkpoint");
  }
  if (end == std::string::npos) throw damaged("its header is cut short");
  std::map<std::string, std::string> fields = header_fields(bytes.substr(0, end + 1));
  for (const char* key :
       {"version", "build", "math", "config", "trials", "seed", "fingerprint", "merged",
        "values"}) {
    if (fields[key].empty()) throw damaged(fmt::format("no '{}' in its header", key));
  }
  if (fields["fingerprint"] != fingerprint_) {
    throw InputError(
        path_, 0, "--checkpoint",
        fmt::format("is a checkpoint of another run (written by biasreg {} build {} with {} "
                    "vector math for '{}', trials {}, seed {}; this is biasreg {} build {} with "
                    "{} vector math for '{}', trials {}, seed {}; or the config's text "
                    "differs); give another --checkpoint, or remove it to start afresh",
                    fields["version"], fields["build"], fields["math"], fields["config"],
                    fields["trials"], fields["seed"], BIASREG_VERSION, program_, math(),
                    identity_.config_path, identity_.trials, identity_.seed));
  }
  std::size_t merged = 0, blocks = 0, values = 0;
  if (std::sscanf(fields["merged"].c_str(), "%zu of %zu", &merged, &blocks) != 2 ||
      std::sscanf(fields["values"].c_str(), "%zu", &values) != 1 || blocks != identity_.blocks ||
      merged > blocks || values != identity_.values) {
    throw damaged("its block counts do not match the run");
  }
  const std::size_t payload = end + 2;
  if (bytes.size() != payload + values * sizeof(double) + 17) throw damaged("truncated");
  std::memcpy(totals.data(), bytes.data() + payload, values * sizeof(double));
  const std::string sum = bytes.substr(payload + values * sizeof(double), 16);
  if (sum != hex(fnv1a(bytes.data(), payload + values * sizeof(double)))) {
    throw damaged("its checksum does not match");
  }
  run.restore(totals);
  return merged;
}

void Checkpoint::save(const BlockedRun& run, std::size_t merged, bool now) {
  const auto time = std::chrono::steady_clock::now();
  if (!now && time - last_ < interval_) return;
  last_ = time;
  std::vector<double> totals;
  run.save(totals);
  std::string bytes = header(merged) + "\n";
  bytes.append(reinterpret_cast<const char*>(totals.data()), totals.size() * sizeof(double));
  bytes += hex(fnv1a(bytes.data(), bytes.size())) + "\n";

  // A fresh file of this process's own: a link planted in its name is
  // removed, not followed, and one planted again in between makes the open
  // fail (O_EXCL) rather than write through it.
  const std::string temporary = fmt::format("{}.partial-{}", path_, ::getpid());
  ::unlink(temporary.c_str());
  const int fd =
      ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
  bool ok = fd >= 0 && write_all(fd, bytes.data(), bytes.size());
  int error = ok ? 0 : errno;
  if (fd >= 0 && ::close(fd) != 0 && ok) {
    ok = false;
    error = errno;
  }
  if (ok && std::rename(temporary.c_str(), path_.c_str()) != 0) {
    ok = false;
    error = errno;
  }
  if (ok) {  // the new name durable
    const std::filesystem::path dir = std::filesystem::absolute(path_).parent_path();
    const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (dfd >= 0) {
      ::fsync(dfd);
      ::close(dfd);
    }
    return;
  }
  ::unlink(temporary.c_str());
  if (!warned_) {
    std::fprintf(stderr,
                 "\nbiasreg: warning: cannot save the checkpoint '%s': %s (the run goes on)\n",
                 path_.c_str(), std::strerror(error));
    warned_ = true;
  }
}

}  // namespace biasreg::app
