// Logarithm, sine and cosine of many values at once, for the draws of a trial
// and the unit vectors of its bearings (DESIGN 5).
//
// On x86-64 with glibc these are glibc's vector math library (libmvec): four
// lanes with AVX2 where the processor has it, two with SSE otherwise, at a
// fraction of the time of the scalar calls and within 4 ulp of the exact
// values (5 of the scalar functions').  Each lane's result depends on its own
// input alone, so a value never depends on the batch it was computed in or its
// place there.  Elsewhere they are std::log, std::sin and std::cos.
//
// The AVX2 and SSE kernels differ in their last bits (the AVX2 ones use FMA),
// so outputs are reproducible for one glibc and one path.  The environment
// variable BIASREG_VECTOR_MATH (scalar, sse, avx2 or sleef) pins the path,
// e.g. on a cluster whose nodes differ; the program checks it
// (vector_math_env_problem).  `sleef`, where the build found SLEEF
// (libsleef-dev), is its deterministic functions (no FMA): the same bits on
// every x86-64 processor whatever its lanes (four with AVX, else two), so a
// mixed cluster needs no common path; it is never chosen unless pinned (it
// would change every output's last bits).
#pragma once

#include <span>
#include <string>
#include <string_view>

namespace biasreg::sim {

enum class VectorMath { scalar, sse, avx2, sleef };
inline constexpr VectorMath kVectorMaths[] = {VectorMath::scalar, VectorMath::sse,
                                              VectorMath::avx2, VectorMath::sleef};

/// What this build and processor can use; `scalar` always.
bool vector_math_available(VectorMath kind);
/// What log_each and sincos_each use: BIASREG_VECTOR_MATH's value when it is
/// a valid, available one, else the widest available.
VectorMath vector_math_in_use();
std::string_view to_string(VectorMath kind);
bool parse_vector_math(std::string_view name, VectorMath& kind);
/// "" when BIASREG_VECTOR_MATH is unset or names an available path, else why not.
std::string vector_math_env_problem();

/// out[i] = log(x[i]); the spans have one size.
void log_each(std::span<const double> x, std::span<double> out);
/// sin_out[i] = sin(x[i]) and cos_out[i] = cos(x[i]); the spans have one size.
void sincos_each(std::span<const double> x, std::span<double> sin_out, std::span<double> cos_out);

/// The same with a given implementation, which must be available (for tests).
void log_each(std::span<const double> x, std::span<double> out, VectorMath kind);
void sincos_each(std::span<const double> x, std::span<double> sin_out, std::span<double> cos_out,
                 VectorMath kind);

}  // namespace biasreg::sim
