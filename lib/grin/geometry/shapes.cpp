#include "grin/geometry/shapes.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "grin/io/field.h"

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
    case ShapeType::Lens: return lensLevel(axisFrame(center, axis, p, Vec3()));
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
    case ShapeType::Lens: {
      int best = 0;
      double l = -INFINITY;
      for (int f = 0; f < 3; ++f) {
        const double lf = faceLevel(f, p);
        if (lf > l) { l = lf; best = f; }
      }
      return lensNormal(best, p);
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
    case ShapeType::Lens: {
      const double z = dot(d, axis), rho = norm(d - axis * z);
      if (face == 2) return rho - radius;
      const int i = face == 1 ? 1 : 0;
      const double off = z - lensZ(i, std::fmin(rho, radius));
      return (i == 0 ? -off : off) * invSlope[i];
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
    case ShapeType::Lens: {
      const AxisFrame f = axisFrame(center, axis, o, dir);
      Crossing cr[6];
      const int pick = firstCrossing(cr, lensCrossings(f, cr), tmin, tmax);
      if (pick < 0) return false;
      tHit = cr[pick].t;
      faceHit = cr[pick].face;
      normal = lensNormal(faceHit, o + dir * tHit);
      return true;
    }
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

double Shape::lensLevel(const AxisFrame& f) const {
  const double rho = std::sqrt(f.C0), rc = std::fmin(rho, radius);
  const double front = (lensZ(0, rc) - f.oz) * invSlope[0], back = (f.oz - lensZ(1, rc)) * invSlope[1];
  return std::fmax(std::fmax(front, back), rho - radius);
}

double Shape::capSlope(int face, double rho) const {
  const double c = curvature[face];
  double s = c * rho / std::sqrt(1 - (1 + conic[face]) * c * c * rho * rho);
  for (int j = polyTerms[face] - 1; j >= 0; --j) s += (2 * j + 2) * poly[face][j] * std::pow(rho, 2 * j + 1);
  return s;
}

namespace {
/// The crossings of a cap with a polynomial: the roots of F(t) = w(t) - capSag(rho(t)) on the
/// stretch of the line within rho <= radius, each bracketed by a sign change on a fine sampling
/// of that stretch (kSamples pieces: two crossings within one piece, a ray grazing the cap, are
/// missed) and refined by the Illinois method to the last bits of t.
int polyCapCrossings(const Shape& s, int i, const AxisFrame& f, Shape::Crossing* out) {
  constexpr int kSamples = 64;
  const double R2 = s.radius * s.radius;
  double t0, t1;
  if (f.A > 0) {
    const double disc = f.B * f.B - 4 * f.A * (f.C0 - R2);
    if (!(disc > 0)) return 0;
    const double q = std::sqrt(disc);
    t0 = (-f.B - q) / (2 * f.A);
    t1 = (-f.B + q) / (2 * f.A);
  } else {
    // Along the axis: one crossing where w = the sag at this rho.
    if (!(f.C0 <= R2) || f.dz == 0) return 0;
    const double zs = s.lensZ(i, std::sqrt(f.C0));
    out[0] = {(zs - f.oz) / f.dz, i};
    return 1;
  }
  auto F = [&](double t) {
    const double rho = std::sqrt(std::fmin(norm2(f.oq + f.dq * t), R2));
    return f.oz + f.dz * t - s.lensZ(i, rho);
  };
  int n = 0;
  double ta = t0, fa = F(ta);
  for (int k = 1; k <= kSamples && n < 2; ++k) {
    const double tb = k == kSamples ? t1 : t0 + (t1 - t0) * k / kSamples, fb = F(tb);
    if (fa == 0) {
      out[n++] = {ta, i};
    } else if ((fa < 0) != (fb < 0) && fb != 0) {
      double lo = ta, hi = tb, flo = fa, fhi = fb;
      int side = 0;
      for (int it = 0; it < 200; ++it) {
        const double tm = (lo * fhi - hi * flo) / (fhi - flo);
        if (!(tm > lo && tm < hi)) break;
        const double fm = F(tm);
        if (fm == 0) { lo = hi = tm; break; }
        if ((fm < 0) == (flo < 0)) {
          lo = tm; flo = fm;
          if (side == -1) fhi *= 0.5;
          side = -1;
        } else {
          hi = tm; fhi = fm;
          if (side == 1) flo *= 0.5;
          side = 1;
        }
      }
      out[n++] = {std::fabs(flo) < std::fabs(fhi) ? lo : hi, i};
    }
    ta = tb;
    fa = fb;
  }
  return n;
}
}  // namespace

int Shape::lensCrossings(const AxisFrame& f, Crossing out[6]) const {
  int n = 0;
  const double R2 = radius * radius;
  double r[2];
  for (int i = 0; i < 2; ++i) {
    if (polyTerms[i] > 0) {
      n += polyCapCrossings(*this, i, f, out + n);
      continue;
    }
    // The cap's conic c (rho^2 + (1 + k) w^2) - 2 w = 0, w = z - z_vertex, along the line.
    const double c = curvature[i], q = 1 + conic[i];
    const double wz = f.oz - (i == 0 ? -0.5 : 0.5) * length;
    const int k = quadraticRoots(c * (f.A + q * f.dz * f.dz), c * (f.B + 2 * q * wz * f.dz) - 2 * f.dz,
                                 c * (f.C0 + q * wz * wz) - 2 * wz, r);
    for (int j = 0; j < k; ++j) {
      const double w = wz + f.dz * r[j];
      // The sheet through the vertex has (1 + k) c w = 1 - sqrt(1 - (1 + k) c^2 rho^2) < 1.
      if (norm2(f.oq + f.dq * r[j]) <= R2 && q * c * w < 1) out[n++] = {r[j], i};
    }
  }
  const int k = quadraticRoots(f.A, f.B, f.C0 - R2, r);
  const double z0 = lensZ(0, radius), z1 = lensZ(1, radius);
  for (int j = 0; j < k; ++j) {
    const double z = f.oz + f.dz * r[j];
    if (z >= z0 && z <= z1) out[n++] = {r[j], 2};
  }
  return n;
}

Vec3 Shape::lensNormal(int face, const Vec3& p) const {
  const Vec3 d = p - center;
  const double z = dot(d, axis);
  const Vec3 q = d - axis * z;
  if (face == 2) {
    const double rho = norm(q);
    return rho > 0 ? q / rho : axis;  // (no point of the edge lies on the axis)
  }
  const int i = face == 1 ? 1 : 0;
  if (polyTerms[i] > 0) {
    // The sag's gradient: (capSlope rho^, -1), towards -z like the conic's below.
    const double rho = norm(q);
    const Vec3 g = (rho > 0 ? q / rho : Vec3()) * capSlope(i, std::fmin(rho, radius)) - axis;
    return normalize(i == 0 ? g : -g);
  }
  const double c = curvature[i], w = z - (i == 0 ? -0.5 : 0.5) * length;
  // Half the gradient of the conic (see lensCrossings): towards -z on the sheet through the
  // vertex, so outward for the front cap and inward for the back one.
  const Vec3 g = q * c - axis * (1 - c * (1 + conic[i]) * w);
  return normalize(i == 0 ? g : -g);
}

std::string Shape::setLens(const Vec3& c, const Vec3& a, double thickness, double diameter,
                           const double curv[2], const double k[2], const double (*polyIn)[kPolyTerms],
                           const int* terms) {
  type = ShapeType::Lens;
  center = c;
  axis = a;
  length = thickness;
  radius = 0.5 * diameter;
  std::ostringstream msg;
  msg.precision(10);
  for (int i = 0; i < 2; ++i) {
    curvature[i] = curv[i];
    conic[i] = k[i];
    polyTerms[i] = terms ? std::clamp(terms[i], 0, kPolyTerms) : 0;
    for (int j = 0; j < kPolyTerms; ++j) poly[i][j] = j < polyTerms[i] ? polyIn[i][j] : 0.0;
    const double cr = curv[i] * radius, disc = 1 - (1 + k[i]) * cr * cr;
    if (!(disc > 0)) {
      // (1 + k) c^2 rho^2 < 1: the conic's sheet through the vertex reaches rho only so far.
      msg << "cap " << i + 1 << " (radius " << 1 / curv[i] << ", conic " << k[i] << ") reaches only "
          << "a diameter of " << 2 / (std::fabs(curv[i]) * std::sqrt(1 + k[i])) << ", less than the lens's "
          << diameter;
      return msg.str();
    }
    rimSag[i] = capSag(i, radius);
    double slope = std::fabs(cr) / std::sqrt(disc);  // a conic's largest: at the rim
    sagLo[i] = std::fmin(0.0, rimSag[i]);
    sagHi[i] = std::fmax(0.0, rimSag[i]);
    if (polyTerms[i] > 0) {
      // A polynomial's sag and slope may peak inside: sampled, with room for what lies between
      // the samples (a slope changes by at most its largest curvature times the spacing).
      constexpr int kSamples = 4096;
      double maxSlope = 0, maxCurve = 0, prev = capSlope(i, 0);
      for (int j = 1; j <= kSamples; ++j) {
        const double rho = radius * j / kSamples, sl = capSlope(i, rho), z = capSag(i, rho);
        maxSlope = std::fmax(maxSlope, std::fabs(sl));
        maxCurve = std::fmax(maxCurve, std::fabs(sl - prev) * kSamples / radius);
        prev = sl;
        sagLo[i] = std::fmin(sagLo[i], z);
        sagHi[i] = std::fmax(sagHi[i], z);
      }
      const double spare = maxCurve * radius / kSamples;
      slope = maxSlope + spare;
      sagLo[i] -= slope * radius / kSamples;
      sagHi[i] += slope * radius / kSamples;
      if (!std::isfinite(slope)) {
        msg << "cap " << i + 1 << "'s polynomial makes its sag or slope overflow within the diameter";
        return msg.str();
      }
    }
    invSlope[i] = 1 / std::sqrt(1 + slope * slope);
  }
  // The caps must keep apart inside the diameter: t + sag2 - sag1 > 0 out to the rim (checked
  // on a fine sampling of rho; the difference of two conics' sags has at most a few extrema).
  double need = -INFINITY, at = 0;
  constexpr int kSamples = 4096;
  for (int j = 0; j <= kSamples; ++j) {
    const double rho = radius * j / kSamples;
    const double gap = capSag(0, rho) - capSag(1, rho);
    if (gap > need) { need = gap; at = rho; }
  }
  if (!(thickness > need)) {
    msg << "the caps meet at a distance " << at << " from the axis: a centre thickness of " << thickness
        << " is too small for their sags (it must exceed " << need << ")";
    return msg.str();
  }
  return "";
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
    case ShapeType::Lens: {
      // The cylinder from the lowest z of the front cap to the highest of the back cap (a
      // conic's at its vertex or its rim: its sag is monotone in rho).
      const double zlo = -0.5 * length + sagLo[0], zhi = 0.5 * length + sagHi[1];
      const Vec3 mid = center + axis * (0.5 * (zlo + zhi));
      const double hl = 0.5 * (zhi - zlo);
      Box b;
      for (int i = 0; i < 3; ++i) {
        const double e = radius * std::sqrt(std::fmax(0.0, 1.0 - axis[i] * axis[i])) + hl * std::fabs(axis[i]);
        b.lo[i] = mid[i] - e;
        b.hi[i] = mid[i] + e;
      }
      return b;
    }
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
    case ShapeType::Lens: {
      // Its level changes by at most the distance moved: a surface within m of the box passes
      // within |e| + m of the box's centre.
      if (!overlapsBounds()) return false;
      return !(std::fabs(level(c)) > norm(e) + m);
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

// ---- Scene files (docs/scene-format.md, "objects") ----

Shape Shape::lensFromJson(const Field& f) {
  Shape s;
  if (f.has("center") && f.has("vertex")) f.at("vertex").fail("a lens is placed by \"center\" or \"vertex\", not both");
  const Vec3 axis = normalize(f.directionOr("axis", {0, 0, 1}));
  const double thickness = f.at("thickness").positive(), diameter = f.at("diameter").positive();
  double curvature[2], conic[2], poly[2][Shape::kPolyTerms] = {};
  int terms[2] = {0, 0};
  for (int i = 0; i < 2; ++i) {
    const std::string key = i == 0 ? "r1" : "r2";
    const Field r = f.at(key);
    if (r.value().is_null() || (r.value().is_string() && (r.value() == "inf" || r.value() == "infinity"))) {
      curvature[i] = 0;
    } else {
      if (!r.value().is_number()) r.fail("must be a radius of curvature (a number), or null or \"inf\" for a flat face");
      const double R = r.number();
      if (R == 0) r.fail("a radius of curvature of 0: give null or \"inf\" for a flat face");
      curvature[i] = 1 / R;
    }
    conic[i] = f.has(i == 0 ? "k1" : "k2") ? f.at(i == 0 ? "k1" : "k2").number() : 0.0;
    const char* a = i == 0 ? "a1" : "a2";
    terms[i] = 0;
    if (f.has(a)) {
      const Field p = f.at(a);
      if (!p.value().is_array() || p.value().size() > std::size_t(Shape::kPolyTerms))
        p.fail("must be a list of at most " + std::to_string(Shape::kPolyTerms) +
               " coefficients (of rho^2, rho^4, ...)");
      terms[i] = static_cast<int>(p.value().size());
      for (int j = 0; j < terms[i]; ++j) poly[i][j] = p.at(std::size_t(j)).number();
    }
  }
  const Vec3 center = f.has("vertex") ? f.at("vertex").vec3() + axis * (0.5 * thickness) : f.vec3Or("center", {});
  const std::string fault = s.setLens(center, axis, thickness, diameter, curvature, conic, poly, terms);
  if (!fault.empty()) f.fail(fault);
  return s;
}

Shape Shape::fromJson(const Field& f) {
  Shape s;
  const std::string type = f.at("type").string();
  if (type == "sphere") {
    f.allowOnly({"type", "center", "radius"});
    s.type = ShapeType::Sphere;
    s.center = f.vec3Or("center", {});
    s.radius = f.at("radius").positive();
  } else if (type == "cylinder") {
    f.allowOnly({"type", "center", "axis", "radius", "length"});
    s.type = ShapeType::Cylinder;
    s.center = f.vec3Or("center", {});
    s.axis = normalize(f.directionOr("axis", {0, 0, 1}));
    s.radius = f.at("radius").positive();
    s.length = f.at("length").positive();
  } else if (type == "box") {
    f.allowOnly({"type", "center", "size"});
    s.type = ShapeType::Box;
    s.center = f.vec3Or("center", {});
    const Vec3 size = f.at("size").vec3();
    for (int i = 0; i < 3; ++i)
      if (!(size[i] > 0)) f.at("size").fail("must be positive on every axis");
    s.half = size * 0.5;
  } else if (type == "plane" || type == "disk") {
    if (type == "plane") f.allowOnly({"type", "point", "normal"});
    else f.allowOnly({"type", "center", "normal", "radius"});
    s.type = type == "plane" ? ShapeType::Plane : ShapeType::Disk;
    s.center = f.vec3Or(type == "plane" ? "point" : "center", {});
    s.axis = normalize(f.at("normal").direction());
    if (type == "disk") s.radius = f.at("radius").positive();
  } else if (type == "lens") {
    f.allowOnly({"type", "center", "vertex", "axis", "diameter", "thickness", "r1", "r2", "k1", "k2", "a1", "a2"});
    s = lensFromJson(f);
  } else {
    f.at("type").fail("unknown shape \"" + type + "\" (known: sphere, cylinder, box, plane, disk, lens)");
  }
  return s;
}

}  // namespace grin
