// The readers under fuzzing take a path: each input is written to one
// temporary file of this process, rewritten for every input.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace biasreg::fuzz {

/// The file's path after writing `size` bytes of `data` into it.
inline const std::string& write_input(const std::uint8_t* data, std::size_t size,
                                      const char* suffix) {
  // Never destroyed, so the exit handler that removes the file can read it.
  static const std::string& path = *[suffix] {
    std::string pattern =
        (std::filesystem::temp_directory_path() / "biasreg-fuzz-XXXXXX").string() + suffix;
    const int fd = ::mkstemps(pattern.data(), static_cast<int>(std::string(suffix).size()));
    if (fd < 0) std::abort();
    ::close(fd);
    return new std::string(pattern);
  }();
  static const bool removed_at_exit = std::atexit([] {
    std::error_code ignored;
    std::filesystem::remove(path, ignored);
  }) == 0;
  (void)removed_at_exit;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  out.close();
  if (!out) std::abort();
  return path;
}

}  // namespace biasreg::fuzz
