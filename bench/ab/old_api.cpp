// Compiled against the old checkout's headers with -Dgrin=grin_old (see run.sh).
#include "grin/media/vdb.h"
#include "old_api.h"
#include "rays.h"

void* oldMake(openvdb::FloatGrid::Ptr grid, bool trilinear) {
  using namespace grin;
  return new VdbMedium(grid, trilinear ? VdbInterpolation::Trilinear : VdbInterpolation::Tricubic);
}

void oldRun(void* medium, int rays, int nsteps, double dt, const double* r, const double* T, double n,
            const double* D, double* end) {
  using namespace grin;
  RayState s0;
  s0.r = Vec3(r[0], r[1], r[2]);
  s0.T = Vec3(T[0], T[1], T[2]);
  IndexSample S0;
  S0.n = n;
  S0.D = Vec3(D[0], D[1], D[2]);
  const Vec3 e = stepRays(*static_cast<const VdbMedium*>(medium), rays, nsteps, dt, s0, S0);
  end[0] = e.x;
  end[1] = e.y;
  end[2] = e.z;
}
