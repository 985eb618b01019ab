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
/// A dense float grid (voxel (i, j, k) at values[(i * ny + j) * nz + k], at world o + h (i, j, k))
/// and rays in it, for the grid step in lanes: the tricubic Catmull-Rom kernel (n and grad n
/// from the 64 values around the point, in double) inside the constant-dt Sharma step, W rays a
/// batch, each lane's stencil gathered value by value.
struct LaneGrid {
  const float* values;
  int nx, ny, nz;
  double ox, oy, oz, h;
};
/// Seeds (x, y, z, T = n times the unit direction) and end points, as LaneRays (count a
/// multiple of 8; dx, dy, dz hold T).
bool gridSharmaLanes(const std::string& isa, const LaneGrid& grid, double dt, long nsteps, const LaneRays& rays);

/// Lanes of a double batch for `isa`, 0 when not available here.
int laneWidth(const std::string& isa);

}  // namespace grin::apps
