// Stability at surfaces: rays grazing a surface, starting on a surface, crossing thin
// shells. Each case states what must happen and checks it against a closed form or an invariant.
#include <catch2/catch.hpp>
#include <tbb/task_arena.h>
#include <array>

#include <cmath>
#include <memory>
#include <vector>

#include "geometry_helpers.h"
#include "grin/geometry/clearance.h"
#include "grin/random.h"
#include "grin/surface.h"
#include "helpers.h"
#include "stability.h"

using namespace grin;
using namespace grin::test;
using grin::stability::allFinite;
using grin::stability::kIntegrators;

namespace {

World worldOf(std::vector<MediumPtr> media, std::vector<SceneObject> objects, const Box& box,
              double cell) {
  return World{std::move(media), 0, std::make_shared<Geometry>(std::move(objects), box, cell)};
}

TraceSettings settings(IntegratorType type, double step) {
  TraceSettings cfg;
  cfg.integrator = type;
  cfg.step = step;
  cfg.tolerance = 1e-10;
  return cfg;
}

/// A flat quad of two triangles in the plane y = h, normal +y, covering x, z in [x0, x1] x [z0, z1].
TriangleMesh quadAtHeight(double h, double x0, double x1, double z0, double z1) {
  TriangleMesh m;
  m.vertices = {{x0, h, z0}, {x1, h, z0}, {x1, h, z1}, {x0, h, z1}};
  // Counter-clockwise seen from +y: (0, 3, 2), (0, 2, 1) has normal +y.
  m.triangles = {{0, 3, 2}, {0, 2, 1}};
  m.source = "quad";
  return m;
}

/// The refracted branch at every dielectric (near grazing, R > 1/2 would reflect), TIR aside.
SurfaceDecision refractAlways(const SurfaceInteraction& h) {
  const SurfaceBranches b = surfaceBranches(h);
  return b.branch(b.count() - 1);  // a dielectric's transmitted branch; any other surface's only one
}

/// Impact parameter of a line (point p, unit direction u) about the origin.
double impact(const Vec3& p, const Vec3& u) { return norm(cross(p, u)); }

}  // namespace

TEST_CASE("a curved ray grazing a plane at its turning height: hit just above y_min, missed just "
          "below, the hit at the exact parabola point", "[stability][surfaces][grazing]") {
  // n^2 = 1 + a y: the ray from y0 launched th below the horizontal turns at y_min = y0 - Ty^2/a
  // (exact parabola y(t) = y0 + Ty t + a t^2 / 4). An absorbing plane at y_min + delta is crossed
  // where y(t) = y_min + delta first; at y_min - delta it is never reached. The steps' sagitta
  // (|D| dt^2 / 8 ~ 2e-5) is far larger than delta: chord-only search would miss the near hits.
  const double a = 0.2, y0 = 0.5, th = 0.2;
  auto m = std::make_shared<LinearN2Medium>(Vec3(), Vec3(0, a, 0), 1.0);
  const Box box{{-0.1, 0.0, -0.5}, {6, 1, 0.5}};
  const Seed seed{{0, y0, 0}, {std::cos(th), -std::sin(th), 0}};
  const RayState s0 = initialState(*m, seed);
  const double Ty = s0.T.y, Tx = s0.T.x;
  const double yMin = y0 - Ty * Ty / a;
  for (bool asMesh : {false, true}) {
    for (double delta : {1e-3, 1e-5, 1e-7, -1e-7, -1e-5}) {
      const double yp = yMin + delta;
      SceneObject plane = asMesh ? meshObject(quadAtHeight(yp, -0.1, 6, -0.5, 0.5), 0, 0,
                                              SurfaceKind::Absorber)
                                 : shapeObject(test::plane({0, yp, 0}, {0, 1, 0}), 0, 0,
                                               SurfaceKind::Absorber);
      const World w = worldOf({m}, {plane}, box, 0.25);
      for (IntegratorType type : {IntegratorType::RK4, IntegratorType::Sharma,
                                  IntegratorType::Symplectic, IntegratorType::Adaptive}) {
        INFO((asMesh ? "mesh " : "shape ") << integratorName(type) << " delta " << delta);
        const RayPath p = Tracer(w, box, settings(type, 0.037)).trace(seed);
        REQUIRE(allFinite(p));
        if (delta > 0) {
          // First root of y0 + Ty t + a t^2 / 4 = yp (Ty < 0: the smaller root).
          const double disc = Ty * Ty - a * (y0 - yp);
          const double t = (-Ty - std::sqrt(disc)) / (a / 2);
          REQUIRE(p.reason == Termination::HitAbsorber);
          CHECK(std::fabs(p.end.r.y - yp) < 1e-9);
          // Along the ray the error in x is the error in y over the slope dy/dx (small near
          // the turning point): compare the landing parameter t instead, then x at it.
          CHECK(p.end.r.x == Approx(Tx * t).margin(1e-9 + 1e-9 / std::sqrt(std::fabs(delta))));
        } else {
          CHECK(p.reason == Termination::LeftBox);
          CHECK(p.surfaceEvents == 0);
        }
      }
    }
  }
}

TEST_CASE("a straight ray grazing a sphere: tangent rays pass, rays inside the rim refract by Snell",
          "[stability][surfaces][grazing]") {
  // Glass sphere R = 1 in air; a ray parallel to z at impact parameter b. For b < R it enters at
  // incidence sin(i) = b / R; inside, its impact parameter about the centre is b / n (Bouguer's
  // n r sin(phi) invariant), and it leaves with impact parameter b again.
  const double R = 1, n = 1.5;
  const Box box{{-2, -2, -2}, {2, 2, 2}};
  for (bool asMesh : {false}) {
    SceneObject s = shapeObject(sphere({0, 0, 0}, R), 1, 0);
    const World w = worldOf({std::make_shared<HomogeneousMedium>(1.0),
                             std::make_shared<HomogeneousMedium>(n)},
                            {s}, box, 0.25);
    (void)asMesh;
    for (double b : {0.5, 0.99, 1 - 1e-6, 1 - 1e-9, 1 + 1e-9, 1 + 1e-6}) {
      INFO("b = " << b);
      TraceSettings cfg = settings(IntegratorType::Sharma, 0.05);
      const RayPath p = Tracer(w, box, cfg).trace(Seed{{b, 0, -1.9}, {0, 0, 1}}, refractAlways);
      REQUIRE(allFinite(p));
      CHECK(p.reason == Termination::LeftBox);
      if (b < R) {
        REQUIRE(p.surfaceEvents == 2);
        CHECK(p.mediumMismatches == 0);
        // The point inside, just after entry: its line has impact parameter b / n.
        std::size_t k = 0;
        while (p.event[k] != static_cast<int>(SurfaceEvent::Refracted)) ++k;
        CHECK(norm(p.r[k]) == Approx(R).margin(1e-9));
        CHECK(impact(p.r[k + 1], p.dir[k + 1]) == Approx(b / n).margin(1e-9));
        CHECK(impact(p.end.r, p.dir.back()) == Approx(b).margin(1e-9));
        // Exit direction: deviated by 2 (i - r) in the plane of incidence.
        const double i = std::asin(b / R), r = std::asin(b / (n * R));
        CHECK(std::acos(std::fmin(1.0, p.dir.back().z)) == Approx(2 * (i - r)).margin(2e-6));
      } else {
        CHECK(p.surfaceEvents == 0);
        CHECK(p.end.r.x == Approx(b).margin(1e-15));
      }
    }
  }
}

TEST_CASE("a ray starting on a surface starts in the medium it heads into, with no event there",
          "[stability][surfaces][start]") {
  // Glass sphere R = 1 (n 1.5) in air. From a point on the sphere, a ray heading in crosses the
  // chord 2 R cos(alpha) (alpha from the inward normal) at n = 1.5 and refracts out at the far
  // side; a ray heading out leaves without meeting the sphere.
  const double R = 1, n = 1.5;
  const Box box{{-2, -2, -2}, {2, 2, 2}};
  for (bool asMesh : {false, true}) {
    SceneObject s = asMesh ? meshObject(makeSphereMesh({0, 0, 0}, R, 24, 48), 1, 0)
                           : shapeObject(sphere({0, 0, 0}, R), 1, 0);
    const World w = worldOf({std::make_shared<HomogeneousMedium>(1.0),
                             std::make_shared<HomogeneousMedium>(n)},
                            {s}, box, 0.25);
    // Start at the south pole (a mesh vertex, where many triangles meet) and, for the
    // mesh, at a facet centre too.
    std::vector<Vec3> starts = {{0, 0, -R}};
    if (asMesh) {
      const TriangleMesh& mesh = w.geometry->objects()[0].mesh;
      const auto& tri = mesh.triangles[mesh.triangles.size() / 3];
      starts.push_back((mesh.vertices[tri[0]] + mesh.vertices[tri[1]] + mesh.vertices[tri[2]]) / 3.0);
    }
    for (const Vec3& o : starts) {
      const Vec3 inward = -normalize(o);
      for (double alpha : {0.0, 0.4, 1.2}) {
        INFO((asMesh ? "mesh" : "shape") << " start " << o.x << "," << o.y << "," << o.z
                                          << " alpha " << alpha);
        // Heading in, tilted by alpha towards +x (or +y where the inward normal is along x).
        Vec3 side = normalize(cross(inward, std::fabs(inward.x) < 0.9 ? Vec3(1, 0, 0) : Vec3(0, 1, 0)));
        side = normalize(cross(side, inward));
        const Vec3 d = inward * std::cos(alpha) + side * std::sin(alpha);
        const RayPath in = Tracer(w, box, settings(IntegratorType::Sharma, 0.05)).trace(Seed{o, d});
        REQUIRE(allFinite(in));
        CHECK(in.mediumMismatches == 0);
        CHECK(in.n.front() == Approx(n));
        // No event at the start: the first event is at the far side of the chord.
        REQUIRE(in.surfaceEvents >= 1);
        std::size_t k = 1;
        while (k < in.event.size() && in.event[k] == 0) ++k;
        REQUIRE(k < in.event.size());
        const double chord = norm(in.r[k] - o);
        if (!asMesh) {
          CHECK(chord == Approx(2 * R * std::cos(alpha)).margin(1e-9));
          CHECK(in.L[k] == Approx(n * chord).margin(1e-9));
        } else {
          // Facets lie within the sagitta of the sphere (R (1 - cos(pi / 24)) ~ 0.009).
          CHECK(chord == Approx(2 * R * std::cos(alpha)).margin(0.03));
          CHECK(in.L[k] == Approx(n * chord).epsilon(1e-12));
        }

        const RayPath out = Tracer(w, box, settings(IntegratorType::Sharma, 0.05)).trace(Seed{o, -d});
        REQUIRE(allFinite(out));
        CHECK(out.n.front() == Approx(1.0));
        CHECK(out.surfaceEvents == 0);
        CHECK(out.reason == Termination::LeftBox);
      }
    }
  }
}

TEST_CASE("thin shells: a glass plate down to 1e-6 thick shifts a ray by the textbook amount; a "
          "thin spherical shell keeps the impact parameter", "[stability][surfaces][thin]") {
  const Box box{{-2, -2, -2}, {2, 2, 2}};
  const double n = 1.5, a = 0.5;
  const Vec3 d0(std::sin(a), 0, std::cos(a));
  for (double thick : {1e-2, 1e-4, 1e-6}) {
    for (bool asMesh : {false, true}) {
      INFO((asMesh ? "mesh" : "shape") << " plate " << thick);
      const Shape sh = slab({0, 0, 0}, {1.5, 1.5, thick / 2});
      TriangleMesh mesh;
      if (asMesh) {
        // The same box as 12 triangles, outward winding.
        const Vec3 h = sh.half;
        for (int i = 0; i < 8; ++i)
          mesh.vertices.push_back({(i & 1) ? h.x : -h.x, (i & 2) ? h.y : -h.y, (i & 4) ? h.z : -h.z});
        mesh.triangles = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
                          {2, 6, 7}, {2, 7, 3}, {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}};
        mesh.source = "plate";
        for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
          // Check the winding: the normal points away from the centre.
          const auto& tr = mesh.triangles[t];
          const Vec3 c = (mesh.vertices[tr[0]] + mesh.vertices[tr[1]] + mesh.vertices[tr[2]]) / 3.0;
          REQUIRE(dot(mesh.normal(t), c) > 0);
        }
      }
      const World w = worldOf({std::make_shared<HomogeneousMedium>(1.0),
                               std::make_shared<HomogeneousMedium>(n)},
                              {asMesh ? meshObject(mesh, 1, 0) : shapeObject(sh, 1, 0)}, box, 0.25);
      const Vec3 o = Vec3(0, 0, -1.5) - d0 * 0.0;
      const RayPath p = Tracer(w, box, settings(IntegratorType::Sharma, 0.05)).trace(Seed{o, d0});
      REQUIRE(allFinite(p));
      CHECK(p.reason == Termination::LeftBox);
      CHECK(p.surfaceEvents == 2);
      CHECK(p.mediumMismatches == 0);
      const Vec3 u = p.dir.back();
      CHECK(norm(u - d0) < 1e-13);
      const double b = std::asin(std::sin(a) / n);
      const Vec3 q = p.end.r - o;
      const double shift = norm(q - d0 * dot(q, d0));
      CHECK(shift == Approx(thick * std::sin(a - b) / std::cos(b)).margin(1e-12).epsilon(1e-6));
      CHECK(p.end.L - p.end.s == Approx((n - 1) * thick / std::cos(b)).margin(1e-12).epsilon(1e-6));
    }
  }

  // Concentric spheres R and R + t with glass between, air inside and out: n r sin(phi) is the
  // same along the whole path, so every straight piece has impact parameter b / n_piece.
  for (double t : {1e-3, 1e-5}) {
    INFO("shell " << t);
    const double R = 1;
    const World w = worldOf({std::make_shared<HomogeneousMedium>(1.0),
                             std::make_shared<HomogeneousMedium>(n),
                             std::make_shared<HomogeneousMedium>(1.0)},
                            {shapeObject(sphere({0, 0, 0}, R + t), 1, 0),
                             shapeObject(sphere({0, 0, 0}, R), 2, 1)},
                            box, 0.25);
    for (double b : {0.0, 0.3, 0.9}) {
      const RayPath p = Tracer(w, box, settings(IntegratorType::Sharma, 0.05))
                            .trace(Seed{{b, 0, -1.9}, {0, 0, 1}}, refractAlways);
      REQUIRE(allFinite(p));
      CHECK(p.surfaceEvents == 4);
      CHECK(p.mediumMismatches == 0);
      for (std::size_t k = 0; k + 1 < p.r.size(); ++k)
        CHECK(p.n[k] * impact(p.r[k], p.dir[k]) == Approx(b).margin(1e-9));
      CHECK(impact(p.end.r, p.dir.back()) == Approx(b).margin(1e-9));
    }
  }
}

TEST_CASE("runs of plain steps handed to the medium give the general path's rays bit for bit",
          "[tracer][fastpath]") {
  // Every fixed-step integrator, analytic media with and without regions, a grid, surfaces near
  // and far, limits on steps and propagation: the fast path (Medium::advance) must not change a
  // single bit of any recorded point or counter.
  struct Case {
    const char* name;
    World world;
    Box box;
    std::vector<Seed> seeds;
    double step;
    std::int64_t maxSteps;
    double maxProp;
  };
  std::vector<Case> cases;
  {
    const Box box = fiberBox();
    cases.push_back({"fiber", World{{fiber()}, 0, nullptr}, box,
                     {{{0.2, 0.05, 0}, {0.03, 0.1, 1}}, {{0, 0, 0}, {0.2, 0, 1}}}, 0.02, 100000, 30});
    cases.push_back({"fiber, max steps", World{{fiber()}, 0, nullptr}, box,
                     {{{0.2, 0.05, 0}, {0.03, 0.1, 1}}}, 0.02, 777, INFINITY});
  }
  {
    const Box box{{-2, -2, -2}, {2, 2, 2}};
    auto lens = std::make_shared<LuneburgMedium>(Vec3(), 1.0);
    cases.push_back({"luneburg", World{{lens}, 0, nullptr}, box,
                     {{{-1.9, 0.3, 0}, {1, 0, 0}}, {{-1.9, 0.99, 0.05}, {1, 0, 0}}}, 0.01, 100000, INFINITY});
  }
  {
    // A mirage with an absorbing plane near the turning point and a glass sphere far away.
    const double a = 0.2;
    auto m = std::make_shared<LinearN2Medium>(Vec3(), Vec3(0, a, 0), 1.0);
    const Box box{{-0.1, 0.0, -0.5}, {6, 1, 0.5}};
    std::vector<SceneObject> objs = {
        shapeObject(test::plane({0, 0.44, 0}, {0, 1, 0}), 0, 0, SurfaceKind::Absorber),
        shapeObject(sphere({4.5, 0.7, 0}, 0.2), 1, 0)};
    World w{{m, std::make_shared<HomogeneousMedium>(1.5)}, 0,
            std::make_shared<Geometry>(objs, box, 0.05)};
    cases.push_back({"mirage + surfaces", w, box,
                     {{{0, 0.5, 0}, {std::cos(0.2), -std::sin(0.2), 0}},
                      {{0, 0.5, 0}, {std::cos(0.1), -std::sin(0.1), 0}},
                      {{0, 0.7, 0}, {1, 0, 0}}}, 0.01, 100000, INFINITY});
  }
  {
    // The fiber with a receiving plane at its far end and fine mask cells (0.02 against steps
    // of 0.05): the runs must give way to the general path near and far from the plane alike.
    std::vector<SceneObject> objs = {
        shapeObject(test::plane({0, 0, 9}, {0, 0, 1}), 0, 0, SurfaceKind::Receiver)};
    const Box box{{-1, -1, -0.5}, {1, 1, 10}};
    World w{{fiber()}, 0, std::make_shared<Geometry>(objs, box, 0.02)};
    cases.push_back({"fiber + receiver, fine cells", w, box,
                     {{{0.2, 0.05, 0}, {0.03, 0.1, 1}}, {{0, 0, 0}, {0.2, 0, 1}}}, 0.05, 100000, INFINITY});
    World coarse{{fiber()}, 0, std::make_shared<Geometry>(objs, box, 0.5)};
    cases.push_back({"fiber + receiver, coarse cells", coarse, box,
                     {{{0.2, 0.05, 0}, {0.03, 0.1, 1}}, {{0, 0, 0}, {0.2, 0, 1}}}, 0.02, 100000, INFINITY});
  }
  for (const Case& c : cases) {
    for (IntegratorType type : {IntegratorType::Euler, IntegratorType::RK4, IntegratorType::Sharma,
                                IntegratorType::Symplectic}) {
      INFO(c.name << " " << integratorName(type));
      TraceSettings cfg = settings(type, c.step);
      cfg.maxSteps = c.maxSteps;
      cfg.maxPropagation = c.maxProp;
      TraceSettings slow = cfg;
      slow.fastPath = false;
      // Every chord of a step near a surface queried (no Geometry::mayTouch): the same paths.
      TraceSettings everyChord = slow;
      everyChord.chordGating = false;
      for (const Seed& seed : c.seeds)
        for (const TraceSettings* other : {&slow, &everyChord}) {
          const RayPath a = Tracer(c.world, c.box, cfg).trace(seed);
          const RayPath b = Tracer(c.world, c.box, *other).trace(seed);
          REQUIRE(a.r.size() == b.r.size());
          bool same = true;
          for (std::size_t k = 0; k < a.r.size(); ++k)
            same = same && a.r[k].x == b.r[k].x && a.r[k].y == b.r[k].y && a.r[k].z == b.r[k].z &&
                   a.dir[k].x == b.dir[k].x && a.n[k] == b.n[k] && a.L[k] == b.L[k] &&
                   a.s[k] == b.s[k] && a.t[k] == b.t[k] && a.event[k] == b.event[k];
          CHECK(same);
          CHECK(a.reason == b.reason);
          CHECK(a.steps == b.steps);
          CHECK(a.straightSegments == b.straightSegments);
          CHECK(a.surfaceEvents == b.surfaceEvents);
          // The step that ends a run is handed on, not computed again.
          CHECK(a.evaluations == b.evaluations);
        }
    }
  }
}

TEST_CASE("fast path: the end state alone is the recorded path's end, for every integrator", "[surfaces][fastpath]") {
  // Runs without recording take another instantiation of the run loop (no callback per step):
  // the end state, counts and evaluations must be those of the recorded run and of the general
  // path, bit for bit.
  std::vector<SceneObject> objs = {
      shapeObject(test::plane({0, 0, 9}, {0, 0, 1}), 0, 0, SurfaceKind::Receiver)};
  const Box box{{-1, -1, -0.5}, {1, 1, 10}};
  const World w{{fiber()}, 0, std::make_shared<Geometry>(objs, box, 0.1)};
  const World bare{{fiber()}, 0, nullptr};
  const Seed seed{{0.2, 0.05, 0}, {0.03, 0.1, 1}};
  for (const World* world : {&w, &bare})
    for (IntegratorType type : {IntegratorType::Euler, IntegratorType::RK4, IntegratorType::Sharma,
                                IntegratorType::Symplectic}) {
      INFO(integratorName(type) << (world == &w ? " with the plane" : " without surfaces"));
      TraceSettings rec = settings(type, 0.05), end = rec, slow = rec;
      end.record = false;
      slow.record = false;
      slow.fastPath = false;
      const RayPath a = Tracer(*world, box, rec).trace(seed);
      const RayPath b = Tracer(*world, box, end).trace(seed);
      const RayPath c = Tracer(*world, box, slow).trace(seed);
      CHECK(b.r.empty());
      CHECK(b.runSteps > b.steps / 2);
      for (const RayPath* p : {&b, &c}) {
        CHECK(p->end.r.x == a.end.r.x);
        CHECK(p->end.r.y == a.end.r.y);
        CHECK(p->end.r.z == a.end.r.z);
        CHECK(p->end.T.x == a.end.T.x);
        CHECK(p->end.L == a.end.L);
        CHECK(p->end.s == a.end.s);
        CHECK(p->end.t == a.end.t);
        CHECK(p->endIndex == a.endIndex);
        CHECK(p->reason == a.reason);
        CHECK(p->steps == a.steps);
        CHECK(p->evaluations == a.evaluations);
      }
      CHECK(b.runSteps == a.runSteps);
    }
}

TEST_CASE("parabolic fiber: the formula about z equals the general one about another axis", "[fastpath]") {
  // About the z axis the medium skips the projection onto the axis; about the x axis it makes
  // it, and there it is exact too (d - A (d.A) = (0, d.y, d.z)). The same ray with its
  // coordinates turned (x, y, z) -> (z, x, y) must then give the same numbers, bit for bit.
  const double n0 = 1.5, g = 0.512076;
  auto alongZ = std::make_shared<ParabolicMedium>(n0, g, Vec3(), Vec3(0, 0, 1));
  auto alongX = std::make_shared<ParabolicMedium>(n0, g, Vec3(), Vec3(1, 0, 0));
  auto turn = [](const Vec3& v) { return Vec3(v.z, v.x, v.y); };
  // A box of equal sides, so that its size (the tolerances' scale) is the same number turned.
  const Box boxZ{{-12.5, -12.5, 0}, {12.5, 12.5, 25}}, boxX{turn(boxZ.lo), turn(boxZ.hi)};
  for (IntegratorType type : {IntegratorType::Sharma, IntegratorType::RK4, IntegratorType::Adaptive}) {
    INFO(integratorName(type));
    const TraceSettings cfg = settings(type, 0.1);
    const Seed sz{{0.2, 0.05, 0}, {0.03, 0.1, 1}};
    const Seed sx{turn(sz.origin), turn(sz.direction)};
    const RayPath a = Tracer(alongZ, boxZ, cfg).trace(sz);
    const RayPath b = Tracer(alongX, boxX, cfg).trace(sx);
    REQUIRE(a.r.size() == b.r.size());
    REQUIRE(a.r.size() > 100);
    bool same = true;
    for (std::size_t k = 0; k < a.r.size(); ++k) {
      const Vec3 q = turn(a.r[k]);
      same = same && q.x == b.r[k].x && q.y == b.r[k].y && q.z == b.r[k].z && a.n[k] == b.n[k] &&
             a.L[k] == b.L[k] && a.s[k] == b.s[k];
    }
    CHECK(same);
    CHECK(a.evaluations == b.evaluations);
    CHECK(a.reason == Termination::LeftBox);
  }
}

TEST_CASE("fast path: runs go on near surfaces until the surface is reachable", "[surfaces][fastpath]") {
  // The fiber with a receiving plane at its far end, mask cells of 0.1 against steps of 0.1:
  // a box of 8^3 cells around the ray holds too few steps for a run, so only the clearance field
  // lets runs go on; the paths, counts and evaluations must be those of the general path.
  std::vector<SceneObject> objs = {
      shapeObject(test::plane({0, 0, 9}, {0, 0, 1}), 0, 0, SurfaceKind::Receiver)};
  const Box box{{-1, -1, -0.5}, {1, 1, 10}};
  World w{{fiber()}, 0, std::make_shared<Geometry>(objs, box, 0.1)};
  const Seed seed{{0.2, 0.05, 0}, {0.03, 0.1, 1}};
  TraceSettings cfg = settings(IntegratorType::Sharma, 0.1);
  TraceSettings eight = cfg, slow = cfg;
  eight.clearance = false;
  slow.fastPath = false;
  const RayPath a = Tracer(w, box, cfg).trace(seed);
  const RayPath b = Tracer(w, box, slow).trace(seed);
  const RayPath c = Tracer(w, box, eight).trace(seed);
  CHECK(a.reason == Termination::HitReceiver);
  REQUIRE(a.r.size() == b.r.size());
  for (std::size_t k = 0; k < a.r.size(); ++k) {
    CHECK(a.r[k].x == b.r[k].x);
    CHECK(a.r[k].y == b.r[k].y);
    CHECK(a.r[k].z == b.r[k].z);
    CHECK(a.L[k] == b.L[k]);
  }
  CHECK(a.steps == b.steps);
  CHECK(a.evaluations == b.evaluations);
  CHECK(b.runSteps == 0);
  // The plane's cells are 9 / 0.1 = 90 cells from the seed's: all but the steps of the last
  // cell or so before the plane (and the landing) are run steps; with 8^3 cells, none are.
  CHECK(a.runSteps >= a.steps - 8);
  CHECK(c.runSteps == 0);
  CHECK(c.steps == a.steps);
}

TEST_CASE("clearance: each cell holds its Chebyshev distance to the nearest surface cell",
          "[surfaces][fastpath]") {
  // A sphere, a cylinder and a plane in a box of 24 x 20 x 28 cells (the grid's edge cut
  // through them): every cell's distance in cells (capped at 255), against the least
  // max(|dx|, |dy|, |dz|) to a surface cell found by trying them all; built on one thread and on
  // two, the same field.
  const double cell = 0.1;
  const Box box{{-1.2, -1.0, -1.4}, {1.15, 0.95, 1.35}};
  Shape cyl;
  cyl.type = ShapeType::Cylinder;
  cyl.center = Vec3(-0.5, 0.2, 0.3);
  cyl.axis = normalize(Vec3(0.3, 0.1, 1));
  cyl.radius = 0.25;
  cyl.length = 0.8;
  const Geometry g({shapeObject(sphere({0.6, -0.4, -0.7}, 0.3), 1, 0), shapeObject(cyl, 1, 0),
                    shapeObject(plane({0, 0, 1.2}, {0, 0, 1}), 0, 0, SurfaceKind::Receiver)},
                   box, cell);
  tbb::task_arena one(1), two(2);
  std::unique_ptr<Clearance> a, b;
  one.execute([&] { a = std::make_unique<Clearance>(g, box); });
  two.execute([&] { b = std::make_unique<Clearance>(g, box); });
  REQUIRE(!a->empty());
  std::vector<std::array<int, 3>> surface, all;
  auto centre = [&](int i, int j, int k) {
    return Vec3((std::floor(box.lo.x / cell) + i + 0.5) * cell, (std::floor(box.lo.y / cell) + j + 0.5) * cell,
                (std::floor(box.lo.z / cell) + k + 0.5) * cell);
  };
  const int nx = int(std::floor(box.hi.x / cell) - std::floor(box.lo.x / cell)) + 1;
  const int ny = int(std::floor(box.hi.y / cell) - std::floor(box.lo.y / cell)) + 1;
  const int nz = int(std::floor(box.hi.z / cell) - std::floor(box.lo.z / cell)) + 1;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        all.push_back({i, j, k});
        if (a->cells(centre(i, j, k)) == 0) surface.push_back({i, j, k});
      }
  REQUIRE(surface.size() > 100);
  REQUIRE(surface.size() < all.size() / 2);
  int far = 0;
  for (const auto& c : all) {
    int d = 255;
    for (const auto& q : surface)
      d = std::min(d, std::max({std::abs(c[0] - q[0]), std::abs(c[1] - q[1]), std::abs(c[2] - q[2])}));
    const Vec3 p = centre(c[0], c[1], c[2]);
    REQUIRE(a->cells(p) == d);
    REQUIRE(b->cells(p) == d);
    far += d >= 5;
  }
  CHECK(far > 100);
}

TEST_CASE("clearance: the free box around a point holds no surface", "[surfaces][fastpath]") {
  // A sphere of radius 0.2 off centre in a 2^3 box, mask cells of 0.05. The free box of any
  // point must not meet the sphere (checked against the closed form: the sphere meets a box iff
  // the nearest point of the box is within R of the centre and the farthest beyond R), and it
  // must reach from a far corner to near the sphere's cells.
  const Vec3 c(0.3, 0, 0);
  const double R = 0.2, cell = 0.05;
  const Box box{{-1, -1, -1}, {1, 1, 1}};
  const Geometry g({shapeObject(sphere(c, R), 1, 0)}, box, cell);
  const Clearance cl(g, box);
  REQUIRE(!cl.empty());
  int free = 0;
  for (int i = 0; i < 20000; ++i) {
    CounterRng rng(5, i);
    const Vec3 p(2 * rng.uniform() - 1, 2 * rng.uniform() - 1, 2 * rng.uniform() - 1);
    Box f;
    if (!cl.freeBox(p, f)) {
      CHECK(cl.cells(p) == 0);
      continue;
    }
    ++free;
    CHECK(f.lo.x <= p.x);
    CHECK(p.x <= f.hi.x);
    double dmin = 0, dmax = 0;
    for (int k = 0; k < 3; ++k) {
      const double lo = f.lo[k] - c[k], hi = f.hi[k] - c[k];
      const double near = lo > 0 ? lo : hi < 0 ? -hi : 0.0;
      const double far = std::fmax(std::fabs(lo), std::fabs(hi));
      dmin += near * near;
      dmax += far * far;
    }
    const bool meets = std::sqrt(dmin) <= R && std::sqrt(dmax) >= R;
    CHECK_FALSE(meets);
  }
  CHECK(free > 15000);
  Box f;
  REQUIRE(cl.freeBox({-0.95, -0.95, -0.95}, f));
  CHECK(f.hi.x >= c.x - R - 3 * cell);
  CHECK(f.lo.x <= -1 + 1e-9 + cell);
}
