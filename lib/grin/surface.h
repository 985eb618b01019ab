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
/// value reads the interaction it was made from when asked and copies nothing of it, so it is
/// used while that interaction lives (made from a temporary, it does not compile): the
/// interaction was just written, and a copy of its fields read back as wider loads stalls.
class SurfaceBranches {
 public:
  explicit SurfaceBranches(const SurfaceInteraction& hit) : mHit(&hit) {}
  explicit SurfaceBranches(const SurfaceInteraction&& hit) = delete;

  /// 2 at a dielectric short of total internal reflection, else 1.
  int count() const { return kind() == SurfaceKind::Dielectric && !mHit->fresnel.tir ? 2 : 1; }
  /// Whether the ray goes on from here along a branch (a mirror or a dielectric).
  bool specular() const { return kind() == SurfaceKind::Mirror || kind() == SurfaceKind::Dielectric; }
  /// Branch i's fraction of the arriving power (SurfaceBranch::weight).
  double weight(int i) const {
    if (kind() == SurfaceKind::Diffuse) return mHit->object->albedo;
    if (count() == 2) return i == 0 ? mHit->fresnel.R : 1 - mHit->fresnel.R;
    return 1;
  }
  /// Branch i (0 <= i < count()), its direction computed here.
  SurfaceBranch branch(int i) const {
    SurfaceBranch b;
    fill(i, b);
    b.weight = weight(i);
    return b;
  }
  /// Branch i as the decision the tracer follows (branch(i) without its weight). It is built in
  /// the caller's own value: the decision is returned at every event, and a copy of it read
  /// back from a temporary just written stalls on that memory.
  SurfaceDecision decision(int i) const {
    SurfaceDecision d;
    fill(i, d);
    return d;
  }
  /// The branch of more energy: reflection when R > 1/2 (R > 1 - R), else transmission.
  SurfaceDecision larger() const { return decision(count() == 2 && !(weight(0) > weight(1)) ? 1 : 0); }
  /// A branch drawn with the probability of its weight, with one number from `rng` where there
  /// are two branches and none where there is one.
  template <class Rng>
  SurfaceDecision drawn(Rng& rng) const {
    return decision(count() == 2 && !(rng.uniform() < weight(0)) ? 1 : 0);
  }

 private:
  SurfaceKind kind() const { return mHit->object->kind; }
  void fill(int i, SurfaceDecision& b) const {
    switch (kind()) {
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
        b.direction = reflect(mHit->direction, mHit->normal);
        break;
      case SurfaceKind::Dielectric:
        if (i == 0) {
          b.action = SurfaceAction::Reflect;
          b.event = mHit->fresnel.tir ? SurfaceEvent::TotalInternalReflection : SurfaceEvent::Reflected;
          b.direction = reflect(mHit->direction, mHit->normal);
        } else {
          b.action = SurfaceAction::Transmit;
          b.event = SurfaceEvent::Refracted;
          b.direction = refractedVector(mHit->direction, mHit->normal, mHit->n1, mHit->n2, mHit->fresnel.cosT);
        }
        break;
    }
  }
  const SurfaceInteraction* mHit;
};

/// The branches of the surface at `hit` (SurfaceBranches).
inline SurfaceBranches surfaceBranches(const SurfaceInteraction& hit) { return SurfaceBranches(hit); }
SurfaceBranches surfaceBranches(const SurfaceInteraction&& hit) = delete;

}  // namespace grin
