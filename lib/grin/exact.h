/// @file exact.h
/// @brief Exact ray solutions in the reduced parameter t (docs/method.md section 3), for tests and
/// benchmarks. Each gives the state at t from the state at 0.
#pragma once

#include <cmath>

#include "grin/medium.h"

namespace grin::exact {

/// Parabolic fiber n^2 = n0^2 (1 - g^2 rho^2), axis through the origin along z: the transverse
/// motion is harmonic with W = n0 g, the axial one uniform. L(t) = int n^2 dt in closed form.
inline RayState parabolic(double n0, double g, const RayState& s0, double t) {
  const double W = n0 * g, c = std::cos(W * t), s = std::sin(W * t);
  RayState out = s0;
  out.t = s0.t + t;
  out.r.x = s0.r.x * c + s0.T.x / W * s;
  out.r.y = s0.r.y * c + s0.T.y / W * s;
  out.r.z = s0.r.z + s0.T.z * t;
  out.T.x = -s0.r.x * W * s + s0.T.x * c;
  out.T.y = -s0.r.y * W * s + s0.T.y * c;
  out.T.z = s0.T.z;
  // int_0^t x^2 for x = a cos Wt + b sin Wt
  auto sq = [&](double a, double b) {
    const double s2 = std::sin(2 * W * t), sn = std::sin(W * t);
    return a * a * (t / 2 + s2 / (4 * W)) + b * b * (t / 2 - s2 / (4 * W)) + a * b * sn * sn / W;
  };
  const double rho2 = sq(s0.r.x, s0.T.x / W) + sq(s0.r.y, s0.T.y / W);
  out.L = s0.L + n0 * n0 * t - W * W * rho2;
  out.s = NAN;  // no closed form; see arcLength()
  return out;
}

/// Luneburg lens of radius R about the origin, inside: r(t) = r0 cos(t/R) + R T0 sin(t/R).
inline RayState luneburg(double R, const RayState& s0, double t) {
  const double c = std::cos(t / R), s = std::sin(t / R);
  RayState out = s0;
  out.t = s0.t + t;
  out.r = s0.r * c + s0.T * (R * s);
  out.T = s0.r * (-s / R) + s0.T * c;
  out.s = NAN;
  out.L = NAN;
  return out;
}

/// Linear n^2 = n0^2 + a.(r - o): D = a/2 constant, an exact parabola.
/// L(t) = int (n0^2 + a.(r(t) - o)) dt.
inline RayState linearN2(const Vec3& o, const Vec3& a, double n0, const RayState& s0, double t) {
  const Vec3 D = a * 0.5;
  RayState out = s0;
  out.t = s0.t + t;
  out.r = s0.r + s0.T * t + D * (0.5 * t * t);
  out.T = s0.T + D * t;
  out.L = s0.L + (n0 * n0 + dot(a, s0.r - o)) * t + dot(a, s0.T) * t * t / 2 + dot(a, D) * t * t * t / 6;
  out.s = NAN;
  return out;
}

/// Arc length s(t) = int_0^t |T(u)| du of an exact solution, by composite Gauss-Legendre
/// (5 points on `pieces` panels): converged to round-off for the smooth solutions above.
template <class Solution>
double arcLength(const Solution& solution, double t, int pieces = 2000) {
  static const double x[5] = {-0.9061798459386640, -0.5384693101056831, 0.0, 0.5384693101056831, 0.9061798459386640};
  static const double w[5] = {0.2369268850561891, 0.4786286704993665, 0.5688888888888889, 0.4786286704993665, 0.2369268850561891};
  double sum = 0;
  const double h = t / pieces;
  for (int p = 0; p < pieces; ++p)
    for (int k = 0; k < 5; ++k) sum += w[k] * norm(solution(h * (p + 0.5 + 0.5 * x[k])).T);
  return sum * h / 2;
}

}  // namespace grin::exact
