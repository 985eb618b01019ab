// grin bench scaling: how cost grows with the work, all figures from one run.
//  1. cost of one ray against its length (fiber, 1 to 1000 pitches): fixed-step Sharma and the
//     adaptive integrator, time and evaluations per ray;
//  2. cost of a ray across a grid against the voxels it crosses (the trilinear fiber grid, lengths
//     of grid), against the analytic fiber;
//  3. threads: the same 40000 fiber rays on 1, 2, ... hardware threads: speed-up, and a check
//     that every end point is bitwise the same.
#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <thread>

#include "bench_stability.h"
#include "grin/media/analytic.h"
#include "grin/media/vdb.h"
#include "grin/media/voxelize.h"
#include "grin/tracer.h"

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace grin::apps {
namespace {

using Clock = std::chrono::steady_clock;

template <class F>
double bestOf(int reps, const F& f) {
  double best = 1e300;
  for (int i = 0; i < reps; ++i) {
    const auto t0 = Clock::now();
    f();
    best = std::min(best, std::chrono::duration<double>(Clock::now() - t0).count());
  }
  return best;
}

constexpr double kN0 = 1.5;
double fiberG() { return std::sqrt((1 - (1.45 * 1.45) / (kN0 * kN0)) / 0.25); }

}  // namespace

int runBenchScaling(const BenchOptions& o, const char* argv0) {
  fs::create_directories(o.outDir);
  json out;
  out["benchmark"] = "scaling";
  const unsigned hw = std::thread::hardware_concurrency();
  out["hardware_concurrency"] = hw;
  const double g = fiberG(), pitch = 2 * kPi / g;
  auto fiber = std::make_shared<ParabolicMedium>(kN0, g, Vec3(), Vec3(0, 0, 1));
  const Seed seed{{0.2, 0.05, 0}, {0.03, 0.1, 1}};
  const int reps = o.quick ? 1 : 3;

  // 1. ray length
  std::printf("cost against ray length (fiber, one ray, no recording)\n");
  json length = json::array();
  for (double pitches : o.quick ? std::vector<double>{1, 10} : std::vector<double>{1, 3, 10, 30, 100, 300, 1000}) {
    json row;
    row["pitches"] = pitches;
    row["length"] = pitches * pitch;
    for (IntegratorType t : {IntegratorType::Sharma, IntegratorType::Adaptive}) {
      TraceSettings cfg;
      cfg.integrator = t;
      cfg.step = pitch / 100;
      cfg.tolerance = 1e-9;
      cfg.maxPropagation = pitches * pitch;
      cfg.maxSteps = 100000000;
      cfg.record = false;
      Tracer tracer(fiber, {{-1, -1, -1}, {1, 1, 1e9}}, cfg);
      RayPath p;
      const double sec = bestOf(reps, [&] { p = tracer.trace(seed); });
      row[integratorName(t)] = {{"seconds", sec}, {"steps", p.steps}, {"evaluations", p.evaluations}};
      std::printf("  %6.0f pitches %-9s %9lld steps %10lld evaluations %10.3e s (%.1f ns/step)\n", pitches,
                  integratorName(t), (long long)p.steps, (long long)p.evaluations, sec, sec / p.steps * 1e9);
    }
    length.push_back(row);
  }
  out["length"] = length;

  // 2. voxels crossed: the trilinear fiber grid (h = 0.05) of growing length.
  std::printf("cost against voxels crossed (trilinear fiber grid, h = 0.05, Sharma step 0.01)\n");
  json voxels = json::array();
  for (double lz : o.quick ? std::vector<double>{2} : std::vector<double>{2, 4, 8, 16}) {
    VoxelizeOptions vo;
    vo.region = {{-0.7, -0.7, -0.3}, {0.7, 0.7, lz + 0.3}};
    vo.voxelSize = 0.05;
    vo.background = 1.45;
    vo.minIndex = 1.45;
    auto grid = std::make_shared<VdbMedium>(voxelize(*fiber, vo), VdbInterpolation::Trilinear);
    TraceSettings cfg;
    cfg.step = 0.01;
    cfg.record = false;
    const Box box{{-1, -1, 0}, {1, 1, lz}};
    Tracer tg(grid, box, cfg), ta(fiber, box, cfg);
    RayPath pg, pa;
    const double sg = bestOf(reps, [&] { pg = tg.trace(seed); });
    const double sa = bestOf(reps, [&] { pa = ta.trace(seed); });
    const double crossed = lz / 0.05;  // z faces; the ray is mostly along z
    voxels.push_back({{"length", lz}, {"voxels_along_z", crossed}, {"active_voxels", grid->activeVoxelCount()},
                      {"memory_bytes", grid->memoryBytes()}, {"grid_seconds", sg}, {"analytic_seconds", sa},
                      {"grid_steps", pg.steps}, {"ratio", sg / sa}});
    std::printf("  length %4.0f (%5.0f voxels along z, %8llu active, %.2f MB): grid %.3e s, analytic %.3e s, ratio %.1f\n",
                lz, crossed, (unsigned long long)grid->activeVoxelCount(), grid->memoryBytes() / 1048576.0, sg, sa, sg / sa);
  }
  out["voxels"] = voxels;

  // 3. threads
  const int nrays = o.quick ? 2000 : 40000;
  std::printf("threads: %d fiber rays, 2 pitches each, Sharma step pitch/100, recording on\n", nrays);
  std::vector<Seed> seeds;
  for (int i = 0; i < nrays; ++i) {
    const double a = 2 * kPi * i / nrays;
    seeds.push_back({{0.25 * std::cos(a * 7), 0.25 * std::sin(a * 3), 0}, {0.05 * std::sin(a), 0.05 * std::cos(a * 5), 1}});
  }
  TraceSettings cfg;
  cfg.step = pitch / 100;
  cfg.maxPropagation = 2 * pitch;
  Tracer tracer(fiber, {{-1, -1, -1}, {1, 1, 1e9}}, cfg);
  std::vector<RayPath> ref;
  json threads = json::array();
  double t1 = 0;
  for (unsigned n = 1; n <= std::max(2u, hw); ++n) {
    std::vector<RayPath> paths;
    const double sec = bestOf(reps, [&] { paths = tracer.traceAll(seeds, int(n)); });
    bool same = true;
    if (ref.empty()) { ref = paths; t1 = sec; }
    else
      for (int i = 0; i < nrays && same; ++i)
        same = ref[i].end.r.x == paths[i].end.r.x && ref[i].end.r.y == paths[i].end.r.y &&
               ref[i].end.r.z == paths[i].end.r.z && ref[i].r.size() == paths[i].r.size();
    threads.push_back({{"threads", n}, {"seconds", sec}, {"speedup", t1 / sec}, {"same_results", same}});
    std::printf("  %u threads: %.3f s, speed-up %.2f, same results as 1 thread: %s\n", n, sec, t1 / sec, same ? "yes" : "NO");
  }
  out["threads"] = threads;

  const fs::path jsonPath = fs::path(o.outDir) / "scaling.json";
  std::ofstream(jsonPath) << out.dump(1) << "\n";
  std::printf("wrote %s\n", jsonPath.string().c_str());
  drawChart(argv0, "scaling", jsonPath.string(), (fs::path(o.outDir) / "scaling.png").string());
  return 0;
}

}  // namespace grin::apps
