// DESIGN 6: the output folder's transaction.
#include "app/io/staged_directory.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <system_error>

#include "app/io/input_error.hpp"

namespace biasreg::app {

namespace fs = std::filesystem;

namespace {

[[noreturn]] void bad_out(const std::string& message) {
  throw InputError("command line", 0, "--out", message);
}

}  // namespace

void sync_directory(const fs::path& dir, bool whole_file_system) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0 || (whole_file_system ? ::syncfs(fd) : ::fsync(fd)) != 0) {
    const int error = errno;
    if (fd >= 0) ::close(fd);
    throw std::runtime_error(
        fmt::format("cannot sync the directory '{}': {}", dir.string(), std::strerror(error)));
  }
  ::close(fd);
}

void write_text(const fs::path& path, const std::string& text) {
  auto fail = [&](int error) {
    throw std::runtime_error(
        fmt::format("cannot write '{}': {}", path.string(), std::strerror(error)));
  };
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) fail(errno);
  const char* data = text.data();
  std::size_t left = text.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, data, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      const int error = errno;
      ::close(fd);
      fail(error);
    }
    data += n;
    left -= static_cast<std::size_t>(n);
  }
  if (::close(fd) != 0) fail(errno);
}

namespace {

// True when DIR/summary.json is one biasreg wrote: a JSON object naming its
// config and seed (`{}`, or a user's own summary.json, is not).
bool holds_biasreg_summary(const fs::path& dir) {
  std::error_code error;
  const fs::path file = dir / "summary.json";
  if (!fs::is_regular_file(file, error) || fs::file_size(file, error) > (64u << 20)) return false;
  std::ifstream in(file, std::ios::binary);
  const nlohmann::json summary = nlohmann::json::parse(in, nullptr, false);
  return summary.is_object() && summary.contains("config") && summary["config"].is_string() &&
         summary.contains("seed") && summary["seed"].is_number_unsigned();
}

}  // namespace

fs::path checked_out_dir(const std::string& out_dir, bool force) {
  if (out_dir.empty()) bad_out("must not be empty");
  std::error_code error;
  // A link named as DIR would have its target replaced (another user's
  // folder, planted in a shared one): refused, never followed.
  fs::path named = fs::absolute(out_dir).lexically_normal();
  if (named.filename().empty()) named = named.parent_path();  // "link/" is the link too
  if (fs::is_symlink(named, error)) {
    bad_out(fmt::format("'{}' is a symbolic link: give the folder itself", out_dir));
  }
  // "link/.." names one folder as written and another on the disk (the
  // parent of the link's target): refused, whichever was meant.
  fs::path walked, link;
  for (const fs::path& part : fs::absolute(out_dir)) {
    if (part == ".." && !link.empty()) {
      bad_out(fmt::format("'{}' goes up ('..') after the symbolic link '{}': give the folder "
                          "itself",
                          out_dir, link.string()));
    }
    walked /= part;
    if (link.empty() && part != "." && part != ".." && fs::is_symlink(walked, error)) {
      link = walked;
    }
  }
  fs::path target = fs::weakly_canonical(fs::absolute(out_dir), error);
  if (error) bad_out(fmt::format("cannot resolve '{}': {}", out_dir, error.message()));
  if (target.filename().empty()) target = target.parent_path();
  const std::string name = target.filename().string();
  if (name.empty() || name == "." || name == ".." || target == target.root_path()) {
    bad_out(fmt::format("'{}' cannot be replaced by the results", out_dir));
  }
  const fs::path cwd = fs::weakly_canonical(fs::current_path(), error);
  for (fs::path p = cwd; !p.empty(); p = p.parent_path()) {
    if (p == target) {
      bad_out(fmt::format("'{}' is the working directory or holds it", out_dir));
    }
    if (p == p.parent_path()) break;
  }
  if (name.size() > 200) bad_out("the folder name is longer than 200 characters");
  if (fs::exists(target, error) && !fs::is_directory(target, error)) {
    bad_out(fmt::format("'{}' exists and is not a directory", out_dir));
  }
  if (!force && fs::is_directory(target, error) && !fs::is_empty(target, error) &&
      !holds_biasreg_summary(target)) {
    bad_out(
        fmt::format("'{}' holds files that are not a biasreg output; give --force to "
                    "replace it anyway",
                    out_dir));
  }
  return target;
}

void check_outside(const fs::path& target, const std::string& out_dir, const std::string& file,
                   const std::string& what) {
  std::error_code error;
  const fs::path canonical = fs::weakly_canonical(fs::absolute(file), error);
  for (fs::path p = canonical.parent_path(); !error && !p.empty(); p = p.parent_path()) {
    if (p == target) {
      bad_out(fmt::format("{} '{}' is inside --out '{}', which the run replaces", what, file,
                          out_dir));
    }
    if (p == p.parent_path()) break;
  }
}

StagedDirectory::StagedDirectory(const fs::path& target) : target_(target) {
  staging_ = target_.parent_path() /
             fmt::format(".{}.partial-{}", target_.filename().string(), ::getpid());
  try {
    for (fs::path p = target_.parent_path(); !fs::exists(p); p = p.parent_path()) {
      created_ = p;  // the outermost folder this run makes
    }
    fs::create_directories(target_.parent_path());
    fs::remove_all(staging_);  // a link planted in its name goes, never its target
    if (!fs::create_directory(staging_)) {  // planted again in between: not written through
      throw fs::filesystem_error("it appeared while being made", staging_,
                                 std::make_error_code(std::errc::file_exists));
    }
  } catch (const fs::filesystem_error& e) {
    remove_created();
    bad_out(fmt::format("cannot create '{}': {}", target_.string(), e.code().message()));
  }
}

StagedDirectory::~StagedDirectory() {
  if (committed_) return;
  std::error_code ignored;
  fs::remove_all(staging_, ignored);
  remove_created();
}

bool StagedDirectory::commit() {
  sync_directory(staging_, true);  // every file and name durable before the exchange
  if (fs::exists(target_)) {
    // A reader sees the old DIR or the new one, never neither.
    if (::renameat2(AT_FDCWD, staging_.c_str(), AT_FDCWD, target_.c_str(), RENAME_EXCHANGE) !=
        0) {
      throw std::runtime_error(
          fmt::format("cannot replace '{}': {}", target_.string(), std::strerror(errno)));
    }
    committed_ = true;
    sync_directory(target_.parent_path());
    std::error_code error;
    fs::remove_all(staging_, error);  // now the old DIR
    if (error || fs::exists(staging_)) {
      std::fprintf(stderr,
                   "biasreg: error: the results are in '%s', but the old folder could "
                   "not be removed: '%s' (%s)\n",
                   target_.c_str(), staging_.c_str(), error.message().c_str());
      return false;
    }
    return true;
  }
  fs::rename(staging_, target_);
  committed_ = true;
  sync_directory(target_.parent_path());
  return true;
}

void StagedDirectory::remove_created() {
  std::error_code ignored;
  if (!created_.empty()) fs::remove_all(created_, ignored);
}

}  // namespace biasreg::app
