// A ray that leaves one face of a closed object must meet the next face however close it is
// (the landing tolerance must not hide it). The case: a rod whose side wall totally reflects the ray a distance d before its
// end face. For every d from 1e-9 to one step, for straight segments (a homogeneous rod) and
// curved steps of every integrator (the parabolic GRIN rod), for an analytic cylinder and box
// and for their meshes, the ray must be totally reflected, then refracted at the end face where
// the closed form puts the crossing, leave into air (n = 1) along Snell's direction and reach a
// receiver on the straight line from there, with no surface met from an unexpected side.
#include <catch2/catch.hpp>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "geometry_helpers.h"
#include "grin/exact.h"
#include "grin/geometry/mesh.h"
#include "helpers.h"
#include "stability.h"

using namespace grin;
using namespace grin::test;
using grin::stability::kIntegrators;

namespace {

constexpr double kStep = 0.01;
constexpr int kSegments = 64;

enum class Rod { Cylinder, Box };

/// A closed box mesh (12 triangles, outward winding) from lo to hi.
TriangleMesh boxMesh(const Vec3& lo, const Vec3& hi) {
  TriangleMesh m;
  m.source = "box";
  for (int k = 0; k < 8; ++k)
    m.vertices.push_back({k & 1 ? hi.x : lo.x, k & 2 ? hi.y : lo.y, k & 4 ? hi.z : lo.z});
  // Each face as a quad (a, b, c, d) counter-clockwise seen from outside.
  const std::uint32_t q[6][4] = {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4},
                                 {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}};
  for (const auto& f : q) {
    m.triangles.push_back({f[0], f[1], f[2]});
    m.triangles.push_back({f[0], f[2], f[3]});
  }
  return m;
}

/// The rod from z = bottom to z = top: radius (or half width) 0.5 about the z axis.
SceneObject rodObject(Rod rod, bool mesh, double bottom, double top) {
  const double R = 0.5, L = top - bottom;
  const Vec3 c(0, 0, 0.5 * (top + bottom));
  if (rod == Rod::Cylinder) {
    if (mesh) return meshObject(makeCylinderMesh(c, {0, 0, 1}, R, L, kSegments), 1, 0);
    Shape s;
    s.type = ShapeType::Cylinder;
    s.center = c;
    s.axis = {0, 0, 1};
    s.radius = R;
    s.length = L;
    return shapeObject(s, 1, 0);
  }
  if (mesh) return meshObject(boxMesh({-R, -R, bottom}, {R, R, top}), 1, 0);
  return shapeObject(slab(c, {R, R, 0.5 * L}), 1, 0);
}

/// The direction in the xy plane, from the axis, to the middle of a wall face: for the cylinder
/// mesh the middle of facet 3 * kSegments / 4 (its outward normal; vertex j lies at angle
/// 2 pi j / kSegments of (-sin, cos)), for the others +x. And the wall's distance from the axis.
void wall(Rod rod, bool mesh, Vec3& e, double& Rw) {
  e = {1, 0, 0};
  Rw = 0.5;
  if (rod == Rod::Cylinder && mesh) {
    const double ph = kPi * (2 * (3 * kSegments / 4 - 1) + 1) / kSegments;  // between j and j + 1
    e = {-std::sin(ph), std::cos(ph), 0};
    Rw = 0.5 * std::cos(kPi / kSegments);
  }
}

struct Events {
  std::vector<std::size_t> at;  // indices of recorded points with a surface event
};
Events eventsOf(const RayPath& p) {
  Events e;
  for (std::size_t i = 0; i < p.event.size(); ++i)
    if (p.event[i] != 0) e.at.push_back(i);
  return e;
}

/// Snell's law at a plane with unit normal nz (facing the incoming unit direction d's side).
Vec3 snell(const Vec3& d, const Vec3& nz, double n1, double n2) {
  const double ci = -dot(d, nz), r = n1 / n2;
  const double ct = std::sqrt(1 - r * r * (1 - ci * ci));
  return d * r + nz * (r * ci - ct);
}

}  // namespace

TEST_CASE("a ray totally reflected a distance d before a rod end face crosses that face, for "
          "every d, straight and curved, shapes and meshes", "[faces][surfaces][rod]") {
  const double n0 = kN0, g = fiberG(), w = n0 * g;
  auto air = std::make_shared<HomogeneousMedium>(1.0);
  const std::vector<double> gaps = {1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 0.5 * kStep, kStep};
  for (Rod rod : {Rod::Cylinder, Rod::Box}) {
    for (bool mesh : {false, true}) {
      Vec3 e;
      double Rw;
      wall(rod, mesh, e, Rw);
      // Straight segments (homogeneous n = 1.5: 75 degrees on the wall, past the critical 41.8)
      // and every integrator through the parabolic rod (amplitude 0.7: 75 degrees at the wall,
      // past its critical 43.6). The closed-form wall hit is at z = 1.
      struct Case {
        bool graded;
        IntegratorType type;
      };
      std::vector<Case> cases = {{false, IntegratorType::Sharma}};
      for (IntegratorType t : kIntegrators) cases.push_back({true, t});
      for (const Case& cs : cases) {
        MediumPtr core = cs.graded ? MediumPtr(fiber()) : MediumPtr(std::make_shared<HomogeneousMedium>(1.5));
        Seed seed;
        if (cs.graded) {
          const double A = 0.7, Tx = A * w, Tz = std::sqrt(n0 * n0 - Tx * Tx);
          const double t1 = std::asin(Rw / A) / w;
          seed = Seed{{0, 0, 1 - Tz * t1}, e * Tx + Vec3(0, 0, Tz)};
        } else {
          const double th = 75 * kPi / 180;
          seed = Seed{{0, 0, 1 - Rw * std::tan(th)}, e * std::cos(th) + Vec3(0, 0, std::sin(th))};
        }
        const double bottom = seed.origin.z - 0.5;
        TraceSettings cfg;
        cfg.integrator = cs.type;
        cfg.step = kStep;
        cfg.tolerance = 1e-10;
        // Adaptive steps no longer than a fixed one: a longer step near the surfaces would be cut
        // where the mask has surface cells, and the mask moves with the end face, so the path
        // to the wall would differ between the two traces by more than the smallest gap.
        cfg.maxStep = kStep;
        auto traceWithTop = [&](double top) {
          const Box box{{-1, -1, bottom - 0.5}, {1, 1, top + 1.5}};
          std::vector<SceneObject> objs = {rodObject(rod, mesh, bottom, top),
                                           shapeObject(plane({0, 0, top + 1}, {0, 0, 1}), 0, 0,
                                                       SurfaceKind::Receiver)};
          World wd{{air, core}, 0, std::make_shared<Geometry>(std::move(objs), box, 0.05)};
          return Tracer(wd, box, cfg).trace(seed);
        };
        // Where this route puts the reflection (the end face far away): then the end face is
        // placed d beyond it, so that d is exact for every integrator.
        const RayPath far = traceWithTop(3.0);
        const Events ef = eventsOf(far);
        REQUIRE(!ef.at.empty());
        REQUIRE(far.event[ef.at[0]] == int(SurfaceEvent::TotalInternalReflection));
        const Vec3 P1 = far.r[ef.at[0]];
        CHECK(std::fabs(P1.z - 1) < (cs.type == IntegratorType::Euler ? 0.05 : 1e-6));
        for (double d : gaps) {
          INFO((rod == Rod::Cylinder ? "cylinder" : "box") << (mesh ? " mesh" : " shape")
               << (cs.graded ? std::string(" graded ") + integratorName(cs.type) : std::string(" straight"))
               << " gap " << d);
          const double top = P1.z + d;
          const RayPath p = traceWithTop(top);
          const Events ev = eventsOf(p);
          std::string trail;  // the events met, for the message
          for (std::size_t i : ev.at) trail += " " + std::to_string(p.event[i]);
          INFO("events" << trail);
          CHECK(p.mediumMismatches == 0);
          REQUIRE(ev.at.size() == 3);
          CHECK(p.reason == Termination::HitReceiver);
          // 1. The same total reflection.
          const std::size_t i1 = ev.at[0], i2 = ev.at[1], i3 = ev.at[2];
          CHECK(p.event[i1] == int(SurfaceEvent::TotalInternalReflection));
          // (to the landing tolerance: the moved cap changes the cylinder's rounding)
          CHECK(norm(p.r[i1] - P1) < 1e-10);
          // 2. The end face, where the closed form from the reflected state puts it.
          REQUIRE(p.event[i2] == int(SurfaceEvent::Refracted));
          const Vec3 Q = p.r[i2];
          CHECK(std::fabs(Q.z - top) < 1e-10);
          // The reflected state: the point after the TIR point holds the new direction.
          const Vec3 T1 = p.dir[i1 + 1] * p.n[i1 + 1];
          Vec3 Qc, dIn;
          double nQ;
          if (cs.graded) {
            RayState s1;
            s1.r = p.r[i1];
            s1.T = T1;
            const RayState sq = exact::parabolic(n0, g, s1, (top - s1.r.z) / T1.z);
            Qc = sq.r;
            dIn = normalize(sq.T);
            nQ = norm(sq.T);
          } else {
            Qc = p.r[i1] + T1 * ((top - p.r[i1].z) / T1.z);
            dIn = normalize(T1);
            nQ = 1.5;
          }
          const double tol = cs.type == IntegratorType::Euler ? 1e-4 : 1e-8;
          CHECK(norm(Q - Qc) < tol);
          // 3. Into air along Snell's direction, then straight to the receiver.
          const Vec3 dOut = snell(dIn, {0, 0, -1}, nQ, 1.0);  // the normal facing the ray
          CHECK(norm(p.dir[i2 + 1] - dOut) < tol);
          CHECK(p.n[i2 + 1] == 1.0);
          for (std::size_t k = i2 + 1; k <= i3; ++k) CHECK(p.n[k] == 1.0);
          REQUIRE(p.event[i3] == int(SurfaceEvent::Received));
          const Vec3 R3 = Q + p.dir[i2 + 1] * (1.0 / p.dir[i2 + 1].z);
          CHECK(norm(p.r[i3] - R3) < 1e-9);
        }
      }
    }
  }
}

TEST_CASE("each face of a shape has a level of its own, zero on it, and the face hit is reported",
          "[faces][shapes]") {
  Shape c;
  c.type = ShapeType::Cylinder;
  c.radius = 0.5;
  c.length = 2;
  double t;
  Vec3 n;
  int face;
  REQUIRE(c.intersect({0.1, 0, 0}, {0, 0, 1}, 0, 10, t, n, face));  // from inside: the top cap
  CHECK(face == 2);
  CHECK(c.faceLevel(2, {0.1, 0, 1}) == Approx(0).margin(1e-15));
  CHECK(c.faceLevel(2, {0.1, 0, 0.5}) == Approx(-0.5));
  REQUIRE(c.intersect({0.1, 0, 0}, {0, 0, -1}, 0, 10, t, n, face));
  CHECK(face == 1);
  REQUIRE(c.intersect({0, 0, 0.9}, {1, 0, 0}, 0, 10, t, n, face));  // the side, near the rim
  CHECK(face == 0);
  // Near the rim the side's level is that of the infinite cylinder, not of the closed shape.
  CHECK(c.faceLevel(0, {0.5, 0, 0.999}) == Approx(0).margin(1e-15));
  CHECK(c.faceLevel(2, {0.5, 0, 0.999}) == Approx(-0.001));
  Shape b = slab({0, 0, 0}, {1, 2, 3});
  for (int i = 0; i < 3; ++i)
    for (double s : {-1.0, 1.0}) {
      Vec3 dir;
      dir[i] = s;
      REQUIRE(b.intersect({0.1, 0.2, 0.3}, dir, 0, 10, t, n, face));
      CHECK(face == 2 * i + (s > 0 ? 1 : 0));
      CHECK(n[i] == s);
      CHECK(b.faceLevel(face, Vec3(0.1, 0.2, 0.3) + dir * t) == Approx(0).margin(1e-15));
    }
}

TEST_CASE("a surface that is also where the medium's formula ends (a Luneburg lens in its sphere) "
          "is crossed on the way out, and the beam focuses on the far pole", "[faces][surfaces]") {
  // The medium's own region boundary (|r - c| = R) lands a step exactly on the sphere, at level
  // 0: the surface search must still take that as the crossing (it once left the ray inside the
  // lens, meeting the floor from the lens's side: 181 of 20 000 rays of luneburg_camera.json).
  const Vec3 c(0, 0, 0.301);
  const double R = 0.3;
  auto air = std::make_shared<HomogeneousMedium>(1.0);
  auto lens = std::make_shared<LuneburgMedium>(c, R);
  Shape s;
  s.type = ShapeType::Sphere;
  s.center = c;
  s.radius = R;
  const Box box{{-1, -1.5, -0.5}, {1, 1.5, 1}};
  std::vector<SceneObject> objs = {shapeObject(s, 1, 0)};
  const World w{{air, lens}, 0, std::make_shared<Geometry>(std::move(objs), box, 0.03)};
  for (IntegratorType type : kIntegrators) {
    TraceSettings cfg;
    cfg.integrator = type;
    cfg.step = 0.002;
    cfg.tolerance = 1e-10;
    const Tracer tracer(w, box, cfg);
    for (double b : {0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.28}) {
      for (double phi : {0.3, 2.0, 4.0}) {
        INFO(integratorName(type) << " impact " << b << " phi " << phi);
        const Vec3 off(b * std::cos(phi), 0, b * std::sin(phi));
        const RayPath p = tracer.trace(Seed{c + off + Vec3(0, -1, 0), {0, 1, 0}});
        CHECK(p.mediumMismatches == 0);
        CHECK(p.endMedium == 0);
        CHECK(p.surfaceEvents == 2);
        // The exit (the second event) at the far pole: the Luneburg lens's focus.
        std::vector<Vec3> at;
        for (std::size_t i = 0; i < p.event.size(); ++i)
          if (p.event[i] != 0) at.push_back(p.r[i]);
        REQUIRE(at.size() == 2);
        const double tol = type == IntegratorType::Euler ? 2e-2 : 1e-6;
        CHECK(norm(at[1] - (c + Vec3(0, R, 0))) < tol);
      }
    }
  }
}

TEST_CASE("a ray across faces that several objects share makes one refraction, from the medium "
          "before them to the medium after, to Snell's closed form", "[faces][surfaces][shared]") {
  // Media: 0 air (n 1), 1 glass (1.5), 2 dense (1.7 or 2).
  auto air = std::make_shared<HomogeneousMedium>(1.0);
  struct Layer {
    double z, n;  // a plane z = const crossed by the ray, and the index beyond it
  };
  struct Case {
    const char* name;
    std::vector<SceneObject> objects;
    double nDense;
    std::vector<Layer> layers;  // along the ray, the receiver at the last z
    Vec3 origin;
  };
  auto cylinderShape = [](double R) {
    Shape s;
    s.type = ShapeType::Cylinder;
    s.center = {0, 0, 0};
    s.axis = {0, 0, 1};
    s.radius = R;
    s.length = 1;
    return s;
  };
  // Touching boxes along z: A [-1, 0] glass, B [0, 1] dense; a ray along +z crosses
  // air | A | B | air: the face z = 0 is A's top and B's bottom (one leaves, one enters).
  auto boxA = [&](bool mesh) {
    return mesh ? meshObject(boxMesh({-1, -1, -1}, {1, 1, 0}), 1, 0) : shapeObject(slab({0, 0, -0.5}, {1, 1, 0.5}), 1, 0);
  };
  auto boxB = [&](bool mesh) {
    return mesh ? meshObject(boxMesh({-1, -1, 0}, {1, 1, 1}), 2, 0) : shapeObject(slab({0, 0, 0.5}, {1, 1, 0.5}), 2, 0);
  };
  // Concentric cylinders of one length (flush caps): inner dense (r 0.3) inside outer glass
  // (r 0.6); a ray near the axis goes air | dense | air, each cap pair one event.
  auto cyl = [&](bool mesh, double R, int in, int out) {
    return mesh ? meshObject(makeCylinderMesh({0, 0, 0}, {0, 0, 1}, R, 1, kSegments), in, out)
                : shapeObject(cylinderShape(R), in, out);
  };
  std::vector<Case> cases;
  for (int k = 0; k < 4; ++k) {
    const bool ma = k & 1, mb = k & 2;
    cases.push_back({"touching boxes", {boxA(ma), boxB(mb)}, 1.7,
                     {{-1, 1.5}, {0, 1.7}, {1, 1.0}, {1.5, 1.0}}, {0.05, 0.1, -1.5}});
    cases.push_back({"flush cylinders", {cyl(ma, 0.6, 1, 0), cyl(mb, 0.3, 2, 1)}, 2.0,
                     {{-0.5, 2.0}, {0.5, 1.0}, {1.5, 1.0}}, {0.05, 0.1, -1.5}});
  }
  const Vec3 d0 = normalize(Vec3(0.08, -0.05, 1));
  for (ShapeSearch search : {ShapeSearch::Hierarchy, ShapeSearch::Brute}) {
    for (std::size_t c = 0; c < cases.size(); ++c) {
      Case cs = cases[c];
      INFO(cs.name << " " << c / 2 << (search == ShapeSearch::Brute ? " brute" : " hierarchy"));
      auto glass = std::make_shared<HomogeneousMedium>(1.5);
      auto dense = std::make_shared<HomogeneousMedium>(cs.nDense);
      std::vector<SceneObject> objs = cs.objects;
      objs.push_back(shapeObject(plane({0, 0, cs.layers.back().z}, {0, 0, 1}), 0, 0, SurfaceKind::Receiver));
      const Box box{{-2, -2, -2}, {2, 2, 2}};
      World wd{{air, glass, dense}, 0, std::make_shared<Geometry>(std::move(objs), box, 0.05, search)};
      TraceSettings cfg;
      const RayPath p = Tracer(wd, box, cfg).trace(Seed{cs.origin, d0});
      CHECK(p.mediumMismatches == 0);
      CHECK(p.reason == Termination::HitReceiver);
      const Events ev = eventsOf(p);
      REQUIRE(ev.at.size() == cs.layers.size());
      // The closed form: straight lines between the planes, Snell's law at each.
      Vec3 r = cs.origin, d = d0;
      double n = 1.0;
      for (std::size_t i = 0; i < cs.layers.size(); ++i) {
        const Layer& L = cs.layers[i];
        r = r + d * ((L.z - r.z) / d.z);
        const std::size_t at = ev.at[i];
        CHECK(norm(p.r[at] - r) < 1e-12);
        if (i + 1 == cs.layers.size()) {
          CHECK(p.event[at] == int(SurfaceEvent::Received));
          break;
        }
        CHECK(p.event[at] == int(SurfaceEvent::Refracted));
        d = snell(d, {0, 0, -1}, n, L.n);
        n = L.n;
        CHECK(norm(p.dir[at + 1] - d) < 1e-14);
        CHECK(p.n[at + 1] == n);
      }
    }
  }
}
