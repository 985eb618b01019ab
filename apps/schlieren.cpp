// grin schlieren: flow images of a scene's medium from exact curved rays (docs/flow-imaging.md).
#include "schlieren.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "grin/error.h"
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
  c->add_option("--integrator", o.integrator, "euler | rk4 | sharma | symplectic | adaptive");
  c->add_option("--step", o.step, "arc-length step (first step if adaptive)")->check(CLI::PositiveNumber);
  c->add_option("--threads", o.threads, "threads (0: all cores)")->check(CLI::NonNegativeNumber);
  c->add_flag("--overwrite", o.overwrite, "replace existing output files");
  c->add_flag("-q,--quiet", o.quiet, "print nothing but errors");
  return c;
}

int runSchlieren(const SchlierenOptions& o) {
  std::ifstream in(o.scene, std::ios::binary);
  if (!in) throw Error(o.scene + ": cannot open the scene file");
  std::stringstream ss;
  ss << in.rdbuf();
  Scene scene = parseScene(ss.str(), o.scene);
  flow::FlowSpec spec = flow::parseFlowSpec(ss.str(), o.scene, scene.bounds, scene.unitMeters);
  vtk::loadBackgroundPattern(spec);  // the BOS pattern PNG, if the scene names one
  if (!o.integrator.empty() && !parseIntegrator(o.integrator, scene.settings.integrator))
    throw Error("--integrator: unknown integrator \"" + o.integrator +
                "\" (known: euler, rk4, sharma, symplectic, adaptive)");
  if (o.step > 0) scene.settings.step = o.step;
  if (fs::exists(o.outDir) && !fs::is_directory(o.outDir))
    throw Error(o.outDir + ": exists and is not a folder");
  if (!o.overwrite)
    for (const std::string& f : vtk::flowImageFiles())
      if (fs::exists(fs::path(o.outDir) / f))
        throw Error((fs::path(o.outDir) / f).string() + ": exists; pass --overwrite to replace it");

  const Tracer tracer(scene.world(), scene.bounds, scene.settings);
  const flow::FlowImages im = flow::computeFlow(tracer, spec, o.threads);
  vtk::writeFlowImages(im, spec, o.outDir, "{\"scene\": " + nlohmann::json(o.scene).dump() + "}");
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
