#pragma once
#include "bench.h"

namespace grin::apps {

/// grin bench geometry: time per curved ray and Embree queries per integration step in scenes
/// from a thousand to a few million triangles, with and without the mask gating; build time and
/// memory. Writes out/bench/geometry.json (and a chart through grin.charts when available).
int runBenchGeometry(const BenchOptions& options, const char* argv0);

}  // namespace grin::apps
