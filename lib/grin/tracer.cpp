#include "grin/tracer.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <limits>
#include <mutex>
#include <optional>
#include <string>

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

namespace {
/// Rays walked in a pool as wide as `lanes`: each walk goes on alone until a run of plain steps
/// in `medium` is due, which then goes into a lane; runs step together until one ends, whose
/// walk then goes on, and a finished walk's place goes to the next seed. Each path is the one
/// Tracer::trace gives, bit for bit (a lane shares arithmetic, not state). `done()` after each
/// path is stored; `cancelled()` before each ray is started and each round of the lanes: true
/// stops the pool, which then returns true, its remaining paths not traced.
template <class Done, class Cancelled>
bool tracePooled(const Tracer& tracer, const Clearance* clear, const Medium& medium, RunLanes& lanes,
                 const std::vector<Seed>& seeds, std::size_t begin, std::size_t end, std::vector<RayPath>& paths,
                 const Done& done, const Cancelled& cancelled) {
  using Pause = RayWalk::Pause;
  const SurfaceHandler none;
  const int width = std::min(lanes.width(), RunLanes::kMaxWidth);
  if (width < 1) throw Error("internal: a medium's lanes are " + std::to_string(width) + " wide");
  std::optional<RayWalk> walk[RunLanes::kMaxWidth];
  RunTask task[RunLanes::kMaxWidth];
  std::size_t ray[RunLanes::kMaxWidth];
  std::size_t next = begin;
  bool stopped = false;
  // Walk j on from `p` until its next run in `medium` (started in lane j: true) or its end.
  auto drive = [&](int j, Pause p) {
    RayWalk& w = *walk[j];
    while (p == Pause::Run) {
      task[j] = w.runTask();
      if (w.runMedium() == &medium) {
        lanes.start(j, task[j]);
        return true;
      }
      const RunTask& k = task[j];
      w.tookRun(w.runMedium()->advance(*k.st, *k.S, *k.spec, *k.run, *k.evaluations));
      p = w.resume();
    }
    paths[ray[j]] = w.takePath();
    walk[j].reset();
    done();
    return false;
  };
  // Lane j's next ray, until one has a run due in a lane.
  auto fill = [&](int j) {
    while (next != end && !(stopped = stopped || cancelled())) {
      ray[j] = next;
      walk[j].emplace(tracer, clear, none);
      const bool going = walk[j]->begin(seeds[next++]);
      if (drive(j, going ? walk[j]->resume() : Pause::Done)) return;
    }
  };
  for (int j = 0; j < width; ++j) fill(j);
  while (!(stopped = stopped || cancelled())) {
    const unsigned ended = lanes.stepUntilEnd();
    if (!ended) break;  // no lane busy: every ray is done
    for (int j = 0; j < width; ++j)
      if (ended >> j & 1) {
        walk[j]->tookRun(task[j].steps);
        if (!drive(j, walk[j]->resume())) fill(j);
      }
  }
  return stopped;
}
}  // namespace

const Medium* Tracer::laneMedium() const {
  if (!mSettings.lanes || !mSettings.fastPath || mSettings.integrator == IntegratorType::Adaptive) return nullptr;
  if (const char* e = std::getenv("GRIN_LANES"); e && std::string(e) == "off") return nullptr;
  StepSpec spec;
  spec.type = mSettings.integrator;
  for (const MediumPtr& m : mWorld.media)
    if (m && m->runLanes(spec)) return m.get();
  return nullptr;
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
  const Medium* laned = laneMedium();
  StepSpec laneSpec;
  laneSpec.type = mSettings.integrator;
  arena.execute([&] {
    prepare();
    const Clearance* clear = mWorld.geometry ? clearance() : nullptr;
    // Pooled, a range is worth its lanes' filling and emptying only when it holds many rays,
    // but a few long rays must still spread over the threads: ranges are not split below 64
    // rays, or below what leaves eight ranges a thread.
    const std::size_t perThread = 8 * std::size_t(std::max(1, tbb::this_task_arena::max_concurrency()));
    const std::size_t grain = laned ? std::clamp<std::size_t>(seeds.size() / perThread, 1, 64) : 1;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, seeds.size(), grain),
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
                        std::size_t looked = 0;
                        auto counted = [&] {
                          if (++mine == every) {
                            count(false);
                          } else if (progress && (++looked & 7) == 0 && beatDue()) {
                            count(true);
                          }
                        };
                        // A throwing progress cancels the run, but TBB lets the other threads
                        // finish the ranges they hold: they stop at their next ray instead.
                        if (laned) {
                          const std::unique_ptr<RunLanes> lanes = laned->runLanes(laneSpec);
                          if (tracePooled(*this, clear, *laned, *lanes, seeds, range.begin(), range.end(), paths,
                                          counted, [&] { return stop.load(std::memory_order_relaxed); }))
                            return;
                        } else {
                          for (std::size_t i = range.begin(); i != range.end(); ++i) {
                            if (stop.load(std::memory_order_relaxed)) return;
                            paths[i] = trace(seeds[i]);
                            counted();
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
