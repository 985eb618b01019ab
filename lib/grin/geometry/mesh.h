/// @file mesh.h
/// @brief Triangle meshes: loaded from OBJ, PLY or STL (through Assimp), or generated.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "grin/geometry/shapes.h"
#include "grin/vec3.h"

namespace grin {

class Field;

struct TriangleMesh {
  std::vector<Vec3> vertices;
  std::vector<std::array<std::uint32_t, 3>> triangles;
  std::string source;  ///< file name or generator, for messages
  /// Smooth shading (setSmoothNormals): per triangle, the unit normals at its three corners,
  /// interpolated over it for the optics of a hit (refraction, reflection); the triangle's own
  /// plane still decides the hit and the side. Empty: flat triangles.
  std::vector<std::array<Vec3, 3>> cornerNormals;

  Box bounds() const;
  std::size_t memoryBytes() const {
    return vertices.size() * sizeof(Vec3) + triangles.size() * sizeof(triangles[0]);
  }
  /// Unit normal of triangle i (right-handed winding: outward for a closed, outward-wound mesh).
  Vec3 normal(std::size_t i) const;
  /// Applies p -> p * scale + translate.
  void transform(double scale, const Vec3& translate);
  /// Fills cornerNormals: at each corner the mean of the normals of the triangles around that
  /// point (vertices at the same position are one point, so an unwelded STL smooths too) with
  /// Max's weights (exact for a ring of neighbours on a sphere), over the triangles whose normal
  /// lies within `creaseDegrees` of the corner's own triangle (a sharper edge, like a lens's
  /// rim, stays sharp).
  void setSmoothNormals(double creaseDegrees);
  /// The interpolated unit normal of triangle i at p (on or near its plane): barycentric
  /// weights of cornerNormals; the triangle's normal when the mesh is flat.
  Vec3 shadingNormal(std::size_t i, const Vec3& p) const;

  /// From an object's "mesh" (docs/scene-format.md): read from a file (relative to the scene's
  /// folder) or generated, then placed (scale, translate), checked and optionally smoothed.
  static TriangleMesh fromJson(const Field& f);
  /// Whether the mesh bounds a volume the right way round, as "inside" and "outside" media
  /// need: every edge (vertices joined by position) shared by exactly two triangles that run it
  /// in opposite directions, and a positive signed volume (outward normals). The fault, or empty.
  std::string closureFault() const;
};

/// Loads a mesh. Throws grin::Error naming the file: missing or unreadable file, no triangles,
/// non-finite coordinates, degenerate (zero-area) triangles.
TriangleMesh loadMesh(const std::string& path);

/// Checks a mesh as loadMesh does; throws grin::Error prefixed by `label`.
void validateMesh(const TriangleMesh& mesh, const std::string& label);

/// A UV sphere with outward winding: `rings` latitude bands, `segments` longitudes.
TriangleMesh makeSphereMesh(const Vec3& center, double radius, int rings, int segments);
/// A closed cylinder (with caps) of `segments` sides, outward winding, inscribed in the
/// analytic cylinder (vertices on it).
TriangleMesh makeCylinderMesh(const Vec3& center, const Vec3& axis, double radius, double length,
                              int segments);

/// A closed lens (a Shape of type Lens), wound outward, with every vertex on the analytic
/// surface: each cap a polar grid of `rings` rings (uniform in rho) and `segments` sectors, the
/// edge one band of quads between the two rims.
TriangleMesh makeLensMesh(const Shape& lens, int rings, int segments);

/// Writes an ASCII STL (for generated data and tests). Throws grin::Error.
void writeSTL(const TriangleMesh& mesh, const std::string& path);

}  // namespace grin
