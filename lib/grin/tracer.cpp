#include "grin/tracer.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <limits>
#include <mutex>

#include "grin/error.h"
#include "grin/geometry/clearance.h"
#include "grin/geometry/geometry.h"
#include "grin/geometry/optics.h"
#include "grin/media/analytic.h"
#include "grin/ray_walk.h"
#include "grin/surface.h"

namespace grin {

const char* terminationName(Termination t) {
  switch (t) {
    case Termination::None: return "none";
    case Termination::LeftBox: return "left_box";
    case Termination::InvalidSeed: return "invalid_seed";
    case Termination::InvalidIndex: return "invalid_index";
    case Termination::MaxPropagation: return "max_propagation";
    case Termination::MaxSteps: return "max_steps";
    case Termination::StepTooSmall: return "step_too_small";
    case Termination::HitAbsorber: return "absorbed";
    case Termination::HitDiffuse: return "diffuse_surface";
    case Termination::HitReceiver: return "received";
  }
  return "?";
}

void TraceSummary::add(const RayPath& p) {
  ++rays;
  steps += p.steps;
  straightSegments += p.straightSegments;
  rejected += p.rejected;
  evaluations += p.evaluations;
  surfaceEvents += p.surfaceEvents;
  mediumMismatches += p.mediumMismatches;
  points += static_cast<std::int64_t>(p.r.size());
  ++reasons[static_cast<int>(p.reason)];
}

Tracer::Tracer(MediumPtr medium, const Box& bounds, const TraceSettings& settings)
    : Tracer(World{{std::move(medium)}, 0, nullptr}, bounds, settings) {}

Tracer::Tracer(World world, const Box& bounds, const TraceSettings& settings)
    : mWorld(std::move(world)), mBounds(bounds), mSettings(settings) {
  if (mWorld.media.empty() || mWorld.ambient < 0 ||
      mWorld.ambient >= static_cast<int>(mWorld.media.size()))
    throw Error("tracer: the world needs an ambient medium");
  // The distance field serves runs of plain steps, which only media of varying index take.
  bool varying = false;
  for (const MediumPtr& m : mWorld.media) {
    const auto* h = dynamic_cast<const HomogeneousMedium*>(m.get());
    mStraightIndex.push_back(h ? h->n() : NAN);
    varying = varying || !h;
  }
  if (mWorld.geometry && mSettings.gating && mSettings.fastPath && mSettings.clearance && varying)
    mClearance = std::make_shared<ClearanceCache>();
}

void Tracer::prepare() const {
  if (mWorld.geometry) clearance();
}

/// Built on first use (by whichever thread gets there first), shared by copies of the tracer.
struct Tracer::ClearanceCache {
  std::once_flag once;
  std::unique_ptr<Clearance> field;
};

const Clearance* Tracer::clearance() const {
  if (!mClearance) return nullptr;
  std::call_once(mClearance->once, [this] {
    mClearance->field = std::make_unique<Clearance>(*mWorld.geometry, mBounds, std::size_t(1) << 21);
  });
  return mClearance->field.get();
}

SurfaceDecision defaultSurfaceDecision(const SurfaceInteraction& hit) { return surfaceBranches(hit).larger(); }

RayPath Tracer::trace(const Seed& seed, const SurfaceHandler& onSurface) const {
  return RayWalk(*this, mWorld.geometry ? clearance() : nullptr, onSurface).trace(seed);
}

std::vector<RayPath> Tracer::traceAll(const std::vector<Seed>& seeds, int threads,
                                      const std::function<void(std::size_t, std::size_t)>& progress,
                                      TraceSummary* summary) const {
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<RayPath> paths(seeds.size());
  std::atomic<std::size_t> done{0};
  std::mutex progressMutex;
  std::size_t reported = 0;  // under progressMutex: counts go out rising, whichever thread locks first
  std::atomic<bool> stop{false};  // progress threw: the run is being abandoned
  const std::size_t total = seeds.size();
  const std::size_t every = std::max<std::size_t>(1, total / 100);
  // Besides each 1% of the rays, every thread reports at least every 0.1 s (its clock read
  // every 8 rays): the caller's progress is then also a heartbeat, through which an
  // interactive caller (the Python module) sees Ctrl-C while 1% of a long run takes seconds.
  auto beatDue = [] {
    thread_local std::chrono::steady_clock::time_point last{};
    const auto now = std::chrono::steady_clock::now();
    if (now - last < std::chrono::milliseconds(100)) return false;
    last = now;
    return true;
  };
  tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
  arena.execute([&] {
    prepare();
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, seeds.size()),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                        // The shared count is added to once per `every` rays (and at the range's
                        // end), not once a ray: the threads do not trade its cache line a ray.
                        std::size_t mine = 0;
                        auto count = [&](bool beat) {
                          const std::size_t d = done += mine, before = d - mine;
                          mine = 0;
                          if (progress && (beat || d / every != before / every || d == total)) {
                            std::lock_guard<std::mutex> lock(progressMutex);
                            if (d > reported) {
                              reported = d;
                              try {
                                progress(d, total);
                              } catch (...) {
                                stop.store(true, std::memory_order_relaxed);
                                throw;
                              }
                            }
                          }
                        };
                        for (std::size_t i = range.begin(); i != range.end(); ++i) {
                          // A throwing progress cancels the run, but TBB lets the other threads
                          // finish the ranges they hold: they stop at their next ray instead.
                          if (stop.load(std::memory_order_relaxed)) return;
                          paths[i] = trace(seeds[i]);
                          if (++mine == every) {
                            count(false);
                          } else if (progress && (i & 7) == 7 && beatDue()) {
                            count(true);
                          }
                        }
                        if (mine) count(false);
                      });
  });
  if (summary) {
    for (const RayPath& p : paths) summary->add(p);
    summary->seconds +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  return paths;
}

}  // namespace grin
