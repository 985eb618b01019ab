/// @file optics.h
/// @brief Interface optics: Snell refraction, Fresnel reflectance, total internal reflection,
/// mirror reflection. Directions are unit vectors; the normal faces the incoming side.
#pragma once

#include <cmath>

#include "grin/vec3.h"

namespace grin {

struct FresnelResult {
  double Rs = 1, Rp = 1;  ///< reflectance for s and p polarisation
  double R = 1;           ///< unpolarised reflectance (Rs + Rp) / 2; transmittance is 1 - R
  double cosT = 0;        ///< cosine of the refraction angle (0 under TIR)
  bool tir = true;        ///< total internal reflection
};

/// Fresnel equations for a wave from index n1 into n2 at incidence cosine cosI in [0, 1].
inline FresnelResult fresnel(double cosI, double n1, double n2) {
  FresnelResult f;
  cosI = minOf(1.0, std::fabs(cosI));
  const double eta = n1 / n2;
  const double sin2T = eta * eta * (1.0 - cosI * cosI);
  if (sin2T >= 1.0) return f;  // beyond the critical angle
  f.tir = false;
  f.cosT = std::sqrt(1.0 - sin2T);
  const double rs = (n1 * cosI - n2 * f.cosT) / (n1 * cosI + n2 * f.cosT);
  const double rp = (n2 * cosI - n1 * f.cosT) / (n2 * cosI + n1 * f.cosT);
  f.Rs = rs * rs;
  f.Rp = rp * rp;
  f.R = 0.5 * (f.Rs + f.Rp);
  return f;
}

/// Mirror reflection of direction d about the unit normal n.
inline Vec3 reflect(const Vec3& d, const Vec3& n) { return d - n * (2.0 * dot(d, n)); }

/// Snell's law in vector form, not normalised: the refracted direction for unit d arriving
/// against the unit normal n (dot(d, n) < 0), from n1 into n2, with cosT from fresnel() for the
/// same incidence (then it is unit to a few ulp).
inline Vec3 refractedVector(const Vec3& d, const Vec3& n, double n1, double n2, double cosT) {
  const double eta = n1 / n2, cosI = -dot(d, n);
  return d * eta + n * (eta * cosI - cosT);
}

/// The refracted direction refractedVector gives, normalised.
inline Vec3 refract(const Vec3& d, const Vec3& n, double n1, double n2, double cosT) {
  return normalize(refractedVector(d, n, n1, n2, cosT));
}

}  // namespace grin
