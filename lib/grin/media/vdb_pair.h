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

/// The AVX kernel, or null when the running CPU (or this build) lacks AVX, or the environment
/// variable GRIN_SIMD is "none" (the portable kernels only, for comparisons); "avx" or unset: the
/// default (the grin program refuses other values).
TricubicPairFn tricubicPairKernel();

}  // namespace grin::vdb_detail
