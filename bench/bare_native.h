/// @file bare_native.h
/// @brief bare.h's constant-dt Sharma loop compiled for the build host (-march=native), for
/// `grin bench limits` to report the workloads against the machine's limit as well.
#pragma once

namespace grin::apps {

enum : unsigned { kNeedSse42 = 1, kNeedAvx = 2, kNeedAvx2 = 4, kNeedFma = 8, kNeedAvx512f = 16 };
/// The instruction sets bare_native.cpp was compiled to use (a constant: reading it runs none).
extern const unsigned kBareNativeFeatures;

/// True when this CPU has every instruction set of kBareNativeFeatures.
inline bool bareNativeRunnable() {
  __builtin_cpu_init();
  const unsigned f = kBareNativeFeatures;
  return (!(f & kNeedSse42) || __builtin_cpu_supports("sse4.2")) && (!(f & kNeedAvx) || __builtin_cpu_supports("avx")) &&
         (!(f & kNeedAvx2) || __builtin_cpu_supports("avx2")) && (!(f & kNeedFma) || __builtin_cpu_supports("fma")) &&
         (!(f & kNeedAvx512f) || __builtin_cpu_supports("avx512f"));
}

/// bareSharmaFixedDt of bare.h (seed origin and direction, arc-length step fixed in dt at the
/// seed), compiled with -march=native. Returns s; `end` is the end point.
double bareSharmaFixedDtNative(double n0, double g, const double origin[3], const double direction[3], double step,
                               long nsteps, double end[3]);

}  // namespace grin::apps
