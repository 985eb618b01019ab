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
#include "grin/geometry/geometry.h"
#include "grin/geometry/optics.h"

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
}

namespace {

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

}  // namespace

SurfaceDecision defaultSurfaceDecision(const SurfaceInteraction& hit) {
  SurfaceDecision d;
  switch (hit.object->kind) {
    case SurfaceKind::Absorber:
      d.event = SurfaceEvent::Absorbed;
      d.reason = Termination::HitAbsorber;
      break;
    case SurfaceKind::Diffuse:
      d.event = SurfaceEvent::Diffuse;
      d.reason = Termination::HitDiffuse;
      break;
    case SurfaceKind::Receiver:
      d.event = SurfaceEvent::Received;
      d.reason = Termination::HitReceiver;
      break;
    case SurfaceKind::Mirror:
      d.action = SurfaceAction::Reflect;
      d.event = SurfaceEvent::Mirror;
      d.direction = reflect(hit.direction, hit.normal);
      break;
    case SurfaceKind::Dielectric:
      return dielectricBranch(hit, hit.fresnel.R > 0.5);
  }
  return d;
}

SurfaceDecision dielectricBranch(const SurfaceInteraction& hit, bool reflected) {
  SurfaceDecision d;
  if (hit.fresnel.tir || reflected) {
    d.action = SurfaceAction::Reflect;
    d.event = hit.fresnel.tir ? SurfaceEvent::TotalInternalReflection : SurfaceEvent::Reflected;
    d.direction = reflect(hit.direction, hit.normal);
  } else {
    d.action = SurfaceAction::Transmit;
    d.event = SurfaceEvent::Refracted;
    d.direction = refract(hit.direction, hit.normal, hit.n1, hit.n2, hit.fresnel.cosT);
  }
  return d;
}

RayPath Tracer::trace(const Seed& seed, const SurfaceHandler& onSurface) const {
  const TraceSettings& cfg = mSettings;
  const Geometry* geometry = mWorld.geometry.get();
  const double scale = std::max(mBounds.diagonal(), 1e-300);
  const double eps = cfg.boundaryTolerance * scale;
  const double geomEps = cfg.geometryTolerance * scale;
  StepSpec spec;
  spec.type = cfg.integrator;
  spec.tolerance = cfg.tolerance;
  spec.wavelength = seed.wavelength;
  const bool adaptive = cfg.integrator == IntegratorType::Adaptive;

  RayPath path;
  path.endMedium = mWorld.ambient;
  RayState st;
  st.r = seed.origin;
  IndexSample S;
  const double dlen = norm(seed.direction);
  // A seed that cannot start still gets its one point (finite values only), so that outputs
  // keep one polyline per seed.
  auto stillborn = [&](Termination why, double n) {
    path.reason = why;
    if (!isFinite(st.r)) st.r = Vec3();
    path.end = st;
    path.endIndex = n;
    if (cfg.record) {
      S.n = n;
      record(path, st, S);
      path.dir.back() = (dlen > 0 && std::isfinite(dlen)) ? seed.direction / dlen : Vec3();
    }
    return path;
  };
  if (!isFinite(seed.origin) || !mBounds.contains(seed.origin) || !(dlen > 0) ||
      !std::isfinite(dlen))
    return stillborn(Termination::InvalidSeed, 0.0);
  int current = geometry ? geometry->mediumAt(st.r, mWorld.ambient) : mWorld.ambient;
  // The surface just left: not hit again within `ignoreDistance` of where the ray left it.
  int ignoreObject = -1;
  unsigned ignorePrim = 0;
  const double ignoreDistance = 1e-7 * scale;
  // How far off a surface a landed point may lie (the landing tolerance below, with room).
  const double offSurface = std::max(0.04 * eps, 1e-11 * scale);
  if (geometry) {
    // A seed on a surface (within ignoreDistance) starts in the medium its direction heads
    // into, and that surface is no event at the start (a source on a face emits through it).
    const Vec3 u = seed.direction / dlen;
    SurfaceHit h;
    const Vec3 e(ignoreDistance, ignoreDistance, ignoreDistance);
    if ((!cfg.gating || geometry->mayHit(Box{st.r - e, st.r + e})) &&
        geometry->intersect(st.r - u * ignoreDistance, st.r + u * ignoreDistance, h)) {
      const SceneObject& ob = geometry->objects()[h.object];
      current = dot(u, h.normal) < 0 ? ob.insideMedium : ob.outsideMedium;
      ignoreObject = h.object;
      ignorePrim = h.prim;
    }
  }
  const Medium* medium = mWorld.media[current].get();
  path.endMedium = current;
  path.evaluations = 1;
  if (!medium->sample(st.r, spec.wavelength, S)) return stillborn(Termination::InvalidIndex, 0.0);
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
  int region = medium->region(st.r);
  // The controller's proposal, in t. An adaptive step is never longer than the box's diagonal
  // (nor infinite where n is tiny), so that rejections always shrink it to something finite.
  auto capStep = [&](double d) {
    const double cap = scale / S.n;
    return std::min(d, std::isfinite(cap) ? cap : std::numeric_limits<double>::max());
  };
  double h = adaptive ? capStep(cfg.step / S.n) : cfg.step / S.n;

  auto finish = [&](Termination why) {
    path.reason = why;
    path.endMedium = current;
    path.end = st;
    path.endIndex = S.n;
  };

  std::int64_t iterations = 0;  // a guard: every pass must make progress or stop
  bool afterRun = false;        // the last pass was a run of plain steps that stopped on an event
  StepResult pending;           // the step that ended that run, already computed
  bool hasPending = false;
  while (true) {
    if (path.steps + path.straightSegments >= cfg.maxSteps ||
        ++iterations > 4 * cfg.maxSteps + 1000) {
      finish(Termination::MaxSteps);
      break;
    }
    const TransferLimit lim = medium->transferLimit(st, S, spec.wavelength);
    spec.region = region;

    // Runs of plain fixed steps, handed to the medium at once: where the next steps can meet no
    // event (box, region, maximum propagation, a surface), the tracer's bookkeeping is only
    // "take the step, record it". The run stops before the first step that needs more; that
    // step is then taken below, as if there had been no run.
    if (cfg.fastPath && !adaptive && !afterRun && !lim.straight && lim.dtMax >= h) {
      StepRun run;
      run.dt = h;
      run.maxSteps = cfg.maxSteps - (path.steps + path.straightSegments);
      run.box = mBounds;
      run.sMax = cfg.maxPropagation;
      bool clear = true;
      if (geometry) {
        // Only in a box of at most 8^3 mask cells around the ray that holds no surface; each
        // step's reach (chord box + 1.5 sagitta + geomEps, below) stays inside it because its
        // ends stay half a cell inside and |D| bounds the sagitta.
        // Worth it only when that box holds several steps (else every run is a step or two
        // and the mask lookups cost more than they save).
        const double c = geometry->cellSize(), half = 3.5 * c, margin = 0.5 * c;
        const Box near{st.r - Vec3(half, half, half), st.r + Vec3(half, half, half)};
        clear = cfg.gating && margin > 2 * geomEps && half - margin >= 4 * h * S.n &&
                !geometry->mayHit(near);
        if (clear) {
          for (int i = 0; i < 3; ++i) {
            run.box.lo[i] = std::max(run.box.lo[i], near.lo[i] + margin);
            run.box.hi[i] = std::min(run.box.hi[i], near.hi[i] - margin);
          }
          const double dMax = (margin - geomEps) * 8.0 / (1.5 * h * h);
          run.maxD2 = dMax * dMax;
          clear = norm2(S.D) <= run.maxD2;
        }
      }
      if (clear) {
        if (cfg.record) {
          run.record = [](void* ctx, const RayState& a, const IndexSample& b) {
            record(*static_cast<RayPath*>(ctx), a, b);
          };
          run.context = &path;
        }
        run.next = &pending;
        run.hasNext = &hasPending;
        hasPending = false;
        const std::int64_t k = medium->advance(st, S, spec, run, path.evaluations);
        if (k > 0) {
          path.steps += k;
          ignoreObject = -1;
          afterRun = k < run.maxSteps;
          continue;
        }
      }
    }
    afterRun = false;
    const bool usePending = hasPending;  // valid for this pass only
    hasPending = false;
    StepResult res;
    double dt = 0;
    Event ev = Event::None;
    SurfaceHit hit;
    // A step whose state is not finite (overflow at extreme scales) counts as meeting no index.
    auto step = [&](double d) {
      StepResult r = medium->transfer(st, S, d, spec);
      if (r.valid && !finiteStep(r)) r.valid = false;
      return r;
    };

    if (lim.straight) {
      // Straight segment: every event along it is found exactly.
      const double u = 1.0 / S.n;
      dt = lim.dtMax;
      const double dtBox = mBounds.exitDistance(st.r, st.T * u) * u;
      if (dtBox <= dt) { dt = dtBox; ev = Event::Box; }
      const double dtProp = (cfg.maxPropagation - st.s) * u;
      if (dtProp <= dt) { dt = dtProp; ev = Event::Propagation; }
      // One query for the whole segment.
      if (geometry && geometry->intersect(st.r, st.r + st.T * dt, hit, ignoreObject, ignorePrim,
                                          ignoreDistance, offSurface)) {
        dt *= hit.u;
        ev = Event::Surface;
      }
      res = step(dt);
      path.evaluations += res.evaluations;
      if (!res.valid) { finish(Termination::InvalidIndex); break; }
      if (ev == Event::Surface) res.end.r = hit.point;
      ++path.straightSegments;
    } else {
      // Curved step, with error control if adaptive. A fixed step is constant in t
      // (dt = step / n at the seed), which keeps the symplectic scheme symplectic.
      dt = std::min(h, lim.dtMax);
      if (usePending && dt == h) {
        res = pending;  // computed (and counted) by the run that just ended
      } else {
        res = step(dt);
        path.evaluations += res.evaluations;
      }
      if (adaptive) {
        // Reject and shrink until the error estimate accepts the step. A step that meets no
        // valid index is rejected too (halved), so the accepted step is always error-checked.
        bool gaveUp = false;
        while (!res.valid || !(res.errorRatio <= 1.0)) {
          ++path.rejected;
          const double f = !res.valid ? 0.5
                           : std::isfinite(res.errorRatio)
                               ? std::clamp(0.9 * std::pow(res.errorRatio, -0.25), 0.1, 0.9)
                               : 0.1;
          h = capStep(dt * f);
          dt = std::min(h, lim.dtMax);
          if (!(dt * S.n >= std::max(cfg.minStep, res.valid ? 0.0 : eps))) { gaveUp = true; break; }
          res = step(dt);
          path.evaluations += res.evaluations;
        }
        if (gaveUp) {
          finish(res.valid ? Termination::StepTooSmall : Termination::InvalidIndex);
          break;
        }
      } else if (!res.valid) {
        // Approach the invalid region by halving; stop where no valid step remains.
        int tries = 0;
        while (!res.valid && tries++ < 30) {
          dt *= 0.5;
          res = step(dt);
          path.evaluations += res.evaluations;
        }
        if (!res.valid || dt * S.n < eps) { finish(Termination::InvalidIndex); break; }
      }
      if (adaptive && res.errorRatio <= 1.0 && dt == h) {
        const double f = res.errorRatio > 0 ? 0.9 * std::pow(res.errorRatio, -0.25) : 5.0;
        h = dt * std::clamp(f, 0.2, 5.0);
        h = capStep(std::min(h, cfg.maxStep / S.n));
      }

      // Events at the end of the step: the box, the maximum propagation, a region boundary.
      if (mBounds.level(res.end.r) > 0 || res.end.s > cfg.maxPropagation ||
          medium->regionLevel(region, res.end.r) > 0) {
        Landing land{res, dt};
        auto consider = [&](Event which, auto g, double g0) {
          const double gEnd = g(res);
          if (!(gEnd > 0)) return;
          Landing l;
          if (g0 >= 0) {  // already on the boundary, heading out: a zero-length step
            l.result = StepResult{};
            l.result.end = st;
            l.result.endSample = S;
            l.dt = 0;
          } else {
            l = landOnBoundary(step, g, g0, dt, res, gEnd, eps, path.evaluations);
          }
          if (ev == Event::None || l.dt < land.dt) { land = l; ev = which; }
        };
        const Box& box = mBounds;
        consider(Event::Box, [&box](const StepResult& r) { return box.level(r.end.r); },
                 box.level(st.r));
        const double smax = cfg.maxPropagation;
        if (std::isfinite(smax))
          consider(Event::Propagation, [smax](const StepResult& r) { return r.end.s - smax; },
                   st.s - smax);
        const int reg = region;
        consider(Event::Region,
                 [medium, reg](const StepResult& r) { return medium->regionLevel(reg, r.end.r); },
                 medium->regionLevel(reg, st.r));
        if (ev == Event::Region && land.dt == 0 &&
            medium->region(st.r) == region) {
          // On the boundary by the level, inside by region(): no landing makes progress, so the
          // step is taken whole (and the region read again at its end).
        } else {
          res = land.result;
          dt = land.dt;
        }
      }

      // Surfaces along the step's path: chords that stay within geomEps of it, searched only
      // where the mask holds surfaces (METHOD.md section 4, the paper's Fig. 3 case).
      if (geometry && dt > 0) {
        // How far the path strays from its chord, and the box its chords may reach.
        auto sagitta = [&] { return dt * dt * std::fmax(norm(S.D), norm(res.endSample.D)) / 8.0; };
        auto reachOf = [&](double sg) {
          Box b{res.end.r, res.end.r};
          for (int i = 0; i < 3; ++i) {
            b.lo[i] = std::fmin(st.r[i], res.end.r[i]) - 1.5 * sg - geomEps;
            b.hi[i] = std::fmax(st.r[i], res.end.r[i]) + 1.5 * sg + geomEps;
          }
          return b;
        };
        double sag = sagitta();
        bool near = !cfg.gating || geometry->mayHit(reachOf(sag));
        constexpr int kMaxChords = 64;
        if (near && sag > kMaxChords * kMaxChords * geomEps) {
          // Near surfaces a step so curved that 64 chords stray more than geomEps from it is cut
          // (the sagitta goes as dt^2, the chords needed as dt), so no graze is missed.
          const double dtCut = dt * kMaxChords * std::sqrt(geomEps / sag) * 0.99;
          StepResult cut = step(dtCut);
          path.evaluations += cut.evaluations;
          if (cut.valid) {
            res = cut;
            dt = dtCut;
            ev = Event::None;
            sag = sagitta();
            near = !cfg.gating || geometry->mayHit(reachOf(sag));
          }
        }
        if (near) {
          const int chords = std::clamp(static_cast<int>(std::ceil(std::sqrt(sag / geomEps))), 1, kMaxChords);
          Vec3 a = st.r;
          for (int k = 1; k <= chords; ++k) {
            const double u1 = double(k) / chords;
            const Vec3 b = k == chords ? res.end.r : hermite(st.r, st.T, res.end.r, res.end.T, dt, u1);
            SurfaceHit hk;
            if (geometry->intersect(a, b, hk, ignoreObject, ignorePrim, ignoreDistance, offSurface)) {
              // Land the integrated path itself on the surface; a chord that crosses where the
              // path does not (a graze within geomEps) is no hit.
              const double side = dot(b - a, hk.normal) > 0 ? 1.0 : -1.0;
              auto g = [&, side, hk](const StepResult& r) { return side * geometry->surfaceLevel(hk, r.end.r); };
              const double g0 = side * geometry->surfaceLevel(hk, st.r);
              double dtHi = std::min(dt, dt * (u1 + 1e-3));
              StepResult hi = dtHi < dt ? step(dtHi) : res;
              if (dtHi < dt) path.evaluations += hi.evaluations;
              if (!(hi.valid && g(hi) > 0)) { dtHi = dt; hi = res; }
              const double gHi = g(hi);
              if (gHi > 0 && g0 < 0) {
                Landing l = landOnBoundary(step, g, g0, dtHi, hi, gHi, eps * 0.01, path.evaluations);
                // Chords stray up to geomEps inside the path, so they may meet two faces closer
                // than that in the wrong order (a ray reflected just below a rod's rim meets the
                // cap along its chords, the side wall along its path). The path crossed first
                // whatever surface the landing point lies clearly beyond: land there instead.
                // (The query reaches a little past the landing point, so that a crossing just
                // before it is inside the segment for Embree's float arithmetic too.)
                for (int k = 0; k < 4; ++k) {
                  SurfaceHit h2;
                  const Vec3 past = st.r + (l.result.end.r - st.r) * (1 + 1e-3);
                  if (!geometry->intersect(st.r, past, h2, ignoreObject, ignorePrim,
                                           ignoreDistance, offSurface))
                    break;
                  const double side2 = dot(l.result.end.r - st.r, h2.normal) > 0 ? 1.0 : -1.0;
                  auto g2 = [&, side2, h2](const StepResult& r) {
                    return side2 * geometry->surfaceLevel(h2, r.end.r);
                  };
                  const double g20 = side2 * geometry->surfaceLevel(h2, st.r), g2Hi = g2(l.result);
                  if (!(g2Hi > offSurface && g20 < 0)) break;  // hk itself, or within tolerance
                  l = landOnBoundary(step, g2, g20, l.dt, l.result, g2Hi, eps * 0.01, path.evaluations);
                  hk = h2;
                }
                res = l.result;
                dt = l.dt;
                hit = hk;
                hit.point = res.end.r;
                ev = Event::Surface;
                break;
              }
            }
            a = b;
          }
        }
      }
      if (dt > 0) ++path.steps;
    }

    if (ev == Event::Box) {
      for (int i = 0; i < 3; ++i)
        res.end.r[i] = std::clamp(res.end.r[i], mBounds.lo[i], mBounds.hi[i]);
    }
    st = res.end;
    S = res.endSample;
    if (ev != Event::Surface) {
      if (cfg.record && dt > 0) record(path, st, S);
      if (ev == Event::Box) { finish(Termination::LeftBox); break; }
      if (ev == Event::Propagation) { finish(Termination::MaxPropagation); break; }
      if (lim.straight || ev == Event::Region) {
        // Into the next smooth piece (or past a straight stretch): its own formula from here on.
        region = medium->region(st.r);
        ++path.evaluations;
        if (!medium->sample(st.r, spec.wavelength, S)) { finish(Termination::InvalidIndex); break; }
      }
      if (dt > 0) ignoreObject = -1;
      continue;
    }

    // A surface: the interface optics decide what the ray does (one branch is followed).
    const SceneObject& obj = geometry->objects()[hit.object];
    const Vec3 d = st.T / norm(st.T);
    const bool entering = dot(d, hit.normal) < 0;
    const Vec3 nf = entering ? hit.normal : -hit.normal;  // faces the incoming ray
    const int other = entering ? obj.insideMedium : obj.outsideMedium;
    if ((entering ? obj.outsideMedium : obj.insideMedium) != current) ++path.mediumMismatches;
    ++path.surfaceEvents;
    path.lastObject = hit.object;
    ignoreObject = hit.object;
    ignorePrim = hit.prim;
    SurfaceInteraction inter;
    inter.object = &obj;
    inter.objectIndex = hit.object;
    inter.prim = hit.prim;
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
      if (!mWorld.media[other]->sample(st.r, spec.wavelength, Sother)) {
        if (cfg.record) record(path, st, S);
        finish(Termination::InvalidIndex);
        break;
      }
      haveOther = true;
      inter.n2 = Sother.n;
      inter.fresnel = fresnel(-dot(d, nf), S.n, Sother.n);
    }
    const SurfaceDecision dec = onSurface ? onSurface(inter) : defaultSurfaceDecision(inter);
    const SurfaceEvent what = dec.event;
    Termination stop = dec.action == SurfaceAction::Stop
                           ? (dec.reason == Termination::None ? Termination::HitAbsorber : dec.reason)
                           : Termination::None;
    const bool cross = dec.action == SurfaceAction::Transmit;
    Vec3 dNew = dec.direction;
    if (stop == Termination::None) {
      const double dl = norm(dNew);
      if (!(dl > 0) || !std::isfinite(dl))
        throw Error("tracer: a surface handler returned a zero or non-finite direction");
      dNew = dNew / dl;
    }
    if (cross && !haveOther) {
      ++path.evaluations;
      if (!mWorld.media[other]->sample(st.r, spec.wavelength, Sother)) stop = Termination::InvalidIndex;
    }
    if (cfg.record) record(path, st, S, what);
    if (stop != Termination::None) { finish(stop); break; }
    if (cross) {
      current = other;
      medium = mWorld.media[current].get();
      S = Sother;
    }
    st.T = dNew * S.n;
    region = medium->region(st.r);
    if (cfg.record) record(path, st, S);
  }
  return path;
}

std::vector<RayPath> Tracer::traceAll(const std::vector<Seed>& seeds, int threads,
                                      const std::function<void(std::size_t, std::size_t)>& progress,
                                      TraceSummary* summary) const {
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<RayPath> paths(seeds.size());
  std::atomic<std::size_t> done{0};
  std::mutex progressMutex;
  const std::size_t total = seeds.size();
  const std::size_t every = std::max<std::size_t>(1, total / 100);
  tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, seeds.size()),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                        for (std::size_t i = range.begin(); i != range.end(); ++i) {
                          paths[i] = trace(seeds[i]);
                          const std::size_t d = ++done;
                          if (progress && (d % every == 0 || d == total)) {
                            std::lock_guard<std::mutex> lock(progressMutex);
                            progress(d, total);
                          }
                        }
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
