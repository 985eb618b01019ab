// The "schlieren" section of a scene (docs/flow-imaging.md). The rest of the scene is read by
// scene.cpp, which lets this section through; both read the file with grin/io/field.h.
#include <cmath>
#include <string>
#include <tuple>
#include <utility>

#include "grin/error.h"
#include "grin/flow/schlieren.h"
#include "grin/io/field.h"

namespace grin::flow {
namespace {

/// [nx, ny] (whole, 1 to 16384) or [width, height] (> 0).
std::pair<double, double> pairOf(const Field& f, bool whole) {
  const auto& j = f.value();
  if (!j.is_array() || j.size() != 2)
    f.fail(std::string(whole ? "must be [nx, ny]" : "must be [width, height]") + ", got " + describe(j));
  const Field a = f.at(std::size_t(0)), b = f.at(std::size_t(1));
  if (whole) return {double(a.integer(1, 16384)), double(b.integer(1, 16384))};
  return {a.positive(), b.positive()};
}

}  // namespace

FlowSpec parseFlowSpec(const std::string& text, const std::string& label, const Box& bounds,
                       double unitMeters) {
  const nlohmann::json root = readJsonDocument(text, label);
  FlowSpec s;
  s.unitMeters = unitMeters;
  const Vec3 c = (bounds.lo + bounds.hi) * 0.5, ext = bounds.extent();
  s.beam.center = Vec3(c.x, c.y, bounds.lo.z);
  s.beam.width = ext.x;
  s.beam.height = ext.y;
  if (!root.contains("schlieren")) return s;
  const Field f = Field(root, "", label).at("schlieren");
  f.allowOnly({"beam", "reference_index", "shadowgraph", "knife_edge", "color_filter", "interferogram",
               "bos", "seed"});
  if (f.has("beam")) {
    const Field b = f.at("beam");
    b.allowOnly({"center", "direction", "u", "size", "pixels", "wavelength"});
    if (b.has("direction")) s.beam.direction = normalize(b.at("direction").direction());
    const Vec3 d = s.beam.direction;
    // Default u: x, or y for a beam along x.
    Vec3 u = std::fabs(d.x) < 0.9 ? Vec3(1, 0, 0) : Vec3(0, 1, 0);
    if (b.has("u")) u = b.at("u").vec3();
    u = u - d * dot(u, d);
    if (!(norm(u) > 1e-9)) (b.has("u") ? b.at("u") : b).fail("u must not be parallel to the direction");
    s.beam.u = normalize(u);
    if (b.has("center")) s.beam.center = b.at("center").vec3();
    else if (b.has("direction")) b.fail("a beam with a direction needs a \"center\"");
    if (b.has("size")) std::tie(s.beam.width, s.beam.height) = pairOf(b.at("size"), false);
    if (b.has("pixels")) {
      const auto p = pairOf(b.at("pixels"), true);
      s.beam.nx = int(p.first);
      s.beam.ny = int(p.second);
    }
    if (b.has("wavelength")) s.beam.wavelength = b.at("wavelength").positive();
  }
  if (!bounds.contains(s.beam.center))
    (f.has("beam") && f.at("beam").has("center") ? f.at("beam").at("center") : f)
        .fail("the beam's centre lies outside /bounds");
  {
    // The beam crosses the box from its centre along its direction: one that leaves the box at
    // once (a beam on the -z face pointing -z) would see nothing of the medium.
    double inside = HUGE_VAL;
    for (int k = 0; k < 3; ++k) {
      const double dk = s.beam.direction[k];
      if (dk > 0) inside = std::fmin(inside, (bounds.hi[k] - s.beam.center[k]) / dk);
      if (dk < 0) inside = std::fmin(inside, (bounds.lo[k] - s.beam.center[k]) / dk);
    }
    if (!(inside > 1e-9 * norm(ext)))
      (f.has("beam") && f.at("beam").has("direction") ? f.at("beam").at("direction") : f)
          .fail("the beam points out of /bounds from its centre: it would cross none of the medium");
  }
  if (f.has("reference_index")) s.referenceIndex = f.at("reference_index").positive();
  if (f.has("seed")) s.seed = std::uint64_t(f.at("seed").integer(0, INT64_MAX));
  if (f.has("shadowgraph")) {
    const Field g = f.at("shadowgraph");
    g.allowOnly({"distance", "bin"});
    if (g.has("distance")) s.screenDistance = g.at("distance").nonNegative();
    if (g.has("bin")) s.screenBin = int(g.at("bin").integer(1, 1024));
  }
  if (f.has("knife_edge")) {
    const Field k = f.at("knife_edge");
    k.allowOnly({"focal_length", "source_image", "angle_deg", "cutoff"});
    if (k.has("focal_length")) s.focalLength = k.at("focal_length").positive();
    if (k.has("source_image")) s.sourceImage = k.at("source_image").positive();
    if (k.has("angle_deg")) s.knifeAngleDeg = k.at("angle_deg").number();
    if (k.has("cutoff")) {
      s.cutoff = k.at("cutoff").number();
      if (!(s.cutoff >= 0 && s.cutoff < 1)) k.at("cutoff").fail("must be in [0, 1)");
    }
  }
  if (f.has("color_filter")) {
    const Field k = f.at("color_filter");
    k.allowOnly({"range"});
    if (k.has("range")) s.colorRange = k.at("range").positive();
  }
  if (f.has("interferogram")) {
    const Field k = f.at("interferogram");
    k.allowOnly({"fringe_spacing", "fringe_angle_deg"});
    if (k.has("fringe_spacing")) s.fringeSpacing = k.at("fringe_spacing").positive();
    if (k.has("fringe_angle_deg")) s.fringeAngleDeg = k.at("fringe_angle_deg").number();
  }
  if (f.has("bos")) {
    const Field k = f.at("bos");
    k.allowOnly({"distance", "dot_radius", "dot_spacing", "camera_distance", "pattern", "pattern_size"});
    if (k.has("distance")) s.backgroundDistance = k.at("distance").nonNegative();
    if (k.has("camera_distance")) s.cameraDistance = k.at("camera_distance").positive();
    if (k.has("pattern")) {
      const Field pn = k.at("pattern");
      if (!pn.value().is_string() || pn.value().get_ref<const std::string&>().empty())
        pn.fail("must be the path of a PNG image, got " + describe(pn.value()));
      s.patternFile = pn.inputPath();  // a relative path is read from the scene file's folder
      s.patternWidth = s.beam.width;  // default: the beam's width (set below if given)
    }
    if (k.has("pattern_size")) {
      if (!k.has("pattern")) k.at("pattern_size").fail("needs \"pattern\"");
      const auto [w, h] = pairOf(k.at("pattern_size"), false);
      s.patternWidth = w;
      s.patternHeight = h;
    }
    if (k.has("dot_radius")) s.dotRadius = k.at("dot_radius").positive();
    if (k.has("dot_spacing")) s.dotSpacing = k.at("dot_spacing").positive();
  }
  return s;
}

}  // namespace grin::flow
