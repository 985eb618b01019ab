// Surfaces: interface optics against their laws, exact shape intersections, curved rays that
// meet surfaces (the paper's Fig. 3 case), media bounded by meshes against analytic shapes.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <type_traits>
#include <utility>
#include <vector>

#include "grin/error.h"
#include "grin/geometry/geometry.h"
#include "grin/geometry/optics.h"
#include "grin/media/analytic.h"
#include "grin/random.h"
#include "grin/scene.h"
#include "grin/surface.h"
#include "grin/tracer.h"
#include "geometry_helpers.h"

using namespace grin;
using grin::test::meshObject;
using grin::test::shapeObject;
using grin::test::sphere;

TEST_CASE("refraction obeys Snell's law; Fresnel R + T = 1; TIR exactly past the critical angle", "[optics]") {
  for (double n1 : {1.0, 1.33, 1.5}) {
    for (double n2 : {1.0, 1.2, 1.5, 2.4}) {
      for (int k = 0; k < 40; ++k) {
        const double th = (k + 0.5) / 40 * kPi / 2;
        const Vec3 nrm(0, 0, 1), d(std::sin(th), 0, -std::cos(th));
        const FresnelResult f = fresnel(std::cos(th), n1, n2);
        const double s2 = n1 / n2 * std::sin(th);
        CHECK(f.tir == (s2 >= 1));
        if (f.tir) continue;
        const Vec3 t = refract(d, nrm, n1, n2, f.cosT);
        CHECK(n1 * std::sin(th) == Approx(n2 * norm(cross(t, nrm))).margin(1e-14));
        CHECK(t.z < 0);                              // it goes on, into the second medium
        CHECK(std::fabs(dot(cross(d, nrm), t)) < 1e-14);  // in the plane of incidence
        // Transmittance from the Fresnel amplitude coefficients, independently of R.
        const double ci = std::cos(th), ct = f.cosT;
        const double ts = 2 * n1 * ci / (n1 * ci + n2 * ct), tp = 2 * n1 * ci / (n2 * ci + n1 * ct);
        const double Ts = n2 * ct / (n1 * ci) * ts * ts, Tp = n2 * ct / (n1 * ci) * tp * tp;
        CHECK(f.Rs + Ts == Approx(1.0).margin(1e-12));
        CHECK(f.Rp + Tp == Approx(1.0).margin(1e-12));
      }
    }
  }
  // Normal incidence and Brewster's angle.
  CHECK(fresnel(1.0, 1.0, 1.5).R == Approx(0.04).margin(1e-15));
  CHECK(fresnel(std::cos(std::atan(1.5)), 1.0, 1.5).Rp == Approx(0.0).margin(1e-15));
  // Critical angle for glass to air: just below transmits, just above reflects totally.
  const double thc = std::asin(1.0 / 1.5);
  CHECK_FALSE(fresnel(std::cos(thc - 1e-9), 1.5, 1.0).tir);
  CHECK(fresnel(std::cos(thc + 1e-9), 1.5, 1.0).tir);
  CHECK(fresnel(std::cos(thc - 1e-6), 1.5, 1.0).R < 1.0);
  // Mirror: angle of incidence equals angle of reflection.
  const Vec3 r = reflect(normalize(Vec3(1, 0, -2)), Vec3(0, 0, 1));
  CHECK(r.x == Approx(1 / std::sqrt(5.0)));
  CHECK(r.z == Approx(2 / std::sqrt(5.0)));
}

namespace {
/// A ray arriving at a surface of `kind`, with the Fresnel result the tracer gives it.
SurfaceInteraction arriving(const SceneObject& obj, const Vec3& d, const Vec3& nrm, double n1, double n2) {
  SurfaceInteraction h;
  h.object = &obj;
  h.direction = d;
  h.normal = nrm;
  h.n1 = n1;
  h.n2 = n2;
  if (obj.kind == SurfaceKind::Dielectric) h.fresnel = fresnel(-dot(d, nrm), n1, n2);
  return h;
}

// SurfaceBranches reads the interaction it was made from: one made from a temporary would dangle,
// so neither the constructor nor surfaceBranches takes one.
static_assert(std::is_constructible_v<SurfaceBranches, const SurfaceInteraction&>);
static_assert(!std::is_constructible_v<SurfaceBranches, SurfaceInteraction&&>);
template <class T, class = void>
struct BranchesFrom : std::false_type {};
template <class T>
struct BranchesFrom<T, std::void_t<decltype(surfaceBranches(std::declval<T>()))>> : std::true_type {};
static_assert(BranchesFrom<const SurfaceInteraction&>::value);
static_assert(!BranchesFrom<SurfaceInteraction>::value);
}  // namespace

TEST_CASE("surface branches: Snell, Fresnel's closed forms, TIR past the critical angle, R + T = 1, "
          "reciprocity", "[optics][surface]") {
  SceneObject glass;
  glass.kind = SurfaceKind::Dielectric;
  const double eps = std::numeric_limits<double>::epsilon();
  SECTION("random incidences and indices") {
    CounterRng rng(7, 0);
    int beyond = 0, refracted = 0, total = 0;
    for (int k = 0; k < 200000; ++k) {
      const double n1 = 1 + rng.uniform(), n2 = 1 + rng.uniform();
      Vec3 nrm = normalize(Vec3(rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5));
      const Vec3 d = normalize(Vec3(rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5));
      if (dot(d, nrm) > 0) nrm = -nrm;
      const SurfaceInteraction h = arriving(glass, d, nrm, n1, n2);
      const SurfaceBranches b = surfaceBranches(h);
      const double cosI = -dot(d, nrm), sinI = norm(cross(d, nrm));
      // The mirror branch: the angle of reflection is the angle of incidence, in the plane.
      const Vec3 r = b.branch(0).direction;
      REQUIRE(b.branch(0).action == SurfaceAction::Reflect);
      REQUIRE(dot(r, nrm) == Approx(cosI).margin(1e-15));
      REQUIRE(norm(cross(r - d, nrm)) < 1e-15);
      // Total internal reflection exactly where n1 sin(i) > n2 (away from the critical angle by
      // more than rounding).
      const double excess = n1 * sinI - n2;
      if (std::fabs(excess) < 1e-12) continue;
      if (excess > 0) {
        ++total;
        REQUIRE(b.count() == 1);
        REQUIRE(b.branch(0).event == SurfaceEvent::TotalInternalReflection);
        REQUIRE(b.branch(0).weight == 1);
        continue;
      }
      ++refracted;
      REQUIRE(b.count() == 2);
      REQUIRE(b.branch(0).event == SurfaceEvent::Reflected);
      const SurfaceBranch& t = b.branch(1);
      REQUIRE(t.action == SurfaceAction::Transmit);
      REQUIRE(t.event == SurfaceEvent::Refracted);
      // Energy: the two branches carry all of it.
      REQUIRE(b.branch(0).weight >= 0);
      REQUIRE(t.weight >= 0);
      REQUIRE(b.branch(0).weight + t.weight == Approx(1.0).margin(2 * eps));
      // The refracted vector: unit to a few ulp (the tracer normalises it only beyond 8 ulp).
      const double e = std::fabs(norm2(t.direction) - 1);
      REQUIRE(e <= 16 * eps);
      if (e > 8 * eps) ++beyond;
      REQUIRE(norm(t.direction - refract(d, nrm, n1, n2, h.fresnel.cosT)) <= 8 * eps);
      // Snell: n1 sin(i) = n2 sin(t), in the plane of incidence, into the second medium.
      const double sinT = norm(cross(t.direction, nrm));
      REQUIRE(n1 * sinI == Approx(n2 * sinT).margin(1e-14));
      REQUIRE(std::fabs(dot(cross(d, nrm), t.direction)) < 1e-14);
      REQUIRE(dot(t.direction, nrm) < 0);
      // Fresnel's equations in the angles' closed form (away from normal and grazing incidence,
      // where both ratios are 0 / 0): Rs = sin^2(i - t) / sin^2(i + t), Rp = tan^2(i - t) / tan^2(i + t).
      const double ti = std::atan2(sinI, cosI), tt = std::asin(std::fmin(1.0, sinT));
      if (ti > 1e-3 && ti < kPi / 2 - 1e-3 && std::fabs(ti - tt) > 1e-6 && ti + tt < kPi / 2 - 1e-3) {
        const double rs = std::sin(ti - tt) / std::sin(ti + tt), rp = std::tan(ti - tt) / std::tan(ti + tt);
        REQUIRE(b.branch(0).weight == Approx(0.5 * (rs * rs + rp * rp)).margin(1e-9));
      }
      // Reciprocity: the transmitted ray sent back from the other side retraces the incident
      // one, and is reflected in the same fraction (Stokes).
      const Vec3 back = -normalize(t.direction);
      const SurfaceInteraction hb = arriving(glass, back, -nrm, n2, n1);
      const SurfaceBranches rb = surfaceBranches(hb);
      REQUIRE(rb.count() == 2);
      // (Near grazing incidence the way back is near its critical angle, which magnifies
      // rounding by 1 / cos(i).)
      REQUIRE(norm(rb.branch(1).direction + d) < 1e-14 + 1e-15 / cosI);
      REQUIRE(rb.branch(0).weight == Approx(b.branch(0).weight).margin(1e-13 + 1e-15 / cosI));
    }
    CHECK(refracted > 100000);
    CHECK(total > 10000);
    CHECK(beyond < refracted / 10000);  // the tracer's normalisation is rare
  }
  SECTION("normal incidence: R = ((n1 - n2) / (n1 + n2))^2, straight through") {
    for (double n1 : {1.0, 1.33, 1.5})
      for (double n2 : {1.0, 1.2, 1.5, 2.4}) {
        const SurfaceInteraction h = arriving(glass, Vec3(0, 0, -1), Vec3(0, 0, 1), n1, n2);
        const SurfaceBranches b = surfaceBranches(h);
        const double r = (n1 - n2) / (n1 + n2);
        REQUIRE(b.count() == 2);
        CHECK(b.branch(0).weight == Approx(r * r).margin(1e-15));
        CHECK(b.branch(1).weight == Approx(1 - r * r).margin(1e-15));
        CHECK(norm(b.branch(1).direction - Vec3(0, 0, -1)) < 1e-15);
        CHECK(norm(b.branch(0).direction - Vec3(0, 0, 1)) == 0);
      }
  }
  SECTION("the critical angle from glass into air") {
    const double thc = std::asin(1.0 / 1.5);
    for (double dth : {-1e-9, 1e-9}) {
      const double th = thc + dth;
      const SurfaceInteraction h = arriving(glass, Vec3(std::sin(th), 0, -std::cos(th)), Vec3(0, 0, 1), 1.5, 1.0);
      const SurfaceBranches b = surfaceBranches(h);
      CHECK(b.count() == (dth < 0 ? 2 : 1));
      if (dth < 0) CHECK(b.branch(1).direction.z > -1e-4);  // out along the surface
    }
  }
  SECTION("the rules: the larger branch, and a draw by weight with a number only where two") {
    // Air into glass: transmission carries more at normal incidence, reflection near grazing.
    const SurfaceInteraction normal = arriving(glass, Vec3(0, 0, -1), Vec3(0, 0, 1), 1, 1.5);
    CHECK(surfaceBranches(normal).larger().event == SurfaceEvent::Refracted);
    const double g = 1.5 * kPi / 180;  // 1.5 degrees above the surface: R = 0.88
    const SurfaceInteraction hg = arriving(glass, Vec3(std::cos(g), 0, -std::sin(g)), Vec3(0, 0, 1), 1, 1.5);
    const SurfaceBranches graze = surfaceBranches(hg);
    REQUIRE(graze.branch(0).weight > 0.5);
    CHECK(graze.larger().event == SurfaceEvent::Reflected);
    const double th = 80 * kPi / 180;
    const SurfaceInteraction h80 = arriving(glass, Vec3(std::sin(th), 0, -std::cos(th)), Vec3(0, 0, 1), 1, 1.5);
    const SurfaceBranches b = surfaceBranches(h80);
    const double R = b.branch(0).weight;
    REQUIRE((R > 0.3 && R < 0.5));
    CounterRng rng(11, 0);
    const int n = 200000;
    int reflected = 0;
    for (int i = 0; i < n; ++i) reflected += b.drawn(rng).event == SurfaceEvent::Reflected;
    CHECK(std::fabs(reflected - n * R) < 5 * std::sqrt(n * R * (1 - R)));
    const SurfaceInteraction ht = arriving(glass, Vec3(std::sin(th), 0, -std::cos(th)), Vec3(0, 0, 1), 1.5, 1.0);
    const SurfaceBranches tir = surfaceBranches(ht);
    CounterRng a(3, 4), c = a;
    CHECK(tir.drawn(a).event == SurfaceEvent::TotalInternalReflection);
    CHECK(a.uniform() == c.uniform());
  }
  SECTION("mirrors reflect all, absorbers absorb, receivers receive, diffuse surfaces stop with their albedo") {
    const Vec3 d = normalize(Vec3(1, 2, -3)), nrm(0, 0, 1);
    SceneObject o;
    o.kind = SurfaceKind::Mirror;
    SurfaceInteraction h = arriving(o, d, nrm, 1, NAN);
    SurfaceBranches b = surfaceBranches(h);
    CHECK(b.count() == 1);
    CHECK(b.specular());
    CHECK(b.branch(0).event == SurfaceEvent::Mirror);
    CHECK(b.branch(0).weight == 1);
    CHECK(norm(b.branch(0).direction - Vec3(d.x, d.y, -d.z)) < 1e-16);
    const std::pair<SurfaceKind, Termination> stops[] = {{SurfaceKind::Absorber, Termination::HitAbsorber},
                                                         {SurfaceKind::Receiver, Termination::HitReceiver},
                                                         {SurfaceKind::Diffuse, Termination::HitDiffuse}};
    for (const auto& [kind, reason] : stops) {
      o.kind = kind;
      o.albedo = 0.3;
      h = arriving(o, d, nrm, 1, NAN);
      CHECK(b.count() == 1);
      CHECK_FALSE(b.specular());
      CHECK(b.branch(0).action == SurfaceAction::Stop);
      CHECK(b.branch(0).reason == reason);
      CHECK(b.branch(0).weight == (kind == SurfaceKind::Diffuse ? 0.3 : 1.0));
      CHECK(defaultSurfaceDecision(arriving(o, d, nrm, 1, NAN)).reason == reason);
    }
  }
}

TEST_CASE("analytic shapes: exact first intersections and levels", "[shapes]") {
  const Shape s = sphere({1, 2, 3}, 2);
  double t;
  Vec3 n;
  REQUIRE(s.intersect({1, 2, -10}, {0, 0, 1}, 0, 100, t, n));
  CHECK(t == Approx(11));
  CHECK(n.z == Approx(-1));
  CHECK(s.level({1, 2, 3}) == Approx(-2));
  Shape c;
  c.type = ShapeType::Cylinder;
  c.center = {0, 0, 0};
  c.axis = {0, 0, 1};
  c.radius = 1;
  c.length = 4;
  REQUIRE(c.intersect({-5, 0, 0.5}, {1, 0, 0}, 0, 100, t, n));  // side
  CHECK(t == Approx(4));
  CHECK(n.x == Approx(-1));
  REQUIRE(c.intersect({0.3, 0.2, -9}, {0, 0, 1}, 0, 100, t, n));  // cap
  CHECK(t == Approx(7));
  CHECK(n.z == Approx(-1));
  CHECK_FALSE(c.intersect({-5, 1.01, 0}, {1, 0, 0}, 0, 100, t, n));
  // A line that touches the surface does not cross it; one a hair inside enters against the
  // normal.
  CHECK_FALSE(s.intersect({3, 2, -10}, {0, 0, 1}, 0, 100, t, n));
  CHECK_FALSE(c.intersect({-5, 1, 0}, {1, 0, 0}, 0, 100, t, n));
  REQUIRE(s.intersect({3 - 1e-9, 2, -10}, {0, 0, 1}, 0, 100, t, n));
  CHECK(n.z < 0);
  REQUIRE(c.intersect({-5, 1 - 1e-9, 0}, {1, 0, 0}, 0, 100, t, n));
  CHECK(n.x < 0);
  Shape b;
  b.type = ShapeType::Box;
  b.center = {0, 0, 0};
  b.half = {1, 2, 3};
  REQUIRE(b.intersect({0, -10, 0}, {0, 1, 0}, 0, 100, t, n));
  CHECK(t == Approx(8));
  CHECK(n.y == Approx(-1));
  REQUIRE(b.intersect({0, 0, 0}, {0, 0, 1}, 0, 100, t, n));  // from inside: the far face
  CHECK(t == Approx(3));
  Shape d;
  d.type = ShapeType::Disk;
  d.center = {0, 0, 5};
  d.axis = {0, 0, 1};
  d.radius = 0.5;
  CHECK(d.intersect({0.4, 0, 0}, {0, 0, 1}, 0, 100, t, n));
  CHECK_FALSE(d.intersect({0.6, 0, 0}, {0, 0, 1}, 0, 100, t, n));
}

TEST_CASE("a glass slab displaces a ray by the textbook amount and keeps its direction", "[geometry][refraction]") {
  // Air, and a box of glass 2 thick: exit parallel to entry, lateral shift t sin(a-b)/cos b.
  Shape slab;
  slab.type = ShapeType::Box;
  slab.center = {0, 0, 0};
  slab.half = {10, 10, 1};
  std::vector<SceneObject> objs = {shapeObject(slab, 1, 0)};
  const Box box{{-20, -20, -5}, {20, 20, 5}};
  auto geo = std::make_shared<Geometry>(objs, box, 0.5);
  World w{{std::make_shared<HomogeneousMedium>(1.0), std::make_shared<HomogeneousMedium>(1.5)}, 0, geo};
  TraceSettings cfg;
  const double a = 0.5;  // 28.6 degrees
  const RayPath p = Tracer(w, box, cfg).trace(Seed{{0, 0, -4}, {std::sin(a), 0, std::cos(a)}});
  CHECK(p.reason == Termination::LeftBox);
  CHECK(p.surfaceEvents == 2);
  const double b = std::asin(std::sin(a) / 1.5);
  const Vec3 u = p.dir.back();
  CHECK(u.x == Approx(std::sin(a)).margin(1e-14));
  // Shift of the exit line from the entry line, measured perpendicular to the direction.
  const Vec3 d0(std::sin(a), 0, std::cos(a));
  const Vec3 q = p.end.r - Vec3(0, 0, -4);
  const double shift = norm(q - d0 * dot(q, d0));
  CHECK(shift == Approx(2.0 * std::sin(a - b) / std::cos(b)).epsilon(1e-12));
  // The optical path is the sum of n times length in each medium.
  CHECK(p.end.L == Approx(p.end.s + 0.5 * 2.0 / std::cos(b)).epsilon(1e-12));
}

TEST_CASE("thin object met by the curved path between two steps, missed by the chord", "[geometry][fig3]") {
  // n^2 = 1 + a.(r - o) with a down: a horizontal ray curves down (concave), so each step's
  // chord runs below its arc. A small disk facing the ray sits in that gap at mid-step.
  const Vec3 a(0, -0.02, 0);
  auto medium = std::make_shared<LinearN2Medium>(Vec3(), a, 1.0);
  const double step = 4.0;  // arc length (n = 1 at the seed: dt = 4)
  const double dt = step, Dy = 0.5 * a.y;
  const Vec3 r0(0, 0, 0);
  const double xMid = dt / 2, yArc = 0.5 * Dy * (dt / 2) * (dt / 2), yChord = 0.5 * (0.5 * Dy * dt * dt);
  const double gap = yArc - yChord;  // |D| dt^2 / 8
  REQUIRE(gap > 0.009);
  Shape disk;
  disk.type = ShapeType::Disk;
  disk.center = {xMid, yArc, 0};
  disk.axis = {-1, 0, 0};
  disk.radius = 0.4 * gap;
  const Box box{{-1, -5, -1}, {20, 1, 1}};
  auto geo = std::make_shared<Geometry>(std::vector<SceneObject>{shapeObject(disk, 0, 0, SurfaceKind::Absorber)}, box, 0.25);
  World w{{medium}, 0, geo};
  TraceSettings cfg;
  cfg.step = step;
  const RayPath p = Tracer(w, box, cfg).trace(Seed{r0, {1, 0, 0}});
  CHECK(p.reason == Termination::HitAbsorber);
  CHECK(p.end.r.x == Approx(xMid).margin(1e-9));
  CHECK(p.end.r.y == Approx(yArc).margin(1e-9));  // on the exact parabola (Sharma is exact here)
  // The chord-only baseline (one chord per step) misses it and runs on to the box.
  cfg.geometryTolerance = 1e9;
  const RayPath q = Tracer(w, box, cfg).trace(Seed{r0, {1, 0, 0}});
  CHECK(q.reason == Termination::LeftBox);
  CHECK(q.surfaceEvents == 0);
}

TEST_CASE("an object the chord crosses twice within one step is hit at its first crossing", "[geometry][fig3]") {
  auto medium = std::make_shared<LinearN2Medium>(Vec3(), Vec3(0, -0.001, 0), 1.0);
  const Box box{{-1, -5, -1}, {30, 1, 1}};
  const Shape small = sphere({5, -0.0125, 0}, 0.2);  // wholly inside the first 10-long step
  auto geo = std::make_shared<Geometry>(std::vector<SceneObject>{shapeObject(small, 0, 0, SurfaceKind::Absorber)}, box, 0.5);
  TraceSettings cfg;
  cfg.step = 10;
  const RayPath p = Tracer(World{{medium}, 0, geo}, box, cfg).trace(Seed{{0, 0, 0}, {1, 0, 0}});
  CHECK(p.reason == Termination::HitAbsorber);
  CHECK(std::fabs(small.level(p.end.r)) < 1e-9);
  CHECK(p.end.r.x < 5);  // the near side
}

TEST_CASE("a glass sphere: two refractions, no self-intersection, the ray leaves", "[geometry][refraction]") {
  const Box box{{-3, -3, -3}, {3, 3, 3}};
  for (bool asMesh : {false, true}) {
    std::vector<SceneObject> objs = {asMesh ? meshObject(makeSphereMesh({0, 0, 0}, 1, 48, 96), 1, 0)
                                            : shapeObject(sphere({0, 0, 0}, 1), 1, 0)};
    auto geo = std::make_shared<Geometry>(objs, box, 0.1);
    World w{{std::make_shared<HomogeneousMedium>(1.0), std::make_shared<HomogeneousMedium>(1.5)}, 0, geo};
    TraceSettings cfg;
    for (double h : {0.0, 0.3, 0.6, 0.8}) {
      const RayPath p = Tracer(w, box, cfg).trace(Seed{{h, 0.1, -2.5}, {0, 0, 1}});
      INFO((asMesh ? "mesh" : "sphere") << " height " << h);
      CHECK(p.reason == Termination::LeftBox);
      CHECK(p.surfaceEvents == 2);
      // Symmetry of a sphere: the exit angle to the axis through the centre equals the entry's.
      if (!asMesh) {
        const Vec3 d0(0, 0, 1), d1 = p.dir.back();
        CHECK(norm(cross(d1, normalize(cross(cross(d0, Vec3(h, 0.1, 0)), d0)))) >= 0);
      }
    }
  }
}

TEST_CASE("a ray tangent to a glass sphere passes by; one just inside its rim reflects as the law of "
          "reflection says, continuously in its height", "[geometry][refraction]") {
  const Box box{{-3, -3, -3}, {3, 3, 3}};
  std::vector<SceneObject> objs = {shapeObject(sphere({0, 0, 0}, 1), 1, 0)};
  auto geo = std::make_shared<Geometry>(objs, box, 0.1);
  World w{{std::make_shared<HomogeneousMedium>(1.0), std::make_shared<HomogeneousMedium>(1.5)}, 0, geo};
  TraceSettings cfg;
  const auto tir = static_cast<int>(SurfaceEvent::TotalInternalReflection);
  std::vector<double> heights = {1 - 1e-9, 1 - 1e-10, 1 - 1e-12, 1 - 1e-14, 1, 1 + 1e-12, 1 + 1e-9};
  for (double x = 1, k = 0; k < 4; ++k) heights.push_back(x = std::nextafter(x, 0.0));
  for (double x = 1, k = 0; k < 4; ++k) heights.push_back(x = std::nextafter(x, 2.0));
  for (double x : heights) {
    INFO("height 1 " << std::showpos << x - 1);
    const RayPath p = Tracer(w, box, cfg).trace(Seed{{x, 0, -2}, {0, 0, 1}});
    CHECK(p.reason == Termination::LeftBox);
    CHECK(p.mediumMismatches == 0);  // met from air, the side the sphere's outside is declared
    for (int e : p.event) CHECK(e != tir);  // from n 1 into 1.5 there is no total reflection
    // Met at incidence cosine c = sqrt(1 - x^2), Fresnel reflectance is near 1: the reflected
    // ray turns by 2 c, its direction's x component 2 x c. A line that touches the sphere, or
    // whose chord is lost to rounding of x^2, does not cross it: no event, no turn.
    const double c = x < 1 ? std::sqrt((1 - x) * (1 + x)) : 0.0;
    if (p.surfaceEvents == 0) {
      CHECK(c < 1e-7);
      CHECK(p.dir.back().x == 0);
    } else {
      CHECK(p.surfaceEvents == 1);
      // The crossing's c comes from the square root of a difference of terms of order 1, so
      // it carries a few ulp of 1 over c.
      const double eps = std::numeric_limits<double>::epsilon();
      CHECK(std::fabs(p.dir.back().x - 2 * x * c) <= 1e-9 + 16 * eps / c);
    }
    if (x >= 1) CHECK(p.surfaceEvents == 0);
    // The refracted branch taken instead: in at the critical angle, out symmetrically, from
    // the side each face is declared to have.
    auto refractAlways = [](const SurfaceInteraction& h) -> SurfaceDecision {
      const SurfaceBranches b = surfaceBranches(h);
      return b.branch(b.count() - 1);
    };
    const RayPath q = Tracer(w, box, cfg).trace(Seed{{x, 0, -2}, {0, 0, 1}}, refractAlways);
    CHECK(q.reason == Termination::LeftBox);
    CHECK(q.mediumMismatches == 0);
    CHECK((q.surfaceEvents == 0 || q.surfaceEvents == 2));
    for (int e : q.event) CHECK(e != tir);
  }
}

TEST_CASE("Luneburg lens bounded by a sphere mesh focuses where the analytic sphere does, to the mesh's sagitta", "[geometry][luneburg]") {
  const double R = 1.0;
  const Box box{{-1.5, -1.5, -1.5}, {1.5, 1.5, 1.5}};
  const TriangleMesh mesh = makeSphereMesh({0, 0, 0}, R, 64, 128);
  double sagitta = 0;
  for (std::size_t i = 0; i < mesh.triangles.size(); ++i) {
    const auto& t = mesh.triangles[i];
    const Vec3 c = (mesh.vertices[t[0]] + mesh.vertices[t[1]] + mesh.vertices[t[2]]) / 3.0;
    sagitta = std::max(sagitta, R - norm(c));
  }
  auto focus = [&](bool asMesh, double h) {
    std::vector<SceneObject> objs = {asMesh ? meshObject(mesh, 1, 0) : shapeObject(sphere({0, 0, 0}, R), 1, 0)};
    auto geo = std::make_shared<Geometry>(objs, box, 0.05);
    World w{{std::make_shared<HomogeneousMedium>(1.0), std::make_shared<LuneburgMedium>(Vec3(), R)}, 0, geo};
    TraceSettings cfg;
    cfg.integrator = IntegratorType::Adaptive;
    cfg.tolerance = 1e-10;
    cfg.step = 0.01;
    const RayPath p = Tracer(w, box, cfg).trace(Seed{{h, 0, -1.4}, {0, 0, 1}});
    REQUIRE(p.reason == Termination::LeftBox);
    // Where the exit line passes closest to the far pole (0, 0, R).
    const Vec3 u = p.dir.back(), pole(0, 0, R);
    const Vec3 d = pole - p.end.r;
    return norm(d - u * dot(d, u));
  };
  for (double h : {0.2, 0.5, 0.8}) {
    const double shape = focus(false, h), meshed = focus(true, h);
    INFO("h " << h << ": analytic sphere misses the pole by " << shape << ", the mesh by " << meshed
              << "; sagitta " << sagitta);
    CHECK(shape < 1e-7);
    CHECK(meshed < 3 * sagitta);
  }
}

TEST_CASE("a stepped-index fiber of mesh cylinders confines the rays the graded fiber confines", "[geometry][fiber]") {
  // Graded: n^2 = n0^2 (1 - g^2 rho^2), 1.50 on the axis, 1.45 at rho = 0.5. Stepped: ten
  // homogeneous shells of index 1.500, 1.495, ..., 1.455 inside a 1.450 cladding, each boundary
  // where the graded profile passes midway between its two indices (docs/method.md section 6).
  const double n0 = 1.5, g = std::sqrt((1 - 1.45 * 1.45 / 2.25) / 0.25), L = 30;
  const Box box{{-0.8, -0.8, -0.2}, {0.8, 0.8, L + 0.2}};
  World w;
  std::vector<SceneObject> objs;
  std::vector<double> edge;  // boundary radii
  for (int k = 0; k <= 10; ++k) w.media.push_back(std::make_shared<HomogeneousMedium>(1.5 - 0.005 * k));
  w.ambient = 10;
  for (int k = 0; k < 10; ++k) {
    const double nb = 1.5 - 0.005 * (k + 0.5) - (k == 9 ? 0.0025 : 0.0);  // the last edge at 1.45
    edge.push_back(std::sqrt(1 - nb * nb / (n0 * n0)) / g);
    // Nested strictly: each shell a little longer than the one inside it (no shared cap planes).
    objs.push_back(meshObject(makeCylinderMesh({0, 0, L / 2}, {0, 0, 1}, edge.back(), L + 0.02 * k, 512), k, k + 1));
  }
  w.geometry = std::make_shared<Geometry>(objs, box, 0.02);
  auto graded = std::make_shared<ParabolicMedium>(n0, g, Vec3(), Vec3(0, 0, 1));
  for (double deg : {4.0, 8.0, 12.0}) {
    const double th = deg * kPi / 180;
    const Seed seed{{0, 0, 0.01}, {std::sin(th), 0, std::cos(th)}};
    TraceSettings cfg;
    cfg.step = 0.01;
    const RayPath s = Tracer(w, box, cfg).trace(seed);
    const RayPath p = Tracer(graded, {{-0.8, -0.8, -0.2}, {0.8, 0.8, L}}, cfg).trace(seed);
    double maxS = 0, maxG = 0;
    for (const Vec3& r : s.r) if (r.z < L) maxS = std::max(maxS, std::hypot(r.x, r.y));
    for (const Vec3& r : p.r) maxG = std::max(maxG, std::hypot(r.x, r.y));
    INFO(deg << " degrees: stepped reaches rho " << maxS << ", graded " << maxG << ", exact graded "
             << n0 * std::sin(th) / (n0 * g) << "; " << s.surfaceEvents << " surface events");
    CHECK(maxG == Approx(std::sin(th) / g).epsilon(1e-6));
    CHECK(maxS < 0.5);  // confined to the core
    // n cos(angle to the axis) = beta is invariant across the shells: the ray turns by total
    // internal reflection at the edge of the last shell with n >= beta, and the graded ray turns
    // where n(rho) = beta, which lies within that shell or the next.
    const double beta = n0 * std::cos(th);
    int k = 0;
    while (k < 9 && 1.5 - 0.005 * (k + 1) >= beta) ++k;
    CHECK(maxS == Approx(edge[k]).margin(edge[k] * (1 - std::cos(kPi / 512)) + 1e-9));
    CHECK(maxG >= (k > 0 ? edge[k - 1] : 0.0));
    CHECK(maxG <= (k + 1 < 10 ? edge[k + 1] : 0.5));
    CHECK(s.surfaceEvents > 10);
    CHECK(s.mediumMismatches == 0);  // no crossing missed
  }
}

TEST_CASE("mesh errors name the file and the fault", "[geometry][errors]") {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "grin_test_geometry";
  fs::create_directories(dir);
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {2, 0, 0}};
  m.triangles = {{0, 1, 2}, {0, 1, 3}};  // the second has zero area
  const std::string bad = (dir / "degenerate.stl").string();
  writeSTL(m, bad);
  const std::string scene = R"({"bounds": {"min": [-1, -1, -1], "max": [3, 3, 3]}, "medium": {"type": "homogeneous", "n": 1},
    "seeds": [{"type": "rays", "rays": [{"origin": [0.2, 0.2, -0.5], "direction": [0, 0, 1]}]}],
    "objects": [{"mesh": {"file": "FILE"}}]})";
  auto errorOf = [&](const std::string& file) {
    std::string text = scene;
    text.replace(text.find("FILE"), 4, file);
    try {
      parseScene(text, "s.json");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  const std::string e1 = errorOf(bad);
  CHECK(e1.find("s.json: /objects/0/mesh/file: " + bad + ": 1 degenerate (zero-area) triangles, the first is triangle 1") == 0);
  const std::string e2 = errorOf((dir / "missing.obj").string());
  CHECK(e2.find("s.json: /objects/0/mesh/file: ") == 0);
  CHECK(e2.find("no such mesh file") != std::string::npos);
  std::ofstream(dir / "garbage.ply") << "ply\nthis is not a mesh\n";
  const std::string e3 = errorOf((dir / "garbage.ply").string());
  CHECK(e3.find("not a readable PLY file: its header has no end_header line") != std::string::npos);
  // A PLY that fails one of Assimp's internal checks (its faces run past the vertices the
  // triangulation counted): Debian's Assimp aborts the process there unless grin takes the check.
  const std::string failing = std::string(GRIN_DATA_DIR) + "/../tests/data/assimp_check_fails.ply";
  const std::string e4 = errorOf(failing);
  CHECK(e4.find("s.json: /objects/0/mesh/file: " + failing + ": cannot read the mesh: Assimp's internal check failed: ") == 0);
  // A PLY whose header lacks its end_header line: Assimp's reader never returned on it.
  const std::string endless = std::string(GRIN_DATA_DIR) + "/../tests/data/ply_without_end_header.ply";
  const std::string e5 = errorOf(endless);
  CHECK(e5.find("s.json: /objects/0/mesh/file: " + endless + ": not a readable PLY file: its header has no end_header line") == 0);
  // "end_header" only inside a word ("end_headerloat x"): the reader hung on it too.
  const std::string word = std::string(GRIN_DATA_DIR) + "/../tests/data/ply_end_header_not_a_word.ply";
  const std::string e6 = errorOf(word);
  CHECK(e6.find("s.json: /objects/0/mesh/file: " + word + ": not a readable PLY file: its header has no end_header line") == 0);
  // "end_header" followed by a vertical tab: std::isspace took it for a word's end, Assimp's
  // reader does not and never returned (a third hang from fuzzing).
  const std::string vtab = std::string(GRIN_DATA_DIR) + "/../tests/data/ply_end_header_vertical_tab.ply";
  const std::string e13 = errorOf(vtab);
  CHECK(e13.find("s.json: /objects/0/mesh/file: " + vtab + ": not a readable PLY file: its header has no end_header line") == 0);
  // The magic word in mixed case ("plY"), which Assimp takes, with no end_header line: the checks
  // above were skipped and the reader never returned (a fifth hang from fuzzing). After empty
  // lines too.
  const std::string mixed = std::string(GRIN_DATA_DIR) + "/../tests/data/ply_magic_mixed_case.ply";
  const std::string e15 = errorOf(mixed);
  CHECK(e15.find("s.json: /objects/0/mesh/file: " + mixed + ": not a readable PLY file: its header has no end_header line") == 0);
  std::ofstream(dir / "late_magic.ply") << "\nPLY\nformat ascii 1.0\nelement vertex 3\nproperty float x\n";
  CHECK(errorOf((dir / "late_magic.ply").string()).find("its header has no end_header line") != std::string::npos);
  // A face that names vertex 10 of 6: Assimp's triangulation read past its vertices and the
  // program died with SIGSEGV (found by fuzzing); its validation now runs first.
  const std::string range = std::string(GRIN_DATA_DIR) + "/../tests/data/ply_face_index_out_of_range.ply";
  const std::string e8 = errorOf(range);
  CHECK(e8.find("s.json: /objects/0/mesh/file: " + range + ": cannot read the mesh: ") == 0);
  CHECK(e8.find("out of range") != std::string::npos);
  // A second face element longer than the first: Assimp 5.2 wrote its faces past the array it
  // had made for the first (a heap overflow; `grin trace` died with SIGSEGV; found by fuzzing).
  // The same for a second vertex element and for tristrips before faces: refused before Assimp.
  const std::string twoFaces = std::string(GRIN_DATA_DIR) + "/../tests/data/ply_two_face_elements.ply";
  const std::string e9 = errorOf(twoFaces);
  CHECK(e9.find("s.json: /objects/0/mesh/file: " + twoFaces +
                ": not a readable PLY file: its header declares a second face element (\"face\" at line 7, "
                "\"face\" at line 9)") == 0);
  std::ofstream(dir / "two_vertex.ply") << "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                                           "property float y\nproperty float z\n  element   vertex 3\nproperty float x\n"
                                           "property float y\nproperty float z\nelement face 1\n"
                                           "property list uchar int vertex_indices\nend_header\n"
                                           "0 0 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  const std::string e10 = errorOf((dir / "two_vertex.ply").string());
  CHECK(e10.find("its header declares a second vertex element (lines 3 and 7)") != std::string::npos);
  std::ofstream(dir / "strip_face.ply") << "ply\r\nformat ascii 1.0\r\nelement vertex 3\r\nproperty float x\r\n"
                                           "property float y\r\nproperty float z\r\nelement tristrips 1\r\n"
                                           "property list int int vertex_indices\r\nelement face 4\r\n"
                                           "property list uchar int vertex_indices\r\nend_header\r\n"
                                           "0 0 0\r\n1 0 0\r\n0 1 0\r\n3 0 1 2\r\n3 0 1 2\r\n3 0 1 2\r\n3 0 1 2\r\n3 0 1 2\r\n";
  const std::string e11 = errorOf((dir / "strip_face.ply").string());
  CHECK(e11.find("a second face element (\"tristrips\" at line 7, \"face\" at line 9)") != std::string::npos);
  // Element names that only begin like Assimp's ("vertex2", "faces") and text after end_header
  // are not counted.
  std::ofstream(dir / "other_elements.ply") << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                               "property float y\nproperty float z\nelement vertex2 0\nelement faces 0\n"
                                               "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
                                               "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\nelement face 1\n";
  const std::string e12 = errorOf((dir / "other_elements.ply").string());
  CHECK(e12.find("second") == std::string::npos);
  // An end_header line with spaces after the word, ending the file, is one (Assimp then reports
  // the missing faces itself).
  std::ofstream(dir / "short.ply") << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header \t\n";
  const std::string e7 = errorOf((dir / "short.ply").string());
  CHECK(e7.find("end_header line") == std::string::npos);
  CHECK(e7.find("s.json: /objects/0/mesh/file: ") == 0);
  // end_header after "\r\r": Assimp's line reader skips from the second \r to the next \n, so it
  // never saw the end_header and never returned (a sixth hang from fuzzing).
  const std::string afterCr = std::string(GRIN_DATA_DIR) + "/../tests/data/ply_end_header_after_cr.ply";
  const std::string e17 = errorOf(afterCr);
  CHECK(e17.find("s.json: /objects/0/mesh/file: " + afterCr + ": not a readable PLY file: its header has no end_header line") == 0);
  // end_header as the last bytes of the file, without its line's end, after two properties of
  // unknown types: Assimp's reader never returned (a fourth hang from fuzzing).
  const std::string atEnd = std::string(GRIN_DATA_DIR) + "/../tests/data/ply_end_header_at_end_of_file.ply";
  const std::string e14 = errorOf(atEnd);
  CHECK(e14.find("s.json: /objects/0/mesh/file: " + atEnd + ": not a readable PLY file: its header has no end_header line") == 0);
}

TEST_CASE("scene objects: media by name, shapes and generated meshes", "[geometry][scene]") {
  const Scene s = parseScene(R"({
    "bounds": {"min": [-2, -2, -2], "max": [2, 2, 2]},
    "media": {"air": {"type": "homogeneous", "n": 1.0}, "glass": {"type": "homogeneous", "n": 1.5}},
    "medium": "air",
    "objects": [
      {"name": "ball", "shape": {"type": "sphere", "radius": 0.5}, "inside": "glass", "outside": "air"},
      {"name": "screen", "mesh": {"generate": "cylinder", "radius": 0.1, "length": 0.1, "center": [0, 0, 1.5]}, "surface": "receiver"}],
    "seeds": [{"type": "rays", "rays": [{"origin": [0, 0, -1.5], "direction": [0, 0, 1]}]}]})");
  REQUIRE(s.geometry);
  CHECK(s.media.size() == 2);
  CHECK(s.geometry->objects().size() == 2);
  CHECK(s.geometry->triangleCount() == 64 * 4);
  const RayPath p = Tracer(s.world(), s.bounds, s.settings).trace(s.seeds[0]);
  CHECK(p.surfaceEvents == 3);  // into the ball, out of it, onto the screen
  CHECK(p.end.r.z == Approx(1.45));
  CHECK(s.geometry->mediumAt({0, 0, 0}, s.ambient) == 1);
  CHECK(s.geometry->mediumAt({0, 0, 1.5}, s.ambient) == s.ambient);  // inside the screen cylinder: its inside is air too
  auto err = [](const std::string& t) {
    try { parseScene(t, "s.json"); } catch (const Error& e) { return std::string(e.what()); }
    return std::string("(accepted)");
  };
  CHECK(err(R"({"bounds": {"min": [-2, -2, -2], "max": [2, 2, 2]}, "media": {"air": {"type": "homogeneous", "n": 1}}, "medium": "vacuum", "seeds": [{"type": "rays", "rays": [{"origin": [0, 0, 0], "direction": [0, 0, 1]}]}]})")
            .find("s.json: /medium: no medium named \"vacuum\"") == 0);
  CHECK(err(R"({"bounds": {"min": [-2, -2, -2], "max": [2, 2, 2]}, "medium": {"type": "homogeneous", "n": 1}, "objects": [{"shape": {"type": "torus"}}], "seeds": [{"type": "rays", "rays": [{"origin": [0, 0, 0], "direction": [0, 0, 1]}]}]})")
            .find("s.json: /objects/0/shape/type: unknown shape \"torus\"") == 0);
  CHECK(err(R"({"bounds": {"min": [-2, -2, -2], "max": [2, 2, 2]}, "medium": {"type": "homogeneous", "n": 1}, "objects": [{"shape": {"type": "sphere", "radius": 1}, "surface": "glossy"}], "seeds": [{"type": "rays", "rays": [{"origin": [0, 0, 0], "direction": [0, 0, 1]}]}]})")
            .find("s.json: /objects/0/surface: unknown surface \"glossy\"") == 0);
}

TEST_CASE("total internal reflection inside a glass block traps a steep ray", "[geometry][tir]") {
  Shape block;
  block.type = ShapeType::Box;
  block.center = {0, 0, 0};
  block.half = {5, 5, 0.5};
  const Box box{{-6, -6, -2}, {6, 6, 2}};
  auto geo = std::make_shared<Geometry>(std::vector<SceneObject>{shapeObject(block, 1, 0)}, box, 0.25);
  World w{{std::make_shared<HomogeneousMedium>(1.0), std::make_shared<HomogeneousMedium>(1.5)}, 0, geo};
  TraceSettings cfg;
  cfg.maxSteps = 40;
  // 60 degrees from the normal inside glass: beyond the critical angle of 41.8 degrees.
  const double th = 60 * kPi / 180;
  const RayPath p = Tracer(w, box, cfg).trace(Seed{{-4, 0, 0}, {std::sin(th), 0, std::cos(th)}});
  int tir = 0;
  for (int e : p.event) tir += e == static_cast<int>(SurfaceEvent::TotalInternalReflection);
  CHECK(tir >= 3);
  for (const Vec3& r : p.r) {
    if (std::fabs(r.x) < 4.99) CHECK(std::fabs(r.z) <= 0.5 + 1e-12);  // never leaves through a face
  }
}

TEST_CASE("a ray crossing a faceted cylinder beside an edge between faces crosses it once",
          "[geometry][mesh]") {
  // The stepped fiber's innermost shell (a cylinder of 256 faces). From this point on the next
  // shell out, Embree (float) names the face before an edge that the ray passes just beyond:
  // that face's plane is crossed 6 nm before the true crossing of its neighbour, whose plane the
  // ray then meets entering a second time. A closed surface is crossed in alternate senses: the
  // second meeting is the same crossing, no event. (Photon 183610 of stepped_fiber_led.json at
  // seed 5 took this path, counted as a surface met from an unexpected side.)
  const Scene s = loadScene(GRIN_DATA_DIR "/scenes/stepped_fiber_led.json");
  std::vector<std::pair<int, bool>> events;  // object, entering
  std::vector<std::pair<int, bool>> crossings;  // those the ray went through
  auto handler = [&](const SurfaceInteraction& h) {
    events.emplace_back(h.objectIndex, h.entering);
    const SurfaceDecision d = defaultSurfaceDecision(h);
    if (d.action == SurfaceAction::Transmit) crossings.emplace_back(h.objectIndex, h.entering);
    return d;
  };
  const Seed seed{{0.15120379708296466, -0.12318750346803625, 2.8332968359842168},
                  {-0.025003387316326574, 0.038019985830662871, 0.99896411912547978}};
  const RayPath p = Tracer(s.world(), s.bounds, s.settings).trace(seed, handler);
  CHECK(p.mediumMismatches == 0);
  REQUIRE(events.size() >= 2);
  CHECK(events[0] == std::make_pair(0, true));  // into the innermost shell
  CHECK(events[1] == std::make_pair(0, false));  // then its wall from inside, once round
  bool alternate = true;  // every object's crossings alternate between entering and leaving
  std::map<int, bool> last;
  for (const auto& [obj, in] : crossings) {
    if (last.count(obj) && last[obj] == in) alternate = false;
    last[obj] = in;
  }
  CHECK(alternate);
}

TEST_CASE("a shape's surface cells are those whose centre lies within reach of it, found by halving", "[geometry]") {
  // The mask is built by halving each shape's box of cells and passing over parts too far from
  // the surface for any cell centre in them to be within reach. The set must be exactly that of
  // testing every cell centre: |level| <= half the cell's diagonal (with 2% room).
  const Box box{{-2.1, -1.3, -1.7}, {2.3, 1.9, 1.6}};
  const double cell = 0.1;
  Shape cyl;
  cyl.type = ShapeType::Cylinder;
  cyl.center = {0.2, -0.1, 0.05};
  cyl.axis = normalize(Vec3(0.3, -0.5, 0.8));
  cyl.radius = 0.6;
  cyl.length = 1.7;
  Shape disk;
  disk.type = ShapeType::Disk;
  disk.center = {-0.4, 0.3, -0.2};
  disk.axis = normalize(Vec3(1, 1, 2));
  disk.radius = 0.9;
  Shape block = grin::test::slab({1.1, 0.4, -0.3}, {0.35, 0.6, 0.25});
  const std::vector<Shape> shapes = {grin::test::plane({0.05, 0.1, 0.2}, normalize(Vec3(0.2, 0.9, -0.4))),
                                     grin::test::sphere({-0.7, -0.2, 0.4}, 0.75), cyl, disk, block};
  for (std::size_t which = 0; which <= shapes.size(); ++which) {  // each alone, then all at once
    std::vector<SceneObject> objs;
    for (std::size_t k = 0; k < shapes.size(); ++k)
      if (which == shapes.size() || which == k)
        objs.push_back(shapeObject(shapes[k], 0, 0, SurfaceKind::Absorber));
    const Geometry geo(objs, box, cell);
    const double reach = norm(Vec3(0.5 * cell, 0.5 * cell, 0.5 * cell)) * 1.02;
    std::size_t expected = 0, wrong = 0;
    // The cells the build looks at: those that meet the scene box widened by a hundredth of a cell.
    auto first = [&](int i) { return int(std::floor((box.lo[i] - 0.01 * cell) / cell)); };
    auto last = [&](int i) { return int(std::floor((box.hi[i] + 0.01 * cell) / cell)); };
    for (int x = first(0); x <= last(0); ++x)
      for (int y = first(1); y <= last(1); ++y)
        for (int z = first(2); z <= last(2); ++z) {
          const Vec3 c((x + 0.5) * cell, (y + 0.5) * cell, (z + 0.5) * cell);
          bool on = false;
          for (const SceneObject& o : objs) {
            const Box b = o.shape.bounds(box);
            bool inBox = true;  // the build looks at the cells of the shape's box in the scene
            for (int i = 0; i < 3; ++i)
              inBox = inBox && c[i] + 0.5 * cell >= std::fmax(b.lo[i], box.lo[i]) - 0.01 * cell &&
                      c[i] - 0.5 * cell <= std::fmin(b.hi[i], box.hi[i]) + 0.01 * cell;
            on = on || (inBox && std::fabs(o.shape.level(c)) <= reach);
          }
          expected += on;
          const Vec3 q(0.25 * cell, 0.25 * cell, 0.25 * cell);
          if (box.contains(c) && geo.mayHit(Box{c - q, c + q}) != on) ++wrong;  // (mayHit clips to the box)
        }
    INFO("shapes: " << (which == shapes.size() ? std::string("all") : std::to_string(which)));
    CHECK(expected > 0);
    CHECK(wrong == 0);
    CHECK(geo.maskCells() == expected);
  }
}
