// The tracer's phases, each on its own (lib/grin/ray_walk.h): a walk is started, then one phase
// is called and what it must do is checked against geometry and optics worked out here, not
// against another run of the tracer. Tracer::trace runs the same phases in turn.
#include <catch2/catch.hpp>

#include <cmath>
#include <memory>

#include "geometry_helpers.h"
#include "grin/media/analytic.h"
#include "grin/ray_walk.h"

namespace grin {
namespace {

/// The walk's state and phases, for the tests (RayWalk names this struct its friend).
struct RayWalkProbe {
  SurfaceHandler handler;  // (the walk keeps a reference to it)
  RayWalk w;
  explicit RayWalkProbe(const Tracer& t) : w(t, nullptr, handler) {}
  RayWalkProbe(const RayWalkProbe&) = delete;  // the walk refers to this probe's handler
  RayWalkProbe& operator=(const RayWalkProbe&) = delete;
  bool start(const Seed& s) { return w.start(s); }
  /// The limit the loop would start the next step under (and the step's region, as the loop
  /// sets it): the loop's own function.
  TransferLimit limit() {
    TransferLimit lim;
    w.nextLimit(lim);
    return lim;
  }
  StepTaken fresh() {
    StepTaken s;
    s.lim = limit();
    return s;
  }
  bool run() { return w.run(limit()); }
  Next straight(StepTaken& s) { return w.straight(s); }
  Next integrate(StepTaken& s, bool usePending = false) { return w.integrate(s, usePending); }
  /// The run ended on a step it computed (and counted) already.
  bool pending() const { return w.handoff.hasNext; }
  void landBounds(StepTaken& s) { w.landBounds(s); }
  void searchSurfaces(StepTaken& s) { w.searchSurfaces(s); }
  Next advance(const StepTaken& s) { return w.advance(s); }
  Next interact(const StepTaken& s) { return w.interact(s); }
  StepResult step(double dt) const { return w.step(dt); }
  const RayState& state() const { return w.st; }
  const IndexSample& sample() const { return w.S; }
  const RayPath& path() const { return w.path; }
  int medium() const { return w.current; }
  int ignored() const { return w.ignoreObject; }
  double h() const { return w.h; }
  double eps() const { return w.eps; }
  double geomEps() const { return w.geomEps; }
};

using test::shapeObject;
using test::sphere;
using test::plane;

const Box kBox{{-3, -3, -3}, {3, 3, 3}};

/// Air (0) around a glass sphere (1) of radius 1 at the origin.
Tracer glassSphere(SurfaceKind kind = SurfaceKind::Dielectric) {
  auto geo = std::make_shared<Geometry>(std::vector<SceneObject>{shapeObject(sphere({0, 0, 0}, 1), 1, 0, kind)},
                                        kBox, 0.25);
  World w{{std::make_shared<HomogeneousMedium>(1.0), std::make_shared<HomogeneousMedium>(1.5)}, 0, geo};
  return Tracer(w, kBox, TraceSettings{});
}

/// A parabolic fiber about z (n0 1.5, g 0.9: no index from r = 1/g = 1.11 on) filling kBox,
/// in Sharma steps of arc length `step`.
Tracer fiberTracer(double step) {
  TraceSettings cfg;
  cfg.step = step;
  return Tracer(std::make_shared<ParabolicMedium>(1.5, 0.9, Vec3(), Vec3(0, 0, 1)), kBox, cfg);
}

bool same(const RayState& a, const RayState& b) {
  return a.r.x == b.r.x && a.r.y == b.r.y && a.r.z == b.r.z && a.T.x == b.T.x && a.T.y == b.T.y &&
         a.T.z == b.T.z && a.L == b.L && a.s == b.s && a.t == b.t;
}

}  // namespace

TEST_CASE("walk, start: a seed on a surface starts in the medium its direction heads into", "[walk]") {
  const Tracer t = glassSphere();
  {
    RayWalkProbe p(t);
    REQUIRE(p.start(Seed{{1, 0, 0}, {-2, 0, 0}}));  // inward, direction not unit
    CHECK(p.medium() == 1);
    CHECK(p.sample().n == 1.5);
    CHECK(p.ignored() == 0);  // the surface it starts on is no event
    CHECK(p.state().T.x == -1.5);  // |T| = n along the unit direction
    CHECK(p.state().T.y == 0);
    CHECK(p.path().r.size() == 1);
  }
  {
    RayWalkProbe p(t);
    REQUIRE(p.start(Seed{{1, 0, 0}, {1, 0, 0}}));  // outward
    CHECK(p.medium() == 0);
    CHECK(p.sample().n == 1.0);
  }
  {
    RayWalkProbe p(t);
    REQUIRE(p.start(Seed{{0, 0.5, 0}, {0, 0, 1}}));  // inside, off the surface
    CHECK(p.medium() == 1);
    CHECK(p.ignored() == -1);
  }
  for (const Seed& bad : {Seed{{5, 0, 0}, {1, 0, 0}}, Seed{{0, 0, 0}, {0, 0, 0}},
                          Seed{{NAN, 0, 0}, {1, 0, 0}}, Seed{{0, 0, 0}, {INFINITY, 0, 0}}}) {
    RayWalkProbe p(t);
    CHECK_FALSE(p.start(bad));
    CHECK(p.path().reason == Termination::InvalidSeed);
    CHECK(p.path().r.size() == 1);  // one point, finite, so that outputs keep a line per seed
    CHECK(std::isfinite(p.path().r[0].x));
  }
}

TEST_CASE("walk, straight: one segment to the exact first crossing of a sphere", "[walk]") {
  const Tracer t = glassSphere();
  RayWalkProbe p(t);
  const double y = 0.3;
  REQUIRE(p.start(Seed{{-2, y, 0}, {1, 0, 0}}));
  StepTaken s = p.fresh();
  REQUIRE(s.lim.straight);
  REQUIRE(p.straight(s) == Next::Continue);
  CHECK(s.ev == Event::Surface);
  const double x = -std::sqrt(1 - y * y);
  CHECK(s.res.end.r.x == Approx(x).margin(1e-12));
  CHECK(s.res.end.r.y == y);
  CHECK(s.dt == Approx(2 + x).epsilon(1e-12));  // n = 1: t is the distance
  CHECK(s.res.end.L == Approx(2 + x).epsilon(1e-12));
  CHECK(p.path().straightSegments == 1);
  CHECK(p.path().evaluations == 1);  // the seed's sample only: a homogeneous medium is not asked
}

TEST_CASE("walk, advance: the ray ends on the box it leaves, inside it", "[walk]") {
  auto medium = std::make_shared<HomogeneousMedium>(1.3);
  const Tracer t(medium, kBox, TraceSettings{});
  RayWalkProbe p(t);
  REQUIRE(p.start(Seed{{0, 0, 0}, {1, 0.5, 0}}));
  StepTaken s = p.fresh();
  REQUIRE(p.straight(s) == Next::Continue);
  CHECK(s.ev == Event::Box);
  CHECK(p.advance(s) == Next::Stop);
  CHECK(p.path().reason == Termination::LeftBox);
  CHECK(kBox.contains(p.path().end.r));
  CHECK(p.path().end.r.x == Approx(3).epsilon(1e-14));
  CHECK(p.path().end.r.y == Approx(1.5).epsilon(1e-14));
  CHECK(p.path().end.s == Approx(3 * std::sqrt(1.25)).epsilon(1e-14));
  CHECK(p.path().end.L == Approx(1.3 * 3 * std::sqrt(1.25)).epsilon(1e-14));
  CHECK(p.path().r.size() == 2);
}

TEST_CASE("walk, run and integrate: a run of plain steps is the general path's steps, bit for bit", "[walk]") {
  // The fast run and the general step are one definition of a step: k steps of the run end
  // where k general steps end. The run stops before the first step that needs more (here the
  // one that leaves the box), which it has computed already: the general phases take that step
  // from it, and it is the general path's step too, with the same evaluations.
  const Tracer t = fiberTracer(0.05);
  const Seed seed{{0.2, 0.1, -2.9}, {0.1, -0.05, 1}};
  RayWalkProbe a(t), b(t);
  REQUIRE(a.start(seed));
  REQUIRE(b.start(seed));
  REQUIRE(a.run());
  const std::int64_t k = a.path().steps;
  REQUIRE(k > 50);
  CHECK(a.path().runSteps == k);
  StepTaken sb;
  for (std::int64_t i = 0; i < k; ++i) {
    sb = b.fresh();
    REQUIRE(b.integrate(sb) == Next::Continue);
    REQUIRE(sb.dt == b.h());
    b.landBounds(sb);
    REQUIRE(sb.ev == Event::None);  // the run stopped before any step that meets the box
    REQUIRE(b.advance(sb) == Next::Continue);
  }
  CHECK(same(a.state(), b.state()));
  CHECK(a.sample().n == b.sample().n);
  CHECK((a.sample().D.x == b.sample().D.x && a.sample().D.y == b.sample().D.y && a.sample().D.z == b.sample().D.z));
  // Every recorded point too.
  const RayPath &pa = a.path(), &pb = b.path();
  REQUIRE(pa.r.size() == pb.r.size());
  bool samePoints = true;
  for (std::size_t i = 0; i < pa.r.size(); ++i)
    samePoints = samePoints && pa.r[i].x == pb.r[i].x && pa.r[i].y == pb.r[i].y && pa.r[i].z == pb.r[i].z &&
                 pa.dir[i].x == pb.dir[i].x && pa.dir[i].y == pb.dir[i].y && pa.dir[i].z == pb.dir[i].z &&
                 pa.n[i] == pb.n[i] && pa.L[i] == pb.L[i] && pa.s[i] == pb.s[i] && pa.t[i] == pb.t[i];
  CHECK(samePoints);
  REQUIRE(a.pending());
  StepTaken sa = a.fresh();
  REQUIRE(a.integrate(sa, true) == Next::Continue);
  sb = b.fresh();
  REQUIRE(b.integrate(sb) == Next::Continue);
  CHECK(same(sa.res.end, sb.res.end));
  CHECK(a.path().evaluations == b.path().evaluations);
  a.landBounds(sa);
  CHECK(sa.ev == Event::Box);
}

TEST_CASE("walk, landBounds: a step across the box is shortened onto its face, on the path", "[walk]") {
  const Tracer t = fiberTracer(0.5);
  RayWalkProbe p(t);
  REQUIRE(p.start(Seed{{0.3, 0, 2.8}, {0, 0.2, 1}}));
  StepTaken s = p.fresh();
  REQUIRE(p.integrate(s) == Next::Continue);
  REQUIRE(s.res.end.r.z > 3);
  const double whole = s.dt;
  p.landBounds(s);
  CHECK(s.ev == Event::Box);
  CHECK(s.dt < whole);
  CHECK(std::fabs(kBox.level(s.res.end.r)) <= p.eps());
  CHECK(s.res.end.r.z == Approx(3).margin(p.eps()));
  // The landed point is the integrator's own step of that length: it lies on the path.
  CHECK(same(p.step(s.dt).end, s.res.end));
}

TEST_CASE("walk, integrate: a fixed step that meets no index is halved until it does", "[walk]") {
  // The fiber n^2 = n0^2 (1 - g^2 r^2) has no index from r = 1/g = 1.11 on. A Sharma step of arc
  // 3 from the axis (dt = 2) evaluates its middle stage at r = 1.5, past it.
  const Tracer t = fiberTracer(3.0);
  RayWalkProbe p(t);
  REQUIRE(p.start(Seed{{0, 0, 0}, {1, 0, 0}}));
  const double h = p.h();
  REQUIRE_FALSE(p.step(h).valid);
  StepTaken s = p.fresh();
  REQUIRE(p.integrate(s) == Next::Continue);
  REQUIRE(s.res.valid);
  const double halvings = std::log2(h / s.dt);
  CHECK(halvings >= 1);
  CHECK(halvings == std::round(halvings));
  CHECK(norm(s.res.end.r) < 1 / 0.9);
  CHECK(s.res.endSample.n > 0);
  // The step before (twice as long) is the one that met no index.
  CHECK_FALSE(p.step(2 * s.dt).valid);
}

TEST_CASE("walk, searchSurfaces: the curved path is landed on the first of two surfaces along a step", "[walk]") {
  // n^2 = 1 + a.r with a down: the path from the origin along x is the parabola
  // y = a_y x^2 / 4 (t = x, T_x = 1, D = a/2), which Sharma's step follows exactly.
  const Vec3 a(0, -0.02, 0);
  auto m = std::make_shared<LinearN2Medium>(Vec3(), a, 1.0);
  const Box box{{-1, -5, -1}, {20, 1, 1}};
  // Two absorbing planes across the path, 1e-3 apart, both within the first step of 4 and
  // both inside one chord (off the chords' ends, which lie at x = 0.4 k).
  std::vector<SceneObject> objs = {shapeObject(plane({2.101, 0, 0}, {1, 0, 0}), 0, 0, SurfaceKind::Absorber),
                                   shapeObject(plane({2.1, 0, 0}, {1, 0, 0}), 0, 0, SurfaceKind::Absorber)};
  auto geo = std::make_shared<Geometry>(objs, box, 0.25);
  TraceSettings cfg;
  cfg.step = 4.0;
  auto firstStep = [&](RayWalkProbe& p) {
    REQUIRE(p.start(Seed{{0, 0, 0}, {1, 0, 0}}));
    StepTaken s = p.fresh();
    REQUIRE(p.integrate(s) == Next::Continue);
    REQUIRE(s.res.end.r.x == Approx(4).epsilon(1e-14));
    p.landBounds(s);
    REQUIRE(s.ev == Event::None);
    p.searchSurfaces(s);
    return s;
  };
  SECTION("searched as chords within the tolerance: landed on the nearer plane, on the path") {
    cfg.geometryTolerance = 1e-5;  // of the box's diagonal (21.9): 2.19e-4, so 10 chords follow a sagitta of 0.02
    const Tracer t(World{{m}, 0, geo}, box, cfg);
    RayWalkProbe p(t);
    const StepTaken s = firstStep(p);
    REQUIRE(s.ev == Event::Surface);
    CHECK(s.hit.object == 1);  // the plane at x = 2.1, listed second
    CHECK(s.res.end.r.x == Approx(2.1).margin(1e-9));
    CHECK(s.res.end.r.y == Approx(0.25 * a.y * 2.1 * 2.1).margin(1e-9));
    CHECK(same(p.step(s.dt).end, s.res.end));
  }
  SECTION("too curved for 64 chords near a surface: cut to a step that 64 chords follow") {
    const Tracer t(World{{m}, 0, geo}, box, cfg);  // the default tolerance
    RayWalkProbe p(t);
    const StepTaken s = firstStep(p);
    const double sagitta = [](double dt) { return 0.01 * dt * dt / 8; }(4.0);
    REQUIRE(sagitta > 64 * 64 * p.geomEps());
    CHECK(s.ev == Event::None);
    CHECK(s.dt < 4.0);
    CHECK(0.01 * s.dt * s.dt / 8 <= 64 * 64 * p.geomEps());
    CHECK(s.res.end.r.x == Approx(s.dt).epsilon(1e-14));
    CHECK(s.res.end.r.y == Approx(0.25 * a.y * s.dt * s.dt).epsilon(1e-12));
  }
}

TEST_CASE("walk, interact: refraction by Snell's law, total internal reflection by the mirror law", "[walk]") {
  const Tracer t = glassSphere();
  SECTION("into the glass: n1 sin i = n2 sin r, |T| = n2, in the plane of incidence") {
    RayWalkProbe p(t);
    const double y = 0.3;
    REQUIRE(p.start(Seed{{-2, y, 0}, {1, 0, 0}}));
    StepTaken s = p.fresh();
    REQUIRE(p.straight(s) == Next::Continue);
    REQUIRE(p.advance(s) == Next::Continue);
    REQUIRE(p.interact(s) == Next::Continue);
    CHECK(p.medium() == 1);
    CHECK(p.sample().n == 1.5);
    const Vec3 d(1, 0, 0), T = p.state().T, nrm = normalize(s.hit.point);  // outward normal
    CHECK(norm(T) == Approx(1.5).epsilon(1e-14));
    const double sinI = norm(cross(d, nrm)), sinR = norm(cross(T / norm(T), nrm));
    CHECK(1.0 * sinI == Approx(1.5 * sinR).epsilon(1e-13));
    CHECK(sinI == Approx(y).epsilon(1e-12));
    // The tangential part keeps its sense: u_t' = (n1 / n2) u_t.
    const Vec3 u = T / norm(T), tangIn = d - nrm * dot(d, nrm), tangOut = u - nrm * dot(u, nrm);
    CHECK(norm(tangOut - tangIn * (1.0 / 1.5)) < 1e-13);
    CHECK(T.z == 0);
    CHECK(dot(T, nrm) < 0);  // going in
    CHECK(p.path().surfaceEvents == 1);
    CHECK(p.path().event.end()[-2] == static_cast<int>(SurfaceEvent::Refracted));
  }
  SECTION("inside, past the critical angle: reflected, angle out = angle in, still in the glass") {
    RayWalkProbe p(t);
    REQUIRE(p.start(Seed{{0, 0.9, 0}, {1, 0, 0}}));  // meets the sphere at 64 degrees > 41.8
    StepTaken s = p.fresh();
    REQUIRE(p.straight(s) == Next::Continue);
    REQUIRE(s.ev == Event::Surface);
    REQUIRE(p.advance(s) == Next::Continue);
    REQUIRE(p.interact(s) == Next::Continue);
    CHECK(p.medium() == 1);
    const Vec3 d(1, 0, 0), T = p.state().T, nrm = normalize(s.hit.point);
    CHECK(norm(T) == Approx(1.5).epsilon(1e-14));
    CHECK(dot(T, nrm) / 1.5 == Approx(-dot(d, nrm)).epsilon(1e-13));
    const Vec3 tangIn = d - nrm * dot(d, nrm), tangOut = T / 1.5 - nrm * dot(T / 1.5, nrm);
    CHECK(norm(tangOut - tangIn) < 1e-13);
    CHECK(p.path().event.end()[-2] == static_cast<int>(SurfaceEvent::TotalInternalReflection));
  }
  SECTION("an absorber ends the ray where it is met") {
    const Tracer ta = glassSphere(SurfaceKind::Absorber);
    RayWalkProbe p(ta);
    REQUIRE(p.start(Seed{{-2, 0, 0}, {1, 0, 0}}));
    StepTaken s = p.fresh();
    REQUIRE(p.straight(s) == Next::Continue);
    REQUIRE(p.advance(s) == Next::Continue);
    CHECK(p.interact(s) == Next::Stop);
    CHECK(p.path().reason == Termination::HitAbsorber);
    CHECK(p.path().end.r.x == Approx(-1).margin(1e-12));
  }
}

}  // namespace grin
