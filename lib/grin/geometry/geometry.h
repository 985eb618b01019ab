/// @file geometry.h
/// @brief The scene's surfaces: triangle meshes in one Embree scene, analytic shapes intersected
/// exactly, each object bounding media and carrying a surface kind; and a sparse mask of the
/// cells that surfaces touch, so that a curved ray asks for intersections only where some
/// surface lies (docs/method.md section 4).
///
/// @warning intersect() and mayHit() are thread-safe (Embree's rtcIntersect1 on a committed
/// scene, read-only tables); the object is immutable after construction.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <unordered_set>
#include <vector>

#include "grin/geometry/mesh.h"
#include "grin/geometry/shapes.h"

namespace grin {

/// How the analytic shapes are searched for a segment's first crossing and a point's medium:
/// through a hierarchy of their boxes (O(log n) for shapes spread over the scene), or by trying
/// every shape in turn (the reference the hierarchy is tested against; the results are the same
/// bit for bit).
enum class ShapeSearch { Hierarchy, Brute };

enum class SurfaceKind { Dielectric, Mirror, Diffuse, Absorber, Receiver };
const char* surfaceKindName(SurfaceKind);

struct SceneObject {
  std::string name;
  int insideMedium = 0;   ///< index into the scene's media (open surfaces: the side behind the normal)
  int outsideMedium = 0;  ///< the side the outward normal points to
  /// false: the scene gave neither "inside" nor "outside" (both are the ambient medium by
  /// default), as for a receiver plane or mirror laid across media. A ray meeting such an object
  /// in another medium is no fault unless its optics use the media (a dielectric).
  bool mediaDeclared = true;
  SurfaceKind kind = SurfaceKind::Dielectric;
  double albedo = 0.8;    ///< diffuse surfaces
  bool isMesh = false;
  Shape shape;            ///< when !isMesh
  TriangleMesh mesh;      ///< when isMesh

  /// The object at f, the i-th of a scene file's "objects": its name (by default "object i"),
  /// which must not be in `names` (the objects before it) and is added there, its shape or mesh,
  /// surface and albedo, and the media on its two sides, each name turned into an index by
  /// `medium` (which fails on an unknown one), `ambient` where not given. A mesh between two
  /// different media must be closed.
  static SceneObject fromJson(const Field& f, std::size_t i, std::unordered_set<std::string>& names,
                              const std::function<int(const Field&)>& medium, int ambient);
};

struct SurfaceHit {
  double u = 0;           ///< fraction along the queried segment
  Vec3 point;
  Vec3 normal;            ///< outward unit normal
  int object = -1;
  unsigned prim = 0;      ///< triangle index for meshes, face number for shapes (Shape::faceLevel)
  /// A face of another object may coincide with this one here (Geometry::sharedCrossing tells).
  bool shared = false;
};

/// One crossing of coincident faces (the same plane, sphere or cylinder side, to within
/// Geometry::kCoincide, of several objects, all crossed at one point): one event, from the medium
/// before the first of them to the medium after the last. Taken in order, the faces left come
/// first, the innermost (smallest) first, then the faces entered, the outermost first: the ray
/// ends in the innermost object it enters, or, entering none, outside the outermost it leaves.
struct SharedCrossing {
  int object = -1;            ///< the face that decides the medium after: the last, in that order
  unsigned prim = 0;          ///< its face (shape) or triangle (mesh)
  /// The face that decides the medium before (the first, in that order): the one a ray turned
  /// back at the faces stays beside.
  int firstObject = -1;
  Vec3 normal;                ///< its outward unit normal
  bool entering = false;      ///< whether the ray enters `object`
  int mediumBefore = 0;       ///< the medium the ray should be in before the faces
  int mediumAfter = 0;        ///< the medium on the other side of all of them
  std::vector<int> objects;   ///< every object whose face is crossed, `object` among them
};

/// The surface a queried segment starts on, the one a ray has just left, which it may meet again
/// at once through rounding: hits on `object` closer than `distance` to the start are skipped
/// when the face hit (a triangle's plane, any of them: an edge may report the neighbour; a
/// shape's face) passes through the start within `onSurface` (0: 1e-11 of the scene's
/// diagonal). Another face of the same object that the start is not on is a hit however close,
/// so a ray reflected near a cylinder's rim still meets its cap. `also` (nAlso of them): further
/// objects whose faces through the start are skipped so (the other faces of a shared crossing
/// just made).
struct StartSurface {
  int object = -1;
  double distance = 0;
  double onSurface = 0;
  const int* also = nullptr;
  int nAlso = 0;
};

class Geometry {
 public:
  /// Builds the Embree scene, the hierarchy of the shapes' boxes and the mask of cells (of edge
  /// `cellSize`) that surfaces touch.
  Geometry(std::vector<SceneObject> objects, const Box& scene, double cellSize,
           ShapeSearch search = ShapeSearch::Hierarchy);
  ~Geometry();
  Geometry(const Geometry&) = delete;
  /// The geometry of a scene file (`root`): its "objects" (SceneObject::fromJson, names unique)
  /// within `bounds`, and the mask's cell from "geometry": {"cell"} (default: 1/200 of the box's
  /// largest side), refused where its indices would overflow or its mask take too long to build.
  static std::shared_ptr<Geometry> fromJson(const Field& root, const Box& bounds,
                                            const std::function<int(const Field&)>& medium, int ambient);
  Geometry& operator=(const Geometry&) = delete;

  /// First surface crossed by the segment a -> b (u in (0, 1]), skipping the re-hits of the
  /// surface the segment starts on (StartSurface). The meshes are searched first
  /// (intersectMeshes), then the shapes up to the mesh crossing found, and the nearer hit is kept.
  bool intersect(const Vec3& a, const Vec3& b, SurfaceHit& hit, const StartSurface& start = {}) const;

  /// Faces closer than this (relative to the scene box's diagonal; normals parallel within 1e-9)
  /// are one surface: far above the rounding of the faces' parameters, far below the landing
  /// tolerance.
  static constexpr double kCoincide = 1e-12;
  /// The faces of every object that coincide with `hit`'s face and that the line through p along
  /// d crosses at p (hit's own among them), as one crossing. False when there is no other (the hit
  /// is an event of its own). Only dielectrics share a crossing; asked only where hit.shared.
  bool sharedCrossing(const SurfaceHit& hit, const Vec3& p, const Vec3& d, SharedCrossing& out) const;
  /// Whether the faces of some objects coincide (found at load for shapes, and for shapes and
  /// meshes; two meshes are found where a ray meets them).
  bool hasSharedFaces() const;

  /// Whether any surface may lie in the box (false: certainly none). Looks up the mask cells.
  bool mayHit(const Box& box) const;
  /// Whether any surface may pass within `margin` of the box (false: certainly none), from the
  /// shapes themselves (Shape::mayTouch, through the hierarchy of their boxes) and the meshes'
  /// boxes: finer than the mask, for the short chords of a curved step near a surface.
  bool mayTouch(const Box& box, double margin) const;

  /// Signed distance of p from the surface of `hit` (the triangle's plane, or the smooth surface
  /// of the shape's face that was hit), positive on the side the outward normal points to.
  double surfaceLevel(const SurfaceHit& hit, const Vec3& p) const;

  /// The medium at p: the inside medium of the smallest closed object holding p (by the volume
  /// of its box; the first object of equal volume), or `ambient`. A mesh bounding two media
  /// holds p when a long ray from p first crosses one of its faces outward; other meshes by the
  /// parity of the ray's crossings.
  int mediumAt(const Vec3& p, int ambient) const;

  ShapeSearch shapeSearch() const { return mSearch; }
  /// The analytic shapes whose nesting the search of a few shapes uses (the rest are tried for
  /// every segment): 0 with the brute search, with many shapes, or when none nest.
  std::size_t nestedShapes() const;
  /// The scene box given to the constructor.
  const Box& sceneBox() const { return mScene; }

  const std::vector<SceneObject>& objects() const { return mObjects; }
  std::size_t triangleCount() const;
  std::size_t maskCells() const;
  /// Memory held: the mask, our meshes, and what Embree holds (measured by its memory monitor).
  std::size_t memoryBytes() const;
  /// Bytes Embree holds now (vertex and index buffers, BVH), and at most during the build.
  std::size_t embreeBytes() const;
  std::size_t embreePeakBytes() const;
  double buildSeconds() const { return mBuildSeconds; }
  double cellSize() const { return mCell; }
  /// Embree queries made so far (all threads).
  std::uint64_t queries() const;
  void resetQueries() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> mImpl;
  /// One intersect query (the segment and its StartSurface, in units of the segment).
  struct Query;
  /// The nearest mesh crossing before `best` (Embree's nearest triangles, settled in double);
  /// sets `hit` and lowers `best` when there is one.
  bool intersectMeshes(const Query& q, double& best, SurfaceHit& hit) const;
  std::vector<SceneObject> mObjects;
  Box mScene;
  double mCell;
  ShapeSearch mSearch;
  double mBuildSeconds = 0;
  /// Per-thread counts (summed by queries()): one shared counter written by every query of
  /// every thread would move its cache line between the cores at each query.
  struct QueryCount;
  std::unique_ptr<QueryCount> mQueries;
  void countQuery() const;
};

}  // namespace grin
