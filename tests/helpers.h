// Shared set-ups for the tests: the demo fiber and a skew ray through it.
#pragma once

#include <cmath>
#include <memory>

#include "grin/exact.h"
#include "grin/media/analytic.h"
#include "grin/tracer.h"

namespace grin::test {

// The demo fiber: n 1.50 on the axis, 1.45 at rho = 0.5 mm (units: mm).
constexpr double kN0 = 1.5;
inline double fiberG() { return std::sqrt((1 - (1.45 * 1.45) / (kN0 * kN0)) / 0.25); }
inline std::shared_ptr<ParabolicMedium> fiber() {
  return std::make_shared<ParabolicMedium>(kN0, fiberG(), Vec3(), Vec3(0, 0, 1));
}
inline double pitch() { return 2 * kPi / fiberG(); }
inline Box fiberBox() { return {{-1, -1, -1}, {1, 1, 100}}; }

inline RayState initialState(const Medium& m, const Seed& seed) {
  RayState s;
  s.r = seed.origin;
  s.T = normalize(seed.direction) * m.index(seed.origin);
  return s;
}

inline RayPath traceOne(MediumPtr m, const Box& box, IntegratorType type, double step,
                        double maxProp, double tol = 1e-8) {
  (void)tol;
  TraceSettings cfg;
  cfg.integrator = type;
  cfg.step = step;
  cfg.tolerance = tol;
  cfg.maxPropagation = maxProp;
  return Tracer(m, box, cfg).trace(Seed{{0.2, 0.05, 0}, {0.03, 0.1, 1}});
}

/// Position error at the end of a traced parabolic ray against the exact solution at its t.
inline double parabolicError(const RayPath& p, const Seed& seed, double* Lerr = nullptr,
                             double* serr = nullptr) {
  auto m = fiber();
  const RayState s0 = initialState(*m, seed);
  const RayState ex = exact::parabolic(kN0, fiberG(), s0, p.end.t);
  if (Lerr) *Lerr = std::fabs(p.end.L - ex.L);
  if (serr) {
    const double sExact = exact::arcLength(
        [&](double t) { return exact::parabolic(kN0, fiberG(), s0, t); }, p.end.t);
    *serr = std::fabs(p.end.s - sExact);
  }
  return norm(p.end.r - ex.r);
}

}  // namespace grin::test
