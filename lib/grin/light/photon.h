/// @file photon.h
/// @brief The photon record shared by forward photon tracing (sources -> surfaces) and the photon
/// maps and camera that read it (docs/method.md section 5).
///
/// A photon is stored where it meets a diffuse surface. Which map it belongs to follows Jensen's
/// path classes, with curved (gradient-medium) travel counted as specular:
///   - caustic map: no diffuse bounce yet, and the light came through at least one specular
///     interface (refraction, reflection, mirror) or a curved segment (L {S|G}+ D);
///   - direct: no diffuse bounce and no specular or curved travel (L D): straight line of sight
///     from the source, so shadow rays may replace it;
///   - global map: after one or more diffuse bounces (L .* D .* D).
#pragma once

#include <cstdint>
#include <vector>

#include "grin/vec3.h"

namespace grin {

struct Photon {
  Vec3 r;                      ///< where it met the surface
  Vec3 dir;                    ///< unit direction of travel as it arrived
  Vec3 normal;                 ///< unit surface normal facing the side the photon came from
  double power = 0;            ///< watts carried (at `wavelength`)
  double wavelength = 550;     ///< nanometres
  int object = -1;             ///< the surface object (index into Geometry::objects())
  int diffuseBounces = 0;      ///< diffuse bounces before this hit
  bool viaSpecular = false;    ///< specular interface or curved segment since the last diffuse event
  std::uint64_t index = 0;     ///< the emitted photon's index (its random stream)

  bool caustic() const { return diffuseBounces == 0 && viaSpecular; }
  bool direct() const { return diffuseBounces == 0 && !viaSpecular; }
  bool global() const { return diffuseBounces > 0; }
};

using PhotonList = std::vector<Photon>;

}  // namespace grin
