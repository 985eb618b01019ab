/// @file integrators.h
/// @brief One step of each integrator for d2r/dt2 = D(r), with optical path and arc length.
///
/// Every scheme is a template on an evaluator `f(r, IndexSample&) -> bool` so that a medium's
/// inline formula is fused into the step (no virtual call per evaluation).
///
/// Optical path L (dL/dt = n^2) and arc length s (ds/dt = n) are quadratures along the solution.
/// Each scheme integrates them with its own stage weights, as if they were extra velocity
/// components w' with w'' = n^2(r): the stages do not depend on w, so L and s come out to the
/// order of the scheme's velocity update (4 for Sharma, RK4, Yoshida; 6 for RKN6(4)).
///
/// Each step returns the sample at its end point, which is the next step's first evaluation.
/// Evaluations per step: Euler 1, Sharma 3, RK4 4, Symplectic 3, Adaptive 5 (FSAL).
#pragma once

#include <cmath>
#include <type_traits>
#include <utility>

#include "grin/medium.h"

namespace grin {
namespace detail {

/// An evaluator with `int pair(ra, Sa, rb, Sb)`: two points that do not depend on each other
/// in one call (bit 0: the first's result, bit 1: the second's), each with the bits a call of
/// its own gives it, so that their arithmetic runs side by side.
template <class F, class = void>
struct HasPairEval : std::false_type {};
template <class F>
struct HasPairEval<F, std::void_t<decltype(std::declval<const F&>().pair(
                          std::declval<const Vec3&>(), std::declval<IndexSample&>(),
                          std::declval<const Vec3&>(), std::declval<IndexSample&>()))>> : std::true_type {};

/// Fills the end sample of a step and counts its evaluation.
template <class Eval>
GRIN_INLINE void finishStep(const Eval& f, StepResult& out) {
  ++out.evaluations;
  if (!f(out.end.r, out.endSample)) out.valid = false;
}

}  // namespace detail

/// Explicit Euler on the first-order system (r, T): first order, a baseline for charts.
template <class Eval>
GRIN_INLINE void stepEulerInto(const Eval& f, const RayState& s0, const IndexSample& S0, double h,
                               StepResult& out) {
  out.valid = true;
  out.evaluations = 0;
  out.errorRatio = 0.0;
  out.end.r = s0.r + s0.T * h;
  out.end.T = s0.T + S0.D * h;
  out.end.t = s0.t + h;
  out.end.L = s0.L + h * S0.n * S0.n;
  out.end.s = s0.s + h * S0.n;
  detail::finishStep(f, out);
}

/// Sharma, Kumar and Ghatak's Runge-Kutta-Nystrom step (docs/method.md section 2): fourth order.
template <class Eval>
GRIN_INLINE void stepSharmaInto(const Eval& f, const RayState& s0, const IndexSample& S0, double h,
                                StepResult& out) {
  out.valid = true;
  out.errorRatio = 0.0;
  const Vec3 A = S0.D * h;
  IndexSample S2, S3;
  out.evaluations = 2;
  if (!f(s0.r + s0.T * (0.5 * h) + A * (0.125 * h), S2)) { out.valid = false; return; }
  const Vec3 B = S2.D * h;
  if constexpr (detail::HasPairEval<Eval>::value) {
    // The end point needs A and B only: the last stage and the end sample in one call.
    const Vec3 rEnd = s0.r + (s0.T + (A + 2.0 * B) * (1.0 / 6.0)) * h;
    IndexSample Se;
    const int ok = f.pair(s0.r + s0.T * h + B * (0.5 * h), S3, rEnd, Se);
    if (!(ok & 1)) { out.valid = false; return; }
    out.end.r = rEnd;
    out.endSample = Se;
    ++out.evaluations;
    if (!(ok & 2)) out.valid = false;
  } else {
    // The end point after the last stage: computed before it, the analytic fiber's fast path
    // (grin bench limits, trace_fast_path) ran at 22.5 M steps/s instead of 32.6.
    if (!f(s0.r + s0.T * h + B * (0.5 * h), S3)) { out.valid = false; return; }
    out.end.r = s0.r + (s0.T + (A + 2.0 * B) * (1.0 / 6.0)) * h;
  }
  const Vec3 C = S3.D * h;
  out.end.T = s0.T + (A + 4.0 * B + C) * (1.0 / 6.0);
  out.end.t = s0.t + h;
  out.end.L = s0.L + h / 6.0 * (S0.n * S0.n + 4.0 * S2.n * S2.n + S3.n * S3.n);
  out.end.s = s0.s + h / 6.0 * (S0.n + 4.0 * S2.n + S3.n);
  if constexpr (!detail::HasPairEval<Eval>::value) detail::finishStep(f, out);
}

/// Classic fourth-order Runge-Kutta on the first-order system y = (r, T), y' = (T, D(r)).
template <class Eval>
GRIN_INLINE void stepRK4Into(const Eval& f, const RayState& s0, const IndexSample& S0, double h,
                             StepResult& out) {
  out.valid = true;
  out.errorRatio = 0.0;
  out.evaluations = 3;
  const Vec3 D1 = S0.D;
  const Vec3 r2 = s0.r + s0.T * (0.5 * h), T2 = s0.T + D1 * (0.5 * h);
  IndexSample S2, S3, S4;
  if (!f(r2, S2)) { out.valid = false; return; }
  const Vec3 D2 = S2.D;
  const Vec3 r3 = s0.r + T2 * (0.5 * h), T3 = s0.T + D2 * (0.5 * h);
  if (!f(r3, S3)) { out.valid = false; return; }
  const Vec3 D3 = S3.D;
  const Vec3 r4 = s0.r + T3 * h, T4 = s0.T + D3 * h;
  if (!f(r4, S4)) { out.valid = false; return; }
  const Vec3 D4 = S4.D;
  const double w = h / 6.0;
  out.end.r = s0.r + (s0.T + 2.0 * T2 + 2.0 * T3 + T4) * w;
  out.end.T = s0.T + (D1 + 2.0 * D2 + 2.0 * D3 + D4) * w;
  out.end.t = s0.t + h;
  out.end.L = s0.L + w * (S0.n * S0.n + 2.0 * S2.n * S2.n + 2.0 * S3.n * S3.n + S4.n * S4.n);
  out.end.s = s0.s + w * (S0.n + 2.0 * S2.n + 2.0 * S3.n + S4.n);
  detail::finishStep(f, out);
}

/// Yoshida's fourth-order composition of the kick-drift-kick leapfrog: symplectic (the map of
/// (r, T) preserves phase-space volume, so |T| - n stays bounded over very long paths).
template <class Eval>
GRIN_INLINE void stepSymplecticInto(const Eval& f, const RayState& s0, const IndexSample& S0,
                                    double h, StepResult& out) {
  static const double cbrt2 = std::cbrt(2.0);
  static const double w1 = 1.0 / (2.0 - cbrt2), w0 = -cbrt2 / (2.0 - cbrt2);
  const double w[3] = {w1, w0, w1};
  out.valid = true;
  out.evaluations = 0;
  out.errorRatio = 0.0;
  out.end = s0;
  IndexSample S = S0;
  for (int k = 0; k < 3; ++k) {
    const double hk = w[k] * h, half = 0.5 * hk;
    out.end.T += S.D * half;
    out.end.L += half * S.n * S.n;
    out.end.s += half * S.n;
    out.end.r += out.end.T * hk;
    ++out.evaluations;
    if (!f(out.end.r, S)) { out.valid = false; return; }
    out.end.T += S.D * half;
    out.end.L += half * S.n * S.n;
    out.end.s += half * S.n;
  }
  out.end.t = s0.t + h;
  out.endSample = S;
}

/// The RKN6(4)6FM pair of Dormand, El-Mikkawy and Prince (IMA J. Numer. Anal. 7, 235, 1987):
/// sixth-order position and velocity, an embedded fourth-order solution for the error
/// estimate, first stage same as last. The coefficients are algebraic in sqrt(8581).
struct RKN64Tableau {
  double c[6];
  double a[6][5];
  double bbar[6], b[6];    ///< sixth-order weights (position, velocity)
  double ebar[6], e[6];    ///< sixth minus fourth order: the error estimate's weights
  RKN64Tableau();
};
const RKN64Tableau& rkn64();

/// One step of RKN6(4)6FM. `errorRatio` is the estimated local error over the allowed
/// tol * (arc length of the step); the error counts position and direction (times the step's
/// length, so both are lengths).
template <class Eval>
GRIN_INLINE void stepRKN64Into(const Eval& f, const RayState& s0, const IndexSample& S0, double h,
                               double tolerance, StepResult& out) {
  const RKN64Tableau& k = rkn64();
  out.valid = true;
  out.evaluations = 0;
  out.errorRatio = 0.0;
  Vec3 g[6];
  double n[6];
  g[0] = S0.D;
  n[0] = S0.n;
  const double h2 = h * h;
  IndexSample S;
  for (int i = 1; i < 6; ++i) {
    Vec3 q = s0.r + s0.T * (k.c[i] * h);
    Vec3 acc;
    for (int j = 0; j < i; ++j) acc += g[j] * k.a[i][j];
    q += acc * h2;
    ++out.evaluations;
    if (!f(q, S)) { out.valid = false; return; }
    g[i] = S.D;
    n[i] = S.n;
  }
  // Stage 6 sits at c = 1 with a row equal to bbar: its point is the step's end (FSAL).
  Vec3 dr, dT, er, eT;
  double L = 0, sArc = 0;
  for (int j = 0; j < 6; ++j) {
    dr += g[j] * k.bbar[j];
    dT += g[j] * k.b[j];
    er += g[j] * k.ebar[j];
    eT += g[j] * k.e[j];
    L += k.b[j] * n[j] * n[j];
    sArc += k.b[j] * n[j];
  }
  out.end.r = s0.r + s0.T * h + dr * h2;
  out.end.T = s0.T + dT * h;
  out.end.t = s0.t + h;
  out.end.L = s0.L + L * h;
  out.end.s = s0.s + sArc * h;
  out.endSample = S;
  const double len = std::fabs(sArc * h);
  const double posErr = norm(er) * h2;
  const double dirErr = norm(eT) * std::fabs(h) / S.n * len;
  const double allowed = tolerance * len;
  out.errorRatio = allowed > 0 ? std::fmax(posErr, dirErr) / allowed : INFINITY;
}

// The same steps returning their result (a fresh StepResult each).
template <class Eval>
StepResult stepEuler(const Eval& f, const RayState& s0, const IndexSample& S0, double h) {
  StepResult out;
  stepEulerInto(f, s0, S0, h, out);
  return out;
}
template <class Eval>
StepResult stepSharma(const Eval& f, const RayState& s0, const IndexSample& S0, double h) {
  StepResult out;
  stepSharmaInto(f, s0, S0, h, out);
  return out;
}
template <class Eval>
StepResult stepRK4(const Eval& f, const RayState& s0, const IndexSample& S0, double h) {
  StepResult out;
  stepRK4Into(f, s0, S0, h, out);
  return out;
}
template <class Eval>
StepResult stepSymplectic(const Eval& f, const RayState& s0, const IndexSample& S0, double h) {
  StepResult out;
  stepSymplecticInto(f, s0, S0, h, out);
  return out;
}
template <class Eval>
StepResult stepRKN64(const Eval& f, const RayState& s0, const IndexSample& S0, double h,
                     double tolerance) {
  StepResult out;
  stepRKN64Into(f, s0, S0, h, tolerance, out);
  return out;
}

/// Dispatches one step of `spec.type` with evaluator f.
template <class Eval>
StepResult stepWith(const Eval& f, const RayState& s0, const IndexSample& S0, double h,
                    const StepSpec& spec) {
  switch (spec.type) {
    case IntegratorType::Euler: return stepEuler(f, s0, S0, h);
    case IntegratorType::RK4: return stepRK4(f, s0, S0, h);
    case IntegratorType::Sharma: return stepSharma(f, s0, S0, h);
    case IntegratorType::Symplectic: return stepSymplectic(f, s0, S0, h);
    case IntegratorType::Adaptive: return stepRKN64(f, s0, S0, h, spec.tolerance);
  }
  return stepSharma(f, s0, S0, h);
}

/// Base of media given by an inline formula: `Derived::eval(r, wavelength, IndexSample&)`.
/// The integrator is instantiated on the formula, so a step costs one virtual call.
template <class Derived>
class SmoothMedium : public Medium {
 public:
  bool sample(const Vec3& r, double wavelength, IndexSample& out) const override {
    return static_cast<const Derived*>(this)->eval(r, wavelength, out);
  }
  GRIN_FLATTEN StepResult transfer(const RayState& s0, const IndexSample& S0, double dt,
                                   const StepSpec& spec) const override {
    const Derived& self = *static_cast<const Derived*>(this);
    const double wl = spec.wavelength;
    auto f = [&self, wl](const Vec3& r, IndexSample& S) GRIN_LAMBDA_INLINE { return self.eval(r, wl, S); };
    return stepWith(f, s0, S0, dt, spec);
  }
  /// The run of steps with the step, the limit and the region level called directly (Derived
  /// is final). A medium with the plain transfer above gets one loop per integrator, chosen once
  /// per run (no dispatch per step); one with a transfer of its own runs that, inlined.
  GRIN_FLATTEN std::int64_t advance(RayState& st, IndexSample& S, const StepSpec& spec,
                                    const StepRun& run, std::int64_t& evaluations) const override {
    const Derived& self = *static_cast<const Derived*>(this);
    const double dt = run.dt;
    using PlainTransfer = StepResult (SmoothMedium::*)(const RayState&, const IndexSample&, double,
                                                       const StepSpec&) const;
    if constexpr (!std::is_same_v<decltype(&Derived::transfer), PlainTransfer>) {
      auto step = [&](const RayState& a, const IndexSample& b, StepResult& out) GRIN_LAMBDA_INLINE {
        out = self.transfer(a, b, dt, spec);
      };
      return advanceRun(self, step, st, S, spec, run, evaluations);
    } else {
      const double wl = spec.wavelength, tol = spec.tolerance;
      auto f = [&self, wl](const Vec3& r, IndexSample& s) GRIN_LAMBDA_INLINE { return self.eval(r, wl, s); };
      auto go = [&](const auto& step) GRIN_LAMBDA_INLINE {
        return advanceRun(self, step, st, S, spec, run, evaluations);
      };
      switch (spec.type) {
        case IntegratorType::Euler:
          return go([&](const RayState& a, const IndexSample& b, StepResult& o)
                        GRIN_LAMBDA_INLINE { stepEulerInto(f, a, b, dt, o); });
        case IntegratorType::RK4:
          return go([&](const RayState& a, const IndexSample& b, StepResult& o)
                        GRIN_LAMBDA_INLINE { stepRK4Into(f, a, b, dt, o); });
        case IntegratorType::Symplectic:
          return go([&](const RayState& a, const IndexSample& b, StepResult& o)
                        GRIN_LAMBDA_INLINE { stepSymplecticInto(f, a, b, dt, o); });
        case IntegratorType::Adaptive:
          return go([&](const RayState& a, const IndexSample& b, StepResult& o)
                        GRIN_LAMBDA_INLINE { stepRKN64Into(f, a, b, dt, tol, o); });
        case IntegratorType::Sharma:
          break;
      }
      return go([&](const RayState& a, const IndexSample& b, StepResult& o)
                    GRIN_LAMBDA_INLINE { stepSharmaInto(f, a, b, dt, o); });
    }
  }
};

}  // namespace grin
