// Scene objects for the surface tests: analytic shapes and meshes bounding media by index.
#pragma once

#include <utility>

#include "grin/geometry/geometry.h"

namespace grin::test {

inline SceneObject shapeObject(const Shape& s, int inside, int outside,
                               SurfaceKind kind = SurfaceKind::Dielectric) {
  SceneObject o;
  o.shape = s;
  o.insideMedium = inside;
  o.outsideMedium = outside;
  o.kind = kind;
  return o;
}
inline SceneObject meshObject(TriangleMesh m, int inside, int outside,
                              SurfaceKind kind = SurfaceKind::Dielectric) {
  SceneObject o;
  o.isMesh = true;
  o.mesh = std::move(m);
  o.insideMedium = inside;
  o.outsideMedium = outside;
  o.kind = kind;
  return o;
}
inline Shape sphere(const Vec3& c, double r) {
  Shape s;
  s.type = ShapeType::Sphere;
  s.center = c;
  s.radius = r;
  return s;
}
inline Shape plane(const Vec3& point, const Vec3& normal) {
  Shape s;
  s.type = ShapeType::Plane;
  s.center = point;
  s.axis = normal;
  return s;
}
inline Shape slab(const Vec3& c, const Vec3& half) {
  Shape s;
  s.type = ShapeType::Box;
  s.center = c;
  s.half = half;
  return s;
}

}  // namespace grin::test
