#include "grin/geometry/geometry.h"

#include <embree3/rtcore.h>
#include <openvdb/openvdb.h>
#include <tbb/cache_aligned_allocator.h>
#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>

#include "grin/error.h"
#include "grin/geometry/shape_bvh.h"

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
  ShapeBvh bvh;
  /// Cylinders of one centre and axis (bitwise) share the ray's axis frame in a search: slot ->
  /// frame number, -1 for other shapes.
  std::vector<int> frameOf;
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

/// Whether the shape's box (Shape::bounds) bounds every crossing Shape::intersect reports:
/// a bounded shape of finite parameters, with a unit axis where the box formula assumes one.
bool boxable(const Shape& s, const Box& b) {
  if (s.type == ShapeType::Plane) return false;
  if (!isFinite(b.lo) || !isFinite(b.hi) || !isFinite(s.center) || !isFinite(s.axis)) return false;
  if ((s.type == ShapeType::Disk || s.type == ShapeType::Cylinder) && !(std::fabs(norm(s.axis) - 1) <= 1e-12))
    return false;
  return true;
}
}  // namespace

Geometry::Geometry(std::vector<SceneObject> objects, const Box& scene, double cellSize, ShapeSearch search)
    : mImpl(std::make_unique<Impl>()), mObjects(std::move(objects)), mScene(scene), mCell(cellSize),
      mSearch(search), mQueries(std::make_unique<QueryCount>()) {
  const auto t0 = std::chrono::steady_clock::now();
  openvdb::initialize();
  if (!(mCell > 0)) throw Error("geometry: the cell size must be > 0");
  Impl& m = *mImpl;
  m.mask = openvdb::MaskGrid::create();
  auto acc = m.mask->getAccessor();
  const Vec3 halfCell(0.5 * mCell, 0.5 * mCell, 0.5 * mCell);
  const Vec3 margin = halfCell * 1.02;
  auto forCells = [&](const Box& b, auto&& f) {
    Box clip;
    for (int i = 0; i < 3; ++i) {
      clip.lo[i] = std::fmax(b.lo[i], mScene.lo[i]) - 0.01 * mCell;
      clip.hi[i] = std::fmin(b.hi[i], mScene.hi[i]) + 0.01 * mCell;
      if (clip.lo[i] > clip.hi[i]) return;
    }
    const openvdb::Coord lo = m.cellOf(clip.lo, mCell), hi = m.cellOf(clip.hi, mCell);
    for (int x = lo.x(); x <= hi.x(); ++x)
      for (int y = lo.y(); y <= hi.y(); ++y)
        for (int z = lo.z(); z <= hi.z(); ++z) {
          const Vec3 c((x + 0.5) * mCell, (y + 0.5) * mCell, (z + 0.5) * mCell);
          if (f(c)) acc.setValueOn(openvdb::Coord(x, y, z));
        }
  };

  for (std::size_t k = 0; k < mObjects.size(); ++k) {
    const SceneObject& o = mObjects[k];
    m.bounds.push_back(o.isMesh ? o.mesh.bounds() : o.shape.bounds(mScene));
    if (!o.isMesh) {
      m.shapeObjects.push_back(static_cast<int>(k));
      m.slotObject.push_back(static_cast<int>(k));
      m.shapes.push_back(o.shape);
      const double reach = norm(halfCell) * 1.02;
      forCells(o.shape.bounds(mScene), [&](const Vec3& c) { return std::fabs(o.shape.level(c)) <= reach; });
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
  }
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

bool Geometry::intersect(const Vec3& a, const Vec3& b, SurfaceHit& hit, int ignoreObject,
                         unsigned /*ignorePrim*/, double ignoreDistance, double onSurface) const {
  const Impl& m = *mImpl;
  const Vec3 dir = b - a;
  const double len = norm(dir);
  if (!(len > 0)) return false;
  const double uIgnore = ignoreDistance / len;
  if (!(onSurface > 0)) onSurface = 1e-11 * mScene.diagonal();
  // A re-hit of the surface just left: on the ignored object, near a, and a lies on the face.
  auto rehit = [&](int obj, double u, double faceLevelAtA) {
    return obj == ignoreObject && u <= uIgnore && std::fabs(faceLevelAtA) <= onSurface;
  };
  bool found = false;
  double best = 1.0 + 1e-6;  // a little past the end: Embree gives no guarantee at tfar

  // Meshes: Embree finds the nearest triangle in float; the crossing is recomputed in double on
  // its plane. Float cannot order crossings closer than its precision (two faces at a rim 1e-9
  // apart), so every triangle Embree meets within that window of its nearest is gathered and
  // the first in double wins; re-hits of the surface just left are skipped there.
  struct Gather {
    RTCIntersectContext ctx;  // first: Embree hands the filter this address
    const Geometry* g;
    const Vec3* a;
    const Vec3* dir;
    const decltype(rehit)* isRehit;
    double best, uBehind;
    SurfaceHit hit;
    bool found = false;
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
        const double dn = dot(*c->dir, n);
        double u = dn != 0 ? dot(v0 - *c->a, n) / dn : double(RTCRayN_tfar(args->ray, args->N, i));
        if (!std::isfinite(u)) u = RTCRayN_tfar(args->ray, args->N, i);
        // Behind the start (a plane the segment starts beyond, met through float's rounding)
        // is no crossing, unless within the landing tolerance.
        if (u < 0) {
          if (!(u >= -c->uBehind)) continue;
          u = 0;
        }
        if ((*c->isRehit)(obj, u, dot(*c->a - v0, n)) || !(u < c->best)) continue;
        c->best = u;
        c->hit.u = u;
        c->hit.normal = n;
        c->hit.object = obj;
        c->hit.prim = prim;
        c->found = true;
      }
    }
  };
  if (m.scene) {  // (scenes of analytic shapes only skip the float window too)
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
      gather.a = &a;
      gather.dir = &dir;
      gather.isRehit = &rehit;
      gather.best = meshBest;
      gather.uBehind = onSurface / len;
      countQuery();
      m.embreeHit(aWide, dir, std::max(tnear, t - window), std::min(meshBest + window, t + window),
                  geom, prim, t, &gather.ctx);
      if (gather.found) {
        best = gather.best;
        hit = gather.hit;
        hit.point = a + dir * hit.u;
        found = true;
        break;
      }
      tnear = t + window;  // only re-hits there
    }
  }

  // Analytic shapes: exact. The result is that of trying every shape in object order: the
  // nearest crossing, a shape's before a mesh's at equal u, and of shapes at equal u the last.
  bool shapeFound = false;
  // (`frame`: a cylinder's axis frame of the segment, computed already.)
  auto tryShape = [&](int obj, const Shape& s, const AxisFrame* frame) {
    double tmin = 0, t;
    Vec3 n;
    int face;
    auto next = [&] {
      return frame ? s.cylinderIntersect(*frame, tmin, best, t, n, face) : s.intersect(a, dir, tmin, best, t, n, face);
    };
    // At most four crossings (a cylinder's side twice and its caps): skip the re-hits.
    for (int k = 0; k < 4 && next(); ++k) {
      if (rehit(obj, t, s.faceLevel(face, a))) { tmin = t; continue; }
      if (t == best && shapeFound && obj < hit.object) break;  // met in another order than the loop's
      best = t;
      hit.u = t;
      hit.point = a + dir * t;
      hit.normal = n;
      hit.object = obj;
      hit.prim = static_cast<unsigned>(face);
      found = shapeFound = true;
      break;
    }
  };
  if (mSearch == ShapeSearch::Brute) {
    for (int obj : m.shapeObjects) tryShape(obj, mObjects[obj].shape, nullptr);
  } else {
    for (int slot : m.looseSlots) tryShape(m.slotObject[slot], m.shapes[slot], nullptr);
    // Each shape gets a lower bound on the u of any crossing of it (below), and a shape whose
    // bound exceeds the best crossing so far cannot be met first: nested shapes, whose boxes all
    // hold a, are mostly passed over by that (a margin far above the rounding of the crossings
    // keeps every shape that could tie or win, so the result is the brute search's bit for bit).
    const double margin = 1e-7 * (len + mScene.diagonal() + maxOf(std::fabs(a.x), maxOf(std::fabs(a.y), std::fabs(a.z))));
    const double mu = margin / len;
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
    auto across = [&](const Shape& s, int f, Across& own) -> const Across& {
      Across* x = &own;
      if (f < kFrames) {
        x = &frames.x[f];
        if (haveFrame >> f & 1u) return *x;
        haveFrame |= 1u << f;
      }
      x->f = axisFrame(s.center, s.axis, a, dir);
      x->rho = std::sqrt(x->f.C0);
      x->invLat = 1 / std::sqrt(x->f.A);
      x->invDz = 1 / x->f.dz;
      return *x;
    };
    // The lower bound, in units of the segment. A cylinder: its side is crossed only where the
    // distance from the axis, which changes by at most `lat` a unit of u, has gone from rho to
    // the radius (and not at all if the lateral quadratic has no root, or the ray leaves the
    // axis from outside the radius); a cap only where its plane is crossed inside the disk. Other
    // shapes: |level(a)| / len, since |level| is at most the distance to the surface.
    auto lowerBound = [&](int slot, Across& own, const Across*& fr) {
      const Shape& s = m.shapes[slot];
      const int f = m.frameOf[slot];
      if (f < 0) {
        fr = nullptr;
        return std::fabs(s.level(a)) / len;
      }
      const Across& x = across(s, f, own);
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
            lb = std::fmax(t, 0.0);
        }
      }
      return lb;
    };
    // A few shapes: every bound first, then the shapes in the order of their bounds until the
    // next bound is past the best crossing (the boxes would cost more than they save).
    if (m.boxedSlots.size() <= kFewShapes) {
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
      for (int slot : m.boxedSlots) {
        const Across* fr;
        const double lb = lowerBound(slot, own.x[nc], fr);
        if (!(lb <= best + mu)) continue;
        int i = nc++;
        for (; i > 0 && cand[i - 1].lb > lb; --i) cand[i] = cand[i - 1];
        cand[i] = {lb, slot, fr};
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
  return found;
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
    // Count crossings of this mesh along a long ray from p.
    int crossings = 0;
    double tnear = 0;
    for (int guard = 0; guard < 100000; ++guard) {
      unsigned geom, prim;
      double t;
      countQuery();
      if (!m.embreeHit(p, dir, tnear, 1.0, geom, prim, t)) break;
      if (m.geomToObject[geom] == k) ++crossings;
      tnear = t * (1 + 1e-7) + 1e-12;
    }
    if (crossings % 2 == 1) consider(k);
  }
  return best >= 0 ? mObjects[best].insideMedium : ambient;
}

}  // namespace grin
