// libFuzzer target: ASTERIX data blocks (`biasreg decode`, DESIGN D1-D3).
// Any bytes must decode without a crash, a sanitizer report or an exception:
// damaged blocks are counted, never thrown.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "app/io/asterix.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::vector<biasreg::app::asterix::TargetReport> reports;
  biasreg::app::asterix::DecodeCounts counts;
  biasreg::app::asterix::decode_blocks(std::span<const std::uint8_t>(data, size), reports, counts);
  return 0;
}
