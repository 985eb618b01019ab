// The grin command line: trace (ray paths to VTP + PNG), bench (speed against accuracy).
#include <CLI/CLI.hpp>
#include <vtkObject.h>

#include <malloc.h>

#include <chrono>
#include <climits>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <optional>

#include "bench.h"
#include "bench_vdb.h"
#include "bench_camera.h"
#include "bench_geometry.h"
#include "bench_stability.h"
#include "convert.h"
#include "checks.h"
#include "parallel.h"
#include "progress.h"
#include "python_command.h"
#include "render.h"
#include "trace_pieces.h"
#include "schlieren.h"
#include "grin/error.h"
#include "grin/file.h"
#include "grin/media/vdb.h"
#include "grin/scene.h"
#include "grin_vtk/messages.h"
#include "grin_vtk/image.h"
#include "grin_vtk/paths.h"

namespace fs = std::filesystem;

namespace {

struct TraceOptions {
  std::string scene, output, png, integrator, compression = "lz4", pngPlane;
  double step = 0, tolerance = 0, maxPropagation = 0;
  long long maxSteps = 0;
  int threads = 0;
  long long seed = -1;
  double maxMemoryGB = grin::apps::kDefaultMaxMemoryGB;
  bool overwrite = false, quiet = false, noPng = false;
};

/// The large allocations of a trace: the seeds and the recorded paths (points of about 170
/// bytes with their VTK copy; a ray's points estimated as one box diagonal in steps, plus 100
/// for segments and surfaces, at most max_steps).
std::vector<grin::apps::MemoryItem> traceMemory(const grin::Scene& scene) {
  const grin::TraceSettings& cfg = scene.settings;
  const double rays = double(scene.seeds.size());
  const double byLength = grin::norm(scene.bounds.extent()) / cfg.step + 100;
  const double points = std::fmin(double(cfg.maxSteps), byLength);
  char what[96];
  std::snprintf(what, sizeof what, "%.0f rays of up to %.3g points", rays, points);
  return {{"/seeds", rays * sizeof(grin::Seed), "the seeds"},
          {double(cfg.maxSteps) < byLength ? "/integrator/max_steps" : "/integrator/step",
           rays * points * 170, what}};
}

/// Reads the scene with the command line's replacements; on the process that writes, checks
/// every output first (grin/file.h).
grin::Scene prepareTrace(const TraceOptions& o, const std::vector<std::string>& files, bool writer,
                         std::optional<grin::OutputSet>& outputSet) {
  if (writer) {
    grin::OutputSet& outputs = outputSet.emplace(o.overwrite);
    outputs.addInput(o.scene);
    for (const auto& f : files) outputs.add(f);
    outputs.check();
  }
  grin::Scene scene = grin::loadScene(
      o.scene, o.seed >= 0 ? std::optional<std::uint64_t>(static_cast<std::uint64_t>(o.seed))
                           : std::nullopt);
  grin::TraceOverrides given;  // an option left out is 0 or empty
  if (!o.integrator.empty()) given.integrator = o.integrator;
  if (o.step > 0) given.step = o.step;
  if (o.tolerance > 0) given.tolerance = o.tolerance;
  if (o.maxSteps > 0) given.maxSteps = o.maxSteps;
  if (o.maxPropagation > 0) given.maxPropagation = o.maxPropagation;
  scene.settings = grin::applyOverrides(scene.settings, scene.bounds, given, grin::apps::kOptionNames);

  if (writer) {
    for (const auto& f : scene.inputFiles) outputSet->addInput(f);
    outputSet->check();
  }
  grin::apps::checkMemory(o.scene, traceMemory(scene), o.maxMemoryGB);
  return scene;
}

int runTrace(const TraceOptions& o) {
  // Under mpiexec each process traces a contiguous range of the seeds and rank 0 writes them
  // all (trace_pieces.h): as one .vtp, or as a .pvtp with one piece per process.
  using grin::apps::Ranks;
  const bool writer = Ranks::root();
  std::string png = o.png;
  if (png.empty() && !o.noPng) png = fs::path(o.output).replace_extension(".png").string();
  const bool pieced = fs::path(o.output).extension() == ".pvtp";
  std::vector<std::string> files{o.output, png};
  if (pieced)
    for (const auto& f : grin::apps::pieceFiles(o.output, Ranks::size())) files.push_back(f);
  std::optional<grin::OutputSet> outputSet;
  std::optional<grin::Scene> loaded;
  std::string fault;
  try {
    loaded.emplace(prepareTrace(o, files, writer, outputSet));
  } catch (const grin::Error& e) {
    fault = e.what();
  }
  Ranks::agree(fault);
  Ranks::agreeInputs(o.scene);
  grin::Scene& scene = *loaded;
  const grin::TraceSettings& cfg = scene.settings;

  std::size_t first = 0, last = scene.seeds.size();
  grin::apps::seedRange(scene.seeds.size(), Ranks::rank(), Ranks::size(), first, last);
  const std::vector<grin::Seed> mine(scene.seeds.begin() + std::ptrdiff_t(first),
                                     scene.seeds.begin() + std::ptrdiff_t(last));
  grin::Tracer tracer(scene.world(), scene.bounds, cfg);
  grin::TraceSummary sum;
  grin::apps::Progress bar(o.quiet || !writer || scene.seeds.size() < 200);
  auto progress = [&](std::size_t done, std::size_t total) {
    bar.update("tracing " + std::to_string(done) + " / " + std::to_string(total) + " rays",
               std::int64_t(done), std::int64_t(total));
  };
  std::vector<grin::RayPath> paths;
  std::vector<std::size_t> offsets{0};
  std::string traceFault;
  try {
    paths = tracer.traceAll(mine, o.threads, progress, &sum);
  } catch (const std::exception& e) {
    traceFault = e.what();
  }
  bar.finish();
  if (Ranks::size() > 1) {
    Ranks::agree(traceFault);
    // Rank 0 gathers every range's paths, in rank (i.e. seed) order.
    const auto all = Ranks::gather(grin::apps::packPaths(paths));
    if (!writer) return 0;
    const double seconds = sum.seconds;
    paths.clear();
    sum = grin::TraceSummary();
    for (const std::string& m : all) {
      grin::apps::unpackPaths(m, paths);
      offsets.push_back(paths.size());
    }
    for (const auto& p : paths) sum.add(p);
    sum.seconds = seconds;
  } else {
    if (!traceFault.empty()) throw grin::Error(traceFault);
    offsets.push_back(paths.size());
  }

  grin::vtk::Compression compression = grin::vtk::Compression::LZ4;
  grin::vtk::parseCompression(o.compression, compression);  // the option's check parsed it already
  if (pieced) {
    grin::apps::writePiecedPaths(paths, offsets, o.output, compression);
  } else {
    // Writing a few hundred MB of points takes seconds (zlib: tens): shown as it goes.
    grin::apps::Progress writing(o.quiet || sum.points < 1000000);
    const std::string what = "writing " + o.output + " (" + std::to_string(sum.points) + " points) ";
    grin::vtk::writePolyData(grin::vtk::pathsToPolyData(paths), o.output, compression, [&](double f) {
      writing.update(what + std::to_string(int(100 * f)) + "%", std::int64_t(1000 * f), 1000);
    });
    writing.finish();
  }
  if (!png.empty()) {
    // Side view: the plane asked for (first axis across, second up), or the longest box axis
    // across and the next one up.
    const grin::Vec3 e = scene.bounds.extent();
    int a[3] = {0, 1, 2};
    if (o.pngPlane.empty()) {
      std::sort(a, a + 3, [&](int i, int j) { return e[i] > e[j]; });
    } else {
      a[0] = o.pngPlane[0] - 'x';
      a[1] = o.pngPlane[1] - 'x';
    }
    grin::vtk::writePNG(grin::vtk::plotPaths(paths, scene.bounds, a[0], a[1]), png);
  }
  outputSet->commit();
  if (!o.quiet) {
    std::printf("scene      %s (%s medium, %s integrator)\n", scene.file.c_str(),
                scene.medium->kind().c_str(), grin::integratorName(cfg.integrator));
    std::printf("rays       %lld   curved steps %lld   straight segments %lld   rejected %lld\n",
                (long long)sum.rays, (long long)sum.steps, (long long)sum.straightSegments,
                (long long)sum.rejected);
    std::printf("evaluations of n, grad n  %lld   time %.3f s (%.2f M steps/s)\n",
                (long long)sum.evaluations, sum.seconds,
                sum.seconds > 0 ? (sum.steps + sum.straightSegments) / sum.seconds * 1e-6 : 0.0);
    for (std::size_t k = 0; k < scene.media.size(); ++k)
      if (auto* v = dynamic_cast<const grin::VdbMedium*>(scene.media[k].get()))
        std::printf("medium     %s: %s, %llu active voxels, %.3f MB\n", scene.mediumNames[k].c_str(),
                    grin::interpolationName(v->interpolation()),
                    (unsigned long long)v->activeVoxelCount(), v->memoryBytes() / 1048576.0);
    if (const auto& g = scene.geometry)
      std::printf("geometry   %zu objects, %zu triangles, %zu mask cells of %.4g, %.3f MB, built in "
                  "%.3f s; %llu Embree queries, %lld surface events (%lld met from an unexpected side)\n",
                  g->objects().size(), g->triangleCount(), g->maskCells(), g->cellSize(),
                  g->memoryBytes() / 1048576.0, g->buildSeconds(),
                  (unsigned long long)g->queries(), (long long)sum.surfaceEvents,
                  (long long)sum.mediumMismatches);
    std::printf("terminated ");
    for (int k = 0; k < grin::kTerminationCount; ++k)
      if (sum.reasons[k])
        std::printf(" %s %lld", grin::terminationName(static_cast<grin::Termination>(k)),
                    (long long)sum.reasons[k]);
    std::printf("\nwrote      %s%s%s\n", o.output.c_str(), png.empty() ? "" : ", ", png.c_str());
  }
  if (sum.mediumMismatches > 0)
    std::fprintf(stderr,
                 "grin: warning: %lld surfaces were met from a side whose medium is not the ray's: "
                 "objects that do not nest as declared, or a missed crossing\n",
                 (long long)sum.mediumMismatches);
  return 0;
}

}  // namespace

namespace {
int runCommand(int argc, char** argv);
}  // namespace

namespace {
/// The program's malloc policy (the library leaves it to the host program): freed memory is kept
/// for the next job instead of being handed back to the kernel, which zeroes it again on the next
/// touch. A trace that records its paths frees and refills hundreds of megabytes of points, and
/// with glibc's defaults (memory above 128 kB at the heap's top trimmed, blocks above a threshold
/// that grows to 32 MB mapped and unmapped) the page faults took about half its time and
/// serialised its threads on the kernel's lock (docs/benchmarks.md, section 8). A user's own
/// GLIBC_TUNABLES is left to decide.
void keepFreedMemory() {
  if (std::getenv("GLIBC_TUNABLES")) return;
  mallopt(M_MMAP_THRESHOLD, 32 << 20);  // glibc's largest: blocks below it come from the heap
  mallopt(M_TRIM_THRESHOLD, INT_MAX);
}
}  // namespace

int main(int argc, char** argv) {
  keepFreedMemory();
  // Under mpiexec the processes of the run share the work (apps/parallel.h, docs/mpi.md).
  grin::apps::Ranks::init(argc, argv);
  const int code = runCommand(argc, argv);
  grin::apps::Ranks::finalize();
  return code;
}

namespace {
int runCommand(int argc, char** argv) {
  using grin::apps::Ranks;
  // The library reads GRIN_SIMD and GRIN_LANES and takes any value but the ones that turn
  // something off as the default: a misspelt value would silently keep the SIMD kernels.
  if (const char* simd = std::getenv("GRIN_SIMD");
      simd && std::string(simd) != "none" && std::string(simd) != "avx" && std::string(simd) != "avx512") {
    if (Ranks::root())
      std::fprintf(stderr, "grin: error: environment variable GRIN_SIMD is \"%s\": give none (the portable kernels), "
                   "avx (AVX kernels at most) or avx512 (the default: the widest kernels the CPU has)\n", simd);
    return 2;
  }
  if (const char* lanes = std::getenv("GRIN_LANES"); lanes && std::string(lanes) != "on" && std::string(lanes) != "off") {
    if (Ranks::root())
      std::fprintf(stderr, "grin: error: environment variable GRIN_LANES is \"%s\": give on (the default: rays "
                   "stepped in SIMD lanes where the medium offers them) or off (one ray at a time)\n", lanes);
    return 2;
  }
  // VTK's own log would come before grin's message: its messages are kept and grin's message
  // names them (grin_vtk/messages.h).
  grin::vtk::routeVtkMessages();
  CLI::App app{"grin: light transport in media with a continuously varying refractive index"};
  app.require_subcommand(1);

  TraceOptions t;
  CLI::App* trace = app.add_subcommand("trace", "trace the scene's rays; write polylines as VTP and a PNG side view");
  trace->add_option("scene", t.scene, "scene file (JSON)")->required();
  trace->add_option("-o,--output", t.output, "output .vtp file")->required();
  CLI::Option* pngOption = trace->add_option("--png", t.png, "PNG side view (default: beside the .vtp)");
  CLI::Option* noPng = trace->add_flag("--no-png", t.noPng, "write no PNG")->excludes(pngOption);
  trace->add_option("--png-plane", t.pngPlane,
                    "the PNG's projection plane, first axis across, second up: xy, xz, yz (or yx, zx, zy); "
                    "default: the box's longest axis across, the next one up")
      ->check(CLI::IsMember({"xy", "yx", "xz", "zx", "yz", "zy"}))
      ->excludes(noPng);
  trace->add_option("--integrator", t.integrator, grin::integratorNames(" | "));
  trace->add_option("--step", t.step, "arc-length step (first step if adaptive)")->check(grin::apps::kFinitePositive);
  trace->add_option("--tolerance", t.tolerance, "adaptive: local error per unit length")->check(grin::apps::kFinitePositive);
  trace->add_option("--max-steps", t.maxSteps, "steps per ray at most")->check(grin::apps::kPositiveWhole);
  trace->add_option("--max-propagation", t.maxPropagation, "arc length per ray at most")->check(grin::apps::kFinitePositive);
  trace->add_option("--threads", t.threads, "threads (0: all cores)")->check(grin::apps::wholeBetween(0, INT_MAX));
  trace->add_option("--seed", t.seed, "random seed (replaces the scene's)")->check(grin::apps::kSeedValue);
  trace->add_option("--compression", t.compression,
                    "compression of the VTP's arrays: lz4 (default, fast) | zlib (files ~20% smaller, "
                    "several times slower to write) | none")
      ->check(CLI::Validator(
          [](std::string& v) -> std::string {
            grin::vtk::Compression c;
            return grin::vtk::parseCompression(v, c) ? std::string() : "not one of lz4, zlib, none: " + v;
          },
          "lz4|zlib|none"));
  trace->add_flag("--overwrite", t.overwrite, "replace existing output files");
  trace->add_flag("-q,--quiet", t.quiet, "print nothing but errors");
  grin::apps::addMaxMemoryOption(trace, t.maxMemoryGB);

  grin::apps::BenchOptions b;
  CLI::App* bench = app.add_subcommand("bench", "benchmarks: figures printed, JSON and PNG charts written");
  bench->add_option("which", b.which, "integrators | vdb | geometry | stability | scaling | camera | photons | limits | reconstruct | gradient")->check(CLI::IsMember({"integrators", "vdb", "geometry", "stability", "scaling", "camera", "photons", "limits", "reconstruct", "gradient"}));
  bench->add_option("-o,--output", b.outDir, "output folder");
  bench->add_flag("--quick", b.quick, "fewer points (for tests)");
  bench->add_option("--workloads", b.workloads, "limits: only these workloads (names as printed)")->delimiter(',');
  grin::apps::StabilityOptions so;
  bench->add_option("--rays", so.rays, "stability: random rays (each with all integrators)");
  bench->add_option("--seed", so.seed, "stability: random seed of the random-ray run");
  bench->add_option("--threads", so.threads, "stability: threads (0: all cores)");
  bench->add_flag("--table-only", so.tableOnly, "stability: the hard-case table only");
  bench->add_flag("--random-only", so.randomOnly, "stability: the random-ray run only");

  grin::apps::ConvertOptions conv;
  CLI::App* convert = grin::apps::addConvert(app, conv);

  grin::apps::RenderOptions ro;
  CLI::App* render = grin::apps::addRender(app, ro);
  grin::apps::CompareOptions co;
  CLI::App* compare = grin::apps::addCompare(app, co);

  grin::apps::SchlierenOptions sch;
  CLI::App* schlieren = grin::apps::addSchlieren(app, sch);

  // Written in Python: the module parses its own arguments (python/grin/reconstruct_cli.py,
  // bench_reconstruct.py, bench_gradient.py); listed here for --help.
  app.add_subcommand("reconstruct", "the index or density field from ray exit directions (BOS tomography): "
                                    "grin reconstruct VIEWS.json -o DIR [--model curved|straight] "
                                    "[--iterations N] [--threads N] [--overwrite] [-q] (docs/inverse.md)");
  if (argc > 1 && std::string(argv[1]) == "reconstruct" && Ranks::size() <= 1)
    return grin::apps::execPythonModule(argv[0], "grin.reconstruct_cli",
                                        std::vector<std::string>(argv + 2, argv + argc));
  if (argc > 2 && std::string(argv[1]) == "bench" && std::string(argv[2]) == "reconstruct" && Ranks::size() <= 1)
    return grin::apps::execPythonModule(argv[0], "grin.bench_reconstruct",
                                        std::vector<std::string>(argv + 3, argv + argc));
  if (argc > 2 && std::string(argv[1]) == "bench" && std::string(argv[2]) == "gradient" && Ranks::size() <= 1)
    return grin::apps::execPythonModule(argv[0], "grin.bench_gradient",
                                        std::vector<std::string>(argv + 3, argv + argc));
  if (argc > 1 && argv[1][0] != '-') {
    std::string known;
    bool found = false;
    for (const CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) {
      known += (known.empty() ? "" : ", ") + sub->get_name();
      found = found || sub->get_name() == argv[1];
    }
    if (!found) {
      if (Ranks::root()) std::fprintf(stderr, "grin: error: unknown command \"%s\" (known: %s)\n", argv[1], known.c_str());
      return 106;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help
    // One line in grin's own form; the usage is a --help away.
    if (Ranks::root()) std::fprintf(stderr, "grin: error: %s (see grin --help)\n", e.what());
    return e.get_exit_code();
  }
  // An option given as '' is not an option left out.
  for (const CLI::App* sub : app.get_subcommands())
    for (const char* name : {"--integrator", "--png", "--json", "-o"}) {
      const CLI::Option* opt = nullptr;
      try {
        opt = sub->get_option(name);
      } catch (const CLI::OptionNotFound&) {
        continue;
      }
      if (opt->count() > 0 && opt->as<std::string>().empty()) {
        if (Ranks::root())
          std::fprintf(stderr, "grin: error: %s: an empty name (see grin %s --help)\n", name, sub->get_name().c_str());
        return 105;
      }
    }
  if (Ranks::size() > 1 && !*trace && !*render) {
    if (Ranks::root())
      std::fprintf(stderr, "grin: error: grin %s runs as one process: run it without mpiexec "
                           "(grin render and grin trace share their work over processes)\n",
                   app.get_subcommands().front()->get_name().c_str());
    return 1;
  }
  try {
    if (*trace) return runTrace(t);
    if (*bench && b.which == "vdb") return grin::apps::runBenchVdb(b, argv[0]);
    if (*bench && b.which == "stability") return grin::apps::runBenchStability(b, so, argv[0]);
    if (*bench && b.which == "photons") return grin::apps::runBenchPhotons(b, argv[0]);
    if (*bench && b.which == "limits") return grin::apps::runBenchLimits(b, argv[0]);
    if (*bench && b.which == "scaling") return grin::apps::runBenchScaling(b, argv[0]);
    if (*bench && b.which == "camera") return grin::apps::runBenchCamera(b);
    if (*bench && b.which == "geometry") return grin::apps::runBenchGeometry(b, argv[0]);
    if (*bench) return grin::apps::runBench(b, argv[0]);
    if (*convert) return grin::apps::runConvert(conv);
    if (*render) return grin::apps::runRender(ro);
    if (*compare) return grin::apps::runCompare(co);
    if (*schlieren) return grin::apps::runSchlieren(sch);
  } catch (const grin::apps::AgreedError& e) {
    // Every process knows of it (and returns): rank 0 says it.
    if (Ranks::root()) std::fprintf(stderr, "grin: error: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    if (Ranks::size() <= 1) {
      std::fprintf(stderr, "grin: error: %s\n", e.what());
      return 1;
    }
    // One process of several: the others may wait for it in an exchange. Say it, then end
    // the run (mpiexec stops every process; rank 0's temporaries go with its signal handler).
    std::fprintf(stderr, "grin: error: process %d of %d: %s\n", Ranks::rank(), Ranks::size(), e.what());
    std::fflush(stderr);
    Ranks::abort(1);
  }
  return 0;
}
}  // namespace
