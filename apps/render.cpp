// grin render: forward photon tracing from the scene's sources to its receivers.
// Outputs, all in one folder: per receiver NAME.exr / NAME.vti / NAME.png, summary.json and,
// with --paths, the paths of some photons (paths.vtp, paths.png). Camera images go beside the
// receivers' in the same way (one block in runRender and its files in plannedOutputs).
#include "render.h"

#include "camera_render.h"
#include "checks.h"
#include "parallel.h"
#include "progress.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <climits>

#include "grin/error.h"
#include "grin/file.h"
#include "grin/io/exr.h"
#include "grin/light/photon_tracer.h"
#include "grin/light/scene_lights.h"
#include "grin/scene.h"
#include "grin_vtk/image.h"
#include "grin_vtk/paths.h"
#include "grin_vtk/receiver.h"

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace grin::apps {
namespace {

double seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// Peak resident memory of this process (kB from /proc/self/status), 0 where unknown.
double peakMemoryMB() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  return 0;
}

std::string fileStem(const std::string& name) {
  std::string s;
  for (char c : name) s += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '_';
  return s.empty() ? "receiver" : s;
}

/// Image rows for EXR: row 0 at the top, i.e. the receiver's last row along v.
std::vector<float> topDown(const std::vector<double>& v, int nx, int ny) {
  std::vector<float> out(v.size());
  for (int y = 0; y < ny; ++y)
    for (int x = 0; x < nx; ++x)
      out[std::size_t(ny - 1 - y) * nx + x] = static_cast<float>(v[std::size_t(y) * nx + x]);
  return out;
}

void writeReceiverExr(const ReceiverImage& r, const std::string& path) {
  const int nx = r.spec.nx, ny = r.spec.ny;
  writeExr(path, nx, ny,
           {{"Y", topDown(r.irradiance, nx, ny)},
            {"irradiance", topDown(r.irradiance, nx, ny)},
            {"illuminance", topDown(r.illuminance, nx, ny)},
            {"sigma", topDown(r.sigma, nx, ny)}});
}

json budgetJson(const EnergyBudget& b) {
  return {{"source", b.source},
          {"photons", b.photons},
          {"emitted_W", b.emitted},
          {"received_W", b.received},
          {"absorbed_surfaces_W", b.absorbedSurfaces},
          {"absorbed_media_W", b.absorbedMedia},
          {"escaped_W", b.escaped},
          {"terminated_W", b.terminated},
          {"roulette_killed_W", b.rouletteKilled},
          {"roulette_gained_W", b.rouletteGained},
          {"relative_imbalance", b.relativeImbalance()}};
}

/// Relative noise of a receiver's total on the grid: sqrt(sum sigma^2) / sum E.
double relativeNoise(const ReceiverImage& r) {
  double s = 0, v = 0;
  for (std::size_t i = 0; i < r.irradiance.size(); ++i) {
    s += r.irradiance[i];
    v += r.sigma[i] * r.sigma[i];
  }
  return s > 0 ? std::sqrt(v) / s : 0.0;
}

}  // namespace

CLI::App* addRender(CLI::App& app, RenderOptions& o) {
  CLI::App* c = app.add_subcommand("render", "trace photons from the scene's sources; write receiver images (EXR, VTI, PNG) and summary.json");
  c->add_option("scene", o.scene, "scene file (JSON) with \"sources\" and \"receivers\"")->required();
  c->add_option("-o,--output", o.outDir, "output folder")->required();
  c->add_option("--photons", o.photons, "photons emitted (all sources, split by power)")->check(kPositiveWhole);
  c->add_option("--seed", o.seed, "random seed (replaces the scene's)")->check(kSeedValue);
  c->add_option("--threads", o.threads, "threads (0: all cores)")->check(wholeBetween(0, INT_MAX));
  c->add_option("--step", o.step, "arc-length step of curved tracing (replaces the scene's)")->check(kFinitePositive);
  c->add_option("--paths", o.paths, "also write the paths of this many photons (paths.vtp, paths.png)")->check(wholeBetween(0, LLONG_MAX));
  c->add_option("--quality", o.quality, "cameras: passes until each part's relative noise is below this (default 0.05)")->check(kFinitePositive);
  c->add_option("--time-budget", o.timeBudget, "cameras: seconds of photon passes per camera at most")->check(kFinitePositive);
  c->add_option("--passes", o.passes, "cameras: exactly this many photon passes (of --photons each)")->check(wholeBetween(1, INT_MAX));
  c->add_flag("--k-nearest", o.kNearest, "cameras: k-nearest estimates from one photon map (biased) instead of progressive passes");
  c->add_flag("--overwrite", o.overwrite, "replace existing output files");
  c->add_flag("-q,--quiet", o.quiet, "print nothing but errors");
  addMaxMemoryOption(c, o.maxMemoryGB);
  return c;
}

namespace {
/// The large allocations of a render: receiver images (photon batches in flight, the sum and the
/// files), camera images, photon paths.
std::vector<MemoryItem> renderMemory(const Scene& scene, const RenderOptions& o) {
  std::vector<MemoryItem> items;
  double pixels = 0;
  for (const auto& r : scene.receivers) pixels += double(r.nx) * r.ny;
  const double photonImages = renderPhotonsImageBytes(scene, o.threads);
  for (std::size_t k = 0; k < scene.receivers.size(); ++k) {
    const auto& r = scene.receivers[k];
    const double px = double(r.nx) * r.ny;
    items.push_back({"/receivers/" + std::to_string(k) + "/pixels", photonImages * px / pixels + 64 * px,
                     "receiver images of " + std::to_string(r.nx) + " x " + std::to_string(r.ny) + " pixels"});
  }
  for (std::size_t k = 0; k < scene.cameras.size(); ++k) {
    const auto& c = scene.cameras[k];
    items.push_back({"/cameras/" + std::to_string(k) + "/resolution",
                     double(c.width) * c.height * (kImageParts + 1) * 8 * 3,
                     "camera images of " + std::to_string(c.width) + " x " + std::to_string(c.height) + " pixels"});
  }
  if (o.paths > 0) {
    const Vec3 e = scene.bounds.extent();
    const double points = std::fmin(double(scene.settings.maxSteps), norm(e) / scene.settings.step + 100);
    items.push_back({"--paths", double(o.paths) * points * 170, std::to_string(o.paths) + " photon paths"});
  }
  return items;
}

/// Reads the scene with the command line's replacements and, on the process that writes
/// (`writer`), checks every output before any work (refusing to replace files unless asked).
Scene prepareRender(const RenderOptions& o, bool writer, std::optional<OutputSet>& outputSet) {
  if (o.outDir.empty()) throw Error("-o: an empty name: give the output folder");
  if (o.photons > kMaxPhotons)
    throw Error("--photons: must be at most " + std::to_string(kMaxPhotons) + " (1e15), got " + std::to_string(o.photons));
  Scene scene = loadScene(o.scene, o.seed >= 0 ? std::optional<std::uint64_t>(o.seed) : std::nullopt);
  if (o.step > 0) {
    TraceOverrides given;
    given.step = o.step;
    scene.settings = applyOverrides(scene.settings, scene.bounds, given, kOptionNames);
  }
  if (scene.sources.empty()) throw Error(o.scene + ": /sources: the scene has no light sources to render");
  if (o.kNearest && (o.quality > 0 || o.timeBudget > 0 || o.passes > 0))
    throw Error("--k-nearest takes no --quality, --time-budget or --passes (they set progressive passes)");
  if (o.passes > 0 && (o.quality > 0 || o.timeBudget > 0))
    throw Error(std::string("--passes: exactly this many passes, whatever the noise or the time: it takes no ") +
                (o.quality > 0 ? "--quality" : "--time-budget"));
  if (o.kNearest) scene.progressive.enabled = false;
  if (o.quality > 0 || o.timeBudget > 0 || o.passes > 0) scene.progressive.enabled = true;
  if (o.quality > 0) scene.progressive.quality = o.quality;
  if (o.timeBudget > 0) scene.progressive.seconds = o.timeBudget;
  if (o.passes > 0) scene.progressive.passes = o.passes;
  checkMemory(o.scene, renderMemory(scene, o), o.maxMemoryGB);
  // A receiver image holds 32-bit floats (EXR): the brightest a pixel can be, all the power on
  // it (as lumens at the most, 683 lm/W), must fit, or the image would be inf where lit.
  double power = 0;
  for (const auto& s : scene.sources) power += s.power;
  for (std::size_t k = 0; k < scene.receivers.size(); ++k) {
    const auto& r = scene.receivers[k];
    const double area = r.pixelWidth() * r.pixelHeight() * scene.unitMeters * scene.unitMeters;
    const double brightest = 683.0 * power / area;
    if (!(brightest <= std::numeric_limits<float>::max())) {
      char m[400];
      std::snprintf(m, sizeof m,
                    "%s: /sources: the sources' %.3g W on one pixel of receiver \"%s\" (%.3g m^2) could "
                    "reach %.3g lm/m^2 (683 lm/W), beyond the %.3g a receiver image (32-bit floats) holds: "
                    "lower the power, or give /receivers/%zu larger pixels",
                    o.scene.c_str(), power, r.name.c_str(), area, brightest,
                    double(std::numeric_limits<float>::max()), k);
      throw Error(m);
    }
  }

  // Every output is known before any work: refuse to replace files unless asked.
  std::vector<std::string> planned;
  const fs::path dir(o.outDir);
  for (const auto& r : scene.receivers)
    for (const char* ext : {".exr", ".vti", ".png"})
      planned.push_back((dir / (fileStem(r.name) + ext)).string());
  if (o.paths > 0) {
    planned.push_back((dir / "paths.vtp").string());
    planned.push_back((dir / "paths.png").string());
  }
  for (const auto& f : cameraOutputFiles(scene, o.outDir)) planned.push_back(f);
  planned.push_back((dir / "summary.json").string());
  for (std::size_t i = 0; i < planned.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (planned[i] == planned[j]) throw Error(planned[i] + ": two receivers write the same file; give them different names");
  if (writer) {
    if (fs::exists(dir) && !fs::is_directory(dir)) throw Error(o.outDir + ": exists and is not a folder");
    OutputSet& outputs = outputSet.emplace(o.overwrite);
    outputs.addInput(o.scene);
    for (const auto& f : scene.inputFiles) outputs.addInput(f);
    for (const auto& p : planned) outputs.add(p);
    outputs.check();
  }
  return scene;
}

}  // namespace

int runRender(const RenderOptions& o) {
  // Under mpiexec every process reads the scene and traces its share of the photons; rank 0
  // alone checks and writes the outputs (docs/mpi.md). A fault seen by one process before the
  // work stops them all (Ranks::agree).
  const bool writer = Ranks::root();
  const bool quiet = o.quiet || !writer;
  const auto tLoad = std::chrono::steady_clock::now();
  std::optional<OutputSet> outputSet;
  std::optional<Scene> loaded;
  std::string fault;
  try {
    loaded.emplace(prepareRender(o, writer, outputSet));
  } catch (const Error& e) {
    fault = e.what();
  }
  Ranks::agree(fault);
  Ranks::agreeInputs(o.scene);
  const fs::path dir(o.outDir);
  Scene& scene = *loaded;
  const double loadSeconds = seconds(tLoad);

  PhotonSettings ps;
  ps.photons = o.photons;
  ps.seed = scene.randomSeed;
  ps.threads = o.threads;
  ps.share = Ranks::share();
  // Photons are kept only for k-nearest camera maps (progressive passes trace their own), and
  // the direct ones only where a camera may read them (not where shadow rays serve everywhere).
  ps.storePhotons = !scene.cameras.empty() && !scene.progressive.enabled;
  ps.storeDirect = scene.cameras.empty() || needsDirectMap(cameraInputs(scene), scene.cameraSettings);
  Progress bar(quiet);
  ps.progress = [&](std::int64_t done, std::int64_t total) {
    char text[96];
    std::snprintf(text, sizeof text, "photons %lld / %lld (%.0f%%)", (long long)done, (long long)total,
                  100.0 * done / total);
    bar.update(text, done, total);
  };
  const auto tTrace = std::chrono::steady_clock::now();
  RenderResult res = renderPhotons(scene, ps);
  const double traceSeconds = seconds(tTrace);
  bar.finish();

  const auto tWrite = std::chrono::steady_clock::now();
  json receivers = json::array();
  for (const auto& r : res.receivers) {
    const std::string stem = (dir / fileStem(r.spec.name)).string();
    const double hi = *std::max_element(r.irradiance.begin(), r.irradiance.end());
    if (writer) {
      writeReceiverExr(r, stem + ".exr");
      vtk::writeReceiverVti(r, stem + ".vti");
      vtk::writePNG(vtk::plotImage(r.irradiance, r.spec.nx, r.spec.ny, 0.0, hi, vtk::plotScale(r.spec.nx)),
                    stem + ".png");
    }
    double mean = 0;
    for (double e : r.irradiance) mean += e;
    mean /= double(r.irradiance.size());
    receivers.push_back({{"name", r.spec.name},
                         {"pixels", {r.spec.nx, r.spec.ny}},
                         {"size", {r.spec.width, r.spec.height}},
                         {"pixel_area_m2", r.pixelAreaM2},
                         {"power_W", r.power},
                         {"power_on_grid_W", r.powerOnGrid},
                         {"hits", r.hits},
                         {"irradiance_max_W_m2", hi},
                         {"irradiance_mean_W_m2", mean},
                         {"relative_noise_of_total", relativeNoise(r)},
                         {"files", {stem + ".exr", stem + ".vti", stem + ".png"}}});
  }
  if (o.paths > 0 && writer) {
    const auto paths = tracePhotonPaths(scene, ps, o.paths);
    vtk::writePolyData(vtk::pathsToPolyData(paths), (dir / "paths.vtp").string());
    const Vec3 e = scene.bounds.extent();
    int a[3] = {0, 1, 2};
    std::sort(a, a + 3, [&](int i, int j) { return e[i] > e[j]; });
    vtk::writePNG(vtk::plotPaths(paths, scene.bounds, a[0], a[1]), (dir / "paths.png").string());
  }
  const double writeSeconds = seconds(tWrite);

  // Cameras read the photons stored on diffuse surfaces (docs/rendering.md).
  const auto tCameras = std::chrono::steady_clock::now();
  CameraLight light;
  light.photons = &res.photons;
  light.release = [&] { PhotonList().swap(res.photons); };
  light.photonsPerPass = o.photons;
  light.pass = [&](int pass) {
    PhotonSettings p = ps;
    p.progress = {};
    p.storePhotons = true;
    p.seed = mix64(scene.randomSeed + 1 + static_cast<std::uint64_t>(pass));
    return renderPhotons(scene, p).photons;
  };
  const json cameras = renderCameras(scene, light, {o.outDir, o.threads, quiet, writer, Ranks::broadcast, ps.share});
  const double cameraSeconds = seconds(tCameras);

  const EnergyBudget tot = res.total();
  json budgets = json::array();
  for (const auto& b : res.budgets) budgets.push_back(budgetJson(b));
  json reasons = json::object();
  for (int k = 0; k < kTerminationCount; ++k)
    if (res.stats.reasons[k]) reasons[terminationName(static_cast<Termination>(k))] = res.stats.reasons[k];
  json summary = {
      {"scene", o.scene},
      {"photons", res.stats.photons},
      {"traces", res.stats.traces},
      {"wavelength_groups", res.stats.wavelengthGroups},
      {"seed", scene.randomSeed},
      {"threads", o.threads},
      {"processes", {{"ranks", Ranks::size()}, {"bytes_received_by_rank_0", Ranks::bytesReceived()}}},
      {"integrator", integratorName(scene.settings.integrator)},
      {"step", scene.settings.step},
      {"curved_steps", res.stats.steps},
      {"straight_segments", res.stats.straightSegments},
      {"surface_events", res.stats.surfaceEvents},
      {"surfaces_met_from_unexpected_side", res.stats.mediumMismatches},
      {"stored_photons", res.stats.storedPhotons},
      {"terminations", reasons},
      {"energy_budget", budgets},
      {"energy_budget_total", budgetJson(tot)},
      {"receivers", receivers},
      {"cameras", cameras},
      {"seconds", {{"load", loadSeconds}, {"trace", traceSeconds}, {"write", writeSeconds},
                   {"cameras", cameraSeconds}}},
      {"photons_per_second", traceSeconds > 0 ? res.stats.photons / traceSeconds : 0.0},
      {"peak_memory_MB", peakMemoryMB()}};
  if (!writer) return 0;
  // Paths are bytes, JSON is UTF-8: a name that is not valid UTF-8 is written with U+FFFD.
  writeTextAtomically((dir / "summary.json").string(), summary.dump(2, ' ', false, json::error_handler_t::replace) + "\n");
  outputSet->commit();

  if (!o.quiet) {
    std::printf("scene      %s: %zu sources, %zu receivers\n", o.scene.c_str(), scene.sources.size(), scene.receivers.size());
    std::printf("photons    %lld (%lld traces) in %.3f s: %.0f photons/s, %lld curved steps, %lld straight segments\n",
                (long long)res.stats.photons, (long long)res.stats.traces, traceSeconds,
                traceSeconds > 0 ? res.stats.photons / traceSeconds : 0.0, (long long)res.stats.steps,
                (long long)res.stats.straightSegments);
    for (const auto& b : res.budgets)
      std::printf("budget     %s: emitted %.6g W = received %.6g + absorbed %.6g (surfaces) + %.6g (media) + escaped %.6g + terminated %.6g + roulette %.3g; imbalance %.2e\n",
                  b.source.c_str(), b.emitted, b.received, b.absorbedSurfaces, b.absorbedMedia, b.escaped,
                  b.terminated, b.rouletteKilled - b.rouletteGained, b.relativeImbalance());
    for (const auto& r : res.receivers)
      std::printf("receiver   %s: %.6g W (%.6g W on the grid), peak %.6g W/m^2, relative noise of the total %.3g\n",
                  r.spec.name.c_str(), r.power, r.powerOnGrid,
                  *std::max_element(r.irradiance.begin(), r.irradiance.end()), relativeNoise(r));
    std::printf("wrote      %s\n", o.outDir.c_str());
  }
  if (res.stats.mediumMismatches > 0)
    std::fprintf(stderr,
                 "grin: warning: %lld surfaces were met from a side whose medium is not the "
                 "photon's: objects that do not nest as declared, or a missed crossing "
                 "(summary.json: surfaces_met_from_unexpected_side)\n",
                 (long long)res.stats.mediumMismatches);
  return 0;
}

CLI::App* addCompare(CLI::App& app, CompareOptions& o) {
  CLI::App* c = app.add_subcommand("compare", "compare two receiver images (EXR from grin render) against photon noise");
  c->add_option("a", o.a, "reference image (.exr)")->required();
  c->add_option("b", o.b, "other image (.exr)")->required();
  c->add_option("--png", o.png, "side-by-side picture: a, b, |a - b|");
  c->add_option("--json", o.json, "figures as JSON");
  c->add_option("--label-a", o.labelA, "name of a in the JSON");
  c->add_option("--label-b", o.labelB, "name of b in the JSON");
  c->add_flag("--overwrite", o.overwrite, "replace existing output files");
  return c;
}

int runCompare(const CompareOptions& o) {
  OutputSet outputs(o.overwrite);
  outputs.addInput(o.a);
  outputs.addInput(o.b);
  outputs.add(o.json);
  outputs.add(o.png);
  outputs.check();
  auto load = [](const std::string& path, int& w, int& h, std::vector<double>& E, std::vector<double>& s) {
    const auto ch = readExr(path, w, h);
    auto find = [&](const char* name) -> const std::vector<float>& {
      for (const auto& c : ch)
        if (c.name == name) return c.pixels;
      throw Error(path + ": no channel \"" + name + "\" (not a receiver image of grin render)");
    };
    const auto& e = find("irradiance");
    const auto& g = find("sigma");
    // inf or NaN would make every figure NaN (or a NaN-blind 0): such an image is not compared.
    for (const auto* c : {&e, &g}) {
      std::size_t bad = 0;
      for (float v : *c) bad += !std::isfinite(v);
      if (bad)
        throw Error(path + ": " + std::to_string(bad) + " of " + std::to_string(c->size()) + " pixels of \"" +
                    (c == &e ? "irradiance" : "sigma") +
                    "\" are not finite (inf or NaN): the image cannot be compared");
    }
    E.assign(e.begin(), e.end());
    s.assign(g.begin(), g.end());
  };
  int wa, ha, wb, hb;
  std::vector<double> a, sa, b, sb;
  load(o.a, wa, ha, a, sa);
  load(o.b, wb, hb, b, sb);
  if (wa != wb || ha != hb)
    throw Error(o.b + ": " + std::to_string(wb) + " x " + std::to_string(hb) + " pixels, " + o.a + " has " +
                std::to_string(wa) + " x " + std::to_string(ha));
  const ImageComparison c = compareImages(a, sa, b, sb);
  if (std::all_of(a.begin(), a.end(), [](double v) { return v == 0; }))
    throw Error(o.a + ": every pixel is 0: a difference relative to it is undefined (compare against the "
                "other image as a)");
  std::printf("%s vs %s: relative L2 difference %.4f, expected from photon noise %.4f (ratio %.2f), chi2/dof %.3f (dof %ld)\n",
              o.labelA.c_str(), o.labelB.c_str(), c.relativeL2, c.expectedNoiseL2,
              c.expectedNoiseL2 > 0 ? c.relativeL2 / c.expectedNoiseL2 : 0.0, c.reducedChi2(), c.dof);
  if (!o.json.empty()) {
    json j = {{"a", o.a}, {"b", o.b}, {"label_a", o.labelA}, {"label_b", o.labelB},
              {"relative_L2", c.relativeL2}, {"expected_noise_L2", c.expectedNoiseL2},
              {"ratio", c.expectedNoiseL2 > 0 ? c.relativeL2 / c.expectedNoiseL2 : 0.0},
              {"chi2", c.chi2}, {"dof", c.dof}, {"reduced_chi2", c.reducedChi2()}};
    writeTextAtomically(o.json, j.dump(2, ' ', false, json::error_handler_t::replace) + "\n");
  }
  if (!o.png.empty()) {
    // EXR rows are top-down; plotImage wants row 0 at the bottom.
    auto bottomUp = [&](const std::vector<double>& v) {
      std::vector<double> out(v.size());
      for (int y = 0; y < ha; ++y)
        for (int x = 0; x < wa; ++x) out[std::size_t(ha - 1 - y) * wa + x] = v[std::size_t(y) * wa + x];
      return out;
    };
    std::vector<double> d(a.size());
    for (std::size_t i = 0; i < a.size(); ++i) d[i] = std::fabs(a[i] - b[i]);
    const double hi = std::max(*std::max_element(a.begin(), a.end()), *std::max_element(b.begin(), b.end()));
    const int sc = vtk::plotScale(wa, 360);
    vtk::writePNG(vtk::sideBySide({vtk::plotImage(bottomUp(a), wa, ha, 0, hi, sc),
                                   vtk::plotImage(bottomUp(b), wa, ha, 0, hi, sc),
                                   vtk::plotImage(bottomUp(d), wa, ha, 0, hi, sc)}),
                  o.png);
  }
  outputs.commit();
  return 0;
}

}  // namespace grin::apps
