#include "grin/geometry/shapes.h"

#include <algorithm>
#include <cmath>

namespace grin {

namespace {
// The smaller root of a t^2 + b t + c = 0, then the larger. A double root (a line that touches
// the quadric without crossing it, or whose crossing is lost to rounding) is none: the line
// stays on one side, and a hit there would have no side to come from (its normal is
// perpendicular to the ray).
int quadraticRoots(double a, double b, double c, double roots[2]) {
  if (a == 0) {
    if (b == 0) return 0;
    roots[0] = -c / b;
    return 1;
  }
  const double disc = b * b - 4 * a * c;
  if (!(disc > 0)) return 0;
  const double s = std::sqrt(disc);
  const double q = -0.5 * (b + (b >= 0 ? s : -s));  // stable form
  double r0 = q / a, r1 = q != 0 ? c / q : -b / a - r0;
  if (r0 > r1) std::swap(r0, r1);
  roots[0] = r0;
  roots[1] = r1;
  return 2;
}
}  // namespace

double Shape::level(const Vec3& p) const {
  const Vec3 d = p - center;
  switch (type) {
    case ShapeType::Plane:
    case ShapeType::Disk: return dot(d, axis);
    case ShapeType::Sphere: return norm(d) - radius;
    case ShapeType::Cylinder: return cylinderLevel(axisFrame(center, axis, p, Vec3()));
    case ShapeType::Box: {
      double l = -INFINITY;
      for (int i = 0; i < 3; ++i) l = std::fmax(l, std::fabs(d[i]) - half[i]);
      return l;
    }
  }
  return INFINITY;
}

Vec3 Shape::normalAt(const Vec3& p) const {
  const Vec3 d = p - center;
  switch (type) {
    case ShapeType::Plane:
    case ShapeType::Disk: return axis;
    case ShapeType::Sphere: return normalize(d);
    case ShapeType::Cylinder: {
      const double z = dot(d, axis);
      const Vec3 q = d - axis * z;
      const double rho = norm(q);
      if (std::fabs(z) - 0.5 * length > rho - radius || rho == 0) return z > 0 ? axis : -axis;
      return q / rho;
    }
    case ShapeType::Box: {
      int best = 0;
      double l = -INFINITY;
      for (int i = 0; i < 3; ++i) {
        const double li = std::fabs(d[i]) - half[i];
        if (li > l) { l = li; best = i; }
      }
      Vec3 n;
      n[best] = d[best] >= 0 ? 1.0 : -1.0;
      return n;
    }
  }
  return axis;
}

double Shape::faceLevel(int face, const Vec3& p) const {
  const Vec3 d = p - center;
  switch (type) {
    case ShapeType::Plane:
    case ShapeType::Disk:
    case ShapeType::Sphere: return level(p);
    case ShapeType::Cylinder: {
      const double z = dot(d, axis);
      if (face == 0) return norm(d - axis * z) - radius;
      return (face == 2 ? z : -z) - 0.5 * length;
    }
    case ShapeType::Box: {
      const int i = std::clamp(face / 2, 0, 2);
      return (face % 2 ? d[i] : -d[i]) - half[i];
    }
  }
  return level(p);
}

bool Shape::intersect(const Vec3& o, const Vec3& dir, double tmin, double tmax, double& tHit,
                      Vec3& normal, int& faceHit) const {
  double best = INFINITY;
  faceHit = 0;
  auto consider = [&](double t) {
    if (t > tmin && t <= tmax && t < best) { best = t; return true; }
    return false;
  };
  const Vec3 oc = o - center;
  switch (type) {
    case ShapeType::Plane:
    case ShapeType::Disk: {
      const double dn = dot(dir, axis);
      if (dn == 0) return false;
      const double t = -dot(oc, axis) / dn;
      if (type == ShapeType::Disk && norm2(oc + dir * t) > radius * radius) return false;
      if (!consider(t)) return false;
      normal = axis;
      break;
    }
    case ShapeType::Sphere: {
      double r[2];
      const int k = quadraticRoots(dot(dir, dir), 2 * dot(oc, dir), dot(oc, oc) - radius * radius, r);
      for (int i = 0; i < k; ++i) consider(r[i]);
      if (!std::isfinite(best)) return false;
      normal = normalize(oc + dir * best);
      break;
    }
    case ShapeType::Cylinder: return cylinderIntersect(axisFrame(center, axis, o, dir), tmin, tmax, tHit, normal, faceHit);
    case ShapeType::Box: {
      int face = -1;
      double faceSign = 1;
      for (int i = 0; i < 3; ++i) {
        if (dir[i] == 0) continue;
        for (double s : {-1.0, 1.0}) {
          const double t = (s * half[i] - oc[i]) / dir[i];
          const Vec3 p = oc + dir * t;
          const int j = (i + 1) % 3, l = (i + 2) % 3;
          if (std::fabs(p[j]) <= half[j] && std::fabs(p[l]) <= half[l] && consider(t)) {
            face = i;
            faceSign = s;
          }
        }
      }
      if (face < 0) return false;
      normal = Vec3();
      normal[face] = faceSign;
      faceHit = 2 * face + (faceSign > 0 ? 1 : 0);
      break;
    }
  }
  tHit = best;
  return true;
}

double Shape::cylinderLevel(const AxisFrame& f) const {
  return std::fmax(norm(f.oq) - radius, std::fabs(f.oz) - 0.5 * length);
}

bool Shape::cylinderIntersect(const AxisFrame& f, double tmin, double tmax, double& tHit, Vec3& normal,
                              int& faceHit) const {
  faceHit = 0;
  Crossing cr[4];
  const int pick = firstCrossing(cr, cylinderCrossings(f, cr), tmin, tmax);
  if (pick < 0) return false;
  tHit = cr[pick].t;
  faceHit = cr[pick].face;
  normal = crossingNormal(f, cr[pick]);
  return true;
}

int Shape::cylinderCrossings(const AxisFrame& f, Crossing out[4]) const {
  int n = 0;
  const double hl = 0.5 * length;
  double r[2];
  const int k = quadraticRoots(f.A, f.B, f.C0 - radius * radius, r);
  for (int i = 0; i < k; ++i)
    if (std::fabs(f.oz + f.dz * r[i]) <= hl) out[n++] = {r[i], 0};
  if (f.dz != 0) {
    // Both caps from one division (where dz is so small that 1/dz overflows, each its own).
    const double inv = 1 / f.dz;
    const bool invFinite = std::isfinite(inv);
    for (double s : {-1.0, 1.0}) {
      const double t = invFinite ? (s * hl - f.oz) * inv : (s * hl - f.oz) / f.dz;
      if (norm2(f.oq + f.dq * t) <= radius * radius) out[n++] = {t, s > 0 ? 2 : 1};
    }
  }
  return n;
}

Box Shape::bounds(const Box& scene) const {
  switch (type) {
    case ShapeType::Plane: return scene;
    case ShapeType::Disk:
    case ShapeType::Cylinder: {
      // Extent of a disk of radius R with normal a along axis i: R sqrt(1 - a_i^2).
      Box b;
      const double hl = type == ShapeType::Cylinder ? 0.5 * length : 0.0;
      for (int i = 0; i < 3; ++i) {
        const double e = radius * std::sqrt(std::fmax(0.0, 1.0 - axis[i] * axis[i])) + hl * std::fabs(axis[i]);
        b.lo[i] = center[i] - e;
        b.hi[i] = center[i] + e;
      }
      return b;
    }
    case ShapeType::Sphere: return {center - Vec3(radius, radius, radius), center + Vec3(radius, radius, radius)};
    case ShapeType::Box: return {center - half, center + half};
  }
  return scene;
}

bool Shape::mayTouch(const Box& box, double margin) const {
  const Vec3 c = (box.lo + box.hi) * 0.5, e = (box.hi - box.lo) * 0.5;
  // Rounding of the tests themselves, relative to the coordinates, with room (largest
  // components: no square roots in a test that runs a dozen times a step near a surface).
  auto big = [](const Vec3& v) { return maxOf(std::fabs(v.x), maxOf(std::fabs(v.y), std::fabs(v.z))); };
  const double m = margin + 2e-12 * (big(c) + big(e) + big(center) + radius + length + big(half));
  auto overlapsBounds = [&] { return bounds(box).overlaps(box, m); };
  switch (type) {
    case ShapeType::Plane:
    case ShapeType::Disk: {
      // The box's reach along the normal around its centre.
      // (The normal is unit as the scene reader makes it; any other length is divided out.)
      const double an2 = norm2(axis);
      if (!(an2 > 0)) return true;
      const double an = an2 == 1.0 ? 1.0 : std::sqrt(an2);
      const double d = dot(c - center, axis) / an;
      const double r = (std::fabs(axis.x) * e.x + std::fabs(axis.y) * e.y + std::fabs(axis.z) * e.z) / an;
      if (std::fabs(d) > r + m) return false;
      return type == ShapeType::Plane || overlapsBounds();
    }
    case ShapeType::Sphere: {
      double near2 = 0, far2 = 0;
      for (int i = 0; i < 3; ++i) {
        const double lo = box.lo[i] - center[i], hi = box.hi[i] - center[i];
        const double n = lo > 0 ? lo : hi < 0 ? -hi : 0.0;
        const double f = std::fmax(std::fabs(lo), std::fabs(hi));
        near2 += n * n;
        far2 += f * f;
      }
      return std::sqrt(near2) <= radius + m && std::sqrt(far2) >= radius - m;
    }
    case ShapeType::Cylinder: {
      if (!overlapsBounds()) return false;
      // Every point of the box lies within |e| of its centre: its axial and lateral
      // coordinates lie within |e| of the centre's.
      const double hd = norm(e);
      const Vec3 q = c - center;
      const double z = dot(q, axis);
      const double rho = norm(q - axis * z);
      const double hl = 0.5 * length;
      const bool zOverlaps = z - hd <= hl + m && z + hd >= -hl - m;
      const bool side = zOverlaps && rho - hd <= radius + m && rho + hd >= radius - m;
      const bool cap = rho - hd <= radius + m &&
                       ((z - hd <= hl + m && z + hd >= hl - m) || (z - hd <= -hl + m && z + hd >= -hl - m));
      return side || cap;
    }
    case ShapeType::Box: {
      // The box's surface meets the query box unless the two are apart or the query lies
      // inside it, clear of its faces.
      bool inside = true;
      for (int i = 0; i < 3; ++i) {
        const double lo = center[i] - half[i], hi = center[i] + half[i];
        if (lo - m > box.hi[i] || hi + m < box.lo[i]) return false;
        if (!(box.lo[i] > lo + m && box.hi[i] < hi - m)) inside = false;
      }
      return !inside;
    }
  }
  return true;
}

}  // namespace grin
