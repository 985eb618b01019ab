#pragma once
#include <filesystem>
#include <string>
#include <vector>

namespace grin::apps {

struct BenchOptions {
  std::string which = "integrators";
  std::string outDir = "out/bench";
  bool quick = false;
  /// limits: run only these workloads (empty: all).
  std::vector<std::string> workloads;
};

/// Runs a benchmark, prints its figures, writes JSON and PNG charts. `argv0` locates the venv.
int runBench(const BenchOptions& options, const char* argv0);
/// grin bench photons (bench_photons.cpp): photons/s against threads, noise against photons.
int runBenchPhotons(const BenchOptions& options, const char* argv0);
/// grin bench limits (bench_limits.cpp): each workload against the bare loop of its work, and
/// its 2-thread speed-up.
int runBenchLimits(const BenchOptions& options, const char* argv0);

/// data/scenes beside the build folder of this program (build/bin/grin), else ./data/scenes.
std::filesystem::path scenesDir(const char* argv0);

}  // namespace grin::apps
