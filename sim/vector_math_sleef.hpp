// The kernels of VectorMath::sleef (vector_math.cpp): SLEEF's deterministic
// functions, whose results are the same bits on every x86-64 processor and
// lane width (SSE2's two, AVX's four, the scalar C one).
#pragma once

#include <cstddef>

namespace biasreg::sim::detail {

/// Four values (vector_math_sleef_avx.cpp; only where the processor has AVX).
void sleef_log4_avx(const double* in, double* out);
void sleef_sincos4_avx(const double* in, double* s, double* c);
/// Two values (SSE2, every x86-64 processor).
void sleef_log2_sse2(const double* in, double* out);
void sleef_sincos2_sse2(const double* in, double* s, double* c);

}  // namespace biasreg::sim::detail
