#include "grin/scene.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <unordered_map>
#include <unordered_set>

#include "grin/error.h"
#include "grin/flow/phase_object.h"
#include "grin/geometry/geometry.h"
#include "grin/io/field.h"
#include "grin/media/analytic.h"
#include "grin/media/dispersive.h"
#include "grin/media/vdb.h"
#include "grin/seeds.h"
#include "grin/settings.h"

namespace grin {
namespace {

using json = nlohmann::json;

/// Scene files larger than this are refused (the largest shipped scene is a few kB).
constexpr std::size_t kMaxSceneBytes = std::size_t(64) << 20;

/// The medium types of the scene format, in the order the message of an unknown type lists them;
/// each parses its own entry beside its class.
struct MediumType {
  const char* name;
  MediumPtr (*fromJson)(const Field&);
};
constexpr MediumType kMediumTypes[] = {
    {"homogeneous", HomogeneousMedium::fromJson}, {"parabolic", ParabolicMedium::fromJson},
    {"luneburg", LuneburgMedium::fromJson},       {"fisheye", FisheyeMedium::fromJson},
    {"linear_n2", LinearN2Medium::fromJson},      {"exponential", ExponentialMedium::fromJson},
    {"polynomial", PolynomialMedium::fromJson},   {"gaussian", GaussianMedium::fromJson},
    {"vdb", VdbMedium::fromJson},
};

MediumPtr parseMedium(const Field& f) {
  const std::string type = f.at("type").string();
  std::string known;
  for (const MediumType& t : kMediumTypes) {
    if (type == t.name) return t.fromJson(f);
    known += (known.empty() ? "" : ", ") + std::string(t.name);
  }
  f.at("type").fail("unknown medium type \"" + type + "\" (known: " + known + ")");
}

/// A medium with the light-transport fields every type accepts: "absorption" (Beer-Lambert, per
/// scene unit) and "dispersion" (one law, or a law per coefficient of a parabolic or polynomial
/// profile).
MediumPtr parseMediumWithOptics(const Field& f, const Box& bounds, double& absorption) {
  f.requireObject();
  json base = f.value();
  base.erase("absorption");
  base.erase("dispersion");
  MediumPtr m = parseMedium(f.with(base));
  absorption = f.has("absorption") ? f.at("absorption").nonNegative() : 0.0;
  if (!f.has("dispersion")) return m;
  const Field d = f.at("dispersion");
  if (!d.value().is_object() || d.has("law")) return DispersiveMedium::fromJson(d, m, bounds);
  if (const auto* q = dynamic_cast<const PolynomialMedium*>(m.get())) return ChromaticPolynomialMedium::fromJson(d, *q);
  if (const auto* p = dynamic_cast<const ParabolicMedium*>(m.get())) return ChromaticParabolicMedium::fromJson(d, *p);
  d.fail("a law per coefficient (an object without \"law\") is for a \"parabolic\" medium (\"n0\", \"g\") "
         "or a \"polynomial\" one (\"n0\", \"nr2\", ... \"nz3\")");
}

/// "media" (named media) and "medium" (the ambient one: a name, or a medium given inline).
void parseMedia(const Field& root, Scene& scene, const NamedMedia& given) {
  // Names looked up in a hash set: a scene may declare a million media.
  std::unordered_set<std::string> names;
  for (const auto& [name, medium] : given) {
    if (!medium) throw Error(root.file() + ": the in-memory medium \"" + name + "\" is empty");
    if (!names.insert(name).second)
      throw Error(root.file() + ": two in-memory media are named \"" + name + "\"");
    scene.mediumNames.push_back(name);
    scene.media.push_back(medium);
    scene.absorption.push_back(0.0);
  }
  if (root.has("media")) {
    const Field media = root.at("media");
    media.requireObject();
    for (auto it = media.value().begin(); it != media.value().end(); ++it) {
      if (!names.insert(it.key()).second) media.at(it.key()).fail("an in-memory medium has this name already");
      scene.mediumNames.push_back(it.key());
      double a = 0;
      scene.media.push_back(parseMediumWithOptics(media.at(it.key()), scene.bounds, a));
      scene.absorption.push_back(a);
    }
  }
  const Field m = root.at("medium");
  if (m.value().is_string()) {
    const std::string name = m.string();
    const auto it = std::find(scene.mediumNames.begin(), scene.mediumNames.end(), name);
    if (it == scene.mediumNames.end()) m.fail("no medium named \"" + name + "\" in /media");
    scene.ambient = static_cast<int>(it - scene.mediumNames.begin());
  } else {
    scene.mediumNames.push_back("ambient");
    double a = 0;
    scene.media.push_back(parseMediumWithOptics(m, scene.bounds, a));
    scene.absorption.push_back(a);
    scene.ambient = static_cast<int>(scene.media.size() - 1);
  }
  scene.medium = scene.media[scene.ambient];
}

/// The index of each medium name (the first medium of that name, as a search in order finds).
std::unordered_map<std::string, int> mediumIndices(const Scene& scene) {
  std::unordered_map<std::string, int> out;
  out.reserve(scene.mediumNames.size());
  for (std::size_t k = 0; k < scene.mediumNames.size(); ++k) out.emplace(scene.mediumNames[k], int(k));
  return out;
}

int mediumIndex(const Field& f, const std::unordered_map<std::string, int>& indices) {
  const std::string name = f.string();
  const auto it = indices.find(name);
  if (it == indices.end()) f.fail("no medium named \"" + name + "\" in /media");
  return it->second;
}

double unitMeters(const Field& f) {
  const std::string u = f.string();
  if (u == "m") return 1.0;
  if (u == "cm") return 1e-2;
  if (u == "mm") return 1e-3;
  if (u == "um" || u == "µm") return 1e-6;
  if (u == "nm") return 1e-9;
  f.fail("unknown unit \"" + u + "\" (known: m, cm, mm, um, nm)");
}

}  // namespace

Scene parseScene(const std::string& text, const std::string& label,
                 std::optional<std::uint64_t> randomSeed) {
  return parseScene(text, label, randomSeed, NamedMedia{});
}

Scene parseScene(const std::string& text, const std::string& label,
                 std::optional<std::uint64_t> randomSeed, const NamedMedia& given) {
  SceneContext context;
  context.media = given;
  return parseScene(text, label, randomSeed, context);
}

Scene parseScene(const std::string& text, const std::string& label,
                 std::optional<std::uint64_t> randomSeed, const SceneContext& context) {
  const NamedMedia& given = context.media;
  Scene scene;
  json j = readJsonDocument(text, label);
  const Field root(j, "", label, &scene.inputFiles);
  root.allowOnly({"name", "description", "units", "seed", "bounds", "medium", "media", "objects",
                  "geometry", "seeds", "integrator", "sources", "receivers", "cameras",
                  "camera_settings", "schlieren"});
  scene.file = label;
  scene.name = root.has("name") ? root.at("name").string() : std::string();
  if (root.has("units")) scene.unitMeters = unitMeters(root.at("units"));
  if (root.has("description")) root.at("description").string();
  scene.randomSeed =
      root.has("seed") ? static_cast<std::uint64_t>(root.at("seed").integer(0, INT64_MAX)) : 0;
  if (randomSeed) scene.randomSeed = *randomSeed;

  if (root.has("bounds") || !context.defaultBounds) {
    const Field b = root.at("bounds");
    b.allowOnly({"min", "max"});
    scene.bounds.lo = b.at("min").vec3();
    scene.bounds.hi = b.at("max").vec3();
    for (int i = 0; i < 3; ++i)
      if (!(scene.bounds.hi[i] > scene.bounds.lo[i]))
        b.at("max").fail("must exceed /bounds/min on every axis");
  } else {
    scene.bounds = *context.defaultBounds;
    for (int i = 0; i < 3; ++i)
      if (!(scene.bounds.hi[i] > scene.bounds.lo[i]))
        throw Error(label + ": the field's box (the default /bounds) is flat or empty on axis " +
                    std::to_string(i) + "; give /bounds");
  }

  if (!root.has("medium") && !context.defaultMedium.empty()) j["medium"] = context.defaultMedium;
  parseMedia(root, scene, given);
  if (root.has("objects")) {
    const std::unordered_map<std::string, int> indices = mediumIndices(scene);
    scene.geometry = Geometry::fromJson(root, scene.bounds, [&](const Field& f) { return mediumIndex(f, indices); },
                                        scene.ambient);
  }
  else if (root.has("geometry")) root.at("geometry").fail("there are no objects to build geometry for");
  if (root.has("integrator")) traceSettingsFromJson(root.at("integrator"), scene.settings, scene.bounds);
  if (root.has("sources")) scene.sources = sourcesFromJson(root.at("sources"), scene.bounds, scene.geometry.get());
  if (root.has("receivers"))
    scene.receivers = receiversFromJson(root.at("receivers"), scene.bounds, scene.geometry.get());
  if (root.has("cameras")) scene.cameras = camerasFromJson(root.at("cameras"), scene.bounds);
  scene.cameraSettings.seed = scene.randomSeed;
  if (root.has("camera_settings"))
    cameraSettingsFromJson(root.at("camera_settings"), scene.cameraSettings, scene.progressive);
  // Seeds are what `grin trace` traces; a scene made for light sources or cameras may have none.
  // "schlieren" is read by grin schlieren (lib/grin/flow/flow_scene.cpp).
  if (root.has("seeds") || (!context.seedsGiven && scene.cameras.empty() && !root.has("sources") &&
                            !root.has("schlieren"))) {
    if (!root.has("seeds"))
      root.fail("missing required field \"seeds\": the rays to trace (a scene made for sources, cameras "
                "or a \"schlieren\" section, or traced with rays given to it, needs none)");
    scene.seeds = seedsFromJson(root.at("seeds"), scene.randomSeed);
    if (scene.seeds.empty()) root.at("seeds").fail("must produce at least one ray");
  }
  return scene;
}

Scene loadScene(const std::string& path, std::optional<std::uint64_t> randomSeed) {
  return parseScene(readSceneFile(path), path, randomSeed);
}

std::string readSceneFile(const std::string& path) {
  if (path.find('\0') != std::string::npos) {
    std::string shown;
    for (char c : path) shown += c == '\0' ? std::string("\\0") : std::string(1, c);
    throw Error(shown + ": the scene file's path holds a NUL byte");
  }
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw Error(path + ": is a folder, not a scene file");
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    const int err = errno;
    throw Error(path + ": cannot open the scene file: " +
                (std::filesystem::exists(path, ec) ? std::strerror(err) : "no such file"));
  }
  // Read at most kMaxSceneBytes + 1: /dev/zero or an endless pipe ends here.
  std::string text;
  char buf[1 << 16];
  while (in && text.size() <= kMaxSceneBytes) {
    in.read(buf, sizeof buf);
    text.append(buf, static_cast<std::size_t>(in.gcount()));
  }
  if (in.bad()) throw Error(path + ": read error");
  if (text.size() > kMaxSceneBytes)
    throw Error(path + ": larger than " + std::to_string(kMaxSceneBytes >> 20) +
                " MB: not a scene file (meshes and grids go in files of their own)");
  return text;
}

}  // namespace grin
