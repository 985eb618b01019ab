// Grid stepping of two builds in one process, alternated in short slices (bench/ab/run.sh).
//
// On this project's shared machine the speed of one process moves between two levels (about
// 4.2 and 6.2 M tricubic steps/s for the same binary, for seconds to minutes), so rates of
// separate processes do not compare. Here the old build (namespace grin_old) and the new one
// (this tree's library) step the same ray on the same grid in turns of `rays` rays, and the
// ratio is taken slice by slice: both sides of a slice see the same machine.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <time.h>
#include <vector>

#include "grin/media/analytic.h"
#include "grin/media/vdb.h"
#include "grin/media/voxelize.h"
#include "grid_steps.h"
#include "old_api.h"
#include "rays.h"

namespace {
double cpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}
}  // namespace

int main(int argc, char** argv) {
  using namespace grin;
  openvdb::initialize();
  const int slices = argc > 1 ? std::atoi(argv[1]) : 30, rays = argc > 2 ? std::atoi(argv[2]) : 20;
  const bool trilinear = argc > 3 && std::string(argv[3]) == "trilinear";
  // The grid and the ray of grin bench limits' grid_steps (bench/grid_steps.h): the clad fiber
  // at h = 0.02 mm.
  auto fiber = std::make_shared<ParabolicMedium>(apps::kCladFiberN0, apps::cladFiberG(), Vec3(), Vec3(0, 0, 1));
  auto grid = voxelize(*fiber, apps::cladFiberVoxels(0.02));
  auto m = std::make_shared<VdbMedium>(grid, trilinear ? VdbInterpolation::Trilinear : VdbInterpolation::Tricubic);
  void* old = oldMake(grid, trilinear);
  const apps::GridStepRay ray = apps::gridStepRay(*fiber);
  Vec3 endNew;
  double endOld[3];
  auto runNew = [&](int nr) { endNew = stepRays(*m, nr, ray.steps, ray.dt, ray.s0, ray.S0); };
  auto runOld = [&](int nr) {
    oldRun(old, nr, ray.steps, ray.dt, &ray.s0.r.x, &ray.s0.T.x, ray.S0.n, &ray.S0.D.x, endOld);
  };
  runNew(1);
  runOld(1);
  std::vector<double> rateNew, rateOld, ratio;
  for (int i = 0; i < slices; ++i) {
    const double t0 = cpuSeconds();
    runOld(rays);
    const double t1 = cpuSeconds();
    runNew(rays);
    const double t2 = cpuSeconds();
    rateOld.push_back(rays * ray.steps / (t1 - t0) * 1e-6);
    rateNew.push_back(rays * ray.steps / (t2 - t1) * 1e-6);
    ratio.push_back(rateNew.back() / rateOld.back());
  }
  const bool same = endOld[0] == endNew.x && endOld[1] == endNew.y && endOld[2] == endNew.z;
  std::printf("%s, %d slices of %d rays of %d steps: old %.3f, new %.3f M steps/s (medians); new/old %.3f "
              "(median of the slices; min %.3f, max %.3f); end points %s\n",
              trilinear ? "trilinear" : "tricubic", slices, rays, ray.steps, median(rateOld), median(rateNew),
              median(ratio), *std::min_element(ratio.begin(), ratio.end()),
              *std::max_element(ratio.begin(), ratio.end()), same ? "bit for bit equal" : "differ");
  return 0;
}
