// Compiled against the old checkout's headers with -Dgrin=grin_old (see run.sh).
#include "grin/integrators.h"
#include "grin/media/vdb.h"
#include "old_api.h"

void* oldMake(openvdb::FloatGrid::Ptr grid, bool trilinear) {
  using namespace grin;
  return new VdbMedium(grid, trilinear ? VdbInterpolation::Trilinear : VdbInterpolation::Tricubic);
}

void oldRun(void* medium, int rays, int nsteps, double dt, const double* r, const double* T, double n,
            const double* D, double* end) {
  using namespace grin;
  const VdbMedium* m = static_cast<const VdbMedium*>(medium);
  const StepSpec spec;
  RayState s0;
  s0.r = Vec3(r[0], r[1], r[2]);
  s0.T = Vec3(T[0], T[1], T[2]);
  IndexSample S0;
  S0.n = n;
  S0.D = Vec3(D[0], D[1], D[2]);
  for (int k = 0; k < rays; ++k) {
    RayState s = s0;
    IndexSample S = S0;
    for (int i = 0; i < nsteps; ++i) {
      const StepResult q = m->transfer(s, S, dt, spec);
      s = q.end;
      S = q.endSample;
    }
    end[0] = s.r.x;
    end[1] = s.r.y;
    end[2] = s.r.z;
  }
}
