// The analytic shapes in a hierarchy of their boxes (ShapeSearch::Hierarchy) give, for any
// segment and any point, exactly what trying every shape in object order gives
// (ShapeSearch::Brute): the same first crossing (u, point, normal, object, face) bit for bit, the
// same medium at a point, and the same photon image of the stepped fiber, bit for bit.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "geometry_helpers.h"
#include "grin/geometry/geometry.h"
#include "grin/geometry/optics.h"
#include "grin/geometry/shape_bvh.h"
#include "grin/light/photon_tracer.h"
#include "grin/random.h"
#include "grin/scene.h"

using namespace grin;
using namespace grin::test;

namespace {

bool same(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
bool same(const Vec3& a, const Vec3& b) { return same(a.x, b.x) && same(a.y, b.y) && same(a.z, b.z); }

Shape cylinder(const Vec3& c, const Vec3& axis, double r, double len) {
  Shape s;
  s.type = ShapeType::Cylinder;
  s.center = c;
  s.axis = normalize(axis);
  s.radius = r;
  s.length = len;
  return s;
}

Shape disk(const Vec3& c, const Vec3& n, double r) {
  Shape s;
  s.type = ShapeType::Disk;
  s.center = c;
  s.axis = normalize(n);
  s.radius = r;
  return s;
}

Vec3 randomUnit(CounterRng& rng) {
  const double z = 2 * rng.uniform() - 1, phi = 2 * kPi * rng.uniform();
  const double s = std::sqrt(std::fmax(0.0, 1 - z * z));
  return {s * std::cos(phi), s * std::sin(phi), z};
}

/// Nested shapes: concentric cylinders (a stepped fiber), concentric spheres, boxes inside
/// boxes, coincident surfaces (the same sphere twice, boxes sharing a face: ties), disks and a
/// plane; then `extra` random shapes of every kind over the box, overlapping as they fall.
std::vector<SceneObject> nestedScene(int extra, std::uint64_t seed) {
  std::vector<SceneObject> o;
  for (int k = 0; k < 10; ++k)
    o.push_back(shapeObject(cylinder({0, 0, 0}, {0, 0, 1}, 0.1 + 0.04 * k, 4 + 0.002 * k), k + 1, k + 2));
  if (extra == -1) {  // the shells, a disk and a plane: few enough to be tried in turn
    o.push_back(shapeObject(disk({0, 0, 2.5}, {0, 0, 1}, 1.0), 0, 0, SurfaceKind::Receiver));
    o.push_back(shapeObject(plane({0, 0, -3}, {0, 0, 1}), 0, 0, SurfaceKind::Receiver));
    return o;
  }
  if (extra == -2) {  // few shapes again, some of which do not nest cleanly
    o.resize(3);      // three shells (the innermost first)
    for (int k = 0; k < 5; ++k) o.push_back(shapeObject(sphere({2, 2, 2}, 0.2 + 0.15 * k), 1, 2));
    o.push_back(shapeObject(sphere({2, 2, 2}, 0.5), 3, 1));  // coincides with an earlier one
    o.push_back(shapeObject(slab({-2, 2, 0}, {1, 1, 1}), 1, 0));
    o.push_back(shapeObject(slab({-2, 2, 0.5}, {0.5, 0.5, 0.5}), 2, 1));  // shares the top face
    o.push_back(shapeObject(slab({-2.2, 2, -0.4}, {0.3, 0.3, 0.3}), 2, 1));  // inside the first
    o.push_back(shapeObject(sphere({-2.2, 2, -0.4}, 0.2), 3, 2));           // inside that
    o.push_back(shapeObject(disk({-2, 2, 0.7}, {0, 1, 0}, 0.1), 0, 0, SurfaceKind::Mirror));  // inside a box
    o.push_back(shapeObject(disk({1, -2, 1}, {1, 1, 0}, 0.7), 0, 0, SurfaceKind::Mirror));
    o.push_back(shapeObject(plane({0, 0, -3}, {0, 0, 1}), 0, 0, SurfaceKind::Receiver));
    o.push_back(shapeObject(plane({0, 0, 0.3}, {0, 0, 1}), 0, 0, SurfaceKind::Receiver));  // cuts the shells
    return o;
  }
  for (int k = 0; k < 5; ++k) o.push_back(shapeObject(sphere({2, 2, 2}, 0.2 + 0.15 * k), 1, 2));
  o.push_back(shapeObject(sphere({2, 2, 2}, 0.5), 3, 1));  // coincides with an earlier one
  o.push_back(shapeObject(slab({-2, 2, 0}, {1, 1, 1}), 1, 0));
  o.push_back(shapeObject(slab({-2, 2, 0.5}, {0.5, 0.5, 0.5}), 2, 1));  // shares the top face
  o.push_back(shapeObject(slab({-2, 2, 0}, {1, 1, 1}), 3, 0));          // the same box again
  o.push_back(shapeObject(disk({0, 0, 2.5}, {0, 0, 1}, 1.0), 0, 0, SurfaceKind::Receiver));
  o.push_back(shapeObject(disk({1, -2, 1}, {1, 1, 0}, 0.7), 0, 0, SurfaceKind::Mirror));
  o.push_back(shapeObject(plane({0, 0, -3}, {0, 0, 1}), 0, 0, SurfaceKind::Receiver));
  CounterRng rng(seed, 0);
  for (int i = 0; i < extra; ++i) {
    const Vec3 c(-4 + 8 * rng.uniform(), -4 + 8 * rng.uniform(), -4 + 8 * rng.uniform());
    const double r = 0.02 + 0.3 * rng.uniform() * rng.uniform();
    Shape s;
    switch (i % 4) {
      case 0: s = sphere(c, r); break;
      case 1: s = cylinder(c, randomUnit(rng), r, 4 * r * rng.uniform() + 0.01); break;
      case 2: s = slab(c, {r, r * (0.2 + rng.uniform()), r * (0.2 + rng.uniform())}); break;
      default: s = disk(c, randomUnit(rng), r); break;
    }
    o.push_back(shapeObject(s, 1 + i % 7, 0));
  }
  return o;
}

void requireSameHit(bool fa, const SurfaceHit& a, bool fb, const SurfaceHit& b) {
  REQUIRE(fa == fb);
  if (!fa) return;
  REQUIRE(same(a.u, b.u));
  REQUIRE(same(a.point, b.point));
  REQUIRE(same(a.normal, b.normal));
  REQUIRE(a.object == b.object);
  REQUIRE(a.prim == b.prim);
}

}  // namespace

TEST_CASE("the shape hierarchy visits every box a segment meets, nearest first", "[shapes][bvh]") {
  // Unit boxes on a line along x; a segment along x from the left meets them in order.
  std::vector<ShapeBvh::Item> items;
  for (int i = 0; i < 100; ++i) items.push_back({i, Box{{3.0 * i, 0, 0}, {3.0 * i + 1, 1, 1}}});
  const ShapeBvh bvh(items);
  REQUIRE(bvh.size() == 100);
  std::vector<int> seen;
  double uMax = 1;
  bvh.segment({-1, 0.5, 0.5}, {400, 0, 0}, uMax, [&](int id, double&) { seen.push_back(id); });
  REQUIRE(seen.size() == 100);
  for (int i = 0; i < 100; ++i) CHECK(seen[i] == i);
  // A hit in box 10 prunes every box beyond it (but its partner in a leaf of two).
  seen.clear();
  uMax = 1;
  bvh.segment({-1, 0.5, 0.5}, {400, 0, 0}, uMax, [&](int id, double& u) {
    seen.push_back(id);
    if (id == 10) u = (30.5 + 1) / 400;
  });
  REQUIRE(seen.size() >= 11);
  REQUIRE(seen.size() <= 12);
  for (int id : seen) CHECK(id <= 11);
  // Segments parallel to the boxes' faces (zero direction components), inside and outside.
  seen.clear();
  uMax = 1;
  // (Leaves hold two boxes: a box's partner in its leaf may be visited with it.)
  auto near = [&seen](int id) {
    bool has = false;
    for (int k : seen) {
      has = has || k == id;
      if (std::abs(k - id) > 1) return false;
    }
    return has && seen.size() <= 2;
  };
  bvh.segment({3.5, 0.5, -5}, {0, 0, 10}, uMax, [&](int id, double&) { seen.push_back(id); });
  REQUIRE(near(1));
  seen.clear();
  uMax = 1;
  bvh.segment({3.5, 1.5, -5}, {0, 0, 10}, uMax, [&](int id, double&) { seen.push_back(id); });
  REQUIRE(seen.empty());
  // Points.
  seen.clear();
  bvh.point({30.5, 0.5, 0.5}, [&](int id) { seen.push_back(id); });
  REQUIRE(near(10));
}

TEST_CASE("the shape hierarchy gives the first crossing of trying every shape, bit for bit",
          "[shapes][bvh]") {
  for (int extra : {-2, -1, 0, 40, 1000}) {
    const Box box{{-5, -5, -5}, {5, 5, 5}};
    const auto objects = nestedScene(extra, static_cast<std::uint64_t>(8 + extra));
    const Geometry fast(objects, box, 0.5, ShapeSearch::Hierarchy);
    const Geometry brute(objects, box, 0.5, ShapeSearch::Brute);
    REQUIRE(fast.shapeSearch() == ShapeSearch::Hierarchy);
    INFO(objects.size() << " shapes");
    // Nesting is used for few shapes: all of the shells, the disk and the plane; of the second
    // set all but the plane across the shells (which leaves out the shells it cuts, or itself),
    // one of the coincident spheres and two of the boxes that share a face.
    if (extra == -1) CHECK(fast.nestedShapes() == objects.size());
    if (extra == -2) {
      CHECK(fast.nestedShapes() >= objects.size() - 5);
      CHECK(fast.nestedShapes() < objects.size());
    }
    if (extra >= 0) CHECK(fast.nestedShapes() == 0);
    CHECK(brute.nestedShapes() == 0);
    CounterRng rng(11, static_cast<std::uint64_t>(extra + 1));
    int hits = 0, ties = 0, restarts = 0;
    const int segments = extra >= 1000 ? 20000 : 40000;
    for (int i = 0; i < segments; ++i) {
      // Starts anywhere, or on one of the nested groups; lengths from tiny to across the box.
      Vec3 a(-5 + 10 * rng.uniform(), -5 + 10 * rng.uniform(), -5 + 10 * rng.uniform());
      if (i % 3 == 1) a = Vec3(0.5 * (rng.uniform() - 0.5), 0.5 * (rng.uniform() - 0.5), 4 * (rng.uniform() - 0.5));
      if (i % 3 == 2) a = Vec3(2, 2, 2) + randomUnit(rng) * (0.9 * rng.uniform());
      const double len = std::pow(10.0, -4 + 5 * rng.uniform());
      Vec3 d = randomUnit(rng);
      if (i % 7 == 4) {  // a fiber's ray: nearly along the shells, often grazing one
        const double lean = std::pow(10.0, -6 + 5 * rng.uniform());
        d = normalize(Vec3(lean * (rng.uniform() - 0.5), lean * (rng.uniform() - 0.5), i % 2 ? 1 : -1));
      }
      if (i % 17 == 0) d = Vec3(0, 0, i % 2 ? 1 : -1);  // along the cylinders' axis
      if (i % 19 == 0) d = Vec3(1, 0, 0);               // parallel to box faces
      const Vec3 b = a + d * len;
      SurfaceHit hf, hb;
      const bool ff = fast.intersect(a, b, hf), fb = brute.intersect(a, b, hb);
      requireSameHit(ff, hf, fb, hb);
      if (!ff) continue;
      ++hits;
      if (hf.object == 15 || hf.object == 18) ++ties;  // the later of two coincident surfaces
      // From the crossing on (the chained segment of a tracer), ignoring the surface just left.
      const Vec3 d2 = i % 2 ? d : reflect(d, hf.normal);
      SurfaceHit gf, gb;
      const bool f2 = fast.intersect(hf.point, hf.point + d2 * 3, gf, StartSurface{hf.object, 1e-6, 1e-10});
      const bool b2 = brute.intersect(hb.point, hb.point + d2 * 3, gb, StartSurface{hb.object, 1e-6, 1e-10});
      requireSameHit(f2, gf, b2, gb);
      ++restarts;
      // The medium at the crossing, and a little either side of it.
      for (double off : {0.0, 1e-9, -1e-9, 1e-3})
        REQUIRE(fast.mediumAt(hf.point + d * off, 0) == brute.mediumAt(hf.point + d * off, 0));
    }
    for (int i = 0; i < 20000; ++i) {
      const Vec3 p(-5 + 10 * rng.uniform(), -5 + 10 * rng.uniform(), -5 + 10 * rng.uniform());
      REQUIRE(fast.mediumAt(p, 0) == brute.mediumAt(p, 0));
    }
    if (extra >= 0) CHECK(hits > segments / 10);
    CHECK(restarts == hits);
    if (extra == 0) CHECK(ties > 0);  // the coincident surfaces were met (and broken alike)
  }
}

TEST_CASE("a segment from a cylinder it has just left is searched in the region on its side, "
          "with the brute search's result", "[shapes][bvh]") {
  // After a crossing the search tries only the region the segment runs in (the inside or the
  // outside of the cylinder left) where that side is sure: heading out of a face it lies on,
  // clearly inside or outside, or heading in without leaving the side again within the re-hit
  // distance. Starts on the shells' sides, on their caps and on their rims, just off them, in
  // every sense: out, in, grazing the side from either side, along the caps.
  const Box box{{-5, -5, -5}, {5, 5, 5}};
  const auto objects = nestedScene(-1, 1);
  const Geometry fast(objects, box, 0.5, ShapeSearch::Hierarchy);
  const Geometry brute(objects, box, 0.5, ShapeSearch::Brute);
  REQUIRE(fast.nestedShapes() == objects.size());
  CounterRng rng(31, 0);
  int hits = 0, inward = 0, outward = 0, grazing = 0;
  for (int i = 0; i < 60000; ++i) {
    const int k = i % 10;
    const Shape& s = objects[static_cast<std::size_t>(k)].shape;
    const double hl = 0.5 * s.length, phi = 2 * kPi * rng.uniform();
    const Vec3 radial(std::cos(phi), std::sin(phi), 0), tangent(-std::sin(phi), std::cos(phi), 0);
    // Where: on the side, on a cap, on a rim; then a hair off it (either side), or exactly on.
    Vec3 a;
    Vec3 normal;
    switch (i % 3) {
      case 0: a = radial * s.radius + Vec3(0, 0, hl * (2 * rng.uniform() - 1)); normal = radial; break;
      case 1: {
        const double z = i % 2 ? hl : -hl;
        a = radial * (s.radius * std::sqrt(rng.uniform())) + Vec3(0, 0, z);
        normal = Vec3(0, 0, z > 0 ? 1 : -1);
        break;
      }
      default: a = radial * s.radius + Vec3(0, 0, i % 2 ? hl : -hl); normal = radial; break;
    }
    const double off = std::array<double, 5>{0.0, 1e-13, -1e-13, 1e-10, -1e-10}[(i / 3) % 5];
    a = a + normal * off;
    Vec3 d;
    switch ((i / 15) % 5) {
      case 0: d = randomUnit(rng); break;
      case 1: d = normalize(tangent + radial * (std::pow(10.0, -9 + 8 * rng.uniform()) * (rng.uniform() < 0.5 ? -1 : 1)) +
                            Vec3(0, 0, 2 * rng.uniform() - 1)); ++grazing; break;  // along the side
      case 2: d = normalize(Vec3(2 * rng.uniform() - 1, 2 * rng.uniform() - 1, std::pow(10.0, -9 + 8 * rng.uniform()) *
                                 (rng.uniform() < 0.5 ? -1 : 1))); break;           // along the caps
      case 3: d = normalize(normal + randomUnit(rng) * 0.9); break;                  // out of the face
      default: d = normalize(-normal + randomUnit(rng) * 0.9); break;                // into it
    }
    (dot(d, normal) > 0 ? outward : inward) += 1;
    const double len = std::pow(10.0, -6 + 7 * rng.uniform());
    SurfaceHit hf, hb;
    const bool ff = fast.intersect(a, a + d * len, hf, StartSurface{k, 1e-6, 1e-10});
    const bool fb = brute.intersect(a, a + d * len, hb, StartSurface{k, 1e-6, 1e-10});
    INFO("start " << i << " on shell " << k);
    requireSameHit(ff, hf, fb, hb);
    hits += ff;
  }
  CHECK(hits > 20000);
  CHECK(inward > 20000);
  CHECK(outward > 20000);
  CHECK(grazing > 10000);
}

TEST_CASE("the stepped fiber's photon image is the same bit for bit with the shape hierarchy "
          "and with every shape tried", "[shapes][bvh][fiber]") {
  const Scene scene = loadScene(std::string(GRIN_DATA_DIR) + "/scenes/stepped_fiber_air.json");
  REQUIRE(scene.geometry);
  REQUIRE(scene.geometry->shapeSearch() == ShapeSearch::Hierarchy);
  // The ten shells and the receiver plane nest: a segment tries the shapes of its region.
  CHECK(scene.geometry->nestedShapes() == scene.geometry->objects().size());
  Scene brute = scene;
  brute.geometry = std::make_shared<Geometry>(scene.geometry->objects(), scene.geometry->sceneBox(),
                                              scene.geometry->cellSize(), ShapeSearch::Brute);
  PhotonSettings ps;
  ps.photons = 20000;
  ps.seed = 5;
  ps.threads = 2;
  const RenderResult a = renderPhotons(scene, ps), b = renderPhotons(brute, ps);
  REQUIRE(a.receivers.size() == 1);
  REQUIRE(b.receivers.size() == 1);
  REQUIRE(a.receivers[0].hits > 1000);
  REQUIRE(same(a.receivers[0].power, b.receivers[0].power));
  REQUIRE(a.receivers[0].hits == b.receivers[0].hits);
  const auto& ia = a.receivers[0].irradiance;
  const auto& ib = b.receivers[0].irradiance;
  REQUIRE(ia.size() == ib.size());
  REQUIRE(std::memcmp(ia.data(), ib.data(), ia.size() * sizeof(double)) == 0);
  REQUIRE(a.stats.straightSegments == b.stats.straightSegments);
  REQUIRE(a.stats.surfaceEvents == b.stats.surfaceEvents);
  REQUIRE(a.stats.mediumMismatches == 0);
  const EnergyBudget ta = a.total(), tb = b.total();
  REQUIRE(same(ta.escaped, tb.escaped));
  REQUIRE(same(ta.received, tb.received));
}

TEST_CASE("a segment crosses a surface only where the shapes say they may touch its box",
          "[shapes][bvh]") {
  // Geometry::mayTouch lets the tracer pass over chords of a curved step: it must never say
  // "no surface" for a box in which a segment crosses one (Shape::mayTouch per shape, and the
  // whole geometry through the hierarchy and by trying every shape).
  auto boxOf = [](const Vec3& a, const Vec3& b) {
    return Box{{std::fmin(a.x, b.x), std::fmin(a.y, b.y), std::fmin(a.z, b.z)},
               {std::fmax(a.x, b.x), std::fmax(a.y, b.y), std::fmax(a.z, b.z)}};
  };
  for (int extra : {-2, -1, 0, 40, 1000}) {
    const Box box{{-5, -5, -5}, {5, 5, 5}};
    const auto objects = nestedScene(extra, static_cast<std::uint64_t>(21 + extra));
    const Geometry fast(objects, box, 0.5, ShapeSearch::Hierarchy);
    const Geometry brute(objects, box, 0.5, ShapeSearch::Brute);
    INFO(objects.size() << " shapes");
    CounterRng rng(23, static_cast<std::uint64_t>(extra + 1));
    int hits = 0, passed = 0, shapeHits = 0;
    for (int i = 0; i < 30000; ++i) {
      Vec3 a(-5 + 10 * rng.uniform(), -5 + 10 * rng.uniform(), -5 + 10 * rng.uniform());
      if (i % 3 == 1) a = Vec3(0.5 * (rng.uniform() - 0.5), 0.5 * (rng.uniform() - 0.5), 4 * (rng.uniform() - 0.5));
      const double len = std::pow(10.0, -6 + 6 * rng.uniform());
      Vec3 d = randomUnit(rng);
      if (i % 7 == 4) d = normalize(Vec3(1e-4 * (rng.uniform() - 0.5), 1e-4 * (rng.uniform() - 0.5), 1));
      if (i % 19 == 0) d = Vec3(1, 0, 0);
      const Vec3 b = a + d * len;
      const Box q = boxOf(a, b);
      SurfaceHit h;
      const bool met = fast.intersect(a, b, h);
      const bool may = fast.mayTouch(q, 0);
      REQUIRE(may == brute.mayTouch(q, 0));
      if (met) {
        ++hits;
        REQUIRE(may);
      } else if (!may) {
        ++passed;
      }
      // Each shape on its own (of the nested groups and the first others), its crossings
      // within the segment.
      const Shape& s = objects[static_cast<std::size_t>(i) % std::min<std::size_t>(objects.size(), 20)].shape;
      double t;
      Vec3 n;
      if (s.intersect(a, b - a, 0.0, 1.0, t, n)) {
        ++shapeHits;
        REQUIRE(s.mayTouch(q, 0));
      }
    }
    CHECK(hits > 100);
    CHECK(shapeHits > 10);
    CHECK(passed > 10000);  // and most short segments away from surfaces are passed over
  }
}
