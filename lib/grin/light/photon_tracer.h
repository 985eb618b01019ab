/// @file photon_tracer.h
/// @brief Forward photon tracing (docs/method.md section 5): photons leave the sources, travel curved
/// and straight through the media, branch at interfaces by Fresnel reflectance, lose power by
/// Beer-Lambert absorption, scatter off diffuse surfaces, and are recorded by receivers.
///
/// One photon is one Tracer::trace per wavelength group, with a surface handler that makes every
/// decision: a random Fresnel branch (reflect with probability R, full power: energy-exact),
/// mirror reflection, cosine-weighted diffuse scattering kept with probability `albedo`
/// (Russian roulette on the albedo: energy-exact), absorption on absorbers, deposit on
/// receivers. Media absorb continuously (power times exp(-alpha s) per stretch of arc length s),
/// and a photon whose power falls below `rouletteThreshold` of its start plays Russian roulette
/// (survives with probability p at power / p); the roulette's killed and gained power are
/// reported so that the energy budget closes to rounding.
///
/// Every random draw of photon i comes from CounterRng(seed, i) (and, for the branching of its
/// wavelength group g > 0, from a stream keyed by (seed, g)); photons are summed per fixed batch
/// of indices and batches in index order, so results are bitwise the same for any thread count.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "grin/light/photon.h"
#include "grin/process_share.h"
#include "grin/light/receiver.h"
#include "grin/scene.h"
#include "grin/tracer.h"

namespace grin {

/// A photon run split over processes (grin/process_share.h; apps/parallel.h does it with MPI).
/// The processes trace interleaved chunks of photon batches; each round, every process learns
/// of the others' faults and gets their stored photons (allgather), and rank 0 gets their batch
/// sums (gather), which it adds in batch order: images, budgets and counts on rank 0, and the
/// stored photons on every process, are bitwise those of one process, for any ranks and
/// threads. Without a gather the batch sums go to every process (allgather), and every process
/// holds the whole result. A fault on one process (an exception while tracing) travels in the
/// round's allgather, and every process then throws grin::Error with its message.
using PhotonShare = ProcessShare;

/// The most photons one run emits: 1e15, years of tracing at any speed grin reaches, and far
/// from where the photon counts (split over sources, in batches) would overflow 64 bits.
constexpr std::int64_t kMaxPhotons = 1000000000000000;

struct PhotonSettings {
  std::int64_t photons = 100000;   ///< emitted by all sources together (split by power), 1 to kMaxPhotons
  std::uint64_t seed = 0;
  int threads = 0;                 ///< 0: all cores
  int maxDiffuseBounces = 16;      ///< beyond: the photon is terminated (counted as such)
  double rouletteThreshold = 0.05; ///< play roulette below this fraction of the start power
  bool storePhotons = true;        ///< keep the photons that meet diffuse surfaces
  bool storeDirect = true;         ///< with storePhotons: also the direct ones (PhotonMaps::direct)
  /// Called now and then with (photons done, total).
  std::function<void(std::int64_t, std::int64_t)> progress;
  /// Runs split over processes (default: this one alone). With a `share.gather`, the receiver
  /// images, budgets and counts of the result are those of the whole run on rank 0 only (zero
  /// on the other processes); the stored photons are whole on every process.
  PhotonShare share;
};

/// Where each source's power went (watts). emitted = received + absorbedSurfaces +
/// absorbedMedia + escaped + terminated + rouletteKilled - rouletteGained, to rounding.
struct EnergyBudget {
  std::string source;
  std::int64_t photons = 0;
  double emitted = 0, received = 0, absorbedSurfaces = 0, absorbedMedia = 0, escaped = 0,
         terminated = 0, rouletteKilled = 0, rouletteGained = 0;
  double accounted() const {
    return received + absorbedSurfaces + absorbedMedia + escaped + terminated + rouletteKilled -
           rouletteGained;
  }
  /// (emitted - accounted) / emitted.
  double relativeImbalance() const { return emitted > 0 ? (emitted - accounted()) / emitted : 0; }
  void add(const EnergyBudget& o);
};

struct PhotonStats {
  std::int64_t photons = 0, traces = 0, steps = 0, straightSegments = 0, surfaceEvents = 0,
               evaluations = 0, storedPhotons = 0;
  /// Surfaces met from a side whose medium is not the photon's (RayPath::mediumMismatches):
  /// 0 in a scene whose objects nest as declared; otherwise a crossing was missed.
  std::int64_t mediumMismatches = 0;
  std::int64_t reasons[kTerminationCount] = {};
  double seconds = 0;
  std::size_t wavelengthGroups = 0;  ///< traces per photon, summed over sources (for the summary)
};

/// What a photon run produces: receiver images, the energy budget per source, the photons that
/// met diffuse surfaces (for the photon maps), and counts. Camera images are added beside.
struct RenderResult {
  std::vector<ReceiverImage> receivers;
  std::vector<EnergyBudget> budgets;  ///< one per source, in scene order
  PhotonList photons;                 ///< in photon-index order
  PhotonStats stats;
  EnergyBudget total() const;
};

/// Bytes of receiver images renderPhotons holds at once (for a memory check up front): the
/// running sum and the result. Batches in flight hold only the pixels their photons reached, so
/// the figure does not grow with `threads`.
double renderPhotonsImageBytes(const Scene& scene, int threads);

/// Traces `settings.photons` photons from the scene's sources. Throws grin::Error if the scene
/// has no sources.
RenderResult renderPhotons(const Scene& scene, const PhotonSettings& settings);

/// The recorded paths of `count` photons spread evenly over the index range (same handler and
/// random streams as
/// renderPhotons, first wavelength group), for pictures of what photons do.
std::vector<RayPath> tracePhotonPaths(const Scene& scene, const PhotonSettings& settings,
                                      std::int64_t count);

/// Photons emitted per source: proportional to power, at least one each.
std::vector<std::int64_t> photonsPerSource(const Scene& scene, std::int64_t total);

/// Wavelength groups of a source's spectrum over every medium of the scene: wavelengths share a
/// path only where every medium lets them (indices into the spectrum).
std::vector<std::vector<std::size_t>> sourceWavelengthGroups(const Scene& scene,
                                                             const LightSource& source);

}  // namespace grin
