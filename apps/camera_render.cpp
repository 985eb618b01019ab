#include "camera_render.h"
#include "progress.h"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <numeric>

#include "grin/error.h"
#include "grin/io/exr.h"
#include "grin/light/scene_lights.h"
#include "grin_vtk/camera_image.h"

namespace fs = std::filesystem;

namespace grin::apps {

std::vector<std::string> cameraOutputFiles(const Scene& scene, const std::string& outDir) {
  std::vector<std::string> files;
  for (const Camera& c : scene.cameras)
    for (const char* suffix : {".exr", ".vti", ".png", "_parts.png"})
      files.push_back((fs::path(outDir) / (c.name + suffix)).string());
  return files;
}

namespace {
std::vector<float> asFloat(const std::vector<double>& v) { return std::vector<float>(v.begin(), v.end()); }

nlohmann::json mapFigures(const PhotonMap& m) {
  return {{"photons", m.size()}, {"memory_bytes", m.memoryBytes()}};
}
double meanOf(const std::vector<double>& v) {
  return v.empty() ? 0.0 : std::accumulate(v.begin(), v.end(), 0.0) / v.size();
}
}  // namespace

nlohmann::json renderCameras(const Scene& scene, const CameraLight& light, const CameraRenderOptions& o) {
  nlohmann::json out = nlohmann::json::array();
  if (scene.cameras.empty()) return out;
  const bool progressive = scene.progressive.passes > 0;
  if (progressive && !light.pass) throw Error(scene.file + ": /camera_settings/progressive: no photon passes to read");

  PhotonMaps maps;
  if (!progressive && light.photons) maps = PhotonMaps::build(*light.photons);
  RenderInputs in = cameraInputs(scene);
  in.maps = progressive || !light.photons ? nullptr : &maps;
  RenderSettings s = scene.cameraSettings;
  s.threads = o.threads;
  s.seed = scene.randomSeed;

  for (const Camera& cam : scene.cameras) {
    const auto t0 = std::chrono::steady_clock::now();
    Progress bar(o.quiet);
    auto progress = [&](std::size_t done, std::size_t total) {
      bar.update("camera " + cam.name + ": " + (progressive ? "photon pass " : "pixel ") +
                     std::to_string(done) + " / " + std::to_string(total),
                 std::int64_t(done), std::int64_t(total));
    };
    CameraImage img =
        progressive ? renderCameraProgressive(cam, in, s, scene.progressive.passes, scene.progressive.alpha,
                                              scene.progressive.radius, light.pass, progress)
                    : renderCamera(cam, in, s, progress);
    // Lengths are in the scene's unit: radiance per unit^2 to per m^2.
    const double toSI = 1.0 / (scene.unitMeters * scene.unitMeters);
    for (auto& part : img.parts)
      for (double& v : part) v *= toSI;
    const auto total = img.total();
    const double exposure = cam.exposure > 0 ? cam.exposure : vtk::autoExposure(total);
    const auto files = [&] {
      Scene one;
      one.cameras = {cam};
      return cameraOutputFiles(one, o.outDir);
    }();
    std::vector<ExrChannel> channels{{"Y", asFloat(total)}};
    for (int k = 0; k < kImageParts; ++k) channels.push_back({imagePartName(k), asFloat(img.parts[k])});
    writeExr(files[0], img.width, img.height, channels);
    vtk::writeCameraVti(img, files[1]);
    vtk::writePNG(vtk::toneMap(total, img.width, img.height, exposure), files[2]);
    vtk::writePNG(vtk::partsStrip(img, exposure), files[3]);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

    nlohmann::json j;
    j["name"] = cam.name;
    j["projection"] = cam.projection == Projection::ThinLens ? "thin_lens" : "pinhole";
    j["resolution"] = {img.width, img.height};
    j["samples"] = cam.samples;
    j["exposure"] = exposure;
    j["mean_radiance_W_m2_sr"] = {{"total", meanOf(total)}};
    for (int k = 0; k < kImageParts; ++k) j["mean_radiance_W_m2_sr"][imagePartName(k)] = meanOf(img.parts[k]);
    j["shadow_lights"] = in.lights.size();
    j["eye_paths"] = img.eyePaths;
    j["diffuse_hits"] = img.diffuseHits;
    j["shadow_rays"] = img.shadowRays;
    j["map_lookups"] = img.mapLookups;
    j["dropped_paths"] = img.droppedPaths;
    j["render_seconds"] = img.seconds;
    j["seconds"] = seconds;
    if (progressive) {
      j["progressive"] = {{"passes", scene.progressive.passes}, {"alpha", scene.progressive.alpha},
                          {"initial_radius", scene.progressive.radius}};
    } else {
      j["photon_maps"] = {{"caustic", mapFigures(maps.caustic)},
                          {"direct", mapFigures(maps.direct)},
                          {"global", mapFigures(maps.global)},
                          {"build_seconds", maps.buildSeconds},
                          {"k", s.global.k}};
    }
    j["files"] = files;
    out.push_back(j);
    if (!o.quiet)
      std::printf("camera     %s: %dx%d, %d samples, %lld eye paths, %.3f s; wrote %s\n", cam.name.c_str(),
                  img.width, img.height, cam.samples, (long long)img.eyePaths, seconds, files[0].c_str());
  }
  return out;
}

}  // namespace grin::apps
