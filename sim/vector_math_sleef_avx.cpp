// SLEEF's deterministic ("cinz": no FMA) logarithm and sine-cosine, four AVX
// lanes at a time (vector_math.cpp, VectorMath::sleef).  This file alone is
// compiled with -mavx, and includes nothing that an AVX-free caller could
// link to: it is called only where the processor has AVX.
#include <immintrin.h>
#include <sleef.h>

#include "sim/vector_math_sleef.hpp"

namespace biasreg::sim::detail {

void sleef_log4_avx(const double* in, double* out) {
  _mm256_storeu_pd(out, Sleef_cinz_logd4_u35avx(_mm256_loadu_pd(in)));
}

void sleef_sincos4_avx(const double* in, double* s, double* c) {
  const Sleef___m256d_2 r = Sleef_cinz_sincosd4_u35avx(_mm256_loadu_pd(in));
  _mm256_storeu_pd(s, r.x);
  _mm256_storeu_pd(c, r.y);
}

}  // namespace biasreg::sim::detail
