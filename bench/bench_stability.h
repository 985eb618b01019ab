#pragma once
#include <cstdint>

#include "bench.h"

namespace grin::apps {

struct StabilityOptions {
  std::uint64_t rays = 10000000;  ///< random rays, each traced with every integrator
  std::uint64_t seed = 1;
  int threads = 0;                ///< 0: all cores
  bool tableOnly = false, randomOnly = false;
};

/// grin bench stability: how each integrator behaves on each hard case (printed, JSON, Markdown
/// table out/bench/stability.md, chart), and the random-ray run that checks every output value
/// is finite. Returns 1 if any value was not finite.
int runBenchStability(const BenchOptions& options, const StabilityOptions& s, const char* argv0);

/// grin bench scaling: cost against ray length and against threads (speed-up, same results).
int runBenchScaling(const BenchOptions& options, const char* argv0);

/// Draws `kind` (a grin.charts chart) from `json` into `png` with the venv's Python; false if
/// that failed (a warning is printed).
bool drawChart(const char* argv0, const char* kind, const std::string& json, const std::string& png);

}  // namespace grin::apps
