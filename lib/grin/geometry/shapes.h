/// @file shapes.h
/// @brief Analytic surfaces intersected exactly: plane, disk, sphere, capped cylinder, box.
///
/// Each has a level function (negative inside a closed shape, behind an open one; about the
/// distance to the surface near it), an exact first intersection with a line segment, its outward
/// normal, and its bounds.
#pragma once

#include "grin/vec3.h"

namespace grin {

enum class ShapeType { Plane, Disk, Sphere, Cylinder, Box };

struct Shape {
  ShapeType type = ShapeType::Sphere;
  Vec3 center;            ///< plane: a point on it
  Vec3 axis{0, 0, 1};     ///< plane, disk: the normal; cylinder: the axis (unit)
  double radius = 1;      ///< disk, sphere, cylinder
  double length = 1;      ///< cylinder: along the axis, centred on `center`
  Vec3 half{1, 1, 1};     ///< box: half extents (axis-aligned)

  bool closed() const { return type != ShapeType::Plane && type != ShapeType::Disk; }
  /// Signed level: < 0 inside (closed) or behind the normal (open), 0 on the surface.
  double level(const Vec3& p) const;
  /// First t in (tmin, tmax] where o + t d meets the surface (d need not be unit); false if none.
  /// `normal` is the outward unit normal there (open shapes: `axis`).
  bool intersect(const Vec3& o, const Vec3& d, double tmin, double tmax, double& t,
                 Vec3& normal) const;
  /// Outward unit normal at a point on (or near) the surface.
  Vec3 normalAt(const Vec3& p) const;
  /// Bounds of the surface, clipped to `scene` for an unbounded plane.
  Box bounds(const Box& scene) const;
};

}  // namespace grin
