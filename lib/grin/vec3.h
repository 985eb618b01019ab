/// @file vec3.h
/// @brief A small 3-vector of doubles: the one geometric type the core uses.
#pragma once

#include <cmath>

/// Forces inlining of the small formulas the integrators call per stage.
#if defined(__GNUC__)
#define GRIN_INLINE __attribute__((always_inline)) inline
/// The same for a lambda (after its parameter list), and a function whose calls are all inlined.
#define GRIN_LAMBDA_INLINE __attribute__((always_inline))
#define GRIN_FLATTEN __attribute__((flatten))
#else
#define GRIN_INLINE inline
#define GRIN_LAMBDA_INLINE
#define GRIN_FLATTEN
#endif

namespace grin {

/// pi to double precision (the same double as POSIX's M_PI), the one definition the core, the
/// tests and the benchmarks use.
constexpr double kPi = 3.14159265358979323846;

/// std::fmax and std::fmin (a NaN argument gives the other one), inlined: without
/// -ffinite-math-only GCC calls libm for those, which showed in profiles of the tracer.
GRIN_INLINE double maxOf(double a, double b) { return (a > b || std::isnan(b)) ? a : b; }
GRIN_INLINE double minOf(double a, double b) { return (a < b || std::isnan(b)) ? a : b; }

struct Vec3 {
  double x = 0, y = 0, z = 0;

  constexpr Vec3() = default;
  constexpr Vec3(double x_, double y_, double z_) : x(x_), y(y_), z(z_) {}
  /// Copied component by component: the implicit copy moves 16 bytes and 8, and a vector
  /// written a moment before by three 8-byte stores (an arithmetic result stored in place, as
  /// the ray's state is at every step) cannot be read back by a 16-byte load until the stores
  /// reach the cache. Three 8-byte loads take their values from the stores. The layout stays
  /// three doubles (standard layout; bytes copied as before where code copies bytes).
  constexpr Vec3(const Vec3& o) : x(o.x), y(o.y), z(o.z) {}
  constexpr Vec3& operator=(const Vec3& o) {
    x = o.x;
    y = o.y;
    z = o.z;
    return *this;
  }

  constexpr double operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
  double& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }

  constexpr Vec3 operator+(const Vec3& o) const { return {x + o.x, y + o.y, z + o.z}; }
  constexpr Vec3 operator-(const Vec3& o) const { return {x - o.x, y - o.y, z - o.z}; }
  constexpr Vec3 operator-() const { return {-x, -y, -z}; }
  constexpr Vec3 operator*(double s) const { return {x * s, y * s, z * s}; }
  constexpr Vec3 operator/(double s) const { return {x / s, y / s, z / s}; }
  Vec3& operator+=(const Vec3& o) { x += o.x; y += o.y; z += o.z; return *this; }
  Vec3& operator-=(const Vec3& o) { x -= o.x; y -= o.y; z -= o.z; return *this; }
  Vec3& operator*=(double s) { x *= s; y *= s; z *= s; return *this; }
};

constexpr Vec3 operator*(double s, const Vec3& v) { return v * s; }
constexpr double dot(const Vec3& a, const Vec3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
constexpr Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double norm(const Vec3& a) { return std::sqrt(dot(a, a)); }
constexpr double norm2(const Vec3& a) { return dot(a, a); }
inline Vec3 normalize(const Vec3& a) { return a / norm(a); }
inline bool isFinite(const Vec3& a) {
  return std::isfinite(a.x) && std::isfinite(a.y) && std::isfinite(a.z);
}

/// An axis-aligned box; empty when lo > hi on any axis.
struct Box {
  Vec3 lo, hi;

  bool contains(const Vec3& p) const {
    return p.x >= lo.x && p.x <= hi.x && p.y >= lo.y && p.y <= hi.y && p.z >= lo.z && p.z <= hi.z;
  }
  /// Whether the two boxes share a point once this one is widened by `margin` on every side.
  bool overlaps(const Box& o, double margin = 0) const {
    return !(lo.x - margin > o.hi.x || hi.x + margin < o.lo.x || lo.y - margin > o.hi.y ||
             hi.y + margin < o.lo.y || lo.z - margin > o.hi.z || hi.z + margin < o.lo.z);
  }
  /// Signed distance-like level: negative inside, zero on the surface, positive outside
  /// (exact outside along axes, the distance to the nearest face inside).
  double level(const Vec3& p) const {
    double d = -1e300;
    for (int i = 0; i < 3; ++i) {
      d = maxOf(d, lo[i] - p[i]);
      d = maxOf(d, p[i] - hi[i]);
    }
    return d;
  }
  /// Parameter s >= 0 at which the line p + s u leaves the box (p inside); +inf if never.
  double exitDistance(const Vec3& p, const Vec3& u) const {
    double s = INFINITY;
    for (int i = 0; i < 3; ++i) {
      if (u[i] > 0) s = minOf(s, (hi[i] - p[i]) / u[i]);
      else if (u[i] < 0) s = minOf(s, (lo[i] - p[i]) / u[i]);
    }
    return maxOf(s, 0.0);
  }
  Vec3 extent() const { return hi - lo; }
  double diagonal() const { return norm(hi - lo); }
};

}  // namespace grin
