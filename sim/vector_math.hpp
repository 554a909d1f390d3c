// Logarithm, sine and cosine of many values at once, for the draws of a trial
// and the unit vectors of its bearings (DESIGN 5).
//
// Where the build found SLEEF (libsleef-dev, on x86-64) these are its
// deterministic functions (`Sleef_cinz_*`: no fused multiply-add, within 1
// ulp): four lanes with AVX, two with SSE2, and the same bits on every
// x86-64 processor, so outputs do not depend on the node that drew them.
// Otherwise they are glibc's vector math library (libmvec): four lanes with
// AVX2 where the processor has it, two with SSE otherwise, within 4 ulp;
// the AVX2 and SSE kernels differ in their last bits (the AVX2 ones use
// FMA), so outputs are then reproducible for one glibc and one path.  Each
// lane's result depends on its own input alone, so a value never depends on
// the batch it was computed in or its place there.  Elsewhere they are
// std::log, std::sin and std::cos.
//
// The environment variable BIASREG_VECTOR_MATH (sleef, avx2, sse or scalar)
// pins the path; the program checks it (vector_math_env_problem).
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
