// Stability where methods fail: one TEST_CASE per hard case, each asserting what the
// physics (or the linear stability theory of the scheme) says must happen. Expected values come
// from closed forms: exact rays (docs/method.md section 3), invariants of stratified media, the
// one-step matrices of each scheme on the harmonic oscillator (bench/stability.h), Snell's law.
// Surfaces (meshes, shells) are not covered yet: the tracer's geometry is being added.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "grin/media/vdb.h"
#include "grin/media/voxelize.h"
#include "helpers.h"
#include "stability.h"

using namespace grin;
using namespace grin::test;
using grin::stability::allFinite;
using grin::stability::kIntegrators;
using grin::stability::traceWith;

namespace {


bool exactForConstantD(IntegratorType t) { return t != IntegratorType::Euler; }

/// Transverse energy of a fiber ray, E = Tx^2 + Ty^2 + W^2 rho^2 (conserved exactly; |T|^2 - n^2
/// = E + Tz^2 - n0^2, Tz conserved by every scheme, so the drift of E is the drift of |T|^2 - n^2).
double transverseEnergy(const RayState& s, double W) {
  return s.T.x * s.T.x + s.T.y * s.T.y + W * W * (s.r.x * s.r.x + s.r.y * s.r.y);
}

}  // namespace

// ---------------------------------------------------------------------------------------------
TEST_CASE("mirage: a ray bends back at the exact turning height y_min", "[stability][turning]") {
  // n^2 = 1 + 0.2 y: D = (0, 0.1, 0) constant, r(t) = r0 + T0 t + D t^2/2. Launched 0.2 rad
  // downward at y0 = 0.5, the ray turns at t* = -Ty0/Dy, y_min = y0 - Ty0^2/a, and comes back up.
  const double a = 0.2, y0 = 0.5, th = 0.2;
  auto m = std::make_shared<LinearN2Medium>(Vec3(), Vec3(0, a, 0), 1.0);
  const Box box{{-0.1, 0.0, -0.5}, {6, 1, 0.5}};
  const Seed seed{{0, y0, 0}, {std::cos(th), -std::sin(th), 0}};
  const RayState s0 = initialState(*m, seed);
  const double yMin = y0 - s0.T.y * s0.T.y / a, tTurn = -s0.T.y / (a / 2);
  const double h = 0.037;  // arc length; fixed steps are h / n(seed) in t
  for (IntegratorType type : kIntegrators) {
    INFO(integratorName(type));
    const RayPath p = traceWith(m, box, type, h, seed);
    REQUIRE(allFinite(p));
    // Back up and out of the top or the far end, heading up.
    CHECK(p.reason == Termination::LeftBox);
    CHECK(p.end.T.y > 0);
    const double dt = h / norm(s0.T);  // = h / n(seed)
    double worst = 0, lowest = INFINITY;
    std::size_t turn = 0;
    // (the last point, landed on the box by a shortened step, is not on Euler's uniform grid)
    const std::size_t last = type == IntegratorType::Euler ? p.r.size() - 1 : p.r.size();
    for (std::size_t k = 0; k < last; ++k) {
      const RayState ex = exact::linearN2(Vec3(), Vec3(0, a, 0), 1.0, s0, p.t[k]);
      Vec3 expect = ex.r;
      // Explicit Euler with constant D: T exact, r lags by D h t / 2 (sum of k h^2 D).
      if (type == IntegratorType::Euler) expect = ex.r - Vec3(0, a / 2, 0) * (dt * p.t[k] / 2);
      worst = std::max(worst, norm(p.r[k] - expect));
      lowest = std::min(lowest, p.r[k].y);
      if (k > 0 && p.dir[k - 1].y < 0 && p.dir[k].y >= 0) turn = k;
    }
    CHECK(worst < 1e-12);
    REQUIRE(turn > 0);
    // The turning point: t* lies in the step where Ty changes sign, and the height from the
    // state there, y - Ty^2/a (an exact invariant of the parabola), is y_min.
    CHECK(p.t[turn - 1] <= tTurn);
    CHECK(p.t[turn] >= tTurn);
    const double n = p.n[turn - 1];
    const double Ty = p.dir[turn - 1].y * n;
    if (exactForConstantD(type)) {
      CHECK(p.r[turn - 1].y - Ty * Ty / a == Approx(yMin).margin(1e-12));
      CHECK(lowest >= yMin - 1e-12);
    } else {
      // Euler's y(t) = exact - (a/4) dt t is lowest at t* + dt/2: no lower than that.
      const double tm = tTurn + dt / 2;
      const double yE = y0 + s0.T.y * tm + (a / 4) * tm * tm - (a / 4) * dt * tm;
      CHECK(lowest >= yE - 1e-12);
      CHECK(lowest < yMin);
    }
  }
}

// ---------------------------------------------------------------------------------------------
TEST_CASE("a ray launched straight down the gradient of linear n^2 comes back up the same line",
          "[stability][turning]") {
  // n^2 = 1 + 0.5 y; down from y = 0: T = (0, -1 + t/4, 0), y = -t + t^2/8. It turns at t = 4,
  // y = -2, exactly where n^2 = 0 (T = 0 there: with no transverse T a ray can only turn where
  // n = 0), and is back at y = 1 at t = 4 (1 + sqrt(3/2)). x and z never change.
  const double a = 0.5;
  auto m = std::make_shared<LinearN2Medium>(Vec3(), Vec3(0, a, 0), 1.0);
  const Box box{{-1, -3, -1}, {1, 1, 1}};
  const Seed seed{{0, 0, 0}, {0, -1, 0}};
  const double tOut = 4 * (1 + std::sqrt(1.5));
  for (IntegratorType type : kIntegrators) {
    INFO(integratorName(type));
    const RayPath p = traceWith(m, box, type, 0.047, seed);
    REQUIRE(allFinite(p));
    double offLine = 0, lowest = INFINITY, worst = 0;
    for (std::size_t k = 0; k < p.r.size(); ++k) {
      const Vec3& r = p.r[k];
      offLine = std::max({offLine, std::fabs(r.x), std::fabs(r.z)});
      lowest = std::min(lowest, r.y);
      worst = std::max(worst, std::fabs(r.y - (-p.t[k] + p.t[k] * p.t[k] / 8)));
    }
    CHECK(offLine == 0.0);  // D and T have no x or z part: exactly on the line
    if (type == IntegratorType::Sharma || type == IntegratorType::Adaptive ||
        type == IntegratorType::Symplectic) {
      // Every stage of these schemes lies on the exact parabola for constant D (Sharma's at
      // t + h/2 and t + h, RKN's at t + c_i h, Yoshida's drifts at the sub-step times, one of
      // them backwards), so none evaluates beyond y = -2, where there is no index.
      CHECK(worst < 1e-12);
      CHECK(lowest >= -2 - 1e-12);
      CHECK(p.reason == Termination::LeftBox);
      CHECK(p.end.r.y == Approx(1.0).margin(1e-9));
      CHECK(p.end.t == Approx(tOut).epsilon(1e-9));
      CHECK(p.end.T.y == Approx(std::sqrt(1 + a)).epsilon(1e-9));
    } else {
      // RK4's stages r + T h/2 (and Euler's positions) lie below the parabola near the turn:
      // they reach n^2 <= 0 and the ray stops there, cleanly, within a hair of the turn.
      CHECK((p.reason == Termination::LeftBox || p.reason == Termination::InvalidIndex));
      if (p.reason == Termination::InvalidIndex) CHECK(p.end.r.y == Approx(-2).margin(0.05));
    }
  }
}

// ---------------------------------------------------------------------------------------------
TEST_CASE("linear stability limits of the schemes, from their coefficients", "[stability][theory]") {
  using namespace grin::stability;
  // Closed forms: RK4 is stable to z = 2 sqrt(2) (|R(iz)|^2 = 1 - z^6/72 + z^8/576); explicit
  // Euler never (|lambda| = sqrt(1 + z^2)); Sharma's matrix is
  // [[P, 1 - z^2/6], [-z^2 + z^4/6 - z^6/96, P]], P = 1 - z^2/2 + z^4/24, det = 1 - z^6/288: its
  // eigenvalues are complex (|lambda|^2 = det < 1) to z^2 = 6 and leave the unit disc at -1
  // where 4 - x + x^2/12 - x^3/288 = 0, x = z^2.
  CHECK(stabilityLimit(IntegratorType::RK4) == Approx(2 * std::sqrt(2.0)).epsilon(1e-9));
  CHECK(stabilityLimit(IntegratorType::Euler) == 0.0);
  for (double z : {0.1, 0.7, 1.9, 2.5}) {
    const Mat2 s = sharmaMatrix(z);
    const double z2 = z * z, P = 1 - z2 / 2 + z2 * z2 / 24;
    CHECK(s.a == Approx(P).epsilon(1e-14));
    CHECK(s.d == Approx(P).epsilon(1e-14));
    CHECK(s.b == Approx(1 - z2 / 6).epsilon(1e-14));
    CHECK(s.c == Approx(-z2 + z2 * z2 / 6 - z2 * z2 * z2 / 96).epsilon(1e-13));
    CHECK(s.a * s.d - s.b * s.c == Approx(1 - std::pow(z, 6) / 288).epsilon(1e-13));
  }
  double lo = 6, hi = 7;
  for (int i = 0; i < 100; ++i) {
    const double x = 0.5 * (lo + hi);
    (4 - x + x * x / 12 - x * x * x / 288 > 0 ? lo : hi) = x;
  }
  CHECK(stabilityLimit(IntegratorType::Sharma) == Approx(std::sqrt(lo)).epsilon(1e-9));
  // Yoshida's composition is symplectic: det M = 1 for every z.
  for (double z : {0.3, 1.2, 2.0}) {
    const Mat2 y = yoshidaMatrix(z);
    CHECK(y.a * y.d - y.b * y.c == Approx(1.0).epsilon(1e-12));
  }
  CHECK(stabilityLimit(IntegratorType::Symplectic) > 1);
  CHECK(stabilityLimit(IntegratorType::Symplectic) < 2);  // below leapfrog's 2: w0 is -1.70
  // The RKN6(4) pair's sixth-order solution is weakly anti-dissipative: rho(M) > 1 for every
  // z > 0 (by about 4e-6 z^8): no strict stability interval; its growth per step stays below
  // 1e-5 up to z = 1 and its error estimate, not stability, limits the step.
  for (double z : {0.2, 0.5, 1.0}) {
    CHECK(spectralRadius(rkn64Matrix(z)) > 1);
    CHECK(spectralRadius(rkn64Matrix(z)) < 1 + 1e-5);
  }
}

// ---------------------------------------------------------------------------------------------
TEST_CASE("steps far too large: fixed-step schemes blow up beyond their limit, not before",
          "[stability][large-steps]") {
  // The fiber's transverse motion is exactly x'' = -W^2 x (W = n0 g). A ray of tiny amplitude
  // A0 = 1e-6 / g; the box ends at rho = 0.5 / g. Below the limit (0.95 z_lim) the amplitude stays
  // bounded over 2000 steps; above it (1.05 z_lim) the spectral radius exceeds 1 and the ray is
  // thrown out of the box well before 2000 steps.
  using namespace grin::stability;
  auto m = fiber();
  const double g = fiberG(), W = kN0 * g, A0 = 1e-6 / g;
  const Box box{{-0.5 / g, -0.5 / g, -1}, {0.5 / g, 0.5 / g, 1e9}};
  const Seed seed{{A0, 0, 0}, {0, 0, 1}};
  const double n = m->index(seed.origin);
  auto amplitude = [W](const RayState& s) {
    return std::sqrt(s.r.x * s.r.x + s.r.y * s.r.y + (s.T.x * s.T.x + s.T.y * s.T.y) / (W * W));
  };
  for (IntegratorType type : {IntegratorType::RK4, IntegratorType::Sharma, IntegratorType::Symplectic}) {
    const double zl = stabilityLimit(type);
    INFO(integratorName(type) << ": stability limit z = " << zl);
    for (double f : {0.95, 1.05}) {
      const double z = f * zl, step = z * n / W;  // fixed steps: dt = step / n(seed)
      const RayPath p = traceWith(m, box, type, step, seed, 0, 2000, INFINITY, false);
      INFO("z = " << z << ": " << terminationName(p.reason) << " after " << p.steps
                  << " steps, amplitude ratio " << amplitude(p.end) / A0);
      REQUIRE(allFinite(p));
      if (f < 1) {
        CHECK(p.reason == Termination::MaxSteps);
        // spectral radius <= 1: bounded (the eigenvectors' condition number bounds the factor)
        CHECK(amplitude(p.end) < 10 * A0);
      } else {
        CHECK(p.reason == Termination::LeftBox);
        CHECK(p.steps < 2000);
      }
    }
  }
  // Euler: |lambda| = sqrt(1 + z^2) on a normal matrix: the amplitude grows by exactly
  // (1 + z^2)^(N/2).
  {
    const double z = 0.05, step = z * n / W;
    const RayPath p = traceWith(m, box, IntegratorType::Euler, step, seed, 0, 200, INFINITY, false);
    REQUIRE(p.reason == Termination::MaxSteps);
    CHECK(amplitude(p.end) / A0 == Approx(std::pow(1 + z * z, 100.0)).epsilon(1e-9));
  }
  // The adaptive scheme, started with a step 100x beyond every limit, rejects its way down and
  // ends within tolerance of the exact ray. Maxwell's fish-eye (an index everywhere, rays are
  // circles): one circumference brings the ray back to its start.
  {
    auto fe = std::make_shared<FisheyeMedium>(Vec3(), 1.0, 2.0);
    const Seed s{{0.5, 0, 0}, {0.3, 1, 0.2}};
    const Vec3 q = s.origin * (-1 / norm2(s.origin)), d0 = normalize(s.direction);
    const double rho = norm2(q - s.origin) / (2 * norm(cross(q - s.origin, d0)));
    const double tol = 1e-9, len = 2 * kPi * rho;
    const RayPath p = traceWith(fe, {{-10, -10, -10}, {10, 10, 10}}, IntegratorType::Adaptive,
                                100 * len, s, tol, 100000, len);
    REQUIRE(allFinite(p));
    CHECK(p.reason == Termination::MaxPropagation);
    CHECK(p.rejected > 0);
    CHECK(norm(p.end.r - s.origin) < 10 * tol * len);
  }
}

TEST_CASE("adaptive: a step shortened to keep clear of an invalid index is still error-checked",
          "[stability][large-steps]") {
  // KNOWN BUG (tracer.cpp, adaptive branch): when a trial step meets no valid index (a stage
  // beyond rho = 1/g in the fiber), the rejection loop stops (it runs only while res.valid) and
  // the halving loop shortens dt until the step is valid, then accepts it without looking at its
  // errorRatio; h is not reduced either, so the next step does the same. Started with a step far
  // too large, every step is accepted at z = W dt ~ 4.4 and the ray is off by ~0.15 mm after one
  // pitch, against a tolerance of 1e-9 per mm.
  auto m = fiber();
  const double W = kN0 * fiberG();
  const Seed skew{{0.2, 0.05, 0}, {0.03, 0.1, 1}};
  const double tol = 1e-9, n = m->index(skew.origin);
  const RayPath p = traceWith(m, fiberBox(), IntegratorType::Adaptive, 35 * n / W, skew, tol,
                              100000, pitch());
  REQUIRE(allFinite(p));
  CHECK(p.reason == Termination::MaxPropagation);
  double zMax = 0;
  for (std::size_t k = 1; k < p.t.size(); ++k) zMax = std::max(zMax, W * (p.t[k] - p.t[k - 1]));
  INFO("largest accepted z = W dt: " << zMax);
  CHECK(parabolicError(p, skew) < 10 * tol * pitch());
}

// ---------------------------------------------------------------------------------------------
TEST_CASE("very long paths: drift of |T| - n follows each scheme's damping, none for symplectic",
          "[stability][long]") {
  // z = W dt = 0.3, N = 200000 steps (about 9500 periods). Per step the transverse energy E is
  // multiplied by det M = 1 - z^6/288 (Sharma; up to an O(z^4) oscillation, M is not normal) and
  // by |R|^2 = 1 - z^6/72 + z^8/576 (RK4, M normal: exactly); symplectic Yoshida keeps a
  // modified energy, so E only oscillates, with no trend. Tz is conserved by every scheme.
  auto m = fiber();
  const double g = fiberG(), W = kN0 * g, z = 0.3;
  const Seed seed{{0.1, 0.05, 0}, {0.02, 0.05, 1}};
  const RayState s0 = initialState(*m, seed);
  const double E0 = transverseEnergy(s0, W), n = norm(s0.T);
  const Box box{{-1, -1, -1}, {1, 1, 1e12}};
  const std::int64_t N = 200000;
  const double step = z * n / W;
  {
    const RayPath p = traceWith(m, box, IntegratorType::Sharma, step, seed, 0, N, INFINITY, false);
    REQUIRE(p.steps == N);
    REQUIRE(allFinite(p));
    CHECK(p.end.T.z == s0.T.z);
    CHECK(transverseEnergy(p.end, W) / E0 ==
          Approx(std::pow(1 - std::pow(z, 6) / 288, double(N))).epsilon(1e-3));
  }
  {
    const RayPath p = traceWith(m, box, IntegratorType::RK4, step, seed, 0, N, INFINITY, false);
    REQUIRE(p.steps == N);
    CHECK(p.end.T.z == s0.T.z);
    CHECK(transverseEnergy(p.end, W) / E0 ==
          Approx(std::pow(1 - std::pow(z, 6) / 72 + std::pow(z, 8) / 576, double(N))).epsilon(1e-6));
  }
  {
    // |E/E0 - 1| sampled at 20 step counts early (<= 20037) and 20 late (>= N - 20037).
    double first = 0, last = 0;
    for (int i = 1; i <= 20; ++i) {
      for (bool late : {false, true}) {
        const std::int64_t k = late ? N - 1000 * i - 37 : 1000 * i + 37;
        const RayPath p = traceWith(m, box, IntegratorType::Symplectic, step, seed, 0, k, INFINITY, false);
        REQUIRE(p.steps == k);
        REQUIRE(allFinite(p));
        const double dev = std::fabs(transverseEnergy(p.end, W) / E0 - 1);
        (late ? last : first) = std::max(late ? last : first, dev);
      }
    }
    INFO("max |E/E0 - 1|: early " << first << ", late " << last);
    CHECK(first > 0);
    CHECK(last < 2 * first);
    CHECK(last < 1e-3);
  }
}

// ---------------------------------------------------------------------------------------------
namespace {
constexpr double kClad = 1.45;
/// The clad demo fiber as a grid (as in test_vdb.cpp): n = max(parabolic, 1.45).
std::shared_ptr<VdbMedium> fiberGrid(double h, VdbInterpolation interp, double lz) {
  VoxelizeOptions o;
  o.region = {{-0.7, -0.7, -0.3}, {0.7, 0.7, lz + 0.3}};
  o.voxelSize = h;
  o.background = kClad;
  o.minIndex = kClad;
  return std::make_shared<VdbMedium>(voxelize(*fiber(), o), interp);
}

/// Voxel faces crossed between consecutive recorded points (index cells of size h).
std::int64_t facesCrossed(const RayPath& p, double h) {
  std::int64_t f = 0;
  for (std::size_t k = 1; k < p.r.size(); ++k)
    for (int a = 0; a < 3; ++a)
      f += std::llabs(static_cast<long long>(std::floor(p.r[k][a] / h)) -
                      static_cast<long long>(std::floor(p.r[k - 1][a] / h)));
  return f;
}
}  // namespace

TEST_CASE("trilinear grid: adaptive control crosses voxel faces with bounded step counts",
          "[stability][grid][faces]") {
  // grad n jumps at every face of a trilinear grid. A step straddling a face where D jumps by
  // dD has a local error ~ dD dt^2 (position and direction x length), allowed tol * n dt, so the
  // controller must shrink to dt_f ~ tol n / dD there, then grows back by at most 5x per step.
  // Per face: at most ceil(log10(dt_v/dt_f)) rejections (factor >= 10 each, floored at 0.1),
  // about 2 log5(dt_v/dt_f) steps in and out, dt_v the step a smooth stretch allows (<= a voxel).
  // dD <= n |d2n/dx2| h: for the fiber d2n/drho2 ~ -n0 g^2. The stated bound per face:
  //   K = 2 ceil(log5(r)) + ceil(log10(r)) + 4,  r = dt_v / dt_f,
  // and in all steps + rejections <= K * faces + the smooth run's steps. No stall (StepTooSmall
  // or MaxSteps) is allowed.
  const double h = 0.05, lz = 3.0;
  const double g = fiberG();
  const Box box{{-1, -1, 0}, {1, 1, lz}};
  const Seed seed{{0.2, 0.05, 0}, {0.03, 0.1, 1}};
  for (double tol : {1e-6, 1e-9}) {
    auto tri = fiberGrid(h, VdbInterpolation::Trilinear, lz);
    auto cub = fiberGrid(h, VdbInterpolation::Tricubic, lz);
    const RayPath pt = traceWith(tri, box, IntegratorType::Adaptive, 0.01, seed, tol);
    const RayPath pc = traceWith(cub, box, IntegratorType::Adaptive, 0.01, seed, tol);
    REQUIRE(allFinite(pt));
    REQUIRE(allFinite(pc));
    CHECK(pt.reason == Termination::LeftBox);
    CHECK(pc.reason == Termination::LeftBox);
    const std::int64_t faces = facesCrossed(pt, h);
    const double dD = 2 * 1.5 * kN0 * g * g * h;  // twice n |d2n/dx2| h: float noise, skewness
    const double dtf = tol * kClad / dD, dtv = h / kClad;
    const double r = std::max(dtv / dtf, 1.0);
    const double K = 2 * std::ceil(std::log(r) / std::log(5.0)) + std::ceil(std::log10(r)) + 4;
    const double bound = K * faces + pc.steps + pc.rejected;
    INFO("tol " << tol << ": trilinear " << pt.steps << " steps + " << pt.rejected
                << " rejected over " << faces << " faces (" << (pt.steps + pt.rejected) / double(faces)
                << " a face); bound " << bound << " (K = " << K << "); tricubic " << pc.steps
                << " + " << pc.rejected);
    CHECK(pt.steps + pt.rejected <= bound);
    CHECK(pt.steps + pt.rejected > pc.steps + pc.rejected);  // the kinks cost, the C1 kernel does not
    CHECK(faces > 50);
  }
}

// ---------------------------------------------------------------------------------------------
namespace {
/// n depends on x alone: n1 for x <= 0, n2 for x >= h (voxel values), a one-voxel ramp between.
std::shared_ptr<VdbMedium> jumpGrid(double n1, double n2, double h, VdbInterpolation interp) {
  VoxelizeOptions o;
  o.region = {{-1.2, -1.2, -1.2}, {1.2, 1.2, 1.2}};
  o.voxelSize = h;
  o.background = n2;
  o.tolerance = 0;
  auto f = [=](const Vec3& r, double& n) { n = r.x < 0.5 * h ? n1 : n2; return true; };
  return std::make_shared<VdbMedium>(voxelize(f, o), interp);
}
}  // namespace

TEST_CASE("an index jump inside a grid: Snell's law and total internal reflection",
          "[stability][grid][jump]") {
  // n depends on x only, so D has no y or z part: every scheme conserves Ty and Tz exactly,
  // whatever the step, which is Snell's law n1 sin th1 = n2 sin th2. |T| -> n2 after the ramp to
  // the scheme's accuracy. Past the critical angle (n1 sin th1 > n2) the ray is reflected:
  // Tx reverses, |T| = n1, the direction mirrored.
  const double n1 = 1.5, n2 = 1.0, h = 0.1;
  const Box box{{-0.8, -0.8, -0.8}, {0.8, 0.8, 0.8}};
  for (VdbInterpolation interp : {VdbInterpolation::Trilinear, VdbInterpolation::Tricubic}) {
    auto m = jumpGrid(n1, n2, h, interp);
    for (double thDeg : {30.0, 60.0}) {
      const double th = thDeg * kPi / 180;
      const Seed seed{{-0.5, -0.6, 0.013}, {std::cos(th), std::sin(th), 0}};
      const double Ty = n1 * std::sin(th);
      for (IntegratorType type : kIntegrators) {
        for (double step : {0.01, 0.5}) {
          INFO(interpolationName(interp) << ", " << thDeg << " deg, " << integratorName(type)
                                         << ", step " << step);
          const RayPath p = traceWith(m, box, type, step, seed, 1e-10);
          REQUIRE(allFinite(p));
          CHECK(p.reason == Termination::LeftBox);
          CHECK(p.end.T.y == Approx(Ty).epsilon(1e-12));
          CHECK(std::fabs(p.end.T.z) < 1e-12);
          // Fixed steps cross the ramp's kinks (D jumps by ~n dn/dx = 6 at each face) with an
          // O(dD h^2) error each; the adaptive scheme resolves them.
          if (type != IntegratorType::Adaptive) continue;
          if (Ty < n2) {  // refracted
            const Vec3 want(std::sqrt(n2 * n2 - Ty * Ty) / n2, Ty / n2, 0);
            CHECK(p.end.r.x > h);
            CHECK(norm(normalize(p.end.T) - want) < 1e-4);
            CHECK(norm(p.end.T) == Approx(n2).epsilon(1e-4));
          } else {  // reflected
            const Vec3 want(-std::cos(th), std::sin(th), 0);
            CHECK(p.end.r.x < 0);
            CHECK(norm(normalize(p.end.T) - want) < 1e-4);
            CHECK(norm(p.end.T) == Approx(n1).epsilon(1e-4));
          }
        }
      }
    }
  }
}

// ---------------------------------------------------------------------------------------------
namespace {
using stability::catenaryY;
using stability::linearGrid;
}  // namespace

TEST_CASE("rays along voxel faces, along edges and through corners follow the exact ray",
          "[stability][grid][faces]") {
  const Box box{{-0.9, -0.9, -0.9}, {0.9, 0.9, 0.9}};
  struct Ray { const char* what; Seed seed; };
  const Ray rays[] = {
      {"along an edge (y = z = 0)", {{-0.8, 0, 0}, {1, 0, 0}}},
      {"in a face (z = 0)", {{-0.8, -0.3, 0}, {1, 0.4, 0}}},
      {"through corners (lattice diagonal)", {{-0.5, -0.5, -0.5}, {1, 1, 1}}},
      {"down an edge, along the gradient", {{0, 0.5, 0}, {0, -1, 0}}},
  };
  for (VdbInterpolation interp : {VdbInterpolation::Trilinear, VdbInterpolation::Tricubic}) {
    auto m = linearGrid(interp);
    for (const Ray& ray : rays) {
      for (IntegratorType type : {IntegratorType::Sharma, IntegratorType::Adaptive,
                                  IntegratorType::RK4, IntegratorType::Symplectic}) {
        INFO(interpolationName(interp) << ", " << ray.what << ", " << integratorName(type));
        const RayPath p = traceWith(m, box, type, 0.02, ray.seed, 1e-10);
        REQUIRE(allFinite(p));
        CHECK(p.reason == Termination::LeftBox);
        const Vec3 d = normalize(ray.seed.direction);
        const Vec3 e = p.end.r - ray.seed.origin;
        if (d.x == 0 && d.z == 0) {  // straight down the gradient: a straight line
          CHECK(p.end.r.x == 0.0);
          CHECK(p.end.r.z == 0.0);
          CHECK(p.end.r.y == Approx(-0.9).margin(1e-9));
          // L = int n ds over y from 0.5 down to -0.9 for n = 1.3 + 0.2 y
          const double Lx = 1.3 * 1.4 + 0.1 * (0.25 - 0.81);
          CHECK(p.end.L == Approx(Lx).epsilon(1e-6));
          continue;
        }
        // The horizontal motion is along the seed's horizontal direction exactly.
        const double ux = d.x / std::hypot(d.x, d.z), uz = d.z / std::hypot(d.x, d.z);
        CHECK(std::fabs(e.x * uz - e.z * ux) < 1e-12);
        if (d.x == d.z) CHECK(std::fabs(p.end.r.x - p.end.r.z) < 1e-12);  // the corner ray
        if (d.z == 0) CHECK(p.end.r.z == ray.seed.origin.z);
        const double u = e.x * ux + e.z * uz;
        CHECK(p.end.r.y == Approx(catenaryY(ray.seed, 1.3, 0.2, u)).margin(2e-5));
      }
    }
  }
}

TEST_CASE("constant stretches of a grid: rays along faces, edges and corners of the varying "
          "region are exact straight lines", "[stability][grid][faces]") {
  // A Luneburg lens (R = 1) voxelized at h = 0.1 in air: outside its varying cells n = 1 exactly
  // and the tracer takes straight segments. Rays on lattice planes and lines just outside the
  // varying region, and one through a lattice corner of it diagonally, end exactly where the
  // straight line leaves the box.
  VoxelizeOptions o;
  o.region = {{-1.3, -1.3, -1.3}, {1.3, 1.3, 1.3}};
  o.voxelSize = 0.1;
  o.background = 1.0;
  const Box box{{-2, -2, -2}, {2, 2, 2}};
  for (VdbInterpolation interp : {VdbInterpolation::Trilinear, VdbInterpolation::Tricubic}) {
    auto m = std::make_shared<VdbMedium>(voxelize(LuneburgMedium({}, 1.0), o), interp);
    const openvdb::CoordBBox mb = m->varyingMask().evalActiveVoxelBoundingBox();
    const double top = (mb.max().y() + 1) * 0.1;  // the face just above the varying cells
    const double far = (mb.max().x() + 1) * 0.1;
    const Seed seeds[] = {{{-1.9, top, 0}, {1, 0, 0}},        // in the face above the varying cells
                          {{-1.9, top, far}, {1, 0, 0}},      // along an edge of the region's box
                          {{-1.9, -1.9, far + 0.1 * 3}, {1, 1, 0}},  // through lattice corners
                          {{-1.9, top, top}, {1, 0, 0}}};
    for (const Seed& seed : seeds) {
      for (IntegratorType type : kIntegrators) {
        INFO(interpolationName(interp) << ", seed " << seed.origin.x << " " << seed.origin.y << " "
                                       << seed.origin.z << ", " << integratorName(type));
        const RayPath p = traceWith(m, box, type, 0.01, seed);
        REQUIRE(allFinite(p));
        CHECK(p.reason == Termination::LeftBox);
        const Vec3 d = normalize(seed.direction);
        const double s = box.exitDistance(seed.origin, d);
        CHECK(norm(p.end.r - (seed.origin + d * s)) < 1e-12);
        CHECK(p.steps == 0);  // straight segments only
        CHECK(p.end.L == Approx(s).epsilon(1e-12));
      }
    }
  }
}

// ---------------------------------------------------------------------------------------------
TEST_CASE("a ray along the axis of a grid fiber: on a voxel edge where grad n is one-sided",
          "[stability][grid][faces]") {
  // The exact ray on the axis is straight. Tricubic: the gradient at a voxel line is the central
  // difference of equal values, zero: the ray stays on the axis exactly. Trilinear: the gradient
  // is one-sided, |dn/dx| <= F/n with F = n (n(h) - n(0)) / h at the axis, ~ n n0 g^2 h / 2, so
  // |x(t)| <= F t^2 / 2 in all cases; in the V-shaped well the ray oscillates about the axis with
  // an amplitude of the order of the first step's kick, F dt^2 / 2, far below that.
  const double h = 0.05, lz = 3.0;
  const Box box{{-1, -1, 0}, {1, 1, lz}};
  const Seed seed{{0, 0, 0}, {0, 0, 1}};
  const double g = fiberG();
  const double F = kN0 * kN0 * (1 - std::sqrt(1 - g * g * h * h)) / h;  // n (n(0) - n(h)) / h
  for (IntegratorType type : {IntegratorType::Sharma, IntegratorType::Adaptive, IntegratorType::RK4,
                              IntegratorType::Symplectic}) {
    const double step = 0.02;
    auto cub = fiberGrid(h, VdbInterpolation::Tricubic, lz);
    auto tri = fiberGrid(h, VdbInterpolation::Trilinear, lz);
    const RayPath pc = traceWith(cub, box, type, step, seed, 1e-9);
    const RayPath pt = traceWith(tri, box, type, step, seed, 1e-9);
    INFO(integratorName(type) << ": trilinear end offset " << std::hypot(pt.end.r.x, pt.end.r.y));
    REQUIRE(allFinite(pc));
    REQUIRE(allFinite(pt));
    CHECK(pc.reason == Termination::LeftBox);
    CHECK(pt.reason == Termination::LeftBox);
    CHECK(pc.end.r.x == 0.0);
    CHECK(pc.end.r.y == 0.0);
    double off = 0;
    for (const Vec3& r : pt.r) off = std::max(off, std::hypot(r.x, r.y));
    const double tEnd = pt.end.t;
    CHECK(off <= F * tEnd * tEnd / 2);
    CHECK(off <= h / 10);  // stays well inside the voxels next to the axis
    CHECK(pt.end.r.z == Approx(lz));
  }
}

// ---------------------------------------------------------------------------------------------
TEST_CASE("n close to 1: the top of a ray in an exponential atmosphere", "[stability][air]") {
  // n = 1 + (ns - 1) exp(-h/H), ns - 1 = 3e-4, H = 8 (km). Stratified: Tx = c = n0 cos th0 is
  // conserved exactly, and the ray tops out where n(h_t) = c: h_t = -H ln((c - 1) / (ns - 1)).
  // Launched 0.01 rad upward at h = 0 it rises ~1.4 km over ~300 km; the deviation to find is
  // five orders of magnitude below n.
  const double ns = 1.0003, H = 8, th = 0.01;
  auto m = std::make_shared<ExponentialMedium>(Vec3(), Vec3(0, 1, 0), ns, H);
  const Box box{{-1, -1, -1}, {2000, 20, 1}};
  const Seed seed{{0, 0, 0}, {std::cos(th), std::sin(th), 0}};
  const double c = ns * std::cos(th);
  const double ht = -H * std::log((c - 1) / (ns - 1));
  for (IntegratorType type : {IntegratorType::Sharma, IntegratorType::Adaptive, IntegratorType::RK4,
                              IntegratorType::Symplectic}) {
    INFO(integratorName(type));
    const RayPath p = traceWith(m, box, type, 2.0, seed, 1e-12);
    REQUIRE(allFinite(p));
    CHECK(p.end.T.x == Approx(c).epsilon(1e-15));
    double top = -INFINITY;
    std::size_t k = 0;
    for (std::size_t i = 0; i < p.r.size(); ++i)
      if (p.r[i].y > top) { top = p.r[i].y; k = i; }
    // Refine with the local parabola through the highest point: y + Ty^2 / (2 |Dy|).
    IndexSample S;
    REQUIRE(m->sample(p.r[k], 550, S));
    const double Ty = p.dir[k].y * S.n;
    const double refined = top + Ty * Ty / (2 * std::fabs(S.D.y));
    INFO("h_t " << ht << ", highest point " << top << ", refined " << refined);
    CHECK(top <= ht + 1e-9);
    CHECK(refined == Approx(ht).margin(1e-6));
    CHECK(p.end.r.y < ht);  // and comes back down
  }
}

// ---------------------------------------------------------------------------------------------
TEST_CASE("rays that never leave: Maxwell's fish-eye, a fiber; limits stop them cleanly",
          "[stability][trapped]") {
  // Fish-eye n = n0 / (1 + r^2/R^2): every ray is a circle through r0 and -R^2 r0 / |r0|^2, so
  // it never leaves a box holding the circle and returns to r0 after one circumference
  // (radius rho = |q - r0|^2 / (2 |(q - r0) x d0|), q the conjugate point).
  const double R = 1, n0 = 2;
  auto m = std::make_shared<FisheyeMedium>(Vec3(), R, n0);
  const Box box{{-10, -10, -10}, {10, 10, 10}};
  const Seed seed{{0.5, 0, 0}, {0.3, 1, 0.2}};
  const Vec3 q = seed.origin * (-R * R / norm2(seed.origin));
  const Vec3 d0 = normalize(seed.direction);
  const double rho = norm2(q - seed.origin) / (2 * norm(cross(q - seed.origin, d0)));
  const double loops = 3, sMax = loops * 2 * kPi * rho;
  for (IntegratorType type : {IntegratorType::Sharma, IntegratorType::Adaptive, IntegratorType::RK4,
                              IntegratorType::Symplectic}) {
    INFO(integratorName(type));
    const RayPath p = traceWith(m, box, type, 0.002, seed, 1e-11, 10000000, sMax);
    REQUIRE(allFinite(p));
    CHECK(p.reason == Termination::MaxPropagation);
    CHECK(p.end.s == Approx(sMax).epsilon(1e-9));
    CHECK(norm(p.end.r - seed.origin) < 1e-6);
    CHECK(norm(normalize(p.end.T) - d0) < 1e-6);
    // The same ray with a step budget stops after exactly that many steps.
    const RayPath q2 = traceWith(m, box, type, 0.002, seed, 1e-11, 1234);
    REQUIRE(allFinite(q2));
    CHECK(q2.reason == Termination::MaxSteps);
    CHECK(q2.steps == 1234);
    CHECK(q2.r.size() == 1235);
  }
  // A fiber ray in an endless box: stopped by the step budget, inside the core all along.
  for (IntegratorType type : kIntegrators) {
    if (type == IntegratorType::Euler) continue;  // it spirals out (see the large-step case)
    INFO(integratorName(type));
    const Seed s{{0.2, 0.05, 0}, {0.03, 0.1, 1}};
    const RayPath p = traceWith(fiber(), {{-1, -1, -1}, {1, 1, 1e7}}, type, 0.05, s, 1e-8, 20000);
    REQUIRE(allFinite(p));
    CHECK(p.reason == Termination::MaxSteps);
    const RayState s0 = initialState(*fiber(), s);
    const double W = kN0 * fiberG();
    const double amp = std::sqrt(transverseEnergy(s0, W)) / W;  // the exact bound on rho
    double rmax = 0;
    for (const Vec3& r : p.r) rmax = std::max(rmax, std::hypot(r.x, r.y));
    CHECK(rmax <= amp * (1 + 1e-6));
  }
}

// ---------------------------------------------------------------------------------------------
TEST_CASE("grazing a region boundary: tangential rays in a Luneburg lens leave at t = pi R / 4",
          "[stability][grazing]") {
  // Inside, r(t) = r0 cos(t/R) + R T0 sin(t/R). For T0 perpendicular to r0, |r|^2 = |r0|^2 +
  // 2 (R^2 - |r0|^2) sin^2(t/R), which reaches R^2 at t = pi R/4 whatever |r0| < R: the exit is
  // (r0 + R T0) / sqrt(2), the direction there (T0 - r0/R) / sqrt(2), then a straight line.
  // As |r0| -> R the ray grazes the sphere along a quarter of a great circle.
  const double R = 1;
  auto m = std::make_shared<LuneburgMedium>(Vec3(), R);
  const Box box{{-3, -3, -3}, {3, 3, 3}};
  for (double a : {0.5, 0.99, 1 - 1e-6}) {
    const Seed seed{{a, 0, 0}, {0, 1, 0}};
    const Vec3 T0(0, std::sqrt(2 - a * a), 0);
    const Vec3 exitP = (seed.origin + T0 * R) / std::sqrt(2.0);
    const Vec3 exitD = normalize((T0 - seed.origin / R) / std::sqrt(2.0));
    const double sOut = box.exitDistance(exitP, exitD);
    const Vec3 endP = exitP + exitD * sOut;
    for (IntegratorType type : {IntegratorType::Sharma, IntegratorType::Adaptive,
                                IntegratorType::RK4, IntegratorType::Symplectic}) {
      INFO("|r0| = " << a << ", " << integratorName(type));
      const RayPath p = traceWith(m, box, type, 0.001, seed, 1e-12);
      REQUIRE(allFinite(p));
      CHECK(p.reason == Termination::LeftBox);
      CHECK(norm(p.end.r - endP) < 1e-5);
      CHECK(norm(normalize(p.end.T) - exitD) < 1e-6);
    }
  }
  // Starting on the sphere, tangent: n = 1 on both sides, the straight tangent (outside) and the
  // great circle (inside) are both rays; the tracer must give one of them, finite.
  const Seed on{{R, 0, 0}, {0, 1, 0}};
  for (IntegratorType type : kIntegrators) {
    INFO(integratorName(type));
    const RayPath p = traceWith(m, box, type, 0.01, on, 1e-10, 100000);
    REQUIRE(allFinite(p));
    CHECK(p.reason != Termination::InvalidIndex);
    CHECK(p.reason != Termination::InvalidSeed);
  }
}

// ---------------------------------------------------------------------------------------------
TEST_CASE("steep gradients and high contrast: a thin exponential layer", "[stability][steep]") {
  // n = 1 + 1.5 exp(-y/H) with H = 1e-3 of the box: n falls from 2.5 to 1 within a few H. Still
  // stratified: Tx conserved exactly by every scheme; above the layer |T| = 1 to accuracy (the
  // adaptive one) and the direction obeys Snell's law between n = 2.5 and n = 1: Ty = sqrt(1 - Tx^2).
  const double H = 1e-3;
  auto m = std::make_shared<ExponentialMedium>(Vec3(), Vec3(0, 1, 0), 2.5, H);
  const Box box{{-1, 0, -1}, {1, 1, 1}};
  const Seed seed{{-0.5, 0, 0}, {0.3, 1, 0}};
  const double Tx = 2.5 * normalize(seed.direction).x;
  for (IntegratorType type : kIntegrators) {
    for (double step : {1e-4, 0.1}) {
      INFO(integratorName(type) << ", step " << step);
      const RayPath p = traceWith(m, box, type, step, seed, 1e-10);
      REQUIRE(allFinite(p));
      CHECK(p.end.T.x == Approx(Tx).epsilon(1e-14));
      if (type == IntegratorType::Adaptive && step < 0.01) {  // 0.1: see the  case
        CHECK(p.reason == Termination::LeftBox);
        CHECK(p.end.r.y == Approx(1.0));
        CHECK(p.end.T.y == Approx(std::sqrt(1 - Tx * Tx)).epsilon(1e-8));
      }
    }
  }
}

TEST_CASE("steep layer, adaptive started with a step 100x the layer: still within tolerance",
          "[stability][steep]") {
  // KNOWN BUG (probably the one of "a step shortened to keep clear of an invalid index"): the
  // first trial step's stages reach y < 0, where exp(-y/H) overflows (no valid index); the
  // halved step is accepted unchecked and the ray ends going down with |T| = 3 > n.
  auto m = std::make_shared<ExponentialMedium>(Vec3(), Vec3(0, 1, 0), 2.5, 1e-3);
  const Seed seed{{-0.5, 0, 0}, {0.3, 1, 0}};
  const double Tx = 2.5 * normalize(seed.direction).x;
  const RayPath p = traceWith(m, {{-1, 0, -1}, {1, 1, 1}}, IntegratorType::Adaptive, 0.1, seed, 1e-10);
  REQUIRE(allFinite(p));
  CHECK(p.end.r.y == Approx(1.0));
  CHECK(p.end.T.y == Approx(std::sqrt(1 - Tx * Tx)).epsilon(1e-8));
}

// ---------------------------------------------------------------------------------------------
TEST_CASE("degenerate seeds stop cleanly with finite output", "[stability][seeds]") {
  auto m = fiber();
  const Box box = fiberBox();
  struct Bad { Seed seed; Termination expect; };
  const Bad bad[] = {
      {{{0, 0, 0}, {0, 0, 0}}, Termination::InvalidSeed},
      {{{0, 0, 0}, {NAN, 0, 1}}, Termination::InvalidSeed},
      {{{0, 0, 0}, {INFINITY, 0, 0}}, Termination::InvalidSeed},
      {{{NAN, 0, 0}, {0, 0, 1}}, Termination::InvalidSeed},
      {{{5, 0, 0}, {0, 0, 1}}, Termination::InvalidSeed},
      // Finite, non-zero directions whose norm underflows or overflows: the tracer takes them for
      // zero / infinite (a limitation, see the report); they must still stop cleanly.
      {{{0, 0, 0}, {0, 0, 1e-300}}, Termination::InvalidSeed},
      {{{0, 0, 0}, {0, 0, 1e300}}, Termination::InvalidSeed},
      {{{1, 1, 100}, {1, 1, 1}}, Termination::LeftBox},  // on a corner of the box, heading out
      {{{0, 0, -1}, {0, 0, -1}}, Termination::LeftBox},  // on a face, heading out
  };
  for (const Bad& b : bad) {
    for (IntegratorType type : kIntegrators) {
      INFO(integratorName(type) << " from " << b.seed.origin.x << " " << b.seed.origin.y << " "
                                << b.seed.origin.z << " along " << b.seed.direction.x << " "
                                << b.seed.direction.y << " " << b.seed.direction.z);
      const RayPath p = traceWith(m, box, type, 0.05, b.seed, 1e-8, 100000);
      REQUIRE(allFinite(p));
      CHECK(p.reason == b.expect);
      CHECK(!p.r.empty());
    }
  }
}

// ---------------------------------------------------------------------------------------------
TEST_CASE("random rays, edge cases included: no NaN or infinity in any output value",
          "[stability][random]") {
  // The small version of `grin bench stability`'s ten-million-ray run: the same generator.
  const auto grids = stability::randomGrids();
  const auto res = stability::randomRayRun(20000, 7, 0, grids);
  INFO(res.nonFinite << " of " << res.traces << " traces not finite; first at ray "
                     << (res.failures.empty() ? -1 : (long long)res.failures[0].first));
  CHECK(res.traces == 5 * 20000);
  CHECK(res.nonFinite == 0);
}

TEST_CASE("random rays at extreme scales: a step whose state overflows is still recorded",
          "[stability][random]") {
  // KNOWN BUG (tracer.cpp): the tracer validates n and D (the medium's samples) but not the state
  // a step produces. At extreme scales (boxes of 1e+-100, n up to 1e135, allowed by the scene
  // format) a blowing-up step yields T or L = inf (then dir = NaN or 0) and that point is
  // recorded and returned. 19 of 50 million traces of `grin bench stability --seed 1` do this;
  // three of them here (ray, integrator).
  const auto grids = stability::randomGrids();
  const std::pair<std::uint64_t, IntegratorType> cases[] = {
      {474469, IntegratorType::RK4}, {271432, IntegratorType::Adaptive}, {746065, IntegratorType::Euler}};
  for (const auto& [ray, type] : cases) {
    const stability::RandomCase c = stability::randomCase(1, ray, grids);
    TraceSettings s = c.settings;
    s.integrator = type;
    const RayPath p = Tracer(c.medium, c.box, s).trace(c.seed);
    INFO("ray " << ray << ", " << integratorName(type));
    CHECK(allFinite(p));
  }
}
