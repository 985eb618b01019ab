// grin schlieren: flow images of a scene's medium from exact curved rays (docs/flow-imaging.md).
#include "schlieren.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "checks.h"
#include "progress.h"
#include "grin/error.h"
#include "grin/file.h"
#include "grin/flow/schlieren.h"
#include "grin/scene.h"
#include "grin_vtk/flow_images.h"

namespace fs = std::filesystem;

namespace grin::apps {

CLI::App* addSchlieren(CLI::App& app, SchlierenOptions& o) {
  CLI::App* c = app.add_subcommand(
      "schlieren",
      "flow images from exact curved rays: deflection, shadowgraph, schlieren (knife edge, colour "
      "filter), BOS, interferogram (EXR, VTI, PNG, summary.json)");
  c->add_option("scene", o.scene, "scene file (JSON) with an optional \"schlieren\" section")->required();
  c->add_option("-o,--output", o.outDir, "output folder")->required();
  c->add_option("--integrator", o.integrator, integratorNames(" | "));
  c->add_option("--step", o.step, "arc-length step (first step if adaptive)")->check(kFinitePositive);
  c->add_option("--threads", o.threads, "threads (0: all cores)")->check(wholeBetween(0, INT_MAX));
  c->add_flag("--overwrite", o.overwrite, "replace existing output files");
  c->add_flag("-q,--quiet", o.quiet, "print nothing but errors");
  addMaxMemoryOption(c, o.maxMemoryGB);
  return c;
}

namespace {

/// The large allocations of a schlieren run: per beam pixel the seed, the ray's exit, about
/// twenty images in doubles and their VTK and EXR copies (about 600 bytes); the BOS pattern.
std::vector<MemoryItem> schlierenMemory(const flow::FlowSpec& spec, int patternW, int patternH) {
  const double rays = double(spec.beam.nx) * spec.beam.ny;
  std::vector<MemoryItem> items{{"/schlieren/beam/pixels", rays * 600,
                                 "a beam of " + std::to_string(spec.beam.nx) + " x " + std::to_string(spec.beam.ny) + " rays"}};
  if (patternW > 0)
    items.push_back({"/schlieren/bos/pattern", double(patternW) * patternH * (4 + 8 + 4),
                     "a BOS pattern of " + std::to_string(patternW) + " x " + std::to_string(patternH) + " pixels"});
  return items;
}

}  // namespace

int runSchlieren(const SchlierenOptions& o) {
  if (o.outDir.empty()) throw Error("-o: an empty name: give the output folder");
  SceneContext context;
  context.seedsGiven = true;  // the beam makes the rays: a scene needs no "seeds"
  const std::string text = readSceneFile(o.scene);
  Scene scene = parseScene(text, o.scene, std::nullopt, context);
  flow::FlowSpec spec = flow::parseFlowSpec(text, o.scene, scene.bounds, scene.unitMeters);
  TraceOverrides given;
  if (!o.integrator.empty()) given.integrator = o.integrator;
  if (o.step > 0) given.step = o.step;
  scene.settings = applyOverrides(scene.settings, scene.bounds, given, kOptionNames);
  int patternW = 0, patternH = 0;
  if (!spec.patternFile.empty()) vtk::pngDimensions(spec.patternFile, patternW, patternH);
  checkMemory(o.scene, schlierenMemory(spec, patternW, patternH), o.maxMemoryGB);

  // Every output is known before any work: checked as one set (grin/file.h).
  if (fs::exists(o.outDir) && !fs::is_directory(o.outDir))
    throw Error(o.outDir + ": exists and is not a folder");
  OutputSet outputs(o.overwrite);
  outputs.addInput(o.scene);
  for (const auto& f : scene.inputFiles) outputs.addInput(f);
  outputs.addInput(spec.patternFile);
  for (const std::string& f : vtk::flowImageFiles()) outputs.add((fs::path(o.outDir) / f).string());
  outputs.check();
  vtk::loadBackgroundPattern(spec);  // the BOS pattern PNG, if the scene names one

  const Tracer tracer(scene.world(), scene.bounds, scene.settings);
  // Progress for runs long enough to wait on (a small beam is done before a line would show).
  const bool small = flow::flowRayCount(spec) < 100000;
  flow::FlowImages im;
  {
    Progress bar(o.quiet || small);
    im = flow::computeFlow(tracer, spec, o.threads, [&](std::size_t done, std::size_t total) {
      bar.update("rays " + std::to_string(done) + " / " + std::to_string(total), std::int64_t(done),
                 std::int64_t(total));
    });
  }
  if (!im.valid.empty() && im.raysLost == std::int64_t(im.valid.size()))
    throw Error(o.scene + ": every one of the beam's " + std::to_string(im.valid.size()) +
                " rays was lost (none reached the exit plane: each ended inside the medium, by "
                "total internal reflection, absorption or the step limits): there is no image to make");
  const std::string extra =
      "{\"scene\": " + nlohmann::json(o.scene).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "}";
  {
    Progress bar(o.quiet || small);
    vtk::writeFlowImages(im, spec, o.outDir, extra, [&](std::size_t done, std::size_t total) {
      bar.update("files " + std::to_string(done) + " / " + std::to_string(total), std::int64_t(done),
                 std::int64_t(total));
    });
  }
  outputs.commit();
  if (!o.quiet) {
    std::printf("scene      %s (%s medium), n0 = %.9g\n", o.scene.c_str(), scene.medium->kind().c_str(), im.n0);
    std::printf("beam       %d x %d rays, %lld lost; %lld curved steps, %lld straight, %.3f s\n", im.nx,
                im.ny, (long long)im.raysLost, (long long)im.trace.steps,
                (long long)im.trace.straightSegments, im.trace.seconds);
    double m = 0;
    for (std::size_t i = 0; i < im.epsX.size(); ++i)
      if (im.valid[i]) m = std::max(m, std::hypot(im.epsX[i], im.epsY[i]));
    std::printf("deflection max %.4g rad\n", m);
    std::printf("wrote      %s/{flow.vti, shadowgraph.vti, *.exr, *.png, summary.json}\n", o.outDir.c_str());
  }
  return 0;
}

}  // namespace grin::apps
