// Counter-based random streams for reproducible parallel Monte Carlo.  DESIGN 5.
//
// Each (seed, scenario, trial) owns its own Philox4x64-10 stream (Random123), so a
// trial's numbers depend neither on the thread that runs it nor on the schedule.
// The uniform and normal transforms are written here, not taken from <random>,
// so the streams are the same with every compiler and standard library.
#pragma once

#include <Random123/philox.h>

#include <cmath>
#include <cstdint>
#include <numbers>

namespace biasreg::sim {

class RandomStream {
 public:
  RandomStream(std::uint64_t seed, std::uint64_t scenario, std::uint64_t trial) {
    key_ = {{seed, 0x62696173726567ULL}};  // second key word: "biasreg", a domain tag
    counter_ = {{0, trial, scenario, 0}};
  }

  /// Four independent N(0, 1) draws from one Philox block (two Box-Muller pairs).
  void normals4(double out[4]) {
    const auto block = generator_(counter_, key_);
    ++counter_[0];
    box_muller(block[0], block[1], out[0], out[1]);
    box_muller(block[2], block[3], out[2], out[3]);
  }

  /// Uniform on (0, 1]: 53 random bits, never 0 so log() is finite.
  static double to_unit_interval(std::uint64_t bits) {
    return static_cast<double>((bits >> 11) + 1) * 0x1.0p-53;
  }

 private:
  static void box_muller(std::uint64_t a, std::uint64_t b, double& z0, double& z1) {
    const double radius = std::sqrt(-2.0 * std::log(to_unit_interval(a)));
    const double angle = 2.0 * std::numbers::pi * to_unit_interval(b);
    z0 = radius * std::cos(angle);
    z1 = radius * std::sin(angle);
  }

  r123::Philox4x64 generator_;
  r123::Philox4x64::key_type key_;
  r123::Philox4x64::ctr_type counter_;
};

}  // namespace biasreg::sim
