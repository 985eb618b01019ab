/// @file surface.h
/// @brief What each kind of surface does to light, written once: its branches and their weights.
#pragma once

#include "grin/geometry/geometry.h"
#include "grin/geometry/optics.h"
#include "grin/tracer.h"

namespace grin {

/// One thing a surface does to the light arriving at it (as the decision the tracer follows),
/// with the fraction of the arriving power that goes that way.
struct SurfaceBranch : SurfaceDecision {
  /// Reflected or transmitted: the fraction carried (Fresnel's R and 1 - R at a dielectric, 1 at
  /// a mirror or under total internal reflection). Stopped: at a diffuse surface its albedo (the
  /// fraction scattered back over the cosine lobe, whose directions the caller samples), else 1
  /// (absorbed or received).
  double weight = 1;
};

/// What a surface does to the light arriving at it, for every surface kind in one place: one
/// branch, or two at a dielectric short of total internal reflection (reflected first, then
/// transmitted, with weights R and 1 - R; R may be 0 or 1). The physics is here and the rule that
/// picks a branch is the caller's: the branch of more energy (the tracer's deterministic rule), a
/// random draw by weight (photons; eye paths in random mode), or both (eye paths that split).
///
/// An absorber absorbs, a receiver receives, a diffuse surface stops the traced ray (scattering
/// its albedo), a mirror reflects, and a dielectric reflects totally beyond the critical angle and
/// otherwise reflects R and transmits 1 - R by Snell's law (hit.fresnel). Directions are unit to a
/// few ulp, not normalised: the tracer normalises a decision only where it is further off.
///
/// The count and the weights are known at once; a branch's direction is computed when that
/// branch is asked for (branch(i)), so a rule that takes one branch computes one direction. The
/// value keeps what it needs of the interaction, not a reference to it.
class SurfaceBranches {
 public:
  explicit SurfaceBranches(const SurfaceInteraction& hit)
      : mKind(hit.object->kind), mDirection(hit.direction), mNormal(hit.normal), mN1(hit.n1), mN2(hit.n2),
        mCosT(hit.fresnel.cosT), mR(hit.fresnel.R), mAlbedo(hit.object->albedo), mTir(hit.fresnel.tir) {}

  /// 2 at a dielectric short of total internal reflection, else 1.
  int count() const { return mKind == SurfaceKind::Dielectric && !mTir ? 2 : 1; }
  /// Whether the ray goes on from here along a branch (a mirror or a dielectric).
  bool specular() const { return mKind == SurfaceKind::Mirror || mKind == SurfaceKind::Dielectric; }
  /// Branch i's fraction of the arriving power (SurfaceBranch::weight).
  double weight(int i) const {
    if (mKind == SurfaceKind::Diffuse) return mAlbedo;
    if (count() == 2) return i == 0 ? mR : 1 - mR;
    return 1;
  }
  /// Branch i (0 <= i < count()), its direction computed here.
  SurfaceBranch branch(int i) const {
    SurfaceBranch b;
    b.weight = weight(i);
    switch (mKind) {
      case SurfaceKind::Absorber:
        b.event = SurfaceEvent::Absorbed;
        b.reason = Termination::HitAbsorber;
        break;
      case SurfaceKind::Diffuse:
        b.event = SurfaceEvent::Diffuse;
        b.reason = Termination::HitDiffuse;
        break;
      case SurfaceKind::Receiver:
        b.event = SurfaceEvent::Received;
        b.reason = Termination::HitReceiver;
        break;
      case SurfaceKind::Mirror:
        b.action = SurfaceAction::Reflect;
        b.event = SurfaceEvent::Mirror;
        b.direction = reflect(mDirection, mNormal);
        break;
      case SurfaceKind::Dielectric:
        if (i == 0) {
          b.action = SurfaceAction::Reflect;
          b.event = mTir ? SurfaceEvent::TotalInternalReflection : SurfaceEvent::Reflected;
          b.direction = reflect(mDirection, mNormal);
        } else {
          b.action = SurfaceAction::Transmit;
          b.event = SurfaceEvent::Refracted;
          b.direction = refractedVector(mDirection, mNormal, mN1, mN2, mCosT);
        }
        break;
    }
    return b;
  }
  /// The branch of more energy: reflection when R > 1/2 (R > 1 - R), else transmission.
  SurfaceBranch larger() const { return branch(count() == 2 && !(weight(0) > weight(1)) ? 1 : 0); }
  /// A branch drawn with the probability of its weight, with one number from `rng` where there
  /// are two branches and none where there is one.
  template <class Rng>
  SurfaceBranch drawn(Rng& rng) const {
    return branch(count() == 2 && !(rng.uniform() < weight(0)) ? 1 : 0);
  }

 private:
  SurfaceKind mKind;
  Vec3 mDirection, mNormal;
  double mN1, mN2, mCosT, mR, mAlbedo;
  bool mTir;
};

/// The branches of the surface at `hit` (SurfaceBranches).
inline SurfaceBranches surfaceBranches(const SurfaceInteraction& hit) { return SurfaceBranches(hit); }

}  // namespace grin
