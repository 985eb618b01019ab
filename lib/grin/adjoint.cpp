#include "grin/adjoint.h"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <cfloat>
#include <chrono>
#include <cmath>
#include <mutex>
#include <stdexcept>

#include "grin/error.h"
#include "grin/geometry/geometry.h"
#include "grin/geometry/optics.h"
#include "grin/integrators.h"
#include "grin/surface.h"
#include "grin/tracer.h"

namespace grin {

void GradientSink::mergeInto(std::vector<double>& total) {
  for (std::size_t b : mTouched) {
    const std::size_t end = std::min(mN, 4 * b + 4);
    for (std::size_t i = 4 * b; i < end; ++i) {
      total[i] += mValue[i];
      mValue[i] = 0;
    }
    mMark[b] = 0;
  }
  mTouched.clear();
}

// ---------------------------------------------------------------------------------------------
// The grid: n = sum w_ijk v_ijk over the kernel's stencil (2^3 trilinear, 4^3 Catmull-Rom), the
// weights products of one-dimensional ones. grad n and the Hessian of n are the same sums with
// the weights' derivatives, so n, D and their derivatives all come from one kernel.

namespace {

/// Weights of one axis at fraction f of the cell (tricubic: the points -1, 0, 1, 2 of the cell,
/// the weights of vdb.cpp's catmullRom).
inline void axisWeights(GridKernel k, double f, GridAxisWeights& a) {
  if (k == GridKernel::Trilinear) {
    a.w[0] = 1 - f; a.w[1] = f;
    a.d[0] = -1; a.d[1] = 1;
    a.dd[0] = 0; a.dd[1] = 0;
    return;
  }
  const double f2 = f * f, f3 = f2 * f;
  a.w[0] = 0.5 * (-f3 + 2 * f2 - f);
  a.w[1] = 0.5 * (3 * f3 - 5 * f2 + 2);
  a.w[2] = 0.5 * (-3 * f3 + 4 * f2 + f);
  a.w[3] = 0.5 * (f3 - f2);
  a.d[0] = 0.5 * (-3 * f2 + 4 * f - 1);
  a.d[1] = 0.5 * (9 * f2 - 10 * f);
  a.d[2] = 0.5 * (-9 * f2 + 8 * f + 1);
  a.d[3] = 0.5 * (3 * f2 - 2 * f);
  a.dd[0] = 0.5 * (-6 * f + 4);
  a.dd[1] = 0.5 * (18 * f - 10);
  a.dd[2] = 0.5 * (-18 * f + 8);
  a.dd[3] = 0.5 * (6 * f - 2);
}

/// std::floor for |v| < 1e9 (the same double): std::floor is a call into libm in this SSE2 build.
GRIN_INLINE double floorNear(double v) {
  const double t = double(int(v));
  return t == v ? v : (t > v ? t - 1 : t);
}

}  // namespace

DiffGrid::DiffGrid(std::vector<double> values, int nx, int ny, int nz, const Vec3& origin, const Vec3& spacing,
                   double background, GridKernel kernel, GridEdge edge, double reference)
    : mV(std::move(values)), mN{nx, ny, nz}, mOrigin(origin), mH(spacing),
      mInvH(1.0 / spacing.x, 1.0 / spacing.y, 1.0 / spacing.z),
      mCubic(spacing.y == spacing.x && spacing.z == spacing.x), mBg(background),
      mRef(std::isnan(reference) ? background : reference), mKernel(kernel), mEdge(edge) {
  if (nx < 1 || ny < 1 || nz < 1) throw Error("gradient grid: at least one point on every axis");
  if (mV.size() != std::size_t(nx) * ny * nz) throw Error("gradient grid: values do not match the dimensions");
  for (int a = 0; a < 3; ++a)
    if (!(spacing[a] > 0) || !std::isfinite(spacing[a]))
      throw Error("gradient grid: spacing must be a number > 0 on every axis");
}

// The edge layer, as indexGridFromDense builds it: the outermost step along z, then y, then x,
// each continuing the two values next to the face (clamp: the edge value); a continued value
// that is not > 0, not finite or beyond the float storage repeats the edge value.
bool DiffGrid::continued(double edge, double inner, double& v) const {
  if (mEdge != GridEdge::Linear) return false;
  v = 2 * edge - inner;
  return v > 0 && std::isfinite(v) && std::fabs(v - mRef) <= double(FLT_MAX);
}

double DiffGrid::layer(int i, int j, int k) const {
  const int c[3] = {i, j, k};
  for (int a = 2; a >= 0; --a) {
    if (c[a] >= 0 && c[a] < mN[a]) continue;
    int e[3] = {i, j, k}, f[3] = {i, j, k};
    e[a] = c[a] < 0 ? 0 : mN[a] - 1;
    f[a] = mN[a] < 2 ? e[a] : (c[a] < 0 ? 1 : mN[a] - 2);
    const double E = layer(e[0], e[1], e[2]);
    double v;
    return continued(E, layer(f[0], f[1], f[2]), v) ? v : E;
  }
  return mV[(std::size_t(k) * mN[1] + j) * mN[0] + i];
}

void DiffGrid::spread(int i, int j, int k, double c, GradientSink& sink) const {
  const int p[3] = {i, j, k};
  for (int a = 2; a >= 0; --a) {
    if (p[a] >= 0 && p[a] < mN[a]) continue;
    int e[3] = {i, j, k}, f[3] = {i, j, k};
    e[a] = p[a] < 0 ? 0 : mN[a] - 1;
    f[a] = mN[a] < 2 ? e[a] : (p[a] < 0 ? 1 : mN[a] - 2);
    double v;
    if (continued(layer(e[0], e[1], e[2]), layer(f[0], f[1], f[2]), v)) {
      spread(e[0], e[1], e[2], 2 * c, sink);
      spread(f[0], f[1], f[2], -c, sink);
    } else {
      spread(e[0], e[1], e[2], c, sink);
    }
    return;
  }
  sink.add((std::size_t(k) * mN[1] + j) * mN[0] + i, c);
}

template <bool Hessian>
GRIN_INLINE bool DiffGrid::kernel(const Vec3& r, Point& p, IndexSample& out) const {
  return mKernel == GridKernel::Trilinear ? kernelOf<Hessian, 2>(r, p, out) : kernelOf<Hessian, 4>(r, p, out);
}

template <bool Hessian, int M>
GRIN_INLINE bool DiffGrid::kernelOf(const Vec3& r, Point& p, IndexSample& out) const {
  const Vec3 q = timesEach(r - mOrigin, mInvH);
  if (!isFinite(q) || !(std::fabs(q.x) < 1e9 && std::fabs(q.y) < 1e9 && std::fabs(q.z) < 1e9)) return false;
  constexpr int first = M == 2 ? 0 : -1;
  const double fx = floorNear(q.x), fy = floorNear(q.y), fz = floorNear(q.z);
  p.c[0] = int(fx) + first;
  p.c[1] = int(fy) + first;
  p.c[2] = int(fz) + first;
  axisWeights(mKernel, q.x - fx, p.w[0]);
  axisWeights(mKernel, q.y - fy, p.w[1]);
  axisWeights(mKernel, q.z - fz, p.w[2]);
  const GridAxisWeights &ax = p.w[0], &ay = p.w[1], &az = p.w[2];
  const bool inside = p.c[0] >= 0 && p.c[1] >= 0 && p.c[2] >= 0 && p.c[0] + M <= mN[0] &&
                      p.c[1] + M <= mN[1] && p.c[2] + M <= mN[2];
  // Separable sums: along x per (k, j) (contiguous rows), along y per k, then along z.
  double n = 0, gx = 0, gy = 0, gz = 0, hxx = 0, hyy = 0, hzz = 0, hxy = 0, hxz = 0, hyz = 0;
  for (int k = 0; k < M; ++k) {
    double a = 0, a_x = 0, a_y = 0, a_xx = 0, a_yy = 0, a_xy = 0;
    for (int j = 0; j < M; ++j) {
      double v[4];
      if (inside) {
        const double* row = mV.data() + (std::size_t(p.c[2] + k) * mN[1] + (p.c[1] + j)) * mN[0] + p.c[0];
        for (int i = 0; i < M; ++i) v[i] = row[i];
      } else {
        for (int i = 0; i < M; ++i) v[i] = at(p.c[0] + i, p.c[1] + j, p.c[2] + k);
      }
      double b = 0, bx = 0, bxx = 0;
      for (int i = 0; i < M; ++i) {
        b += ax.w[i] * v[i];
        bx += ax.d[i] * v[i];
        if (Hessian) bxx += ax.dd[i] * v[i];
      }
      a += ay.w[j] * b;
      a_x += ay.w[j] * bx;
      a_y += ay.d[j] * b;
      if (Hessian) {
        a_xx += ay.w[j] * bxx;
        a_yy += ay.dd[j] * b;
        a_xy += ay.d[j] * bx;
      }
    }
    n += az.w[k] * a;
    gx += az.w[k] * a_x;
    gy += az.w[k] * a_y;
    gz += az.d[k] * a;
    if (Hessian) {
      hxx += az.w[k] * a_xx;
      hyy += az.w[k] * a_yy;
      hzz += az.dd[k] * a;
      hxy += az.w[k] * a_xy;
      hxz += az.d[k] * a_x;
      hyz += az.d[k] * a_y;
    }
  }
  out.n = n;
  out.D = Vec3(gx * (mInvH.x * n), gy * (mInvH.y * n), gz * (mInvH.z * n));
  if (Hessian) {
    p.n = n;
    p.g = Vec3(gx, gy, gz);
    p.H[0] = hxx; p.H[1] = hyy; p.H[2] = hzz; p.H[3] = hxy; p.H[4] = hxz; p.H[5] = hyz;
  }
  return n > 0;
}

bool DiffGrid::eval(const Vec3& r, IndexSample& out) const {
  Point p;
  return kernel<false>(r, p, out);
}

bool DiffGrid::prepare(const Vec3& r, Point& p, IndexSample& out) const { return kernel<true>(r, p, out); }

Vec3 DiffGrid::reverse(const Vec3& r, double aN, const Vec3& aD, GradientSink* sink) const {
  Point p;
  IndexSample S;
  kernel<true>(r, p, S);
  return reverse(p, aN, aD, sink);
}

template <int M>
GRIN_INLINE void DiffGrid::scatter(const Point& p, double an, const Vec3& ag, GradientSink& sink) const {
  const GridAxisWeights &ax = p.w[0], &ay = p.w[1], &az = p.w[2];
  const bool inside = p.c[0] >= 0 && p.c[1] >= 0 && p.c[2] >= 0 && p.c[0] + M <= mN[0] &&
                      p.c[1] + M <= mN[1] && p.c[2] + M <= mN[2];
  // c_ijk = an W + ag . grad W, W = wx wy wz: per row (k, j), c_i = A wx_i + B dx_i.
  // Beyond the block only the edge layer's points carry a gradient (to the values they continue).
  const int lo = mEdge == GridEdge::Background ? 0 : -1, over = mEdge == GridEdge::Background ? 0 : 1;
  for (int k = 0; k < M; ++k) {
    const int kk = p.c[2] + k;
    if (!inside && (kk < lo || kk >= mN[2] + over)) continue;
    const double al = an * az.w[k] + ag.z * az.d[k], be = ag.y * az.w[k], ga = ag.x * az.w[k];
    for (int j = 0; j < M; ++j) {
      const int jj = p.c[1] + j;
      if (!inside && (jj < lo || jj >= mN[1] + over)) continue;
      const double A = al * ay.w[j] + be * ay.d[j], B = ga * ay.w[j];
      const std::size_t row = (std::size_t(kk) * mN[1] + jj) * mN[0];
      if (inside) {
        double c[M];
        for (int i = 0; i < M; ++i) c[i] = A * ax.w[i] + B * ax.d[i];
        sink.addRow(row + std::size_t(p.c[0]), c, M);
        continue;
      }
      for (int i = 0; i < M; ++i) {
        const int ii = p.c[0] + i;
        if (ii < lo || ii >= mN[0] + over) continue;
        const double c = A * ax.w[i] + B * ax.d[i];
        if (inBlock(ii, jj, kk)) sink.add(row + std::size_t(ii), c);
        else spread(ii, jj, kk, c, sink);
      }
    }
  }
}

Vec3 DiffGrid::reverse(const Point& p, double aN, const Vec3& aD, GradientSink* sink) const {
  // D = n grad n: d loss/d n = aN + aD . grad n, d loss/d grad n = n aD. Per stencil value v:
  // dn/dv = W, d grad n/dv = grad W; and d loss/d r = (aN + aD . grad n) grad n + n H aD.
  // World derivatives from index ones: d/dx_a = invH_a d/di_a (so H_ab gets invH_a invH_b).
  const Vec3 g = timesEach(p.g, mInvH);
  const double an = aN + dot(aD, g);
  const double* H = p.H;
  Vec3 ar;
  if (mCubic) {
    const double h = mInvH.x;
    const Vec3 Ha(H[0] * aD.x + H[3] * aD.y + H[4] * aD.z, H[3] * aD.x + H[1] * aD.y + H[5] * aD.z,
                  H[4] * aD.x + H[5] * aD.y + H[2] * aD.z);
    ar = g * an + Ha * (p.n * h * h);
  } else {
    const Vec3 b = timesEach(aD, mInvH);  // aD in index units
    const Vec3 Hb(H[0] * b.x + H[3] * b.y + H[4] * b.z, H[3] * b.x + H[1] * b.y + H[5] * b.z,
                  H[4] * b.x + H[5] * b.y + H[2] * b.z);
    ar = g * an + timesEach(Hb, mInvH) * p.n;
  }
  if (!sink) return ar;
  // d loss / d (grad n per index unit)
  const Vec3 ag(aD.x * (p.n * mInvH.x), aD.y * (p.n * mInvH.y), aD.z * (p.n * mInvH.z));
  if (mKernel == GridKernel::Trilinear) scatter<2>(p, an, ag, *sink);
  else scatter<4>(p, an, ag, *sink);
  return ar;
}

// ---------------------------------------------------------------------------------------------

DiffParabolic::DiffParabolic(double n0, double g, const Vec3& origin, const Vec3& axis)
    : mN0(n0), mG(g), mO(origin), mA(normalize(axis)) {}

Vec3 DiffParabolic::rho(const Vec3& r) const {
  const Vec3 d = r - mO;
  return d - mA * dot(d, mA);
}

bool DiffParabolic::eval(const Vec3& r, IndexSample& out) const {
  const Vec3 q = rho(r);
  const double K = mN0 * mN0 * mG * mG;
  const double n2 = mN0 * mN0 - K * norm2(q);
  if (!(n2 > 0)) return false;
  out.n = std::sqrt(n2);
  out.D = q * (-K);
  return true;
}

Vec3 DiffParabolic::reverse(const Vec3& r, double aN, const Vec3& aD, GradientSink* sink) const {
  // n^2 = n0^2 - K rho^2, K = n0^2 g^2, D = -K rho, rho = P (r - o) with P = I - A A^T.
  const Vec3 q = rho(r);
  const double K = mN0 * mN0 * mG * mG, q2 = norm2(q);
  const double n = std::sqrt(mN0 * mN0 - K * q2);
  const Vec3 Pa = aD - mA * dot(aD, mA);
  const Vec3 ar = q * (-K * aN / n) - Pa * K;
  if (sink) {
    const double dn_dn0 = mN0 * (1 - mG * mG * q2) / n, dn_dg = -mN0 * mN0 * mG * q2 / n;
    const double qa = dot(q, aD);
    sink->add(0, aN * dn_dn0 - 2 * mN0 * mG * mG * qa);
    sink->add(1, aN * dn_dg - 2 * mN0 * mN0 * mG * qa);
  }
  return ar;
}

// ---------------------------------------------------------------------------------------------

DiffPolynomial::DiffPolynomial(const double (&c)[7], const Vec3& origin, const Vec3& axis)
    : mO(origin), mA(normalize(axis)) {
  std::copy(c, c + 7, mC);
}

bool DiffPolynomial::eval(const Vec3& r, IndexSample& out) const {
  // The arithmetic of PolynomialMedium::eval.
  const Vec3 d = r - mO;
  const double z = dot(d, mA);
  const Vec3 rho = d - mA * z;
  const double p = norm2(rho);
  out.n = mC[0] + p * (mC[1] + p * (mC[2] + p * mC[3])) + z * (mC[4] + z * (mC[5] + z * mC[6]));
  if (!(out.n > 0)) return false;
  const double dndp = mC[1] + p * (2.0 * mC[2] + 3.0 * mC[3] * p);
  const double dndz = mC[4] + z * (2.0 * mC[5] + 3.0 * mC[6] * z);
  out.D = (rho * (2.0 * dndp) + mA * dndz) * out.n;
  return true;
}

Vec3 DiffPolynomial::reverse(const Vec3& r, double aN, const Vec3& aD, GradientSink* sink) const {
  // n = f(p, z), p = |rho|^2, rho = P (r - o), z = A . (r - o): grad n = 2 f_p rho + f_z A and
  // H = 2 f_p P + 4 f_pp rho rho^T + f_zz A A^T; d loss/d r = (aN + aD . g) g + n H aD.
  const Vec3 d = r - mO;
  const double z = dot(d, mA);
  const Vec3 rho = d - mA * z;
  const double p = norm2(rho);
  const double n = mC[0] + p * (mC[1] + p * (mC[2] + p * mC[3])) + z * (mC[4] + z * (mC[5] + z * mC[6]));
  const double fp = mC[1] + p * (2.0 * mC[2] + 3.0 * mC[3] * p), fpp = 2.0 * mC[2] + 6.0 * mC[3] * p;
  const double fz = mC[4] + z * (2.0 * mC[5] + 3.0 * mC[6] * z), fzz = 2.0 * mC[5] + 6.0 * mC[6] * z;
  const Vec3 g = rho * (2 * fp) + mA * fz;
  const double an = aN + dot(aD, g);
  const Vec3 Pa = aD - mA * dot(aD, mA);
  const Vec3 Ha = Pa * (2 * fp) + rho * (4 * fpp * dot(rho, aD)) + mA * (fzz * dot(mA, aD));
  if (sink) {
    // n = sum c_i phi_i, phi = (1, p, p^2, p^3, z, z^2, z^3); d loss/d c_i = an phi_i + n aD . grad phi_i.
    const double ra = dot(rho, aD), za = dot(mA, aD);
    const double phi[7] = {1, p, p * p, p * p * p, z, z * z, z * z * z};
    const double gphi[7] = {0, 2 * ra, 4 * p * ra, 6 * p * p * ra, za, 2 * z * za, 3 * z * z * za};
    for (int i = 0; i < 7; ++i) sink->add(std::size_t(i), an * phi[i] + n * gphi[i]);
  }
  return g * an + Ha * n;
}

// ---------------------------------------------------------------------------------------------
// The walk of one ray and its reverse sweep.

namespace {

/// d loss / d (r, T, L, s) of a state.
struct StateAdjoint {
  Vec3 r, T;
  double L = 0, s = 0;
  StateAdjoint operator+(const StateAdjoint& o) const { return {r + o.r, T + o.T, L + o.L, s + o.s}; }
  StateAdjoint operator*(double c) const { return {r * c, T * c, L * c, s * c}; }
};

/// How one unit of a ray's walk went: a full step, or a step landed on a boundary (the box, the
/// maximum propagation: the end) or on a surface (then the surface's optics, or the end).
struct Unit {
  enum Kind { Step, End, Surface, SurfaceEnd } kind = Step;
  double dt = 0;
  int which = -1;     ///< box face 0..5 (axis 2a, -; 2a + 1, +), 6 propagation, 7 surface
  SurfaceHit hit;     ///< the surface met
  double sgn = 1;     ///< the level held at zero is sgn * surfaceLevel (negative before it)
  int other = 0;      ///< the medium on the far side of the surface
  bool cross = false; ///< refracted into `other` (else reflected back)
  bool mirror = false;
  int reason = 0;     ///< SurfaceEnd: the termination code
};

/// A walk's state at the start of a unit, and how that unit went.
struct WalkState {
  RayState st;
  IndexSample S;
  int cur = 0;  ///< the medium it is in
  int ignoreObject = -1;  ///< the object whose surface it starts on
};
struct Saved {
  WalkState x;
  Unit u;
};

template <class M>
class RayWalker {
 public:
  RayWalker(const M& m, const GradientSettings& cfg, std::size_t budget)
      : m_(m), cfg_(cfg), budget_(std::max<std::size_t>(budget, 2)), levels_(8) {
    scale_ = norm(cfg.box.hi - cfg.box.lo);
    ignoreDistance_ = 1e-7 * scale_;
    delta_ = 1e-5 * scale_;
  }

  std::int64_t recomputed = 0;
  std::size_t peakStates = 0;  ///< the most states held at once (the store and every level)

  void notePeak() {
    std::size_t n = store_.size();
    for (const auto& l : levels_) n += l.size();
    peakStates = std::max(peakStates, n);
  }

  // -- media by index: the differentiated one, or homogeneous ------------------------------------
  bool evalM(int c, const Vec3& r, IndexSample& S) const {
    if (c == cfg_.differentiated) return m_.eval(r, S);
    S.n = cfg_.indices[std::size_t(c)];
    S.D = Vec3();
    return true;
  }
  Vec3 reverseM(int c, const Vec3& r, double aN, const Vec3& aD, GradientSink* sink) const {
    if (c != cfg_.differentiated) return Vec3();
    return m_.reverse(r, aN, aD, sink);
  }

  StepResult step(const WalkState& x, double h) const {
    StepResult out;
    const int c = x.cur;
    auto f = [this, c](const Vec3& r, IndexSample& S) { return evalM(c, r, S); };
    stepSharmaInto(f, x.st, x.S, h, out);
    if (out.valid && !(isFinite(out.end.r) && isFinite(out.end.T))) out.valid = false;
    return out;
  }

  /// The reverse of one Sharma step from x over h: the adjoint `a` of its end state gives the
  /// adjoint of its start state (returned), of its start sample (aN0, aD0, left to the caller, as
  /// that sample is the previous unit's end) and of h (added to aH). Parameter contributions of
  /// the two inner stages go to `sink` (null: none, a dry run).
  StateAdjoint reverseStep(const WalkState& x, double h, const StateAdjoint& a, double& aN0, Vec3& aD0,
                           double& aH, GradientSink* sink) const {
    const RayState& s0 = x.st;
    const IndexSample& S0 = x.S;
    const bool diff = x.cur == cfg_.differentiated;
    const Vec3 A = S0.D * h;
    const Vec3 p2 = s0.r + s0.T * (0.5 * h) + A * (0.125 * h);
    IndexSample S2, S3;
    typename M::Point P2, P3;
    if (diff) m_.prepare(p2, P2, S2);
    else evalM(x.cur, p2, S2);
    const Vec3 B = S2.D * h;
    const Vec3 p3 = s0.r + s0.T * h + B * (0.5 * h);
    if (diff) m_.prepare(p3, P3, S3);
    else evalM(x.cur, p3, S3);
    StateAdjoint o;
    o.L = a.L;
    o.s = a.s;
    // r' = r + (T + (A + 2B)/6) h; T' = T + (A + 4B + C)/6;
    // L' = L + h/6 (n0^2 + 4 n2^2 + n3^2); s' = s + h/6 (n0 + 4 n2 + n3).
    o.r = a.r;
    o.T = a.T + a.r * h;
    Vec3 aA = a.r * (h / 6.0) + a.T * (1.0 / 6.0);
    Vec3 aB = a.r * (h / 3.0) + a.T * (4.0 / 6.0);
    const Vec3 aC = a.T * (1.0 / 6.0);
    const double w = h / 6.0;
    aN0 = a.L * w * 2 * S0.n + a.s * w;
    const double aN2 = a.L * w * 8 * S2.n + a.s * w * 4;
    const double aN3 = a.L * w * 2 * S3.n + a.s * w;
    aH += dot(a.r, s0.T + (A + 2.0 * B) * (1.0 / 6.0)) +
          a.L * (S0.n * S0.n + 4.0 * S2.n * S2.n + S3.n * S3.n) / 6.0 + a.s * (S0.n + 4.0 * S2.n + S3.n) / 6.0;
    // C = D3 h
    aH += dot(aC, S3.D);
    const Vec3 ap3 = diff ? m_.reverse(P3, aN3, aC * h, sink) : Vec3();
    // p3 = r + T h + B h / 2
    o.r += ap3;
    o.T += ap3 * h;
    aB += ap3 * (0.5 * h);
    aH += dot(ap3, s0.T + B * 0.5);
    // B = D2 h
    aH += dot(aB, S2.D);
    const Vec3 ap2 = diff ? m_.reverse(P2, aN2, aB * h, sink) : Vec3();
    // p2 = r + T h / 2 + A h / 8
    o.r += ap2;
    o.T += ap2 * (0.5 * h);
    aA += ap2 * (0.125 * h);
    aH += dot(ap2, s0.T * 0.5 + A * 0.125);
    // A = D0 h
    aH += dot(aA, S0.D);
    aD0 = aA * h;
    return o;
  }

  // -- boundaries ---------------------------------------------------------------------------------
  double levelOf(const RayState& e, const Unit& u) const {
    if (u.which == 7) return u.sgn * cfg_.geometry->surfaceLevel(u.hit, e.r);
    if (u.which == 6) return e.s - cfg_.maxPropagation;
    const int a = u.which / 2;
    return (u.which & 1) ? e.r[a] - cfg_.box.hi[a] : cfg_.box.lo[a] - e.r[a];
  }

  /// d level / d r of a surface at p (central differences of the signed distance).
  Vec3 levelGrad(const SurfaceHit& hit, const Vec3& p) const {
    Vec3 g;
    for (int i = 0; i < 3; ++i) {
      Vec3 a = p, b = p;
      a[i] += delta_;
      b[i] -= delta_;
      g[i] = (cfg_.geometry->surfaceLevel(hit, a) - cfg_.geometry->surfaceLevel(hit, b)) / (2 * delta_);
    }
    return g;
  }
  Vec3 unitNormal(const SurfaceHit& hit, const Vec3& p) const { return normalize(levelGrad(hit, p)); }

  /// dt in (0, hi] where the level of `u` is met, to the last bits (Illinois on the step); the
  /// level is < 0 at the start and > 0 at hi (gHi).
  double land(const WalkState& x, double hi, const StepResult& rHi, double gHi, const Unit& u,
              StepResult& out) const {
    double a = 0, b = hi, ga = levelOf(x.st, u), gb = gHi;
    out = rHi;
    if (!(ga < 0)) {
      out = StepResult{};
      out.end = x.st;
      out.endSample = x.S;
      return 0;
    }
    int side = 0;
    for (int it = 0; it < 200; ++it) {
      double m = b - gb * (b - a) / (gb - ga);
      if (!(m > a && m < b)) m = 0.5 * (a + b);
      const StepResult rm = step(x, m);
      const double gm = rm.valid ? levelOf(rm.end, u) : INFINITY;
      if (gm == 0) { out = rm; return m; }
      if (gm > 0) {
        b = m; gb = gm; out = rm;
        if (side == 1) ga *= 0.5;
        side = 1;
      } else {
        a = m; ga = gm;
        if (side == -1) gb *= 0.5;
        side = -1;
      }
      if (!(b - a > 4e-16 * b)) break;
    }
    return b;
  }

  /// Snell's law (or reflection) at the landed state e for unit u: the new unit direction.
  Vec3 optics(const Unit& u, const RayState& e, int from, double& n1, double& n2) const {
    const Vec3 d = e.T / norm(e.T);
    const Vec3 N = unitNormal(u.hit, e.r);
    const bool entering = dot(d, N) < 0;
    const Vec3 nf = entering ? N : -N;
    IndexSample a, b;
    evalM(from, e.r, a);
    evalM(u.other, e.r, b);
    n1 = a.n;
    n2 = b.n;
    if (u.mirror || !u.cross) return reflect(d, nf);
    const FresnelResult fr = fresnel(-dot(d, nf), n1, n2);
    return refract(d, nf, n1, n2, fr.cosT);
  }

  /// One unit from x: the step, shortened onto the first boundary or surface it meets.
  /// Returns false where the ray meets no valid index.
  bool advance(const WalkState& x, Unit& u, WalkState& next) const {
    const double h = h_;
    const StepResult res = step(x, h);
    if (!res.valid) return false;
    u = Unit{};
    double best = INFINITY;
    StepResult bestRes;
    auto consider = [&](Unit cand, double hi, const StepResult& rHi) {
      const double gHi = levelOf(rHi.end, cand);
      if (!(gHi > 0)) return;
      StepResult r;
      const double dt = land(x, hi, rHi, gHi, cand, r);
      if (dt < best) { best = dt; bestRes = r; u = cand; }
    };
    // Inside the box and short of the maximum propagation (the usual step): no end to land on.
    const bool beyond = !cfg_.box.contains(res.end.r) || res.end.s > cfg_.maxPropagation;
    for (int w = 0; w < 7 && beyond; ++w) {
      if (w == 6 && !std::isfinite(cfg_.maxPropagation)) continue;
      Unit c;
      c.kind = Unit::End;
      c.which = w;
      consider(c, h, res);
    }
    if (cfg_.geometry) {
      SurfaceHit hit;
      if (cfg_.geometry->intersect(x.st.r, res.end.r, hit, StartSurface{x.ignoreObject, ignoreDistance_})) {
        Unit c;
        c.kind = Unit::Surface;
        c.which = 7;
        c.hit = hit;
        c.sgn = cfg_.geometry->surfaceLevel(hit, x.st.r) < 0 ? 1.0 : -1.0;
        // The chord crosses at fraction hit.u: a step a little past it brackets the crossing
        // (the whole step when it ends beyond the surface).
        if (levelOf(res.end, c) > 0) {
          consider(c, h, res);
        } else {
          const double hi = std::min(1.0, hit.u * 1.01 + 1e-6) * h;
          const StepResult rHi = step(x, hi);
          if (rHi.valid) consider(c, hi, rHi);
        }
      }
    }
    if (u.which < 0) {
      next = {res.end, res.endSample, x.cur, -1};
      return true;
    }
    u.dt = best;
    next = {bestRes.end, bestRes.endSample, x.cur, x.ignoreObject};
    if (u.kind != Unit::Surface) return true;
    // The surface: the object's optics, the branch chosen here and held in the reverse sweep.
    const SceneObject& ob = cfg_.geometry->objects()[std::size_t(u.hit.object)];
    const Vec3 d = next.st.T / norm(next.st.T);
    const Vec3 N = unitNormal(u.hit, next.st.r);
    const bool entering = dot(d, N) < 0;
    u.other = entering ? ob.insideMedium : ob.outsideMedium;
    next.ignoreObject = u.hit.object;
    // The surface's branches (surfaceBranches) and the tracer's rule: the one of more energy.
    // (The directions are `optics`' own, which the reverse sweep differentiates.)
    SurfaceInteraction at;
    at.object = &ob;
    at.direction = d;
    at.normal = entering ? N : -N;
    if (ob.kind == SurfaceKind::Dielectric) {
      IndexSample a, b;
      evalM(x.cur, next.st.r, a);
      evalM(u.other, next.st.r, b);
      at.n1 = a.n;
      at.n2 = b.n;
      at.fresnel = fresnel(-dot(d, at.normal), a.n, b.n);
    }
    const SurfaceBranches branches = surfaceBranches(at);
    const SurfaceDecision taken = branches.larger();
    if (taken.action == SurfaceAction::Stop) {
      u.kind = Unit::SurfaceEnd;
      u.reason = static_cast<int>(taken.reason);
      return true;
    }
    u.mirror = ob.kind == SurfaceKind::Mirror;
    if (u.mirror) u.other = x.cur;
    u.cross = taken.action == SurfaceAction::Transmit;
    double n1, n2;
    const Vec3 dNew = optics(u, next.st, x.cur, n1, n2);
    const int to = u.cross ? u.other : x.cur;
    if (!evalM(to, next.st.r, next.S)) return false;
    next.st.T = dNew * next.S.n;
    next.cur = to;
    return true;
  }

  /// The reverse of the optics at the landed state e: from the adjoint after the event (of r,
  /// T_out, L, s) to the one before it (of r, T_in, L, s).
  StateAdjoint reverseOptics(const Unit& u, const RayState& e, int from, const StateAdjoint& a,
                             GradientSink* sink) const {
    const double tn = norm(e.T);
    const Vec3 d = e.T / tn;
    const Vec3 N = unitNormal(u.hit, e.r);
    const bool entering = dot(d, N) < 0;
    const double sg = entering ? 1.0 : -1.0;
    const Vec3 nf = N * sg;
    double n1, n2;
    const Vec3 dNew = optics(u, e, from, n1, n2);
    const int to = u.cross ? u.other : from;
    const double nNew = u.cross ? n2 : n1;
    // T_out = nNew dNew
    const Vec3 aU = a.T * nNew;
    const double aNNew = dot(dNew, a.T);
    Vec3 aD, aNf;
    double aN1 = 0, aN2 = 0;
    if (u.mirror || !u.cross) {
      // dNew = d - 2 (d . nf) nf
      const double dn = dot(d, nf), an = dot(aU, nf);
      aD = aU - nf * (2 * an);
      aNf = (aU * dn + d * an) * -2.0;
    } else {
      // v = e d + (e c - cT) nf, c = -d . nf, cT = sqrt(1 - e^2 (1 - c^2)), e = n1 / n2; dNew = v / |v|.
      const double e_ = n1 / n2, c = -dot(d, nf);
      const double k = 1 - e_ * e_ * (1 - c * c), cT = std::sqrt(k);
      const double s = e_ * c - cT;
      const Vec3 v = d * e_ + nf * s;
      const double vl = norm(v);
      const Vec3 uu = v / vl;
      const Vec3 aV = (aU - uu * dot(uu, aU)) / vl;
      aD = aV * e_;
      aNf = aV * s;
      const double aS = dot(aV, nf);
      double aE = dot(aV, d) + aS * c;
      double aC = aS * e_;
      const double aCT = -aS;
      const double aK = aCT / (2 * cT);
      aE += aK * (-2 * e_ * (1 - c * c));
      aC += aK * (2 * e_ * e_ * c);
      aD += nf * -aC;
      aNf += d * -aC;
      aN1 = aE / n2;
      aN2 = -aE * n1 / (n2 * n2);
    }
    if (u.cross) aN2 += aNNew;
    else aN1 += aNNew;
    StateAdjoint o;
    o.L = a.L;
    o.s = a.s;
    o.T = (aD - d * dot(d, aD)) / tn;
    o.r = a.r;
    // nf = sg N(r): the normal's Jacobian by central differences.
    const Vec3 aN = aNf * sg;
    for (int i = 0; i < 3; ++i) {
      Vec3 p = e.r, q = e.r;
      p[i] += delta_;
      q[i] -= delta_;
      o.r[i] += dot(aN, unitNormal(u.hit, p) - unitNormal(u.hit, q)) / (2 * delta_);
    }
    o.r += reverseM(from, e.r, aN1, Vec3(), sink);
    o.r += reverseM(u.other, e.r, aN2, Vec3(), sink);
    (void)to;
    return o;
  }

  /// The reverse of a landed step: the landing dt solves level(step(x, dt)) = 0; with G the
  /// level's gradient in the end state, d loss / d x = (a + lambda G) d step / d x,
  /// lambda = -(a . step_dt) / (G . step_dt).
  StateAdjoint reverseLanding(const WalkState& x, const Unit& u, const RayState& e, StateAdjoint a,
                              double& aN0, Vec3& aD0, GradientSink* sink) const {
    StateAdjoint G;
    if (u.which == 7) G.r = levelGrad(u.hit, e.r) * u.sgn;
    else if (u.which == 6) G.s = 1;
    else G.r[u.which / 2] = (u.which & 1) ? 1.0 : -1.0;
    double n_, h1 = 0, h2 = 0, hDead = 0;
    Vec3 d_;
    reverseStep(x, u.dt, a, n_, d_, h1, nullptr);
    reverseStep(x, u.dt, G, n_, d_, h2, nullptr);
    const double lambda = h2 != 0 ? -h1 / h2 : 0.0;
    return reverseStep(x, u.dt, a + G * lambda, aN0, aD0, hDead, sink);
  }

  /// The reverse of one unit (Saved s): from the adjoint of the state after it to the one before
  /// it; (aN0, aD0) belong to the unit's start sample.
  StateAdjoint reverseUnit(const Saved& sv, const StateAdjoint& a, double& aN0, Vec3& aD0, double& aH,
                           GradientSink* sink) const {
    aN0 = 0;
    aD0 = Vec3();
    if (sv.u.kind == Unit::Step) return reverseStep(sv.x, h_, a, aN0, aD0, aH, sink);
    if (!(sv.u.dt > 0)) return a;  // landed where it started: the seed on the box, heading out
    const StepResult landed = step(sv.x, sv.u.dt);
    StateAdjoint b = a;
    if (sv.u.kind == Unit::Surface) b = reverseOptics(sv.u, landed.end, sv.x.cur, a, sink);
    return reverseLanding(sv.x, sv.u, landed.end, b, aN0, aD0, sink);
  }

  // -- the walk -----------------------------------------------------------------------------------

  /// The ray from its seed; with `keep`, the states for the reverse sweep.
  GradientRayEnd forward(const GradientRay& ray, bool keep) {
    GradientRayEnd e;
    store_.clear();
    stride_ = 1;
    haveLast_ = false;
    units_ = 0;
    const double dlen = norm(ray.direction);
    e.r = ray.origin;
    e.direction = dlen > 0 ? ray.direction / dlen : Vec3();
    if (!isFinite(ray.origin) || !cfg_.box.contains(ray.origin) || !(dlen > 0) || !std::isfinite(dlen)) {
      e.reason = 2;
      return e;
    }
    dir_ = ray.direction / dlen;
    WalkState x;
    x.cur = cfg_.geometry ? cfg_.geometry->mediumAt(ray.origin, cfg_.ambient) : cfg_.ambient;
    x.st.r = ray.origin;
    if (!evalM(x.cur, x.st.r, x.S)) { e.reason = 3; return e; }
    x.st.T = ray.direction * (x.S.n / dlen);
    n0_ = x.S.n;
    h_ = cfg_.step / x.S.n;
    seed_ = x;
    std::int64_t k = 0;
    int reason = 5;
    for (;; ++k) {
      if (k >= cfg_.maxSteps) break;
      Unit u;
      WalkState next;
      if (!advance(x, u, next)) { e.reason = 3; e.steps = k; return e; }
      if (u.kind == Unit::Surface) ++e.surfaceEvents;
      if (u.kind == Unit::End || u.kind == Unit::SurfaceEnd) {
        last_ = {x, u};
        haveLast_ = true;
        reason = u.kind == Unit::SurfaceEnd ? u.reason : (u.which == 6 ? 4 : 1);
        x = next;
        ++k;
        break;
      }
      if (keep) save(k, {x, u});
      x = next;
    }
    units_ = haveLast_ ? k - 1 : k;
    e.r = x.st.r;
    const double tn = norm(x.st.T);
    e.direction = tn > 0 ? x.st.T / tn : Vec3();
    e.L = x.st.L;
    e.s = x.st.s;
    e.steps = k;
    e.reason = reason;
    e.valid = true;
    endT_ = x.st.T;
    return e;
  }

  /// The reverse sweep after forward(ray, true): adds d loss / d parameters into sink.
  void reverse(const RayLossWeights& wgt, GradientSink& sink) {
    StateAdjoint a;
    a.r = wgt.endPoint;
    const double tn = norm(endT_);
    const Vec3 u = endT_ / tn;
    a.T = (wgt.endDirection - u * dot(u, wgt.endDirection)) / tn;
    a.L = wgt.opticalPath;
    double aH = 0, aN0 = 0;
    Vec3 aD0;
    const std::int64_t K = units_;
    if (haveLast_) {
      a = reverseUnit(last_, a, aN0, aD0, aH, &sink);
      if (K > 0) a.r += reverseM(last_.x.cur, last_.x.st.r, aN0, aD0, &sink);
    }
    if (K > 0) {
      const std::int64_t stride = stride_;
      for (std::int64_t c = std::int64_t(store_.size()) - 1; c >= 0; --c) {
        const std::int64_t k0 = c * stride, len = std::min(stride, K - k0);
        if (len <= 0) continue;
        reverseRange(0, store_[std::size_t(c)], len, k0 == 0, a, aH, aN0, aD0, sink);
      }
    }
    // The seed: T0 = n0 u0 and h = step / n0 depend on n at the seed, as does unit 0's sample.
    aN0 += dot(a.T, dir_) - aH * cfg_.step / (n0_ * n0_);
    reverseM(seed_.cur, seed_.st.r, aN0, aD0, &sink);
  }

 private:
  void save(std::int64_t k, const Saved& s) {
    if (k % stride_ != 0) return;
    store_.push_back(s);
    notePeak();
    if (store_.size() >= budget_) {
      std::size_t j = 0;
      for (std::size_t i = 0; i < store_.size(); i += 2) store_[j++] = store_[i];
      store_.resize(j);
      stride_ *= 2;
    }
  }

  /// Reverses the `len` units from `start` (recomputing them; recursively in segments when they
  /// are more than the store holds). The adjoint of the start sample of the range's first unit is
  /// applied unless `first` (the seed's: the caller combines it).
  void reverseRange(std::size_t level, const Saved& start, std::int64_t len, bool first, StateAdjoint& a,
                    double& aH, double& aN0, Vec3& aD0, GradientSink& sink) {
    if (levels_.size() <= level) levels_.resize(level + 1);
    const std::int64_t cap = std::int64_t(budget_);
    const std::int64_t sub = len <= cap ? 1 : (len + cap - 1) / cap;
    std::vector<Saved>& buf = levels_[level];
    buf.clear();
    WalkState x = start.x;
    if (len == 1) buf.push_back(start);  // kept whole by the forward pass: nothing to recompute
    for (std::int64_t i = 0; i < len && len > 1; ++i) {
      Unit u;
      WalkState next;
      advance(x, u, next);  // deterministic: the unit the forward pass took
      ++recomputed;
      if (i % sub == 0) buf.push_back({x, u});
      x = next;
    }
    notePeak();
    if (sub == 1) {
      for (std::int64_t i = len - 1; i >= 0; --i) {
        const Saved& s = levels_[level][std::size_t(i)];
        a = reverseUnit(s, a, aN0, aD0, aH, &sink);
        if (i > 0 || !first) a.r += reverseM(s.x.cur, s.x.st.r, aN0, aD0, &sink);
      }
      return;
    }
    for (std::int64_t c = std::int64_t(levels_[level].size()) - 1; c >= 0; --c) {
      const Saved s = levels_[level][std::size_t(c)];
      const std::int64_t k0 = c * sub, n = std::min(sub, len - k0);
      reverseRange(level + 1, s, n, first && k0 == 0, a, aH, aN0, aD0, sink);
    }
  }

  const M& m_;
  const GradientSettings& cfg_;
  std::size_t budget_;
  std::vector<Saved> store_;
  std::vector<std::vector<Saved>> levels_;
  std::int64_t stride_ = 1, units_ = 0;
  WalkState seed_;
  Saved last_;
  bool haveLast_ = false;
  double n0_ = 1, h_ = 0, scale_ = 1, ignoreDistance_ = 0, delta_ = 0;
  Vec3 dir_, endT_;
};

int arenaThreads(int threads) {
  return threads > 0 ? threads : tbb::this_task_arena::max_concurrency();
}

}  // namespace

std::vector<GradientRayEnd> traceForward(const DiffMedium& m, const GradientSettings& s,
                                         const std::vector<GradientRay>& rays) {
  return traceGradient(m, s, rays, {}).ends;
}

namespace {

template <class Med>
GradientResult traceWith(const Med& m, const GradientSettings& s, const std::vector<GradientRay>& rays,
                         const std::vector<RayLossWeights>& weights, const RaySeedFn* seedOf,
                         std::size_t stateBudget) {
  const auto t0 = std::chrono::steady_clock::now();
  if (!(s.step > 0) || !std::isfinite(s.step)) throw Error("trace_gradient: step must be a number > 0");
  // The adjoint differentiates the optics of a triangle's own plane: a smooth mesh refracts with
  // interpolated normals, another forward model.
  if (s.geometry)
    for (const SceneObject& o : s.geometry->objects())
      if (o.isMesh && !o.mesh.cornerNormals.empty())
        throw Error("trace_gradient: object \"" + o.name + "\" is a smooth mesh (\"smooth\": true), whose "
                    "interpolated normals have no adjoint; trace it with flat triangles");
  const bool reverse = !weights.empty() || seedOf;
  if (!seedOf && reverse && weights.size() != rays.size())
    throw Error("trace_gradient: " + std::to_string(weights.size()) + " loss weights for " +
                std::to_string(rays.size()) + " rays");
  GradientResult out;
  out.ends.resize(rays.size());
  if (seedOf) out.rayLoss.assign(rays.size(), 0.0);
  out.gradient.assign(m.parameterCount(), 0.0);
  const std::size_t chunks = (rays.size() + kGradientChunk - 1) / kGradientChunk;
  // Chunks in flight at once: a fixed number (not the thread count), each with its own buffer
  // (9 bytes a parameter): 16, fewer for large grids so that the buffers stay within about
  // 512 MB, but never fewer than 4 (a 256^3 grid: 4 buffers of 151 MB).
  const double bytes = 9.0 * double(std::max<std::size_t>(m.parameterCount(), 1));
  const std::size_t wave = std::size_t(std::clamp(512e6 / bytes, 4.0, 16.0));
  std::vector<GradientSink> sinks;
  if (reverse)
    for (std::size_t i = 0; i < std::min(wave, chunks); ++i) sinks.emplace_back(m.parameterCount());
  std::vector<std::int64_t> steps(chunks, 0), recomputed(chunks, 0);
  std::vector<std::size_t> peak(chunks, 0);
  // Progress: the rays done so far (never falling: read under the lock); a throwing callback
  // sets `stop`.
  std::atomic<std::size_t> done{0};
  std::atomic<bool> stop{false};
  std::mutex progressMutex;
  auto report = [&] {
    std::lock_guard<std::mutex> lock(progressMutex);
    try {
      s.progress(done.load(), rays.size());
    } catch (...) {
      stop.store(true, std::memory_order_relaxed);
      throw;
    }
  };
  auto beatDue = [] {
    thread_local std::chrono::steady_clock::time_point last{};
    const auto now = std::chrono::steady_clock::now();
    if (now - last < std::chrono::milliseconds(100)) return false;
    last = now;
    return true;
  };
  tbb::task_arena arena(arenaThreads(s.threads));
  for (std::size_t w0 = 0; w0 < chunks; w0 += wave) {
    const std::size_t w1 = std::min(chunks, w0 + wave);
    arena.execute([&] {
      tbb::parallel_for(std::size_t(w0), w1, [&](std::size_t c) {
        RayWalker<Med> walker(m, s, stateBudget);
        const std::size_t a = c * kGradientChunk, b = std::min(rays.size(), a + kGradientChunk);
        for (std::size_t i = a; i < b; ++i) {
          // TBB lets the other threads finish the chunks they hold: they stop here instead.
          if (stop.load(std::memory_order_relaxed)) return;
          if (s.progress && beatDue()) report();
          out.ends[i] = walker.forward(rays[i], reverse);
          steps[c] += out.ends[i].steps;
          if (reverse && out.ends[i].valid) {
            if (seedOf) {
              RayLossWeights seeds;
              out.rayLoss[i] = (*seedOf)(i, out.ends[i], seeds);
              walker.reverse(seeds, sinks[c - w0]);
            } else {
              walker.reverse(weights[i], sinks[c - w0]);
            }
          }
          done.fetch_add(1, std::memory_order_relaxed);
        }
        recomputed[c] = walker.recomputed;
        peak[c] = walker.peakStates;
      });
    });
    if (reverse)
      for (std::size_t c = w0; c < w1; ++c) sinks[c - w0].mergeInto(out.gradient);
    if (s.progress) report();
  }
  for (std::size_t c = 0; c < chunks; ++c) {
    out.steps += steps[c];
    out.recomputedSteps += recomputed[c];
    out.peakStates = std::max(out.peakStates, peak[c]);
  }
  out.stateBytes = sizeof(Saved);
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

template <class... Args>
GradientResult traceAny(const DiffMedium& m, Args&&... args) {
  if (auto* g = dynamic_cast<const DiffGrid*>(&m)) return traceWith(*g, args...);
  if (auto* f = dynamic_cast<const DiffParabolic*>(&m)) return traceWith(*f, args...);
  if (auto* q = dynamic_cast<const DiffPolynomial*>(&m)) return traceWith(*q, args...);
  throw Error("trace_gradient: no adjoint for this medium");
}

}  // namespace

GradientResult traceGradient(const DiffMedium& m, const GradientSettings& s,
                             const std::vector<GradientRay>& rays,
                             const std::vector<RayLossWeights>& weights, std::size_t stateBudget) {
  return traceAny(m, s, rays, weights, static_cast<const RaySeedFn*>(nullptr), stateBudget);
}

GradientResult traceGradientSeeded(const DiffMedium& m, const GradientSettings& s,
                                   const std::vector<GradientRay>& rays, const RaySeedFn& seedOf,
                                   std::size_t stateBudget) {
  if (!seedOf) throw Error("trace_gradient: no seed function");
  return traceAny(m, s, rays, std::vector<RayLossWeights>{}, &seedOf, stateBudget);
}

double ExitMisfit::operator()(std::size_t ray, const GradientRayEnd& end, RayLossWeights& seeds) const {
  const Ray& q = rays.at(ray);
  const Vec3& e = end.direction;
  const double r1 = dot(q.a1, e) - q.m1, r2 = dot(q.a2, e) - q.m2;
  double loss = q.w * (r1 * r1 + r2 * r2);
  seeds.endPoint = {0, 0, 0};
  seeds.endDirection = (2 * q.w * r1) * q.a1 + (2 * q.w * r2) * q.a2;
  seeds.opticalPath = 0;
  if (q.wL != 0) {
    const double cosine = dot(q.d0, e);
    const double rest = q.plane - dot(q.d0, end.r - q.o0);
    const double r = end.L + n0 * rest / cosine - n0 * q.plane - q.opd;
    loss += q.wL * r * r;
    const double gL = 2 * q.wL * r;
    seeds.opticalPath = gL;
    seeds.endPoint = (-gL * n0 / cosine) * q.d0;
    seeds.endDirection += (-gL * n0 * rest / (cosine * cosine)) * q.d0;
  }
  return loss;
}

}  // namespace grin
