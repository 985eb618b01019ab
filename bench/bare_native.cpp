// The bare constant-dt Sharma loop of bare.h compiled for the build host's CPU (-march=native
// on this file alone, bench/CMakeLists.txt), whatever the rest of the binary is built for: the
// arithmetic limit of the machine, against which `grin bench limits` also reports its
// workloads. The file includes no grin header and keeps its code in an anonymous namespace: an
// inline function of a shared header compiled here with host instructions could otherwise be
// the copy the linker keeps for the whole program. Called only after bareNativeRunnable() has
// checked that the running CPU has what this file was compiled to use.
#include "bare_native.h"

#include <cmath>

namespace grin::apps {

extern const unsigned kBareNativeFeatures = 0u
#ifdef __SSE4_2__
    | kNeedSse42
#endif
#ifdef __AVX__
    | kNeedAvx
#endif
#ifdef __AVX2__
    | kNeedAvx2
#endif
#ifdef __FMA__
    | kNeedFma
#endif
#ifdef __AVX512F__
    | kNeedAvx512f
#endif
    ;

namespace {

struct V {
  double x, y, z;
};
inline V operator+(V a, V b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline V operator*(V a, double s) { return {a.x * s, a.y * s, a.z * s}; }
inline V operator*(double s, V a) { return a * s; }

/// bareSharmaLoop<true> of bare.h, the same operations in the same order.
double loop(double n0, double g, const double origin[3], const double direction[3], double step, long nsteps,
            double endOut[3]) {
  const double k = n0 * n0 * g * g, n02 = n0 * n0;
  auto D = [k, n02](const V& r, double& n) {
    const double n2 = n02 - k * (r.x * r.x + r.y * r.y);
    n = std::sqrt(n2);
    return V{-k * r.x, -k * r.y, 0.0};
  };
  V r{origin[0], origin[1], origin[2]};
  double n;
  V Dr = D(r, n);
  const double len = std::sqrt(direction[0] * direction[0] + direction[1] * direction[1] + direction[2] * direction[2]);
  V T = V{direction[0] / len, direction[1] / len, direction[2] / len} * n;
  const double h = step / n;
  double L = 0, s = 0;
  for (long i = 0; i < nsteps; ++i) {
    const V A = Dr * h;
    double n2, n3;
    const V B = D(r + T * (0.5 * h) + A * (0.125 * h), n2) * h;
    const V C = D(r + T * h + B * (0.5 * h), n3) * h;
    L += h / 6 * (n * n + 4 * n2 * n2 + n3 * n3);
    s += h / 6 * (n + 4 * n2 + n3);
    r = r + (T + (A + 2.0 * B) * (1.0 / 6.0)) * h;
    T = T + (A + 4.0 * B + C) * (1.0 / 6.0);
    Dr = D(r, n);
  }
  endOut[0] = r.x + L * 1e-300;
  endOut[1] = r.y + s * 1e-300;
  endOut[2] = r.z;
  return s;
}

}  // namespace

double bareSharmaFixedDtNative(double n0, double g, const double origin[3], const double direction[3], double step,
                               long nsteps, double end[3]) {
  return loop(n0, g, origin, direction, step, nsteps, end);
}

}  // namespace grin::apps
