/// @file shapes.h
/// @brief Analytic surfaces intersected exactly: plane, disk, sphere, capped cylinder, box, lens.
///
/// Each has a level function (negative inside a closed shape, behind an open one; about the
/// distance to the surface near it), an exact first intersection with a line segment, its outward
/// normal, and its bounds. Shapes with several faces number them (a cylinder's side 0 and caps
/// 1, 2; a box's faces 0..5), and each face has a level of its own: the smooth surface the face
/// lies on (a plane, the infinite cylinder), so that landing on one face is never confused with
/// being near another.
///
/// A lens is two conic caps (sphere, paraboloid, ellipsoid or hyperboloid of revolution; a plane
/// where the curvature is 0) bounded by a cylinder edge: along its axis z (from `center`, the
/// midpoint of the two vertices) the front cap is z = -t/2 + sag(c1, k1, rho), the back cap
/// z = t/2 + sag(c2, k2, rho), sag(c, k, rho) = c rho^2 / (1 + sqrt(1 - (1 + k) c^2 rho^2)),
/// rho <= D/2, plus an even polynomial per cap (the even asphere of lens design: a_1 rho^2 +
/// a_2 rho^4 + ...); faces 0 (front), 1 (back), 2 (edge). It need not be convex (a meniscus, a
/// negative lens), so it takes no part in the nesting of Geometry's search; its level is the
/// largest of the three faces' levels, each scaled to change by at most the distance moved.
#pragma once

#include <cmath>
#include <string>

#include "grin/vec3.h"

namespace grin {

enum class ShapeType { Plane, Disk, Sphere, Cylinder, Box, Lens };

/// A line o + t d seen from a cylinder's axis (centre c, unit axis a): what Shape::intersect and
/// Shape::level compute first for a cylinder, and the same for every cylinder of that centre and
/// axis (nested shells share it). oz, dz along the axis; oq, dq across it.
struct AxisFrame {
  Vec3 oq, dq;
  double oz = 0, dz = 0;
  double A = 0, B = 0, C0 = 0;  ///< |dq|^2, 2 oq.dq, |oq|^2: the lateral quadratic but for R^2
};
GRIN_INLINE AxisFrame axisFrame(const Vec3& center, const Vec3& axis, const Vec3& o, const Vec3& dir) {
  AxisFrame f;
  const Vec3 oc = o - center;
  f.oz = dot(oc, axis);
  f.dz = dot(dir, axis);
  f.oq = oc - axis * f.oz;
  f.dq = dir - axis * f.dz;
  f.A = dot(f.dq, f.dq);
  f.B = 2 * dot(f.oq, f.dq);
  f.C0 = dot(f.oq, f.oq);
  return f;
}

class Field;

struct Shape {
  /// From an object's "shape" (docs/scene-format.md): sphere, cylinder, box, plane, disk, lens.
  static Shape fromJson(const Field& f);
  /// A lens from its fields, for a lens shape and a generated lens mesh alike: "center" or
  /// "vertex" (the front vertex), "axis" (from the front cap to the back), "thickness" (at the centre), "diameter", "r1", "r2" (signed
  /// radii of curvature, positive when the centre of curvature lies along +axis from the vertex;
  /// null, "inf" or "infinity" for a flat face), "k1", "k2" (conic constants, 0), "a1", "a2" (each
  /// cap's even polynomial: the coefficients of rho^2, rho^4, ...).
  static Shape lensFromJson(const Field& f);
  ShapeType type = ShapeType::Sphere;
  Vec3 center;            ///< plane: a point on it
  Vec3 axis{0, 0, 1};     ///< plane, disk: the normal; cylinder: the axis (unit)
  double radius = 1;      ///< disk, sphere, cylinder
  double length = 1;      ///< cylinder: along the axis, centred on `center`
  Vec3 half{1, 1, 1};     ///< box: half extents (axis-aligned)
  /// Lens (radius: half the diameter, length: the centre thickness t, axis: from the front cap to
  /// the back): each cap's curvature 1/R (0: flat) and conic constant k (0: a sphere, -1: a
  /// paraboloid). Set by setLens, which also fills the derived values below.
  double curvature[2] = {0, 0}, conic[2] = {0, 0};
  double rimSag[2] = {0, 0};   ///< each cap's sag at the rim
  double sagLo[2] = {0, 0}, sagHi[2] = {0, 0};  ///< each cap's least and largest sag over rho <= radius
  static constexpr int kPolyTerms = 8;
  /// Each cap's even polynomial: poly[i][j] multiplies rho^(2 j + 2); polyTerms[i] of them (0: a
  /// pure conic, crossed as a quadratic; otherwise the crossing is found numerically).
  double poly[2][kPolyTerms] = {};
  int polyTerms[2] = {0, 0};
  double invSlope[2] = {1, 1}; ///< 1 / sqrt(1 + the cap's largest slope^2): its level's scale

  /// Makes this a lens (see the file comment). Returns "" or what is wrong with the parameters:
  /// a cap that does not reach the rim (the diameter exceeds what the curvature and conic allow),
  /// caps that meet or cross inside the diameter (a thickness too small for the sags).
  /// `poly` (may be null): each cap's polynomial coefficients, `terms` of them (at most
  /// kPolyTerms), of rho^2, rho^4, ...
  std::string setLens(const Vec3& center, const Vec3& axis, double thickness, double diameter,
                      const double curvature[2], const double conic[2],
                      const double (*poly)[kPolyTerms] = nullptr, const int* terms = nullptr);
  /// A lens cap's sag at rho (see the file comment); NaN beyond where the conic reaches.
  static double sag(double c, double k, double rho) {
    return c * rho * rho / (1 + std::sqrt(1 - (1 + k) * c * c * rho * rho));
  }
  /// The outward unit normal of a lens's face (0, 1 caps, 2 edge) at p, on or near it.
  Vec3 lensNormal(int face, const Vec3& p) const;
  /// A lens cap's sag at rho, its polynomial included.
  double capSag(int face, double rho) const {
    double s = sag(curvature[face], conic[face], rho);
    if (polyTerms[face] > 0) {
      const double r2 = rho * rho;
      double p = 0;
      for (int j = polyTerms[face] - 1; j >= 0; --j) p = p * r2 + poly[face][j];
      s += p * r2;
    }
    return s;
  }
  /// d capSag / d rho.
  double capSlope(int face, double rho) const;
  /// The z of a lens's face `face` (0 front, 1 back) at rho along its axis from `center`.
  double lensZ(int face, double rho) const { return (face == 0 ? -0.5 : 0.5) * length + capSag(face, rho); }

  bool closed() const { return type != ShapeType::Plane && type != ShapeType::Disk; }
  /// How many faces (faceLevel's numbers): a cylinder and a lens 3, a box 6, others 1.
  int faceCount() const {
    return type == ShapeType::Cylinder || type == ShapeType::Lens ? 3 : type == ShapeType::Box ? 6 : 1;
  }
  /// Signed level: < 0 inside (closed) or behind the normal (open), 0 on the surface.
  double level(const Vec3& p) const;
  /// First t in (tmin, tmax] where o + t d meets the surface (d need not be unit); false if none.
  /// `normal` is the outward unit normal there (open shapes: `axis`), `face` the face met.
  bool intersect(const Vec3& o, const Vec3& d, double tmin, double tmax, double& t,
                 Vec3& normal, int& face) const;
  bool intersect(const Vec3& o, const Vec3& d, double tmin, double tmax, double& t,
                 Vec3& normal) const {
    int face;
    return intersect(o, d, tmin, tmax, t, normal, face);
  }
  /// Signed level of the smooth surface that `face` lies on: 0 on it, positive on the side its
  /// outward normal points to, about the distance near it. Sphere, plane, disk: level().
  /// Cylinder: side rho - radius, caps +-z - length/2; box: +-x_i - half_i; lens: each cap's
  /// axial offset from it (rho clamped to the rim) times invSlope, the edge rho - radius.
  double faceLevel(int face, const Vec3& p) const;
  /// Outward unit normal at a point on (or near) the surface.
  Vec3 normalAt(const Vec3& p) const;
  /// Bounds of the surface, clipped to `scene` for an unbounded plane.
  Box bounds(const Box& scene) const;
  /// Whether the surface may pass within `margin` of the box (false: certainly not). Cheap and
  /// conservative: a segment inside the box crosses the surface only where this is true.
  bool mayTouch(const Box& box, double margin) const;

  /// Cylinders: intersect() and level() from the frame of (o, d) on this cylinder's axis
  /// (axisFrame(center, axis, o, d)); bit for bit what the two give.
  bool cylinderIntersect(const AxisFrame& f, double tmin, double tmax, double& t, Vec3& normal,
                         int& face) const;
  double cylinderLevel(const AxisFrame& f) const;
  /// A cylinder's crossings of the line of (o, d), whatever their t: its side's roots in
  /// increasing t, then the caps at -L/2 and +L/2 (faces 0, 1 and 2). cylinderIntersect(f, tmin,
  /// tmax, ...) is firstCrossing of these with crossingNormal's normal, so several searches along
  /// one segment (past the re-hits of a surface just left) can share one solve. Returns how many
  /// (at most 4).
  struct Crossing {
    double t;
    int face;
  };
  int cylinderCrossings(const AxisFrame& f, Crossing out[4]) const;
  /// A lens's crossings of the line of (o, d) (in its axis frame), whatever their t: each cap's
  /// (on the branch of its conic through the vertex, rho <= radius), then the edge's (between
  /// the caps' rims). Returns how many (at most 6).
  int lensCrossings(const AxisFrame& f, Crossing out[6]) const;
  double lensLevel(const AxisFrame& f) const;
  /// The index of the first of `n` crossings, in their order, of least t in (tmin, tmax]; -1 if none.
  static int firstCrossing(const Crossing* cr, int n, double tmin, double tmax) {
    int pick = -1;
    double best = INFINITY;
    for (int i = 0; i < n; ++i)
      if (cr[i].t > tmin && cr[i].t <= tmax && cr[i].t < best) {
        best = cr[i].t;
        pick = i;
      }
    return pick;
  }
  Vec3 crossingNormal(const AxisFrame& f, const Crossing& c) const {
    return c.face == 0 ? normalize(f.oq + f.dq * c.t) : axis * (c.face == 2 ? 1.0 : -1.0);
  }
};

}  // namespace grin
