// The one error type for bad input: names the file, the line and the field, so
// the command can print one clear message and exit with status 2.  DESIGN 6.
#pragma once

#include <stdexcept>
#include <string>

namespace biasreg::app {

/// The exit status of a command refused for bad input.
inline constexpr int kBadInputStatus = 2;

class InputError : public std::runtime_error {
 public:
  /// line 0 means "the file as a whole" (missing, unreadable, empty).
  InputError(std::string file, long line, std::string field, const std::string& message);
  const std::string& file() const { return file_; }
  long line() const { return line_; }
  const std::string& field() const { return field_; }
  /// The message without the file, line and field.
  const std::string& message() const { return message_; }

 private:
  std::string file_;
  long line_;
  std::string field_;
  std::string message_;
};

}  // namespace biasreg::app
