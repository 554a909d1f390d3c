// libFuzzer target: the sensors config of `biasreg estimate --config`.  Bad
// input must end in InputError; anything else is a finding.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "app/config/general_config.hpp"
#include "app/io/input_error.hpp"
#include "fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string& path = biasreg::fuzz::write_input(data, size, ".toml");
  try {
    std::vector<long> lines;
    biasreg::app::load_sensors_config(path, lines);
  } catch (const biasreg::app::InputError&) {
  }
  return 0;
}
