// Rays in SIMD lanes, the measured prototype (lanes.h): the scalar loop, the SSE2 lanes, and the
// dispatch to the AVX2 and AVX-512 files when the CPU has those sets.
#include "lanes.h"

#include <cmath>

#include "lanes_impl.h"

namespace grin::apps {

// Compiled with their own instruction sets (bench/CMakeLists.txt).
void sharmaLanesAvx2(double n0, double g, double step, long nsteps, const LaneRays& r);
void sharmaLanesAvx512(double n0, double g, double step, long nsteps, const LaneRays& r);
void gridSharmaLanesAvx2(const LaneGrid& g, double dt, long nsteps, const LaneRays& r);
void gridSharmaLanesAvx512(const LaneGrid& g, double dt, long nsteps, const LaneRays& r);

namespace {

/// One ray at a time, the lanes' operations in their order.
void sharmaScalar(double n0, double g, double step, long nsteps, const LaneRays& r) {
  const double k = n0 * n0 * g * g, n02 = n0 * n0;
  auto D = [&](double px, double py, double& n, double& Dx, double& Dy) {
    n = std::sqrt(n02 - k * (px * px + py * py));
    Dx = -k * px;
    Dy = -k * py;
  };
  for (int i = 0; i < r.count; ++i) {
    double rx = r.x[i], ry = r.y[i], rz = r.z[i], n, Dx, Dy;
    D(rx, ry, n, Dx, Dy);
    const double len = std::sqrt(r.dx[i] * r.dx[i] + r.dy[i] * r.dy[i] + r.dz[i] * r.dz[i]);
    double Tx = r.dx[i] / len * n, Ty = r.dy[i] / len * n;
    const double Tz = r.dz[i] / len * n;
    const double h = step / n;
    for (long s = 0; s < nsteps; ++s) {
      const double Ax = Dx * h, Ay = Dy * h;
      double n2, Bx, By, n3, Cx, Cy;
      D(rx + Tx * (0.5 * h) + Ax * (0.125 * h), ry + Ty * (0.5 * h) + Ay * (0.125 * h), n2, Bx, By);
      Bx = Bx * h;
      By = By * h;
      D(rx + Tx * h + Bx * (0.5 * h), ry + Ty * h + By * (0.5 * h), n3, Cx, Cy);
      Cx = Cx * h;
      Cy = Cy * h;
      rx = rx + (Tx + (Ax + 2.0 * Bx) * (1.0 / 6.0)) * h;
      ry = ry + (Ty + (Ay + 2.0 * By) * (1.0 / 6.0)) * h;
      rz = rz + Tz * h;
      Tx = Tx + (Ax + 4.0 * Bx + Cx) * (1.0 / 6.0);
      Ty = Ty + (Ay + 4.0 * By + Cy) * (1.0 / 6.0);
      D(rx, ry, n, Dx, Dy);
    }
    r.ex[i] = rx;
    r.ey[i] = ry;
    r.ez[i] = rz;
  }
}

bool cpuHas(const std::string& isa) {
  __builtin_cpu_init();
  if (isa == "avx2") return __builtin_cpu_supports("avx2");
  if (isa == "avx512") return __builtin_cpu_supports("avx512f");
  return isa == "scalar" || isa == "sse2";
}

}  // namespace

int laneWidth(const std::string& isa) {
  if (!cpuHas(isa)) return 0;
  if (isa == "scalar") return 1;
  if (isa == "sse2") return 2;
  if (isa == "avx2") return 4;
  if (isa == "avx512") return 8;
  return 0;
}

bool sharmaLanes(const std::string& isa, double n0, double g, double step, long nsteps, const LaneRays& r) {
  if (!laneWidth(isa)) return false;
  if (isa == "scalar") sharmaScalar(n0, g, step, nsteps, r);
  else if (isa == "sse2")
    lanes_detail::sharmaBatch<xsimd::sse2>(n0, g, step, nsteps, r.x, r.y, r.z, r.dx, r.dy, r.dz, r.ex, r.ey, r.ez,
                                           r.count);
  else if (isa == "avx2") sharmaLanesAvx2(n0, g, step, nsteps, r);
  else sharmaLanesAvx512(n0, g, step, nsteps, r);
  return true;
}

bool gridSharmaLanes(const std::string& isa, const LaneGrid& g, double dt, long nsteps, const LaneRays& r) {
  if (!laneWidth(isa)) return false;
  const lanes_detail::LaneGridView v{g.values, g.nx, g.ny, g.nz, g.ox, g.oy, g.oz, 1.0 / g.h};
  if (isa == "scalar")
    lanes_detail::gridSharmaBatch<lanes_detail::Scalar1>(v, dt, nsteps, r.x, r.y, r.z, r.dx, r.dy, r.dz, r.ex, r.ey,
                                                         r.ez, r.count);
  else if (isa == "sse2")
    lanes_detail::gridSharmaBatch<xsimd::batch<double, xsimd::sse2>>(v, dt, nsteps, r.x, r.y, r.z, r.dx, r.dy, r.dz,
                                                                     r.ex, r.ey, r.ez, r.count);
  else if (isa == "avx2") gridSharmaLanesAvx2(g, dt, nsteps, r);
  else gridSharmaLanesAvx512(g, dt, nsteps, r);
  return true;
}

}  // namespace grin::apps
