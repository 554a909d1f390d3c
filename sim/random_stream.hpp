// Counter-based random streams for reproducible parallel Monte Carlo.  DESIGN 5.
//
// Each (seed, scenario, trial) owns its own Philox4x64-10 stream (Random123), so a
// trial's numbers depend neither on the thread that runs it nor on the schedule.
// The uniform and normal transforms are written here (random_stream.cpp), not
// taken from <random>, so the streams are the same with every compiler and
// standard library.
#pragma once

#include <Random123/philox.h>

#include <cstddef>
#include <cstdint>
#include <span>

namespace biasreg::sim {

class RandomStream {
 public:
  /// The noise's domain tag: "biasreg".
  static constexpr std::uint64_t kNoiseDomain = 0x62696173726567ULL;
  /// The outliers' (DESIGN D6): "outlier", a stream independent of the noise,
  /// so that a world without outliers draws the same noise as before.
  static constexpr std::uint64_t kOutlierDomain = 0x6f75746c696572ULL;
  /// The missed plots' (docs/DESIGN.md T3): "detect".
  static constexpr std::uint64_t kDetectionDomain = 0x646574656374ULL;
  /// The drawn traffic's (docs/DESIGN.md T7): "traffic", keyed by the
  /// traffic's own seed, not the run's.
  static constexpr std::uint64_t kTrafficDomain = 0x74726166666963ULL;

  RandomStream(std::uint64_t seed, std::uint64_t scenario, std::uint64_t trial,
               std::uint64_t domain = kNoiseDomain) {
    key_ = {{seed, domain}};  // second key word: the domain tag
    counter_ = {{0, trial, scenario, 0}};
  }

  /// Four uniforms on (0, 1] from the stream's block `block` (random access:
  /// one block per item, whatever the others draw).
  void uniforms4(std::uint64_t block, double out[4]) {
    r123::Philox4x64::ctr_type counter = counter_;
    counter[3] = block;
    const auto words = generator_(counter, key_);
    for (int i = 0; i < 4; ++i) out[i] = to_unit_interval(words[static_cast<std::size_t>(i)]);
  }

  /// Four independent N(0, 1) draws from one Philox block (two Box-Muller pairs).
  void normals4(double out[4]) { normals(std::span<double>(out, 4)); }

  /// The draws of the next out.size() / 4 blocks (a multiple of 4), the same
  /// as that many normals4 calls, with the logarithms and the sines and
  /// cosines of a batch taken together (vector_math.hpp).
  void normals(std::span<double> out);

  /// visit(k, z) for k = 0 .. count - 1, z the four draws of the k-th next
  /// block; the blocks are drawn in batches.
  template <class Visit>
  void for_each_block(std::size_t count, Visit&& visit) {
    constexpr std::size_t kBatch = 32;
    double z[4 * kBatch];
    for (std::size_t first = 0; first < count; first += kBatch) {
      const std::size_t n = count - first < kBatch ? count - first : kBatch;
      normals({z, 4 * n});
      for (std::size_t j = 0; j < n; ++j) visit(first + j, static_cast<const double*>(z + 4 * j));
    }
  }

  /// Uniform on (0, 1]: 53 random bits, never 0 so log() is finite.
  static double to_unit_interval(std::uint64_t bits) {
    return static_cast<double>((bits >> 11) + 1) * 0x1.0p-53;
  }

 private:
  r123::Philox4x64 generator_;
  r123::Philox4x64::key_type key_;
  r123::Philox4x64::ctr_type counter_;
};

}  // namespace biasreg::sim
