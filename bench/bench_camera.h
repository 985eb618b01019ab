#pragma once
#include "bench.h"

namespace grin::apps {

/// grin bench camera: photon-map build time, memory and k-nearest query rate against map size
/// and k; camera render rates (eye paths per second) on a straight-ray and a curved-ray scene on
/// 1 and 2 threads, with the images compared bitwise. Writes out/bench/camera.json and the
/// rendered images as PNG.
int runBenchCamera(const BenchOptions& options);

}  // namespace grin::apps
