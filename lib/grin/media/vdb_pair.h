/// @file vdb_pair.h
/// @brief The grid medium's tricubic kernel at two points in one pass of 8-lane float vectors
/// (AVX), for the two evaluations of a Sharma step that do not depend on each other. Internal to
/// media/vdb.cpp; the kernel lives in vdb_pair_avx.cpp, the one file compiled with AVX, and is
/// called only where the running CPU has it.
#pragma once

namespace grin::vdb_detail {

/// Values per brick row (VdbMedium::kB, checked there).
constexpr int kPairRow = 11;

/// What the kernel gives for each of its two points: n, and the three float sums whose products
/// with the inverse spacings are grad n (x, y, z), each exactly the one-point kernel's.
struct PairResult {
  double n[2];
  double g[2][3];
};

/// The tricubic kernel at two points: `a`, `b` the first value of each point's 4x4x4 stencil in
/// its brick, t the fractions (ax, ay, az, bx, by, bz). Lane for lane the one-point kernel's
/// operations in its order, so each result is that kernel's bit for bit.
using TricubicPairFn = void (*)(const float* a, const float* b, const double* t, double reference,
                                PairResult& out);

/// The kernel compiled with AVX (vdb_pair_avx.cpp): call it only where the CPU has AVX.
void tricubicPairAvx(const float* a, const float* b, const double* t, double reference, PairResult& out);

/// What the four-point kernel gives, per point as PairResult.
struct QuadResult {
  double n[4];
  double g[4][3];
};

/// The tricubic kernel at four points (s[q]: point q's stencil, t[3q..3q+2] its fractions), each
/// point in one 128-bit quarter of sixteen-lane vectors with the one-point kernel's operations
/// in its order: each result is that kernel's bit for bit.
using TricubicQuadFn = void (*)(const float* const* s, const double* t, double reference, QuadResult& out);

/// The kernel compiled with AVX-512F (vdb_quad_avx512.cpp): call it only where the CPU has it.
void tricubicQuadAvx512(const float* const* s, const double* t, double reference, QuadResult& out);

/// The AVX kernel, or null when the running CPU (or this build) lacks AVX, or the environment
/// variable GRIN_SIMD is "none" (the portable kernels only, for comparisons); "avx", "avx512" or
/// unset: the default (the grin program refuses other values).
TricubicPairFn tricubicPairKernel();
/// The AVX-512 four-point kernel, or null when the CPU (or this build) lacks AVX-512F, or
/// GRIN_SIMD is "none" or "avx" (the latter caps the kernels at AVX, for comparisons).
TricubicQuadFn tricubicQuadKernel();

}  // namespace grin::vdb_detail
