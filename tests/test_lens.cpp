// Lens shapes (two conic caps and a cylinder edge) against the closed forms of geometrical optics:
// the thick-lens formula for the paraxial focus, the aberration-free conics (a paraboloid mirror,
// an ellipsoid refracting into glass), a sphere mirror's exact spherical aberration; a lens mesh
// of flat or smoothly interpolated triangles against the analytic lens; how lenses nest with
// other shapes; the parameters a lens rejects.
#include <catch2/catch.hpp>

#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "grin/error.h"
#include "grin/geometry/geometry.h"
#include "grin/geometry/mesh.h"
#include "grin/scene.h"
#include "grin/tracer.h"

using namespace grin;

namespace {
constexpr double kGlass = 1.5168;  // N-BK7 at 587.6 nm

std::string num(double v) {
  if (std::isinf(v)) return "null";
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

/// A lens of glass kGlass in air, its front vertex at the origin, axis +z; the object JSON
/// (shape or mesh) is given. Rays go along +z from z = -5.
std::string lensScene(const std::string& object, double zmax, const std::string& surface = "dielectric",
                      double zmin = -5) {
  return R"({"bounds": {"min": [-40, -40, )" + num(zmin) + R"(], "max": [40, 40, )" + num(zmax) + R"(]},
    "media": {"air": {"type": "homogeneous", "n": 1}, "glass": {"type": "homogeneous", "n": )" + num(kGlass) + R"(}},
    "medium": "air",
    "objects": [{"name": "lens", )" + object + R"(, "inside": "glass", "outside": "air", "surface": ")" + surface + R"("}],
    "seeds": [{"type": "rays", "rays": [{"origin": [0, 0, -5], "direction": [0, 0, 1]}]}]})";
}

std::string lensFields(double r1, double r2, double t, double d, double k1 = 0, double k2 = 0) {
  return R"("vertex": [0, 0, 0], "axis": [0, 0, 1], "r1": )" + num(r1) + R"(, "r2": )" + num(r2) +
         R"(, "thickness": )" + num(t) + R"(, "diameter": )" + num(d) + R"(, "k1": )" + num(k1) + R"(, "k2": )" + num(k2);
}

/// Where a ray parallel to the axis at height h (in x) crosses the axis after the lens.
double axisCrossing(const Scene& sc, double h, int* events = nullptr) {
  const Tracer tracer(sc.world(), sc.bounds, sc.settings);
  const RayPath p = tracer.trace(Seed{{h, 0, -5}, {0, 0, 1}});
  if (events) *events = static_cast<int>(p.surfaceEvents);
  return p.end.r.z - p.end.r.x * p.end.T.z / p.end.T.x;
}

/// Back focal distance of a thick lens in air (index n, radii R1, R2, centre thickness t):
/// lensmaker's power P = (n - 1) (1/R1 - 1/R2 + (n - 1) t / (n R1 R2)), BFD = (1 - (n - 1) t / (n R1)) / P.
double backFocalDistance(double n, double R1, double R2, double t) {
  const double c1 = std::isinf(R1) ? 0 : 1 / R1, c2 = std::isinf(R2) ? 0 : 1 / R2;
  const double P = (n - 1) * (c1 - c2 + (n - 1) * t * c1 * c2 / n);
  return (1 - (n - 1) * t * c1 / n) / P;
}
}  // namespace

TEST_CASE("a lens's near-axis rays cross the axis at the thick-lens back focus", "[lens][geometry][refraction]") {
  const double inf = INFINITY;
  struct Case {
    double R1, R2, t, D;
  };
  // Plano-convex either way round, biconvex, a meniscus, a biconcave (virtual focus: the rays
  // diverge from a point before the lens).
  for (const Case& c : {Case{20, inf, 5, 25}, Case{inf, -20, 5, 25}, Case{30, -50, 6, 25}, Case{15, 40, 4, 20},
                        Case{-25, 30, 2, 20}}) {
    const Scene sc = parseScene(lensScene(R"("shape": {"type": "lens", )" + lensFields(c.R1, c.R2, c.t, c.D) + "}", 200));
    const double bfd = backFocalDistance(kGlass, c.R1, c.R2, c.t);
    const double expected = c.t + bfd;  // from the front vertex
    INFO("R1 " << c.R1 << " R2 " << c.R2 << " t " << c.t << ": focus at z = " << expected);
    int events = 0;
    // Longitudinal spherical aberration goes as h^2: at h = 1e-4 it is ~1e-11 of the focus.
    const double z = axisCrossing(sc, 1e-4, &events);
    CHECK(events == 2);
    CHECK(std::fabs(z - expected) <= 1e-6 * std::fabs(bfd));
    // Away from the axis a spherical lens has aberration: rays of a positive lens cross the axis
    // short of the paraxial focus.
    if (bfd > 0) CHECK(axisCrossing(sc, 0.3 * c.D) < expected - 1e-3 * bfd);
  }
}

TEST_CASE("a paraboloid mirror focuses every parallel ray at f = R/2; a sphere misses by its spherical aberration",
          "[lens][geometry][conic]") {
  // A concave mirror facing -z: the front cap, R1 = -100 (centre of curvature towards the
  // incoming light), vertex at z = 0. Paraboloid (k = -1): z = -rho^2 / 200, focus at z = -50
  // for every height. Sphere (k = 0): a ray at height h meets the sphere at angle a (sin a = h/R)
  // and crosses the axis R / (2 cos a) from the centre, z = -100 + 50 / cos a.
  for (double k : {-1.0, 0.0}) {
    const Scene sc = parseScene(
        lensScene(R"("shape": {"type": "lens", )" + lensFields(-100, INFINITY, 10, 80, k) + "}", 20, "mirror", -12));
    for (double h : {1e-3, 5.0, 20.0, 39.0}) {
      const Tracer tracer(sc.world(), sc.bounds, sc.settings);
      const RayPath p = tracer.trace(Seed{{h, 0, -11}, {0, 0, 1}});
      REQUIRE(p.surfaceEvents == 1);
      const double z = p.end.r.z - p.end.r.x * p.end.T.z / p.end.T.x;
      const double expected = k == -1 ? -50 : -100 + 50 / std::sqrt(1 - h * h / 1e4);
      INFO("k " << k << " height " << h);
      CHECK(z == Approx(expected).epsilon(1e-11));
    }
  }
}

TEST_CASE("an ellipsoid of conic -1/n^2 refracts parallel rays to one point in the glass", "[lens][geometry][conic]") {
  // Descartes: the surface free of spherical aberration for an object at infinity, from air
  // into glass n, is the ellipsoid of eccentricity 1/n (k = -1/n^2); its far focus lies
  // n R / (n - 1) behind the vertex. The back face lies beyond it: the crossing is inside.
  const double R = 10, n = kGlass, f = n * R / (n - 1);
  const Scene sc = parseScene(lensScene(
      R"("shape": {"type": "lens", )" + lensFields(R, INFINITY, f + 5, 16, -1 / (n * n)) + "}", f + 20));
  for (double h : {1e-3, 2.0, 5.0, 7.9}) {
    const Tracer tracer(sc.world(), sc.bounds, sc.settings);
    const RayPath p = tracer.trace(Seed{{h, 0, -5}, {0, 0, 1}});
    // The point and direction just after the first refraction.
    std::size_t k = 1;
    while (k < p.event.size() && p.event[k] != static_cast<int>(SurfaceEvent::Refracted)) ++k;
    // (The point is recorded twice: with the direction before the refraction, then after.)
    REQUIRE(k + 1 < p.r.size());
    const Vec3 a = p.r[k + 1], d = p.dir[k + 1];
    INFO("height " << h);
    CHECK(a.z - a.x * d.z / d.x == Approx(f).epsilon(1e-11));
  }
}

TEST_CASE("a flat-faceted lens mesh focuses near the analytic lens within its facets' error; smooth normals close the gap",
          "[lens][geometry][mesh]") {
  // The plano-convex lens R1 = 20, t = 5, D = 25 as a shape and as generated meshes of its
  // surface. A flat facet tilts the normal by up to about half its angular size delta (the
  // largest angle between a triangle's normal and the lens's normal at its corners, measured on
  // the mesh): the ray leaves tilted by about (n - 1) delta, which moves its axis crossing by
  // about bfd^2 (n - 1) delta / h. Interpolated normals are off by O(delta^2) instead.
  const double R1 = 20, t = 5, D = 25;
  const double bfd = backFocalDistance(kGlass, R1, INFINITY, t);
  const std::string fields = lensFields(R1, INFINITY, t, D);
  const Scene exact = parseScene(lensScene(R"("shape": {"type": "lens", )" + fields + "}", 200));
  const Shape& lens = exact.geometry->objects()[0].shape;
  double prevSmooth = INFINITY;
  for (int rings : {16, 64}) {
    const int segments = 4 * rings;
    const TriangleMesh mesh = makeLensMesh(lens, rings, segments);
    double delta = 0;
    for (std::size_t i = 0; i < mesh.triangles.size(); ++i)
      for (int c = 0; c < 3; ++c) {
        const Vec3& v = mesh.vertices[mesh.triangles[i][c]];
        // (At the rim the corner lies on two faces: the nearer normal.)
        double best = INFINITY;
        for (int f = 0; f < 3; ++f)
          if (std::fabs(lens.faceLevel(f, v)) < 1e-9) best = std::fmin(best, std::acos(std::fmin(1.0, dot(mesh.normal(i), lens.lensNormal(f, v)))));
        delta = std::fmax(delta, best);
      }
    const std::string gen = R"("mesh": {"generate": "lens", )" + fields + R"(, "rings": )" + std::to_string(rings) +
                            R"(, "segments": )" + std::to_string(segments);
    const Scene flat = parseScene(lensScene(gen + "}", 200));
    const Scene smooth = parseScene(lensScene(gen + R"(, "smooth": true})", 200));
    double worstSmooth = 0;
    for (double h : {1.0, 3.0, 6.0, 10.0}) {
      const double z0 = axisCrossing(exact, h), zf = axisCrossing(flat, h), zs = axisCrossing(smooth, h);
      INFO(rings << " rings, height " << h << ": analytic " << z0 << ", flat " << zf << ", smooth " << zs
                 << ", facet angle " << delta);
      CHECK(std::fabs(zf - z0) <= bfd * bfd * (kGlass - 1) * delta / h);
      worstSmooth = std::fmax(worstSmooth, std::fabs(zs - z0));
    }
    INFO(rings << " rings: smooth error " << worstSmooth << " (previous " << prevSmooth << ")");
    // Second order: facets a quarter the size divide the error by about 16 (where on a facet a
    // ray lands varies with the mesh, so by at least 9 here).
    if (std::isfinite(prevSmooth)) CHECK(worstSmooth <= prevSmooth / 9);
    CHECK(worstSmooth <= bfd * bfd * (kGlass - 1) * delta * delta);
    prevSmooth = worstSmooth;
  }
}

TEST_CASE("near-axis rays through a smooth 10k-triangle lens mesh focus where the analytic lens does; flat facets scatter them",
          "[lens][geometry][mesh]") {
  // 28 rings x 90 segments a cap: 10080 triangles. Near the axis a flat facet's tilt is as large
  // as the surface's own (the central fan's normals are those of chords), so near-axis rays of
  // a flat mesh cross the axis anywhere over tens of mm; with Max-weighted vertex normals
  // (exact on a sphere) interpolated, within a few microns of the analytic lens.
  const std::string fields = lensFields(20, INFINITY, 5, 25);
  const Scene exact = parseScene(lensScene(R"("shape": {"type": "lens", )" + fields + "}", 200));
  const std::string gen = R"("mesh": {"generate": "lens", )" + fields + R"(, "rings": 28, "segments": 90)";
  const Scene flat = parseScene(lensScene(gen + "}", 200));
  const Scene smooth = parseScene(lensScene(gen + R"(, "smooth": true})", 200));
  REQUIRE(flat.geometry->triangleCount() == 10080);
  const double focus = 5 + backFocalDistance(kGlass, 20, INFINITY, 5);
  double flatLo = INFINITY, flatHi = -INFINITY;
  for (double h : {0.05, 0.1, 0.2, 0.3})
    for (double phi : {0.1, 1.3, 2.9, 4.4}) {
      auto crossing = [&](const Scene& sc) {
        const Tracer tracer(sc.world(), sc.bounds, sc.settings);
        const RayPath p = tracer.trace(Seed{{h * std::cos(phi), h * std::sin(phi), -4}, {0, 0, 1}});
        // The closest approach of the final line to the axis.
        const Vec3 e = p.end.r, d = p.end.T;
        const double dl2 = d.x * d.x + d.y * d.y;
        return e.z - (e.x * d.x + e.y * d.y) / dl2 * d.z;
      };
      const double z0 = crossing(exact), zf = crossing(flat), zs = crossing(smooth);
      INFO("h " << h << " phi " << phi << ": analytic " << z0 << " flat " << zf << " smooth " << zs);
      CHECK(std::fabs(z0 - focus) <= 3e-3);  // the spherical aberration of h <= 0.3
      CHECK(std::fabs(zs - z0) <= 2e-3);
      flatLo = std::fmin(flatLo, zf);
      flatHi = std::fmax(flatHi, zf);
    }
  CHECK(flatHi - flatLo > 0.1 * focus);
}

TEST_CASE("lenses nest with other shapes and hold their own medium", "[lens][geometry][nesting]") {
  // A biconvex lens inside a glass-filled box of another index, a sphere beside it: a point's
  // medium is the innermost object's, on both sides of each lens face.
  const std::string text = R"({"bounds": {"min": [-30, -30, -30], "max": [30, 30, 30]},
    "media": {"air": {"type": "homogeneous", "n": 1}, "oil": {"type": "homogeneous", "n": 1.33},
              "glass": {"type": "homogeneous", "n": 1.6}, "ball": {"type": "homogeneous", "n": 1.9}},
    "medium": "air",
    "objects": [
      {"name": "tank", "shape": {"type": "box", "center": [0, 0, 0], "size": [50, 50, 50]}, "inside": "oil"},
      {"name": "lens", "shape": {"type": "lens", "center": [0, 0, 0], "axis": [0, 0, 1], "r1": 30, "r2": -30,
                                 "thickness": 6, "diameter": 20}, "inside": "glass", "outside": "oil"},
      {"name": "ball", "shape": {"type": "sphere", "center": [15, 0, 0], "radius": 3}, "inside": "ball", "outside": "oil"}],
    "seeds": [{"type": "rays", "rays": [{"origin": [0, 0, -20], "direction": [0, 0, 1]}]}]})";
  const Scene sc = parseScene(text);
  const Geometry& g = *sc.geometry;
  auto medium = [&](const Vec3& p) { return sc.mediumNames[g.mediumAt(p, sc.ambient)]; };
  CHECK(medium({0, 0, 0}) == "glass");
  CHECK(medium({0, 0, -2.99}) == "glass");
  CHECK(medium({0, 0, -3.01}) == "oil");
  // At rho = 9 the front cap lies at z = -3 + 30 - sqrt(900 - 81) = -1.6183...
  const double zc = -3 + 30 - std::sqrt(900.0 - 81);
  CHECK(medium({9, 0, zc + 1e-6}) == "glass");
  CHECK(medium({9, 0, zc - 1e-6}) == "oil");
  CHECK(medium({10.001, 0, 0}) == "oil");
  CHECK(medium({15, 0, 0}) == "ball");
  CHECK(medium({0, 0, 28}) == "air");
  // A ray along the axis crosses the tank, the lens twice, the tank: four events, none from an
  // unexpected side; hierarchy and brute search agree bit for bit.
  const Tracer tracer(sc.world(), sc.bounds, sc.settings);
  const RayPath p = tracer.trace(Seed{{0.5, 0.2, -29}, {0, 0, 1}});
  CHECK(p.surfaceEvents == 4);
  CHECK(p.mediumMismatches == 0);
  auto brute = std::make_shared<Geometry>(g.objects(), sc.bounds, g.cellSize(), ShapeSearch::Brute);
  const RayPath q = Tracer(World{sc.media, sc.ambient, brute}, sc.bounds, sc.settings).trace(Seed{{0.5, 0.2, -29}, {0, 0, 1}});
  REQUIRE(q.r.size() == p.r.size());
  for (std::size_t i = 0; i < p.r.size(); ++i) CHECK(norm(q.r[i] - p.r[i]) == 0);
}

TEST_CASE("a lens's level is negative inside, zero on it and changes by at most the distance moved", "[lens][geometry]") {
  // The search passes over a shape by |level| / length and the mask marks cells by |level|: both
  // need |level| <= the distance to the surface, which follows from a level that is 0 on the
  // surface and changes by at most the distance between two points.
  Shape s;
  const double c[2] = {1 / 12.0, -1 / 30.0}, k[2] = {-0.6, 2.0};
  REQUIRE(s.setLens({1, 2, 3}, normalize(Vec3(0.2, -0.3, 1)), 3, 14, c, k) == "");
  const TriangleMesh m = makeLensMesh(s, 20, 40);
  for (const Vec3& v : m.vertices) CHECK(std::fabs(s.level(v)) <= 1e-12);
  for (int i = 0; i < 2000; ++i) {
    const Vec3 p = s.center + Vec3(std::sin(i * 1.1) * 10, std::cos(i * 0.7) * 10, std::sin(i * 0.37) * 6);
    const double scale = i % 2 ? 1e-3 : 2.0;
    const Vec3 q = p + Vec3(std::sin(i * 2.3), std::cos(i * 1.9), std::sin(i * 0.53)) * scale;
    INFO(i);
    CHECK(std::fabs(s.level(p) - s.level(q)) <= norm(p - q) * (1 + 1e-12));
  }
  // Between the caps and inside the edge: inside.
  for (double rho : {0.0, 3.0, 6.9})
    for (double f : {0.01, 0.5, 0.99}) {
      const double z = s.lensZ(0, rho) + f * (s.lensZ(1, rho) - s.lensZ(0, rho));
      const Vec3 u = normalize(cross(s.axis, Vec3(1, 0, 0)));
      CHECK(s.level(s.center + s.axis * z + u * rho) < 0);
    }
}

TEST_CASE("lens parameters that make no lens are rejected, naming the field", "[lens][scene][errors]") {
  auto fails = [](const std::string& shape, const std::string& needle) {
    const std::string text = lensScene(R"("shape": {"type": "lens", )" + shape + "}", 50);
    try {
      parseScene(text, "lens.json");
      FAIL("accepted: " << shape);
    } catch (const Error& e) {
      const std::string what = e.what();
      INFO(what);
      CHECK(what.find("lens.json") != std::string::npos);
      CHECK(what.find(needle) != std::string::npos);
    }
  };
  // Caps that cross inside the diameter (t = 1 for sags of 4 and 0).
  fails(lensFields(20, INFINITY, 1, 25), "too small for their sags");
  fails(lensFields(20, -20, 6, 25), "too small for their sags");
  // A sphere of radius 10 reaches a diameter of 20 only.
  fails(lensFields(10, INFINITY, 30, 25), "reaches only a diameter of 20");
  // An ellipsoid k = 3 of R = 20 reaches 2 R / sqrt(1 + k) = 20.
  fails(lensFields(20, INFINITY, 30, 25, 3), "reaches only a diameter of 20");
  fails(R"("r1": 0, "r2": null, "thickness": 3, "diameter": 10)", "/objects/0/shape/r1");
  fails(R"("r1": "flat", "r2": null, "thickness": 3, "diameter": 10)", "null or \"inf\"");
  fails(R"("r1": 20, "r2": null, "thickness": -3, "diameter": 10)", "/objects/0/shape/thickness");
  fails(R"("r1": 20, "r2": null, "thickness": 3, "diameter": 10, "vertex": [0, 0, 0], "center": [0, 0, 1])", "not both");
}

TEST_CASE("an even-asphere cap crosses rays where its closed form says", "[lens][geometry][asphere]") {
  // A flat cap with a_1 = -1/200 is the paraboloid z = -rho^2/200 (the conic R = -100, k = -1):
  // as a mirror it images a parallel beam at z = -50 for every height, its crossings found
  // numerically rather than as a quadratic.
  const Scene mirror = parseScene(lensScene(
      R"("shape": {"type": "lens", "vertex": [0, 0, 0], "r1": null, "a1": [-0.005], "r2": null, "thickness": 10, "diameter": 80})",
      20, "mirror", -12));
  for (double h : {1e-3, 5.0, 20.0, 39.0}) {
    const Tracer tracer(mirror.world(), mirror.bounds, mirror.settings);
    const RayPath p = tracer.trace(Seed{{h, 0, -11}, {0, 0, 1}});
    REQUIRE(p.surfaceEvents == 1);
    INFO("height " << h);
    CHECK(p.end.r.z - p.end.r.x * p.end.T.z / p.end.T.x == Approx(-50).epsilon(1e-10));
  }
  // A sphere of radius 50 written as the paraboloid of its curvature plus its sag's Taylor
  // terms (c^3/8 rho^4 + c^5/16 rho^6 + ...; the rest below 1e-17 mm within the diameter 10) is
  // that sphere: a lens with it focuses where the spherical lens does, ray by ray.
  const double c = 1 / 50.0;
  const double a[8] = {0, std::pow(c, 3) / 8, std::pow(c, 5) / 16, 5 * std::pow(c, 7) / 128, 7 * std::pow(c, 9) / 256,
                       21 * std::pow(c, 11) / 1024, 33 * std::pow(c, 13) / 2048, 429 * std::pow(c, 15) / 32768};
  std::ostringstream poly;
  poly.precision(17);
  for (int j = 0; j < 8; ++j) poly << (j ? ", " : "") << a[j];
  const Scene sphere = parseScene(lensScene(R"("shape": {"type": "lens", )" + lensFields(50, -80, 3, 10) + "}", 200));
  const Scene asphere = parseScene(lensScene(R"("shape": {"type": "lens", "vertex": [0, 0, 0], "r1": 50, "k1": -1, "a1": [)" +
                                             poly.str() + R"(], "r2": -80, "thickness": 3, "diameter": 10})", 200));
  for (double h : {1e-3, 1.0, 3.0, 4.9}) {
    INFO("height " << h);
    CHECK(axisCrossing(asphere, h) == Approx(axisCrossing(sphere, h)).epsilon(1e-10));
  }
}

TEST_CASE("an asphere's polynomial is checked with the caps", "[lens][scene][errors]") {
  auto fails = [](const std::string& shape, const std::string& needle) {
    try {
      parseScene(lensScene(R"("shape": {"type": "lens", )" + shape + "}", 50), "lens.json");
      FAIL("accepted: " << shape);
    } catch (const Error& e) {
      const std::string what = e.what();
      INFO(what);
      CHECK(what.find(needle) != std::string::npos);
    }
  };
  fails(R"("r1": null, "a1": [0, 0, 0, 0, 0, 0, 0, 0, 1], "r2": null, "thickness": 3, "diameter": 10)", "/objects/0/shape/a1");
  // a_1 = 0.5: a sag of 12.5 at the rim of a lens 3 thick with a flat back.
  fails(R"("r1": null, "a1": [0.5], "r2": null, "thickness": 3, "diameter": 10)", "too small for their sags");
}

TEST_CASE("many lenses in a graded medium: the shape hierarchy finds what trying every shape finds, bit for bit",
          "[lens][geometry][nesting]") {
  // 40 lenses (more than the few whose nesting the search uses: the hierarchy of boxes and the
  // lower bound |level| / length decide), meniscus and biconvex, aspheric and not, in a medium
  // whose index falls across the rays (curved steps: the chords are searched near surfaces).
  std::ostringstream objs;
  for (int i = 0; i < 40; ++i) {
    const double x = -9 + (i % 10) * 2.0, y = -3 + (i / 10) * 2.0;
    objs << (i ? "," : "") << R"({"name": "l)" << i << R"(", "inside": "glass", "shape": {"type": "lens", "center": [)" << x
         << ", " << y << ", 0], \"axis\": [0.1, 0.05, 1], "
         << (i % 3 == 0 ? R"("r1": 3, "r2": -4, "k1": -0.5)" : i % 3 == 1 ? R"("r1": 2, "r2": 3)" : R"("r1": null, "a1": [0.05, 0.01], "r2": -5)")
         << R"(, "thickness": 0.8, "diameter": 1.8}})";
  }
  const std::string text = R"({"bounds": {"min": [-11, -5, -6], "max": [11, 5, 6]},
    "media": {"glass": {"type": "homogeneous", "n": 1.6}},
    "medium": {"type": "linear_n2", "n0": 1.2, "a": [0.01, 0.02, 0]},
    "integrator": {"type": "sharma", "step": 0.05, "max_steps": 100000},
    "objects": [)" + objs.str() + R"(],
    "seeds": [{"type": "rays", "rays": [{"origin": [0, 0, -5.5], "direction": [0, 0, 1]}]}]})";
  const Scene sc = parseScene(text);
  const Geometry& g = *sc.geometry;
  REQUIRE(g.nestedShapes() == 0);
  auto brute = std::make_shared<Geometry>(g.objects(), sc.bounds, g.cellSize(), ShapeSearch::Brute);
  const Tracer fast(sc.world(), sc.bounds, sc.settings), slow(World{sc.media, sc.ambient, brute}, sc.bounds, sc.settings);
  std::int64_t events = 0;
  for (int i = 0; i < 200; ++i) {
    const Seed seed{{-10 + 0.1 * i, -4 + 0.04 * i, -5.5}, normalize(Vec3(0.02 * std::sin(i), 0.03 * std::cos(i), 1))};
    const RayPath p = fast.trace(seed), q = slow.trace(seed);
    INFO("ray " << i);
    REQUIRE(p.r.size() == q.r.size());
    for (std::size_t k = 0; k < p.r.size(); ++k) CHECK(norm(q.r[k] - p.r[k]) == 0);
    CHECK(p.mediumMismatches == 0);
    events += p.surfaceEvents;
  }
  CHECK(events > 100);
}
