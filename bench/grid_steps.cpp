// Grid stepping against OpenVDB's plain sampler path: see grid_steps.h for what is compared.
#include "grid_steps.h"

#include <openvdb/tools/Interpolation.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <time.h>

#include "grin/integrators.h"
#include "grin/media/analytic.h"
#include "grin/media/stored_gradient.h"
#include "grin/media/vdb.h"
#include "grin/media/voxelize.h"
#include "grin/random.h"

namespace grin::apps {
namespace {

double threadCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

constexpr double kN0 = kCladFiberN0;
double fiberG() { return cladFiberG(); }

/// Whole rays of `nsteps` steps from the seed until `budget` CPU seconds have passed; adds the
/// steps and the CPU time to the row, and sets its end point.
template <class Step>
void runRays(const Step& step, const RayState& s0, const IndexSample& S0, int nsteps, double dt,
             double budget, GridStepRow& row) {
  const double t0 = threadCpuSeconds();
  double el = 0;
  Vec3 end;
  do {
    RayState s = s0;
    IndexSample S = S0;
    for (int i = 0; i < nsteps; ++i) {
      const StepResult r = step(s, S, dt);
      s = r.end;
      S = r.endSample;
    }
    end = s.r;
    row.steps += nsteps;
    el = threadCpuSeconds() - t0;
  } while (el < budget);
  row.cpuSeconds += el;
  row.end = end;
}

}  // namespace

const GridStepRow* GridStepResult::row(const std::string& key) const {
  for (const GridStepRow& r : rows)
    if (r.key == key) return &r;
  return nullptr;
}

double GridStepResult::rate(const std::string& key) const {
  const GridStepRow* r = row(key);
  return r ? r->stepsPerSecond : 0.0;
}

double cladFiberG() { return std::sqrt((1 - (1.45 * 1.45) / (kCladFiberN0 * kCladFiberN0)) / 0.25); }

GridStepRay gridStepRay(const Medium& fiber) {
  GridStepRay ray;
  ray.dt = 2 * kPi / cladFiberG() / ray.steps / kCladFiberN0;
  ray.s0.r = Vec3(0.2, 0.05, 0.1);
  fiber.sample(ray.s0.r, 550, ray.S0);
  ray.s0.T = normalize(Vec3(0.03, 0.1, 1)) * ray.S0.n;
  return ray;
}

VoxelizeOptions cladFiberVoxels(double h) {
  const double pitch = 2 * kPi / cladFiberG();
  VoxelizeOptions vo;
  vo.region = {{-0.7, -0.7, -0.3}, {0.7, 0.7, pitch + 0.3}};
  vo.voxelSize = h;
  vo.background = 1.45;
  vo.minIndex = 1.45;
  return vo;
}

GridStepResult measureGridSteps(const GridStepOptions& o) {
  openvdb::initialize();
  GridStepResult res;
  const double h = 0.02, g = fiberG();
  auto fiber = std::make_shared<ParabolicMedium>(kN0, g, Vec3(), Vec3(0, 0, 1));
  const VoxelizeOptions vo = cladFiberVoxels(h);
  const auto t0 = std::chrono::steady_clock::now();
  auto grid = voxelize(*fiber, vo);
  res.voxelizeSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  auto tril = std::make_shared<VdbMedium>(grid, VdbInterpolation::Trilinear);
  auto tric = std::make_shared<VdbMedium>(grid, VdbInterpolation::Tricubic);
  // The plain path's gradient grid: the analytic gradient at the voxels (its best case).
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
  const auto tg = std::chrono::steady_clock::now();
  auto grad4 = gradientGrid(*grid, GradientStencil::Central4);
  const double tGradMake = std::chrono::duration<double>(std::chrono::steady_clock::now() - tg).count();
  auto grad2 = gradientGrid(*grid, GradientStencil::Central2);
  auto tricS = std::make_shared<StoredGradientMedium>(tric, grad4);
  auto trilS = std::make_shared<StoredGradientMedium>(tril, grad2);

  const GridStepRay ray = gridStepRay(*fiber);
  const int nsteps = ray.steps;
  const double dt = ray.dt;
  const RayState s0 = ray.s0;
  const IndexSample S0 = ray.S0;
  res.voxelSize = h;
  res.activeVoxels = grid->activeVoxelCount();
  res.stepsPerRay = nsteps;
  res.dt = dt;
  res.rounds = std::max(1, o.rounds);
  const StepSpec spec;

  // The plain path's samplers (accessors outlive the samplers, which keep references to them).
  openvdb::FloatGrid::ConstAccessor nacc = grid->getConstAccessor();
  openvdb::Vec3SGrid::ConstAccessor gacc = gradGrid->getConstAccessor();
  using openvdb::tools::BoxSampler;
  using openvdb::tools::GridSampler;
  using openvdb::tools::QuadraticSampler;
  GridSampler<openvdb::FloatGrid::ConstAccessor, BoxSampler> ns(nacc, grid->transform());
  GridSampler<openvdb::Vec3SGrid::ConstAccessor, BoxSampler> gs(gacc, gradGrid->transform());
  GridSampler<openvdb::FloatGrid::ConstAccessor, QuadraticSampler> nq(nacc, grid->transform());
  GridSampler<openvdb::Vec3SGrid::ConstAccessor, QuadraticSampler> gq(gacc, gradGrid->transform());
  auto plainBox = [&](const Vec3& r, IndexSample& S) {
    const openvdb::Vec3d w(r.x, r.y, r.z);
    S.n = ns.wsSample(w);
    const openvdb::Vec3s gr = gs.wsSample(w);
    S.setGradient(Vec3(gr[0], gr[1], gr[2]));
    return S.n > 0;
  };
  auto plainQuad = [&](const Vec3& r, IndexSample& S) {
    const openvdb::Vec3d w(r.x, r.y, r.z);
    S.n = nq.wsSample(w);
    const openvdb::Vec3s gr = gq.wsSample(w);
    S.setGradient(Vec3(gr[0], gr[1], gr[2]));
    return S.n > 0;
  };

  struct Entry {
    GridStepRow row;
    std::function<void(double, GridStepRow&)> run;
  };
  std::vector<Entry> entries;
  // `coarse`: the same ray in 50 steps (a render's step, 12 voxels: a new cell at every stage)
  // instead of 2000 (0.3 voxel: some nine evaluations a cell).
  auto addRay = [&](const std::string& key, const std::string& label, auto step, bool coarse) {
    Entry e;
    e.row.key = key;
    e.row.label = label;
    const int ns = coarse ? kCoarseSteps : nsteps;
    const double d = coarse ? dt * nsteps / kCoarseSteps : dt;
    e.run = [step, s0, S0, ns, d](double budget, GridStepRow& row) { runRays(step, s0, S0, ns, d, budget, row); };
    entries.push_back(std::move(e));
  };
  auto add = [&](const char* key, const char* label, auto step) {
    addRay(key, label, step, false);
    if (std::string(key) == "analytic" || std::string(key) == "vdb_trilinear" || std::string(key) == "vdb_tricubic" ||
        std::string(key) == "openvdb_box_sampler")
      addRay(std::string(key) + kCoarseSuffix, std::string(label) + ", 50 steps", step, true);
  };
  add("analytic", "analytic parabolic",
      [fiber, spec](const RayState& s, const IndexSample& S, double d) { return fiber->transfer(s, S, d, spec); });
  add("vdb_trilinear", "vdb trilinear (grin, bricks)",
      [tril, spec](const RayState& s, const IndexSample& S, double d) { return tril->transfer(s, S, d, spec); });
  add("vdb_tricubic", "vdb tricubic (grin, bricks)",
      [tric, spec](const RayState& s, const IndexSample& S, double d) { return tric->transfer(s, S, d, spec); });
  if (o.all) {
    add("vdb_trilinear_accessor", "vdb trilinear (grin, accessor)",
        [tril](const RayState& s, const IndexSample& S, double d) { return tril->transferByAccessor(s, S, d); });
    add("vdb_tricubic_accessor", "vdb tricubic (grin, accessor)",
        [tric](const RayState& s, const IndexSample& S, double d) { return tric->transferByAccessor(s, S, d); });
  }
  add("openvdb_box_sampler", "OpenVDB GridSampler+BoxSampler",
      [&plainBox](const RayState& s, const IndexSample& S, double d) { return stepSharma(plainBox, s, S, d); });
  if (o.all)
    add("openvdb_quadratic_sampler", "OpenVDB GridSampler+QuadraticSampler",
        [&plainQuad](const RayState& s, const IndexSample& S, double d) { return stepSharma(plainQuad, s, S, d); });
  add("vdb_tricubic_stored_grad_central4", "vdb tricubic + stored grad central4",
      [tricS, spec](const RayState& s, const IndexSample& S, double d) { return tricS->transfer(s, S, d, spec); });
  add("vdb_trilinear_stored_grad_central2", "vdb trilinear + stored grad central2",
      [trilS, spec](const RayState& s, const IndexSample& S, double d) { return trilS->transfer(s, S, d, spec); });

  const double slice = o.seconds / res.rounds;
  for (int round = 0; round < res.rounds; ++round)
    for (Entry& e : entries) e.run(slice, e.row);
  for (Entry& e : entries) {
    e.row.stepsPerSecond = e.row.cpuSeconds > 0 ? double(e.row.steps) / e.row.cpuSeconds : 0.0;
    res.rows.push_back(e.row);
  }
  res.extra = {{"stored_gradient",
                {{"gradient_bytes", grad4->memUsage()}, {"index_bytes", grid->memUsage()},
                 {"gradient_active_voxels", grad4->activeVoxelCount()},
                 {"seconds_to_make_central4", tGradMake}}},
               {"brick_bytes", tric->brickBytes()}, {"bricks_built", tric->bricksBuilt()},
               {"bricks_possible", tric->brickCount()}, {"grid_bytes", grid->memUsage()},
               {"brick_bytes_each", std::size_t(VdbMedium::kBrick * 4 + VdbMedium::kFlags)}};
  return res;
}

namespace {
/// The analytic row a row's end point is compared with (the one of the same step count).
const GridStepRow* analyticFor(const GridStepResult& r, const GridStepRow& row) {
  const std::string k = row.key, suf = kCoarseSuffix;
  const bool coarse = k.size() > suf.size() && k.compare(k.size() - suf.size(), suf.size(), suf) == 0;
  return r.row(coarse ? "analytic" + suf : std::string("analytic"));
}
}  // namespace

void printGridSteps(const GridStepResult& r) {
  const double plain = r.rate("openvdb_box_sampler");
  std::printf("grid stepping (Sharma, one thread, fiber grid h = %.3g mm, %llu active voxels; the same "
              "ray of %d steps for every row; steps per CPU second, %d rounds in turn)\n",
              r.voxelSize, (unsigned long long)r.activeVoxels, r.stepsPerRay, r.rounds);
  std::printf("  %-38s %10s %10s %14s\n", "medium", "M steps/s", "vs plain", "end dev. mm");
  for (const GridStepRow& row : r.rows) {
    const GridStepRow* a = analyticFor(r, row);
    const double base = row.key.find(kCoarseSuffix) != std::string::npos ? r.rate(std::string("openvdb_box_sampler") + kCoarseSuffix) : plain;
    std::printf("  %-38s %10.3f %10.2f %14.3e\n", row.label.c_str(), row.stepsPerSecond * 1e-6,
                base > 0 ? row.stepsPerSecond / base : 0.0, a ? norm(row.end - a->end) : 0.0);
  }
  std::printf("  (rows \"50 steps\": the same ray in 50 steps of 12 voxels, against the plain path's 50 steps)\n");
}

nlohmann::json gridStepsJson(const GridStepResult& r) {
  nlohmann::json sps, dev;
  for (const GridStepRow& row : r.rows) {
    const GridStepRow* a = analyticFor(r, row);
    sps[row.key] = row.stepsPerSecond;
    dev[row.key] = a ? norm(row.end - a->end) : 0.0;
  }
  const std::string c = kCoarseSuffix;
  const double plain = r.rate("openvdb_box_sampler");
  auto ratio = [&](const char* k, double base) { return base > 0 ? r.rate(k) / base : 0.0; };
  nlohmann::json j = {{"voxel_size", r.voxelSize},
                      {"active_voxels", r.activeVoxels},
                      {"steps_per_ray", r.stepsPerRay},
                      {"dt", r.dt},
                      {"rounds", r.rounds},
                      {"definition", "same grid, same ray, same steps (2000 Sharma steps of one dt; the *_50_steps rows: "
                                     "the same ray in 50 steps); "
                                     "steps per CPU second, rows timed in turns"},
                      {"steps_per_second", sps},
                      {"end_deviation_from_analytic", dev},
                      {"ratio_trilinear_vs_plain", ratio("vdb_trilinear", plain)},
                      {"ratio_tricubic_vs_plain", ratio("vdb_tricubic", plain)},
                      {"ratio_tricubic_vs_plain_50_steps",
                       ratio(("vdb_tricubic" + c).c_str(), r.rate("openvdb_box_sampler" + c))},
                      {"ratio_trilinear_vs_plain_50_steps",
                       ratio(("vdb_trilinear" + c).c_str(), r.rate("openvdb_box_sampler" + c))},
                      {"ratio_tricubic_stored_vs_plain", ratio("vdb_tricubic_stored_grad_central4", plain)},
                      {"ratio_analytic_vs_trilinear", ratio("analytic", r.rate("vdb_trilinear"))},
                      {"ratio_stored_vs_derived_tricubic",
                       ratio("vdb_tricubic_stored_grad_central4", r.rate("vdb_tricubic"))}};
  if (r.row("openvdb_quadratic_sampler"))
    j["ratio_tricubic_vs_plain_quadratic"] = ratio("vdb_tricubic", r.rate("openvdb_quadratic_sampler"));
  if (r.row("vdb_tricubic_accessor")) {
    j["ratio_bricks_vs_accessor_trilinear"] = ratio("vdb_trilinear", r.rate("vdb_trilinear_accessor"));
    j["ratio_bricks_vs_accessor_tricubic"] = ratio("vdb_tricubic", r.rate("vdb_tricubic_accessor"));
  }
  for (auto it = r.extra.begin(); it != r.extra.end(); ++it) j[it.key()] = it.value();
  return j;
}

std::vector<GridCacheRow> measureGridCache(const GridCacheOptions& o) {
  openvdb::initialize();
  const double g = fiberG(), pitch = 2 * kPi / g;
  auto fiber = std::make_shared<ParabolicMedium>(kN0, g, Vec3(), Vec3(0, 0, 1));
  const StepSpec spec;
  std::vector<GridCacheRow> rows;
  for (double h : o.voxelSizes) {
    const auto t0 = std::chrono::steady_clock::now();
    openvdb::FloatGrid::Ptr grid = voxelize(*fiber, cladFiberVoxels(h));
    const double tVox = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    for (VdbInterpolation kernel : {VdbInterpolation::Trilinear, VdbInterpolation::Tricubic}) {
      for (double vps : {12.0, 0.3}) {
        // A medium of its own for each row, so that its first pass meets no brick built.
        const auto m = std::make_shared<VdbMedium>(grid, kernel);
        GridCacheRow row;
        row.voxelSize = h;
        row.activeVoxels = grid->activeVoxelCount();
        row.gridBytes = grid->memUsage();
        row.kernel = kernel == VdbInterpolation::Tricubic ? "tricubic" : "trilinear";
        row.voxelsPerStep = vps;
        row.rays = vps >= 1 ? o.rays : std::max(1, o.rays / 10);
        row.voxelizeSeconds = tVox;
        const double step = vps * h;
        const int nsteps = int(pitch / step);
        // Seeds over the core (r <= 0.35 mm, tilted up to 0.1 rad): every ray stays inside the
        // graded core (its radius stays below 0.41 mm), so every step is a curved grid step.
        std::vector<RayState> s0(std::size_t(row.rays));
        std::vector<IndexSample> S0(s0.size());
        for (int i = 0; i < row.rays; ++i) {
          CounterRng rng(7, std::uint64_t(i));
          const double r = 0.35 * std::sqrt(rng.uniform()), phi = 2 * kPi * rng.uniform();
          const double th = 0.1 * std::sqrt(rng.uniform()), ps = 2 * kPi * rng.uniform();
          s0[std::size_t(i)].r = Vec3(r * std::cos(phi), r * std::sin(phi), 0.1);
          fiber->sample(s0[std::size_t(i)].r, 550, S0[std::size_t(i)]);
          s0[std::size_t(i)].T =
              Vec3(std::sin(th) * std::cos(ps), std::sin(th) * std::sin(ps), std::cos(th)) * S0[std::size_t(i)].n;
        }
        const double dt = step / kN0;
        // One pass over the rays, each traced alone; keeps their end points.
        std::vector<Vec3> ends(s0.size());
        auto pass = [&] {
          const double c0 = threadCpuSeconds();
          for (std::size_t i = 0; i < s0.size(); ++i) {
            RayState s = s0[i];
            IndexSample S = S0[i];
            for (int k = 0; k < nsteps; ++k) {
              const StepResult r = m->transfer(s, S, dt, spec);
              s = r.end;
              S = r.endSample;
            }
            ends[i] = s.r;
          }
          row.steps = std::int64_t(s0.size()) * nsteps;
          return double(row.steps) / std::max(1e-9, threadCpuSeconds() - c0);
        };
        row.coldStepsPerSecond = pass();
        row.warmStepsPerSecond = pass();
        // A wavefront of kGroup rays: each stage of the Sharma step taken for every ray of the
        // group before the next stage, so that the stage's points are known (and, with
        // `prefetch`, their voxel values requested) for all of them at once. The stages'
        // arithmetic is stepSharmaInto's, so the end points must be the plain loop's bit for bit.
        auto wavefront = [&](bool prefetch, bool& same) {
          constexpr int kGroup = 8;
          const double c0 = threadCpuSeconds();
          same = true;
          for (std::size_t g0 = 0; g0 + kGroup <= s0.size(); g0 += kGroup) {
            RayState s[kGroup];
            IndexSample S[kGroup], S2[kGroup], S3[kGroup];
            Vec3 A[kGroup], B[kGroup], p[kGroup], r3[kGroup], re[kGroup];
            for (int k = 0; k < kGroup; ++k) {
              s[k] = s0[g0 + std::size_t(k)];
              S[k] = S0[g0 + std::size_t(k)];
            }
            const double h = dt;
            for (int step = 0; step < nsteps; ++step) {
              for (int k = 0; k < kGroup; ++k) {
                A[k] = S[k].D * h;
                p[k] = s[k].r + s[k].T * (0.5 * h) + A[k] * (0.125 * h);
                if (prefetch) m->prefetch(p[k]);
              }
              for (int k = 0; k < kGroup; ++k) {
                m->eval(p[k], S2[k]);
                B[k] = S2[k].D * h;
                re[k] = s[k].r + (s[k].T + (A[k] + 2.0 * B[k]) * (1.0 / 6.0)) * h;
                r3[k] = s[k].r + s[k].T * h + B[k] * (0.5 * h);
                if (prefetch) {
                  m->prefetch(r3[k]);
                  m->prefetch(re[k]);
                }
              }
              for (int k = 0; k < kGroup; ++k) {
                m->eval(r3[k], S3[k]);
                m->eval(re[k], S[k]);
                const Vec3 C = S3[k].D * h;
                s[k].T = s[k].T + (A[k] + 4.0 * B[k] + C) * (1.0 / 6.0);
                s[k].r = re[k];
              }
            }
            for (int k = 0; k < kGroup; ++k) {
              const Vec3& e = ends[g0 + std::size_t(k)];
              same = same && s[k].r.x == e.x && s[k].r.y == e.y && s[k].r.z == e.z;
            }
          }
          const std::int64_t steps = std::int64_t(s0.size() / kGroup * kGroup) * nsteps;
          return double(steps) / std::max(1e-9, threadCpuSeconds() - c0);
        };
        bool sameW = false, sameP = false;
        row.wavefrontStepsPerSecond = wavefront(false, sameW);
        row.prefetchStepsPerSecond = wavefront(true, sameP);
        row.wavefrontBitwise = sameW && sameP;
        row.brickBytes = m->brickBytes();
        rows.push_back(row);
      }
    }
  }
  return rows;
}

void printGridCache(const std::vector<GridCacheRow>& rows) {
  std::printf("the grid route as the grid outgrows the caches (clad fiber, Sharma in fixed steps, one thread, "
              "CPU time; cold: the first pass, building the bricks it meets; warm: the second)\n");
  std::printf("  (wave: 8 rays a stage at a time; +pf: the same with each stage's voxel values prefetched; "
              "same: their end points bitwise the plain loop's)\n");
  std::printf("  %8s %12s %9s %9s %-9s %7s %6s %9s %9s %8s %9s %9s %5s\n", "h mm", "active vox", "grid MB",
              "brick MB", "kernel", "vox/st", "rays", "cold M/s", "warm M/s", "ns/step", "wave M/s", "+pf M/s",
              "same");
  for (const GridCacheRow& r : rows)
    std::printf("  %8.4f %12llu %9.1f %9.1f %-9s %7.1f %6d %9.3f %9.3f %8.1f %9.3f %9.3f %5s\n", r.voxelSize,
                (unsigned long long)r.activeVoxels, double(r.gridBytes) * 1e-6, double(r.brickBytes) * 1e-6,
                r.kernel.c_str(), r.voxelsPerStep, r.rays, r.coldStepsPerSecond * 1e-6, r.warmStepsPerSecond * 1e-6,
                r.warmStepsPerSecond > 0 ? 1e9 / r.warmStepsPerSecond : 0.0, r.wavefrontStepsPerSecond * 1e-6,
                r.prefetchStepsPerSecond * 1e-6, r.wavefrontBitwise ? "yes" : "NO");
}

nlohmann::json gridCacheJson(const std::vector<GridCacheRow>& rows) {
  nlohmann::json a = nlohmann::json::array();
  for (const GridCacheRow& r : rows)
    a.push_back({{"voxel_size_mm", r.voxelSize}, {"active_voxels", r.activeVoxels}, {"grid_bytes", r.gridBytes},
                 {"brick_bytes", r.brickBytes}, {"kernel", r.kernel}, {"voxels_per_step", r.voxelsPerStep},
                 {"rays", r.rays}, {"steps_per_pass", r.steps}, {"cold_steps_per_second", r.coldStepsPerSecond},
                 {"warm_steps_per_second", r.warmStepsPerSecond},
                 {"wavefront_steps_per_second", r.wavefrontStepsPerSecond},
                 {"wavefront_prefetch_steps_per_second", r.prefetchStepsPerSecond},
                 {"wavefront_bitwise_equal", r.wavefrontBitwise}, {"voxelize_seconds", r.voxelizeSeconds}});
  return {{"definition",
           "clad fiber voxelized at each voxel size; rays over its core, one pitch of fixed Sharma steps of "
           "0.3 or 12 voxels; steps per CPU second of one thread; cold = first pass (bricks built as met), "
           "warm = second pass; wavefront: 8 rays a Sharma stage at a time, without and with each stage's voxel "
           "values prefetched"},
          {"rows", a}};
}

}  // namespace grin::apps
