// The hard cases of the integrators, shared by `grin bench stability` and tests/test_stability.cpp
// (header only; depends on the core alone):
//  - linear stability theory of each integrator on the harmonic oscillator x'' = -W^2 x, which is
//    the transverse motion in a parabolic fiber exactly: the one-step matrix M(z), z = W dt, built
//    from each scheme's coefficients (not from the code that runs it), its spectral radius and the
//    first z where it exceeds 1 (the stability limit);
//  - allFinite(): every value of a traced path that can reach an output file;
//  - the random-ray run: media, parameters, seeds and settings drawn from counter-based streams
//    (CounterRng(seed, ray)), edge cases included, every ray traced with every integrator.
#pragma once

#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <mutex>
#include <vector>

#include "grin/integrators.h"
#include "grin/media/analytic.h"
#include "grin/media/vdb.h"
#include "grin/media/voxelize.h"
#include "grin/random.h"
#include "grin/tracer.h"

namespace grin::stability {

constexpr std::array<IntegratorType, 5> kIntegrators = {
    IntegratorType::Euler, IntegratorType::RK4, IntegratorType::Sharma,
    IntegratorType::Symplectic, IntegratorType::Adaptive};

/// One ray through medium m in the box with the given integrator and step (adaptive: the first
/// step and tolerance `tol`), limits on steps and propagation, recording or not.
inline RayPath traceWith(MediumPtr m, const Box& box, IntegratorType type, double step,
                         const Seed& seed, double tol = 1e-10, std::int64_t maxSteps = 1000000,
                         double maxProp = INFINITY, bool record = true) {
  TraceSettings cfg;
  cfg.integrator = type;
  cfg.step = step;
  cfg.tolerance = tol;
  cfg.maxSteps = maxSteps;
  cfg.maxPropagation = maxProp;
  cfg.record = record;
  return Tracer(std::move(m), box, cfg).trace(seed);
}

// ---------------------------------------------------------------------------------------------
// Linear stability on x'' = -W^2 x. State (x, u) with u = dt * dx/dt (both lengths), z = W dt.

struct Mat2 {
  double a = 1, b = 0, c = 0, d = 1;
  Mat2 operator*(const Mat2& o) const {
    return {a * o.a + b * o.c, a * o.b + b * o.d, c * o.a + d * o.c, c * o.b + d * o.d};
  }
};

/// Spectral radius of a 2x2 matrix.
inline double spectralRadius(const Mat2& m) {
  const double tr = m.a + m.d, det = m.a * m.d - m.b * m.c;
  const double disc = 0.25 * tr * tr - det;
  if (disc < 0) return std::sqrt(std::fabs(det));
  return std::fabs(0.5 * tr) + std::sqrt(disc);
}

/// One step of a Runge-Kutta-Nystrom scheme (c, a, bbar for position, b for velocity) on
/// x'' = -W^2 x, as a matrix on (x, u).
inline Mat2 rknMatrix(int stages, const double* c, const double (*a)[5], const double* bbar,
                      const double* b, double z) {
  Mat2 m;
  for (int col = 0; col < 2; ++col) {
    const double x = col == 0 ? 1.0 : 0.0, u = col == 0 ? 0.0 : 1.0;
    double q[8];
    for (int i = 0; i < stages; ++i) {
      double acc = 0;
      for (int j = 0; j < i; ++j) acc += a[i][j] * (-z * z * q[j]);
      q[i] = x + c[i] * u + acc;
    }
    double x1 = x + u, u1 = u;
    for (int j = 0; j < stages; ++j) {
      x1 += bbar[j] * (-z * z * q[j]);
      u1 += b[j] * (-z * z * q[j]);
    }
    if (col == 0) { m.a = x1; m.c = u1; } else { m.b = x1; m.d = u1; }
  }
  return m;
}

/// Sharma's RKN (docs/method.md section 2) as a tableau: c = (0, 1/2, 1), a21 = 1/8, a32 = 1/2,
/// position weights (1/6, 1/3, 0), velocity weights (1/6, 2/3, 1/6).
inline Mat2 sharmaMatrix(double z) {
  static const double c[3] = {0, 0.5, 1};
  static const double a[3][5] = {{0}, {0.125}, {0, 0.5}};
  static const double bbar[3] = {1.0 / 6, 1.0 / 3, 0}, b[3] = {1.0 / 6, 2.0 / 3, 1.0 / 6};
  return rknMatrix(3, c, a, bbar, b, z);
}

/// The RKN6(4) pair's sixth-order solution, from its tableau.
inline Mat2 rkn64Matrix(double z) {
  const RKN64Tableau& k = rkn64();
  return rknMatrix(6, k.c, k.a, k.bbar, k.b, z);
}

/// Explicit Euler on (x, T): x1 = x + u, u1 = u - z^2 x.
inline Mat2 eulerMatrix(double z) { return {1, 1, -z * z, 1}; }

/// Classic RK4 on the first-order system: sum_{k<=4} (hA)^k / k!, A = [[0, 1], [-W^2, 0]].
inline Mat2 rk4Matrix(double z) {
  const double z2 = z * z;
  const double p = 1 - z2 / 2 + z2 * z2 / 24, q = 1 - z2 / 6;
  return {p, q, -z2 * q, p};
}

/// Kick-drift-kick leapfrog of step w dt, then Yoshida's triple jump w1, w0, w1.
inline Mat2 leapfrogMatrix(double w, double z) {
  // u is scaled by dt (not w dt): kick u -= (w z^2 / 2) x, drift x += w u.
  const Mat2 kick{1, 0, -0.5 * w * z * z, 1}, drift{1, w, 0, 1};
  return kick * drift * kick;
}
inline Mat2 yoshidaMatrix(double z) {
  const double c2 = std::cbrt(2.0), w1 = 1 / (2 - c2), w0 = -c2 / (2 - c2);
  return leapfrogMatrix(w1, z) * leapfrogMatrix(w0, z) * leapfrogMatrix(w1, z);
}

inline Mat2 stepMatrix(IntegratorType t, double z) {
  switch (t) {
    case IntegratorType::Euler: return eulerMatrix(z);
    case IntegratorType::RK4: return rk4Matrix(z);
    case IntegratorType::Sharma: return sharmaMatrix(z);
    case IntegratorType::Symplectic: return yoshidaMatrix(z);
    case IntegratorType::Adaptive: return rkn64Matrix(z);
  }
  return sharmaMatrix(z);
}

/// The first z > 0 where the spectral radius exceeds 1 (0 when unstable from the start):
/// scanned in steps of 1e-3, then bisected to 1e-12.
inline double stabilityLimit(IntegratorType t) {
  auto unstable = [t](double z) { return spectralRadius(stepMatrix(t, z)) > 1 + 1e-9; };
  double lo = 0;
  for (double z = 1e-3; z < 20; z += 1e-3) {
    if (unstable(z)) {
      if (z <= 1e-3 + 1e-15) return 0.0;
      double hi = z;
      while (hi - lo > 1e-12) {
        const double m = 0.5 * (lo + hi);
        (unstable(m) ? hi : lo) = m;
      }
      return 0.5 * (lo + hi);
    }
    lo = z;
  }
  return INFINITY;
}

// ---------------------------------------------------------------------------------------------

/// True when every value of a traced path that an output file would hold is finite.
inline bool allFinite(const RayPath& p) {
  for (const Vec3& v : p.r) if (!isFinite(v)) return false;
  for (const Vec3& v : p.dir) if (!isFinite(v)) return false;
  for (const std::vector<double>* a : {&p.n, &p.L, &p.s, &p.t})
    for (double x : *a) if (!std::isfinite(x)) return false;
  return isFinite(p.end.r) && isFinite(p.end.T) && std::isfinite(p.end.t) &&
         std::isfinite(p.end.L) && std::isfinite(p.end.s) && std::isfinite(p.endIndex) &&
         p.steps >= 0 && p.evaluations >= 0 && p.reason != Termination::None;
}

// ---------------------------------------------------------------------------------------------
// The random-ray run.

/// One drawn case: a medium from the analytic set (or one of the given grid media), a box, a
/// seed and settings; the integrator is chosen by the caller (every one in turn).
struct RandomCase {
  MediumPtr medium;
  Box box;
  Seed seed;
  TraceSettings settings;
  int kind = 0;  ///< index into kMediumKinds, or kMediumKinds.size() + grid index
};

inline const std::vector<const char*>& mediumKinds() {
  static const std::vector<const char*> k = {"homogeneous", "parabolic", "luneburg",  "fisheye",
                                             "linear_n2",   "exponential", "polynomial"};
  return k;
}

/// Draws from u: a positive scale, log-uniform over [lo, hi], or one of the edge values
/// (typical * 1e-9, typical * 1e9, 1e-100, 1e100).
class Draw {
 public:
  Draw(std::uint64_t seed, std::uint64_t index) : mRng(seed, index) {}
  double u() { return mRng.uniform(); }
  double range(double a, double b) { return a + (b - a) * u(); }
  double logUniform(double lo, double hi) { return std::exp(range(std::log(lo), std::log(hi))); }
  /// A positive parameter: usually log-uniform around `typical`, sometimes an extreme.
  double positive(double typical) {
    const double p = u();
    if (p < 0.04) return typical * 1e-9;
    if (p < 0.08) return typical * 1e9;
    if (p < 0.10) return 1e-100;
    if (p < 0.12) return 1e100;
    return typical * logUniform(1e-3, 1e3);
  }
  int pick(int n) { return std::min(n - 1, static_cast<int>(u() * n)); }
  Vec3 inBox(const Box& b) {
    return {range(b.lo.x, b.hi.x), range(b.lo.y, b.hi.y), range(b.lo.z, b.hi.z)};
  }
  Vec3 unit() {
    const double z = range(-1, 1), phi = range(0, 2 * kPi), s = std::sqrt(1 - z * z);
    return {s * std::cos(phi), s * std::sin(phi), z};
  }
  /// A direction: random, axis-aligned, or degenerate (zero, tiny, huge, NaN, infinite).
  Vec3 direction() {
    const double p = u();
    if (p < 0.6) return unit();
    if (p < 0.75) {
      Vec3 d;
      d[pick(3)] = u() < 0.5 ? -1.0 : 1.0;
      return d;
    }
    if (p < 0.8) return Vec3(1, 1, 1) * (u() < 0.5 ? -1.0 : 1.0);
    if (p < 0.84) return Vec3();
    if (p < 0.88) return unit() * 1e-300;
    if (p < 0.92) return unit() * 1e300;
    if (p < 0.94) return unit() * 5e-324;
    if (p < 0.97) return Vec3(NAN, 0, 1);
    return Vec3(INFINITY, 0, 0);
  }

 private:
  CounterRng mRng;
};

/// Case `index` of the run with random seed `seed`. `grids` (may be empty) are extra media
/// drawn with probability 1/4, each with the box it was built for.
inline RandomCase randomCase(std::uint64_t seed, std::uint64_t index,
                             const std::vector<std::pair<MediumPtr, Box>>& grids = {}) {
  Draw d(seed, index);
  RandomCase c;
  const double L = d.u() < 0.9 ? d.logUniform(1e-2, 1e2) : d.positive(1.0);  // box size, <= 1e100
  const Vec3 centre = d.u() < 0.7 ? Vec3() : d.unit() * (L * d.logUniform(1e-3, 10));
  c.box = {centre - Vec3(L, L, L) * 0.5, centre + Vec3(L, L, L) * 0.5};
  if (d.u() < 0.05) c.box.hi.z = c.box.lo.z;  // a flat box
  const Vec3 axis = d.u() < 0.5 ? Vec3(0, 0, 1) : d.unit();
  const Vec3 o = d.u() < 0.5 ? centre : d.inBox(c.box);
  const int nk = static_cast<int>(mediumKinds().size());
  const bool grid = !grids.empty() && d.u() < 0.25;
  c.kind = grid ? nk + d.pick(static_cast<int>(grids.size())) : d.pick(nk);
  switch (c.kind) {
    case 0: c.medium = std::make_shared<HomogeneousMedium>(d.positive(1.5)); break;
    case 1: c.medium = std::make_shared<ParabolicMedium>(d.positive(1.5), d.positive(1.0 / L), o, axis); break;
    case 2: c.medium = std::make_shared<LuneburgMedium>(o, d.positive(0.3 * L)); break;
    case 3: c.medium = std::make_shared<FisheyeMedium>(o, d.positive(0.3 * L), d.positive(1.5)); break;
    case 4: c.medium = std::make_shared<LinearN2Medium>(o, d.unit() * d.positive(1.0 / L), d.positive(1.2)); break;
    case 5: c.medium = std::make_shared<ExponentialMedium>(o, axis, d.u() < 0.5 ? 1 + d.positive(3e-4) : d.positive(1.5),
                                                           d.positive(0.1 * L)); break;
    case 6: {
      PolynomialMedium::Coefficients k;
      k.n0 = d.positive(1.5);
      auto coef = [&d, L](int power) {
        const double p = d.u();
        if (p < 0.3) return 0.0;
        return (d.u() < 0.5 ? -1.0 : 1.0) * d.positive(0.1) / std::pow(L, power);
      };
      k.nr2 = coef(2); k.nr4 = coef(4); k.nr6 = coef(6);
      k.nz1 = coef(1); k.nz2 = coef(2); k.nz3 = coef(3);
      c.medium = std::make_shared<PolynomialMedium>(k, o, axis);
      break;
    }
    default: {
      const auto& g = grids[c.kind - nk];
      c.medium = g.first;
      c.box = g.second;
      break;
    }
  }
  // The seed: inside, on a face, at a corner, at the medium's special point, outside, or NaN.
  const double p = d.u();
  if (p < 0.7) c.seed.origin = d.inBox(c.box);
  else if (p < 0.8) {
    c.seed.origin = d.inBox(c.box);
    const int a = d.pick(3);
    c.seed.origin[a] = d.u() < 0.5 ? c.box.lo[a] : c.box.hi[a];
  } else if (p < 0.85) {
    for (int a = 0; a < 3; ++a) c.seed.origin[a] = d.u() < 0.5 ? c.box.lo[a] : c.box.hi[a];
  } else if (p < 0.92) c.seed.origin = c.kind < nk ? o : 0.5 * (c.box.lo + c.box.hi);
  else if (p < 0.97) c.seed.origin = c.box.hi + Vec3(L, 0, 0) * d.logUniform(1e-12, 1);
  else c.seed.origin = Vec3(0, NAN, 0);
  c.seed.direction = d.direction();
  if (d.u() < 0.1 && c.kind < nk) c.seed.direction = axis;  // along the axis / gradient
  // Settings: small step budgets, steps from far too small to far too large.
  TraceSettings& s = c.settings;
  s.record = true;
  s.maxSteps = 1 + d.pick(48);
  const double q = d.u();
  s.step = q < 0.05 ? 1e-13 * L : q < 0.1 ? 1e13 * L : L * d.logUniform(1e-5, 10);
  s.step = std::min(std::max(s.step, 1e-300), 1e300);  // scenes accept finite values > 0 only
  s.tolerance = d.u() < 0.1 ? 1e-15 : d.logUniform(1e-13, 1e-2);
  if (d.u() < 0.3) s.maxPropagation = L * d.logUniform(1e-6, 10);
  if (d.u() < 0.1) s.maxStep = L * d.logUniform(1e-6, 1);
  if (d.u() < 0.1) s.minStep = L * d.logUniform(1e-12, 1e-3);
  return c;
}

/// The grid media of the random-ray run, each with its box: a trilinear Luneburg lens, a tricubic
/// index jump 1.5 -> 1, the trilinear clad demo fiber (h = 0.05).
/// n = 1.3 + 0.2 y as a grid: both kernels reproduce linear fields, so this grid is the analytic
/// medium up to float storage (~1e-7), with voxel faces at multiples of h = 0.1.
inline std::shared_ptr<VdbMedium> linearGrid(VdbInterpolation interp) {
  VoxelizeOptions o;
  o.region = {{-1.3, -1.3, -1.3}, {1.3, 1.3, 1.3}};
  o.voxelSize = 0.1;
  o.background = 1.3;
  o.tolerance = 0;
  auto f = [](const Vec3& r, double& n) { n = 1.3 + 0.2 * r.y; return true; };
  return std::make_shared<VdbMedium>(voxelize(f, o), interp);
}

/// The exact ray in n = na + b y: the horizontal part of T is conserved (c = |T_h|), and along the
/// horizontal distance u the ray is the catenary n(y(u)) = c cosh(b (u - u_v) / c). Returns y.
inline double catenaryY(const Seed& seed, double na, double b, double u) {
  const double n0 = na + b * seed.origin.y;
  const Vec3 d = normalize(seed.direction);
  const double c = n0 * std::hypot(d.x, d.z), Ty0 = n0 * d.y;
  const double phase = std::asinh(Ty0 / c);  // b (u0 - u_v) / c with u0 = 0
  return (c * std::cosh(b * u / c + phase) - na) / b;
}

inline std::vector<std::pair<MediumPtr, Box>> randomGrids() {
  std::vector<std::pair<MediumPtr, Box>> grids;
  VoxelizeOptions o;
  o.region = {{-1.3, -1.3, -1.3}, {1.3, 1.3, 1.3}};
  o.voxelSize = 0.1;
  o.background = 1.0;
  grids.push_back({std::make_shared<VdbMedium>(voxelize(LuneburgMedium({}, 1.0), o), VdbInterpolation::Trilinear),
                   Box{{-2, -2, -2}, {2, 2, 2}}});
  VoxelizeOptions j = o;
  j.region = {{-1.2, -1.2, -1.2}, {1.2, 1.2, 1.2}};
  j.tolerance = 0;
  auto jump = [](const Vec3& r, double& n) { n = r.x < 0.05 ? 1.5 : 1.0; return true; };
  grids.push_back({std::make_shared<VdbMedium>(voxelize(jump, j), VdbInterpolation::Tricubic),
                   Box{{-1.5, -1.5, -1.5}, {1.5, 1.5, 1.5}}});
  const double g = std::sqrt((1 - (1.45 * 1.45) / 2.25) / 0.25);
  VoxelizeOptions f;
  f.region = {{-0.7, -0.7, -0.3}, {0.7, 0.7, 3.3}};
  f.voxelSize = 0.05;
  f.background = 1.45;
  f.minIndex = 1.45;
  grids.push_back({std::make_shared<VdbMedium>(voxelize(ParabolicMedium(1.5, g, Vec3(), Vec3(0, 0, 1)), f),
                                               VdbInterpolation::Trilinear),
                   Box{{-1, -1, 0}, {1, 1, 3}}});
  return grids;
}

struct RandomRunResult {
  std::uint64_t rays = 0, traces = 0, nonFinite = 0, steps = 0, evaluations = 0;
  std::int64_t reasons[5][kTerminationCount] = {};  ///< per integrator
  std::vector<std::pair<std::uint64_t, int>> failures;  ///< (ray, integrator) not finite, first 20
  double seconds = 0;
};

/// Traces `rays` random cases with every integrator on up to `threads` threads (0: all), checking
/// every output value. The counts do not depend on the thread count.
inline RandomRunResult randomRayRun(std::uint64_t rays, std::uint64_t seed, int threads,
                                    const std::vector<std::pair<MediumPtr, Box>>& grids = {}) {
  struct Local {
    std::uint64_t traces = 0, nonFinite = 0, steps = 0, evaluations = 0;
    std::int64_t reasons[5][kTerminationCount] = {};
  };
  tbb::combinable<Local> locals;
  std::mutex failMutex;
  RandomRunResult out;
  out.rays = rays;
  tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<std::uint64_t>(0, rays, 256),
                      [&](const tbb::blocked_range<std::uint64_t>& r) {
      Local& loc = locals.local();
      for (std::uint64_t i = r.begin(); i != r.end(); ++i) {
        const RandomCase c = randomCase(seed, i, grids);
        for (int k = 0; k < 5; ++k) {
          TraceSettings s = c.settings;
          s.integrator = kIntegrators[k];
          const RayPath p = Tracer(c.medium, c.box, s).trace(c.seed);
          ++loc.traces;
          loc.steps += static_cast<std::uint64_t>(p.steps + p.straightSegments);
          loc.evaluations += static_cast<std::uint64_t>(p.evaluations);
          ++loc.reasons[k][static_cast<int>(p.reason)];
          if (!allFinite(p)) {
            ++loc.nonFinite;
            std::lock_guard<std::mutex> lock(failMutex);
            if (out.failures.size() < 20) out.failures.push_back({i, k});
          }
        }
      }
    });
  });
  locals.combine_each([&](const Local& l) {
    out.traces += l.traces;
    out.nonFinite += l.nonFinite;
    out.steps += l.steps;
    out.evaluations += l.evaluations;
    for (int k = 0; k < 5; ++k)
      for (int j = 0; j < kTerminationCount; ++j) out.reasons[k][j] += l.reasons[k][j];
  });
  std::sort(out.failures.begin(), out.failures.end());
  return out;
}

}  // namespace grin::stability
