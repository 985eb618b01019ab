// grin bench vdb: the grid medium's speed and memory, all figures from one run, one thread.
//  1. Sharma steps per second along one fiber ray: the analytic medium, the grid medium
//     (trilinear, tricubic), and OpenVDB's plain path (GridSampler + BoxSampler on an n grid and
//     a stored grad n vector grid), with ratios.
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
// JSON in <out>/vdb.json, the chart in <out>/vdb.png (grin.charts vdb).
#include "bench_vdb.h"

#include <nlohmann/json.hpp>
#include <openvdb/tools/Interpolation.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "bench_stability.h"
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

// The demo fiber (n 1.50 on the axis, 1.45 at 0.5 mm), clad at 1.45.
constexpr double kN0 = 1.5;
double fiberG() { return std::sqrt((1 - (1.45 * 1.45) / (kN0 * kN0)) / 0.25); }

/// Steps per second of `nsteps` fixed Sharma steps from the fiber seed, repeated until `budget`.
template <class Step>
double stepsPerSecond(const Step& step, const Medium& ref, int nsteps, double dt, double budget,
                      Vec3* endOut = nullptr) {
  RayState s0;
  s0.r = Vec3(0.2, 0.05, 0.1);
  IndexSample S0;
  ref.sample(s0.r, 550, S0);
  s0.T = normalize(Vec3(0.03, 0.1, 1)) * S0.n;
  long long total = 0;
  const auto t0 = Clock::now();
  double el = 0;
  Vec3 end;
  do {
    RayState s = s0;
    IndexSample S = S0;
    for (int i = 0; i < nsteps; ++i) {
      StepResult r = step(s, S, dt);
      s = r.end;
      S = r.endSample;
    }
    end = s.r;
    total += nsteps;
    el = seconds(t0);
  } while (el < budget);
  if (endOut) *endOut = end;
  return total / el;
}

}  // namespace

int runBenchVdb(const BenchOptions& o, const char* argv0) {
  openvdb::initialize();
  const double budget = o.quick ? 0.05 : 1.0;
  fs::create_directories(o.outDir);
  json out;
  out["benchmark"] = "vdb";
  out["threads"] = 1;
  out["quick"] = o.quick;

  // 1. Step speed.
  const double h = 0.02, g = fiberG(), pitch = 2 * M_PI / g;
  auto fiber = std::make_shared<ParabolicMedium>(kN0, g, Vec3(), Vec3(0, 0, 1));
  VoxelizeOptions vo;
  vo.region = {{-0.7, -0.7, -0.3}, {0.7, 0.7, pitch + 0.3}};
  vo.voxelSize = h;
  vo.background = 1.45;
  vo.minIndex = 1.45;
  const auto t0 = Clock::now();
  auto grid = voxelize(*fiber, vo);
  const double tVox = seconds(t0);
  auto tril = std::make_shared<VdbMedium>(grid, VdbInterpolation::Trilinear);
  auto tric = std::make_shared<VdbMedium>(grid, VdbInterpolation::Tricubic);
  // The plain path: grad n stored in a vector grid (the analytic gradient at the voxels, which
  // is the plain path's best case), both sampled by GridSampler<Tree, BoxSampler> in world space.
  auto gradGrid = openvdb::Vec3SGrid::create(openvdb::Vec3s(0, 0, 0));
  gradGrid->setTransform(grid->transform().copy());
  {
    auto acc = gradGrid->getAccessor();
    for (auto it = grid->cbeginValueOn(); it; ++it) {
      const openvdb::Vec3d w = grid->transform().indexToWorld(it.getCoord());
      IndexSample S;
      fiber->sample(Vec3(w[0], w[1], w[2]), 550, S);
      acc.setValue(it.getCoord(), openvdb::Vec3s(float(S.grad().x), float(S.grad().y), float(S.grad().z)));
    }
  }
  const int nsteps = 2000;
  const double dt = pitch / nsteps / kN0;
  const StepSpec spec;
  Vec3 endA, endL, endC, endP;
  const double spsA = stepsPerSecond(
      [&](const RayState& s, const IndexSample& S, double d) { return fiber->transfer(s, S, d, spec); },
      *fiber, nsteps, dt, budget, &endA);
  const double spsL = stepsPerSecond(
      [&](const RayState& s, const IndexSample& S, double d) { return tril->transfer(s, S, d, spec); },
      *fiber, nsteps, dt, budget, &endL);
  const double spsC = stepsPerSecond(
      [&](const RayState& s, const IndexSample& S, double d) { return tric->transfer(s, S, d, spec); },
      *fiber, nsteps, dt, budget, &endC);
  Vec3 endLa, endCa, endQ;
  const double spsLa = stepsPerSecond(
      [&](const RayState& s, const IndexSample& S, double d) { return tril->transferByAccessor(s, S, d); },
      *fiber, nsteps, dt, budget, &endLa);
  const double spsCa = stepsPerSecond(
      [&](const RayState& s, const IndexSample& S, double d) { return tric->transferByAccessor(s, S, d); },
      *fiber, nsteps, dt, budget, &endCa);
  double spsP = 0, spsQ = 0;
  {
    // Accessors live as long as the samplers (GridSampler keeps a reference to its accessor).
    openvdb::FloatGrid::ConstAccessor nacc = grid->getConstAccessor();
    openvdb::Vec3SGrid::ConstAccessor gacc = gradGrid->getConstAccessor();
    openvdb::tools::GridSampler<openvdb::FloatGrid::ConstAccessor, openvdb::tools::BoxSampler>
        ns(nacc, grid->transform());
    openvdb::tools::GridSampler<openvdb::Vec3SGrid::ConstAccessor, openvdb::tools::BoxSampler>
        gs(gacc, gradGrid->transform());
    auto f = [&](const Vec3& r, IndexSample& S) {
      const openvdb::Vec3d w(r.x, r.y, r.z);
      S.n = ns.wsSample(w);
      const openvdb::Vec3s gr = gs.wsSample(w);
      S.setGradient(Vec3(gr[0], gr[1], gr[2]));
      return S.n > 0;
    };
    spsP = stepsPerSecond(
        [&](const RayState& s, const IndexSample& S, double d) { return stepSharma(f, s, S, d); },
        *fiber, nsteps, dt, budget, &endP);
    // Like with like for the smooth kernel: OpenVDB's own higher-order sampler (triquadratic,
    // 27 values) on the same two grids.
    openvdb::tools::GridSampler<openvdb::FloatGrid::ConstAccessor, openvdb::tools::QuadraticSampler>
        nq(nacc, grid->transform());
    openvdb::tools::GridSampler<openvdb::Vec3SGrid::ConstAccessor, openvdb::tools::QuadraticSampler>
        gq(gacc, gradGrid->transform());
    auto fq = [&](const Vec3& r, IndexSample& S) {
      const openvdb::Vec3d w(r.x, r.y, r.z);
      S.n = nq.wsSample(w);
      const openvdb::Vec3s gr = gq.wsSample(w);
      S.setGradient(Vec3(gr[0], gr[1], gr[2]));
      return S.n > 0;
    };
    spsQ = stepsPerSecond(
        [&](const RayState& s, const IndexSample& S, double d) { return stepSharma(fq, s, S, d); },
        *fiber, nsteps, dt, budget, &endQ);
  }
  // The stored gradient beside n: the same kernel for n, grad n interpolated from a Vec3 grid.
  const auto tGrad = Clock::now();
  auto grad4 = gradientGrid(*grid, GradientStencil::Central4);
  const double tGradMake = seconds(tGrad);
  auto grad2 = gradientGrid(*grid, GradientStencil::Central2);
  auto tricS = std::make_shared<StoredGradientMedium>(tric, grad4);
  auto trilS = std::make_shared<StoredGradientMedium>(tril, grad2);
  Vec3 endCs, endLs;
  const double spsCs = stepsPerSecond(
      [&](const RayState& s, const IndexSample& S, double d) { return tricS->transfer(s, S, d, spec); },
      *fiber, nsteps, dt, budget, &endCs);
  const double spsLs = stepsPerSecond(
      [&](const RayState& s, const IndexSample& S, double d) { return trilS->transfer(s, S, d, spec); },
      *fiber, nsteps, dt, budget, &endLs);
  std::printf("vdb step speed (Sharma, one thread, fiber grid h = %.3g mm, %llu active voxels, voxelized in %.3f s)\n",
              h, (unsigned long long)grid->activeVoxelCount(), tVox);
  std::printf("  %-34s %10s %10s %12s\n", "medium", "M steps/s", "vs plain", "end dev. mm");
  auto row = [&](const char* name, double sps, const Vec3& end) {
    std::printf("  %-34s %10.3f %10.2f %12.3e\n", name, sps * 1e-6, sps / spsP, norm(end - endA));
  };
  row("analytic parabolic", spsA, endA);
  row("vdb trilinear (grin, bricks)", spsL, endL);
  row("vdb tricubic (grin, bricks)", spsC, endC);
  row("vdb trilinear (grin, accessor)", spsLa, endLa);
  row("vdb tricubic (grin, accessor)", spsCa, endCa);
  row("OpenVDB GridSampler+BoxSampler", spsP, endP);
  row("OpenVDB GridSampler+QuadraticSampler", spsQ, endQ);
  row("vdb tricubic + stored grad central4", spsCs, endCs);
  row("vdb trilinear + stored grad central2", spsLs, endLs);
  std::printf("  stored gradient: %.2f MB (Vec3 grid, %llu active voxels, made in %.3f s) beside n's %.2f MB; "
              "tricubic stored / derived %.2fx steps per second\n",
              grad4->memUsage() / 1048576.0, (unsigned long long)grad4->activeVoxelCount(), tGradMake,
              grid->memUsage() / 1048576.0, spsCs / spsC);
  std::printf("  tricubic (bricks) vs OpenVDB QuadraticSampler (the plain smooth path): %.2fx\n", spsC / spsQ);
  std::printf("  bricks (tricubic medium): %zu built along the ray of %zu possible, %zu B each, %.2f MB "
              "beside the grid's %.2f MB\n", tric->bricksBuilt(), tric->brickCount(),
              std::size_t(VdbMedium::kBrick * 4 + VdbMedium::kFlags), tric->brickBytes() / 1048576.0,
              grid->memUsage() / 1048576.0);
  out["step_speed"] = {{"voxel_size", h},
                       {"active_voxels", grid->activeVoxelCount()},
                       {"steps_per_second",
                        {{"analytic", spsA}, {"vdb_trilinear", spsL}, {"vdb_tricubic", spsC},
                         {"vdb_trilinear_accessor", spsLa}, {"vdb_tricubic_accessor", spsCa},
                         {"openvdb_box_sampler", spsP}, {"openvdb_quadratic_sampler", spsQ},
                         {"vdb_tricubic_stored_grad_central4", spsCs},
                         {"vdb_trilinear_stored_grad_central2", spsLs}}},
                       {"stored_gradient",
                        {{"gradient_bytes", grad4->memUsage()}, {"index_bytes", grid->memUsage()},
                         {"gradient_active_voxels", grad4->activeVoxelCount()},
                         {"seconds_to_make_central4", tGradMake},
                         {"ratio_stored_vs_derived_tricubic", spsCs / spsC}}},
                       {"ratio_trilinear_vs_plain", spsL / spsP},
                       {"ratio_tricubic_vs_plain", spsC / spsP},
                       {"ratio_tricubic_vs_plain_quadratic", spsC / spsQ},
                       {"ratio_bricks_vs_accessor_trilinear", spsL / spsLa},
                       {"ratio_bricks_vs_accessor_tricubic", spsC / spsCa},
                       {"brick_bytes", tric->brickBytes()}, {"bricks_built", tric->bricksBuilt()},
                       {"bricks_possible", tric->brickCount()}, {"grid_bytes", grid->memUsage()},
                       {"ratio_analytic_vs_trilinear", spsA / spsL}};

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
        rows.push_back({{"step", step},
                        {"relative_error", std::sqrt(err2 / 3) / (length / 3)},
                        {"seconds", el / (3.0 * reps)},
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
  return 0;
}

}  // namespace grin::apps
