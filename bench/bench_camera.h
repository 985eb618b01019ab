#pragma once
#include <string>

#include "bench.h"
#include "grin/light/camera.h"

namespace grin::apps {

/// grin bench camera: photon-map build time, memory and k-nearest query rate against map size
/// and k; camera render rates (eye paths per second) on a straight-ray and a curved-ray scene on
/// 1 and 2 threads, with the images compared bitwise. Writes out/bench/camera.json and the
/// rendered images as PNG.
int runBenchCamera(const BenchOptions& options);

/// A camera scene, its inputs and its photon maps.
struct CameraCase {
  std::string name, description;
  RenderInputs in;
  Camera cam;
  PhotonMaps maps;
};
/// A pinhole 0.1 mm off the axis of a parabolic fiber looking at a lit disk half a pitch away
/// (curved eye rays, Sharma step 0.01 mm). `in.maps` is left for the caller to point at `maps`.
CameraCase fiberHalfPitchCase(bool quick);

}  // namespace grin::apps
