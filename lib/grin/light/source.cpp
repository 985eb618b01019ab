#include "grin/light/source.h"

#include <algorithm>
#include <cmath>

#include "grin/error.h"
#include "grin/geometry/geometry.h"
#include "grin/io/field.h"

namespace grin {
namespace {

double tableValue(const std::vector<double>& a, const std::vector<double>& I, double theta) {
  if (theta < a.front() || theta > a.back()) return 0.0;
  const auto it = std::upper_bound(a.begin(), a.end(), theta);
  if (it == a.end()) return I.back();
  const std::size_t k = static_cast<std::size_t>(it - a.begin());
  if (k == 0) return I.front();
  const double f = (theta - a[k - 1]) / (a[k] - a[k - 1]);
  return I[k - 1] * (1 - f) + I[k] * f;
}
}  // namespace

void orthonormalBasis(const Vec3& w, Vec3& u, Vec3& v) {
  const Vec3 a = std::fabs(w.x) < 0.9 ? Vec3(1, 0, 0) : Vec3(0, 1, 0);
  u = normalize(cross(a, w));
  v = cross(w, u);
}

Vec3 anyPerpendicular(const Vec3& u) {
  const Vec3 a = std::fabs(u.x) < 0.9 ? Vec3(1, 0, 0) : Vec3(0, 1, 0);
  return normalize(cross(u, a));
}

void AngularDistribution::prepare() {
  if (type != Type::Table) return;
  // CDF of theta for the density I(theta) sin(theta), on a fine grid (trapezoid rule).
  const int n = 4096;
  const double top = tableAngles.back();
  mCdfTheta.resize(n + 1);
  mCdf.assign(n + 1, 0.0);
  double prev = 0;
  for (int k = 0; k <= n; ++k) {
    const double th = top * k / n;
    mCdfTheta[k] = th;
    const double f = tableValue(tableAngles, tableIntensity, th) * std::sin(th);
    if (k > 0) mCdf[k] = mCdf[k - 1] + 0.5 * (f + prev) * (top / n);
    prev = f;
  }
  mNorm = 2 * kPi * mCdf[n];
  if (!(mNorm > 0)) throw Error("angular table: the intensity integrates to zero");
  for (double& c : mCdf) c /= mCdf[n];
}

double AngularDistribution::sampleCosTheta(double u) const {
  switch (type) {
    case Type::Isotropic: return 1.0 - 2.0 * u;
    case Type::Lambertian: return std::sqrt(1.0 - u);  // pdf cos(theta) over the hemisphere
    case Type::Cone: return 1.0 - u * (1.0 - std::cos(halfAngle));
    case Type::Table: {
      const auto it = std::upper_bound(mCdf.begin(), mCdf.end(), u);
      const std::size_t k = std::clamp<std::size_t>(static_cast<std::size_t>(it - mCdf.begin()), 1,
                                                    mCdf.size() - 1);
      const double span = mCdf[k] - mCdf[k - 1];
      const double f = span > 0 ? (u - mCdf[k - 1]) / span : 0.5;
      return std::cos(mCdfTheta[k - 1] + f * (mCdfTheta[k] - mCdfTheta[k - 1]));
    }
  }
  return 1.0;
}

double AngularDistribution::intensityPerWatt(double theta) const {
  switch (type) {
    case Type::Isotropic: return 1.0 / (4 * kPi);
    case Type::Lambertian: return theta <= kPi / 2 ? std::cos(theta) / kPi : 0.0;
    case Type::Cone:
      return theta <= halfAngle ? 1.0 / (2 * kPi * (1 - std::cos(halfAngle))) : 0.0;
    case Type::Table: return tableValue(tableAngles, tableIntensity, theta) / mNorm;
  }
  return 0.0;
}

void LightSource::prepare() {
  axis = normalize(axis);
  angular.prepare();
  if (type == Type::Area) {
    areaCdf.assign(mesh.triangles.size(), 0.0);
    double sum = 0;
    for (std::size_t i = 0; i < mesh.triangles.size(); ++i) {
      const auto& t = mesh.triangles[i];
      sum += 0.5 * norm(cross(mesh.vertices[t[1]] - mesh.vertices[t[0]],
                              mesh.vertices[t[2]] - mesh.vertices[t[0]]));
      areaCdf[i] = sum;
    }
    area = sum;
    if (!(sum > 0)) throw Error("area source \"" + name + "\": the mesh has no area");
    for (double& c : areaCdf) c /= sum;
    offset = 1e-7 * mesh.bounds().diagonal();
  }
}

EmittedRay LightSource::emit(CounterRng& rng) const {
  EmittedRay e;
  auto around = [&](const Vec3& w, double cosT) {
    Vec3 a, b;
    orthonormalBasis(w, a, b);
    const double phi = 2 * kPi * rng.uniform();
    const double sinT = std::sqrt(std::fmax(0.0, 1 - cosT * cosT));
    return normalize(w * cosT + a * (sinT * std::cos(phi)) + b * (sinT * std::sin(phi)));
  };
  auto onDisk = [&](const Vec3& c, const Vec3& w, double r) {
    Vec3 a, b;
    orthonormalBasis(w, a, b);
    const double rho = r * std::sqrt(rng.uniform()), phi = 2 * kPi * rng.uniform();
    return c + a * (rho * std::cos(phi)) + b * (rho * std::sin(phi));
  };
  switch (type) {
    case Type::Point:
      e.origin = position;
      e.direction = around(axis, angular.sampleCosTheta(rng.uniform()));
      break;
    case Type::Led:
      e.origin = onDisk(position, axis, radius);
      e.direction = around(axis, angular.sampleCosTheta(rng.uniform()));
      break;
    case Type::Beam:
      e.origin = onDisk(position, axis, radius);
      e.direction = axis;
      break;
    case Type::Area: {
      const double x = rng.uniform();
      const std::size_t i = std::min<std::size_t>(
          static_cast<std::size_t>(std::upper_bound(areaCdf.begin(), areaCdf.end(), x) - areaCdf.begin()),
          areaCdf.size() - 1);
      const auto& t = mesh.triangles[i];
      double b1 = rng.uniform(), b2 = rng.uniform();
      if (b1 + b2 > 1) { b1 = 1 - b1; b2 = 1 - b2; }
      const Vec3 p0 = mesh.vertices[t[0]], p1 = mesh.vertices[t[1]], p2 = mesh.vertices[t[2]];
      const Vec3 nrm = mesh.normal(i);
      e.origin = p0 + (p1 - p0) * b1 + (p2 - p0) * b2 + nrm * offset;
      e.direction = around(nrm, std::sqrt(1.0 - rng.uniform()));  // Lambertian
      break;
    }
  }
  return e;
}

// ---- Scene files (docs/scene-format.md, "sources") ----

int objectIndex(const Field& f, const Geometry* geometry) {
  const std::string name = f.string();
  if (geometry)
    for (std::size_t i = 0; i < geometry->objects().size(); ++i)
      if (geometry->objects()[i].name == name) return static_cast<int>(i);
  f.fail("no object named \"" + name + "\" in /objects");
}

AngularDistribution AngularDistribution::fromJson(const Field& f) {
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

std::vector<LightSource> sourcesFromJson(const Field& list, const Box& bounds, const Geometry* geometry) {
  std::vector<LightSource> sources;
  double total = 0;
  for (std::size_t i = 0; i < list.array().size(); ++i) {
    const Field f = list.at(i);
    LightSource src;
    const std::string type = f.at("type").string();
    src.name = f.has("name") ? f.at("name").string() : "source " + std::to_string(i);
    // An LED and a beam are both a disc: its centre, its axis (the key naming it differs) and
    // its radius, which must fit in the scene.
    auto disc = [&](const char* axisKey) {
      src.position = f.at("center").vec3();
      src.axis = normalize(f.at(axisKey).direction());
      src.radius = f.at("radius").positive();
      if (!(src.radius <= norm(bounds.extent()))) f.at("radius").fail("is larger than the diagonal of /bounds");
    };
    if (type == "point") {
      f.allowOnly({"type", "name", "power", "spectrum", "position", "axis", "distribution"});
      src.type = LightSource::Type::Point;
      src.position = f.at("position").vec3();
      src.axis = normalize(f.directionOr("axis", {0, 0, 1}));
    } else if (type == "led") {
      f.allowOnly({"type", "name", "power", "spectrum", "center", "normal", "radius", "distribution"});
      src.type = LightSource::Type::Led;
      disc("normal");
    } else if (type == "beam") {
      f.allowOnly({"type", "name", "power", "spectrum", "center", "direction", "radius"});
      src.type = LightSource::Type::Beam;
      disc("direction");
    } else if (type == "area") {
      f.allowOnly({"type", "name", "power", "spectrum", "object"});
      src.type = LightSource::Type::Area;
      src.object = objectIndex(f.at("object"), geometry);
      const SceneObject& o = geometry->objects()[src.object];
      if (!o.isMesh) f.at("object").fail("an area source needs a mesh object, \"" + o.name + "\" is a shape");
      src.mesh = o.mesh;
    } else {
      f.at("type").fail("unknown source type \"" + type + "\" (known: point, led, beam, area)");
    }
    src.power = f.at("power").positive();
    if (f.has("distribution")) src.angular = AngularDistribution::fromJson(f.at("distribution"));
    else if (src.type == LightSource::Type::Led) src.angular.type = AngularDistribution::Type::Lambertian;
    if (f.has("spectrum")) src.spectrum = Spectrum::fromJson(f.at("spectrum"));
    try {
      src.prepare();
    } catch (const Error& e) {
      f.fail(e.what());
    }
    if (src.type != LightSource::Type::Area && !bounds.contains(src.position))
      f.at(type == "point" ? "position" : "center").fail("lies outside /bounds");
    total += src.power;  // in source order, as a sum over all of them would add
    sources.push_back(std::move(src));
    if (!std::isfinite(total)) f.at("power").fail("the sources' powers add up to more than a double holds");
  }
  return sources;
}
}  // namespace grin
