// The "schlieren" section of a scene (docs/flow-imaging.md). The rest of the scene is read by
// scene.cpp, which lets this section through.
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <set>

#include "grin/error.h"
#include "grin/flow/schlieren.h"

namespace grin::flow {
namespace {

using json = nlohmann::json;

/// A JSON value with its pointer, so that errors name the field.
struct Node {
  const json& j;
  std::string ptr;
  const std::string& label;

  [[noreturn]] void fail(const std::string& what) const {
    throw Error(label + ": " + (ptr.empty() ? "/" : ptr) + ": " + what);
  }
  bool has(const char* k) const { return j.contains(k); }
  Node at(const char* k) const { return {j.at(k), ptr + "/" + k, label}; }
  void only(std::initializer_list<const char*> keys) const {
    if (!j.is_object()) fail("must be an object");
    std::set<std::string> ok(keys.begin(), keys.end());
    for (auto it = j.begin(); it != j.end(); ++it)
      if (!ok.count(it.key())) {
        std::string list;
        for (const auto& k : ok) list += (list.empty() ? "" : ", ") + k;
        fail("unknown field \"" + it.key() + "\" (allowed here: " + list + ")");
      }
  }
  double number() const {
    if (!j.is_number() || !std::isfinite(j.get<double>())) fail("must be a finite number");
    return j.get<double>();
  }
  double positive() const {
    const double v = number();
    if (!(v > 0)) fail("must be a number > 0");
    return v;
  }
  double nonNegative() const {
    const double v = number();
    if (!(v >= 0)) fail("must be a number >= 0");
    return v;
  }
  std::int64_t integer(std::int64_t lo, std::int64_t hi) const {
    if (!j.is_number_integer()) fail("must be a whole number");
    const auto v = j.get<std::int64_t>();
    if (v < lo || v > hi) fail("must be between " + std::to_string(lo) + " and " + std::to_string(hi));
    return v;
  }
  Vec3 vec3() const {
    if (!j.is_array() || j.size() != 3) fail("must be an array of 3 numbers");
    Vec3 r;
    for (int i = 0; i < 3; ++i) r[i] = Node{j.at(i), ptr + "/" + std::to_string(i), label}.number();
    return r;
  }
  std::pair<double, double> pair(bool whole) const {
    if (!j.is_array() || j.size() != 2) fail(whole ? "must be [nx, ny]" : "must be [width, height]");
    Node a{j.at(0), ptr + "/0", label}, b{j.at(1), ptr + "/1", label};
    if (whole) return {double(a.integer(1, 16384)), double(b.integer(1, 16384))};
    return {a.positive(), b.positive()};
  }
};

}  // namespace

FlowSpec parseFlowSpec(const std::string& text, const std::string& label, const Box& bounds,
                       double unitMeters) {
  json root;
  try {
    root = json::parse(text);
  } catch (const json::parse_error& e) {
    throw Error(label + ": not valid JSON: " + e.what());
  }
  FlowSpec s;
  s.unitMeters = unitMeters;
  const Vec3 c = (bounds.lo + bounds.hi) * 0.5, ext = bounds.extent();
  s.beam.center = Vec3(c.x, c.y, bounds.lo.z);
  s.beam.width = ext.x;
  s.beam.height = ext.y;
  if (!root.contains("schlieren")) return s;
  const Node f{root.at("schlieren"), "/schlieren", label};
  f.only({"beam", "reference_index", "shadowgraph", "knife_edge", "color_filter", "interferogram", "bos",
          "seed"});
  if (f.has("beam")) {
    const Node b = f.at("beam");
    b.only({"center", "direction", "u", "size", "pixels", "wavelength"});
    if (b.has("direction")) {
      const Vec3 dv = b.at("direction").vec3();
      if (!(norm(dv) > 0)) b.at("direction").fail("must be a non-zero vector");
      s.beam.direction = normalize(dv);
    }
    const Vec3 d = s.beam.direction;
    // Default u: x, or y for a beam along x.
    Vec3 u = std::fabs(d.x) < 0.9 ? Vec3(1, 0, 0) : Vec3(0, 1, 0);
    if (b.has("u")) u = b.at("u").vec3();
    u = u - d * dot(u, d);
    if (!(norm(u) > 1e-9)) (b.has("u") ? b.at("u") : b).fail("u must not be parallel to the direction");
    s.beam.u = normalize(u);
    if (b.has("center")) s.beam.center = b.at("center").vec3();
    else if (b.has("direction")) b.fail("a beam with a direction needs a \"center\"");
    if (b.has("size")) std::tie(s.beam.width, s.beam.height) = b.at("size").pair(false);
    if (b.has("pixels")) {
      const auto p = b.at("pixels").pair(true);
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
    const Node g = f.at("shadowgraph");
    g.only({"distance", "bin"});
    if (g.has("distance")) s.screenDistance = g.at("distance").nonNegative();
    if (g.has("bin")) s.screenBin = int(g.at("bin").integer(1, 1024));
  }
  if (f.has("knife_edge")) {
    const Node k = f.at("knife_edge");
    k.only({"focal_length", "source_image", "angle_deg", "cutoff"});
    if (k.has("focal_length")) s.focalLength = k.at("focal_length").positive();
    if (k.has("source_image")) s.sourceImage = k.at("source_image").positive();
    if (k.has("angle_deg")) s.knifeAngleDeg = k.at("angle_deg").number();
    if (k.has("cutoff")) {
      s.cutoff = k.at("cutoff").number();
      if (!(s.cutoff >= 0 && s.cutoff < 1)) k.at("cutoff").fail("must be in [0, 1)");
    }
  }
  if (f.has("color_filter")) {
    const Node k = f.at("color_filter");
    k.only({"range"});
    if (k.has("range")) s.colorRange = k.at("range").positive();
  }
  if (f.has("interferogram")) {
    const Node k = f.at("interferogram");
    k.only({"fringe_spacing", "fringe_angle_deg"});
    if (k.has("fringe_spacing")) s.fringeSpacing = k.at("fringe_spacing").positive();
    if (k.has("fringe_angle_deg")) s.fringeAngleDeg = k.at("fringe_angle_deg").number();
  }
  if (f.has("bos")) {
    const Node k = f.at("bos");
    k.only({"distance", "dot_radius", "dot_spacing", "camera_distance", "pattern", "pattern_size"});
    if (k.has("distance")) s.backgroundDistance = k.at("distance").nonNegative();
    if (k.has("camera_distance")) s.cameraDistance = k.at("camera_distance").positive();
    if (k.has("pattern")) {
      const Node pn = k.at("pattern");
      if (!pn.j.is_string() || pn.j.get<std::string>().empty()) pn.fail("must be the path of a PNG image");
      std::filesystem::path path = pn.j.get<std::string>();
      // A relative path is read from the scene file's folder.
      if (path.is_relative() && !label.empty() && label.front() != '<')
        path = std::filesystem::path(label).parent_path() / path;
      s.patternFile = path.string();
      s.patternWidth = s.beam.width;  // default: the beam's width (set below if given)
    }
    if (k.has("pattern_size")) {
      if (!k.has("pattern")) k.at("pattern_size").fail("needs \"pattern\"");
      const auto [w, h] = k.at("pattern_size").pair(false);
      s.patternWidth = w;
      s.patternHeight = h;
    }
    if (k.has("dot_radius")) s.dotRadius = k.at("dot_radius").positive();
    if (k.has("dot_spacing")) s.dotSpacing = k.at("dot_spacing").positive();
  }
  return s;
}

}  // namespace grin::flow
