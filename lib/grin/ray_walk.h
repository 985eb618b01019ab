// One ray's walk through the world, as its phases: the tracer's transport loop (Tracer::trace
// runs RayWalk::trace). Internal to the library: included by tracer.cpp and by the tests of each
// phase (tests/test_ray_walk.cpp) only. It is in an unnamed namespace so that each includer has
// its own copy with internal linkage: tracer.cpp is compiled as when this was part of it (the
// compiler may inline its helpers as functions used once), and a test reaches the phases through
// RayWalkProbe, which it defines.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <new>
#include <vector>

#include "grin/error.h"
#include "grin/geometry/clearance.h"
#include "grin/geometry/geometry.h"
#include "grin/geometry/optics.h"
#include "grin/medium.h"
#include "grin/tracer.h"

namespace grin {
namespace {  // NOLINT(build/namespaces): one copy per includer, see above

void record(RayPath& p, const RayState& s, const IndexSample& S, SurfaceEvent ev = SurfaceEvent::None) {
  p.r.push_back(s.r);
  const double t = norm(s.T);
  p.dir.push_back(t > 0 ? s.T / t : Vec3());
  p.n.push_back(S.n);
  p.L.push_back(s.L);
  p.s.push_back(s.s);
  p.t.push_back(s.t);
  p.event.push_back(static_cast<int>(ev));
}

/// The events that end or shorten a step: each has a level that is negative before it.
enum class Event { None, Box, Region, Propagation, Surface };

struct Landing {
  StepResult result;
  double dt = 0;
};

/// Finds dt in (0, dtHi] where g(step(dt)) crosses zero, g(start) = g0 < 0 <= gHi = g(hi):
/// Illinois (modified regula falsi). Returns the state at or just beyond the crossing.
template <class Step, class G>
Landing landOnBoundary(const Step& step, const G& g, double g0, double dtHi, const StepResult& hi,
                       double gHi, double eps, std::int64_t& evaluations) {
  double a = 0, ga = g0, b = dtHi, gb = gHi, gbTrue = gHi;
  Landing best{hi, dtHi};
  int side = 0;
  for (int it = 0; it < 100 && gbTrue > eps; ++it) {
    double m = b - gb * (b - a) / (gb - ga);
    if (!(m > a && m < b)) m = 0.5 * (a + b);
    StepResult res = step(m);
    evaluations += res.evaluations;
    const double gm = res.valid ? g(res) : INFINITY;
    if (!std::isfinite(gm)) {  // no valid index there: bisect from the left
      b = m; gb = gbTrue = 1.0; side = 0;
      continue;
    }
    if (gm >= 0) {
      b = m; gb = gbTrue = gm; best = {res, m};
      if (side == 1) ga *= 0.5;
      side = 1;
    } else {
      a = m; ga = gm;
      if (side == -1) gb *= 0.5;
      side = -1;
    }
    if (b - a <= 1e-15 * b) break;
  }
  return best;
}

/// Cubic Hermite interpolant of a step from (r0, T0) to (r1, T1) over dt, at fraction u.
Vec3 hermite(const Vec3& r0, const Vec3& T0, const Vec3& r1, const Vec3& T1, double dt, double u) {
  const double u2 = u * u, u3 = u2 * u;
  return r0 * (2 * u3 - 3 * u2 + 1) + T0 * (dt * (u3 - 2 * u2 + u)) + r1 * (-2 * u3 + 3 * u2) +
         T1 * (dt * (u3 - u2));
}



/// One step as it is being taken: the limit it started under, the integrated result (shortened
/// to an event where one lies on it), its dt, the event and, for surfaces, the hit.
struct StepTaken {
  TransferLimit lim;
  StepResult res;
  double dt = 0;
  Event ev = Event::None;
  SurfaceHit hit;
};

/// What a phase tells the loop: go on with the next step, or the ray has ended.
enum class Next { Continue, Stop };

/// One ray through the world, as its phases (Tracer::trace runs them in this order):
///   start        seeding: the medium the seed heads into, its first sample, its first point;
///   run          a run of plain fixed steps handed to the medium while no event can happen;
///   straight     one exact straight segment with every event along it;
///   integrate    one curved step (error control, invalid-index retreat);
///   landBounds   the step shortened onto the box, the maximum propagation or a region boundary;
///   searchSurfaces  the step's chords searched for surfaces, the path landed on the first;
///   advance      the state moved to the step's end, the point recorded, the next piece entered;
///   interact     at a surface: the handler's decision, reflection or crossing;
///   finish       the end state.
/// The per-ray state is in the members; the phases are small enough to read at once.
class RayWalk {
  friend struct RayWalkProbe;  ///< defined by the tests of the phases

 public:
  RayWalk(const Tracer& tracer, const Clearance* clearance, const SurfaceHandler& onSurface)
      : clear(clearance), cfg(tracer.settings()), world(tracer.world()), bounds(tracer.bounds()),
        geometry(world.geometry.get()), handler(onSurface), straightIndex(tracer.straightIndex()),
        scale(std::max(bounds.diagonal(), 1e-300)), eps(cfg.boundaryTolerance * scale),
        geomEps(cfg.geometryTolerance * scale), ignoreDistance(1e-7 * scale),
        offSurface(std::max(0.04 * eps, 1e-11 * scale)),
        adaptive(cfg.integrator == IntegratorType::Adaptive) {
    spec.type = cfg.integrator;
    spec.tolerance = cfg.tolerance;
  }

  RayPath trace(const Seed& seed) {
    if (!start(seed)) return std::move(path);
    // One step record for the whole walk, reset where each pass reads it before writing (a new
    // one a pass cost a 208-byte zeroing a segment: 2-3% of a homogeneous scene's time).
    StepTaken step;
    walk<false>(step);
    return std::move(path);
  }

  /// The walk in pieces, for a tracer that holds several rays and hands their runs of plain
  /// steps to the medium's lanes together (RunLanes): begin(), then resume() until it gives Done.
  /// Each Run means a run is due: the caller takes runTask() (advance() or a lane, as
  /// the walk would itself), then tookRun() with its steps, then resume() again. The path is the
  /// one trace() gives, bit for bit. False from begin: the ray ended at its seed.
  enum class Pause { Run, Done };
  bool begin(const Seed& seed) { return start(seed); }
  Pause resume() { return walk<true>(paused); }
  const Medium* runMedium() const { return medium; }
  RunTask runTask() {
    RunTask t;
    t.st = &st;
    t.S = &S;
    t.spec = &spec;
    t.run = &pendingRun;
    t.evaluations = &path.evaluations;
    return t;
  }
  void tookRun(std::int64_t k) { ranSteps = k; }
  RayPath takePath() { return std::move(path); }

 private:
  /// The loop of the walk's passes. Pausable: where a run is due it returns Run instead of
  /// taking it, and the next call picks up there with the steps the caller took (ranSteps).
  template <bool Pausable>
  Pause walk(StepTaken& step) {
    while (true) {
      if (Pausable && runDue) {
        runDue = false;
        if (ranRun(pendingRun, ranSteps)) continue;
      } else {
        if (path.steps + path.straightSegments >= cfg.maxSteps ||
            ++iterations > 4 * cfg.maxSteps + 1000) {
          finish(Termination::MaxSteps);
          break;
        }
        step.dt = 0;
        step.ev = Event::None;
        nextLimit(step.lim);
        if constexpr (Pausable) {
          if (prepareRun(step.lim, pendingRun)) {
            runDue = true;
            return Pause::Run;
          }
        } else {
          if (run(step.lim)) continue;
        }
      }
      handoff.stoppedOnEvent = false;
      const bool usePending = handoff.hasNext;  // valid for this pass only
      handoff.hasNext = false;
      if (step.lim.straight) {
        if (straight(step) == Next::Stop) break;
      } else {
        if (integrate(step, usePending) == Next::Stop) break;
        landBounds(step);
        searchSurfaces(step);
        if (step.dt > 0) ++path.steps;
      }
      if (advance(step) == Next::Stop) break;
      if (step.ev != Event::Surface) continue;
      if (interact(step) == Next::Stop) break;
    }
    if (cfg.record) fitRecorded();
    return Pause::Done;
  }

  // The pausable walk's state between calls.
  StepTaken paused;
  StepRun pendingRun;
  bool runDue = false;
  std::int64_t ranSteps = 0;

 private:
  /// The limit the next step starts under, with the step's region set to the ray's: what every
  /// pass of the loop begins with (and what the tests of the phases start a step from).
  /// Written in place (not returned) so that the inlined loop keeps its instructions.
  void nextLimit(TransferLimit& lim) {
    // (A homogeneous medium's limit, without asking it: one straight segment, unbounded.)
    lim = !std::isnan(straightN) ? TransferLimit{INFINITY, true} : medium->transferLimit(st, S, spec.wavelength);
    spec.region = region;
  }

  // What the walk reads (the tracer is read only).
  const Clearance* clear;  ///< the surfaces' distance field, or null
  const TraceSettings& cfg;
  const World& world;
  const Box& bounds;
  const Geometry* geometry;
  const SurfaceHandler& handler;
  const std::vector<double>& straightIndex;  ///< Tracer::straightIndex
  const double scale, eps, geomEps;
  /// The surface just left: not hit again within this distance of where the ray left it.
  const double ignoreDistance;
  /// How far off a surface a landed point may lie (the landing tolerance, with room): a re-hit
  /// of the surface left is a hit on a face that passes through the ray's start within this.
  const double offSurface;
  const bool adaptive;
  StepSpec spec;

  // The per-ray state.
  RayPath path;
  RayState st;
  IndexSample S;
  const Medium* medium = nullptr;
  /// The medium's index where it is homogeneous (its stretches straight, its region 0), else NaN.
  double straightN = NAN;
  int current = 0, region = 0;
  double h = 0;                 ///< the step (adaptive: the controller's proposal), in t
  int ignoreObject = -1;
  /// The other objects of the shared crossing just made (their faces through the ray's point are
  /// re-hits too), and the crossing's record (kept: its vector is reused).
  std::vector<int> alsoIgnore;
  SharedCrossing shared;
  /// The surface the ray's next segment starts on, as Geometry::intersect takes it.
  StartSurface leftSurface() const {
    return {ignoreObject, ignoreDistance, offSurface, alsoIgnore.data(), static_cast<int>(alsoIgnore.size())};
  }
  /// Clears the surfaces left (the ray has moved on).
  void forgetLeft() {
    ignoreObject = -1;
    alsoIgnore.clear();
  }
  Vec3 lastEventPoint;          ///< where the last surface event was
  std::int64_t iterations = 0;  ///< a guard: every pass must make progress or stop
  /// What a run of plain steps hands the passes after it (the one state that crosses passes):
  /// set by `run`, read and cleared by the loop before the next pass's phases.
  struct RunHandoff {
    bool stoppedOnEvent = false;  ///< the last pass was a run that stopped on an event (not its step limit)
    StepResult next;              ///< the step that ended that run, already computed and counted
    bool hasNext = false;         ///< `next` holds it (valid for the pass after the run only)
  } handoff;
  /// The unit direction of the last surface decision, and the T made from it (NaN: none yet).
  Vec3 unitDir, unitT{NAN, NAN, NAN};

  /// Medium `m`'s sample at the ray's point: a homogeneous one's without asking it.
  bool sampleMedium(int m, IndexSample& out) const {
    if (!std::isnan(straightIndex[m])) {
      out.n = straightIndex[m];
      out.D = Vec3();
      return true;
    }
    return world.media[m]->sample(st.r, spec.wavelength, out);
  }

  /// A step whose state is not finite (overflow at extreme scales) counts as meeting no index.
  StepResult step(double d) const {
    StepResult r = medium->transfer(st, S, d, spec);
    if (r.valid && !finiteStep(r)) r.valid = false;
    return r;
  }

  /// The controller's proposal, in t. An adaptive step is never longer than the box's diagonal
  /// (nor infinite where n is tiny), so that rejections always shrink it to something finite.
  double capStep(double d) const {
    const double cap = scale / S.n;
    return std::min(d, std::isfinite(cap) ? cap : std::numeric_limits<double>::max());
  }

  void finish(Termination why) {
    path.reason = why;
    path.endMedium = current;
    path.end = st;
    path.endIndex = S.n;
  }

  /// The recorded arrays cut to their points where the room reserved at the start (for a ray
  /// across the box twice) is mostly unused: kept paths then hold no untouched reserve, and the
  /// reserve, freed, is the next ray's (traceAll keeps every path; the pages its points need
  /// are faulted in once, not twice: that was half of its time, in the kernel, on 2 threads).
  void fitRecorded() {
    auto fit = [](auto& v) {
      if (v.capacity() > v.size() + v.size() / 4 + 16) v.shrink_to_fit();
    };
    fit(path.r);
    fit(path.dir);
    fit(path.n);
    fit(path.L);
    fit(path.s);
    fit(path.t);
    fit(path.event);
  }

  /// A seed that cannot start still gets its one point (finite values only), so that outputs
  /// keep one polyline per seed.
  void stillborn(const Seed& seed, double dlen, Termination why, double n) {
    path.reason = why;
    if (!isFinite(st.r)) st.r = Vec3();
    path.end = st;
    path.endIndex = n;
    if (cfg.record) {
      S.n = n;
      record(path, st, S);
      path.dir.back() = (dlen > 0 && std::isfinite(dlen)) ? seed.direction / dlen : Vec3();
    }
  }

  /// Seeding. False: the ray ends at its seed (path set).
  bool start(const Seed& seed) {
    spec.wavelength = seed.wavelength;
    path.endMedium = world.ambient;
    st.r = seed.origin;
    const double dlen = norm(seed.direction);
    if (!isFinite(seed.origin) || !bounds.contains(seed.origin) || !(dlen > 0) ||
        !std::isfinite(dlen)) {
      stillborn(seed, dlen, Termination::InvalidSeed, 0.0);
      return false;
    }
    current = geometry ? geometry->mediumAt(st.r, world.ambient) : world.ambient;
    if (geometry) {
      // A seed on a surface (within ignoreDistance) starts in the medium its direction heads
      // into, and that surface is no event at the start (a source on a face emits through it).
      const Vec3 u = seed.direction / dlen;
      SurfaceHit hit;
      const Vec3 e(ignoreDistance, ignoreDistance, ignoreDistance);
      if ((!cfg.gating || geometry->mayHit(Box{st.r - e, st.r + e})) &&
          geometry->intersect(st.r - u * ignoreDistance, st.r + u * ignoreDistance, hit)) {
        const SceneObject& ob = geometry->objects()[hit.object];
        current = dot(u, hit.normal) < 0 ? ob.insideMedium : ob.outsideMedium;
        ignoreObject = hit.object;
        if (hit.shared && geometry->sharedCrossing(hit, st.r, u, shared)) {
          // On coincident faces: the medium beyond all of them.
          current = shared.mediumAfter;
          ignoreObject = shared.object;
          alsoIgnore = shared.objects;
        }
      }
    }
    medium = world.media[current].get();
    straightN = straightIndex[current];
    path.endMedium = current;
    path.evaluations = 1;
    if (!medium->sample(st.r, spec.wavelength, S)) {
      stillborn(seed, dlen, Termination::InvalidIndex, 0.0);
      return false;
    }
    st.T = seed.direction * (S.n / dlen);
    if (cfg.record) {
      // Room for the points a ray of this step may need (grown as needed beyond).
      double guess = 2.0 * scale / cfg.step + 16;
      if (std::isfinite(cfg.maxPropagation)) guess = cfg.maxPropagation / cfg.step + 16;
      const auto n = static_cast<std::size_t>(
          std::min({guess, static_cast<double>(cfg.maxSteps) + 2, double(1 << 20)}));
      for (auto* v : {&path.r, &path.dir}) v->reserve(n);
      for (auto* v : {&path.n, &path.L, &path.s, &path.t}) v->reserve(n);
      path.event.reserve(n);
      record(path, st, S);
    }
    region = medium->region(st.r);
    h = adaptive ? capStep(cfg.step / S.n) : cfg.step / S.n;
    return true;
  }

  /// Runs of plain fixed steps, handed to the medium at once: where the next steps can meet no
  /// event (box, region, maximum propagation, a surface), the tracer's bookkeeping is only "take
  /// the step, record it". The run stops before the first step that needs more; that step is
  /// then taken by the general phases, as if there had been no run. True: steps were taken.
  bool run(const TransferLimit& lim) {
    if (!runAllowed(lim)) return false;
    StepRun r;
    if (!fillRun(r)) return false;
    return ranRun(r, medium->advance(st, S, spec, r, path.evaluations));
  }

  /// The run of plain steps `run` would hand to the medium now, in r; false: none here.
  bool prepareRun(const TransferLimit& lim, StepRun& r) { return runAllowed(lim) && fillRun(r); }

  bool runAllowed(const TransferLimit& lim) const {
    return !(lim.straight || !cfg.fastPath || adaptive || handoff.stoppedOnEvent || !(lim.dtMax >= h));
  }

  /// Every field of the run from here (r may hold an earlier one's); false: no run here.
  bool fillRun(StepRun& r) {
    r.dt = h;
    r.maxSteps = cfg.maxSteps - (path.steps + path.straightSegments);
    r.box = bounds;
    r.sMax = cfg.maxPropagation;
    r.maxD2 = INFINITY;
    r.record = nullptr;
    r.context = nullptr;
    if (geometry && !surfaceFreeBox(r)) return false;
    if (cfg.record) {
      r.record = [](void* ctx, const RayState& a, const IndexSample& b) {
        record(*static_cast<RayPath*>(ctx), a, b);
      };
      r.context = &path;
    }
    r.next = &handoff.next;
    r.hasNext = &handoff.hasNext;
    handoff.hasNext = false;
    return true;
  }

  /// The bookkeeping after a run of k steps (r as prepareRun made it); false: it took none.
  bool ranRun(const StepRun& r, std::int64_t k) {
    if (k <= 0) return false;
    path.steps += k;
    path.runSteps += k;
    forgetLeft();
    handoff.stoppedOnEvent = k < r.maxSteps;
    return true;
  }

  /// Narrows the run's box to one that holds no surface (the clearance field's, else at most 8^3
  /// mask cells around the ray), `margin` inside it, and bounds |D| so that each step's reach
  /// (chord box + 1.5 sagitta + geomEps, as searchSurfaces computes it) stays inside: the
  /// general path would not have searched those steps either. False: no run here.
  bool surfaceFreeBox(StepRun& r) const {
    const double c = geometry->cellSize(), margin = 0.5 * c;
    if (!cfg.gating || !(margin > 2 * geomEps)) return false;
    Box free;
    if (const Clearance* cl = clear; cl && !cl->empty()) {
      if (!cl->freeBox(st.r, free)) return false;
    } else {
      // Worth it only when that box holds several steps (else every run is a step or two and
      // the mask lookups cost more than they save).
      const double half = 3.5 * c;
      free = Box{st.r - Vec3(half, half, half), st.r + Vec3(half, half, half)};
      if (!(half - margin >= 4 * h * S.n) || geometry->mayHit(free)) return false;
    }
    for (int i = 0; i < 3; ++i) {
      r.box.lo[i] = std::max(r.box.lo[i], free.lo[i] + margin);
      r.box.hi[i] = std::min(r.box.hi[i], free.hi[i] - margin);
    }
    // The first step starts at the ray: it must lie inside too.
    if (!(st.r.x >= r.box.lo.x && st.r.x <= r.box.hi.x && st.r.y >= r.box.lo.y &&
          st.r.y <= r.box.hi.y && st.r.z >= r.box.lo.z && st.r.z <= r.box.hi.z))
      return false;
    const double dMax = (margin - geomEps) * 8.0 / (1.5 * h * h);
    r.maxD2 = dMax * dMax;
    return norm2(S.D) <= r.maxD2;
  }

  /// Straight segment: every event along it is found exactly.
  Next straight(StepTaken& s) {
    s.dt = s.lim.dtMax;
    // The line is r + T t: its exit from the box, in t (dr/dt = T), straight from T.
    const double dtBox = bounds.exitDistance(st.r, st.T);
    if (dtBox <= s.dt) { s.dt = dtBox; s.ev = Event::Box; }
    const double dtProp = (cfg.maxPropagation - st.s) / S.n;
    if (dtProp <= s.dt) { s.dt = dtProp; s.ev = Event::Propagation; }
    // One query for the whole segment.
    if (geometry && geometry->intersect(st.r, st.r + st.T * s.dt, s.hit, leftSurface())) {
      s.dt *= s.hit.u;
      s.ev = Event::Surface;
    }
    if (!std::isnan(straightN)) {
      // Homogeneous: the straight step written in place (no evaluation of n).
      straightStepInto(st, S, s.dt, s.res);
      if (s.ev == Event::Surface) s.res.end.r = s.hit.point;
      if (!finiteStep(s.res)) { finish(Termination::InvalidIndex); return Next::Stop; }
    } else {
      s.res = step(s.dt);
      path.evaluations += s.res.evaluations;
      if (!s.res.valid) { finish(Termination::InvalidIndex); return Next::Stop; }
      if (s.ev == Event::Surface) s.res.end.r = s.hit.point;
    }
    ++path.straightSegments;
    return Next::Continue;
  }

  /// Curved step, with error control if adaptive. A fixed step is constant in t
  /// (dt = step / n at the seed), which keeps the symplectic scheme symplectic.
  Next integrate(StepTaken& s, bool usePending) {
    s.dt = std::min(h, s.lim.dtMax);
    if (usePending && s.dt == h) {
      s.res = handoff.next;  // computed (and counted) by the run that just ended
    } else {
      s.res = step(s.dt);
      path.evaluations += s.res.evaluations;
    }
    if (adaptive) {
      // Reject and shrink until the error estimate accepts the step. A step that meets no valid
      // index is rejected too (halved), so the accepted step is always error-checked.
      while (!s.res.valid || !(s.res.errorRatio <= 1.0)) {
        ++path.rejected;
        const double f = !s.res.valid ? 0.5
                         : std::isfinite(s.res.errorRatio)
                             ? std::clamp(0.9 * std::pow(s.res.errorRatio, -0.25), 0.1, 0.9)
                             : 0.1;
        h = capStep(s.dt * f);
        s.dt = std::min(h, s.lim.dtMax);
        if (!(s.dt * S.n >= std::max(cfg.minStep, s.res.valid ? 0.0 : eps))) {
          finish(s.res.valid ? Termination::StepTooSmall : Termination::InvalidIndex);
          return Next::Stop;
        }
        s.res = step(s.dt);
        path.evaluations += s.res.evaluations;
      }
    } else if (!s.res.valid) {
      // Approach the invalid region by halving; stop where no valid step remains.
      int tries = 0;
      while (!s.res.valid && tries++ < 30) {
        s.dt *= 0.5;
        s.res = step(s.dt);
        path.evaluations += s.res.evaluations;
      }
      if (!s.res.valid || s.dt * S.n < eps) { finish(Termination::InvalidIndex); return Next::Stop; }
    }
    if (adaptive && s.res.errorRatio <= 1.0 && s.dt == h) {
      const double f = s.res.errorRatio > 0 ? 0.9 * std::pow(s.res.errorRatio, -0.25) : 5.0;
      h = s.dt * std::clamp(f, 0.2, 5.0);
      h = capStep(std::min(h, cfg.maxStep / S.n));
    }
    return Next::Continue;
  }

  /// Events at the end of the step: the box, the maximum propagation, a region boundary. The
  /// step is shortened onto the first one it crosses.
  void landBounds(StepTaken& s) {
    if (!(bounds.level(s.res.end.r) > 0 || s.res.end.s > cfg.maxPropagation ||
          medium->regionLevel(region, s.res.end.r) > 0))
      return;
    const StepResult whole = s.res;
    const double dtWhole = s.dt;
    Landing land{whole, dtWhole};
    auto stepFn = [this](double d) { return step(d); };
    auto consider = [&](Event which, auto g, double g0) {
      const double gEnd = g(whole);
      if (!(gEnd > 0)) return;
      Landing l;
      if (g0 >= 0) {  // already on the boundary, heading out: a zero-length step
        l.result = StepResult{};
        l.result.end = st;
        l.result.endSample = S;
        l.dt = 0;
      } else {
        l = landOnBoundary(stepFn, g, g0, dtWhole, whole, gEnd, eps, path.evaluations);
      }
      if (s.ev == Event::None || l.dt < land.dt) { land = l; s.ev = which; }
    };
    const Box& box = bounds;
    consider(Event::Box, [&box](const StepResult& r) { return box.level(r.end.r); }, box.level(st.r));
    const double smax = cfg.maxPropagation;
    if (std::isfinite(smax))
      consider(Event::Propagation, [smax](const StepResult& r) { return r.end.s - smax; }, st.s - smax);
    const Medium* m = medium;
    const int reg = region;
    consider(Event::Region, [m, reg](const StepResult& r) { return m->regionLevel(reg, r.end.r); },
             m->regionLevel(reg, st.r));
    if (s.ev == Event::Region && land.dt == 0 && medium->region(st.r) == region) {
      // On the boundary by the level, inside by region(): no landing makes progress, so the
      // step is taken whole (and the region read again at its end).
    } else {
      s.res = land.result;
      s.dt = land.dt;
    }
  }

  /// Surfaces along the step's path: chords that stay within geomEps of it, searched only where
  /// the mask holds surfaces (docs/method.md section 4, the paper's Fig. 3 case).
  void searchSurfaces(StepTaken& s) {
    if (!geometry || !(s.dt > 0)) return;
    // How far the path strays from its chord, and the box its chords may reach.
    auto sagitta = [&] { return s.dt * s.dt * maxOf(norm(S.D), norm(s.res.endSample.D)) / 8.0; };
    auto reachOf = [&](double sg) {
      Box b{s.res.end.r, s.res.end.r};
      for (int i = 0; i < 3; ++i) {
        b.lo[i] = minOf(st.r[i], s.res.end.r[i]) - 1.5 * sg - geomEps;
        b.hi[i] = maxOf(st.r[i], s.res.end.r[i]) + 1.5 * sg + geomEps;
      }
      return b;
    };
    // Near: the mask has surface cells in the reach, and a surface itself comes near it
    // (Geometry::mayTouch: the mask's cells are coarse, and a step beside a receiver plane
    // that its cells touch would otherwise be cut and searched chord by chord for nothing).
    // What a query of the chord a -> b reaches past its ends (1e-6 of it at the far end, the
    // landing tolerance behind the start), with room: the margin of every mayTouch here.
    auto reachPast = [this](double chordLength) { return 2 * offSurface + 1e-5 * chordLength; };
    auto pastEnds = [&](const Vec3& a, const Vec3& b) { return reachPast(norm(b - a)); };
    // For a run of chords the length is bounded above by its L1 norm, without a square root: a
    // margin a little wider there only lets through a query that finds nothing, so the hits stay
    // the same. (Not for the whole step above: which steps are near decides which are cut, and
    // so the path.)
    auto pastEndsBound = [&](const Vec3& a, const Vec3& b) {
      return reachPast(std::fabs(b.x - a.x) + std::fabs(b.y - a.y) + std::fabs(b.z - a.z));
    };
    auto mayReach = [&](const Box& b) {
      return !cfg.gating || (geometry->mayTouch(b, pastEnds(st.r, s.res.end.r)) && geometry->mayHit(b));
    };
    double sag = sagitta();
    bool near = mayReach(reachOf(sag));
    constexpr int kMaxChords = 64;
    if (near && sag > kMaxChords * kMaxChords * geomEps) {
      // Near surfaces a step so curved that 64 chords stray more than geomEps from it is cut
      // (the sagitta goes as dt^2, the chords needed as dt), so no graze is missed.
      const double dtCut = s.dt * kMaxChords * std::sqrt(geomEps / sag) * 0.99;
      StepResult cut = step(dtCut);
      path.evaluations += cut.evaluations;
      if (cut.valid) {
        s.res = cut;
        s.dt = dtCut;
        s.ev = Event::None;
        sag = sagitta();
        near = mayReach(reachOf(sag));
      }
    }
    if (!near) return;
    auto stepFn = [this](double d) { return step(d); };
    const int chords = std::clamp(static_cast<int>(std::ceil(std::sqrt(sag / geomEps))), 1, kMaxChords);
    // The chords in order. With chord gating, a run of chords that no surface comes near
    // (Geometry::mayTouch, from the shapes themselves) is passed over whole, and a run that one
    // may come near is halved: a step beside a surface queries the chord or two there, not all
    // 64, and computes the ends of those only. A run's chords stay within its ends' box widened
    // by its share of the sagitta (which goes as the square of its length), as the mask's
    // reach above assumes for the whole step. Every chord that may meet a surface is queried
    // in the same order, so the result is the plain loop's bit for bit.
    // (The points are made only when asked for, `have` saying which: left unset, not zeroed.)
    union PointSlot {
      Vec3 v;
      PointSlot() {}
    } pts[kMaxChords + 1];
    bool have[kMaxChords + 1] = {};
    auto point = [&](int k) -> const Vec3& {
      if (!have[k]) {
        new (&pts[k].v) Vec3(k == 0 ? st.r : k == chords ? s.res.end.r : hermite(st.r, st.T, s.res.end.r, s.res.end.T, s.dt, double(k) / chords));
        have[k] = true;
      }
      return pts[k].v;
    };
    struct Run {
      int lo, hi;  // chords lo + 1 .. hi, from point(lo) to point(hi)
    };
    // The stack of runs to search as two arrays: a Run pushed as two 4-byte stores and popped as
    // one 8-byte load waited for the stores to reach the cache at every run.
    int todoLo[kMaxChords + 2], todoHi[kMaxChords + 2];  // (halving keeps at most two a level; ungated: every chord)
    int top = 0;
    auto push = [&](int lo, int hi) {
      todoLo[top] = lo;
      todoHi[top] = hi;
      ++top;
    };
    push(0, chords);
    while (top > 0) {
      --top;
      const Run r{todoLo[top], todoHi[top]};
      if (cfg.chordGating) {
        const Vec3 &pa = point(r.lo), &pb = point(r.hi);
        const double du = double(r.hi - r.lo) / chords;
        // The run's share of the sagitta, and what a query reaches past its chord.
        const double margin = 1.5 * sag * du * du + geomEps + pastEndsBound(pa, pb);
        const Box b{{minOf(pa.x, pb.x), minOf(pa.y, pb.y), minOf(pa.z, pb.z)},
                    {maxOf(pa.x, pb.x), maxOf(pa.y, pb.y), maxOf(pa.z, pb.z)}};
        if (!geometry->mayTouch(b, margin)) continue;
        if (r.hi - r.lo > 1) {
          const int mid = (r.lo + r.hi) / 2;
          push(mid, r.hi);  // the later half waits below the earlier
          push(r.lo, mid);
          continue;
        }
      } else if (r.hi - r.lo > 1) {
        for (int k = r.hi; k > r.lo; --k) push(k - 1, k);
        continue;
      }
      const int k = r.hi;
      const double u1 = double(k) / chords;
      const Vec3& a = point(k - 1);
      const Vec3& b = point(k);
      SurfaceHit hk;
      if (geometry->intersect(a, b, hk, leftSurface())) {
        // Land the integrated path itself on the surface; a chord that crosses where the path
        // does not (a graze within geomEps) is no hit.
        const double side = dot(b - a, hk.normal) > 0 ? 1.0 : -1.0;
        const Geometry* geo = geometry;
        auto g = [geo, side, hk](const StepResult& r) { return side * geo->surfaceLevel(hk, r.end.r); };
        const double g0 = side * geometry->surfaceLevel(hk, st.r);
        double dtHi = std::min(s.dt, s.dt * (u1 + 1e-3));
        StepResult hi = dtHi < s.dt ? step(dtHi) : s.res;
        if (dtHi < s.dt) path.evaluations += hi.evaluations;
        if (!(hi.valid && g(hi) > 0)) { dtHi = s.dt; hi = s.res; }
        const double gHi = g(hi);
        // gHi may be exactly 0: a step landed on a region boundary that is this surface too (a
        // Luneburg lens's medium ends where its sphere does); the path reaches it, so it is a hit.
        if (gHi >= 0 && g0 < 0) {
          const Landing l = firstCrossing(
              landOnBoundary(stepFn, g, g0, dtHi, hi, gHi, eps * 0.01, path.evaluations), hk);
          s.res = l.result;
          s.dt = l.dt;
          s.hit = hk;
          s.hit.point = s.res.end.r;
          s.ev = Event::Surface;
          return;
        }
      }
    }
  }

  /// A landing on surface hk, checked: chords stray inside the path by up to geomEps, so they
  /// may meet two faces closer than that in the wrong order (a ray reflected just below a rod's
  /// rim meets the cap along its chords, the side wall along its path). The path crossed first
  /// whatever surface the landing point lies clearly beyond: it is landed there instead (hk
  /// becomes that surface). The query reaches a little past the landing point, so that a
  /// crossing just before it lies inside the segment for Embree's float arithmetic too.
  Landing firstCrossing(Landing l, SurfaceHit& hk) {
    auto stepFn = [this](double d) { return step(d); };
    for (int k = 0; k < 4; ++k) {
      SurfaceHit h2;
      const Vec3 past = st.r + (l.result.end.r - st.r) * (1 + 1e-3);
      if (!geometry->intersect(st.r, past, h2, leftSurface()))
        break;
      const double side = dot(l.result.end.r - st.r, h2.normal) > 0 ? 1.0 : -1.0;
      const Geometry* geo = geometry;
      auto g = [geo, side, h2](const StepResult& r) { return side * geo->surfaceLevel(h2, r.end.r); };
      const double g0 = side * geometry->surfaceLevel(h2, st.r), gHi = g(l.result);
      if (!(gHi > offSurface && g0 < 0)) break;  // hk itself, or beyond it within tolerance
      l = landOnBoundary(stepFn, g, g0, l.dt, l.result, gHi, eps * 0.01, path.evaluations);
      hk = h2;
    }
    return l;
  }

  /// Moves the ray to the step's end. Without a surface there: records the point, ends the ray
  /// at the box or the maximum propagation, reads the next smooth piece.
  Next advance(const StepTaken& s) {
    st = s.res.end;
    if (s.ev == Event::Box)
      for (int i = 0; i < 3; ++i) st.r[i] = std::clamp(st.r[i], bounds.lo[i], bounds.hi[i]);
    S = s.res.endSample;
    if (s.ev == Event::Surface) return Next::Continue;
    if (cfg.record && s.dt > 0) record(path, st, S);
    if (s.ev == Event::Box) { finish(Termination::LeftBox); return Next::Stop; }
    if (s.ev == Event::Propagation) { finish(Termination::MaxPropagation); return Next::Stop; }
    if (s.lim.straight || s.ev == Event::Region) {
      // Into the next smooth piece (or past a straight stretch): its own formula from here on.
      region = medium->region(st.r);
      ++path.evaluations;
      if (!medium->sample(st.r, spec.wavelength, S)) { finish(Termination::InvalidIndex); return Next::Stop; }
    }
    if (s.dt > 0) forgetLeft();
    return Next::Continue;
  }

  /// The normal the optics of a hit use, facing the incoming ray: the face's own (nf), or on a
  /// smooth mesh the normal interpolated from its corners (TriangleMesh::shadingNormal), where
  /// that keeps the ray on the right side of the face: the incoming ray against it, the
  /// reflected ray back out of the face and (n2 > 0, no total reflection) the refracted ray
  /// through it. A crossing shared with other faces keeps the face's normal.
  Vec3 opticsNormal(const SceneObject& obj, unsigned prim, bool grouped, bool entering, const Vec3& nf,
                    const Vec3& d, double n1, double n2) const {
    if (grouped || !obj.isMesh || obj.mesh.cornerNormals.empty()) return nf;
    const Vec3 ns = obj.mesh.shadingNormal(prim, st.r);
    const Vec3 nsf = entering ? ns : -ns;
    const double cosI = -dot(d, nsf);
    if (!(cosI > 0) || !(dot(reflect(d, nsf), nf) > 0)) return nf;
    if (n2 > 0) {
      const FresnelResult f = fresnel(cosI, n1, n2);
      if (!f.tir && !(dot(refract(d, nsf, n1, n2, f.cosT), nf) < 0)) return nf;
    }
    return nsf;
  }

  /// A surface: the interface optics decide what the ray does (one branch is followed).
  Next interact(const StepTaken& s) {
    const SurfaceHit& hit = s.hit;
    // The unit direction: the one the ray left its last surface along while T is still the one
    // made from it there (a straight stretch keeps T), else T over its length.
    const Vec3 d = st.T.x == unitT.x && st.T.y == unitT.y && st.T.z == unitT.z ? unitDir : st.T / norm(st.T);
    // Faces of other objects that coincide with this one here are crossed with it, as one event
    // (Geometry::sharedCrossing): its object is the face that decides the medium after.
    const bool grouped = hit.shared && geometry->sharedCrossing(hit, st.r, d, shared);
    const int object = grouped ? shared.object : hit.object;
    const unsigned prim = grouped ? shared.prim : hit.prim;
    const Vec3 normal = grouped ? shared.normal : hit.normal;
    const SceneObject& obj = geometry->objects()[object];
    const bool entering = dot(d, normal) < 0;
    const Vec3 nf = entering ? normal : -normal;  // faces the incoming ray
    const int other = grouped ? shared.mediumAfter : entering ? obj.insideMedium : obj.outsideMedium;
    const bool checked = obj.mediaDeclared || obj.kind == SurfaceKind::Dielectric;
    const bool fromOther = (grouped ? shared.mediumBefore : entering ? obj.outsideMedium : obj.insideMedium) != current;
    // The crossing just made, met again on a neighbouring face: a ray that crosses a mesh beside
    // an edge may be given the face whose plane it crosses a hair before the true crossing
    // (Embree decides which face in float); it then meets the other face's plane a few
    // nanometres on, in the same sense. A closed surface is crossed in alternate senses, so this
    // is no event: the ray goes on in the medium it entered.
    if (checked && fromOther && other == current && object == path.lastObject &&
        norm2(st.r - lastEventPoint) <= ignoreDistance * ignoreDistance) {
      ignoreObject = object;
      return Next::Continue;
    }
    if (checked && fromOther) ++path.mediumMismatches;
    // The objects already met at this point (the ray has not moved since) stay skipped there:
    // a ray meets each object once at one point, so it cannot go back and forth between faces
    // closer than the landing tolerance that are not one surface to kCoincide.
    const bool samePoint = ignoreObject >= 0 && norm2(st.r - lastEventPoint) <= ignoreDistance * ignoreDistance;
    if (!samePoint) alsoIgnore.clear();
    else if (ignoreObject != object) alsoIgnore.push_back(ignoreObject);
    if (grouped) alsoIgnore.insert(alsoIgnore.end(), shared.objects.begin(), shared.objects.end());
    ++path.surfaceEvents;
    lastEventPoint = st.r;
    path.lastObject = object;
    ignoreObject = object;
    SurfaceInteraction inter;
    inter.object = &obj;
    inter.objectIndex = object;
    inter.prim = prim;
    inter.point = st.r;
    inter.direction = d;
    inter.normal = nf;
    inter.entering = entering;
    inter.mediumFrom = current;
    inter.mediumTo = other;
    inter.n1 = S.n;
    inter.state = st;
    inter.wavelength = spec.wavelength;
    IndexSample Sother;
    bool haveOther = false;
    if (obj.kind == SurfaceKind::Dielectric) {
      ++path.evaluations;
      if (!sampleMedium(other, Sother)) {
        if (cfg.record) record(path, st, S);
        finish(Termination::InvalidIndex);
        return Next::Stop;
      }
      haveOther = true;
      inter.n2 = Sother.n;
      inter.normal = opticsNormal(obj, prim, grouped, entering, nf, d, S.n, Sother.n);
      inter.fresnel = fresnel(-dot(d, inter.normal), S.n, Sother.n);
    } else if (obj.kind == SurfaceKind::Mirror) {
      inter.normal = opticsNormal(obj, prim, grouped, entering, nf, d, 0, 0);
    }
    const SurfaceDecision dec = handler ? handler(inter) : defaultSurfaceDecision(inter);
    Termination stop = dec.action == SurfaceAction::Stop
                           ? (dec.reason == Termination::None ? Termination::HitAbsorber : dec.reason)
                           : Termination::None;
    const bool cross = dec.action == SurfaceAction::Transmit;
    Vec3 dNew = dec.direction;
    if (stop == Termination::None) {
      // A unit direction (refract and reflect give one, to rounding) is kept as it is: dividing
      // by a length within a few ulp of 1 would move it by an ulp at most.
      const double dl2 = norm2(dNew);
      if (!(std::fabs(dl2 - 1) <= 8 * std::numeric_limits<double>::epsilon())) {
        const double dl = std::sqrt(dl2);
        if (!(dl > 0) || !std::isfinite(dl))
          throw Error("tracer: a surface handler returned a zero or non-finite direction");
        dNew = dNew / dl;
      }
    }
    if (cross && !haveOther) {
      ++path.evaluations;
      if (!sampleMedium(other, Sother)) stop = Termination::InvalidIndex;
    }
    if (cfg.record) record(path, st, S, dec.event);
    if (stop != Termination::None) { finish(stop); return Next::Stop; }
    // Turned back at a shared crossing, the ray stays beside its first face (the surface the
    // search starts from next, Geometry::intersect).
    if (grouped && !cross) ignoreObject = shared.firstObject;
    if (cross) {
      current = other;
      medium = world.media[current].get();
      straightN = straightIndex[current];
      S = Sother;
    }
    st.T = dNew * S.n;
    unitDir = dNew;
    unitT = st.T;
    region = !std::isnan(straightN) ? 0 : medium->region(st.r);
    if (cfg.record) record(path, st, S);
    return Next::Continue;
  }
};

}  // namespace
}  // namespace grin
