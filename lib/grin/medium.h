/// @file medium.h
/// @brief The medium interface of docs/method.md section 4, which every medium implements.
///
/// A tracer talks to media only through this interface:
///   1. transferLimit(): how far (in t) a ray may go in one step, and whether that stretch is
///      homogeneous (then it is one exact straight segment);
///   2. wavelengthGroups(): the wavelengths that can share one path;
///   3./4. sample(): n and grad n at a point, for a wavelength;
///   5./6. transfer(): move a ray state over dt with an integrator, returning the new point, the
///      new T and the optical and geometric path of the step.
/// Media whose index is smooth only piecewise (a Luneburg lens in air) report the pieces through
/// region() and regionLevel(); a curved step never crosses from one piece to the next: the tracer
/// shortens it to land on the boundary.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "grin/vec3.h"

namespace grin {

/// n and its gradient at a point, for one wavelength. The gradient is held as
/// D = n grad n = (1/2) grad n^2, the right-hand side of d2r/dt2 = D: media with a closed form
/// give D without dividing by n, which keeps sqrt and division off the integrators' critical path.
struct IndexSample {
  double n = 1.0;
  Vec3 D;  ///< n grad n
  Vec3 grad() const { return D / n; }
  /// Sets grad n (after n).
  void setGradient(const Vec3& g) { D = g * n; }
};

/// The ray state of docs/method.md section 1 in the reduced parameter t (dt = ds / n).
struct RayState {
  Vec3 r;         ///< position
  Vec3 T;         ///< optical ray vector n dr/ds; |T| = n(r) along an exact ray
  double t = 0;   ///< reduced parameter
  double L = 0;   ///< optical path length, dL/dt = n^2
  double s = 0;   ///< arc length, ds/dt = n
};

/// The integrators a run may choose (see integrators.h for each scheme).
enum class IntegratorType { Euler, RK4, Sharma, Symplectic, Adaptive };

const char* integratorName(IntegratorType);
/// Parses "euler", "rk4", "sharma", "symplectic", "adaptive"; returns false on an unknown name.
bool parseIntegrator(const std::string& name, IntegratorType& out);
/// Evaluations of D per accepted step, and the order of the scheme.
int integratorOrder(IntegratorType);

/// What a step is asked to do.
struct StepSpec {
  IntegratorType type = IntegratorType::Sharma;
  double wavelength = 550.0;  ///< nanometres
  double tolerance = 1e-8;    ///< adaptive only: local error allowed per unit arc length
  /// The smooth region the step belongs to (Medium::region at its start). Every stage of the
  /// step evaluates that region's formula, extended smoothly past its boundary, so that a step
  /// landing on the boundary never mixes in the gradient of the region beyond.
  int region = 0;
};

/// The outcome of one transfer.
struct StepResult {
  RayState end;
  IndexSample endSample;     ///< n and grad n at end.r (the next step's first evaluation)
  bool valid = true;         ///< false: the step met a point with no valid index (n^2 <= 0, NaN)
  int evaluations = 0;       ///< evaluations of n and grad n spent
  double errorRatio = 0.0;   ///< adaptive only: estimated local error / allowed; <= 1 accepts
};

/// How far the ray may go from its point in one step (item 1 of the interface).
struct TransferLimit {
  double dtMax = INFINITY;  ///< in units of t
  bool straight = false;    ///< index constant over [0, dtMax]: take one exact straight segment
};

/// Exact straight transfer in a homogeneous stretch of index n (grad n = 0).
/// (straightStepInto: the same written into `out`, every field set, for a caller that keeps one.)
inline void straightStepInto(const RayState& s0, const IndexSample& S0, double dt, StepResult& out) {
  out.end.r = s0.r + s0.T * dt;
  out.end.T = s0.T;
  out.end.t = s0.t + dt;
  out.end.L = s0.L + dt * S0.n * S0.n;
  out.end.s = s0.s + dt * S0.n;
  out.endSample = S0;
  out.valid = true;
  out.evaluations = 0;
  out.errorRatio = 0.0;
}
inline StepResult straightStep(const RayState& s0, const IndexSample& S0, double dt) {
  StepResult out;
  straightStepInto(s0, S0, dt, out);
  return out;
}

/// A run of fixed curved steps handed to the medium at once (Medium::advance): the tracer's
/// per-step bookkeeping, for the stretch where nothing can happen but steps.
struct StepRun {
  double dt = 0;                  ///< every step's dt
  std::int64_t maxSteps = 0;      ///< at most this many
  Box box;                        ///< each step must end inside (Box::level <= 0)
  double sMax = INFINITY;         ///< and with arc length s <= sMax
  double maxD2 = INFINITY;        ///< and with |D|^2 <= maxD2 at its end (bounds the sagitta)
  /// Called with each accepted state (recording), or null.
  void (*record)(void* context, const RayState&, const IndexSample&) = nullptr;
  void* context = nullptr;
  /// Where the step that ended the run is kept, when it was computed (its evaluations are
  /// counted), so that the tracer takes it without computing it again; or null.
  StepResult* next = nullptr;
  bool* hasNext = nullptr;
};

/// One ray's run handed to RunLanes: advance()'s arguments, and the steps it took.
struct RunTask {
  RayState* st = nullptr;
  IndexSample* S = nullptr;
  const StepSpec* spec = nullptr;
  const StepRun* run = nullptr;
  std::int64_t* evaluations = nullptr;
  std::int64_t steps = 0;
};

/// Several rays' runs of plain steps in lock step (Medium::runLanes), so that each stage of the
/// integrator evaluates the medium at all the lanes' points in one call. Each lane's run is
/// exactly the one Medium::advance takes alone, bit for bit: the lanes share arithmetic, never
/// state, so a ray's path does not depend on which rays run beside it. A caller keeps the lanes
/// full: it starts a run in a free lane, then steps until some run ends, takes those, starts
/// the next ones.
class RunLanes {
 public:
  static constexpr int kMaxWidth = 16;
  virtual ~RunLanes() = default;
  /// How many runs may be in flight.
  virtual int width() const = 0;
  /// Starts lane i's run (the lane is free). The task's pointers stay valid until it ends.
  virtual void start(int i, RunTask& task) = 0;
  /// Steps the busy lanes together until at least one run ends (one that cannot take its first
  /// step ends at once). Returns the mask of the lanes whose runs ended: their tasks hold the
  /// end state, the steps and the evaluations, as advance() leaves them, and they are free.
  /// 0 when no lane is busy.
  virtual unsigned stepUntilEnd() = 0;
};

class Medium;

/// Finite end state of a step (overflow at extreme scales counts as no index).
inline bool finiteStep(const StepResult& r) {
  return isFinite(r.end.r) && isFinite(r.end.T) && std::isfinite(r.end.L) &&
         std::isfinite(r.end.s) && std::isfinite(r.endSample.n) && isFinite(r.endSample.D);
}

/// finiteStep for the run loop: a finite sum of the components means that all are finite (an
/// infinity or a NaN among them makes it infinite or NaN); only when it is not are they checked
/// one by one (finite components whose sum overflows).
inline bool finiteStepFast(const StepResult& r) {
  const double sum = (r.end.r.x + r.end.r.y + r.end.r.z) + (r.end.T.x + r.end.T.y + r.end.T.z) +
                     (r.end.L + r.end.s) + (r.endSample.n + r.endSample.D.x) +
                     (r.endSample.D.y + r.endSample.D.z);
  return std::isfinite(sum) || finiteStep(r);
}

namespace detail {

/// advanceRun's loop with the recording decided at compile time. The state lives in two
/// StepResults used in turn (each step is written into the other one, nothing is copied per
/// step); the tracer's state is read at the start and written once at the end.
template <bool Record, class M, class Step>
std::int64_t advanceRunLoop(const M& m, const Step& step, RayState& st, IndexSample& S,
                            const StepSpec& spec, const StepRun& run, std::int64_t& evaluations) {
  StepResult buf[2];
  buf[0].end = st;
  buf[0].endSample = S;
  StepResult* cur = &buf[0];
  StepResult* nxt = &buf[1];
  const Box box = run.box;
  const double dt = run.dt, sMax = run.sMax, maxD2 = run.maxD2;
  const bool checkD = maxD2 < INFINITY;
  std::int64_t k = 0, evals = 0;
  while (k < run.maxSteps) {
    const TransferLimit lim = m.transferLimit(cur->end, cur->endSample, spec.wavelength);
    if (lim.straight || !(lim.dtMax >= dt)) break;
    step(cur->end, cur->endSample, *nxt);
    evals += nxt->evaluations;
    const Vec3& p = nxt->end.r;
    if (!nxt->valid ||
        !(p.x >= box.lo.x && p.x <= box.hi.x && p.y >= box.lo.y && p.y <= box.hi.y &&
          p.z >= box.lo.z && p.z <= box.hi.z) ||
        !finiteStepFast(*nxt) || nxt->end.s > sMax || m.regionLevel(spec.region, p) > 0 ||
        (checkD && !(norm2(nxt->endSample.D) <= maxD2))) {
      if (run.next) {
        *run.next = *nxt;
        *run.hasNext = true;
      }
      break;
    }
    std::swap(cur, nxt);
    ++k;
    if constexpr (Record) run.record(run.context, cur->end, cur->endSample);
  }
  evaluations += evals;
  st = cur->end;
  S = cur->endSample;
  return k;
}

}  // namespace detail

/// The loop of Medium::advance over a medium `m` (its transferLimit and regionLevel) and a step
/// function `step(state, sample, out)` that writes the step of run.dt from (state, sample) into
/// `out` (never the same object). Each step is taken exactly as the tracer's general path would
/// take it, and the run stops before the first step the tracer would treat otherwise: a limit
/// shorter than dt or straight, an invalid or non-finite step, an end outside the box or region,
/// beyond sMax or with |D|^2 > maxD2.
template <class M, class Step>
std::int64_t advanceRun(const M& m, const Step& step, RayState& st, IndexSample& S,
                        const StepSpec& spec, const StepRun& run, std::int64_t& evaluations) {
  return run.record ? detail::advanceRunLoop<true>(m, step, st, S, spec, run, evaluations)
                    : detail::advanceRunLoop<false>(m, step, st, S, spec, run, evaluations);
}

class Medium {
 public:
  virtual ~Medium() = default;

  /// A short name of the medium kind ("parabolic", "vdb", ...).
  virtual std::string kind() const = 0;

  /// n and grad n at r. Returns false where no valid index exists (n^2 <= 0, NaN); `out` is
  /// then unspecified.
  virtual bool sample(const Vec3& r, double wavelength, IndexSample& out) const = 0;

  /// n at r, NaN where invalid.
  double index(const Vec3& r, double wavelength = 550.0) const {
    IndexSample s;
    return sample(r, wavelength, s) ? s.n : NAN;
  }

  /// Partition of `wavelengths` (indices into it) into groups that can share one path. The
  /// default, for a medium without dispersion, is one group holding them all.
  virtual std::vector<std::vector<std::size_t>> wavelengthGroups(
      const std::vector<double>& wavelengths) const;

  /// Item 1: how far the ray at `s` (with index sample `S`) may go in one step.
  virtual TransferLimit transferLimit(const RayState& s, const IndexSample& S,
                                      double wavelength) const {
    (void)s; (void)S; (void)wavelength;
    return {};
  }

  /// The smooth piece that holds r (0 for media smooth everywhere).
  virtual int region(const Vec3& r) const { (void)r; return 0; }
  /// Level function of region `reg`'s boundary at r: negative inside, 0 on it, positive outside,
  /// about a distance near the boundary. -inf for an unbounded region.
  virtual double regionLevel(int reg, const Vec3& r) const { (void)reg; (void)r; return -INFINITY; }

  /// Items 5 and 6: move `s0` (whose index sample is `S0`) over dt with `spec.type`.
  virtual StepResult transfer(const RayState& s0, const IndexSample& S0, double dt,
                              const StepSpec& spec) const = 0;

  /// Takes up to run.maxSteps fixed curved steps of run.dt from (st, S) (see advanceRun), each
  /// exactly as one transfer(); returns how many, st and S at the last. `evaluations` counts
  /// every evaluation spent, the step that ended the run included.
  virtual std::int64_t advance(RayState& st, IndexSample& S, const StepSpec& spec,
                               const StepRun& run, std::int64_t& evaluations) const {
    auto step = [&](const RayState& a, const IndexSample& b, StepResult& out) {
      out = transfer(a, b, run.dt, spec);
    };
    return advanceRun(*this, step, st, S, spec, run, evaluations);
  }

  /// Lanes that step several rays' runs together (RunLanes), or null: the medium's runs are
  /// taken one at a time. A medium returns them where evaluating several points at once gains
  /// over one after the other (SIMD across the rays); `spec` is the integrator of the runs.
  virtual std::unique_ptr<RunLanes> runLanes(const StepSpec& spec) const {
    (void)spec;
    return nullptr;
  }

  /// Bytes of memory the medium holds (for run summaries).
  virtual std::size_t memoryBytes() const { return sizeof(*this); }
};

using MediumPtr = std::shared_ptr<const Medium>;

/// A medium of one index everywhere (HomogeneousMedium): every stretch in it is one straight
/// segment, so nothing built for runs of curved steps serves it.
inline bool isHomogeneous(const Medium& m) { return m.kind() == "homogeneous"; }

}  // namespace grin
