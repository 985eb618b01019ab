/// @file analytic.h
/// @brief Media given by closed-form index profiles, each with its analytic gradient.
///
/// The formulas are exactly those of the scene format (docs/scene-format.md); several have exact
/// ray solutions (docs/method.md section 3) that the tests check against. The wavelength is
/// accepted and ignored, but by ChromaticParabolicMedium and ChromaticPolynomialMedium, whose
/// coefficients depend on it.
#pragma once

#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <map>
#include <utility>

#include "grin/integrators.h"
#include "grin/light/spectrum.h"
#include "grin/medium.h"

namespace grin {

class Field;

/// A sample is an index only when n > 0, n^2 (hence |T|^2 and dL/dt) is finite and D is finite:
/// extreme parameters (a huge gradient, a tiny radius) overflow or underflow and must read as
/// "no valid index" (Medium::sample's contract), never reach the integrators.
GRIN_INLINE bool validSample(const IndexSample& s) {
  return s.n > 0 && s.n < 1e150 && isFinite(s.D);
}

/// n constant: every step is one exact straight segment.
class HomogeneousMedium final : public Medium {
 public:
  /// From a scene file's medium entry of this type (docs/scene-format.md); media/analytic.cpp.
  static MediumPtr fromJson(const Field& f);
  explicit HomogeneousMedium(double n) : mN(n) {}
  std::string kind() const override { return "homogeneous"; }
  bool sample(const Vec3&, double, IndexSample& out) const override {
    out.n = mN;
    out.D = Vec3();
    return true;
  }
  TransferLimit transferLimit(const RayState&, const IndexSample&, double) const override {
    return {INFINITY, true};
  }
  StepResult transfer(const RayState& s0, const IndexSample& S0, double dt,
                      const StepSpec&) const override {
    return straightStep(s0, S0, dt);
  }
  double n() const { return mN; }

 private:
  double mN;
};

/// GRIN fiber: n^2 = n0^2 (1 - g^2 rho^2), rho the distance from the axis (origin, unit axis).
class ParabolicMedium final : public SmoothMedium<ParabolicMedium> {
 public:
  /// From a scene file's medium entry of this type (docs/scene-format.md); media/analytic.cpp.
  static MediumPtr fromJson(const Field& f);
  ParabolicMedium(double n0, double g, const Vec3& origin, const Vec3& axis)
      : mN0(n0), mG(g), mO(origin), mA(normalize(axis)), mN02(n0 * n0), mK(n0 * n0 * g * g),
        mAlongZ(mA.x == 0 && mA.y == 0 && mA.z == 1),
        mValidIfPositive(mK > 0 && mN02 < 1e300 && mN02 * mK < 1e300) {}
  std::string kind() const override { return "parabolic"; }
  GRIN_INLINE bool eval(const Vec3& r, double, IndexSample& out) const {
    const Vec3 d = r - mO;
    // About the z axis the projection d - A (d.A) is (d.x, d.y, 0) exactly (to the sign of a
    // zero), so the general formula's six products and sums are skipped there.
    const Vec3 rho = mAlongZ ? Vec3(d.x, d.y, 0.0) : d - mA * dot(d, mA);
    const double n2 = mN02 - mK * norm2(rho);
    if (!(n2 > 0)) return false;
    out.n = std::sqrt(n2);
    out.D = rho * (-mK);
    return mValidIfPositive || validSample(out);
  }
  double n0() const { return mN0; }
  double g() const { return mG; }
  const Vec3& origin() const { return mO; }
  const Vec3& axis() const { return mA; }

 private:
  double mN0, mG;
  Vec3 mO, mA;
  double mN02, mK;  ///< n0^2 and n0^2 g^2
  bool mAlongZ;     ///< the axis is +z
  /// n^2 > 0 alone makes the sample valid: then n <= n0 < 1e150, and rho (finite, as n^2 is
  /// finite and > 0 with K > 0) has K |rho|^2 < n0^2, so |D| = K |rho| < n0 sqrt(K), finite.
  bool mValidIfPositive;
};

/// GRIN fiber (a Selfoc rod) whose coefficients depend on the wavelength: n^2 = n0(l)^2 (1 -
/// g(l)^2 rho^2), each coefficient its value at the law's reference wavelength plus the law's
/// offset (Dispersion::offset: n0(l) = n0 + Delta_n0(l) - Delta_n0(l_ref), g likewise). So the
/// pitch 2 pi / g(l) changes with colour, not only the index on the axis.
class ChromaticParabolicMedium final : public SmoothMedium<ChromaticParabolicMedium> {
 public:
  /// `base` with a dispersion law per coefficient, from the object `laws` of a scene file's
  /// "dispersion" (docs/scene-format.md), checked to keep the profile valid across the visible.
  static MediumPtr fromJson(const Field& laws, const ParabolicMedium& base);
  ChromaticParabolicMedium(double n0, double g, Dispersion n0Law, Dispersion gLaw, const Vec3& origin, const Vec3& axis)
      : mN0(n0), mG(g), mN0Law(std::move(n0Law)), mGLaw(std::move(gLaw)), mO(origin), mA(normalize(axis)) {}
  std::string kind() const override { return "parabolic+chromatic"; }
  GRIN_INLINE bool eval(const Vec3& r, double wavelength, IndexSample& out) const {
    const Coefficients& c = at(wavelength);
    const Vec3 d = r - mO;
    const Vec3 rho = d - mA * dot(d, mA);
    const double n2 = c.n02 - c.K * norm2(rho);
    if (!(n2 > 0)) return false;
    out.n = std::sqrt(n2);
    out.D = rho * (-c.K);
    return validSample(out);
  }
  double n0At(double wavelength) const { return mN0 + mN0Law.offset(wavelength); }
  double gAt(double wavelength) const { return mG + mGLaw.offset(wavelength); }
  std::vector<std::vector<std::size_t>> wavelengthGroups(const std::vector<double>& wavelengths) const override {
    // Wavelengths of the same two coefficients share a path.
    std::map<std::pair<double, double>, std::vector<std::size_t>> by;
    for (std::size_t i = 0; i < wavelengths.size(); ++i) by[{n0At(wavelengths[i]), gAt(wavelengths[i])}].push_back(i);
    std::vector<std::vector<std::size_t>> out;
    for (auto& [k, v] : by) out.push_back(std::move(v));
    return out;
  }
  const Dispersion& n0Law() const { return mN0Law; }
  const Dispersion& gLaw() const { return mGLaw; }

 private:
  struct Coefficients {
    std::uint64_t owner = 0;
    double wavelength = NAN, n02 = 0, K = 0;
  };
  /// The coefficients at one wavelength, kept per thread for the last wavelength asked (a ray
  /// keeps its wavelength, so the laws are evaluated once a ray, not at every step's stages).
  GRIN_INLINE const Coefficients& at(double wavelength) const {
    static thread_local Coefficients c;
    if (c.owner != mId || !(c.wavelength == wavelength)) {
      const double n0 = n0At(wavelength), g = gAt(wavelength);
      c = {mId, wavelength, n0 * n0, n0 * n0 * g * g};
    }
    return c;
  }
  static std::uint64_t nextId() {
    static std::atomic<std::uint64_t> counter{0};
    return ++counter;
  }
  double mN0, mG;
  Dispersion mN0Law, mGLaw;
  Vec3 mO, mA;
  std::uint64_t mId = nextId();  ///< no other medium of this kind in the process has it
};

/// Luneburg lens: n^2 = 2 - |r-c|^2 / R^2 inside the sphere, 1 outside. Two smooth regions:
/// 0 inside, 1 outside; outside, the ray is a straight segment up to the sphere.
class LuneburgMedium final : public SmoothMedium<LuneburgMedium> {
 public:
  /// From a scene file's medium entry of this type (docs/scene-format.md); media/analytic.cpp.
  static MediumPtr fromJson(const Field& f);
  LuneburgMedium(const Vec3& center, double radius) : mC(center), mR(radius) {}
  std::string kind() const override { return "luneburg"; }
  GRIN_INLINE bool eval(const Vec3& r, double, IndexSample& out) const {
    const Vec3 d = r - mC;
    const double q = norm2(d) / (mR * mR);
    if (q >= 1.0) {
      out.n = 1.0;
      out.D = Vec3();
      return true;
    }
    return evalInside(d, q, out);
  }
  /// The inside formula, extended past the sphere (valid while |r-c|^2 < 2 R^2).
  GRIN_INLINE bool evalInside(const Vec3& d, double q, IndexSample& out) const {
    if (!(q < 2.0)) return false;
    out.n = std::sqrt(2.0 - q);
    out.D = d * (-1.0 / (mR * mR));
    return validSample(out);
  }
  /// Consistent with regionLevel to the last bit: a point where the level is 0 is outside (with
  /// norm2 < R^2 here, a ray on the sphere heading out stayed in region 0 and the tracer's
  /// zero-length landing step repeated forever).
  int region(const Vec3& r) const override { return norm(r - mC) - mR < 0 ? 0 : 1; }
  double regionLevel(int reg, const Vec3& r) const override {
    const double l = norm(r - mC) - mR;
    return reg == 0 ? l : -l;
  }
  TransferLimit transferLimit(const RayState& s, const IndexSample& S, double) const override;
  StepResult transfer(const RayState& s0, const IndexSample& S0, double dt,
                      const StepSpec& spec) const override {
    if (spec.region == 1) return straightStep(s0, S0, dt);
    auto inside = [this](const Vec3& r, IndexSample& S) {
      const Vec3 d = r - mC;
      return evalInside(d, norm2(d) / (mR * mR), S);
    };
    return stepWith(inside, s0, S0, dt, spec);
  }
  const Vec3& center() const { return mC; }
  double radius() const { return mR; }

 private:
  Vec3 mC;
  double mR;
};

/// Maxwell's fish-eye: n = n0 / (1 + |r-c|^2 / R^2). Rays are circles.
class FisheyeMedium final : public SmoothMedium<FisheyeMedium> {
 public:
  /// From a scene file's medium entry of this type (docs/scene-format.md); media/analytic.cpp.
  static MediumPtr fromJson(const Field& f);
  FisheyeMedium(const Vec3& center, double radius, double n0) : mC(center), mR(radius), mN0(n0) {}
  std::string kind() const override { return "fisheye"; }
  GRIN_INLINE bool eval(const Vec3& r, double, IndexSample& out) const {
    const Vec3 d = r - mC;
    const double inv = 1.0 / (1.0 + norm2(d) / (mR * mR));
    out.n = mN0 * inv;
    out.D = d * (-2.0 * mN0 * mN0 * inv * inv * inv / (mR * mR));
    return validSample(out);
  }

 private:
  Vec3 mC;
  double mR, mN0;
};

/// A mirage layer: n^2 = n0^2 + a . (r - o). D = a / 2 is constant: rays are exact parabolas.
class LinearN2Medium final : public SmoothMedium<LinearN2Medium> {
 public:
  /// From a scene file's medium entry of this type (docs/scene-format.md); media/analytic.cpp.
  static MediumPtr fromJson(const Field& f);
  LinearN2Medium(const Vec3& origin, const Vec3& a, double n0) : mO(origin), mA(a), mN0(n0) {}
  std::string kind() const override { return "linear_n2"; }
  GRIN_INLINE bool eval(const Vec3& r, double, IndexSample& out) const {
    const double n2 = mN0 * mN0 + dot(mA, r - mO);
    if (!(n2 > 0)) return false;
    out.n = std::sqrt(n2);
    out.D = mA * 0.5;
    return validSample(out);
  }
  const Vec3& a() const { return mA; }

 private:
  Vec3 mO, mA;
  double mN0;
};

/// Exponential atmosphere: n = 1 + (ns - 1) exp(-h / H), h the height above the ground point
/// along the unit up vector.
class ExponentialMedium final : public SmoothMedium<ExponentialMedium> {
 public:
  /// From a scene file's medium entry of this type (docs/scene-format.md); media/analytic.cpp.
  static MediumPtr fromJson(const Field& f);
  ExponentialMedium(const Vec3& ground, const Vec3& up, double ns, double H)
      : mG(ground), mU(normalize(up)), mNs(ns), mH(H) {}
  std::string kind() const override { return "exponential"; }
  GRIN_INLINE bool eval(const Vec3& r, double, IndexSample& out) const {
    const double h = dot(r - mG, mU);
    const double e = (mNs - 1.0) * std::exp(-h / mH);
    out.n = 1.0 + e;
    if (!(out.n > 0)) return false;
    out.D = mU * (-e * out.n / mH);
    return validSample(out);
  }

 private:
  Vec3 mG, mU;
  double mNs, mH;
};

/// Zemax "Gradient 3" polynomial along an axis: n = n0 + nr2 rho^2 + nr4 rho^4 + nr6 rho^6
/// + nz1 z + nz2 z^2 + nz3 z^3, z measured from the origin along the unit axis.
class PolynomialMedium final : public SmoothMedium<PolynomialMedium> {
 public:
  /// From a scene file's medium entry of this type (docs/scene-format.md); media/analytic.cpp.
  static MediumPtr fromJson(const Field& f);
  struct Coefficients { double n0 = 1, nr2 = 0, nr4 = 0, nr6 = 0, nz1 = 0, nz2 = 0, nz3 = 0; };
  PolynomialMedium(const Coefficients& c, const Vec3& origin, const Vec3& axis)
      : mC(c), mO(origin), mA(normalize(axis)) {}
  std::string kind() const override { return "polynomial"; }
  GRIN_INLINE bool eval(const Vec3& r, double, IndexSample& out) const {
    const Vec3 d = r - mO;
    const double z = dot(d, mA);
    const Vec3 rho = d - mA * z;
    const double p = norm2(rho);
    out.n = mC.n0 + p * (mC.nr2 + p * (mC.nr4 + p * mC.nr6)) + z * (mC.nz1 + z * (mC.nz2 + z * mC.nz3));
    if (!(out.n > 0)) return false;
    const double dndp = mC.nr2 + p * (2.0 * mC.nr4 + 3.0 * mC.nr6 * p);
    const double dndz = mC.nz1 + z * (2.0 * mC.nz2 + 3.0 * mC.nz3 * z);
    out.D = (rho * (2.0 * dndp) + mA * dndz) * out.n;
    return validSample(out);
  }
  const Coefficients& coefficients() const { return mC; }
  const Vec3& origin() const { return mO; }
  const Vec3& axis() const { return mA; }

 private:
  Coefficients mC;
  Vec3 mO, mA;
};

/// The Gradient 3 polynomial whose coefficients depend on the wavelength: each its value at its
/// law's reference wavelength plus the law's offset (Dispersion::offset), as for
/// ChromaticParabolicMedium. At one wavelength it is the PolynomialMedium of the coefficients
/// there (coefficientsAt), to the bit.
class ChromaticPolynomialMedium final : public SmoothMedium<ChromaticPolynomialMedium> {
 public:
  /// `base` with a dispersion law per coefficient, from the object `laws` of a scene file's
  /// "dispersion" (docs/scene-format.md), checked to keep the profile valid across the visible.
  static MediumPtr fromJson(const Field& laws, const PolynomialMedium& base);
  /// The laws in the order n0, nr2, nr4, nr6, nz1, nz2, nz3 (Law::None: a constant).
  ChromaticPolynomialMedium(const PolynomialMedium::Coefficients& c, std::array<Dispersion, 7> laws,
                            const Vec3& origin, const Vec3& axis)
      : mC(c), mLaws(std::move(laws)), mO(origin), mA(normalize(axis)) {}
  std::string kind() const override { return "polynomial+chromatic"; }
  GRIN_INLINE bool eval(const Vec3& r, double wavelength, IndexSample& out) const {
    return PolynomialMedium(at(wavelength).c, mO, mA).eval(r, wavelength, out);
  }
  PolynomialMedium::Coefficients coefficientsAt(double wavelength) const {
    PolynomialMedium::Coefficients c = mC;
    double* v[7] = {&c.n0, &c.nr2, &c.nr4, &c.nr6, &c.nz1, &c.nz2, &c.nz3};
    for (int i = 0; i < 7; ++i) *v[i] += mLaws[i].offset(wavelength);
    return c;
  }
  std::vector<std::vector<std::size_t>> wavelengthGroups(const std::vector<double>& wavelengths) const override {
    std::map<std::array<double, 7>, std::vector<std::size_t>> by;
    for (std::size_t i = 0; i < wavelengths.size(); ++i) {
      const PolynomialMedium::Coefficients c = coefficientsAt(wavelengths[i]);
      by[{c.n0, c.nr2, c.nr4, c.nr6, c.nz1, c.nz2, c.nz3}].push_back(i);
    }
    std::vector<std::vector<std::size_t>> out;
    for (auto& [k, v] : by) out.push_back(std::move(v));
    return out;
  }
  const Vec3& origin() const { return mO; }
  const Vec3& axis() const { return mA; }

 private:
  struct Cache {
    std::uint64_t owner = 0;
    double wavelength = NAN;
    PolynomialMedium::Coefficients c;
  };
  /// The coefficients at the last wavelength asked, per thread (see ChromaticParabolicMedium).
  GRIN_INLINE const Cache& at(double wavelength) const {
    static thread_local Cache k;
    if (k.owner != mId || !(k.wavelength == wavelength)) k = {mId, wavelength, coefficientsAt(wavelength)};
    return k;
  }
  static std::uint64_t nextId() {
    static std::atomic<std::uint64_t> counter{0};
    return ++counter;
  }
  PolynomialMedium::Coefficients mC;
  std::array<Dispersion, 7> mLaws;
  Vec3 mO, mA;
  std::uint64_t mId = nextId();
};

}  // namespace grin
