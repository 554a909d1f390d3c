// libFuzzer target: the config of `biasreg run` in both forms, told apart as
// the command does (is_general_form), then loaded and validated.  Bad input
// must end in InputError; anything else is a finding.
#include <cstddef>
#include <cstdint>

#include "app/config/general_config.hpp"
#include "app/config/run_config.hpp"
#include "app/io/input_error.hpp"
#include "fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string& path = biasreg::fuzz::write_input(data, size, ".toml");
  try {
    if (biasreg::app::is_general_form(path)) {
      biasreg::app::load_general_config(path);
    } else {
      biasreg::app::load_config(path);
    }
  } catch (const biasreg::app::InputError&) {
  }
  return 0;
}
