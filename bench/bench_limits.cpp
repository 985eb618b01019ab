// grin bench limits: each workload's steps (or straight segments) per second per thread as a
// fraction of the bare loop that does only that work (bare.h, same binary, same flags), and the
// speed-up on 2 threads with the results compared bitwise.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <thread>
#include <time.h>

#include "bare.h"
#include "bare_native.h"
#include "bench.h"
#include "bench_camera.h"
#include "bench_stability.h"
#include "grid_steps.h"
#include "lanes.h"
#include "grin/error.h"
#include "grin/file.h"
#include "grin/light/photon_tracer.h"
#include "grin/media/analytic.h"
#include "grin/media/vdb.h"
#include "grin/media/voxelize.h"
#include "grin/random.h"
#include "grin/scene.h"

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace grin::apps {
namespace {

/// CPU time of the whole process (all threads), seconds: on a machine shared with other work
/// the wall time of a one-thread run is not its cost, its CPU time is.
double cpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}


/// One run of a workload on some threads: its work units (curved steps or straight segments),
/// its time, and a fingerprint of its results to compare bitwise between thread counts.
struct Run {
  double work = 0, seconds = 0, items = 0;
  double power = 0;        ///< received power summed over the receivers (photon workloads)
  double evaluations = 0;  ///< evaluations of n and grad n
  std::vector<double> result;
};

struct Workload {
  std::string name, unit, description, bare;
  std::string key;  ///< the --workloads name that selects it (empty: its name)
  double bareRate = 0;  ///< work units per second of the bare loop on one thread
  std::function<Run(int threads)> run;
};

/// The bare Sharma loop's steps per second on one core (CPU time, over `seconds` of it): in
/// arc-length steps, or (`fixedDt`) in the tracer's steps of constant dt.
double bareSharmaRate(double step, double seconds, bool fixedDt) {
  const double n0 = 1.5, g = 0.512076;
  const Seed seed{{0.1, 0.05, 0}, {0.1, 0.05, 1}};
  const long n = 200000;
  long total = 0;
  Vec3 end;
  double sink = 0;
  const double t0 = cpuSeconds();
  do {
    sink += fixedDt ? bareSharmaFixedDt(n0, g, seed, step, n, end) : bareSharma(n0, g, seed, step, n, end);
    total += n;
  } while (cpuSeconds() - t0 < seconds);
  const double dt = cpuSeconds() - t0;
  if (!(sink > 0)) std::printf("(bare loop: %g)\n", sink);
  return total / dt;
}

/// The same constant-dt loop compiled for this machine (bare_native.cpp), or 0 when this CPU
/// lacks what it was compiled for.
double bareSharmaNativeRate(double step, double seconds) {
  if (!bareNativeRunnable()) return 0.0;
  const double n0 = 1.5, g = 0.512076, origin[3] = {0.1, 0.05, 0}, dir[3] = {0.1, 0.05, 1};
  const long n = 200000;
  long total = 0;
  double end[3], sink = 0;
  const double t0 = cpuSeconds();
  do {
    sink += bareSharmaFixedDtNative(n0, g, origin, dir, step, n, end);
    total += n;
  } while (cpuSeconds() - t0 < seconds);
  const double dt = cpuSeconds() - t0;
  if (!(sink > 0)) std::printf("(bare loop: %g)\n", sink);
  return total / dt;
}

/// The bare stepped-fiber loop's segments per second on one core: photons from the scene's LED
/// disk (uniform on the disk, Lambertian), through the scene's shells.
double bareSteppedRate(const Scene& scene, double seconds, double& segmentsPerPhoton) {
  BareSteppedFiber f;
  std::vector<std::array<double, 4>> shells;  // radius, index, end faces (all one length here)
  for (const SceneObject& o : scene.geometry->objects()) {
    if (o.kind != SurfaceKind::Dielectric) continue;
    const double half = 0.5 * o.shape.length;
    shells.push_back({o.shape.radius, scene.media[o.insideMedium]->index(o.shape.center),
                      o.shape.center.z - half, o.shape.center.z + half});
  }
  if (shells.empty()) throw Error(scene.file + ": no dielectric shells for the bare loop");
  std::sort(shells.begin(), shells.end());
  for (const auto& sh : shells) {
    f.radius.push_back(sh[0]);
    f.index.push_back(sh[1]);
  }
  f.z0 = shells.back()[2];
  f.z1 = shells.back()[3];
  const LightSource& led = scene.sources.at(0);
  std::int64_t photons = 0, segments = 0;
  const double t0 = cpuSeconds();
  do {
    for (int i = 0; i < 4096; ++i, ++photons) {
      CounterRng rng(7, static_cast<std::uint64_t>(photons));
      const EmittedRay ray = led.emit(rng);
      segments += bareSteppedPhoton(f, ray.origin, normalize(ray.direction), rng);
    }
  } while (cpuSeconds() - t0 < seconds);
  const double dt = cpuSeconds() - t0;
  segmentsPerPhoton = double(segments) / double(photons);
  return segments / dt;
}

/// Mitsuba 3's particle tracer on the stepped fiber in air (bench/mitsuba_stepped.py run by the
/// bench venv's Python, scripts/bench-venv), or null when that venv is absent.
json mitsubaStepped(const char* argv0, const fs::path& sceneFile, const fs::path& outDir,
                    std::int64_t paths, int threads) {
  fs::path py, script;
  if (const char* p = std::getenv("GRIN_BENCH_PYTHON")) py = p;
  std::error_code ec;
  const fs::path exe = fs::canonical(fs::path(argv0), ec);
  const fs::path root = ec ? fs::current_path() : exe.parent_path().parent_path().parent_path();
  if (py.empty()) py = root / ".bench-venv/bin/python";
  script = root / "bench/mitsuba_stepped.py";
  if (!fs::exists(py) || !fs::exists(script)) {
    std::printf("Mitsuba comparison skipped: no bench venv (%s; make it with scripts/bench-venv)\n",
                py.string().c_str());
    return nullptr;
  }
  const fs::path out = outDir / "limits_mitsuba.json";
  fs::remove(out, ec);
  const std::string cmd = "\"" + py.string() + "\" \"" + script.string() + "\" \"" +
                          sceneFile.string() + "\" \"" + out.string() + "\" --paths " +
                          std::to_string(paths) + " --threads " + std::to_string(threads) +
                          " > /dev/null";
  std::printf("running Mitsuba's particle tracer on %s (%lld paths, %d threads)...\n",
              sceneFile.filename().string().c_str(), static_cast<long long>(paths), threads);
  std::fflush(stdout);
  if (std::system(cmd.c_str()) != 0 || !fs::exists(out)) {
    std::fprintf(stderr, "grin: warning: the Mitsuba run failed (%s); no comparison\n", cmd.c_str());
    return nullptr;
  }
  std::ifstream in(out);
  return json::parse(in);
}

/// n rays from a disk of radius 0.05 at height z, within 0.2 rad of the axis (the LED's kind of
/// rays), from counter stream `stream`.
std::vector<Seed> diskSeeds(int n, std::uint64_t stream, double z) {
  std::vector<Seed> seeds;
  for (int i = 0; i < n; ++i) {
    CounterRng rng(stream, std::uint64_t(i));
    const double r = 0.05 * std::sqrt(rng.uniform()), phi = 2 * kPi * rng.uniform();
    const double th = 0.2 * std::sqrt(rng.uniform()), ps = 2 * kPi * rng.uniform();
    seeds.push_back({{r * std::cos(phi), r * std::sin(phi), z},
                     {std::sin(th) * std::cos(ps), std::sin(th) * std::sin(ps), std::cos(th)}});
  }
  return seeds;
}

/// Tracer::traceAll of the seeds as a workload's run: its steps, and every ray's end point and
/// point count as the result compared between runs.
Run traceRun(const Tracer& tracer, const std::vector<Seed>& seeds, int threads) {
  TraceSummary sum;
  const auto paths = tracer.traceAll(seeds, threads, {}, &sum);
  Run r;
  r.work = double(sum.steps);
  r.evaluations = double(sum.evaluations);
  r.seconds = sum.seconds;
  r.items = double(sum.rays);
  for (const RayPath& p : paths) {
    r.result.push_back(p.end.r.x);
    r.result.push_back(p.end.r.y);
    r.result.push_back(p.end.r.z);
    r.result.push_back(double(p.r.size()));
  }
  return r;
}

Run photonRun(const Scene& scene, std::int64_t photons, int threads, bool segments) {
  PhotonSettings ps;
  ps.photons = photons;
  ps.threads = threads;
  ps.seed = 1;
  const RenderResult r = renderPhotons(scene, ps);
  Run out;
  out.work = double(segments ? r.stats.straightSegments : r.stats.steps);
  out.seconds = r.stats.seconds;
  out.items = double(r.stats.photons);
  out.evaluations = double(r.stats.evaluations);
  for (const ReceiverImage& img : r.receivers) {
    out.result.insert(out.result.end(), img.irradiance.begin(), img.irradiance.end());
    out.power += img.powerOnGrid;
  }
  return out;
}

/// A workload's 1-thread run, `copies` times at once on threads of their own, started together.
struct PairRun {
  std::vector<Run> runs;
  double seconds = 0;  ///< the slowest copy's time: until all are done
};

PairRun runPair(const std::function<Run(int threads)>& run, int copies) {
  PairRun out;
  out.runs.resize(std::size_t(copies));
  std::atomic<int> ready{0};
  std::vector<std::thread> th;
  for (int i = 0; i < copies; ++i)
    th.emplace_back([&, i] {
      ready.fetch_add(1);
      while (ready.load() < copies) std::this_thread::yield();
      out.runs[std::size_t(i)] = run(1);
    });
  for (std::thread& t : th) t.join();
  for (const Run& r : out.runs) out.seconds = std::max(out.seconds, r.seconds);
  return out;
}

}  // namespace

int runBenchLimits(const BenchOptions& o, const char* argv0) {
  fs::create_directories(o.outDir);
  const fs::path dir = scenesDir(argv0);
  const double scale = o.quick ? 0.1 : 1.0;
  const unsigned hw = std::max(1u, std::thread::hardware_concurrency());
  const int threads2 = 2;

  static const char* const kNames[] = {"trace_fast_path", "trace_recording", "render_graded",
                                       "render_graded_8cells", "render_stepped_air", "render_grid",
                                       "camera_grin", "trace_grid", "grid_steps", "grid_cache", "lanes"};
  for (const std::string& n : o.workloads)
    if (std::find(std::begin(kNames), std::end(kNames), n) == std::end(kNames))
      throw Error("bench limits: --workloads: unknown workload \"" + n + "\"");
  auto wanted = [&o](const std::string& n) {
    return o.workloads.empty() || std::find(o.workloads.begin(), o.workloads.end(), n) != o.workloads.end();
  };

  const Scene graded = loadScene((dir / "fiber_led.json").string());
  Scene graded8 = graded;
  graded8.settings.clearance = false;
  const Scene stepped = loadScene((dir / "stepped_fiber_air.json").string());
  // The graded fiber as a grid: fiber_led.json's medium voxelized at 0.02 mm, tricubic.
  Scene grid = graded;
  if (wanted("render_grid") || wanted("trace_grid")) {
    VoxelizeOptions vo;
    vo.region = {{-0.6, -0.6, 0}, {0.6, 0.6, 12.5}};
    vo.voxelSize = 0.02;
    vo.background = 1.45;
    vo.minIndex = 1.45;
    auto m = std::make_shared<VdbMedium>(voxelize(*graded.medium, vo), VdbInterpolation::Tricubic);
    grid.media[grid.ambient] = m;
    grid.medium = m;
  }
  CameraCase cam = wanted("camera_grin") ? fiberHalfPitchCase(o.quick) : CameraCase{};
  cam.in.maps = &cam.maps;

  std::vector<Workload> loads;
  // 1. grin trace's fast path: fiber rays, no surfaces, the end state only.
  {
    const double g = 0.512076, pitch = 2 * kPi / g, step = pitch / 50;
    auto fiber = std::make_shared<ParabolicMedium>(1.5, g, Vec3(), Vec3(0, 0, 1));
    const Box box{{-0.6, -0.6, 0}, {0.6, 0.6, 4 * pitch}};
    const int nRays = int(20000 * scale);
    const std::vector<Seed> seeds = diskSeeds(nRays, 3, 0.0);
    for (bool rec : {false, true}) {
      TraceSettings ts;
      ts.step = step;
      ts.record = rec;
      auto tracer = std::make_shared<Tracer>(fiber, box, ts);
      Workload w;
      w.name = rec ? "trace_recording" : "trace_fast_path";
      w.unit = "curved steps";
      w.description = std::string("grin trace's fast path: ") + std::to_string(nRays) +
                      " fiber rays of 4 pitches, 50 Sharma steps a pitch, no surfaces, " +
                      (rec ? "every point recorded" : "the end state only");
      w.bare = "sharma";
      w.run = [tracer, seeds](int threads) { return traceRun(*tracer, seeds, threads); };
      loads.push_back(w);
    }
  }
  const std::int64_t nPhotons = std::int64_t(100000 * scale);
  {
    Workload w;
    w.name = "render_graded";
    w.unit = "curved steps";
    w.description = "grin render data/scenes/fiber_led.json (graded fiber, analytic, a receiver plane)";
    w.bare = "sharma";
    const Scene* s = &graded;
    w.run = [s, nPhotons](int t) { return photonRun(*s, nPhotons, t, false); };
    loads.push_back(w);
    // The same without the clearance field (runs only where 8^3 mask cells are free): what
    // the clearance field gains, measured in the same run.
    w.name = "render_graded_8cells";
    w.description += ", TraceSettings::clearance off";
    const Scene* s8 = &graded8;
    w.run = [s8, nPhotons](int t) { return photonRun(*s8, nPhotons / 4, t, false); };
    loads.push_back(w);
  }
  {
    Workload w;
    w.name = "render_stepped_air";
    w.unit = "straight segments";
    w.description = "grin render data/scenes/stepped_fiber_air.json (ten cylinders in air, Lambertian LED)";
    w.bare = "stepped";
    const Scene* s = &stepped;
    w.run = [s, nPhotons](int t) { return photonRun(*s, 2 * nPhotons, t, true); };
    loads.push_back(w);
  }
  {
    Workload w;
    w.name = "render_grid";
    w.unit = "curved steps";
    w.description = "fiber_led.json with the fiber voxelized at 0.02 mm (OpenVDB, tricubic)";
    w.bare = "sharma";
    const Scene* s = &grid;
    w.run = [s, nPhotons](int t) { return photonRun(*s, nPhotons / 2, t, false); };
    loads.push_back(w);
  }
  if (wanted("trace_grid")) {
    // grin trace's fast path on the grid route: trace_fast_path's kind of rays (from the LED's
    // disk, within 0.2 rad of the axis) through render_grid's grid in the demo's steps, end
    // state only; in SIMD lanes where the CPU has AVX-512F (Tracer::laneMedium), and the same
    // rays one at a time beside it (trace_grid_one), the paths bit for bit the same.
    const int nRays = int(20000 * scale);
    const std::vector<Seed> seeds = diskSeeds(nRays, 5, 0.1);
    for (bool lanes : {true, false}) {
      TraceSettings ts;
      ts.step = graded.settings.step;
      ts.record = false;
      ts.lanes = lanes;
      auto tracer = std::make_shared<Tracer>(grid.medium, grid.bounds, ts);
      Workload w;
      w.name = lanes ? "trace_grid" : "trace_grid_one";
      w.key = "trace_grid";
      w.unit = "curved steps";
      w.description = std::to_string(nRays) + " LED rays through render_grid's grid (0.02 mm, tricubic), the end state only" +
                      (tracer->laneMedium() ? ", in lanes of eight" : ", one ray at a time");
      w.bare = "sharma";
      w.run = [tracer, seeds](int threads) { return traceRun(*tracer, seeds, threads); };
      loads.push_back(w);
    }
  }
  double camStepsPerPath = 0;
  if (wanted("camera_grin")) {
    // The camera's eye rays are curved: their steps per path, from tracing one ray a pixel
    // through the same world with the same settings (camera.h has no step count of its own).
    TraceSettings ts = cam.in.trace;
    ts.record = false;
    const Tracer tr(cam.in.world, cam.in.bounds, ts);
    std::int64_t steps = 0, n = 0;
    for (int py = 0; py < cam.cam.height; ++py)
      for (int px = 0; px < cam.cam.width; ++px, ++n) {
        CounterRng rng(1, static_cast<std::uint64_t>(n));
        steps += tr.trace(cam.cam.ray(px, py, rng)).steps;
      }
    camStepsPerPath = double(steps) / double(n);
    Workload w;
    w.name = "camera_grin";
    w.unit = "curved steps";
    w.description = "a camera image of a GRIN scene (bench camera's fiber_half_pitch: pinhole in a "
                    "parabolic fiber, Sharma step 0.01 mm; steps estimated from the primary rays)";
    w.bare = "sharma";
    CameraCase* c = &cam;
    const double spp = camStepsPerPath;
    w.run = [c, spp](int t) {
      RenderSettings s;
      s.threads = t;
      s.seed = 1;
      const CameraImage img = renderCamera(c->cam, c->in, s);
      Run r;
      r.items = double(img.eyePaths);
      r.work = spp * double(img.eyePaths);
      r.seconds = img.seconds;
      for (const auto& part : img.parts) r.result.insert(r.result.end(), part.begin(), part.end());
      return r;
    };
    loads.push_back(w);
  }

  // The bare loops, at each workload's step.
  const double bareSeconds = o.quick ? 0.1 : 0.5;
  double steppedSegmentsPerPhoton = 0;
  const double bareSteps = bareSharmaRate(2 * kPi / 0.512076 / 50, bareSeconds, false);
  const double bareFixedSteps = bareSharmaRate(2 * kPi / 0.512076 / 50, bareSeconds, true);
  const double bareSegments = bareSteppedRate(stepped, bareSeconds, steppedSegmentsPerPhoton);
  const double bareNativeSteps = bareSharmaNativeRate(2 * kPi / 0.512076 / 50, bareSeconds);
  if (bareNativeSteps > 0)
    std::printf("bare Sharma loop in constant dt compiled for this CPU (-march=native): %.2f M steps/s "
                "(%.1f ns a step), %.2fx this binary's\n", bareNativeSteps * 1e-6, 1e9 / bareNativeSteps,
                bareNativeSteps / bareFixedSteps);
  std::printf("bare loops (one thread, this binary): Sharma on the parabolic profile %.2f M steps/s "
              "(%.1f ns a step) in arc-length steps, %.2f M steps/s (%.1f ns) in the tracer's steps of "
              "constant dt; stepped fiber in air %.2f M segments/s (%.1f a photon)\n",
              bareSteps * 1e-6, 1e9 / bareSteps, bareFixedSteps * 1e-6, 1e9 / bareFixedSteps,
              bareSegments * 1e-6, steppedSegmentsPerPhoton);
  json out;
  out["benchmark"] = "limits";
  out["hardware_concurrency"] = hw;
  out["quick"] = o.quick;
  out["bare"] = {{"sharma_steps_per_second", bareSteps},
                 {"sharma_fixed_dt_steps_per_second", bareFixedSteps},
                 {"sharma_fixed_dt_native_steps_per_second", bareNativeSteps},
                 {"stepped_segments_per_second", bareSegments},
                 {"stepped_segments_per_photon", steppedSegmentsPerPhoton}};
  out["camera_steps_per_eye_path"] = camStepsPerPath;

  const int reps = o.quick ? 1 : 5;
  std::printf("rates per thread from CPU time (the machine may be shared); wall-clock speed-up on %d "
              "threads, and CPU time per unit of work on %d threads against 1 (1.00: no contention); "
              "each the best of %d runs of 1 and %d threads in turn\n",
              threads2, threads2, reps, threads2);
  std::printf("and the control: %d copies of the 1-thread run at once, their throughput against one "
              "copy alone (the most %d threads could gain on this host at that moment) and their "
              "CPU time per unit of work against 1\n", threads2, threads2);
  std::printf("(of bare: of the arc-length loop, or for straight segments of the bare ray tracer; "
              "of dt: of the loop in constant dt; of nat: of the constant-dt loop compiled for this CPU)\n");
  std::printf("%-20s %-18s %9s %10s %8s %6s %6s | %10s %8s %8s | %6s %8s %5s\n", "workload", "unit",
              "per item", "1 thr M/s", "of bare", "of dt", "of nat", "2 thr M/s", "speedup", "cpu 2/1",
              "copies", "cpu c/1", "same");
  json rows = json::array();
  // Rows whose 2-thread figure says more about the host than the code: more CPU per unit of
  // work on 2 threads (the two threads were slowed), or more than 2x (the 1-thread runs were).
  std::string slowed2, slowed1, hostLimited, copiesContend;
  const Workload* laneRuns[2] = {nullptr, nullptr};  // trace_grid, trace_grid_one
  for (Workload& w : loads) {
    if (!wanted(w.key.empty() ? w.name : w.key)) continue;
    w.bareRate = w.bare == "stepped" ? bareSegments : bareSteps;
    // 1 and 2 threads in turn, `reps` times: the best of each (the machine's disturbances
    // only ever add time), and every repeat's results compared with the first's.
    Run a, b;
    double cpu1 = INFINITY, cpu2 = INFINITY, cpuPair = INFINITY, pairSeconds = INFINITY;
    bool same = true;
    for (int rep = 0; rep < reps; ++rep) {
      for (int t : {1, threads2}) {
        const double c0 = cpuSeconds();
        Run x = w.run(t);
        const double cpu = cpuSeconds() - c0;
        Run& keep = t == 1 ? a : b;
        double& best = t == 1 ? cpu1 : cpu2;
        if (rep == 0)
          keep = x;
        else
          keep.seconds = std::min(keep.seconds, x.seconds);
        if (rep > 0 || t != 1) same = same && x.result == a.result && x.work == a.work;
        best = std::min(best, cpu);
      }
      // The control: the 1-thread run twice at once, as two independent copies sharing nothing
      // the code writes. What they lose against one copy alone is the host's (two cores of a
      // shared machine, one cache and memory), not the threading's.
      const double c0 = cpuSeconds();
      const PairRun p = runPair(w.run, threads2);
      const double cpu = cpuSeconds() - c0;
      for (const Run& x : p.runs) same = same && x.result == a.result && x.work == a.work;
      pairSeconds = std::min(pairSeconds, p.seconds);
      cpuPair = std::min(cpuPair, cpu);
    }
    const double r1 = a.work / cpu1, r2 = b.work / cpu2;
    if (w.name == "trace_grid") laneRuns[0] = &w;
    if (w.name == "trace_grid_one") laneRuns[1] = &w;
    const double frac = r1 / w.bareRate;
    const bool curved = w.bare == "sharma";
    const double fracFixed = curved ? r1 / bareFixedSteps : NAN;
    char ofDt[16] = "     -", ofNative[16] = "     -";
    if (curved) std::snprintf(ofDt, sizeof ofDt, "%5.1f%%", 100 * fracFixed);
    const double fracNative = curved && bareNativeSteps > 0 ? r1 / bareNativeSteps : NAN;
    if (fracNative == fracNative) std::snprintf(ofNative, sizeof ofNative, "%5.1f%%", 100 * fracNative);
    const double speedup = a.seconds / b.seconds, cpuRatio = (cpu2 / b.work) / (cpu1 / a.work);
    const double pairSpeedup = threads2 * a.seconds / pairSeconds;
    const double pairCpuRatio = (cpuPair / (threads2 * a.work)) / (cpu1 / a.work);
    std::printf("%-20s %-18s %9.1f %10.3f %7.1f%% %6s %6s | %10.3f %8.2f %8.2f | %6.2f %8.2f %5s\n",
                w.name.c_str(), w.unit.c_str(), a.work / std::max(a.items, 1.0), r1 * 1e-6,
                100 * frac, ofDt, ofNative, r2 * 1e-6, speedup, cpuRatio, pairSpeedup, pairCpuRatio,
                same ? "yes" : "NO");
    const bool hostSlowed2 = cpuRatio > 1.10, hostSlowed1 = speedup > 1.02 * threads2;
    // The control measures the host only where the copies' CPU per unit of work is that of one
    // copy alone: where it is more, something slowed them per unit of work (each other, through
    // memory or page faults, or the host), and their figure is inconclusive.
    const bool copiesSlowed = pairCpuRatio > 1.10;
    if (copiesSlowed) copiesContend += (copiesContend.empty() ? "" : ", ") + w.name;
    if (speedup < 1.9 && pairSpeedup < 1.9 && !copiesSlowed)
      hostLimited += (hostLimited.empty() ? "" : ", ") + w.name;
    if (hostSlowed2) slowed2 += (slowed2.empty() ? "" : ", ") + w.name;
    if (hostSlowed1) slowed1 += (slowed1.empty() ? "" : ", ") + w.name;
    rows.push_back({{"name", w.name}, {"unit", w.unit}, {"description", w.description},
                    {"host_slowed_2_threads", hostSlowed2}, {"host_slowed_1_thread", hostSlowed1},
                    {"copies_slowed_each_other", copiesSlowed},
                    {"items", a.items}, {"work", a.work}, {"work_per_item", a.work / std::max(a.items, 1.0)},
                    {"seconds_1_thread", a.seconds}, {"seconds_2_threads", b.seconds},
                    {"cpu_seconds_1_thread", cpu1}, {"cpu_seconds_2_threads", cpu2},
                    {"rate_per_thread_1", r1}, {"rate_per_thread_2", r2},
                    {"bare", w.bare}, {"bare_rate", w.bareRate}, {"fraction_of_bare", frac},
                    {"fraction_of_bare_fixed_dt", curved ? json(fracFixed) : json(nullptr)},
                    {"fraction_of_bare_fixed_dt_native", fracNative == fracNative ? json(fracNative) : json(nullptr)},
                    {"speedup_2_threads", speedup}, {"cpu_per_work_2_over_1", cpuRatio},
                    {"speedup_2_copies", pairSpeedup}, {"cpu_per_work_copies_over_1", pairCpuRatio},
                    {"seconds_2_copies", pairSeconds}, {"cpu_seconds_2_copies", cpuPair},
                    {"same_results", same}, {"received_power", a.power}, {"runs_each", reps},
                    {"evaluations_per_work", a.evaluations / std::max(a.work, 1.0)}});
  }
  if (!slowed2.empty())
    std::printf("cpu 2/1 above 1.10 (%s): the 2-thread runs took more CPU a unit of work, so the "
                "host slowed them and the speed-up understates the code's\n", slowed2.c_str());
  if (!hostLimited.empty())
    std::printf("below 1.9 on %d threads and as %d independent copies (%s): the host did not give "
                "%d full cores\n", threads2, threads2, hostLimited.c_str(), threads2);
  if (!copiesContend.empty())
    std::printf("cpu c/1 above 1.10 (%s): the copies took more CPU a unit of work than one alone "
                "(contention between them, or from the host): there the control is inconclusive\n",
                copiesContend.c_str());
  if (!slowed1.empty())
    std::printf("speed-up above %d (%s): the host slowed the 1-thread runs, so the speed-up "
                "overstates the code's\n", threads2, slowed1.c_str());
  // Rays in lanes against one at a time: the two workloads' 1-thread runs alternated, eleven
  // pairs, the least CPU time of each (the host's slow spells last longer than one row of the
  // table, so rows measured one after the other can differ by more than the code does).
  if (laneRuns[0] && laneRuns[1]) {
    double best[2] = {INFINITY, INFINITY}, work[2] = {0, 0};
    std::vector<double> ends[2];
    for (int rep = 0; rep < (o.quick ? 3 : 11); ++rep)
      for (int k : {0, 1}) {
        const double c0 = cpuSeconds();
        Run x = laneRuns[k]->run(1);
        best[k] = std::min(best[k], cpuSeconds() - c0);
        work[k] = x.work;
        ends[k] = std::move(x.result);
      }
    const bool same = ends[0] == ends[1] && work[0] == work[1];
    const double ratio = best[1] / best[0];
    std::printf("rays in lanes (trace_grid): %.2fx one ray at a time (trace_grid_one), one thread, %d alternations "
                "(%.3f against %.3f s CPU); end points bit for bit the same: %s\n",
                ratio, o.quick ? 3 : 11, best[0], best[1], same ? "yes" : "NO");
    out["trace_grid_lanes"] = {{"lanes_vs_one_at_a_time", ratio}, {"cpu_seconds_lanes", best[0]},
                               {"cpu_seconds_one_at_a_time", best[1]}, {"bitwise_equal", same}};
  }
  // Mitsuba 3 beside grin on the stepped fiber in air: photons (light paths) per second on 2
  // threads, wall clock, at about the same count.
  if (wanted("render_stepped_air")) {
    const std::int64_t paths = 2 * nPhotons;
    json mi = mitsubaStepped(argv0, dir / "stepped_fiber_air.json", o.outDir, paths, threads2);
    if (!mi.is_null()) {
      double grinRate = 0, grinPower = 0;
      for (const json& r : rows)
        if (r["name"] == "render_stepped_air") {
          grinRate = r["items"].get<double>() / r["seconds_2_threads"].get<double>();
          grinPower = r["received_power"].get<double>();
        }
      const double miRate = mi["paths_per_second"].get<double>();
      mi["grin_photons_per_second_2_threads"] = grinRate;
      mi["grin_received_power"] = grinPower;
      mi["grin_over_mitsuba"] = grinRate / miRate;
      std::printf("stepped fiber in air, %d threads: grin %.0f photons/s, %s %s ptracer %.0f paths/s "
                  "(%lld paths, %.1f s; first render with kernel compilation %.1f s): grin/Mitsuba "
                  "%.2f (target 2); received power grin %.4f W, Mitsuba %.4f W\n",
                  threads2, grinRate, mi["renderer"].get<std::string>().c_str(),
                  mi["variant"].get<std::string>().c_str(), miRate,
                  static_cast<long long>(mi["paths"].get<std::int64_t>()), mi["seconds"].get<double>(),
                  mi["seconds_first"].get<double>(), grinRate / miRate, grinPower,
                  mi["received_power"].get<double>());
    }
    out["mitsuba_stepped_air"] = mi;
  }
  // Grid stepping against OpenVDB's plain sampler path (item 5; grid_steps.h: the same grid, ray
  // and steps for every row, steps per CPU second, rows timed in turns).
  if (wanted("grid_steps")) {
    GridStepOptions go;
    go.seconds = o.quick ? 0.1 : 1.0;
    go.rounds = o.quick ? 1 : 5;
    go.all = false;
    const GridStepResult gs = measureGridSteps(go);
    printGridSteps(gs);
    json j = gridStepsJson(gs);
    j["bare_sharma_steps_per_second"] = bareSteps;
    j["bare_sharma_fixed_dt_native_steps_per_second"] = bareNativeSteps;
    std::printf("tricubic grid stepping %.2fx the plain OpenVDB sampler path (target 5; %.2fx in 50 steps "
                "a pitch), stored grad n %.2fx (%.2fx the derived), trilinear %.2fx; tricubic at %.1f%% of "
                "the bare Sharma loop in constant dt (%.1f%% of it compiled for this CPU)\n",
                j["ratio_tricubic_vs_plain"].get<double>(), j["ratio_tricubic_vs_plain_50_steps"].get<double>(),
                j["ratio_tricubic_stored_vs_plain"].get<double>(), j["ratio_stored_vs_derived_tricubic"].get<double>(),
                j["ratio_trilinear_vs_plain"].get<double>(), 100 * gs.rate("vdb_tricubic") / bareFixedSteps,
                bareNativeSteps > 0 ? 100 * gs.rate("vdb_tricubic") / bareNativeSteps : 0.0);
    out["grid_steps"] = j;
  }
  // The grid route against the size of its grid (grid_steps.h): 1e5 to 1e8 active voxels.
  if (wanted("grid_cache")) {
    GridCacheOptions co;
    if (o.quick) {
      co.voxelSizes = {0.04, 0.02, 0.01};
      co.rays = 500;
    }
    const std::vector<GridCacheRow> rows = measureGridCache(co);
    printGridCache(rows);
    json j = gridCacheJson(rows);
    j["bare_sharma_fixed_dt_steps_per_second"] = bareFixedSteps;
    out["grid_cache"] = j;
  }
  // Rays in SIMD lanes (lanes.h, a prototype): the bare constant-dt loop on 4096 fiber rays, one
  // ray a lane, for each instruction set this CPU has, against the scalar loop; CPU time, the
  // best of 3; every lane's end point compared bitwise with the scalar loop's.
  if (wanted("lanes")) {
    const int nr = 4096;
    const long ns = o.quick ? 50 : 400;
    const double g = 0.512076, step = 2 * kPi / g / 50;
    std::vector<double> x(nr), y(nr), z(nr), dx(nr), dy(nr), dz(nr), ex0(nr), ey0(nr), ez0(nr), ex(nr), ey(nr), ez(nr);
    for (int i = 0; i < nr; ++i) {
      CounterRng rng(3, i);
      const double r = 0.05 * std::sqrt(rng.uniform()), phi = 2 * kPi * rng.uniform();
      const double th = 0.2 * std::sqrt(rng.uniform()), ps = 2 * kPi * rng.uniform();
      x[i] = r * std::cos(phi);
      y[i] = r * std::sin(phi);
      z[i] = 0;
      dx[i] = std::sin(th) * std::cos(ps);
      dy[i] = std::sin(th) * std::sin(ps);
      dz[i] = std::cos(th);
    }
    json lanes = json::array();
    double scalarRate = 0;
    std::printf("rays in SIMD lanes (prototype, bench/lanes.h): bare Sharma in constant dt, %d fiber rays x %ld "
                "steps, one thread, CPU time\n  %-8s %6s %12s %10s %14s\n", nr, ns, "isa", "lanes", "M steps/s",
                "vs scalar", "ends bitwise");
    for (const char* isa : {"scalar", "sse2", "avx2", "avx512"}) {
      const int w = laneWidth(isa);
      if (!w) {
        std::printf("  %-8s %6s   (not on this CPU)\n", isa, "-");
        continue;
      }
      const bool scalar = std::string(isa) == "scalar";
      LaneRays rays{x.data(), y.data(), z.data(), dx.data(), dy.data(), dz.data(),
                    scalar ? ex0.data() : ex.data(), scalar ? ey0.data() : ey.data(), scalar ? ez0.data() : ez.data(), nr};
      double best = INFINITY;
      for (int rep = 0; rep < 3; ++rep) {
        const double c0 = cpuSeconds();
        sharmaLanes(isa, 1.5, g, step, ns, rays);
        best = std::min(best, cpuSeconds() - c0);
      }
      const double rate = double(nr) * double(ns) / best;
      if (scalar) scalarRate = rate;
      const bool same = scalar || (ex == ex0 && ey == ey0 && ez == ez0);
      std::printf("  %-8s %6d %12.2f %10.2f %14s\n", isa, w, rate * 1e-6, scalarRate > 0 ? rate / scalarRate : 0.0,
                  scalar ? "-" : same ? "yes" : "NO");
      lanes.push_back({{"isa", isa}, {"lanes", w}, {"steps_per_second", rate},
                       {"vs_scalar", scalarRate > 0 ? rate / scalarRate : 0.0}, {"bitwise_equal_to_scalar", same}});
    }
    out["lanes"] = {{"rays", nr}, {"steps_per_ray", ns}, {"rows", lanes}};

    // The grid step in lanes: the clad fiber's 0.02 mm grid (grid_steps.h) copied into a dense
    // float array, the tricubic kernel and the constant-dt Sharma step W rays a batch, against
    // the same kernel one ray at a time and against grin's grid medium (VdbMedium::transfer,
    // bricks) on the same voxels, seeds and steps.
    {
      openvdb::initialize();
      const double gc = cladFiberG(), pitch = 2 * kPi / gc, hv = 0.02;
      auto fiber = std::make_shared<ParabolicMedium>(kCladFiberN0, gc, Vec3(), Vec3(0, 0, 1));
      openvdb::FloatGrid::Ptr grid = voxelize(*fiber, cladFiberVoxels(hv));
      const VdbMedium vdb(grid, VdbInterpolation::Tricubic);
      const openvdb::CoordBBox bb = grid->evalActiveVoxelBoundingBox();
      const openvdb::Coord lo = bb.min().offsetBy(-3), dim = bb.dim().offsetBy(6);
      std::vector<float> dense(std::size_t(dim.x()) * std::size_t(dim.y()) * std::size_t(dim.z()));
      {
        auto acc = grid->getConstAccessor();
        std::size_t q = 0;
        for (int i = 0; i < dim.x(); ++i)
          for (int j = 0; j < dim.y(); ++j)
            for (int k = 0; k < dim.z(); ++k) dense[q++] = acc.getValue(lo.offsetBy(i, j, k));
      }
      const openvdb::Vec3d wo = grid->transform().indexToWorld(lo);
      const LaneGrid lg{dense.data(), dim.x(), dim.y(), dim.z(), wo[0], wo[1], wo[2], hv};
      const int ng = o.quick ? 512 : 4096;
      std::vector<double> gx(ng), gy(ng), gz(ng), tx(ng), ty(ng), tz(ng), e0x(ng), e0y(ng), e0z(ng), e1x(ng),
          e1y(ng), e1z(ng);
      for (int i = 0; i < ng; ++i) {
        CounterRng rng(7, std::uint64_t(i));
        const double r = 0.35 * std::sqrt(rng.uniform()), phi = 2 * kPi * rng.uniform();
        const double th = 0.1 * std::sqrt(rng.uniform()), ps = 2 * kPi * rng.uniform();
        gx[std::size_t(i)] = r * std::cos(phi);
        gy[std::size_t(i)] = r * std::sin(phi);
        gz[std::size_t(i)] = 0.1;
        const double n = fiber->index(Vec3(gx[std::size_t(i)], gy[std::size_t(i)], 0.1));
        tx[std::size_t(i)] = n * std::sin(th) * std::cos(ps);
        ty[std::size_t(i)] = n * std::sin(th) * std::sin(ps);
        tz[std::size_t(i)] = n * std::cos(th);
      }
      json grows = json::array();
      std::printf("the grid step in lanes (prototype): tricubic on the clad fiber's %.2f mm grid (dense floats), "
                  "constant-dt Sharma, %d rays x one pitch, one thread, CPU time; \"vs vdb\": against grin's grid "
                  "medium on the same voxels\n  %-8s %6s %8s %12s %10s %10s %14s %16s\n",
                  hv, ng, "isa", "lanes", "st/pitch", "M steps/s", "vs scalar", "vs vdb", "ends bitwise",
                  "max |end - vdb|");
      for (int perPitch : {50, 2000}) {
        const long nsg = perPitch;
        const double dt = pitch / perPitch / kCladFiberN0;
        // grin's grid medium, one ray at a time.
        double vdbBest = INFINITY;
        std::vector<Vec3> vdbEnd(static_cast<std::size_t>(ng));
        // The first pass builds the bricks the rays meet; it is not timed.
        for (int rep = -1; rep < (o.quick ? 1 : 3); ++rep) {
          const double c0 = cpuSeconds();
          const StepSpec spec;
          for (int i = 0; i < ng; ++i) {
            RayState st;
            st.r = Vec3(gx[std::size_t(i)], gy[std::size_t(i)], gz[std::size_t(i)]);
            st.T = Vec3(tx[std::size_t(i)], ty[std::size_t(i)], tz[std::size_t(i)]);
            IndexSample S;
            vdb.sample(st.r, 550, S);
            for (long k = 0; k < nsg; ++k) {
              const StepResult sr = vdb.transfer(st, S, dt, spec);
              st = sr.end;
              S = sr.endSample;
            }
            vdbEnd[std::size_t(i)] = st.r;
          }
          if (rep >= 0) vdbBest = std::min(vdbBest, cpuSeconds() - c0);
        }
        const double vdbRate = double(ng) * double(nsg) / vdbBest;
        std::printf("  %-8s %6s %8d %12.2f %10s %10.2f %14s %16s\n", "vdb", "1", perPitch, vdbRate * 1e-6, "-", 1.0,
                    "-", "-");
        double scalarGridRate = 0;
        for (const char* isa : {"scalar", "sse2", "avx2", "avx512"}) {
          const int w = laneWidth(isa);
          if (!w) continue;
          const bool scalar = std::string(isa) == "scalar";
          LaneRays rays{gx.data(), gy.data(), gz.data(), tx.data(), ty.data(), tz.data(),
                        scalar ? e0x.data() : e1x.data(), scalar ? e0y.data() : e1y.data(),
                        scalar ? e0z.data() : e1z.data(), ng};
          double best = INFINITY;
          for (int rep = 0; rep < (o.quick ? 1 : 3); ++rep) {
            const double c0 = cpuSeconds();
            gridSharmaLanes(isa, lg, dt, nsg, rays);
            best = std::min(best, cpuSeconds() - c0);
          }
          const double rate = double(ng) * double(nsg) / best;
          if (scalar) scalarGridRate = rate;
          const bool same = scalar || (e1x == e0x && e1y == e0y && e1z == e0z);
          double dev = 0;
          for (int i = 0; i < ng; ++i) {
            const std::size_t u = std::size_t(i);
            const Vec3 e = scalar ? Vec3(e0x[u], e0y[u], e0z[u]) : Vec3(e1x[u], e1y[u], e1z[u]);
            dev = std::max(dev, norm(e - vdbEnd[u]));
          }
          std::printf("  %-8s %6d %8d %12.2f %10.2f %10.2f %14s %16.2e\n", isa, w, perPitch, rate * 1e-6,
                      scalarGridRate > 0 ? rate / scalarGridRate : 0.0, rate / vdbRate, scalar ? "-" : same ? "yes" : "NO",
                      dev);
          grows.push_back({{"isa", isa}, {"lanes", w}, {"steps_per_pitch", perPitch}, {"steps_per_second", rate},
                           {"vs_scalar", scalarGridRate > 0 ? rate / scalarGridRate : 0.0},
                           {"vs_vdb_medium", rate / vdbRate}, {"vdb_medium_steps_per_second", vdbRate},
                           {"bitwise_equal_to_scalar", same}, {"max_end_deviation_from_vdb_mm", dev}});
        }
      }
      out["lanes"]["grid"] = {{"voxel_size_mm", hv}, {"rays", ng}, {"rows", grows}};
    }
  }
  double load[3] = {0, 0, 0};
  if (getloadavg(load, 3) > 0) out["load_average_1min"] = load[0];
  std::printf("load average %.2f on %u hardware threads (speed-ups mean little above ~0.5)\n", load[0], hw);
  out["workloads"] = rows;
  // Fractions of the constant-dt bare loop.
  out["targets"] = {{"render_graded_fraction", 0.50}, {"render_grid_fraction", 0.25},
                    {"trace_fast_path_fraction", 0.60}, {"speedup_2_threads", 1.9},
                    {"tricubic_vs_plain_sampler", 5.0}, {"stepped_air_vs_mitsuba", 2.0}};
  const fs::path js = fs::path(o.outDir) / "limits.json";
  writeTextAtomically(js.string(), out.dump(2) + "\n");
  std::printf("wrote %s\n", js.string().c_str());
  drawChart(argv0, "limits", js.string(), (fs::path(o.outDir) / "limits.png").string());
  if (out.contains("grid_cache"))
    drawChart(argv0, "grid_cache", js.string(), (fs::path(o.outDir) / "grid_cache.png").string());
  return 0;
}

}  // namespace grin::apps
