/// @file bare.h
/// @brief The arithmetic limits the benchmarks measure the tracer against: loops that do only
/// the work of one step or one segment (no dispatch, no recording, no checks), compiled in the
/// same binary with the same flags as the tracer.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "grin/geometry/optics.h"
#include "grin/random.h"
#include "grin/tracer.h"

namespace grin::apps {

/// The bare Sharma RKN step on the parabolic profile n^2 = n0^2 (1 - g^2 rho^2) about the z axis,
/// `nsteps` steps of arc length `step`, with n at every stage for L and s. FixedDt false: arc-length
/// steps (dt = step / n at each step's start, so a square root and a division lie on the chain
/// from one step to the next). FixedDt true: the tracer's fixed steps, constant in t (dt = step / n
/// at the seed, as TraceSettings::step gives them), the like-for-like limit of its curved steps.
/// Returns s; `end` is the end point.
template <bool FixedDt>
inline double bareSharmaLoop(double n0, double g, const Seed& seed, double step, long nsteps, Vec3& end) {
  const double k = n0 * n0 * g * g, n02 = n0 * n0;
  auto D = [k, n02](const Vec3& r, double& n) {
    const double n2 = n02 - k * (r.x * r.x + r.y * r.y);
    n = std::sqrt(n2);
    return Vec3(-k * r.x, -k * r.y, 0.0);
  };
  Vec3 r = seed.origin;
  double n;
  Vec3 Dr = D(r, n);
  Vec3 T = normalize(seed.direction) * n;
  const double h0 = step / n;
  double L = 0, s = 0;
  for (long i = 0; i < nsteps; ++i) {
    const double h = FixedDt ? h0 : step / n;
    const Vec3 A = Dr * h;
    double n2, n3;
    const Vec3 B = D(r + T * (0.5 * h) + A * (0.125 * h), n2) * h;
    const Vec3 C = D(r + T * h + B * (0.5 * h), n3) * h;
    L += h / 6 * (n * n + 4 * n2 * n2 + n3 * n3);
    s += h / 6 * (n + 4 * n2 + n3);
    r = r + (T + (A + 2.0 * B) * (1.0 / 6.0)) * h;
    T = T + (A + 4.0 * B + C) * (1.0 / 6.0);
    Dr = D(r, n);
  }
  end = r + Vec3(L * 1e-300, s * 1e-300, 0);  // keep L and s alive
  return s;
}

inline double bareSharma(double n0, double g, const Seed& seed, double step, long nsteps, Vec3& end) {
  return bareSharmaLoop<false>(n0, g, seed, step, nsteps, end);
}
inline double bareSharmaFixedDt(double n0, double g, const Seed& seed, double step, long nsteps, Vec3& end) {
  return bareSharmaLoop<true>(n0, g, seed, step, nsteps, end);
}

/// A stepped fiber as a bare ray tracer sees it: concentric homogeneous cylinders about the z
/// axis (radius[k], index[k], increasing radii) between the planes z = z0 and z = z1, in air.
struct BareSteppedFiber {
  std::vector<double> radius, index;
  double z0 = 0, z1 = 1;
};

/// Straight segments of one photon from `origin` along unit `dir` through `f`: the exact next
/// surface (the two cylinders around the shell and the end faces), a Fresnel draw from `rng`
/// (reflected with probability R), reflection or Snell refraction; the photon ends with its
/// first segment in air after leaving the fiber. Returns the segments taken.
inline int bareSteppedPhoton(const BareSteppedFiber& f, Vec3 p, Vec3 d, CounterRng& rng) {
  const int nShells = static_cast<int>(f.radius.size());
  int k = nShells;  // the medium: shell k (inside radius[k], outside radius[k-1]); nShells: air
  int segments = 0;
  auto fresnelStep = [&](const Vec3& nrm, double n1, double n2, int to) {
    // nrm: unit, facing the arriving ray.
    const double cosI = -dot(d, nrm);
    const FresnelResult fr = fresnel(cosI, n1, n2);
    if (fr.tir || rng.uniform() < fr.R) {
      d = reflect(d, nrm);
    } else {
      d = refract(d, nrm, n1, n2, fr.cosT);
      k = to;
    }
  };
  // Into the input face from air.
  ++segments;
  if (!(d.z > 0)) return segments;
  {
    const double t = (f.z0 - p.z) / d.z;
    p = p + d * t;
    const double rho2 = p.x * p.x + p.y * p.y;
    int s = 0;
    while (s < nShells && rho2 >= f.radius[s] * f.radius[s]) ++s;
    if (s == nShells) return segments;
    fresnelStep(Vec3(0, 0, -1), 1.0, f.index[s], s);
    if (k == nShells) return segments + 1;
  }
  while (k < nShells && segments < 100000) {
    ++segments;
    const double a = d.x * d.x + d.y * d.y, b = p.x * d.x + p.y * d.y,
                 c0 = p.x * p.x + p.y * p.y;
    double t = INFINITY;
    int surf = 0;  // 1 outer cylinder, -1 inner cylinder, 2 an end face
    if (a > 0) {
      const double R = f.radius[k];
      const double disc = b * b - a * (c0 - R * R);
      const double to = (-b + std::sqrt(std::fmax(disc, 0.0))) / a;
      if (to > 0) { t = to; surf = 1; }
      if (k > 0) {
        const double r = f.radius[k - 1];
        const double di = b * b - a * (c0 - r * r);
        if (b < 0 && di > 0) {
          const double ti = (-b - std::sqrt(di)) / a;
          if (ti > 1e-12 && ti < t) { t = ti; surf = -1; }
        }
      }
    }
    const double tz = d.z > 0 ? (f.z1 - p.z) / d.z : d.z < 0 ? (f.z0 - p.z) / d.z : INFINITY;
    if (tz < t) { t = tz; surf = 2; }
    p = p + d * t;
    const double n1 = f.index[k];
    if (surf == 2) {
      fresnelStep(Vec3(0, 0, d.z > 0 ? -1 : 1), n1, 1.0, nShells);
    } else {
      const double rho = std::sqrt(p.x * p.x + p.y * p.y);
      const Vec3 out(p.x / rho, p.y / rho, 0);
      if (surf == 1) fresnelStep(-out, n1, k + 1 < nShells ? f.index[k + 1] : 1.0, k + 1);
      else fresnelStep(out, n1, f.index[k - 1], k - 1);
    }
  }
  return segments + 1;  // the last one, in air
}

}  // namespace grin::apps
