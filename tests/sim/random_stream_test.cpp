#include "sim/random_stream.hpp"

#include <cmath>

#include "test_helpers.hpp"

namespace biasreg::sim {
namespace {

TEST(RandomStream, SameKeyGivesSameNumbers) {
  RandomStream a(2016, 1, 7), b(2016, 1, 7);
  double x[4], y[4];
  for (int i = 0; i < 10; ++i) {
    a.normals4(x);
    b.normals4(y);
    for (int j = 0; j < 4; ++j) EXPECT_EQ(x[j], y[j]);
  }
}

TEST(RandomStream, TrialScenarioAndSeedEachChangeTheStream) {
  double base[4], other[4];
  RandomStream(2016, 1, 7).normals4(base);
  for (RandomStream s :
       {RandomStream(2016, 1, 8), RandomStream(2016, 2, 7), RandomStream(2017, 1, 7)}) {
    s.normals4(other);
    EXPECT_NE(base[0], other[0]);
  }
}

// Sample moments of N draws: the mean has standard error 1/sqrt(N), the
// variance sqrt(2/N); kurtosis 3 has sqrt(96/N).  Tolerance: 5 standard errors.
TEST(RandomStream, NormalsHaveUnitMomentsAndNoCorrelation) {
  constexpr int kBlocks = 100000;
  constexpr double n = 4.0 * kBlocks;
  RandomStream s(1, 2, 3);
  double sum = 0, sum2 = 0, sum4 = 0, cross = 0;
  double z[4];
  for (int i = 0; i < kBlocks; ++i) {
    s.normals4(z);
    for (double v : z) {
      sum += v;
      sum2 += v * v;
      sum4 += v * v * v * v;
    }
    cross += z[0] * z[1] + z[2] * z[3] + z[1] * z[2];
  }
  EXPECT_NEAR(sum / n, 0.0, 5.0 / std::sqrt(n));
  EXPECT_NEAR(sum2 / n, 1.0, 5.0 * std::sqrt(2.0 / n));
  EXPECT_NEAR(sum4 / n, 3.0, 5.0 * std::sqrt(96.0 / n));
  EXPECT_NEAR(cross / (3.0 * kBlocks), 0.0, 5.0 / std::sqrt(3.0 * kBlocks));
}

TEST(RandomStream, UnitIntervalExcludesZero) {
  EXPECT_GT(RandomStream::to_unit_interval(0), 0.0);
  EXPECT_LE(RandomStream::to_unit_interval(~0ULL), 1.0);
}

}  // namespace
}  // namespace biasreg::sim
