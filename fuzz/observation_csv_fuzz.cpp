// libFuzzer target: the paper model's observation CSV (`biasreg estimate
// --input`).  Bad input must end in InputError; anything else is a finding.
#include <cstddef>
#include <cstdint>

#include "app/io/input_error.hpp"
#include "app/io/observation_csv.hpp"
#include "fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string& path = biasreg::fuzz::write_input(data, size, ".csv");
  try {
    biasreg::app::read_observations(path);
  } catch (const biasreg::app::InputError&) {
  }
  return 0;
}
