// The camera half of `grin render`: every camera of the scene rendered from the photon maps
// (docs/rendering.md), written as VTI, PNG (and EXR), with figures for the JSON summary.
#pragma once

#include <nlohmann/json.hpp>

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "grin/light/camera.h"
#include "grin/scene.h"

namespace grin::apps {

struct CameraRenderOptions {
  std::string outDir;
  int threads = 0;
  bool quiet = false;
  bool write = true;  ///< false: render only (the processes other than rank 0 under mpiexec)
  std::function<bool(bool)> agree;  ///< RenderSettings::agree (runs over several processes)
  ProcessShare share;               ///< RenderSettings::share: the pixels split over processes
};

/// What the cameras read: the photons of one forward pass (k-nearest estimates), or a pass
/// generator (progressive photon mapping, when the scene asks for it). The lights for shadow
/// rays come from the scene's sources (sceneShadowLights).
struct CameraLight {
  const PhotonList* photons = nullptr;
  std::function<PhotonList(int pass)> pass;
  long long photonsPerPass = 0;      ///< for the summary
  std::function<void()> release;     ///< frees `photons` once the maps are built (optional)
};

/// The files renderCameras writes (so that a caller can refuse to overwrite before any work).
std::vector<std::string> cameraOutputFiles(const Scene& scene, const std::string& outDir);

/// Renders every camera and writes DIR/NAME.exr (linear float, channels Y (the sum),
/// direct_vision, caustic, direct, secondary), DIR/NAME.vti (arrays Radiance, DirectVision,
/// Caustic, Direct, Secondary), DIR/NAME.png (the sum, tone-mapped) and DIR/NAME_parts.png (sum
/// and the four parts side by side); radiance in W/(m^2 sr) through the scene's units. Returns
/// the "cameras" part of the run summary. Progress on stderr.
nlohmann::json renderCameras(const Scene& scene, const CameraLight& light, const CameraRenderOptions& o);

}  // namespace grin::apps
