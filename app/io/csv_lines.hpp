// Line-by-line reading of an input CSV with every input bounded: a line may
// hold at most 1 MiB (a stream such as /dev/zero cannot grow memory without
// end), a UTF-8 byte-order mark before the header is dropped, and text echoed
// in a message has its control characters (a NUL, say) shown as '?'.
#pragma once

#include <fstream>
#include <string>
#include <string_view>
#include <vector>

#include "app/io/input_error.hpp"

namespace biasreg::app {

class CsvLines {
 public:
  static constexpr std::size_t kMaxLine = 1 << 20;

  explicit CsvLines(const std::string& path) : path_(path), in_(path), buffer_(kMaxLine + 2) {
    if (!in_) throw InputError(path, 0, "", "cannot open the file");
  }
  /// The next line without its end, or false at the end of the file.
  bool next(std::string_view& line) {
    if (!in_.getline(buffer_.data(), static_cast<std::streamsize>(buffer_.size()))) {
      if (in_.eof() && in_.gcount() > 0) {
        ++number_;
        line = std::string_view(buffer_.data(), static_cast<std::size_t>(in_.gcount()));
        in_.clear(std::ios::eofbit);
        return true;
      }
      if (!in_.eof() && in_.fail() && in_.gcount() >= static_cast<std::streamsize>(kMaxLine)) {
        throw InputError(path_, number_ + 1, "", "a line longer than 1 MiB");
      }
      if (in_.bad() || (!in_.eof() && in_.fail())) {
        throw InputError(path_, number_ + 1, "", "cannot read the file (is it a folder?)");
      }
      return false;
    }
    ++number_;
    std::size_t size = static_cast<std::size_t>(in_.gcount());
    if (size > 0 && buffer_[size - 1] == '\0') --size;  // the newline getline consumed
    line = std::string_view(buffer_.data(), size);
    if (number_ == 1 && line.substr(0, 3) == "\xEF\xBB\xBF") line.remove_prefix(3);
    return true;
  }
  long number() const { return number_; }

  /// The text without surrounding blanks (spaces, tabs, a CR of CRLF files).
  static std::string_view trim(std::string_view s) {
    const auto first = s.find_first_not_of(" \t\r");
    if (first == std::string_view::npos) return {};
    const auto last = s.find_last_not_of(" \t\r");
    return s.substr(first, last - first + 1);
  }

  /// Text for a message: control characters shown as '?'.
  static std::string printable(std::string_view text) {
    std::string out(text.substr(0, 200));
    for (char& c : out) {
      if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) c = '?';
    }
    return out;
  }

 private:
  std::string path_;
  std::ifstream in_;
  std::vector<char> buffer_;
  long number_ = 0;
};

}  // namespace biasreg::app
