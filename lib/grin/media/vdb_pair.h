/// @file vdb_pair.h
/// @brief The grid medium's tricubic kernel at two points in one pass of 8-lane float vectors
/// (AVX), for the two evaluations of a Sharma step that do not depend on each other. Internal to
/// media/vdb.cpp; the kernel lives in vdb_pair_avx.cpp, the one file compiled with AVX, and is
/// called only where the running CPU has it.
#pragma once

#include <cstdint>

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

/// Eight rays' Sharma steps in structure-of-arrays form (lane i at index i), for the stages'
/// arithmetic in eight-lane double vectors: integrators.h's stepSharmaInto expression for
/// expression, each lane-wise IEEE operation in its order and without fused multiply-adds, so
/// every lane gets the scalar step's bits.
struct LaneSteps {
  alignas(64) double rx[8], ry[8], rz[8], Tx[8], Ty[8], Tz[8];  ///< the start state
  alignas(64) double t[8], L[8], s[8], h[8];
  alignas(64) double n0[8], D0x[8], D0y[8], D0z[8];  ///< the start sample
  alignas(64) double n2[8], D2x[8], D2y[8], D2z[8];  ///< the middle stage's sample
  alignas(64) double n3[8], D3x[8], D3y[8], D3z[8];  ///< the last stage's sample
  alignas(64) double Ax[8], Ay[8], Az[8], Bx[8], By[8], Bz[8];  ///< D0 h, D2 h
  alignas(64) double eTx[8], eTy[8], eTz[8], et[8], eL[8], es[8];  ///< the end state but r
};
/// Up to sixteen points with their index cells and fractions, as VdbMedium::evalIn finds them.
struct LanePoints {
  alignas(64) double x[16], y[16], z[16];
  alignas(64) double fx[16], fy[16], fz[16];
  alignas(64) std::int32_t cx[16], cy[16], cz[16];
  unsigned near = 0;  ///< bit i: point i is within the index range evalIn reads (else: evalIn)
};
/// World to index: p = (r - origin) * inverse spacing; kFar, evalIn's range.
struct GridFrame {
  double ox, oy, oz, ix, iy, iz, far;
};
/// A = D0 h, and points 0-7: the middle stages r + T (h/2) + A (h/8), with their cells.
void lanesMiddleAvx512(LaneSteps& s, LanePoints& p, const GridFrame& g);
/// B = D2 h; points 0-7: the last stages r + T h + B (h/2), 8-15: the end points
/// r + (T + (A + 2 B) / 6) h, with their cells.
void lanesLastAvx512(LaneSteps& s, LanePoints& p, const GridFrame& g);
/// The end state but r: T + (A + 4 B + C) / 6, t + h, L and s by Simpson's rule.
void lanesFinishAvx512(LaneSteps& s);

/// The AVX kernel, or null when the running CPU (or this build) lacks AVX, or the environment
/// variable GRIN_SIMD is "none" (the portable kernels only, for comparisons); "avx", "avx512" or
/// unset: the default (the grin program refuses other values).
TricubicPairFn tricubicPairKernel();
/// The AVX-512 four-point kernel, or null when the CPU (or this build) lacks AVX-512F, or
/// GRIN_SIMD is "none" or "avx" (the latter caps the kernels at AVX, for comparisons).
TricubicQuadFn tricubicQuadKernel();

}  // namespace grin::vdb_detail
