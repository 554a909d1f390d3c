#include "app/io/input_error.hpp"

#include <fmt/format.h>

namespace biasreg::app {
namespace {

std::string describe(const std::string& file, long line, const std::string& field,
                     const std::string& message) {
  std::string where = line > 0 ? fmt::format("{}:{}", file, line) : file;
  if (!field.empty()) where += fmt::format(": field '{}'", field);
  return fmt::format("{}: {}", where, message);
}

}  // namespace

InputError::InputError(std::string file, long line, std::string field, const std::string& message)
    : std::runtime_error(describe(file, line, field, message)),
      file_(std::move(file)),
      line_(line),
      field_(std::move(field)),
      message_(message) {}

}  // namespace biasreg::app
