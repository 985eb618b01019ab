#include "grin/tracer.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <mutex>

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
  }
  return "?";
}

void TraceSummary::add(const RayPath& p) {
  ++rays;
  steps += p.steps;
  straightSegments += p.straightSegments;
  rejected += p.rejected;
  evaluations += p.evaluations;
  points += static_cast<std::int64_t>(p.r.size());
  ++reasons[static_cast<int>(p.reason)];
}

Tracer::Tracer(MediumPtr medium, const Box& bounds, const TraceSettings& settings)
    : mMedium(std::move(medium)), mBounds(bounds), mSettings(settings) {}

namespace {

void record(RayPath& p, const RayState& s, const IndexSample& S) {
  p.r.push_back(s.r);
  const double t = norm(s.T);
  p.dir.push_back(t > 0 ? s.T / t : Vec3());
  p.n.push_back(S.n);
  p.L.push_back(s.L);
  p.s.push_back(s.s);
  p.t.push_back(s.t);
}

/// The events that end or shorten a step: each has a level that is negative before it.
enum class Event { None, Box, Region, Propagation };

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

}  // namespace

RayPath Tracer::trace(const Seed& seed) const {
  const Medium& medium = *mMedium;
  const TraceSettings& cfg = mSettings;
  const double scale = std::max(mBounds.diagonal(), 1e-300);
  const double eps = cfg.boundaryTolerance * scale;
  StepSpec spec;
  spec.type = cfg.integrator;
  spec.tolerance = cfg.tolerance;
  spec.wavelength = seed.wavelength;
  const bool adaptive = cfg.integrator == IntegratorType::Adaptive;

  RayPath path;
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
  path.evaluations = 1;
  if (!medium.sample(st.r, spec.wavelength, S)) return stillborn(Termination::InvalidIndex, 0.0);
  st.T = seed.direction * (S.n / dlen);
  if (cfg.record) {
    // Room for the points a ray of this step may need (grown as needed beyond).
    double guess = 2.0 * scale / cfg.step + 16;
    if (std::isfinite(cfg.maxPropagation)) guess = cfg.maxPropagation / cfg.step + 16;
    const auto n = static_cast<std::size_t>(
        std::min({guess, static_cast<double>(cfg.maxSteps) + 2, double(1 << 20)}));
    for (auto* v : {&path.r, &path.dir}) v->reserve(n);
    for (auto* v : {&path.n, &path.L, &path.s, &path.t}) v->reserve(n);
    record(path, st, S);
  }
  int region = medium.region(st.r);
  double h = cfg.step / S.n;  // the controller's proposal, in t

  auto finish = [&](Termination why) {
    path.reason = why;
    path.end = st;
    path.endIndex = S.n;
  };

  while (true) {
    if (path.steps + path.straightSegments >= cfg.maxSteps) { finish(Termination::MaxSteps); break; }
    const TransferLimit lim = medium.transferLimit(st, S, spec.wavelength);
    spec.region = region;

    if (lim.straight) {
      // Straight segment: every event along it is found exactly.
      const double u = 1.0 / S.n;
      double dt = lim.dtMax;
      Event ev = Event::None;
      const double dtBox = mBounds.exitDistance(st.r, st.T * u) * u;
      if (dtBox <= dt) { dt = dtBox; ev = Event::Box; }
      const double dtProp = (cfg.maxPropagation - st.s) * u;
      if (dtProp <= dt) { dt = dtProp; ev = Event::Propagation; }
      StepResult res = medium.transfer(st, S, dt, spec);
      if (ev == Event::Box) {
        for (int i = 0; i < 3; ++i)
          res.end.r[i] = std::clamp(res.end.r[i], mBounds.lo[i], mBounds.hi[i]);
      }
      path.evaluations += res.evaluations;
      if (!res.valid) { finish(Termination::InvalidIndex); break; }
      st = res.end;
      S = res.endSample;
      ++path.straightSegments;
      if (cfg.record) record(path, st, S);
      if (ev == Event::Box) { finish(Termination::LeftBox); break; }
      if (ev == Event::Propagation) { finish(Termination::MaxPropagation); break; }
      region = medium.region(st.r);
      if (!medium.sample(st.r, spec.wavelength, S)) { finish(Termination::InvalidIndex); break; }
      ++path.evaluations;
      continue;
    }

    // Curved step, with error control if adaptive. A fixed step is constant in t
    // (dt = step / n at the seed), which keeps the symplectic scheme symplectic.
    double dt = std::min(h, lim.dtMax);
    StepResult res = medium.transfer(st, S, dt, spec);
    path.evaluations += res.evaluations;
    bool tooSmall = false;
    if (adaptive) {
      while (res.valid && !(res.errorRatio <= 1.0)) {
        ++path.rejected;
        const double f = std::isfinite(res.errorRatio)
                             ? std::clamp(0.9 * std::pow(res.errorRatio, -0.25), 0.1, 0.9)
                             : 0.1;
        h = dt * f;
        dt = std::min(h, lim.dtMax);
        if (dt * S.n < cfg.minStep) { tooSmall = true; break; }
        res = medium.transfer(st, S, dt, spec);
        path.evaluations += res.evaluations;
      }
      if (tooSmall) { finish(Termination::StepTooSmall); break; }
    }
    if (!res.valid) {
      // Approach the invalid region by halving; stop where no valid step remains.
      int tries = 0;
      while (!res.valid && tries++ < 30) {
        dt *= 0.5;
        res = medium.transfer(st, S, dt, spec);
        path.evaluations += res.evaluations;
      }
      if (!res.valid || dt * S.n < eps) { finish(Termination::InvalidIndex); break; }
    }
    if (adaptive && res.errorRatio <= 1.0 && dt == h) {
      const double f = res.errorRatio > 0 ? 0.9 * std::pow(res.errorRatio, -0.25) : 5.0;
      h = dt * std::clamp(f, 0.2, 5.0);
      h = std::min(h, cfg.maxStep / S.n);
    }

    // Events at the end of the step: the box, the maximum propagation, a region boundary.
    if (!(mBounds.level(res.end.r) > 0) && !(res.end.s > cfg.maxPropagation) &&
        !(medium.regionLevel(region, res.end.r) > 0)) {
      st = res.end;  // the common case: nothing crossed
      S = res.endSample;
      ++path.steps;
      if (cfg.record) record(path, st, S);
      continue;
    }
    auto step = [&](double d) { return medium.transfer(st, S, d, spec); };
    Event ev = Event::None;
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
             [&medium, reg](const StepResult& r) { return medium.regionLevel(reg, r.end.r); },
             medium.regionLevel(reg, st.r));

    res = land.result;
    if (ev == Event::Box) {
      for (int i = 0; i < 3; ++i)
        res.end.r[i] = std::clamp(res.end.r[i], mBounds.lo[i], mBounds.hi[i]);
    }
    st = res.end;
    S = res.endSample;
    if (land.dt > 0) {
      ++path.steps;
      if (cfg.record) record(path, st, S);
    }
    if (ev == Event::Box) { finish(Termination::LeftBox); break; }
    if (ev == Event::Propagation) { finish(Termination::MaxPropagation); break; }
    if (ev == Event::Region) {
      // Into the next smooth piece: its own formula from here on.
      region = medium.region(st.r);
      ++path.evaluations;
      if (!medium.sample(st.r, spec.wavelength, S)) { finish(Termination::InvalidIndex); break; }
    }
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
