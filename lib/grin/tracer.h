/// @file tracer.h
/// @brief Traces rays through a medium inside a bounding box, one polyline per seed.
///
/// The tracer speaks to the medium only through the Medium interface (medium.h). Where the
/// medium says the stretch ahead is homogeneous it takes one exact straight segment; elsewhere it
/// takes integrator steps (fixed in arc length, or error-controlled), never letting a curved step
/// jump across a boundary: a step that ends beyond the box, beyond the maximum propagation or in
/// another smooth region of the medium is shortened (Illinois iteration on dt) until its end lies
/// on the boundary to `boundaryTolerance` (docs/method.md section 4).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "grin/geometry/optics.h"
#include "grin/medium.h"

namespace grin {

/// Why a ray stopped. The numbers follow vtkStreamTracer's ReasonForTermination where the meaning
/// is the same (OUT_OF_DOMAIN 1, NOT_INITIALIZED 2, UNEXPECTED_VALUE 3, OUT_OF_LENGTH 4,
/// OUT_OF_STEPS 5, STAGNATION 6).
enum class Termination : int {
  None = 0,
  LeftBox = 1,         ///< left the scene's bounding box
  InvalidSeed = 2,     ///< the seed lies outside the box, or its direction is zero or not finite
  InvalidIndex = 3,    ///< the ray met a point with no valid index (n^2 <= 0, NaN)
  MaxPropagation = 4,  ///< reached the maximum arc length
  MaxSteps = 5,        ///< reached the maximum number of steps
  StepTooSmall = 6,    ///< the adaptive step fell below the minimum step
  HitAbsorber = 7,     ///< absorbed by an absorbing surface
  HitDiffuse = 8,      ///< met a diffuse surface (light transport scatters it; tracing stops)
  HitReceiver = 9,     ///< reached a receiver
};
const char* terminationName(Termination);
constexpr int kTerminationCount = 10;

/// What happened at a recorded point (the SurfaceEvent point array). Zero for ordinary points.
enum class SurfaceEvent : int {
  None = 0,
  Refracted = 1,
  Reflected = 2,   ///< Fresnel reflection, taken where it carries more energy than transmission
  TotalInternalReflection = 3,
  Mirror = 4,
  Absorbed = 5,
  Diffuse = 6,
  Received = 7,
};

struct TraceSettings {
  IntegratorType integrator = IntegratorType::Sharma;
  double step = 0.01;  ///< arc length of a step at the seed (dt = step / n there); adaptive: the first
  double tolerance = 1e-8;        ///< adaptive: local error allowed per unit arc length
  double minStep = 1e-12;         ///< adaptive: smallest arc-length step before giving up
  double maxStep = INFINITY;      ///< adaptive: largest arc-length step
  std::int64_t maxSteps = 1000000;
  double maxPropagation = INFINITY;  ///< arc length
  double boundaryTolerance = 1e-10;  ///< landing accuracy on boundaries, relative to box size
  /// Surfaces: a curved step is searched as a chain of chords that stay within this distance
  /// (relative to box size) of the step's path; a surface closer than it is grazed, not hit.
  double geometryTolerance = 1e-9;
  bool gating = true;                ///< ask Embree only where the mask has surfaces
  bool record = true;                ///< keep every point (false: only the end state)
  /// Hand runs of plain fixed steps (no event possible: inside the box and region, below the
  /// maximum propagation, no surface near) to the medium at once (Medium::advance). The paths
  /// are the same, bit for bit, as with every step through the tracer's general path (false).
  bool fastPath = true;
  /// Near surfaces, let runs go on inside the largest surface-free box that a distance field of
  /// the mask cells gives (built once per tracer, on first use); false: only where the 8^3 mask
  /// cells around the ray are free. The paths are the same either way.
  bool clearance = true;
  /// Near surfaces, pass over the chords of a curved step that no surface comes near
  /// (Geometry::mayTouch, halving the runs of chords that one may), so that only the chords
  /// beside a surface are queried; false: every chord is queried. The paths are the same.
  bool chordGating = true;
  /// traceAll: step several rays' runs together where a medium offers lanes for them
  /// (Medium::runLanes: the tricubic grid on a CPU with AVX-512F). The paths are the same bit
  /// for bit; false (or GRIN_LANES=off in the environment): one ray at a time.
  bool lanes = true;
};

struct Seed {
  Vec3 origin;
  Vec3 direction;
  double wavelength = 550.0;  ///< nanometres
};

/// One traced ray. Point arrays have one entry per recorded point.
struct RayPath {
  std::vector<Vec3> r, dir;
  std::vector<double> n, L, s, t;
  std::vector<int> event;           ///< SurfaceEvent of each point
  Termination reason = Termination::None;
  std::int64_t surfaceEvents = 0;
  /// Surfaces met from a side whose medium is not the ray's (a sign of a missed crossing or of
  /// objects whose media do not nest as declared).
  std::int64_t mediumMismatches = 0;
  int lastObject = -1;              ///< the last surface object met (-1: none)
  int endMedium = 0;                ///< the medium (index into World::media) the ray ended in
  std::int64_t steps = 0;           ///< accepted curved steps
  std::int64_t runSteps = 0;        ///< of which taken in runs of plain steps (the fast path)
  std::int64_t straightSegments = 0;
  std::int64_t rejected = 0;        ///< adaptive steps rejected by the error control
  std::int64_t evaluations = 0;     ///< evaluations of n and grad n
  RayState end;                     ///< the final state
  double endIndex = 1.0;            ///< n at the final point
};

struct TraceSummary {
  std::int64_t rays = 0, steps = 0, straightSegments = 0, rejected = 0, evaluations = 0,
               points = 0, surfaceEvents = 0, mediumMismatches = 0;
  std::int64_t reasons[kTerminationCount] = {};
  double seconds = 0;
  void add(const RayPath& p);
};

class Clearance;
class Geometry;
struct SceneObject;

/// Where a ray meets a surface: what a light-transport policy needs to decide what happens.
struct SurfaceInteraction {
  const SceneObject* object = nullptr;
  int objectIndex = -1;
  unsigned prim = 0;          ///< triangle index for meshes
  Vec3 point;
  Vec3 direction;             ///< unit, arriving
  /// Unit, facing the arriving ray (dot(direction, normal) < 0); at a dielectric or mirror of a
  /// smooth mesh the normal interpolated from the triangle's corners (where it keeps the ray on
  /// the right side of the triangle).
  Vec3 normal;
  bool entering = false;      ///< arriving against the object's outward normal
  int mediumFrom = 0, mediumTo = 0;  ///< the ray's medium and the one across the surface
  double n1 = 1;              ///< index on the arriving side
  double n2 = NAN;            ///< index across (dielectric surfaces only; NaN otherwise)
  FresnelResult fresnel;      ///< dielectric surfaces only
  RayState state;             ///< the ray's state at the point (s and L so far)
  double wavelength = 550;
};

enum class SurfaceAction { Stop, Reflect, Transmit };

/// What the ray does at a surface: stop (with a reason), go on in its medium along `direction`
/// (reflected or scattered back; dot(direction, normal) > 0), or cross into mediumTo along
/// `direction` (dot(direction, normal) < 0).
struct SurfaceDecision {
  SurfaceAction action = SurfaceAction::Stop;
  Vec3 direction;
  SurfaceEvent event = SurfaceEvent::None;
  Termination reason = Termination::None;  ///< when stopping
};

/// Decides each surface interaction of one ray (called on the tracing thread).
using SurfaceHandler = std::function<SurfaceDecision(const SurfaceInteraction&)>;

/// The deterministic tracing rule: surfaceBranches(hit).larger() (grin/surface.h) (absorbers, diffuse surfaces
/// and receivers stop the ray, a mirror reflects, a dielectric reflects under TIR and otherwise
/// follows the branch that carries more energy).
SurfaceDecision defaultSurfaceDecision(const SurfaceInteraction& hit);

/// What rays travel through: media (by index), the one filling space outside every object, and
/// the surfaces that bound them (may be null).
struct World {
  std::vector<MediumPtr> media;
  int ambient = 0;
  std::shared_ptr<const Geometry> geometry;
};

class Tracer {
 public:
  /// One medium filling the box, no surfaces.
  Tracer(MediumPtr medium, const Box& bounds, const TraceSettings& settings);
  Tracer(World world, const Box& bounds, const TraceSettings& settings);

  /// Traces one ray. Thread-safe: the tracer and the medium are read only. `onSurface` decides
  /// each surface interaction (empty: defaultSurfaceDecision).
  RayPath trace(const Seed& seed, const SurfaceHandler& onSurface = {}) const;

  /// Traces all seeds on up to `threads` threads (0: all cores). The result is in seed order and
  /// does not depend on the thread count. `progress(done, total)` is called now and then.
  std::vector<RayPath> traceAll(const std::vector<Seed>& seeds, int threads = 0,
                                const std::function<void(std::size_t, std::size_t)>& progress = {},
                                TraceSummary* summary = nullptr) const;

  /// Builds now what tracing builds on its first ray (the surfaces' distance field, which
  /// runs of plain steps near surfaces use), on the threads of the calling task arena. Tracing
  /// needs no call; renders make it before their photons, so that no thread waits for it.
  void prepare() const;
  /// The medium whose runs of plain steps traceAll steps several rays at a time in (the first
  /// with Medium::runLanes for this integrator), or null: one ray at a time (TraceSettings::lanes
  /// false, or GRIN_LANES=off in the environment). The paths are the same bit for bit either way.
  const Medium* laneMedium() const;

  /// The ambient medium.
  const Medium& medium() const { return *mWorld.media[mWorld.ambient]; }
  const World& world() const { return mWorld; }
  const Box& bounds() const { return mBounds; }
  const TraceSettings& settings() const { return mSettings; }
  const std::vector<double>& straightIndex() const { return mStraightIndex; }

 private:
  struct ClearanceCache;
  /// The distance field of the surfaces (built on first use), or null.
  const Clearance* clearance() const;
  World mWorld;
  Box mBounds;
  TraceSettings mSettings;
  std::shared_ptr<ClearanceCache> mClearance;
  /// Per medium of the world: its index where it is a HomogeneousMedium (whose stretches the
  /// tracer takes as straight segments without asking it), else NaN.
  std::vector<double> mStraightIndex;
};

}  // namespace grin
