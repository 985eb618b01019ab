/// @file medium.h
/// @brief The medium interface of METHOD.md section 4, which every medium implements.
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
#include <memory>
#include <string>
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

/// The ray state of METHOD.md section 1 in the reduced parameter t (dt = ds / n).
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
inline StepResult straightStep(const RayState& s0, const IndexSample& S0, double dt) {
  StepResult out;
  out.end = s0;
  out.end.r = s0.r + s0.T * dt;
  out.end.t = s0.t + dt;
  out.end.L = s0.L + dt * S0.n * S0.n;
  out.end.s = s0.s + dt * S0.n;
  out.endSample = S0;
  return out;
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

  /// Bytes of memory the medium holds (for run summaries).
  virtual std::size_t memoryBytes() const { return sizeof(*this); }
};

using MediumPtr = std::shared_ptr<const Medium>;

}  // namespace grin
