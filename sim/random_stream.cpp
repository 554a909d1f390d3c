// DESIGN 5: the Box-Muller transform of a stream's blocks.
#include "sim/random_stream.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstddef>
#include <numbers>

#include "sim/vector_math.hpp"

namespace biasreg::sim {

// Each block's words (a, b) and (c, d) make two pairs: with radius
// sqrt(-2 log U(a)) and angle 2 pi U(b), the draws radius (cos, sin)(angle).
void RandomStream::normals(std::span<double> out) {
  assert(out.size() % 4 == 0);
  constexpr std::size_t kPairs = 64;  // a batch: 32 blocks
  double uniform[kPairs], angle[kPairs], log_uniform[kPairs], sine[kPairs], cosine[kPairs];
  for (std::size_t done = 0; done < out.size();) {
    const std::size_t pairs = std::min(kPairs, (out.size() - done) / 2);
    for (std::size_t p = 0; p < pairs; p += 2) {
      const auto block = generator_(counter_, key_);
      ++counter_[0];
      uniform[p] = to_unit_interval(block[0]);
      angle[p] = 2.0 * std::numbers::pi * to_unit_interval(block[1]);
      uniform[p + 1] = to_unit_interval(block[2]);
      angle[p + 1] = 2.0 * std::numbers::pi * to_unit_interval(block[3]);
    }
    log_each({uniform, pairs}, {log_uniform, pairs});
    sincos_each({angle, pairs}, {sine, pairs}, {cosine, pairs});
    for (std::size_t p = 0; p < pairs; ++p) {
      const double radius = std::sqrt(-2.0 * log_uniform[p]);
      out[done + 2 * p] = radius * cosine[p];
      out[done + 2 * p + 1] = radius * sine[p];
    }
    done += 2 * pairs;
  }
}

}  // namespace biasreg::sim
