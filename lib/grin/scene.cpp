#include "grin/scene.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <unordered_map>
#include <unordered_set>

#include "grin/error.h"
#include "grin/io/field.h"
#include "grin/geometry/geometry.h"
#include "grin/flow/phase_object.h"
#include "grin/media/analytic.h"
#include "grin/media/dispersive.h"
#include "grin/media/stored_gradient.h"
#include "grin/settings.h"
#include "grin/media/vdb.h"
#include "grin/random.h"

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

/// Rays of all seeds together at most (56 bytes each, before any path is traced).
constexpr std::int64_t kMaxSeeds = 20000000;

/// The surface mask examines, for each shape, the cells of its box and, for each triangle, the
/// cells of its box (geometry.cpp). At most this many in all: a build of a few seconds.
constexpr double kMaxMaskWork = 2e8;

/// Refuses a cell size whose cell indices overflow an int or whose mask would take too long to
/// build; `at` names "/geometry/cell" (or the root, for the default cell).
void checkCellWork(const std::vector<SceneObject>& objects, const Box& scene, double cell, const Field& at) {
  auto cellText = [&] {
    std::ostringstream s;
    s << "a cell of " << cell;
    return s.str();
  };
  double far = 0;
  for (int i = 0; i < 3; ++i) far = std::fmax(far, std::fmax(std::fabs(scene.lo[i]), std::fabs(scene.hi[i])));
  if (!(far / cell < 1e9))
    at.fail(cellText() + " is too small for /bounds: cell indices would overflow (at most 1e9 cells from "
            "the origin to the far corner of the box)");
  auto cells = [&](const Box& b) {
    double n = 1;
    for (int i = 0; i < 3; ++i) {
      const double lo = std::fmax(b.lo[i], scene.lo[i]), hi = std::fmin(b.hi[i], scene.hi[i]);
      if (!(lo <= hi)) return 0.0;
      n *= std::floor(hi / cell + 0.02) - std::floor(lo / cell - 0.02) + 1;
    }
    return n;
  };
  double work = 0;
  for (const SceneObject& o : objects) {
    if (!o.isMesh) {
      work += cells(o.shape.bounds(scene));
    } else {
      for (const auto& t : o.mesh.triangles) {
        const Vec3 &a = o.mesh.vertices[t[0]], &b = o.mesh.vertices[t[1]], &c = o.mesh.vertices[t[2]];
        Box tb;
        for (int i = 0; i < 3; ++i) {
          tb.lo[i] = std::fmin(a[i], std::fmin(b[i], c[i]));
          tb.hi[i] = std::fmax(a[i], std::fmax(b[i], c[i]));
        }
        work += cells(tb);
        if (work > kMaxMaskWork) break;
      }
    }
    if (work > kMaxMaskWork) {
      std::ostringstream s;
      s << cellText() << " makes the surface mask examine more than " << kMaxMaskWork
        << " cells (object \"" << o.name << "\" reaches the limit): choose a larger /geometry/cell";
      at.fail(s.str());
    }
  }
}

void parseObjects(const Field& root, Scene& scene) {
  const Field list = root.at("objects");
  std::vector<SceneObject> objects;
  const std::unordered_map<std::string, int> indices = mediumIndices(scene);
  std::unordered_set<std::string> objectNames;
  for (std::size_t i = 0; i < list.array().size(); ++i) {
    const Field f = list.at(i);
    f.allowOnly({"name", "shape", "mesh", "inside", "outside", "surface", "albedo"});
    SceneObject o;
    o.name = f.has("name") ? f.at("name").string() : "object " + std::to_string(i);
    // Receivers and messages find objects by name: two of one name would be one of them.
    if (!objectNames.insert(o.name).second)
      (f.has("name") ? f.at("name") : f).fail("another object is named \"" + o.name + "\"");
    if (f.has("shape") == f.has("mesh")) f.fail("needs exactly one of \"shape\" and \"mesh\"");
    if (f.has("shape")) {
      o.shape = Shape::fromJson(f.at("shape"));
    } else {
      o.isMesh = true;
      o.mesh = TriangleMesh::fromJson(f.at("mesh"));
    }
    o.insideMedium = f.has("inside") ? mediumIndex(f.at("inside"), indices) : scene.ambient;
    o.outsideMedium = f.has("outside") ? mediumIndex(f.at("outside"), indices) : scene.ambient;
    o.mediaDeclared = f.has("inside") || f.has("outside");
    if (o.isMesh && o.insideMedium != o.outsideMedium) {
      const std::string fault = o.mesh.closureFault();
      if (!fault.empty()) f.at("mesh").fail(fault);
    }
    const std::string kind = f.has("surface") ? f.at("surface").string() : "dielectric";
    bool known = false;
    for (SurfaceKind k : {SurfaceKind::Dielectric, SurfaceKind::Mirror, SurfaceKind::Diffuse,
                          SurfaceKind::Absorber, SurfaceKind::Receiver})
      if (kind == surfaceKindName(k)) { o.kind = k; known = true; }
    if (!known)
      f.at("surface").fail("unknown surface \"" + kind +
                           "\" (known: dielectric, mirror, diffuse, absorber, receiver)");
    if (f.has("albedo")) {
      o.albedo = f.at("albedo").number();
      if (!(o.albedo >= 0 && o.albedo <= 1)) f.at("albedo").fail("must be in [0, 1]");
    }
    objects.push_back(std::move(o));
  }
  double cell = scene.bounds.extent()[0];
  for (int k = 1; k < 3; ++k) cell = std::fmax(cell, scene.bounds.extent()[k]);
  cell /= 200;
  if (root.has("geometry")) {
    const Field g = root.at("geometry");
    g.allowOnly({"cell"});
    if (g.has("cell")) cell = g.at("cell").positive();
  }
  checkCellWork(objects, scene.bounds, cell,
                root.has("geometry") && root.at("geometry").has("cell") ? root.at("geometry").at("cell")
                                                                        : root);
  scene.geometry = std::make_shared<Geometry>(std::move(objects), scene.bounds, cell);
}

/// A unit vector perpendicular to u.
Vec3 anyPerpendicular(const Vec3& u) {
  const Vec3 a = std::fabs(u.x) < 0.9 ? Vec3(1, 0, 0) : Vec3(0, 1, 0);
  return normalize(cross(u, a));
}

/// Rotates v about the unit axis k by angle (Rodrigues).
Vec3 rotate(const Vec3& v, const Vec3& k, double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  return v * c + cross(k, v) * s + k * (dot(k, v) * (1 - c));
}

void parseSeeds(const Field& list, std::uint64_t randomSeed, std::vector<Seed>& out) {
  const json& arr = list.array();
  for (std::size_t i = 0; i < arr.size(); ++i) {
    const Field f = list.at(i);
    const std::string type = f.at("type").string();
    const double wl = f.has("wavelength") ? f.at("wavelength").positive() : 550.0;
    if (type == "rays") {
      f.allowOnly({"type", "rays", "wavelength"});
      const Field rays = f.at("rays");
      for (std::size_t k = 0; k < rays.array().size(); ++k) {
        const Field r = rays.at(k);
        r.allowOnly({"origin", "direction", "wavelength"});
        if (std::int64_t(out.size()) >= kMaxSeeds) r.fail("more than " + std::to_string(kMaxSeeds) + " rays in all the seeds");
        out.push_back({r.at("origin").vec3(), r.at("direction").direction(),
                       r.has("wavelength") ? r.at("wavelength").positive() : wl});
      }
    } else if (type == "fan") {
      f.allowOnly({"type", "origin", "direction", "normal", "half_angle_deg", "count", "wavelength"});
      const Vec3 o = f.at("origin").vec3();
      const Vec3 d = normalize(f.at("direction").direction());
      Vec3 k = f.has("normal") ? normalize(f.at("normal").direction()) : anyPerpendicular(d);
      if (norm(cross(k, d)) < 1e-9) f.at("normal").fail("must not be parallel to the direction");
      k = normalize(k - d * dot(k, d));
      const double half = f.at("half_angle_deg").number();
      if (!(half >= 0 && half < 180)) f.at("half_angle_deg").fail("must be in [0, 180)");
      const auto count = f.at("count").integer(1, kMaxSeeds - std::int64_t(out.size()));
      for (std::int64_t j = 0; j < count; ++j) {
        const double a = count == 1 ? 0.0 : (-half + 2.0 * half * j / double(count - 1)) * kPi / 180;
        out.push_back({o, rotate(d, k, a), wl});
      }
    } else if (type == "grid") {
      f.allowOnly({"type", "center", "direction", "u", "width", "height", "nx", "ny", "wavelength"});
      const Vec3 c = f.at("center").vec3();
      const Vec3 d = normalize(f.at("direction").direction());
      Vec3 u = f.has("u") ? f.at("u").direction() : anyPerpendicular(d);
      u = u - d * dot(u, d);
      if (norm(u) < 1e-9) f.at("u").fail("must not be parallel to the direction");
      u = normalize(u);
      const Vec3 v = cross(d, u);
      const double w = f.at("width").nonNegative();
      const double h = f.has("height") ? f.at("height").nonNegative() : 0.0;
      const auto nx = f.at("nx").integer(1, 100000);
      const auto ny = f.has("ny") ? f.at("ny").integer(1, 100000) : 1;
      if (nx * ny > kMaxSeeds - std::int64_t(out.size()))
        f.fail(std::to_string(nx) + " x " + std::to_string(ny) + " rays: more than " +
               std::to_string(kMaxSeeds) + " rays in all the seeds");
      for (std::int64_t b = 0; b < ny; ++b)
        for (std::int64_t a = 0; a < nx; ++a) {
          const double x = nx == 1 ? 0.0 : w * (double(a) / double(nx - 1) - 0.5);
          const double y = ny == 1 ? 0.0 : h * (double(b) / double(ny - 1) - 0.5);
          out.push_back({c + u * x + v * y, d, wl});
        }
    } else if (type == "random_cone") {
      f.allowOnly({"type", "origin", "direction", "half_angle_deg", "count", "wavelength"});
      const Vec3 o = f.at("origin").vec3();
      const Vec3 d = normalize(f.at("direction").direction());
      const double half = f.at("half_angle_deg").number();
      if (!(half >= 0 && half <= 180)) f.at("half_angle_deg").fail("must be in [0, 180]");
      const auto count = f.at("count").integer(1, kMaxSeeds - std::int64_t(out.size()));
      const Vec3 u = anyPerpendicular(d), v = cross(d, u);
      const double cmin = std::cos(half * kPi / 180);
      const std::uint64_t stream = out.size();
      for (std::int64_t j = 0; j < count; ++j) {
        // Uniform over the solid angle of the cone; draw j depends on (seed, j) only.
        CounterRng rng(randomSeed, stream + static_cast<std::uint64_t>(j));
        const double cz = 1.0 - rng.uniform() * (1.0 - cmin);
        const double phi = 2 * kPi * rng.uniform();
        const double sz = std::sqrt(std::fmax(0.0, 1 - cz * cz));
        out.push_back({o, d * cz + u * (sz * std::cos(phi)) + v * (sz * std::sin(phi)), wl});
      }
    } else {
      f.at("type").fail("unknown seed type \"" + type + "\" (known: rays, fan, grid, random_cone)");
    }
  }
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

int objectIndex(const Field& f, const Scene& scene) {
  const std::string name = f.string();
  if (scene.geometry)
    for (std::size_t i = 0; i < scene.geometry->objects().size(); ++i)
      if (scene.geometry->objects()[i].name == name) return static_cast<int>(i);
  f.fail("no object named \"" + name + "\" in /objects");
}

AngularDistribution parseDistribution(const Field& f) {
  AngularDistribution a;
  const std::string type = f.at("type").string();
  if (type == "isotropic" || type == "lambertian") {
    f.allowOnly({"type"});
    a.type = type == "isotropic" ? AngularDistribution::Type::Isotropic
                                 : AngularDistribution::Type::Lambertian;
  } else if (type == "cone") {
    f.allowOnly({"type", "half_angle_deg"});
    a.type = AngularDistribution::Type::Cone;
    const double h = f.at("half_angle_deg").number();
    if (!(h > 0 && h <= 180)) f.at("half_angle_deg").fail("must be in (0, 180]");
    a.halfAngle = h * kPi / 180;
  } else if (type == "table") {
    f.allowOnly({"type", "angles_deg", "intensity"});
    a.type = AngularDistribution::Type::Table;
    const Field A = f.at("angles_deg"), I = f.at("intensity");
    if (A.array().size() < 2) A.fail("needs at least 2 angles");
    if (I.array().size() != A.array().size()) I.fail("must have one value per angle");
    for (std::size_t i = 0; i < A.array().size(); ++i) {
      const double deg = A.at(i).number();
      if (i == 0 && deg != 0) A.at(0).fail("the first angle must be 0");
      if (i > 0 && !(deg * kPi / 180 > a.tableAngles.back())) A.at(i).fail("angles must increase");
      if (deg > 180) A.at(i).fail("must be at most 180");
      a.tableAngles.push_back(deg * kPi / 180);
      a.tableIntensity.push_back(I.at(i).nonNegative());
    }
    double any = 0;
    for (double v : a.tableIntensity) any += v;
    if (!(any > 0)) I.fail("must not be all zero");
  } else {
    f.at("type").fail("unknown distribution \"" + type + "\" (known: isotropic, lambertian, cone, table)");
  }
  return a;
}

Spectrum parseSpectrum(const Field& f) {
  f.allowOnly({"wavelengths", "weights"});
  Spectrum sp;
  sp.wavelengths.clear();
  sp.weights.clear();
  const Field W = f.at("wavelengths");
  if (W.array().empty()) W.fail("needs at least one wavelength");
  for (std::size_t i = 0; i < W.array().size(); ++i) sp.wavelengths.push_back(W.at(i).positive());
  if (f.has("weights")) {
    const Field P = f.at("weights");
    if (P.array().size() != W.array().size()) P.fail("must have one weight per wavelength");
    for (std::size_t i = 0; i < P.array().size(); ++i) sp.weights.push_back(P.at(i).nonNegative());
  } else {
    sp.weights.assign(sp.wavelengths.size(), 1.0);
  }
  double sum = 0;
  for (double w : sp.weights) sum += w;
  if (!(sum > 0)) f.at("weights").fail("must not be all zero");
  if (!std::isfinite(sum)) {
    // Weights near the largest double overflow their sum: scaled by the largest first (only
    // then, so that the weights of every other spectrum stay bit for bit).
    const double top = *std::max_element(sp.weights.begin(), sp.weights.end());
    sum = 0;
    for (double& w : sp.weights) sum += (w /= top);
  }
  for (double& w : sp.weights) w /= sum;
  return sp;
}

void parseSources(const Field& list, Scene& scene) {
  double total = 0;
  for (std::size_t i = 0; i < list.array().size(); ++i) {
    const Field f = list.at(i);
    LightSource src;
    const std::string type = f.at("type").string();
    src.name = f.has("name") ? f.at("name").string() : "source " + std::to_string(i);
    if (type == "point") {
      f.allowOnly({"type", "name", "power", "spectrum", "position", "axis", "distribution"});
      src.type = LightSource::Type::Point;
      src.position = f.at("position").vec3();
      src.axis = normalize(f.directionOr("axis", {0, 0, 1}));
    } else if (type == "led") {
      f.allowOnly({"type", "name", "power", "spectrum", "center", "normal", "radius", "distribution"});
      src.type = LightSource::Type::Led;
      src.position = f.at("center").vec3();
      src.axis = normalize(f.at("normal").direction());
      src.radius = f.at("radius").positive();
      if (!(src.radius <= norm(scene.bounds.extent())))
        f.at("radius").fail("is larger than the diagonal of /bounds");
    } else if (type == "beam") {
      f.allowOnly({"type", "name", "power", "spectrum", "center", "direction", "radius"});
      src.type = LightSource::Type::Beam;
      src.position = f.at("center").vec3();
      src.axis = normalize(f.at("direction").direction());
      src.radius = f.at("radius").positive();
      if (!(src.radius <= norm(scene.bounds.extent())))
        f.at("radius").fail("is larger than the diagonal of /bounds");
    } else if (type == "area") {
      f.allowOnly({"type", "name", "power", "spectrum", "object"});
      src.type = LightSource::Type::Area;
      src.object = objectIndex(f.at("object"), scene);
      const SceneObject& o = scene.geometry->objects()[src.object];
      if (!o.isMesh) f.at("object").fail("an area source needs a mesh object, \"" + o.name + "\" is a shape");
      src.mesh = o.mesh;
    } else {
      f.at("type").fail("unknown source type \"" + type + "\" (known: point, led, beam, area)");
    }
    src.power = f.at("power").positive();
    if (f.has("distribution")) src.angular = parseDistribution(f.at("distribution"));
    else if (src.type == LightSource::Type::Led) src.angular.type = AngularDistribution::Type::Lambertian;
    if (f.has("spectrum")) src.spectrum = parseSpectrum(f.at("spectrum"));
    try {
      src.prepare();
    } catch (const Error& e) {
      f.fail(e.what());
    }
    if (src.type != LightSource::Type::Area && !scene.bounds.contains(src.position))
      f.at(type == "point" ? "position" : "center").fail("lies outside /bounds");
    total += src.power;  // in source order, as a sum over all of them would add
    scene.sources.push_back(std::move(src));
    if (!std::isfinite(total)) f.at("power").fail("the sources' powers add up to more than a double holds");
  }
}

void parseReceivers(const Field& list, Scene& scene) {
  std::set<int> used;
  for (std::size_t i = 0; i < list.array().size(); ++i) {
    const Field f = list.at(i);
    f.allowOnly({"name", "object", "center", "normal", "u", "size", "pixels"});
    ReceiverSpec r;
    const Field obj = f.at("object");
    r.object = objectIndex(obj, scene);
    const SceneObject& o = scene.geometry->objects()[r.object];
    if (o.kind != SurfaceKind::Receiver)
      obj.fail("object \"" + o.name + "\" has surface \"" + surfaceKindName(o.kind) +
               "\", not \"receiver\"");
    if (!used.insert(r.object).second) obj.fail("object \"" + o.name + "\" has a receiver already");
    r.name = f.has("name") ? f.at("name").string() : o.name;
    const bool flat = !o.isMesh && (o.shape.type == ShapeType::Plane || o.shape.type == ShapeType::Disk);
    if (!f.has("normal") && !flat) f.fail("needs \"normal\" (the object is not a plane or disk)");
    const Vec3 nrm = normalize(f.has("normal") ? f.at("normal").direction() : o.shape.axis);
    // The grid lies across the normal: a normal in the object's own plane stands the grid
    // edge-on to the surface the photons land on (every pixel's area then means nothing).
    if (flat && std::fabs(dot(nrm, normalize(o.shape.axis))) < 1e-6)
      f.at("normal").fail("lies in the plane of object \"" + o.name +
                          "\": the receiver's grid would stand edge-on to it; give the plane's normal "
                          "(or leave \"normal\" out)");
    if (!f.has("center") && o.isMesh) f.fail("needs \"center\" (the object is a mesh)");
    r.center = f.has("center") ? f.at("center").vec3() : o.shape.center;
    Vec3 u = f.has("u") ? f.at("u").direction() : anyPerpendicular(nrm);
    u = u - nrm * dot(u, nrm);
    if (norm(u) < 1e-9) f.at("u").fail("must not be parallel to the normal");
    r.u = normalize(u);
    r.v = cross(nrm, r.u);
    const Field size = f.at("size");
    if (!size.value().is_array() || size.value().size() != 2) size.fail("must be [width, height]");
    r.width = size.at(0).positive();
    r.height = size.at(1).positive();
    const double diag = norm(scene.bounds.extent());
    for (int k = 0; k < 2; ++k)
      if (!((k ? r.height : r.width) >= 1e-9 * diag && (k ? r.height : r.width) <= 1e9 * diag))
        size.at(std::size_t(k)).fail("must be between 1e-9 and 1e9 times the diagonal of /bounds");
    if (f.has("pixels")) {
      const Field px = f.at("pixels");
      if (!px.value().is_array() || px.value().size() != 2) px.fail("must be [nx, ny]");
      r.nx = static_cast<int>(px.at(0).integer(1, 16384));
      r.ny = static_cast<int>(px.at(1).integer(1, 16384));
    }
    scene.receivers.push_back(r);
  }
}

void parseIntegratorSettings(const Field& f, TraceSettings& s, const Box& box) {
  f.allowOnly({"type", "step", "tolerance", "min_step", "max_step", "max_steps",
               "max_propagation", "boundary_tolerance"});
  if (f.has("type")) {
    const std::string fault = integratorFault(f.at("type").string(), s.integrator);
    if (!fault.empty()) f.at("type").fail(fault);
  }
  if (f.has("step")) {
    s.step = f.at("step").positive();
    const std::string fault = stepFault(s.step, box);
    if (!fault.empty()) f.at("step").fail(fault);
  }
  if (f.has("tolerance")) s.tolerance = f.at("tolerance").positive();
  if (f.has("min_step")) s.minStep = f.at("min_step").positive();
  if (f.has("max_step")) s.maxStep = f.at("max_step").positive();
  if (f.has("max_steps")) s.maxSteps = f.at("max_steps").integer(1, kMaxStepsLimit);
  if (f.has("max_propagation")) s.maxPropagation = f.at("max_propagation").positive();
  if (f.has("boundary_tolerance")) s.boundaryTolerance = f.at("boundary_tolerance").positive();
  if (s.minStep > s.maxStep) f.fail("min_step is larger than max_step");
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
  if (root.has("objects")) parseObjects(root, scene);
  else if (root.has("geometry")) root.at("geometry").fail("there are no objects to build geometry for");
  if (root.has("integrator")) parseIntegratorSettings(root.at("integrator"), scene.settings, scene.bounds);
  if (root.has("sources")) parseSources(root.at("sources"), scene);
  if (root.has("receivers")) parseReceivers(root.at("receivers"), scene);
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
    parseSeeds(root.at("seeds"), scene.randomSeed, scene.seeds);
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
