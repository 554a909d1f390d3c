// An exclusive lock held on a file beside what a run writes, so that a second
// run writing the same thing is refused, never interleaved; and the removal of
// what runs that were killed left beside it.
#pragma once

#include <fcntl.h>
#include <fmt/format.h>
#include <signal.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <string>

#include "app/io/input_error.hpp"

namespace biasreg::app {

class FileLock {
 public:
  /// Locks `path` (created; removed on release).  Throws InputError on
  /// `field` of the command line with `busy` when another process holds it.
  FileLock(std::filesystem::path path, const std::string& field, const std::string& busy)
      : path_(std::move(path)) {
    // Never through a link planted in its name (it would create or lock the
    // link's target): O_NOFOLLOW refuses one.
    fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_NOFOLLOW | O_CLOEXEC, 0644);
    if (fd_ < 0) {
      throw InputError(
          "command line", 0, field,
          fmt::format("cannot create the lock '{}': {}", path_.string(), std::strerror(errno)));
    }
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      ::close(fd_);
      fd_ = -1;
      throw InputError("command line", 0, field, busy);
    }
  }
  ~FileLock() {
    if (fd_ < 0) return;
    ::unlink(path_.c_str());  // still holding the lock
    ::close(fd_);
  }
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;

 private:
  std::filesystem::path path_;
  int fd_ = -1;
};

/// Removes `PREFIX<pid>` entries in `folder` whose process no longer exists:
/// what a run killed while writing left (call it holding the lock).
inline void remove_leftovers(const std::filesystem::path& folder, const std::string& prefix) {
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator(folder, error)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind(prefix, 0) != 0) continue;
    const std::string digits = name.substr(prefix.size());
    if (digits.empty() || digits.find_first_not_of("0123456789") != std::string::npos ||
        digits.size() > 9) {
      continue;
    }
    const pid_t pid = static_cast<pid_t>(std::stol(digits));
    if (pid == ::getpid() || ::kill(pid, 0) == 0 || errno != ESRCH) continue;
    std::error_code ignored;
    std::filesystem::remove_all(entry.path(), ignored);
  }
}

}  // namespace biasreg::app
