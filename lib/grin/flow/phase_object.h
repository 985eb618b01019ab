/// @file phase_object.h
/// @brief A Gaussian index perturbation, the weak phase object of flow-imaging closed forms
/// (docs/method.md section 7): n = n0 + A exp(-rho^2 / s^2) w(z), rho the distance from the axis
/// through `origin`, z measured along it from `origin`, w(z) = exp(-z^2 / sz^2) (sz = inf: w = 1,
/// the perturbation extended along the beam). A may be negative (a hot spot in air).
#pragma once

#include <cmath>

#include "grin/integrators.h"
#include "grin/medium.h"

namespace grin {

class Field;

class GaussianMedium final : public SmoothMedium<GaussianMedium> {
 public:
  /// From a scene file's "gaussian" medium entry (docs/scene-format.md); flow/phase_object.cpp.
  static MediumPtr fromJson(const Field& f);
  GaussianMedium(double n0, double amplitude, double sigma, double sigmaZ, const Vec3& origin,
                 const Vec3& axis)
      : mN0(n0), mA(amplitude), mS(sigma), mSz(sigmaZ), mO(origin), mAx(normalize(axis)) {}
  std::string kind() const override { return "gaussian"; }
  GRIN_INLINE bool eval(const Vec3& r, double, IndexSample& out) const {
    const Vec3 d = r - mO;
    const double z = dot(d, mAx);
    const Vec3 rho = d - mAx * z;
    const double er = std::exp(-norm2(rho) / (mS * mS));
    const double ez = std::isfinite(mSz) ? std::exp(-z * z / (mSz * mSz)) : 1.0;
    const double p = mA * er * ez;
    out.n = mN0 + p;
    if (!(out.n > 0) || !std::isfinite(out.n)) return false;
    Vec3 g = rho * (-2.0 * p / (mS * mS));
    if (std::isfinite(mSz)) g += mAx * (-2.0 * p * z / (mSz * mSz));
    out.D = g * out.n;
    return isFinite(out.D);
  }
  double n0() const { return mN0; }
  double amplitude() const { return mA; }
  double sigma() const { return mS; }
  double sigmaZ() const { return mSz; }
  const Vec3& origin() const { return mO; }
  const Vec3& axis() const { return mAx; }

 private:
  double mN0, mA, mS, mSz;
  Vec3 mO, mAx;
};

}  // namespace grin
