#include "grin/geometry/geometry.h"

#include <embree3/rtcore.h>
#include <openvdb/openvdb.h>
#include <tbb/cache_aligned_allocator.h>
#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <sstream>
#include <tuple>
#include <unordered_set>

#include "grin/error.h"
#include "grin/geometry/shape_bvh.h"
#include "grin/io/field.h"

namespace grin {

const char* surfaceKindName(SurfaceKind k) {
  switch (k) {
    case SurfaceKind::Dielectric: return "dielectric";
    case SurfaceKind::Mirror: return "mirror";
    case SurfaceKind::Diffuse: return "diffuse";
    case SurfaceKind::Absorber: return "absorber";
    case SurfaceKind::Receiver: return "receiver";
  }
  return "?";
}

namespace {

// Triangle / axis-aligned box overlap by separating axes (Akenine-Moller): the box is given by
// its centre c and half size h.
bool triangleBoxOverlap(const Vec3& c, const Vec3& h, const Vec3& a, const Vec3& b, const Vec3& d) {
  const Vec3 v[3] = {a - c, b - c, d - c};
  const Vec3 e[3] = {v[1] - v[0], v[2] - v[1], v[0] - v[2]};
  auto separated = [&](const Vec3& axis) {
    const double p0 = dot(v[0], axis), p1 = dot(v[1], axis), p2 = dot(v[2], axis);
    const double r = h.x * std::fabs(axis.x) + h.y * std::fabs(axis.y) + h.z * std::fabs(axis.z);
    return std::fmin(p0, std::fmin(p1, p2)) > r || std::fmax(p0, std::fmax(p1, p2)) < -r;
  };
  for (int i = 0; i < 3; ++i) {
    Vec3 axis;
    axis[i] = 1;
    if (separated(axis)) return false;
  }
  if (separated(cross(e[0], e[1]))) return false;
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) {
      Vec3 unit;
      unit[k] = 1;
      const Vec3 axis = cross(e[i], unit);
      if (norm2(axis) > 0 && separated(axis)) return false;
    }
  return true;
}

double boxVolume(const Box& b) {
  const Vec3 e = b.extent();
  return e.x * e.y * e.z;
}

}  // namespace

struct Geometry::Impl {
  /// Bytes Embree holds (its buffers, the BVH, build scratch while building), counted by its
  /// memory monitor: allocations positive, frees negative, from any build thread.
  std::atomic<std::int64_t> embreeBytes{0}, embreePeak{0};
  static bool monitor(void* self, ssize_t bytes, bool) {
    auto* m = static_cast<Impl*>(self);
    const std::int64_t now = m->embreeBytes.fetch_add(bytes) + bytes;
    std::int64_t peak = m->embreePeak.load();
    while (now > peak && !m->embreePeak.compare_exchange_weak(peak, now)) {
    }
    return true;
  }
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<int> geomToObject;
  std::vector<int> shapeObjects;  ///< every shape's object, in object order (ShapeSearch::Brute)
  std::vector<int> meshObjects;
  std::vector<Box> bounds;  ///< per object
  // ShapeSearch::Hierarchy: the shapes by slot (a compact copy), the hierarchy of their boxes,
  // and the shapes it cannot hold (unbounded planes, shapes whose box is not to be trusted),
  // which every search tries.
  std::vector<Shape> shapes;
  std::vector<int> slotObject;
  std::vector<int> looseSlots;
  std::vector<int> boxedSlots;  ///< the shapes in the hierarchy
  std::uint32_t boxedMask = 0;  ///< boxedSlots as bits, when there are at most 32 shapes
  ShapeBvh bvh;
  /// Cylinders of one centre and axis (bitwise) share the ray's axis frame in a search: slot ->
  /// frame number, -1 for other shapes.
  std::vector<int> frameOf;
  /// How the shapes nest (a few shapes only; see buildNest): a point's region is the innermost
  /// closed shape of the tree that holds it (node 0: none), and a segment from there meets first
  /// a shape of its node's `cand` (the node's own shape, its children, the open shapes inside
  /// it) or of `always` (the shapes left out of the tree). Bits are slots.
  struct Nest {
    bool on = false;
    double tol = 0;                       ///< |level| within which a point's side is not trusted
    std::vector<int> nodeSlot;            ///< node -> its closed shape's slot (-1: the root)
    std::vector<int> kidsBegin, kids;     ///< node -> its closed children (nodes), flattened
    std::vector<std::uint32_t> cand;      ///< node -> the slots a segment from its region may meet first
    std::uint32_t always = 0;
    /// For the shape a ray has just left (`ignoreObject`): its slot, and the nodes whose regions
    /// hold the points within `near` of its surface: its parent's and its own inside (closed
    /// shapes; -1 for an open one). slot -1: not in the tree, or a disk (whose level is no
    /// distance away from its rim). By object.
    struct Hint {
      int slot = -1, outer = -1, inner = -1;
    };
    std::vector<Hint> hints;
    double near = 0;
  } nest;
  double diagonal = 0;  ///< the scene box's
  void buildNest(const Box& scene);
  /// By object: the faces that coincide with another object's face, as bits (a shape's face
  /// numbers; a mesh: bit 0, a triangle on a shape's face). Found at load; meshes that share a
  /// face with each other are found where a query meets both (Gather).
  std::vector<std::uint8_t> faceShared;
  bool anyShared = false;
  /// The coincident pairs, (object, face) -> (object, face), sorted; a mesh's face is -1 on the
  /// shape's side and 0 on its own (its triangles on the shape's face).
  struct Partner {
    int object, face, other, otherFace;
    bool operator<(const Partner& b) const {
      return std::tie(object, face, other, otherFace) < std::tie(b.object, b.face, b.other, b.otherFace);
    }
    bool operator==(const Partner& b) const {
      return object == b.object && face == b.face && other == b.other && otherFace == b.otherFace;
    }
  };
  std::vector<Partner> partners;
  void findSharedFaces(const std::vector<SceneObject>& objects);
  openvdb::MaskGrid::Ptr mask;
  std::size_t triangles = 0;
  /// A number no other Geometry of this process has: keys the per-thread mask accessors.
  std::uint64_t id = nextId();
  static std::uint64_t nextId() {
    static std::atomic<std::uint64_t> counter{0};
    return ++counter;
  }

  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }

  openvdb::Coord cellOf(const Vec3& p, double cell) const {
    return openvdb::Coord(static_cast<int>(std::floor(p.x / cell)), static_cast<int>(std::floor(p.y / cell)),
                          static_cast<int>(std::floor(p.z / cell)));
  }

  /// Nearest mesh hit on a + t (b - a), t in [tnear, tfar]. With a context filter (`ctx`, which
  /// may be a Gather), every candidate goes through it.
  bool embreeHit(const Vec3& a, const Vec3& dir, double tnear, double tfar, unsigned& geom,
                 unsigned& prim, double& t, RTCIntersectContext* ctxIn = nullptr) const {
    if (!scene || triangles == 0) return false;
    RTCIntersectContext own;
    rtcInitIntersectContext(&own);
    RTCIntersectContext& ctx = ctxIn ? *ctxIn : own;
    RTCRayHit rh;
    rh.ray.org_x = float(a.x);
    rh.ray.org_y = float(a.y);
    rh.ray.org_z = float(a.z);
    rh.ray.dir_x = float(dir.x);
    rh.ray.dir_y = float(dir.y);
    rh.ray.dir_z = float(dir.z);
    rh.ray.tnear = float(tnear);
    rh.ray.tfar = float(tfar);
    rh.ray.time = 0;
    rh.ray.mask = 0xFFFFFFFFu;  // Debian's Embree has ray masks on: 0 would hit nothing
    rh.ray.id = 0;
    rh.ray.flags = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(scene, &ctx, &rh);
    if (ctxIn) return false;  // the filter took every candidate
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
    geom = rh.hit.geomID;
    prim = rh.hit.primID;
    t = rh.ray.tfar;
    return true;
  }
};

struct Geometry::QueryCount {
  struct alignas(64) Slot {
    std::uint64_t n = 0;
  };
  // A native thread-local key per instance: local() is one lookup, not a hash-table probe.
  tbb::enumerable_thread_specific<Slot, tbb::cache_aligned_allocator<Slot>, tbb::ets_key_per_instance> perThread;
};

namespace {
/// Up to this many shapes in the hierarchy a search tries each in turn (the level test, then the
/// crossing): the nested shells of a stepped fiber all hold the ray in their boxes anyway.
constexpr std::size_t kFewShapes = 16;
/// Up to this many candidate shapes (of a few) are each tried, without lower bounds first.
constexpr int kTryAll = 3;

/// Whether the shape's box (Shape::bounds) bounds every crossing Shape::intersect reports:
/// a bounded shape of finite parameters, with a unit axis where the box formula assumes one.
bool boxable(const Shape& s, const Box& b) {
  if (s.type == ShapeType::Plane) return false;
  if (!isFinite(b.lo) || !isFinite(b.hi) || !isFinite(s.center) || !isFinite(s.axis)) return false;
  if ((s.type == ShapeType::Disk || s.type == ShapeType::Cylinder || s.type == ShapeType::Lens) &&
      !(std::fabs(norm(s.axis) - 1) <= 1e-12))
    return false;
  return true;
}

// ---- How the shapes nest (Geometry::Impl::Nest) ----
// Every analytic shape but the lens (which need not be convex, and stays out of the tree) is
// convex, and inside a closed one its level is minus the distance to its
// surface (sphere, box, cylinder of unit axis). So a ball of radius r about p lies inside c, at
// least `gap` from its surface, when c.level(p) <= -(r + gap); and a convex set whose corners (or
// whose generating circles) lie so lies so as a whole.

bool deepInside(const Shape& c, const Vec3& p, double r, double gap) { return c.level(p) <= -(r + gap); }

// The circle of centre q, unit normal n and radius r lies inside c, `gap` from its surface.
bool circleInside(const Shape& c, const Vec3& q, const Vec3& n, double r, double gap) {
  if (deepInside(c, q, r, gap)) return true;  // the ball holding the circle
  const Vec3 v = q - c.center;
  if (c.type == ShapeType::Sphere) {
    const double along = dot(v, n), across = norm(v - n * along);
    return std::sqrt(along * along + (across + r) * (across + r)) <= c.radius - gap;
  }
  if (c.type == ShapeType::Cylinder && (std::memcmp(&n, &c.axis, sizeof(Vec3)) == 0 || (n.x == -c.axis.x && n.y == -c.axis.y && n.z == -c.axis.z))) {
    const double z = dot(v, c.axis), off = norm(v - c.axis * z);
    return off + r <= c.radius - gap && std::fabs(z) <= 0.5 * c.length - gap;
  }
  // The circle's box: its extent along axis i is r sqrt(1 - n_i^2).
  Vec3 e;
  for (int i = 0; i < 3; ++i) e[i] = r * std::sqrt(std::fmax(0.0, 1.0 - n[i] * n[i]));
  for (int k = 0; k < 8; ++k) {
    const Vec3 p(q.x + (k & 1 ? e.x : -e.x), q.y + (k & 2 ? e.y : -e.y), q.z + (k & 4 ? e.z : -e.z));
    if (!deepInside(c, p, 0, gap)) return false;
  }
  return true;
}

// Whether x's surface lies inside the closed shape c, at least `gap` from c's surface.
bool surfaceInside(const Shape& x, const Shape& c, double gap) {
  if (!c.closed()) return false;
  switch (x.type) {
    case ShapeType::Plane: return false;
    case ShapeType::Sphere: return deepInside(c, x.center, x.radius, gap);
    case ShapeType::Disk: return circleInside(c, x.center, x.axis, x.radius, gap);
    case ShapeType::Cylinder: {
      const Vec3 h = x.axis * (0.5 * x.length);
      return circleInside(c, x.center + h, x.axis, x.radius, gap) &&
             circleInside(c, x.center - h, x.axis, x.radius, gap);
    }
    case ShapeType::Box:
      for (int k = 0; k < 8; ++k) {
        const Vec3 p(x.center.x + (k & 1 ? x.half.x : -x.half.x), x.center.y + (k & 2 ? x.half.y : -x.half.y),
                     x.center.z + (k & 4 ? x.half.z : -x.half.z));
        if (!deepInside(c, p, 0, gap)) return false;
      }
      return true;
    case ShapeType::Lens: return false;  // (never in the tree)
  }
  return false;
}

// Whether the cylinder x lies inside the cylinder c (parallel axes) with its side `gap` inside c's
// and each cap either `gap` inside c's slab or on c's cap plane (within `tol`: a coincident
// face, crossed with c's as one event). Concentric shells of one length nest so.
bool flushInside(const Shape& x, const Shape& c, double gap, double tol) {
  if (x.type != ShapeType::Cylinder || c.type != ShapeType::Cylinder) return false;
  if (!(norm(cross(x.axis, c.axis)) <= 1e-9)) return false;
  const Vec3 v = x.center - c.center;
  const double zc = dot(v, c.axis), off = norm(v - c.axis * zc);
  if (!(off + x.radius <= c.radius - gap)) return false;
  const double hx = 0.5 * x.length * std::fabs(dot(x.axis, c.axis)), hc = 0.5 * c.length;
  for (double z : {zc - hx, zc + hx})
    if (!(std::fabs(z) <= hc - gap || std::fabs(std::fabs(z) - hc) <= tol)) return false;
  return true;
}

// Whether x's surface stays at least `gap` outside the closed shape c (of box cb), and, when x
// is closed too, c lies outside x: the two are apart.
bool apart(const Shape& x, const Box& xb, const Shape& c, const Box& cb, double gap) {
  if (!xb.overlaps(cb, gap)) return true;
  if (x.type == ShapeType::Sphere && c.type == ShapeType::Sphere)
    return norm(x.center - c.center) >= x.radius + c.radius + gap;
  // x's surface keeps clear of c's box; if x is closed, the box lies outside it.
  if (!x.mayTouch(cb, gap) && (!x.closed() || x.level((cb.lo + cb.hi) * 0.5) > 0)) return true;
  return x.closed() && !c.mayTouch(xb, gap) && c.level((xb.lo + xb.hi) * 0.5) > 0;
}

// ---- Coincident faces (Geometry::sharedCrossing) ----
// The smooth surface a face lies on: a plane (unit normal n, n.x = d), a sphere (centre c,
// radius r) or a cylinder's side (unit axis n through c, radius r).
// A lens's conic cap (not a sphere): Conic, vertex c, unit axis n, curvature d, conic constant r.
// A cap with a polynomial: Other, which coincides with nothing.
struct FaceSurface {
  enum Kind { Plane, Sphere, Side, Conic, Other } kind = Plane;
  Vec3 n, c;
  double d = 0, r = 0;
};

FaceSurface planeThrough(const Vec3& n, const Vec3& p) {
  FaceSurface f;
  f.n = n;
  f.d = dot(n, p);
  return f;
}

int faceCount(const Shape& s) { return s.faceCount(); }

FaceSurface faceSurface(const Shape& s, int face) {
  switch (s.type) {
    case ShapeType::Plane:
    case ShapeType::Disk: return planeThrough(normalize(s.axis), s.center);
    case ShapeType::Sphere: {
      FaceSurface f;
      f.kind = FaceSurface::Sphere;
      f.c = s.center;
      f.r = s.radius;
      return f;
    }
    case ShapeType::Cylinder: {
      if (face == 0) {
        FaceSurface f;
        f.kind = FaceSurface::Side;
        f.n = s.axis;
        f.c = s.center;
        f.r = s.radius;
        return f;
      }
      const double sg = face == 2 ? 1.0 : -1.0;
      return planeThrough(s.axis * sg, s.center + s.axis * (sg * 0.5 * s.length));
    }
    case ShapeType::Box: {
      const int i = std::clamp(face / 2, 0, 2);
      const double sg = face % 2 ? 1.0 : -1.0;
      Vec3 n, p = s.center;
      n[i] = sg;
      p[i] += sg * s.half[i];
      return planeThrough(n, p);
    }
    case ShapeType::Lens: {
      FaceSurface f;
      if (face == 2) {
        f.kind = FaceSurface::Side;
        f.n = s.axis;
        f.c = s.center;
        f.r = s.radius;
        return f;
      }
      const int i = face == 1 ? 1 : 0;
      if (s.polyTerms[i] > 0) {
        f.kind = FaceSurface::Other;
        return f;
      }
      const Vec3 vertex = s.center + s.axis * ((i == 0 ? -0.5 : 0.5) * s.length);
      const double c = s.curvature[i];
      if (c == 0) return planeThrough(s.axis * (i == 0 ? -1.0 : 1.0), vertex);
      if (s.conic[i] == 0) {
        f.kind = FaceSurface::Sphere;
        f.c = vertex + s.axis * (1 / c);
        f.r = 1 / std::fabs(c);
        return f;
      }
      f.kind = FaceSurface::Conic;
      f.n = s.axis;
      f.c = vertex;
      f.d = c;
      f.r = s.conic[i];
      return f;
    }
  }
  return {};
}

// Whether two faces lie on one surface, to within `tol` (normals and axes parallel to 1e-9).
bool sameSurface(const FaceSurface& a, const FaceSurface& b, double tol) {
  if (a.kind != b.kind) return false;
  constexpr double kParallel = 1e-9;
  switch (a.kind) {
    case FaceSurface::Plane:
      return norm(cross(a.n, b.n)) <= kParallel && std::fabs(a.d - (dot(a.n, b.n) > 0 ? b.d : -b.d)) <= tol;
    case FaceSurface::Sphere: return norm(a.c - b.c) <= tol && std::fabs(a.r - b.r) <= tol;
    case FaceSurface::Side: {
      if (!(norm(cross(a.n, b.n)) <= kParallel && std::fabs(a.r - b.r) <= tol)) return false;
      const Vec3 v = b.c - a.c;
      return norm(v - a.n * dot(v, a.n)) <= tol;
    }
    case FaceSurface::Conic: {
      // One conic seen along either axis: the same vertex, radius of curvature (negated with the
      // axis) and conic constant.
      if (!(norm(cross(a.n, b.n)) <= kParallel && norm(a.c - b.c) <= tol)) return false;
      const double rb = dot(a.n, b.n) > 0 ? 1 / b.d : -1 / b.d;
      return std::fabs(1 / a.d - rb) <= tol && std::fabs(a.r - b.r) <= 1e-12 * (1 + std::fabs(a.r));
    }
    case FaceSurface::Other: return false;
  }
  return false;
}

// Whether p (on the face's surface) lies on the face: the tests Shape::intersect applies to a
// crossing of that surface.
bool onFace(const Shape& s, int face, const Vec3& p) {
  switch (s.type) {
    case ShapeType::Plane:
    case ShapeType::Sphere: return true;
    case ShapeType::Disk: return norm2(p - s.center) <= s.radius * s.radius;
    case ShapeType::Cylinder: {
      const AxisFrame f = axisFrame(s.center, s.axis, p, Vec3());
      return face == 0 ? std::fabs(f.oz) <= 0.5 * s.length : f.C0 <= s.radius * s.radius;
    }
    case ShapeType::Box: {
      const int i = std::clamp(face / 2, 0, 2);
      for (int j = 0; j < 3; ++j)
        if (j != i && !(std::fabs(p[j] - s.center[j]) <= s.half[j])) return false;
      return true;
    }
    case ShapeType::Lens: {
      const AxisFrame f = axisFrame(s.center, s.axis, p, Vec3());
      if (face != 2) return f.C0 <= s.radius * s.radius;
      return f.oz >= s.lensZ(0, s.radius) && f.oz <= s.lensZ(1, s.radius);
    }
  }
  return false;
}

// The outward unit normal of a shape's face at p (as Shape::intersect reports it).
Vec3 faceNormal(const Shape& s, int face, const Vec3& p) {
  switch (s.type) {
    case ShapeType::Plane:
    case ShapeType::Disk: return s.axis;
    case ShapeType::Sphere: return normalize(p - s.center);
    case ShapeType::Cylinder: {
      if (face != 0) return s.axis * (face == 2 ? 1.0 : -1.0);
      const AxisFrame f = axisFrame(s.center, s.axis, p, Vec3());
      return normalize(f.oq);
    }
    case ShapeType::Box: {
      Vec3 n;
      n[std::clamp(face / 2, 0, 2)] = face % 2 ? 1.0 : -1.0;
      return n;
    }
    case ShapeType::Lens: return s.lensNormal(face, p);
  }
  return s.axis;
}
}  // namespace

/// The nesting of a few shapes, for Geometry::intersect. A shape joins the tree when its relation
/// to every closed shape of the tree is certain, with `gap` to spare: inside it, holding it (both
/// closed), or apart. A ray in the region of node P (inside P's shape, outside its children)
/// stays there until it crosses P's surface, a child's, or an open shape's inside P: every other
/// surface of the tree lies inside a child or outside P, at least `gap` away. So the search of a
/// segment from there tries those, and the shapes left out of the tree (`always`), and finds the
/// same first crossing as trying every shape: the crossings are computed by the same code, and
/// their rounding is far below the gap. A point within `tol` of a child's surface (a ray that has
/// just crossed it) may be on either side: both regions' shapes are tried.
void Geometry::Impl::buildNest(const Box& scene) {
  const std::size_t n = shapes.size();
  if (n == 0 || n > 32 || boxedSlots.size() > kFewShapes) return;
  double scale = scene.diagonal();
  for (int i = 0; i < 3; ++i) scale = maxOf(scale, maxOf(std::fabs(scene.lo[i]), std::fabs(scene.hi[i])));
  if (!(scale > 0) || !std::isfinite(scale)) return;
  const double gap = 1e-6 * scale;
  // In the tree only shapes whose level and box are to be trusted (a plane: of unit normal).
  std::vector<char> in(n, 0);
  std::vector<Box> box(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Shape& s = shapes[i];
    box[i] = s.bounds(scene);
    in[i] = s.type == ShapeType::Plane ? isFinite(s.center) && std::fabs(norm(s.axis) - 1) <= 1e-12
                                       : s.type != ShapeType::Lens && boxable(s, box[i]);
  }
  // inside[i][j]: i's surface inside closed j.
  std::vector<std::vector<char>> inside(n, std::vector<char>(n, 0));
  std::vector<std::vector<char>> known(n, std::vector<char>(n, 0));
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j) {
      if (i == j || !shapes[j].closed()) continue;
      const double tol = Geometry::kCoincide * diagonal;
      inside[i][j] = surfaceInside(shapes[i], shapes[j], gap) || flushInside(shapes[i], shapes[j], gap, tol);
      known[i][j] = inside[i][j] ||
                    (shapes[i].closed() && (surfaceInside(shapes[j], shapes[i], gap) ||
                                            flushInside(shapes[j], shapes[i], gap, tol))) ||
                    apart(shapes[i], box[i], shapes[j], box[j], gap);
    }
  // Leave out, until none is left, a shape whose relation to a closed shape of the tree is unsure.
  for (bool changed = true; changed;) {
    changed = false;
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t j = 0; j < n && in[i]; ++j)
        if (j != i && in[j] && shapes[j].closed() && !known[i][j]) { in[i] = 0; changed = true; }
  }
  // Parent: the innermost closed shape holding it (the containers of a shape nest, so the one
  // with the most containers of its own).
  std::vector<int> depth(n, 0), parent(n, -1);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j)
      if (in[i] && in[j] && inside[i][j]) ++depth[i];
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j)
      if (in[i] && in[j] && inside[i][j] && depth[j] == depth[i] - 1) parent[i] = static_cast<int>(j);
  std::vector<int> nodeOf(n, -1);
  nest.nodeSlot.assign(1, -1);
  for (std::size_t i = 0; i < n; ++i)
    if (in[i] && shapes[i].closed()) {
      nodeOf[i] = static_cast<int>(nest.nodeSlot.size());
      nest.nodeSlot.push_back(static_cast<int>(i));
    }
  const std::size_t nodes = nest.nodeSlot.size();
  nest.cand.assign(nodes, 0);
  std::vector<std::vector<int>> kids(nodes);
  nest.always = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!in[i]) { nest.always |= 1u << i; continue; }
    const int p = parent[i] < 0 ? 0 : nodeOf[parent[i]];
    nest.cand[p] |= 1u << i;
    if (nodeOf[i] >= 0) {
      nest.cand[nodeOf[i]] |= 1u << i;
      kids[p].push_back(nodeOf[i]);
    }
  }
  nest.kidsBegin.clear();
  nest.kids.clear();
  for (std::size_t k = 0; k < nodes; ++k) {
    nest.kidsBegin.push_back(static_cast<int>(nest.kids.size()));
    nest.kids.insert(nest.kids.end(), kids[k].begin(), kids[k].end());
  }
  nest.kidsBegin.push_back(static_cast<int>(nest.kids.size()));
  // A level's rounding is ~1e-16 of the coordinates; a point this near a surface is on either side.
  nest.tol = 1e-10 * scale;
  // Within gap / 4 of a level of the shape's surface a point is within gap / 2 of the surface
  // (a level is at most the distance and, for a plane, sphere, box or cylinder, not less than
  // the distance over sqrt 3), where no other surface of the tree comes: it lies in the region
  // of the shape's inside or of its parent.
  nest.near = 0.25 * gap;
  nest.hints.assign(bounds.size(), Nest::Hint{});
  for (std::size_t i = 0; i < n; ++i) {
    if (!in[i] || shapes[i].type == ShapeType::Disk) continue;
    nest.hints[slotObject[i]] = {static_cast<int>(i), parent[i] < 0 ? 0 : nodeOf[parent[i]], nodeOf[i]};
  }
  nest.on = nest.always != (n == 32 ? ~0u : (1u << n) - 1);
}

/// The faces of shapes that coincide with another shape's face or with a mesh triangle
/// (Impl::faceShared): every pair of shapes whose boxes overlap, every triangle against the
/// shapes whose boxes its box overlaps. Cheap next to the rest of the build, and where no faces
/// coincide nothing else changes.
void Geometry::Impl::findSharedFaces(const std::vector<SceneObject>& objects) {
  const double tol = Geometry::kCoincide * diagonal;
  faceShared.assign(bounds.size(), 0);
  const std::size_t n = shapes.size();
  // The shapes a box may overlap: the loose ones and those of the hierarchy (every one without it).
  auto candidates = [&](const Box& b, auto&& f) {
    if (bvh.empty() && looseSlots.empty()) {
      for (std::size_t j = 0; j < n; ++j) f(static_cast<int>(j));
      return;
    }
    for (int j : looseSlots) f(j);
    bvh.overlap(ShapeBvh::pad(b), [&](int j) { f(j); return false; });
  };
  auto pair = [&](int i, int j) {
    const Shape &a = shapes[i], &b = shapes[j];
    for (int fa = 0; fa < faceCount(a); ++fa)
      for (int fb = 0; fb < faceCount(b); ++fb)
        if (sameSurface(faceSurface(a, fa), faceSurface(b, fb), tol)) {
          faceShared[slotObject[i]] |= std::uint8_t(1u << fa);
          faceShared[slotObject[j]] |= std::uint8_t(1u << fb);
          partners.push_back({slotObject[i], fa, slotObject[j], fb});
          partners.push_back({slotObject[j], fb, slotObject[i], fa});
          anyShared = true;
        }
  };
  std::vector<char> loose(n, bvh.empty() ? 1 : 0);
  for (int j : looseSlots) loose[j] = 1;
  for (std::size_t i = 0; i < n; ++i) {
    if (loose[i]) {
      for (std::size_t j = i + 1; j < n; ++j) pair(static_cast<int>(i), static_cast<int>(j));
    } else {
      candidates(bounds[slotObject[i]], [&](int j) {
        if (j > static_cast<int>(i) && !loose[j]) pair(static_cast<int>(i), j);
      });
    }
  }
  if (n == 0) {
    std::sort(partners.begin(), partners.end());
    return;
  }
  for (int k : meshObjects) {
    const TriangleMesh& mesh = objects[k].mesh;
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
      const auto& tri = mesh.triangles[t];
      const Vec3 &a = mesh.vertices[tri[0]], &b = mesh.vertices[tri[1]], &c = mesh.vertices[tri[2]];
      const FaceSurface plane = planeThrough(mesh.normal(t), a);
      const Box tb{{std::fmin(a.x, std::fmin(b.x, c.x)), std::fmin(a.y, std::fmin(b.y, c.y)), std::fmin(a.z, std::fmin(b.z, c.z))},
                   {std::fmax(a.x, std::fmax(b.x, c.x)), std::fmax(a.y, std::fmax(b.y, c.y)), std::fmax(a.z, std::fmax(b.z, c.z))}};
      candidates(tb, [&](int j) {
        const Shape& sh = shapes[j];
        if (sh.type == ShapeType::Sphere) return;
        for (int f = 0; f < faceCount(sh); ++f)
          if (sameSurface(plane, faceSurface(sh, f), tol)) {
            faceShared[slotObject[j]] |= std::uint8_t(1u << f);
            faceShared[k] |= 1u;
            partners.push_back({slotObject[j], f, k, -1});
            partners.push_back({k, 0, slotObject[j], f});
            anyShared = true;
          }
      });
      // (A mesh on a shape's face gives a pair a triangle: keep each once.)
      if (partners.size() > 4096) {
        std::sort(partners.begin(), partners.end());
        partners.erase(std::unique(partners.begin(), partners.end()), partners.end());
      }
    }
  }
  std::sort(partners.begin(), partners.end());
  partners.erase(std::unique(partners.begin(), partners.end()), partners.end());
}

Geometry::Geometry(std::vector<SceneObject> objects, const Box& scene, double cellSize, ShapeSearch search)
    : mImpl(std::make_unique<Impl>()), mObjects(std::move(objects)), mScene(scene), mCell(cellSize),
      mSearch(search), mQueries(std::make_unique<QueryCount>()) {
  const auto t0 = std::chrono::steady_clock::now();
  openvdb::initialize();
  if (!(mCell > 0)) throw Error("geometry: the cell size must be > 0");
  Impl& m = *mImpl;
  m.diagonal = mScene.diagonal();
  m.mask = openvdb::MaskGrid::create();
  auto acc = m.mask->getAccessor();
  const Vec3 halfCell(0.5 * mCell, 0.5 * mCell, 0.5 * mCell);
  const Vec3 margin = halfCell * 1.02;
  // The cells a box meets within the scene (and a hundredth of a cell around it); false: none.
  auto cellRange = [&](const Box& b, openvdb::Coord& lo, openvdb::Coord& hi) {
    Box clip;
    for (int i = 0; i < 3; ++i) {
      clip.lo[i] = std::fmax(b.lo[i], mScene.lo[i]) - 0.01 * mCell;
      clip.hi[i] = std::fmin(b.hi[i], mScene.hi[i]) + 0.01 * mCell;
      if (clip.lo[i] > clip.hi[i]) return false;
    }
    lo = m.cellOf(clip.lo, mCell);
    hi = m.cellOf(clip.hi, mCell);
    return true;
  };
  // Marks each cell of [lo, hi] whose centre passes f.
  auto markCells = [&](const openvdb::Coord& lo, const openvdb::Coord& hi, auto&& f) {
    for (int x = lo.x(); x <= hi.x(); ++x)
      for (int y = lo.y(); y <= hi.y(); ++y)
        for (int z = lo.z(); z <= hi.z(); ++z) {
          const Vec3 c((x + 0.5) * mCell, (y + 0.5) * mCell, (z + 0.5) * mCell);
          if (f(c)) acc.setValueOn(openvdb::Coord(x, y, z));
        }
  };
  auto forCells = [&](const Box& b, auto&& f) {
    openvdb::Coord lo, hi;
    if (cellRange(b, lo, hi)) markCells(lo, hi, f);
  };

  // A shape's cells: those of its box whose centre has |level| <= reach, the same set as
  // forCells with that test, found by halving the box of cells along its longest side and
  // passing over a part whose centre's |level| exceeds reach by more than the part's reach:
  // every shape's level changes by at most the distance moved (a plane, disk, sphere, box or
  // cylinder of unit axis), so no cell centre in that part can pass (a plane across a long box
  // costs its surface cells, not the box's volume).
  auto forShapeCells = [&](const Shape& s, double reach) {
    openvdb::Coord lo0, hi0;
    if (!cellRange(s.bounds(mScene), lo0, hi0)) return;
    auto near = [&](const Vec3& c) { return std::fabs(s.level(c)) <= reach; };
    const double slope = 1.001 * std::fmax(1.0, norm(s.axis));  // room for rounding
    auto visit = [&](auto&& self, openvdb::Coord lo, openvdb::Coord hi) -> void {
      const Vec3 e((hi.x() - lo.x()) * 0.5 * mCell, (hi.y() - lo.y()) * 0.5 * mCell, (hi.z() - lo.z()) * 0.5 * mCell);
      const Vec3 c((lo.x() + hi.x() + 1) * 0.5 * mCell, (lo.y() + hi.y() + 1) * 0.5 * mCell,
                   (lo.z() + hi.z() + 1) * 0.5 * mCell);
      if (std::fabs(s.level(c)) > reach + slope * norm(e)) return;  // (NaN: not passed over)
      int axis = 0;
      for (int i = 1; i < 3; ++i)
        if (hi[i] - lo[i] > hi[axis] - lo[axis]) axis = i;
      if (hi[axis] - lo[axis] < 2) {  // at most 2 cells a side: each
        markCells(lo, hi, near);
        return;
      }
      const int mid = lo[axis] + (hi[axis] - lo[axis]) / 2;
      openvdb::Coord hi1 = hi, lo2 = lo;
      hi1[axis] = mid;
      lo2[axis] = mid + 1;
      self(self, lo, hi1);
      self(self, lo2, hi);
    };
    visit(visit, lo0, hi0);
  };

  for (std::size_t k = 0; k < mObjects.size(); ++k) {
    const SceneObject& o = mObjects[k];
    m.bounds.push_back(o.isMesh ? o.mesh.bounds() : o.shape.bounds(mScene));
    if (!o.isMesh) {
      m.shapeObjects.push_back(static_cast<int>(k));
      m.slotObject.push_back(static_cast<int>(k));
      m.shapes.push_back(o.shape);
      const double reach = norm(halfCell) * 1.02;
      forShapeCells(o.shape, reach);
      continue;
    }
    if (!m.device) {
      m.device = rtcNewDevice(nullptr);
      if (!m.device) throw Error("geometry: cannot create the Embree device");
      rtcSetDeviceMemoryMonitorFunction(m.device, &Impl::monitor, &m);
      m.scene = rtcNewScene(m.device);
      // Watertight: a ray through the edge of two triangles hits one of them (a missed
      // crossing would leave the ray in the wrong medium).
      // Context filters: Geometry::intersect gathers the candidates Embree cannot order in float.
      rtcSetSceneFlags(m.scene, RTC_SCENE_FLAG_ROBUST | RTC_SCENE_FLAG_CONTEXT_FILTER_FUNCTION);
    }
    m.meshObjects.push_back(static_cast<int>(k));
    const TriangleMesh& mesh = o.mesh;
    RTCGeometry g = rtcNewGeometry(m.device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                           3 * sizeof(float), mesh.vertices.size()));
    auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                              3 * sizeof(unsigned), mesh.triangles.size()));
    if (!vb || !ib) throw Error(o.name + ": Embree could not allocate the mesh buffers");
    for (std::size_t i = 0; i < mesh.vertices.size(); ++i)
      for (int c = 0; c < 3; ++c) vb[3 * i + c] = static_cast<float>(mesh.vertices[i][c]);
    for (std::size_t i = 0; i < mesh.triangles.size(); ++i)
      for (int c = 0; c < 3; ++c) ib[3 * i + c] = mesh.triangles[i][c];
    rtcCommitGeometry(g);
    const unsigned id = rtcAttachGeometry(m.scene, g);
    rtcReleaseGeometry(g);
    if (m.geomToObject.size() <= id) m.geomToObject.resize(id + 1, -1);
    m.geomToObject[id] = static_cast<int>(k);
    m.triangles += mesh.triangles.size();
    for (const auto& t : mesh.triangles) {
      const Vec3 &a = mesh.vertices[t[0]], &b = mesh.vertices[t[1]], &c = mesh.vertices[t[2]];
      Box tb{{std::fmin(a.x, std::fmin(b.x, c.x)), std::fmin(a.y, std::fmin(b.y, c.y)), std::fmin(a.z, std::fmin(b.z, c.z))},
             {std::fmax(a.x, std::fmax(b.x, c.x)), std::fmax(a.y, std::fmax(b.y, c.y)), std::fmax(a.z, std::fmax(b.z, c.z))}};
      forCells(tb, [&](const Vec3& cc) { return triangleBoxOverlap(cc, margin, a, b, c); });
    }
  }
  if (mSearch == ShapeSearch::Hierarchy) {
    std::vector<ShapeBvh::Item> items;
    for (std::size_t slot = 0; slot < m.shapes.size(); ++slot) {
      const Box& b = m.bounds[m.slotObject[slot]];
      if (boxable(m.shapes[slot], b)) {
        items.push_back({static_cast<int>(slot), b});
        m.boxedSlots.push_back(static_cast<int>(slot));
        if (slot < 32) m.boxedMask |= 1u << slot;
      }
      else m.looseSlots.push_back(static_cast<int>(slot));
    }
    m.bvh = ShapeBvh(std::move(items));
    std::vector<int> frameSlot;  // the first slot of each frame
    for (std::size_t slot = 0; slot < m.shapes.size(); ++slot) {
      const Shape& sh = m.shapes[slot];
      int f = -1;
      if (sh.type == ShapeType::Cylinder) {
        for (std::size_t k = 0; k < frameSlot.size() && f < 0; ++k) {
          const Shape& o = m.shapes[frameSlot[k]];
          if (std::memcmp(&o.center, &sh.center, sizeof(Vec3)) == 0 && std::memcmp(&o.axis, &sh.axis, sizeof(Vec3)) == 0)
            f = static_cast<int>(k);
        }
        if (f < 0) {
          f = static_cast<int>(frameSlot.size());
          frameSlot.push_back(static_cast<int>(slot));
        }
      }
      m.frameOf.push_back(f);
    }
    m.buildNest(mScene);
  }
  m.findSharedFaces(mObjects);
  if (m.scene) {
    rtcSetSceneBuildQuality(m.scene, RTC_BUILD_QUALITY_HIGH);
    rtcCommitScene(m.scene);
    if (rtcGetDeviceError(m.device) != RTC_ERROR_NONE) throw Error("geometry: Embree failed to build the scene");
  }
  mBuildSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

Geometry::~Geometry() = default;

void Geometry::countQuery() const { ++mQueries->perThread.local().n; }

std::uint64_t Geometry::queries() const {
  std::uint64_t n = 0;
  for (const auto& s : mQueries->perThread) n += s.n;
  return n;
}

void Geometry::resetQueries() const {
  for (auto& s : mQueries->perThread) s.n = 0;
}

std::size_t Geometry::triangleCount() const { return mImpl->triangles; }
std::size_t Geometry::nestedShapes() const {
  const Impl::Nest& n = mImpl->nest;
  if (!n.on) return 0;
  std::size_t k = 0;
  for (std::size_t i = 0; i < mImpl->shapes.size(); ++i) k += !(n.always >> i & 1u);
  return k;
}
std::size_t Geometry::maskCells() const { return mImpl->mask->activeVoxelCount(); }
std::size_t Geometry::memoryBytes() const {
  std::size_t b = mImpl->mask->memUsage();
  for (const SceneObject& o : mObjects) b += o.mesh.memoryBytes();  // our copy of each mesh
  return b + embreeBytes();
}

std::size_t Geometry::embreeBytes() const {
  return static_cast<std::size_t>(std::max<std::int64_t>(0, mImpl->embreeBytes.load()));
}

std::size_t Geometry::embreePeakBytes() const {
  return static_cast<std::size_t>(std::max<std::int64_t>(0, mImpl->embreePeak.load()));
}

bool Geometry::mayHit(const Box& box) const {
  const Impl& m = *mImpl;
  // Only cells within the scene box (and a hundredth of a cell around it) are ever on, as the
  // mask is built: the box is clipped to them first, so that no cell that can be on is left
  // out, and the cell numbers of a huge box (the reach of a very curved step) stay within int
  // (UBSan, float-cast-overflow, in clang's build of the tests). A box reaching far out of the
  // scene now has its cells in the scene looked up, where before it went to the query.
  Box clip;
  for (int i = 0; i < 3; ++i) {
    clip.lo[i] = std::fmax(box.lo[i], mScene.lo[i] - 0.01 * mCell);
    clip.hi[i] = std::fmin(box.hi[i], mScene.hi[i] + 0.01 * mCell);
    if (!(clip.lo[i] <= clip.hi[i])) return std::isnan(box.lo[i]) || std::isnan(box.hi[i]);
  }
  const openvdb::Coord lo = m.cellOf(clip.lo, mCell), hi = m.cellOf(clip.hi, mCell);
  const openvdb::Int64 count = openvdb::Int64(hi.x() - lo.x() + 1) * (hi.y() - lo.y() + 1) * (hi.z() - lo.z() + 1);
  if (count > 512) return true;  // a long stretch: let the query decide
  // One accessor per thread and geometry: it caches the path to the last leaf, so the few cells
  // of consecutive steps cost a node lookup, not a walk from the root.
  struct Cache {
    std::uint64_t owner = 0;
    std::unique_ptr<openvdb::MaskGrid::ConstAccessor> acc;
  };
  static thread_local Cache cache;
  if (cache.owner != m.id) {
    cache.acc = std::make_unique<openvdb::MaskGrid::ConstAccessor>(m.mask->getConstAccessor());
    cache.owner = m.id;
  }
  auto& acc = *cache.acc;
  for (int x = lo.x(); x <= hi.x(); ++x)
    for (int y = lo.y(); y <= hi.y(); ++y)
      for (int z = lo.z(); z <= hi.z(); ++z)
        if (acc.isValueOn(openvdb::Coord(x, y, z))) return true;
  return false;
}

bool Geometry::mayTouch(const Box& box, double margin) const {
  const Impl& m = *mImpl;
  Box wide = box;
  for (int i = 0; i < 3; ++i) {
    wide.lo[i] -= margin;
    wide.hi[i] += margin;
  }
  for (int k : m.meshObjects)
    if (ShapeBvh::pad(m.bounds[k]).overlaps(wide)) return true;
  if (mSearch == ShapeSearch::Brute) {
    for (int obj : m.shapeObjects)
      if (mObjects[obj].shape.mayTouch(box, margin)) return true;
    return false;
  }
  for (int slot : m.looseSlots)
    if (m.shapes[slot].mayTouch(box, margin)) return true;
  return m.bvh.overlap(wide, [&](int slot) { return m.shapes[slot].mayTouch(box, margin); });
}

namespace {
/// The re-hit rule: a hit on the object left (or on one of the others of a shared crossing) at
/// u <= uIgnore (in units of the segment) on a face whose level at the start is within onSurface.
GRIN_INLINE bool isRehit(const StartSurface& start, double uIgnore, double onSurface, int obj, double u,
                         double faceLevelAtA) {
  auto ignored = [&]() GRIN_LAMBDA_INLINE {
    if (obj == start.object) return true;
    for (int i = 0; i < start.nAlso; ++i)
      if (start.also[i] == obj) return true;
    return false;
  };
  return ignored() && u <= uIgnore && std::fabs(faceLevelAtA) <= onSurface;
}
}  // namespace

/// One query of intersect: the segment a -> a + dir and the surface it starts on, with the
/// thresholds of the re-hit rule in units of the segment (one division).
struct Geometry::Query {
  const Vec3& a;
  const Vec3& b;
  Vec3 dir;
  double len, invLen;
  double uIgnore;    ///< start.distance over the segment's length
  double onSurface;  ///< start.onSurface, or its default
  StartSurface start;
  GRIN_INLINE bool rehit(int obj, double u, double faceLevelAtA) const {
    return isRehit(start, uIgnore, onSurface, obj, u, faceLevelAtA);
  }
};

GRIN_INLINE bool Geometry::intersectMeshes(const Query& q, double& best, SurfaceHit& hit) const {
  const Impl& m = *mImpl;
  const Vec3& a = q.a;
  const Vec3& b = q.b;
  const Vec3 dir = q.dir;
  const double len = q.len;
  // Embree finds the nearest triangle in float; the crossing is recomputed in double on
  // its plane. Float cannot order crossings closer than its precision (two faces at a rim 1e-9
  // apart), so every triangle Embree meets within that window of its nearest is gathered and
  // the first in double wins; re-hits of the surface just left are skipped there.
  struct Gather {
    RTCIntersectContext ctx;  // first: Embree hands the filter this address
    const Geometry* g;
    const Geometry::Query* q;
    double best, uBehind;
    SurfaceHit hit;
    bool found = false;
    /// Candidates of two objects in the window: a face of another mesh may coincide.
    int firstObject = -1;
    bool twoObjects = false;
    static void filter(const RTCFilterFunctionNArguments* args) {
      auto* c = reinterpret_cast<Gather*>(args->context);
      for (unsigned i = 0; i < args->N; ++i) {
        if (!args->valid[i]) continue;
        args->valid[i] = 0;  // go on: every candidate in the window is seen
        const unsigned geom = RTCHitN_geomID(args->hit, args->N, i);
        const unsigned prim = RTCHitN_primID(args->hit, args->N, i);
        const int obj = c->g->mImpl->geomToObject[geom];
        const TriangleMesh& mesh = c->g->mObjects[obj].mesh;
        const Vec3& v0 = mesh.vertices[mesh.triangles[prim][0]];
        const Vec3 n = mesh.normal(prim);
        const double dn = dot(c->q->dir, n);
        double u = dn != 0 ? dot(v0 - c->q->a, n) / dn : double(RTCRayN_tfar(args->ray, args->N, i));
        if (!std::isfinite(u)) u = RTCRayN_tfar(args->ray, args->N, i);
        // Behind the start (a plane the segment starts beyond, met through float's rounding)
        // is no crossing, unless within the landing tolerance.
        if (u < 0) {
          if (!(u >= -c->uBehind)) continue;
          u = 0;
        }
        if (c->q->rehit(obj, u, dot(c->q->a - v0, n))) continue;
        if (c->firstObject < 0) c->firstObject = obj;
        else if (obj != c->firstObject) c->twoObjects = true;
        if (!(u < c->best)) continue;
        c->best = u;
        c->hit.u = u;
        c->hit.normal = n;
        c->hit.object = obj;
        c->hit.prim = prim;
        c->found = true;
      }
    }
  };
  double amax = 0;
  for (int i = 0; i < 3; ++i) amax = std::fmax(amax, std::fmax(std::fabs(a[i]), std::fabs(b[i])));
  // Float's rounding of t (8 ulp of the coordinates, with room), in units of the segment. Embree
  // is asked about the segment widened by it at both ends, so that a crossing just inside either
  // end is not lost to rounding (consecutive chords meet at such points); the crossing's u is
  // then computed in double from a, and one behind a (beyond the landing tolerance) is none.
  const double window = 1e-6 * (amax + len) / len;
  const Vec3 aWide = a - dir * window;  // Embree's t = u + window
  double tnear = 0;
  const double meshBest = std::fmax(best, 1.0 + window);
  for (int tries = 0; tries < 8; ++tries) {
    unsigned geom, prim;
    double t;
    countQuery();
    if (!m.embreeHit(aWide, dir, tnear, meshBest + window, geom, prim, t)) break;
    Gather gather;
    rtcInitIntersectContext(&gather.ctx);
    gather.ctx.filter = &Gather::filter;
    gather.g = this;
    gather.q = &q;
    gather.best = meshBest;
    gather.uBehind = q.onSurface / len;
    countQuery();
    m.embreeHit(aWide, dir, std::max(tnear, t - window), std::min(meshBest + window, t + window),
                geom, prim, t, &gather.ctx);
    if (gather.found) {
      best = gather.best;
      hit = gather.hit;
      hit.point = a + dir * hit.u;
      hit.shared = gather.twoObjects || m.faceShared[hit.object] != 0;
      return true;
    }
    tnear = t + window;  // only re-hits there
  }
  return false;
}

// The shape search is intersect's own body, not a function of its own as the mesh search is: as
// a function of its own, inline or not, the same code is slower per query (docs/architecture.md).
bool Geometry::intersect(const Vec3& a, const Vec3& b, SurfaceHit& hit, const StartSurface& start) const {
  const Impl& m = *mImpl;
  const int ignoreObject = start.object, nAlsoIgnore = start.nAlso;
  const Vec3 dir = b - a;
  const double len = norm(dir);
  if (!(len > 0)) return false;
  const double invLen = 1 / len;  // (the thresholds below in units of the segment: one division)
  const double uIgnore = start.distance * invLen;
  const double onSurface = start.onSurface > 0 ? start.onSurface : 1e-11 * m.diagonal;
  auto rehit = [&](int obj, double u, double faceLevelAtA) {
    return isRehit(start, uIgnore, onSurface, obj, u, faceLevelAtA);
  };
  bool found = false;
  double best = 1.0 + 1e-6;  // a little past the end: Embree gives no guarantee at tfar

  // Meshes first (scenes of analytic shapes only skip Embree); the shapes are then searched up to
  // the mesh crossing found, a shape's crossing winning at equal u.
  if (m.scene) {
    const Query q{a, b, dir, len, invLen, uIgnore, onSurface, start};
    found = intersectMeshes(q, best, hit);
  }

  // Analytic shapes: exact. The result is that of trying every shape in object order: the
  // nearest crossing, a shape's before a mesh's at equal u, and of shapes at equal u the last.
  bool shapeFound = false;
  // (`frame`: a cylinder's axis frame of the segment, computed already.)
  // A crossing that ties the best of a shape later in the loop's order (met in another order
  // than the loop's) is passed over; any other is kept as the best.
  auto ties = [&](int obj, double t) GRIN_LAMBDA_INLINE { return t == best && shapeFound && obj < hit.object; };
  // A cylinder side's normal (the point's offset from the axis) is normalised only for the
  // crossing kept in the end: crossingNormal's arithmetic, once.
  bool radialKept = false;
  auto keep = [&](int obj, double t, const Vec3& n, int face) GRIN_LAMBDA_INLINE {
    best = t;
    hit.u = t;
    hit.normal = n;
    hit.object = obj;
    hit.prim = static_cast<unsigned>(face);
    found = shapeFound = true;
    radialKept = false;
  };
  auto tryShape = [&](int obj, const Shape& s, const AxisFrame* frame) GRIN_LAMBDA_INLINE {
    double tmin = 0, t;
    Vec3 n;
    int face;
    if (frame) {  // a cylinder: its crossings solved once, then taken in turn past the re-hits
      Shape::Crossing cr[4];
      const int nc = s.cylinderCrossings(*frame, cr);
      for (int k = 0; k < 4; ++k) {
        const int pick = Shape::firstCrossing(cr, nc, tmin, best);
        if (pick < 0) return;
        t = cr[pick].t;
        face = cr[pick].face;
        // (The face's level at a from the frame: faceLevel's arithmetic, so its bits; only
        // where a re-hit is possible.)
        if ((obj == ignoreObject || nAlsoIgnore > 0) && t <= uIgnore &&
            rehit(obj, t, face == 0 ? std::sqrt(frame->C0) - s.radius : (face == 2 ? frame->oz : -frame->oz) - 0.5 * s.length)) {
          tmin = t;
          continue;
        }
        if (!ties(obj, t)) {
          const Shape::Crossing& c = cr[pick];
          keep(obj, t, c.face == 0 ? frame->oq + frame->dq * c.t : s.crossingNormal(*frame, c), face);
          radialKept = c.face == 0;
        }
        return;
      }
      return;
    }
    // At most four crossings (a box's faces, a sphere's two): skip the re-hits.
    for (int k = 0; k < 4 && s.intersect(a, dir, tmin, best, t, n, face); ++k) {
      if ((obj == ignoreObject || nAlsoIgnore > 0) && t <= uIgnore && rehit(obj, t, s.faceLevel(face, a))) { tmin = t; continue; }
      if (!ties(obj, t)) keep(obj, t, n, face);
      break;
    }
  };
  if (mSearch == ShapeSearch::Brute) {
    for (int obj : m.shapeObjects) tryShape(obj, mObjects[obj].shape, nullptr);
  } else {
    // Each shape gets a lower bound on the u of any crossing of it (below), and a shape whose
    // bound exceeds the best crossing so far cannot be met first: nested shapes, whose boxes all
    // hold a, are mostly passed over by that (a margin far above the rounding of the crossings
    // keeps every shape that could tie or win, so the result is the brute search's bit for bit).
    const double margin = 1e-7 * (len + m.diagonal + maxOf(std::fabs(a.x), maxOf(std::fabs(a.y), std::fabs(a.z))));
    const double mu = margin * invLen;
    constexpr int kFrames = 8;  // axis frames kept per search (more: computed per cylinder)
    // A frame with what every cylinder on it shares: the distance of a from the axis and the
    // ray's speed across it and along it. (Left uninitialised until a cylinder of that frame asks for it.)
    struct Across {
      AxisFrame f;
      double rho, invLat, invDz;  // (1 / 0 = inf: no crossing of the side or of a cap plane)
    };
    union Frames {
      Frames() {}
      Across x[kFrames];
    } frames;
    unsigned haveFrame = 0;
    // The frame and rho (for levels and crossings); invLat and invDz only once a bound asks.
    unsigned haveSpeed = 0;
    auto across = [&](const Shape& s, int f, Across& own) GRIN_LAMBDA_INLINE -> Across& {
      Across* x = &own;
      if (f < kFrames) {
        x = &frames.x[f];
        if (haveFrame >> f & 1u) return *x;
        haveFrame |= 1u << f;
      }
      x->f = axisFrame(s.center, s.axis, a, dir);
      x->rho = std::sqrt(x->f.C0);
      if (f >= kFrames) {
        x->invLat = 1 / std::sqrt(x->f.A);
        x->invDz = 1 / x->f.dz;
      }
      return *x;
    };
    auto acrossWithSpeed = [&](const Shape& s, int f, Across& own) GRIN_LAMBDA_INLINE -> const Across& {
      Across& x = across(s, f, own);
      if (f < kFrames && !(haveSpeed >> f & 1u)) {
        haveSpeed |= 1u << f;
        x.invLat = 1 / std::sqrt(x.f.A);
        x.invDz = 1 / x.f.dz;
      }
      return x;
    };
    // The lower bound, in units of the segment. A cylinder: its side is crossed only where the
    // distance from the axis, which changes by at most `lat` a unit of u, has gone from rho to
    // the radius (and not at all if the lateral quadratic has no root, or the ray leaves the
    // axis from outside the radius); a cap only where its plane is crossed inside the disk. Other
    // shapes: |level(a)| / len, since |level| is at most the distance to the surface.
    auto lowerBound = [&](int slot, Across& own, const Across*& fr) GRIN_LAMBDA_INLINE {
      const Shape& s = m.shapes[slot];
      const int f = m.frameOf[slot];
      if (f < 0) {
        fr = nullptr;
        return std::fabs(s.level(a)) / len;
      }
      const Across& x = acrossWithSpeed(s, f, own);
      fr = &x;
      const double R2 = s.radius * s.radius, c = x.f.C0 - R2;
      double lb = INFINITY;
      if (x.f.A > 0) {
        const double disc = x.f.B * x.f.B - 4 * x.f.A * c;
        const bool leaving = c > 1e-9 * R2 && x.f.B >= 0;  // outside, moving away from the axis
        if (!leaving && disc >= -1e-9 * (x.f.B * x.f.B + std::fabs(4 * x.f.A * c)))
          lb = std::fabs(x.rho - s.radius) * x.invLat;
      }
      if (x.f.dz != 0) {
        const double hl = 0.5 * s.length;
        for (double sg : {-1.0, 1.0}) {
          const double t = (sg * hl - x.f.oz) * x.invDz;
          if (t > -mu && t < lb && norm2(x.f.oq + x.f.dq * t) <= R2 * (1 + 1e-9) + margin * margin)
            lb = maxOf(t, 0.0);
        }
      }
      return lb;
    };
    // A few shapes that nest: only those of a's region can be met first (Impl::Nest).
    std::uint32_t tryMask = ~0u;
    const bool few = m.boxedSlots.size() <= kFewShapes;
    if (few && m.nest.on) {
      const Impl::Nest& nest = m.nest;
      union Own {
        Own() {}
        Across x;
      } own;
      // The shape's level at a (a cylinder's from the frame the bounds below use too).
      auto levelAt = [&](int slot) GRIN_LAMBDA_INLINE {
        const Shape& s = m.shapes[slot];
        if (m.frameOf[slot] < 0) return s.level(a);
        const Across& x = across(s, m.frameOf[slot], own.x);
        return maxOf(x.rho - s.radius, std::fabs(x.f.oz) - 0.5 * s.length);
      };
      // Which side of the closed shape in `slot` the segment runs on just after a, where a lies
      // within nest.near of its surface: +1 outside, -1 inside, 0 unsure (then both regions
      // are searched). A cylinder's (from its frame `x`; other shapes: 0): clearly outside or
      // inside by more than `sure` (then no crossing of it near a is a re-hit); on its surface,
      // outside when a face there heads out (a line leaves a convex shape once: neither the shape
      // nor anything inside it is met again), inside when it lies inside (level <= 0), every
      // face there heads in and the side is not left again within the re-hit distance (which
      // would let the search pass over that exit as a re-hit and meet the shape's parent).
      const double sure = maxOf(nest.tol, onSurface);
      auto sideLeft = [&](int slot, const Across* x) GRIN_LAMBDA_INLINE -> int {
        if (!x) return 0;
        const Shape& s = m.shapes[slot];
        const double hl = 0.5 * s.length;
        const double l0 = x->rho - s.radius, l1 = -x->f.oz - hl, l2 = x->f.oz - hl;
        const double lmax = maxOf(l0, maxOf(l1, l2));
        if (lmax > sure) return 1;
        if (lmax < -sure) return -1;
        if (!(lmax >= -sure)) return 0;  // NaN
        const bool on0 = l0 >= -sure, on1 = l1 >= -sure, on2 = l2 >= -sure;
        if ((on0 && x->f.B > 0) || (on1 && x->f.dz < 0) || (on2 && x->f.dz > 0)) return 1;
        // Heading in from just outside, it may pass the face's rim and stay outside.
        if (lmax > 0 || (on1 && !(x->f.dz > 0)) || (on2 && !(x->f.dz < 0))) return 0;
        if (on0) {
          if (!(x->f.B < 0 && x->f.A > 0)) return 0;
          const double c = x->f.C0 - s.radius * s.radius, disc = x->f.B * x->f.B - 4 * x->f.A * c;
          if (!(disc > 0)) return 0;
          const double exit = (-x->f.B + std::sqrt(disc)) / (2 * x->f.A);
          if (!(exit > 2 * uIgnore)) return 0;
        }
        return -1;
      };
      int node = 0;
      // The surface just left says where a is, when a is near it.
      if (ignoreObject >= 0 && ignoreObject < static_cast<int>(nest.hints.size()) &&
          nest.hints[ignoreObject].slot >= 0) {
        const Impl::Nest::Hint& h = nest.hints[ignoreObject];
        if (std::fabs(levelAt(h.slot)) <= nest.near) {
          // The region the segment starts in: outside or inside the shape left, where its side
          // is sure (sideLeft), else either.
          const int side = sideLeft(h.slot, m.frameOf[h.slot] < 0 ? nullptr : &across(m.shapes[h.slot], m.frameOf[h.slot], own.x));
          const bool outside = side > 0 || h.inner < 0, inside = side < 0 && h.inner >= 0;
          tryMask = (inside ? 0u : nest.cand[h.outer]) | (outside ? 0u : nest.cand[h.inner]) | nest.always;
          node = -1;
        }
      }
      for (; node >= 0;) {
        int next = -1;
        bool near = false;
        for (int k = nest.kidsBegin[node]; k < nest.kidsBegin[node + 1]; ++k) {
          const int child = nest.kids[k];
          const double l = levelAt(nest.nodeSlot[child]);
          if (l < -nest.tol) { next = child; break; }
          if (l <= nest.tol) {
            // Near a face that others coincide with, a point may lie in any of their regions.
            if (m.faceShared[m.slotObject[nest.nodeSlot[child]]]) { node = -1; break; }
            next = child; near = true; break;
          }
          if (std::isnan(l)) { node = -1; break; }
        }
        if (node < 0) break;  // a not finite: every shape
        if (next < 0) { tryMask = nest.cand[node] | nest.always; break; }
        if (near) { tryMask = nest.cand[node] | nest.cand[next] | nest.always; break; }
        node = next;
      }
    }
    for (int slot : m.looseSlots)
      if (tryMask >> (slot & 31) & 1u) tryShape(m.slotObject[slot], m.shapes[slot], nullptr);
    // A few shapes: every bound first, then the shapes in the order of their bounds until the
    // next bound is past the best crossing (the boxes would cost more than they save).
    if (few) {
      struct Candidate {
        double lb;
        int slot;
        const Across* fr;
      };
      Candidate cand[kFewShapes];
      union Own {
        Own() {}
        Across x[kFewShapes];
      } own;
      int nc = 0;
      auto bound = [&](int slot) GRIN_LAMBDA_INLINE {
        const Across* fr;
        const double lb = lowerBound(slot, own.x[nc], fr);
        if (!(lb <= best + mu)) return;
        int i = nc++;
        for (; i > 0 && cand[i - 1].lb > lb; --i) cand[i] = cand[i - 1];
        cand[i] = {lb, slot, fr};
      };
      // At most kTryAll (3) bits: three lowest cleared leave none (no popcnt in an SSE2 build).
      std::uint32_t rest = tryMask & m.boxedMask;
      for (int i = 0; i < kTryAll; ++i) rest &= rest - 1;
      if (m.shapes.size() <= 32 && rest == 0) {
        // So few (a nested shell's region: the shell, its parent and its child) that bounding
        // them costs more than it saves: each is tried (the same first crossing: the bounds
        // only pass over shapes that cannot hold it, and tryShape keeps the loop's order at ties).
        for (std::uint32_t bits = tryMask & m.boxedMask; bits; bits &= bits - 1) {
          const int slot = __builtin_ctz(bits), f = m.frameOf[slot];
          tryShape(m.slotObject[slot], m.shapes[slot], f < 0 ? nullptr : &across(m.shapes[slot], f, own.x[nc++]).f);
        }
        nc = 0;
      } else if (m.shapes.size() <= 32) {  // the slots to bound as bits, in slot order
        for (std::uint32_t bits = tryMask & m.boxedMask; bits; bits &= bits - 1)
          bound(__builtin_ctz(bits));
      } else {
        for (int slot : m.boxedSlots) bound(slot);
      }
      for (int i = 0; i < nc && cand[i].lb <= best + mu; ++i)
        tryShape(m.slotObject[cand[i].slot], m.shapes[cand[i].slot], cand[i].fr ? &cand[i].fr->f : nullptr);
    } else {
      double uMax = best;
      auto visit = [&](int slot, double& u) {
        union Own {
          Own() {}
          Across x;
        } own;
        const Across* fr;
        if (!(lowerBound(slot, own.x, fr) <= best + mu)) return;
        tryShape(m.slotObject[slot], m.shapes[slot], fr ? &fr->f : nullptr);
        u = best;
      };
      m.bvh.segment(a, dir, uMax, visit);
    }
  }
  if (shapeFound) {
    hit.point = a + dir * hit.u;
    if (radialKept) hit.normal = normalize(hit.normal);
    hit.shared = (m.faceShared[hit.object] >> (hit.prim & 7u)) & 1u;
  }
  return found;
}

// ---------------------------------------------------------------------------------------------
// From a scene file

namespace {

/// The surface mask examines, for each shape, the cells of its box and, for each triangle, the
/// cells of its box (Geometry::Geometry). At most this many in all: a build of a few seconds.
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

}  // namespace

SceneObject SceneObject::fromJson(const Field& f, std::size_t i, std::unordered_set<std::string>& names,
                                  const std::function<int(const Field&)>& medium, int ambient) {
  f.allowOnly({"name", "shape", "mesh", "inside", "outside", "surface", "albedo"});
  SceneObject o;
  o.name = f.has("name") ? f.at("name").string() : "object " + std::to_string(i);
  // Receivers and messages find objects by name: two of one name would be one of them.
  if (!names.insert(o.name).second) (f.has("name") ? f.at("name") : f).fail("another object is named \"" + o.name + "\"");
  if (f.has("shape") == f.has("mesh")) f.fail("needs exactly one of \"shape\" and \"mesh\"");
  if (f.has("shape")) {
    o.shape = Shape::fromJson(f.at("shape"));
  } else {
    o.isMesh = true;
    o.mesh = TriangleMesh::fromJson(f.at("mesh"));
  }
  o.insideMedium = f.has("inside") ? medium(f.at("inside")) : ambient;
  o.outsideMedium = f.has("outside") ? medium(f.at("outside")) : ambient;
  o.mediaDeclared = f.has("inside") || f.has("outside");
  if (o.isMesh && o.insideMedium != o.outsideMedium) {
    const std::string fault = o.mesh.closureFault();
    if (!fault.empty()) f.at("mesh").fail(fault);
  }
  const std::string kind = f.has("surface") ? f.at("surface").string() : "dielectric";
  bool known = false;
  for (SurfaceKind k : {SurfaceKind::Dielectric, SurfaceKind::Mirror, SurfaceKind::Diffuse, SurfaceKind::Absorber,
                        SurfaceKind::Receiver})
    if (kind == surfaceKindName(k)) { o.kind = k; known = true; }
  if (!known)
    f.at("surface").fail("unknown surface \"" + kind + "\" (known: dielectric, mirror, diffuse, absorber, receiver)");
  if (f.has("albedo")) {
    o.albedo = f.at("albedo").number();
    if (!(o.albedo >= 0 && o.albedo <= 1)) f.at("albedo").fail("must be in [0, 1]");
  }
  return o;
}

std::shared_ptr<Geometry> Geometry::fromJson(const Field& root, const Box& bounds,
                                             const std::function<int(const Field&)>& medium, int ambient) {
  const Field list = root.at("objects");
  std::vector<SceneObject> objects;
  std::unordered_set<std::string> names;
  for (std::size_t i = 0; i < list.array().size(); ++i)
    objects.push_back(SceneObject::fromJson(list.at(i), i, names, medium, ambient));
  double cell = bounds.extent()[0];
  for (int k = 1; k < 3; ++k) cell = std::fmax(cell, bounds.extent()[k]);
  cell /= 200;
  if (root.has("geometry")) {
    const Field g = root.at("geometry");
    g.allowOnly({"cell"});
    if (g.has("cell")) cell = g.at("cell").positive();
  }
  checkCellWork(objects, bounds, cell,
                root.has("geometry") && root.at("geometry").has("cell") ? root.at("geometry").at("cell")
                                                                        : root);
  return std::make_shared<Geometry>(std::move(objects), bounds, cell);
}

bool Geometry::hasSharedFaces() const { return mImpl->anyShared; }

bool Geometry::sharedCrossing(const SurfaceHit& hit, const Vec3& p, const Vec3& d, SharedCrossing& out) const {
  const Impl& m = *mImpl;
  const SceneObject& ho = mObjects[hit.object];
  if (ho.kind != SurfaceKind::Dielectric) return false;
  const double tol = kCoincide * m.diagonal;
  const FaceSurface hs = ho.isMesh ? planeThrough(hit.normal, ho.mesh.vertices[ho.mesh.triangles[hit.prim][0]])
                                   : faceSurface(ho.shape, static_cast<int>(hit.prim));
  struct Member {
    int object;
    unsigned prim;
    Vec3 normal;
  };
  // (One list a thread, reused: no allocation per crossing.)
  static thread_local std::vector<Member> members;
  members.clear();
  members.push_back({hit.object, hit.prim, hit.normal});
  auto has = [&](int obj) {
    for (const Member& x : members)
      if (x.object == obj) return true;
    return false;
  };
  // Shapes: the faces found at load to coincide with the hit's (for a mesh's triangle, with some
  // triangle of it: the plane is checked), where p lies on them.
  bool meshPartner = ho.isMesh;
  const Impl::Partner key{hit.object, ho.isMesh ? 0 : static_cast<int>(hit.prim), -1, -1};
  for (auto it = std::lower_bound(m.partners.begin(), m.partners.end(), key);
       it != m.partners.end() && it->object == key.object && it->face == key.face; ++it) {
    const SceneObject& o = mObjects[it->other];
    if (it->otherFace < 0) { meshPartner = true; continue; }
    if (o.kind != SurfaceKind::Dielectric || has(it->other)) continue;
    if ((!ho.isMesh || sameSurface(hs, faceSurface(o.shape, it->otherFace), tol)) && onFace(o.shape, it->otherFace, p))
      members.push_back({it->other, static_cast<unsigned>(it->otherFace), faceNormal(o.shape, it->otherFace, p)});
  }
  // Meshes: the triangles the line crosses near p (every candidate, through a filter), on the
  // surface of the hit's face.
  if (meshPartner && m.scene && m.triangles > 0 && hs.kind == FaceSurface::Plane) {
    struct Collect {
      RTCIntersectContext ctx;  // first: Embree hands the filter this address
      std::vector<std::pair<unsigned, unsigned>> found;
      static void filter(const RTCFilterFunctionNArguments* args) {
        auto* c = reinterpret_cast<Collect*>(args->context);
        for (unsigned i = 0; i < args->N; ++i) {
          if (!args->valid[i]) continue;
          args->valid[i] = 0;
          if (c->found.size() < 256)
            c->found.emplace_back(RTCHitN_geomID(args->hit, args->N, i), RTCHitN_primID(args->hit, args->N, i));
        }
      }
    } collect;
    rtcInitIntersectContext(&collect.ctx);
    collect.ctx.filter = &Collect::filter;
    double amax = 0;
    for (int i = 0; i < 3; ++i) amax = std::fmax(amax, std::fabs(p[i]));
    const double w = 1e-6 * (amax + m.diagonal);
    const Vec3 u = normalize(d);
    unsigned geom, prim;
    double t;
    countQuery();
    m.embreeHit(p - u * w, u * (2 * w), 0.0, 1.0, geom, prim, t, &collect.ctx);
    for (const auto& [g, tri] : collect.found) {
      const int obj = m.geomToObject[g];
      const SceneObject& o = mObjects[obj];
      if (o.kind != SurfaceKind::Dielectric || has(obj)) continue;
      const Vec3 n = o.mesh.normal(tri);
      if (sameSurface(hs, planeThrough(n, o.mesh.vertices[o.mesh.triangles[tri][0]]), tol))
        members.push_back({obj, tri, n});
    }
  }
  if (members.size() < 2) return false;
  // The order of the crossings: the faces left, innermost first, then those entered, outermost
  // first. Inner and outer as mediumAt nests objects: by the volume of their boxes.
  int inSmall = -1, inLarge = -1, outSmall = -1, outLarge = -1;
  auto smaller = [&](int i, int j) {  // i before j inward (equal boxes: the first object)
    const double vi = boxVolume(m.bounds[members[i].object]), vj = boxVolume(m.bounds[members[j].object]);
    return vi < vj || (vi == vj && members[i].object < members[j].object);
  };
  for (int i = 0; i < static_cast<int>(members.size()); ++i) {
    const bool entering = dot(d, members[i].normal) < 0;
    int& lo = entering ? inSmall : outSmall;
    int& hi = entering ? inLarge : outLarge;
    if (lo < 0 || smaller(i, lo)) lo = i;
    if (hi < 0 || smaller(hi, i)) hi = i;
  }
  const int last = inSmall >= 0 ? inSmall : outLarge;
  const SceneObject& lo = mObjects[members[last].object];
  out.object = members[last].object;
  out.prim = members[last].prim;
  out.normal = members[last].normal;
  out.entering = inSmall >= 0;
  out.mediumAfter = out.entering ? lo.insideMedium : lo.outsideMedium;
  out.mediumBefore = outSmall >= 0 ? mObjects[members[outSmall].object].insideMedium
                                   : mObjects[members[inLarge].object].outsideMedium;
  out.firstObject = members[outSmall >= 0 ? outSmall : inLarge].object;
  out.objects.clear();
  for (const Member& x : members) out.objects.push_back(x.object);
  return true;
}

double Geometry::surfaceLevel(const SurfaceHit& hit, const Vec3& p) const {
  const SceneObject& o = mObjects[hit.object];
  if (!o.isMesh) return o.shape.faceLevel(static_cast<int>(hit.prim), p);
  const auto& tri = o.mesh.triangles[hit.prim];
  return dot(p - o.mesh.vertices[tri[0]], hit.normal);
}

int Geometry::mediumAt(const Vec3& p, int ambient) const {
  const Impl& m = *mImpl;
  int best = -1;
  double bestVolume = INFINITY;
  // The smallest box, the first object of equal volume (whatever order the objects come in).
  auto consider = [&](int k) {
    const double volume = boxVolume(m.bounds[k]);
    if (volume < bestVolume || (volume == bestVolume && k < best)) { bestVolume = volume; best = k; }
  };
  if (mSearch == ShapeSearch::Brute) {
    for (int k : m.shapeObjects)
      if (mObjects[k].shape.closed() && mObjects[k].shape.level(p) < 0) consider(k);
  } else {
    auto tryShape = [&](int slot) {
      const Shape& s = m.shapes[slot];
      if (s.closed() && s.level(p) < 0) consider(m.slotObject[slot]);
    };
    for (int slot : m.looseSlots) tryShape(slot);
    m.bvh.point(p, tryShape);
  }
  // A direction with no special alignment, for the parity count.
  const Vec3 dir = normalize(Vec3(0.5773502, 0.5773603, 0.5773404)) * (mScene.diagonal() * 4 + 1);
  for (int k : m.meshObjects) {
    if (!m.bounds[k].contains(p)) continue;
    const SceneObject& o = mObjects[k];
    // A mesh bounding two media is closed and wound outward (checked at load): p is inside when
    // the first of its faces a long ray from p crosses faces along the ray (the ray leaves it).
    // Counting every crossing for the parity can count one twice where the ray passes within
    // float's rounding of an edge (each of the two triangles met a hair beyond the other), which
    // put a seed in the wrong medium. Other meshes (open sheets) keep the parity count.
    const bool closed = o.insideMedium != o.outsideMedium;
    int crossings = 0;
    double tnear = 0;
    for (int guard = 0; guard < 100000; ++guard) {
      unsigned geom, prim;
      double t;
      countQuery();
      if (!m.embreeHit(p, dir, tnear, 1.0, geom, prim, t)) break;
      if (m.geomToObject[geom] == k) {
        if (closed) {
          crossings = dot(dir, o.mesh.normal(prim)) > 0 ? 1 : 0;
          break;
        }
        ++crossings;
      }
      tnear = t * (1 + 1e-7) + 1e-12;
    }
    if (crossings % 2 == 1) consider(k);
  }
  return best >= 0 ? mObjects[best].insideMedium : ambient;
}

}  // namespace grin
