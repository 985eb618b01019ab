// grin bench vdb: the grid medium's speed and memory, all figures from one run, one thread.
//  1. Sharma steps per second along one fiber ray: the analytic medium, the grid medium
//     (trilinear, tricubic), and OpenVDB's plain path (GridSampler + BoxSampler on an n grid and
//     a stored grad n vector grid), with ratios (grid_steps.h defines the comparison).
//  2. The cost of one ray across a large, mostly constant grid (a lens, then a long slab of
//     constant index held as tiles) against the slab's length: curved steps stay with the varying
//     voxels, straight segments take the rest.
//  3. Memory against active voxels.
//  4. Error against cost: fixed-step Sharma rays along the fiber through its grid versions
//     (trilinear, tricubic, several voxel sizes), next to the analytic medium, against the exact
//     skew ray: end-point error against time and against evaluations of n and grad n.
//  5. The stored gradient (stored_gradient.h): grad n from a Vec3 grid made by central2 /
//     central4 beside n, against the kernel's derived gradient: steps per second (in 1), memory,
//     and error against cost (series "... +grad central2/4" in 4).
// JSON in <out>/vdb.json, the charts in <out>/vdb.png (grin.charts vdb) and
// <out>/vdb_speed_accuracy.png (the grid route's exit-point error against curved steps per
// second, trilinear and tricubic at each voxel size; grin.charts vdb_speed_accuracy).
#include "bench_vdb.h"

#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "bench_stability.h"
#include "grid_steps.h"
#include "grin/error.h"
#include "grin/exact.h"
#include "grin/file.h"
#include "grin/integrators.h"
#include "grin/media/analytic.h"
#include "grin/media/stored_gradient.h"
#include "grin/media/vdb.h"
#include "grin/media/voxelize.h"
#include "grin/tracer.h"

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace grin::apps {
namespace {

using Clock = std::chrono::steady_clock;

double seconds(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

constexpr double kN0 = kCladFiberN0;
double fiberG() { return cladFiberG(); }

}  // namespace

int runBenchVdb(const BenchOptions& o, const char* argv0) {
  openvdb::initialize();
  const double budget = o.quick ? 0.05 : 1.0;
  fs::create_directories(o.outDir);
  json out;
  out["benchmark"] = "vdb";
  out["threads"] = 1;
  out["quick"] = o.quick;

  // 1. Step speed (grid_steps.h: the same grid, ray and steps for every row, timed in turns).
  const double h = 0.02, g = fiberG();
  auto fiber = std::make_shared<ParabolicMedium>(kN0, g, Vec3(), Vec3(0, 0, 1));
  const VoxelizeOptions vo = cladFiberVoxels(h);
  {
    GridStepOptions go;
    go.seconds = budget;
    go.rounds = o.quick ? 1 : 5;
    const GridStepResult steps = measureGridSteps(go);
    printGridSteps(steps);
    const nlohmann::json& x = steps.extra;
    std::printf("  stored gradient: %.2f MB (Vec3 grid, %llu active voxels, made in %.3f s) beside n's %.2f MB; "
                "tricubic stored / derived %.2fx steps per second\n",
                x["stored_gradient"]["gradient_bytes"].get<double>() / 1048576.0,
                x["stored_gradient"]["gradient_active_voxels"].get<unsigned long long>(),
                x["stored_gradient"]["seconds_to_make_central4"].get<double>(),
                x["grid_bytes"].get<double>() / 1048576.0,
                steps.rate("vdb_tricubic_stored_grad_central4") / steps.rate("vdb_tricubic"));
    std::printf("  tricubic (bricks) vs OpenVDB QuadraticSampler (the plain smooth path): %.2fx\n",
                steps.rate("vdb_tricubic") / steps.rate("openvdb_quadratic_sampler"));
    std::printf("  bricks (tricubic medium): %zu built along the ray of %zu possible, %zu B each, %.2f MB "
                "beside the grid's %.2f MB\n", x["bricks_built"].get<std::size_t>(),
                x["bricks_possible"].get<std::size_t>(), x["brick_bytes_each"].get<std::size_t>(),
                x["brick_bytes"].get<double>() / 1048576.0, x["grid_bytes"].get<double>() / 1048576.0);
    out["step_speed"] = gridStepsJson(steps);
  }

  // 2. One ray across a mostly constant grid: a Luneburg lens (R 0.5, voxels 0.01) in air, then
  // a slab of index 1.33 of growing length filled as tiles. The ray goes along x.
  std::printf("\none ray across a mostly constant grid: lens R 0.5 then a slab n 1.33 (voxels 0.01)\n");
  std::printf("  %10s %10s %12s %10s %10s %12s %14s\n", "slab mm", "slab vox", "active vox",
              "curved", "straight", "us per ray", "naive steps");
  json cost = json::array();
  for (int slabVoxels : {128, 1024, 8192, 32768}) {
    VoxelizeOptions lo;
    lo.region = {{-0.6, -0.6, -0.6}, {0.6, 0.6, 0.6}};
    lo.voxelSize = 0.01;
    lo.background = 1.0;
    auto lg = voxelize(LuneburgMedium({}, 0.5), lo);
    // Slab from index x = 128 (x = 1.28 mm), 256 voxels square, as tiles where aligned.
    lg->tree().fill(openvdb::CoordBBox(openvdb::Coord(128, -128, -128),
                                       openvdb::Coord(128 + slabVoxels - 1, 127, 127)),
                    1.33f, true);
    std::shared_ptr<VdbMedium> m;
    try {
      m = std::make_shared<VdbMedium>(lg, VdbInterpolation::Tricubic);
    } catch (const Error& e) {  // the medium refuses tiles whose mask would be unbounded
      std::printf("  %10.2f %10d  refused by the grid medium: %s\n", slabVoxels * 0.01, slabVoxels, e.what());
      cost.push_back({{"slab_voxels", slabVoxels}, {"refused", e.what()}});
      continue;
    }
    const double xEnd = (128 + slabVoxels) * 0.01 + 1.0;
    TraceSettings cfg;
    cfg.step = 0.002;
    cfg.record = false;
    Tracer tr(m, {{-1, -1.5, -1.5}, {xEnd, 1.5, 1.5}}, cfg);
    const Seed seed{{-1, 0, 0}, {1, 0, 0}};  // through the lens centre: no deflection
    RayPath p;
    int reps = 0;
    const auto t1 = Clock::now();
    double el = 0;
    do {
      p = tr.trace(seed);
      ++reps;
      el = seconds(t1);
    } while (el < budget * 0.25 || reps < 3);
    const double us = el / reps * 1e6;
    const double naive = (xEnd + 1) / cfg.step;
    std::printf("  %10.2f %10d %12llu %10lld %10lld %12.1f %14.0f\n", slabVoxels * 0.01, slabVoxels,
                (unsigned long long)lg->activeVoxelCount(), (long long)p.steps,
                (long long)p.straightSegments, us, naive);
    cost.push_back({{"slab_voxels", slabVoxels}, {"ray_length", xEnd + 1}, {"active_voxels", lg->activeVoxelCount()},
                    {"curved_steps", p.steps}, {"straight_segments", p.straightSegments},
                    {"microseconds_per_ray", us}, {"naive_fixed_steps", naive},
                    {"memory_bytes", m->memoryBytes()}});
  }
  out["ray_cost"] = cost;

  // 3. Memory against active voxels.
  std::printf("\nmemory against active voxels (grid + varying-cell mask)\n");
  std::printf("  %-28s %12s %12s %12s %10s\n", "grid", "active vox", "leaves", "memory MB", "B/active");
  json mem = json::array();
  auto memRow = [&](const std::string& name, const std::shared_ptr<VdbMedium>& m) {
    const double mb = m->memoryBytes() / 1048576.0;
    const auto act = m->activeVoxelCount();
    std::printf("  %-28s %12llu %12zu %12.2f %10.2f\n", name.c_str(), (unsigned long long)act,
                std::size_t(m->grid().tree().leafCount()), mb, act ? m->memoryBytes() / double(act) : 0.0);
    mem.push_back({{"grid", name}, {"active_voxels", act}, {"leaves", m->grid().tree().leafCount()},
                   {"memory_bytes", m->memoryBytes()}, {"grid_bytes", m->grid().memUsage()}});
  };
  for (double hh : {0.04, 0.02, 0.01}) {
    VoxelizeOptions fo = vo;
    fo.voxelSize = hh;
    fo.region.hi.z = 3.3;
    char name[64];
    std::snprintf(name, sizeof name, "fiber 3 mm, h %.2f", hh);
    memRow(name, std::make_shared<VdbMedium>(voxelize(*fiber, fo), VdbInterpolation::Tricubic));
  }
  {
    auto cg = openvdb::FloatGrid::create(1.0f);
    cg->transform().preScale(0.01);
    cg->tree().fill(openvdb::CoordBBox(openvdb::Coord(0), openvdb::Coord(511)), 1.5f, true);
    memRow("constant block 512^3 (tiles)", std::make_shared<VdbMedium>(cg, VdbInterpolation::Tricubic));
  }
  out["memory"] = mem;

  // 4. Error against cost along the fiber: z from 0 to kLen, three skew rays in the core.
  {
    constexpr double kLen = 3.0;
    const Seed seeds[3] = {{{0.2, 0.05, 0}, {0.03, 0.1, 1}},
                           {{-0.1, 0.15, 0}, {0.05, -0.02, 1}},
                           {{0.0, -0.25, 0}, {-0.04, 0.06, 1}}};
    const Box box{{-1, -1, 0}, {1, 1, kLen}};
    const std::vector<double> steps = o.quick ? std::vector<double>{0.05, 0.01}
                                              : std::vector<double>{0.1, 0.05, 0.02, 0.01, 0.005};
    const std::vector<double> voxels = o.quick ? std::vector<double>{0.04}
                                               : std::vector<double>{0.08, 0.04, 0.02, 0.01};
    // One series: RMS relative end-point error (over the path length), time and evaluations
    // per ray, for each step.
    auto series = [&](const MediumPtr& m) {
      json rows = json::array();
      for (double step : steps) {
        TraceSettings cfg;
        cfg.step = step;
        cfg.record = false;
        const Tracer tr(m, box, cfg);
        double err2 = 0, evals = 0, curved = 0, length = 0;
        for (const Seed& sd : seeds) {
          const RayPath p = tr.trace(sd);
          RayState s0;
          s0.r = sd.origin;
          s0.T = normalize(sd.direction) * fiber->index(sd.origin);
          const RayState ex = exact::parabolic(kN0, g, s0, kLen / s0.T.z);
          err2 += norm2(p.end.r - ex.r);
          evals += double(p.evaluations);
          curved += double(p.steps);
          length += p.end.s;
        }
        int reps = 0;
        const auto t1 = Clock::now();
        double el = 0;
        do {
          for (const Seed& sd : seeds) tr.trace(sd);
          ++reps;
          el = seconds(t1);
        } while (el < budget * 0.05 || reps < 2);
        // CPU-clock rate of the curved steps (the chart of speed against accuracy).
        const double perRay = el / (3.0 * reps);
        rows.push_back({{"step", step},
                        {"relative_error", std::sqrt(err2 / 3) / (length / 3)},
                        {"exit_error_mm", std::sqrt(err2 / 3)},
                        {"seconds", perRay},
                        {"steps_per_second", perRay > 0 ? curved / 3 / perRay : 0.0},
                        {"evaluations", evals / 3},
                        {"curved_steps", curved / 3}});
      }
      return rows;
    };
    json ec;
    std::printf("\nerror against cost: Sharma along the fiber (3 skew rays, z 0 to %.0f mm), against the exact ray\n", kLen);
    std::printf("  %-26s %8s %14s %12s %12s\n", "medium", "step mm", "rel. error", "us per ray", "evals/ray");
    auto print = [&](const std::string& name, const json& rows) {
      for (const auto& r : rows)
        std::printf("  %-26s %8.3g %14.3e %12.2f %12.0f\n", name.c_str(), r["step"].get<double>(),
                    r["relative_error"].get<double>(), r["seconds"].get<double>() * 1e6,
                    r["evaluations"].get<double>());
    };
    ec["analytic"] = series(fiber);
    print("analytic", ec["analytic"]);
    for (double hh : voxels) {
      VoxelizeOptions fo = vo;
      fo.voxelSize = hh;
      fo.region = {{-0.7, -0.7, -0.3}, {0.7, 0.7, kLen + 0.3}};
      auto gg = voxelize(*fiber, fo);
      for (auto interp : {VdbInterpolation::Trilinear, VdbInterpolation::Tricubic}) {
        char name[64];
        std::snprintf(name, sizeof name, "%s h %.3g", interpolationName(interp), hh);
        ec[name] = series(std::make_shared<VdbMedium>(gg, interp));
        print(name, ec[name]);
      }
      for (auto st : {GradientStencil::Central2, GradientStencil::Central4}) {
        char name[64];
        std::snprintf(name, sizeof name, "tricubic+grad %s h %.3g", gradientStencilName(st), hh);
        ec[name] = series(std::make_shared<StoredGradientMedium>(
            std::make_shared<VdbMedium>(gg, VdbInterpolation::Tricubic), gradientGrid(*gg, st)));
        print(name, ec[name]);
      }
    }
    out["error_vs_cost"] = {{"length", kLen}, {"series", ec}};
  }

  const std::string path = (fs::path(o.outDir) / "vdb.json").string();
  writeTextAtomically(path, out.dump(2) + "\n");
  std::printf("\nwrote %s\n", path.c_str());
  if (!drawChart(argv0, "vdb", path, (fs::path(o.outDir) / "vdb.png").string())) return 2;
  if (!drawChart(argv0, "vdb_speed_accuracy", path, (fs::path(o.outDir) / "vdb_speed_accuracy.png").string()))
    return 2;
  return 0;
}

}  // namespace grin::apps
