/// @file photon_map.h
/// @brief Photon maps (Jensen 1996): photons stored on diffuse surfaces, held in a kd-tree
/// (nanoflann), read back as irradiance by k-nearest-neighbour density estimation; and
/// progressive radius reduction (Hachisuka & Jensen's progressive photon mapping) as an option.
///
/// Density estimation at a surface point x with unit normal n (facing the side being looked at):
/// only photons that lie on the same surface and arrived from the same side count: their stored
/// normal must agree with n (dot >= minNormalCos) and their distance to the plane through x
/// must not exceed maxPlaneDistance (a flat disc rather than a sphere, so photons on a nearby
/// surface or the other face of a thin sheet are left out). Of the k nearest such photons, at
/// distances r_1 <= ... <= r_k, the estimate is
///     E(x) = (sum of the powers of the k-1 nearest) / (pi r_k^2),
/// which for photons scattered as a Poisson process of uniform density is unbiased (the k-th
/// photon only fixes the radius: pi r_k^2 rho is Gamma(k)-distributed and E[1/Gamma(k)] =
/// 1/(k-1)); its relative standard deviation is 1/sqrt(k-2). Where fewer than k photons lie
/// within maxRadius, all of them count over the disc of radius maxRadius.
///
/// A map stores each photon packed in 24 bytes (StoredPhoton: float position, octahedral
/// direction and normal in 2 x 16 bits each, float power); with the tree's index, about 30 bytes
/// a photon (bytesPerPhoton()).
///
/// @warning A PhotonMap is immutable after construction; queries are thread-safe.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "grin/light/photon.h"

namespace grin {

/// Unit vector to 32 bits (octahedral map, 16-bit signed components): decoded within 1e-4 rad.
std::uint32_t octEncode(const Vec3& unit);
Vec3 octDecode(std::uint32_t code);

/// A photon as a map keeps it (what density estimation reads).
struct StoredPhoton {
  float r[3];
  std::uint32_t dir, normal;  ///< octEncode
  float power;
  Vec3 position() const { return {r[0], r[1], r[2]}; }
};

struct DensitySettings {
  int k = 64;                      ///< neighbours of a k-nearest estimate (>= 2)
  double maxRadius = INFINITY;     ///< no photon farther than this counts
  double minNormalCos = 0.5;       ///< photon normal . surface normal at least this
  /// Largest |(p - x) . n| of a counted photon; <= 0: 1e-4 of the diagonal of the map's photons.
  double maxPlaneDistance = 0;
};

struct IrradianceEstimate {
  double irradiance = 0;  ///< W/m^2
  double radius = 0;      ///< radius of the disc the estimate covers
  int photons = 0;        ///< photons found (k, or fewer within maxRadius)
};

class PhotonMap {
 public:
  PhotonMap();
  /// Builds the kd-tree over `photons` (packed; the list is not kept).
  explicit PhotonMap(const PhotonList& photons);
  ~PhotonMap();
  PhotonMap(PhotonMap&&) noexcept;
  PhotonMap& operator=(PhotonMap&&) noexcept;

  /// k-nearest-neighbour irradiance at x (normal n facing the viewed side).
  IrradianceEstimate irradiance(const Vec3& x, const Vec3& n, const DensitySettings& s) const;

  /// Power of the photons (filtered as above) strictly within `radius` of x; `count` receives
  /// how many there are.
  double fluxWithin(const Vec3& x, const Vec3& n, double radius, const DensitySettings& s,
                    int* count = nullptr) const;

  const std::vector<StoredPhoton>& photons() const { return mPhotons; }
  std::size_t size() const { return mPhotons.size(); }
  bool empty() const { return mPhotons.empty(); }
  /// Photons plus the tree's nodes and index, in bytes (an estimate of the tree's part).
  std::size_t memoryBytes() const;
  /// memoryBytes() / size() (0 when empty).
  double bytesPerPhoton() const { return empty() ? 0.0 : double(memoryBytes()) / double(size()); }
  /// Diagonal of the photons' bounding box (0 when empty).
  double extent() const { return mExtent; }

 private:
  struct Tree;
  double planeDistance(const DensitySettings& s) const;
  std::vector<StoredPhoton> mPhotons;
  std::unique_ptr<Tree> mTree;
  double mExtent = 0;
};

/// The maps a camera reads, one per class of photon path (photon.h): caustic (L {S|G}+ D),
/// direct (L D: used where shadow rays cannot be aimed) and global (after a diffuse bounce).
struct PhotonMaps {
  PhotonMap caustic, direct, global;
  double buildSeconds = 0;
  /// Sorts `photons` into the three maps and builds their trees; with `direct` false the direct
  /// photons are left out (every point the camera reads uses shadow rays).
  static PhotonMaps build(const PhotonList& photons, bool direct = true);
  std::size_t memoryBytes() const {
    return caustic.memoryBytes() + direct.memoryBytes() + global.memoryBytes();
  }
};

/// One measurement point of progressive photon mapping: a fixed surface point whose gather
/// radius shrinks from pass to pass. With M photons found within R in a pass (flux phi), and
/// alpha in (0, 1) the fraction of new photons kept:
///     N' = N + alpha M,  R' = R sqrt(N' / (N + M)),  tau' = (tau + phi) N' / (N + M),
/// and after i passes, each emitting the full source power, E = tau / (pi R^2 i).
struct ProgressivePoint {
  Vec3 x, n;
  double radius = 0;  ///< current R
  double photons = 0; ///< N (accumulated, fractional)
  double flux = 0;    ///< tau (watts, unnormalised by passes)
  int passes = 0;
  double irradiance() const { return passes > 0 ? flux / (kPi * radius * radius * passes) : 0.0; }
};

/// Adds one pass's photons (a map of them) to the point, shrinking its radius. Returns the pass's
/// own estimate phi / (pi R^2) at the radius it used: the point's irradiance() after i passes is
/// exactly the mean of these i values (the reduction scales tau and R^2 alike), so their spread
/// over the passes gives the noise of the estimate.
double progressiveUpdate(ProgressivePoint& p, const PhotonMap& pass, double alpha,
                       const DensitySettings& s);

}  // namespace grin
