#include "sim/vector_math.hpp"

#include <cassert>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#if BIASREG_HAVE_LIBMVEC || BIASREG_HAVE_SLEEF
#include <immintrin.h>
#endif
#if BIASREG_HAVE_SLEEF
#include <sleef.h>

#include "sim/vector_math_sleef.hpp"
#endif

#if BIASREG_HAVE_LIBMVEC

// glibc's vector function ABI (libmvec): "b" is SSE with two lanes, "d" AVX2
// with four.  The sincos variants take the lanes' output addresses as a
// vector.  Declared under names of our own, bound to libmvec's by asm labels.
extern "C" {
__m128d mvec_log_sse(__m128d x) __asm__("_ZGVbN2v_log");
void mvec_sincos_sse(__m128d x, __m128i sin_addresses, __m128i cos_addresses) __asm__(
    "_ZGVbN2vvv_sincos");
[[gnu::target("avx2,fma")]] __m256d mvec_log_avx2(__m256d x) __asm__("_ZGVdN4v_log");
[[gnu::target("avx2,fma")]] void mvec_sincos_avx2(__m256d x, __m256i sin_addresses,
                                                    __m256i cos_addresses) __asm__(
    "_ZGVdN4vvv_sincos");
}
#endif

namespace biasreg::sim {
namespace {

void log_scalar(const double* x, double* out, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) out[i] = std::log(x[i]);
}

void sincos_scalar(const double* x, double* s, double* c, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    s[i] = std::sin(x[i]);
    c[i] = std::cos(x[i]);
  }
}

#if BIASREG_HAVE_LIBMVEC || BIASREG_HAVE_SLEEF

// Runs `kernel` on whole groups of `Lanes` values; the last, partial group is
// padded with `fill` (a value every function takes quietly) in a local copy.
template <std::size_t Lanes, class Kernel>
void in_groups(const double* x, std::size_t n, double fill, double* a, double* b, Kernel kernel) {
  std::size_t i = 0;
  for (; i + Lanes <= n; i += Lanes) kernel(x + i, a + i, b == nullptr ? nullptr : b + i);
  if (i == n) return;
  double in[Lanes], out_a[Lanes], out_b[Lanes];
  for (std::size_t j = 0; j < Lanes; ++j) in[j] = i + j < n ? x[i + j] : fill;
  kernel(in, out_a, b == nullptr ? nullptr : out_b);
  for (std::size_t j = 0; i + j < n; ++j) {
    a[i + j] = out_a[j];
    if (b != nullptr) b[i + j] = out_b[j];
  }
}

#endif

#if BIASREG_HAVE_LIBMVEC

long long address(double* p) { return static_cast<long long>(reinterpret_cast<std::intptr_t>(p)); }

void log_sse(const double* x, double* out, std::size_t n) {
  in_groups<2>(x, n, 1.0, out, nullptr, [](const double* in, double* o, double*) {
    _mm_storeu_pd(o, mvec_log_sse(_mm_loadu_pd(in)));
  });
}

void sincos_sse(const double* x, double* s, double* c, std::size_t n) {
  in_groups<2>(x, n, 0.0, s, c, [](const double* in, double* so, double* co) {
    mvec_sincos_sse(_mm_loadu_pd(in), _mm_set_epi64x(address(so + 1), address(so)),
                      _mm_set_epi64x(address(co + 1), address(co)));
  });
}

[[gnu::target("avx2,fma")]] void log4(const double* in, double* out) {
  _mm256_storeu_pd(out, mvec_log_avx2(_mm256_loadu_pd(in)));
}

[[gnu::target("avx2,fma")]] void sincos4(const double* in, double* s, double* c) {
  const __m256i lanes = _mm256_setr_epi64x(0, 8, 16, 24);  // byte offsets of the lanes
  mvec_sincos_avx2(_mm256_loadu_pd(in), _mm256_add_epi64(_mm256_set1_epi64x(address(s)), lanes),
                   _mm256_add_epi64(_mm256_set1_epi64x(address(c)), lanes));
  // libmvec returns from sincos with the upper halves of the ymm registers in
  // use, and without this the call would be a tail call: clear them here, or
  // every later switch from SSE code into libm's AVX code pays a state
  // transition of tens of cycles.
  _mm256_zeroupper();
}

void log_avx2(const double* x, double* out, std::size_t n) {
  in_groups<4>(x, n, 1.0, out, nullptr, [](const double* in, double* o, double*) { log4(in, o); });
}

void sincos_avx2(const double* x, double* s, double* c, std::size_t n) {
  in_groups<4>(x, n, 0.0, s, c,
               [](const double* in, double* so, double* co) { sincos4(in, so, co); });
}

#endif

#if BIASREG_HAVE_SLEEF

bool has_avx() { return __builtin_cpu_supports("avx"); }

void log_sleef(const double* x, double* out, std::size_t n) {
  if (has_avx()) return in_groups<4>(x, n, 1.0, out, nullptr, [](const double* in, double* o,
                                                                  double*) {
    detail::sleef_log4_avx(in, o);
  });
  in_groups<2>(x, n, 1.0, out, nullptr,
               [](const double* in, double* o, double*) { detail::sleef_log2_sse2(in, o); });
}

void sincos_sleef(const double* x, double* s, double* c, std::size_t n) {
  if (has_avx()) return in_groups<4>(x, n, 0.0, s, c, detail::sleef_sincos4_avx);
  in_groups<2>(x, n, 0.0, s, c, detail::sleef_sincos2_sse2);
}

#endif

}  // namespace

#if BIASREG_HAVE_SLEEF
namespace detail {

void sleef_log2_sse2(const double* in, double* out) {
  _mm_storeu_pd(out, Sleef_cinz_logd2_u35sse2(_mm_loadu_pd(in)));
}

void sleef_sincos2_sse2(const double* in, double* s, double* c) {
  const Sleef___m128d_2 r = Sleef_cinz_sincosd2_u35sse2(_mm_loadu_pd(in));
  _mm_storeu_pd(s, r.x);
  _mm_storeu_pd(c, r.y);
}

}  // namespace detail
#endif

#if BIASREG_HAVE_LIBMVEC
constexpr bool kLibmvec = true;
#else
constexpr bool kLibmvec = false;
#endif
#if BIASREG_HAVE_SLEEF
constexpr bool kSleef = true;
#else
constexpr bool kSleef = false;
#endif

bool vector_math_available(VectorMath kind) {
  switch (kind) {
    case VectorMath::scalar:
      return true;
    case VectorMath::sse:
      return kLibmvec;
    case VectorMath::avx2:
      return kLibmvec && __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    case VectorMath::sleef:
      return kSleef;
  }
  return false;
}

namespace {

VectorMath chosen_vector_math() {
  VectorMath kind = VectorMath::scalar;
  if (const char* pinned = std::getenv("BIASREG_VECTOR_MATH");
      pinned != nullptr && parse_vector_math(pinned, kind) && vector_math_available(kind)) {
    return kind;
  }
  // SLEEF first: the same bits on every x86-64 processor.
  return vector_math_available(VectorMath::sleef)  ? VectorMath::sleef
         : vector_math_available(VectorMath::avx2) ? VectorMath::avx2
         : vector_math_available(VectorMath::sse)  ? VectorMath::sse
                                                   : VectorMath::scalar;
}

}  // namespace

VectorMath vector_math_in_use() {
  static const VectorMath kind = chosen_vector_math();
  return kind;
}

bool parse_vector_math(std::string_view name, VectorMath& kind) {
  for (VectorMath k : kVectorMaths) {
    if (name == to_string(k)) {
      kind = k;
      return true;
    }
  }
  return false;
}

std::string vector_math_env_problem() {
  const char* pinned = std::getenv("BIASREG_VECTOR_MATH");
  if (pinned == nullptr) return "";
  std::string available;
  for (VectorMath k : kVectorMaths) {
    if (!vector_math_available(k)) continue;
    if (!available.empty()) available.append(", ");
    available.append(to_string(k));
  }
  VectorMath kind = VectorMath::scalar;
  std::string problem = "'";
  problem.append(pinned);
  if (!parse_vector_math(pinned, kind)) {
    problem.append("' is not one of scalar, sse, avx2, sleef (available here: ");
  } else if (!vector_math_available(kind)) {
    problem.append("' is not available on this build and processor (available: ");
  } else {
    return "";
  }
  problem.append(available).append(")");
  return problem;
}

std::string_view to_string(VectorMath kind) {
  switch (kind) {
    case VectorMath::scalar:
      return "scalar";
    case VectorMath::sse:
      return "sse";
    case VectorMath::avx2:
      return "avx2";
    case VectorMath::sleef:
      return "sleef";
  }
  return "?";
}

void log_each(std::span<const double> x, std::span<double> out, VectorMath kind) {
  assert(out.size() == x.size() && vector_math_available(kind));
  switch (kind) {
#if BIASREG_HAVE_SLEEF
    case VectorMath::sleef:
      return log_sleef(x.data(), out.data(), x.size());
#endif
#if BIASREG_HAVE_LIBMVEC
    case VectorMath::avx2:
      return log_avx2(x.data(), out.data(), x.size());
    case VectorMath::sse:
      return log_sse(x.data(), out.data(), x.size());
#endif
    default:
      return log_scalar(x.data(), out.data(), x.size());
  }
}

void sincos_each(std::span<const double> x, std::span<double> sin_out, std::span<double> cos_out,
                 VectorMath kind) {
  assert(sin_out.size() == x.size() && cos_out.size() == x.size() && vector_math_available(kind));
  switch (kind) {
#if BIASREG_HAVE_SLEEF
    case VectorMath::sleef:
      return sincos_sleef(x.data(), sin_out.data(), cos_out.data(), x.size());
#endif
#if BIASREG_HAVE_LIBMVEC
    case VectorMath::avx2:
      return sincos_avx2(x.data(), sin_out.data(), cos_out.data(), x.size());
    case VectorMath::sse:
      return sincos_sse(x.data(), sin_out.data(), cos_out.data(), x.size());
#endif
    default:
      return sincos_scalar(x.data(), sin_out.data(), cos_out.data(), x.size());
  }
}

void log_each(std::span<const double> x, std::span<double> out) {
  log_each(x, out, vector_math_in_use());
}

void sincos_each(std::span<const double> x, std::span<double> sin_out, std::span<double> cos_out) {
  sincos_each(x, sin_out, cos_out, vector_math_in_use());
}

}  // namespace biasreg::sim
