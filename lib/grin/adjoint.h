/// @file adjoint.h
/// @brief Exact gradients of ray end states with respect to a medium's values (the discrete adjoint).
///
/// A scalar loss of each ray's end point, end direction and optical path is differentiated with
/// respect to every value a medium is made of (the voxels of a grid, the parameters of an analytic
/// profile). What is differentiated is the discrete scheme itself, step for step: the same
/// interpolation kernel (trilinear or Catmull-Rom tricubic, as lib/grin/media/vdb.cpp), the same
/// fixed Sharma steps (dt = step / n at the seed, constant in t), and the last step's landing on
/// the box or on the maximum propagation with the landing held on that boundary (the implicit
/// derivative of the landing dt). The gradient therefore equals central finite differences of
/// the same forward computation to rounding (docs/inverse.md, "Gradients").
///
/// Memory: the reverse sweep needs the ray's states in reverse order. Fixed steps of Sharma's
/// scheme are not time-reversible in floating point, so integrating backwards would give a
/// slightly different path and gradients that differ from finite differences. Instead each ray
/// keeps at most kStateBudget states: a ray of up to that many steps keeps them all; a longer one
/// keeps every k-th (thinned by two each time the store fills) and recomputes each segment from
/// its checkpoint, recursively, in the same fixed store. Memory per ray in flight is a constant,
/// whatever the number of steps; the price is one more forward computation of the long rays.
///
/// Determinism: rays are cut into fixed chunks; a chunk's rays add their gradients, in ray order,
/// into the chunk's buffer, and the buffers are added into the result in chunk order. The
/// partition does not depend on the thread count, so neither does any bit of the result.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "grin/media/dense.h"
#include "grin/medium.h"
#include "grin/vec3.h"

namespace grin {

/// Adds d loss / d parameter contributions; remembers which blocks of 4 entries it touched, so
/// that a chunk's buffer is merged and cleared in time proportional to what its rays reached.
class GradientSink {
 public:
  explicit GradientSink(std::size_t n = 0) : mValue(n + 4, 0.0), mMark(n / 4 + 1, 0), mN(n) {}
  void add(std::size_t i, double v) {
    touch(i >> 2);
    mValue[i] += v;
  }
  /// v[0 .. m) added to entries i0 .. i0 + m - 1 (m <= 4).
  void addRow(std::size_t i0, const double* v, int m) {
    touch(i0 >> 2);
    touch((i0 + std::size_t(m) - 1) >> 2);
    for (int k = 0; k < m; ++k) mValue[i0 + std::size_t(k)] += v[k];
  }
  /// total[i] += this[i] for every touched i (blocks in the order first touched), then clears.
  void mergeInto(std::vector<double>& total);
  std::size_t size() const { return mN; }

 private:
  void touch(std::size_t b) {
    if (!mMark[b]) {
      mMark[b] = 1;
      mTouched.push_back(b);
    }
  }
  std::vector<double> mValue;
  std::vector<std::uint8_t> mMark;
  std::vector<std::size_t> mTouched;
  std::size_t mN;
};

/// A medium whose n and D = n grad n are differentiable in position and in its parameters.
class DiffMedium {
 public:
  virtual ~DiffMedium() = default;
  /// Number of parameters (the gradient's length).
  virtual std::size_t parameterCount() const = 0;
  /// n and D at r; false where there is no valid index.
  virtual bool eval(const Vec3& r, IndexSample& out) const = 0;
  /// The reverse of eval at r: with a_n = d loss / d n and a_D = d loss / d D at that point,
  /// returns d loss / d r and adds d loss / d parameter into `sink` (when not null).
  virtual Vec3 reverse(const Vec3& r, double aN, const Vec3& aD, GradientSink* sink) const = 0;
  /// Names of the parameters (analytic media), empty for grids.
  virtual std::vector<std::string> parameterNames() const { return {}; }
};

enum class GridKernel { Trilinear, Tricubic };

/// One axis of a grid kernel at a point: the weights of its 2 or 4 stencil points and their first
/// and second derivatives (per index unit).
struct GridAxisWeights {
  double w[4], d[4], dd[4];
};

/// n on a dense block of points: values[(k * ny + j) * nx + i] at origin + (i dx, j dy, k dz);
/// the kernels of VdbMedium (vdb.h) in double. Beyond the faces it reads what indexGridFromDense
/// (media/dense.h) stores for `edge`: one layer of voxels continued from the block by the same
/// recursion and guard (`reference`: the grid's, NaN for the background, as there), then
/// `background`. The parameters are the block's values of n; a layer voxel's gradient goes to
/// the block values it is made from (the transpose of the continuation).
class DiffGrid final : public DiffMedium {
 public:
  DiffGrid(std::vector<double> values, int nx, int ny, int nz, const Vec3& origin, const Vec3& spacing,
           double background, GridKernel kernel, GridEdge edge = GridEdge::Background,
           double reference = NAN);
  /// The same with cubic voxels of edge `spacing`.
  DiffGrid(std::vector<double> values, int nx, int ny, int nz, const Vec3& origin, double spacing,
           double background, GridKernel kernel, GridEdge edge = GridEdge::Background,
           double reference = NAN)
      : DiffGrid(std::move(values), nx, ny, nz, origin, Vec3(spacing, spacing, spacing), background, kernel,
                 edge, reference) {}
  std::size_t parameterCount() const override { return mV.size(); }
  bool eval(const Vec3& r, IndexSample& out) const override;
  Vec3 reverse(const Vec3& r, double aN, const Vec3& aD, GradientSink* sink) const override;
  const std::vector<double>& values() const { return mV; }
  std::vector<double>& values() { return mV; }

  /// An evaluation kept for its reverse: the stencil's first point, the weights, n, grad n (per
  /// index unit) and the Hessian of n (xx yy zz xy xz yz, per index unit squared).
  struct Point {
    int c[3];
    GridAxisWeights w[3];
    double n;
    Vec3 g;
    double H[6];
  };
  /// eval (the same bits of n and D) keeping what the reverse needs.
  bool prepare(const Vec3& r, Point& p, IndexSample& out) const;
  Vec3 reverse(const Point& p, double aN, const Vec3& aD, GradientSink* sink) const;

 private:
  template <bool Hessian>
  bool kernel(const Vec3& r, Point& p, IndexSample& out) const;
  template <bool Hessian, int M>
  bool kernelOf(const Vec3& r, Point& p, IndexSample& out) const;
  template <int M>
  void scatter(const Point& p, double an, const Vec3& ag, GradientSink& sink) const;
  bool inBlock(int i, int j, int k) const {
    return i >= 0 && j >= 0 && k >= 0 && i < mN[0] && j < mN[1] && k < mN[2];
  }
  bool inLayer(int i, int j, int k) const {
    return mEdge != GridEdge::Background && i >= -1 && j >= -1 && k >= -1 && i <= mN[0] && j <= mN[1] &&
           k <= mN[2];
  }
  double at(int i, int j, int k) const {
    if (inBlock(i, j, k)) return mV[(std::size_t(k) * mN[1] + j) * mN[0] + i];
    return inLayer(i, j, k) ? layer(i, j, k) : mBg;
  }
  /// A point of the block or of its edge layer (indexGridFromDense's `value`).
  double layer(int i, int j, int k) const;
  /// Adds c d(that point's value) / d(block values) into `sink`: the transpose of `layer`.
  void spread(int i, int j, int k, double c, GradientSink& sink) const;
  /// The continued value 2 edge - inner when the edge mode is linear and it passes the guard.
  bool continued(double edge, double inner, double& v) const;
  std::vector<double> mV;
  int mN[3];
  Vec3 mOrigin;
  Vec3 mH, mInvH;  ///< spacing (dx, dy, dz) and its inverse per axis
  bool mCubic;     ///< dx = dy = dz
  double mBg, mRef;
  GridKernel mKernel;
  GridEdge mEdge;
};

/// The parabolic fiber of media/analytic.h (n^2 = n0^2 (1 - g^2 rho^2), rho the distance from the
/// axis through `origin` along `axis`); parameters (n0, g).
class DiffParabolic final : public DiffMedium {
 public:
  DiffParabolic(double n0, double g, const Vec3& origin, const Vec3& axis);
  std::size_t parameterCount() const override { return 2; }
  bool eval(const Vec3& r, IndexSample& out) const override;
  Vec3 reverse(const Vec3& r, double aN, const Vec3& aD, GradientSink* sink) const override;
  std::vector<std::string> parameterNames() const override { return {"n0", "g"}; }

  struct Point {
    Vec3 r;
  };
  bool prepare(const Vec3& r, Point& p, IndexSample& out) const {
    p.r = r;
    return eval(r, out);
  }
  Vec3 reverse(const Point& p, double aN, const Vec3& aD, GradientSink* sink) const {
    return reverse(p.r, aN, aD, sink);
  }

 private:
  Vec3 rho(const Vec3& r) const;
  double mN0, mG;
  Vec3 mO, mA;
};

class Geometry;

/// The Zemax "Gradient 3" polynomial of media/analytic.h (n = n0 + nr2 rho^2 + nr4 rho^4 +
/// nr6 rho^6 + nz1 z + nz2 z^2 + nz3 z^3); parameters its seven coefficients in that order.
class DiffPolynomial final : public DiffMedium {
 public:
  DiffPolynomial(const double (&c)[7], const Vec3& origin, const Vec3& axis);
  std::size_t parameterCount() const override { return 7; }
  bool eval(const Vec3& r, IndexSample& out) const override;
  Vec3 reverse(const Vec3& r, double aN, const Vec3& aD, GradientSink* sink) const override;
  std::vector<std::string> parameterNames() const override {
    return {"n0", "nr2", "nr4", "nr6", "nz1", "nz2", "nz3"};
  }
  struct Point {
    Vec3 r;
  };
  bool prepare(const Vec3& r, Point& p, IndexSample& out) const {
    p.r = r;
    return eval(r, out);
  }
  Vec3 reverse(const Point& p, double aN, const Vec3& aD, GradientSink* sink) const {
    return reverse(p.r, aN, aD, sink);
  }

 private:
  double mC[7];
  Vec3 mO, mA;
};

/// How the rays are traced (the subset of TraceSettings the adjoint follows).
struct GradientSettings {
  double step = 0.01;                ///< arc length of a step at the seed (dt = step / n there)
  std::int64_t maxSteps = 1000000;
  double maxPropagation = INFINITY;  ///< arc length
  Box box;
  int threads = 0;                   ///< 0: all cores; the result does not depend on it
  /// Surfaces (null: none). The scene's media by index: `differentiated` is the DiffMedium's,
  /// every other one homogeneous with index `indices[i]`; `ambient` fills space outside objects.
  std::shared_ptr<const Geometry> geometry;
  std::vector<double> indices;
  int differentiated = 0, ambient = 0;
  /// Called now and then with the rays done and their total: after each wave of chunks and at
  /// least every 0.1 s on each tracing thread (a heartbeat, so that an interactive caller can
  /// stop a long run). An exception it throws stops the run (the other threads at their next
  /// ray) and propagates. The result does not depend on it.
  std::function<void(std::size_t done, std::size_t total)> progress;
};

struct GradientRay {
  Vec3 origin, direction;
};

/// d loss / d (end point, end direction, optical path) of one ray.
struct RayLossWeights {
  Vec3 endPoint, endDirection;
  double opticalPath = 0;
};

/// Why a ray ended (the Termination codes of tracer.h where they mean the same).
struct GradientRayEnd {
  Vec3 r, direction;   ///< end point and unit end direction
  double L = 0, s = 0; ///< optical path and arc length
  std::int64_t steps = 0;
  /// Termination codes (tracer.h): 1 left the box, 2 invalid seed, 3 invalid index, 4 maximum
  /// propagation, 5 maximum steps, 7 absorber, 8 diffuse surface, 9 receiver.
  int reason = 0;
  bool valid = false;  ///< the ray has an end state and a gradient (all reasons but 2 and 3)
  int surfaceEvents = 0;
};

/// The seeds of one ray's reverse sweep from its end state, given as the ray ends: a loss that is
/// a sum over rays of a function of each ray's end state (a misfit to what was measured of it)
/// then costs one forward pass and one reverse sweep, not a forward pass for the end states
/// first. Returns the ray's loss and sets `seeds` to its derivatives. Called from the tracing
/// threads, once for each ray with an end state (valid), so it must be safe to call concurrently.
using RaySeedFn = std::function<double(std::size_t ray, const GradientRayEnd& end, RayLossWeights& seeds)>;

/// The misfit of ray deflectometry and interferometry, ray by ray: the end direction's two
/// components along a1 and a2 against m1 and m2, weight w; and, where wL is not 0, the optical
/// path difference against the background n0 to the plane normal to d0 at distance `plane` from
/// o0 (the ray carried straight on from its end point), L + n0 (plane - d0 . (p - o0)) / (d0 . e)
/// - n0 plane, against `opd`, weight wL. loss = w ((a1 . e - m1)^2 + (a2 . e - m2)^2) +
/// wL (opd(p, e, L) - opd)^2.
struct ExitMisfit {
  struct Ray {
    Vec3 a1, a2;
    double m1 = 0, m2 = 0, w = 0;
    Vec3 o0, d0;
    double plane = 0, opd = 0, wL = 0;
  };
  std::vector<Ray> rays;
  double n0 = 1.0;
  double operator()(std::size_t ray, const GradientRayEnd& end, RayLossWeights& seeds) const;
};

struct GradientResult {
  std::vector<GradientRayEnd> ends;
  /// Each ray's loss where a RaySeedFn gave the seeds (0 for rays without an end state).
  std::vector<double> rayLoss;
  std::vector<double> gradient;  ///< d loss / d parameter (DiffMedium::parameterCount)
  std::int64_t steps = 0;        ///< all rays' forward steps
  std::int64_t recomputedSteps = 0;  ///< steps computed again from checkpoints (rays longer than the store)
  /// The most states one ray held at once for its reverse sweep, and the bytes of one state.
  std::size_t peakStates = 0, stateBytes = 0;
  double seconds = 0;
};

/// States a ray keeps for its reverse sweep (per recursion level of the checkpoints).
inline constexpr std::size_t kStateBudget = 1024;
/// Rays per chunk of the deterministic reduction.
inline constexpr std::size_t kGradientChunk = 64;

/// The forward trace alone (the end states, as traceGradient gives them).
std::vector<GradientRayEnd> traceForward(const DiffMedium& m, const GradientSettings& s,
                                         const std::vector<GradientRay>& rays);
/// Traces every ray and returns the end states and d loss / d parameters, where
/// loss = sum over rays of weights[i] . (end point, end direction, optical path). `weights`
/// empty: the end states only (no reverse sweep). `stateBudget` (tests): states kept per level.
GradientResult traceGradient(const DiffMedium& m, const GradientSettings& s,
                             const std::vector<GradientRay>& rays,
                             const std::vector<RayLossWeights>& weights,
                             std::size_t stateBudget = kStateBudget);
/// The same with each ray's seeds from its own end state (RaySeedFn), in one forward pass.
GradientResult traceGradientSeeded(const DiffMedium& m, const GradientSettings& s,
                                   const std::vector<GradientRay>& rays, const RaySeedFn& seedOf,
                                   std::size_t stateBudget = kStateBudget);

}  // namespace grin
