#pragma once
#include "bench.h"

namespace grin::apps {

/// grin bench vdb: grid stepping against the analytic medium and OpenVDB's plain sampler path,
/// the cost of a ray across a mostly constant grid, memory against active voxels. Prints the
/// figures and writes <outDir>/vdb.json and the chart <outDir>/vdb.png.
int runBenchVdb(const BenchOptions& options, const char* argv0);

}  // namespace grin::apps
