/// @file dispersive.h
/// @brief A medium whose index depends on wavelength: a base medium (any profile) plus a
/// dispersion law, n(r, lambda) = n_base(r) + Delta(lambda) - Delta(lambda_ref) (spectrum.h).
///
/// The offset is constant in space, so grad n is the base gradient and D = n grad n is rescaled
/// by n / n_base; straight stretches of the base stay straight. Every distinct wavelength is its
/// own wavelength group (its path differs wherever n enters Snell's law or the ray equation).
/// @warning Steps use the base medium's sample(), not a region's smooth extension: a curved
/// step landing on a region boundary of a piecewise medium may see the neighbouring formula.
#pragma once

#include <map>

#include "grin/integrators.h"
#include "grin/light/spectrum.h"
#include "grin/medium.h"

namespace grin {

class Field;

class DispersiveMedium final : public Medium {
 public:
  DispersiveMedium(MediumPtr base, Dispersion law) : mBase(std::move(base)), mLaw(std::move(law)) {}
  /// `base` with the law of a scene file's "dispersion" field `law` (docs/scene-format.md),
  /// refused where it would make the index <= 0: n_base + Delta(lambda) - Delta(lambda_ref) is
  /// checked on a 5 x 5 x 5 lattice of `bounds` at wavelengths across the visible, wherever the
  /// base has an index (media/dispersive.cpp).
  static MediumPtr fromJson(const Field& law, MediumPtr base, const Box& bounds);
  std::string kind() const override { return mBase->kind() + "+dispersion"; }
  bool sample(const Vec3& r, double wavelength, IndexSample& out) const override {
    return eval(r, wavelength, mLaw.offset(wavelength), out);
  }
  std::vector<std::vector<std::size_t>> wavelengthGroups(
      const std::vector<double>& wavelengths) const override {
    // Wavelengths with the same offset share a path.
    std::map<double, std::vector<std::size_t>> byOffset;
    for (std::size_t i = 0; i < wavelengths.size(); ++i)
      byOffset[mLaw.offset(wavelengths[i])].push_back(i);
    std::vector<std::vector<std::size_t>> out;
    for (auto& [k, v] : byOffset) out.push_back(std::move(v));
    return out;
  }
  TransferLimit transferLimit(const RayState& s, const IndexSample& S,
                              double wavelength) const override {
    // Media measure dtMax with the sample they are given (dt = distance / S.n): ours.
    return mBase->transferLimit(s, S, wavelength);
  }
  int region(const Vec3& r) const override { return mBase->region(r); }
  double regionLevel(int reg, const Vec3& r) const override { return mBase->regionLevel(reg, r); }
  StepResult transfer(const RayState& s0, const IndexSample& S0, double dt,
                      const StepSpec& spec) const override {
    const double wl = spec.wavelength, off = mLaw.offset(wl);
    auto f = [this, wl, off](const Vec3& r, IndexSample& S) { return eval(r, wl, off, S); };
    return stepWith(f, s0, S0, dt, spec);
  }
  std::size_t memoryBytes() const override { return sizeof(*this) + mBase->memoryBytes(); }
  const Medium& base() const { return *mBase; }
  const Dispersion& law() const { return mLaw; }

 private:
  bool eval(const Vec3& r, double wavelength, double offset, IndexSample& out) const {
    IndexSample b;
    if (!mBase->sample(r, wavelength, b)) return false;
    out.n = b.n + offset;
    if (!(out.n > 0)) return false;
    out.D = b.D * (out.n / b.n);
    return true;
  }
  MediumPtr mBase;
  Dispersion mLaw;
};

}  // namespace grin
