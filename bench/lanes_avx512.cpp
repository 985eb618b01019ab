// The lane loop for avx512 (lanes.h), compiled with that instruction set and no fused multiply-adds
// (bench/CMakeLists.txt); called only when the CPU has it.
#include "lanes.h"
#include "lanes_impl.h"

namespace grin::apps {

void sharmaLanesAvx512(double n0, double g, double step, long nsteps, const LaneRays& r) {
  lanes_detail::sharmaBatch<xsimd::avx512f>(n0, g, step, nsteps, r.x, r.y, r.z, r.dx, r.dy, r.dz, r.ex, r.ey, r.ez,
                                       r.count);
}

void gridSharmaLanesAvx512(const LaneGrid& g, double dt, long nsteps, const LaneRays& r) {
  const lanes_detail::LaneGridView v{g.values, g.nx, g.ny, g.nz, g.ox, g.oy, g.oz, 1.0 / g.h};
  lanes_detail::gridSharmaBatch<xsimd::batch<double, xsimd::avx512f>>(v, dt, nsteps, r.x, r.y, r.z, r.dx, r.dy, r.dz,
                                                                     r.ex, r.ey, r.ez, r.count);
}

}  // namespace grin::apps
