// libFuzzer target: the config of `biasreg run` in both forms, loaded and
// validated as the command does (load_run_config).  Bad input
// must end in InputError; anything else is a finding.
#include <cstddef>
#include <cstdint>

#include "app/config/general_config.hpp"
#include "app/io/input_error.hpp"
#include "fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string& path = biasreg::fuzz::write_input(data, size, ".toml");
  try {
    biasreg::app::load_run_config(path);
  } catch (const biasreg::app::InputError&) {
  }
  return 0;
}
