/// @file lanes.h
/// @brief Rays in SIMD lanes, a measured prototype: bare.h's constant-dt Sharma loop on the
/// parabolic fiber for W rays at once, each lane one ray, in xsimd batches of doubles (2 lanes
/// SSE2, 4 AVX2, 8 AVX-512), picked at run time from what the CPU has. Each instruction set's
/// loop is compiled in a file of its own with that set enabled (lanes_avx2.cpp,
/// lanes_avx512.cpp) and without contraction into fused multiply-adds, so every lane does the
/// scalar loop's operations in its order and rounding: the lanes' end points are the scalar
/// loop's bit for bit, which `grin bench limits --workloads lanes` checks.
#pragma once

#include <string>

namespace grin::apps {

/// Rays as arrays (origin, unit direction), their end points written into ex, ey, ez.
struct LaneRays {
  const double *x, *y, *z, *dx, *dy, *dz;
  double *ex, *ey, *ez;
  int count;  ///< a multiple of 8
};

/// The loop for every ray of `rays` with `isa` ("scalar", "sse2", "avx2", "avx512"): the fiber
/// n^2 = n0^2 (1 - g^2 rho^2) about z, `nsteps` steps of arc length `step` in constant dt.
/// False when `isa` is unknown or this CPU or build lacks it.
bool sharmaLanes(const std::string& isa, double n0, double g, double step, long nsteps, const LaneRays& rays);
/// Lanes of a double batch for `isa`, 0 when not available here.
int laneWidth(const std::string& isa);

}  // namespace grin::apps
