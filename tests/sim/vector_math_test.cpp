#include "sim/vector_math.hpp"

#include <Random123/philox.h>
#if __has_include(<sleef.h>) && defined(__x86_64__)
#include <sleef.h>

#include "sim/vector_math_sleef.hpp"
#endif

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <numbers>
#include <string>
#include <vector>

#include "sim/random_stream.hpp"
#include "test_helpers.hpp"

namespace biasreg::sim {
namespace {

constexpr VectorMath kKinds[] = {VectorMath::scalar, VectorMath::sse, VectorMath::avx2,
                                 VectorMath::sleef};

// |a - b| in units in the last place of b.
double ulps(double a, double b) {
  const double spacing = std::nextafter(std::abs(b), INFINITY) - std::abs(b);
  return std::abs(a - b) / spacing;
}

// The inputs the project feeds them: uniforms on (0, 1] with their extremes,
// Box-Muller angles on (0, 2 pi], bearings on [-pi, pi].
std::vector<double> uniforms() {
  std::vector<double> x = {0x1.0p-53, 0x1.0p-40, 0.5, 1.0 - 0x1.0p-53, 1.0};
  for (std::uint64_t bits = 0x9e3779b97f4a7c15ULL; x.size() < 4003;
       bits = bits * 6364136223846793005ULL + 1442695040888963407ULL) {
    x.push_back(RandomStream::to_unit_interval(bits));
  }
  return x;
}

std::vector<double> angles() {
  std::vector<double> x;
  for (double u : uniforms()) {
    x.push_back(2.0 * std::numbers::pi * u);
    x.push_back(std::numbers::pi * (2.0 * u - 1.0));
  }
  return x;
}

// On x86-64 with glibc the build must have found libmvec (libc6-dev ships it):
// otherwise the vector paths would be silently gone and the tests below would
// check the scalar functions alone.
TEST(VectorMath, LibmvecIsThereOnGlibcX86AndTheWidestIsUsed) {
  EXPECT_TRUE(vector_math_available(VectorMath::scalar));
#if defined(__x86_64__) && defined(__GLIBC__)
  EXPECT_TRUE(vector_math_available(VectorMath::sse)) << "the build did not find libmvec";
#endif
  if (std::getenv("BIASREG_VECTOR_MATH") != nullptr) GTEST_SKIP() << "BIASREG_VECTOR_MATH is set";
  // SLEEF where the build has it (the same bits on every node), else the widest libmvec.
  VectorMath widest = VectorMath::scalar;
  for (VectorMath kind : {VectorMath::scalar, VectorMath::sse, VectorMath::avx2}) {
    if (vector_math_available(kind)) widest = kind;
  }
  if (vector_math_available(VectorMath::sleef)) widest = VectorMath::sleef;
  EXPECT_EQ(vector_math_in_use(), widest) << to_string(vector_math_in_use());
}

#if __has_include(<sleef.h>) && defined(__x86_64__)
// SLEEF's deterministic functions: the same bits from its AVX, SSE2 and
// scalar C kernels, so that processes on any x86-64 node agree
// (BIASREG_VECTOR_MATH=sleef); the build must have found it where it is.
TEST(VectorMath, SleefIsTheSameBitsOnEveryLaneWidth) {
  ASSERT_TRUE(vector_math_available(VectorMath::sleef)) << "the build did not find SLEEF";
  const bool avx = __builtin_cpu_supports("avx");
  auto check = [&](const std::vector<double>& x, bool log) {
    for (std::size_t i = 0; i + 4 <= x.size(); i += 4) {
      double two[2][4], four[2][4];
      for (int h = 0; h < 2; ++h) {
        if (log) {
          detail::sleef_log2_sse2(&x[i + 2 * h], &two[0][2 * h]);
        } else {
          detail::sleef_sincos2_sse2(&x[i + 2 * h], &two[0][2 * h], &two[1][2 * h]);
        }
      }
      if (avx && log) detail::sleef_log4_avx(&x[i], four[0]);
      if (avx && !log) detail::sleef_sincos4_avx(&x[i], four[0], four[1]);
      for (int j = 0; j < 4; ++j) {
        const Sleef_double_2 sc = Sleef_cinz_sincosd1_u35purec(x[i + j]);
        const double scalar[2] = {log ? Sleef_cinz_logd1_u35purec(x[i + j]) : sc.x, sc.y};
        for (int k = 0; k < (log ? 1 : 2); ++k) {
          EXPECT_EQ(std::bit_cast<std::uint64_t>(two[k][j]), std::bit_cast<std::uint64_t>(scalar[k]))
              << x[i + j];
          if (avx) {
            EXPECT_EQ(std::bit_cast<std::uint64_t>(four[k][j]),
                      std::bit_cast<std::uint64_t>(scalar[k]))
                << x[i + j];
          }
        }
      }
    }
  };
  check(uniforms(), true);
  check(angles(), false);
}
#endif

TEST(VectorMath, EnvironmentValueIsCheckedByName) {
  VectorMath kind = VectorMath::avx2;
  EXPECT_TRUE(parse_vector_math("sse", kind));
  EXPECT_EQ(kind, VectorMath::sse);
  EXPECT_FALSE(parse_vector_math("avx512", kind));
  const char* before = std::getenv("BIASREG_VECTOR_MATH");
  const std::string saved = before != nullptr ? before : "";
  ::setenv("BIASREG_VECTOR_MATH", "avx512", 1);
  EXPECT_NE(vector_math_env_problem().find("'avx512' is not one of scalar, sse, avx2"),
            std::string::npos)
      << vector_math_env_problem();
  ::setenv("BIASREG_VECTOR_MATH", "scalar", 1);
  EXPECT_EQ(vector_math_env_problem(), "");
  ::unsetenv("BIASREG_VECTOR_MATH");
  EXPECT_EQ(vector_math_env_problem(), "");
  if (before != nullptr) ::setenv("BIASREG_VECTOR_MATH", saved.c_str(), 1);
}

// libmvec's documented accuracy is 4 ulp against the exact value; against
// glibc's scalar functions (themselves within 1 ulp) allow 5.
TEST(VectorMath, EveryImplementationIsWithinUlpsOfTheScalarFunctions) {
  const std::vector<double> u = uniforms(), a = angles();
  for (VectorMath kind : kKinds) {
    if (!vector_math_available(kind)) continue;
    SCOPED_TRACE(std::string(to_string(kind)));
    std::vector<double> out(u.size());
    log_each(u, out, kind);
    double worst = 0.0;
    for (std::size_t i = 0; i < u.size(); ++i) {
      if (u[i] == 1.0) {
        EXPECT_EQ(out[i], 0.0);
      } else {
        worst = std::max(worst, ulps(out[i], std::log(u[i])));
      }
    }
    EXPECT_LE(worst, 5.0) << "log";
    std::vector<double> s(a.size()), c(a.size());
    sincos_each(a, s, c, kind);
    double worst_sin = 0.0, worst_cos = 0.0;
    for (std::size_t i = 0; i < a.size(); ++i) {
      // Near a zero of sin or cos the function is ~|x - x0|; its ulp there is
      // tiny, so measure against the spacing at 1 (the result's scale) too.
      worst_sin = std::max(worst_sin, std::min(ulps(s[i], std::sin(a[i])),
                                               std::abs(s[i] - std::sin(a[i])) / 0x1.0p-53));
      worst_cos = std::max(worst_cos, std::min(ulps(c[i], std::cos(a[i])),
                                               std::abs(c[i] - std::cos(a[i])) / 0x1.0p-53));
    }
    EXPECT_LE(worst_sin, 5.0) << "sin";
    EXPECT_LE(worst_cos, 5.0) << "cos";
  }
}

// A value's result may not depend on the batch: its size, its other values or
// the value's place in it (the runs' bytes rest on this).
TEST(VectorMath, AValueGivesTheSameBitsInAnyBatch) {
  const std::vector<double> a = angles();
  const std::size_t n = 37;  // not a multiple of any lane count
  for (VectorMath kind : kKinds) {
    if (!vector_math_available(kind)) continue;
    SCOPED_TRACE(std::string(to_string(kind)));
    std::vector<double> whole_log(n), whole_sin(n), whole_cos(n);
    std::vector<double> magnitudes(a.begin(), a.begin() + n);
    for (double& m : magnitudes) m = std::abs(m) / (2.0 * std::numbers::pi + 1.0);  // in [0, 1)
    log_each(magnitudes, whole_log, kind);
    sincos_each({a.data(), n}, whole_sin, whole_cos, kind);
    for (std::size_t shift = 1; shift < 4; ++shift) {
      for (std::size_t i = 0; i + shift <= n; i += shift) {
        double l[4], s[4], c[4];
        log_each({magnitudes.data() + i, shift}, {l, shift}, kind);
        sincos_each({a.data() + i, shift}, {s, shift}, {c, shift}, kind);
        for (std::size_t j = 0; j < shift; ++j) {
          EXPECT_EQ(l[j], whole_log[i + j]);
          EXPECT_EQ(s[j], whole_sin[i + j]);
          EXPECT_EQ(c[j], whole_cos[i + j]);
        }
      }
    }
  }
}

// The batched stream is the transform of its blocks, block after block: words
// (a, b, c, d) give sqrt(-2 log U(a)) (cos, sin)(2 pi U(b)), then the same of
// (c, d), here with the scalar functions.
TEST(RandomStream, BatchedDrawsAreTheBoxMullerTransformOfSuccessiveBlocks) {
  const std::uint64_t seed = 2016, scenario = 2, trial = 9;
  RandomStream batched(seed, scenario, trial), single(seed, scenario, trial);
  std::vector<double> draws(4 * 70);  // more than one internal batch, and a partial one
  batched.normals(draws);
  r123::Philox4x64 philox;
  const r123::Philox4x64::key_type key = {{seed, 0x62696173726567ULL}};
  r123::Philox4x64::ctr_type counter = {{0, trial, scenario, 0}};
  double worst = 0.0;
  for (std::size_t b = 0; b < draws.size() / 4; ++b) {
    const auto block = philox(counter, key);
    ++counter[0];
    for (int pair = 0; pair < 2; ++pair) {
      const double radius =
          std::sqrt(-2.0 * std::log(RandomStream::to_unit_interval(block[2 * pair])));
      const double angle =
          2.0 * std::numbers::pi * RandomStream::to_unit_interval(block[2 * pair + 1]);
      const double expected[2] = {radius * std::cos(angle), radius * std::sin(angle)};
      for (int j = 0; j < 2; ++j) {
        const double got = draws[4 * b + 2 * static_cast<std::size_t>(pair) + j];
        worst = std::max(worst, std::abs(got - expected[j]) / std::max(1.0, std::abs(radius)));
      }
    }
    double four[4];
    single.normals4(four);
    for (int j = 0; j < 4; ++j) EXPECT_EQ(four[j], draws[4 * b + static_cast<std::size_t>(j)]);
  }
  EXPECT_LE(worst, 1e-14);
}

}  // namespace
}  // namespace biasreg::sim
