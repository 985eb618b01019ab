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

nlohmann::json mapFigures(std::size_t photons, std::size_t bytes) {
  return {{"photons", photons}, {"memory_bytes", bytes},
          {"bytes_per_photon", photons > 0 ? double(bytes) / double(photons) : 0.0}};
}
nlohmann::json mapFigures(const PhotonMap& m) { return mapFigures(m.size(), m.memoryBytes()); }

/// The convergence report of one camera (docs/rendering.md, "Convergence"): JSON, and lines
/// on stdout with a warning per part whose radius is still large against the pixels.
nlohmann::json convergenceReport(const Camera& cam, const CameraImage& img, double toSI, bool quiet) {
  nlohmann::json j = nlohmann::json::object();
  for (int k = 0; k < kImageParts; ++k) {
    const PartConvergence& c = img.convergence[k];
    nlohmann::json p = {{"photon_map", c.photonMap}, {"mean_W_m2_sr", c.mean * toSI},
                        {"relative_noise_photons", c.noisePhotons},
                        {"relative_noise_samples", c.noiseSamples},
                        {"relative_noise", std::hypot(c.noisePhotons, c.noiseSamples)}};
    if (c.points > 0) {
      p["points"] = c.points;
      p["radius"] = {{"min", c.radiusMin}, {"median", c.radiusMedian}, {"max", c.radiusMax}};
      p["radius_over_pixel_footprint_median"] = c.footprintRatio;
      p["fraction_radius_over_4_footprints"] = c.largeRadiusFraction;
    }
    j[imagePartName(k)] = p;
    if (quiet) continue;
    std::printf("  %-13s mean %.4g W/(m^2 sr), noise %.2g%% (photons) %.2g%% (samples)", imagePartName(k),
                c.mean * toSI, 100 * c.noisePhotons, 100 * c.noiseSamples);
    if (c.points > 0)
      std::printf(", radius %.3g / %.3g / %.3g (min/median/max), median %.2g pixel footprints", c.radiusMin,
                  c.radiusMedian, c.radiusMax, c.footprintRatio);
    std::printf("\n");
  }
  if (!quiet) {
    // A part that is visible (1% of the image's mean) and still smoothed over several pixels.
    double total = 0;
    for (const auto& c : img.convergence) total += c.mean;
    for (int k = 0; k < kImageParts; ++k) {
      const PartConvergence& c = img.convergence[k];
      if (c.points > 0 && c.mean > 0.01 * total && c.footprintRatio > kLargeRadius)
        std::printf("  warning: camera %s, %s part: the gather radius is %.3g pixel footprints at the median "
                    "(over %.0f at %.0f%% of its points): detail smaller than that is blurred and the "
                    "estimate may be biased there; more photons (or passes) shrink it\n",
                    cam.name.c_str(), imagePartName(k), c.footprintRatio, kLargeRadius,
                    100 * c.largeRadiusFraction);
    }
  }
  return j;
}
double meanOf(const std::vector<double>& v) {
  return v.empty() ? 0.0 : std::accumulate(v.begin(), v.end(), 0.0) / v.size();
}
}  // namespace

nlohmann::json renderCameras(const Scene& scene, const CameraLight& light, const CameraRenderOptions& o) {
  nlohmann::json out = nlohmann::json::array();
  if (scene.cameras.empty()) return out;
  const bool progressive = scene.progressive.enabled;
  if (progressive && !light.pass) throw Error(scene.file + ": /camera_settings/progressive: no photon passes to read");

  RenderInputs in = cameraInputs(scene);
  RenderSettings s = scene.cameraSettings;
  s.threads = o.threads;
  s.seed = scene.randomSeed;
  s.agree = o.agree;
  s.share = o.share;
  PhotonMaps maps;
  if (!progressive && light.photons) {
    maps = PhotonMaps::build(*light.photons, needsDirectMap(in, s));
    if (light.release) light.release();  // the maps hold what the cameras read
  }
  in.maps = progressive || !light.photons ? nullptr : &maps;

  for (const Camera& cam : scene.cameras) {
    const auto t0 = std::chrono::steady_clock::now();
    Progress bar(o.quiet);
    auto progress = [&](std::size_t done, std::size_t total) {
      bar.update("camera " + cam.name + ": " + (progressive ? "photon pass " : "pixel ") +
                     std::to_string(done) + " / " + std::to_string(total),
                 std::int64_t(done), std::int64_t(total));
    };
    CameraImage img =
        progressive ? renderCameraProgressive(cam, in, s, scene.progressive, light.pass, progress)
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
    if (o.write) {
      writeExr(files[0], img.width, img.height, channels);
      vtk::writeCameraVti(img, files[1]);
      vtk::writePNG(vtk::toneMap(total, img.width, img.height, exposure), files[2]);
      vtk::writePNG(vtk::partsStrip(img, exposure), files[3]);
    }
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
    j["estimator"] = progressive ? "progressive" : "k_nearest";
    if (progressive) {
      const ProgressiveSettings& p = scene.progressive;
      j["progressive"] = {{"passes", img.passes}, {"stop", img.stopReason}, {"alpha", p.alpha},
                          {"initial_radius", p.radius > 0 ? nlohmann::json(p.radius) : nlohmann::json("auto")},
                          {"start_k", p.startK}, {"quality", p.quality}, {"max_passes", p.maxPasses},
                          {"seconds_budget", p.seconds}, {"photons_per_pass", light.photonsPerPass}};
      j["photon_maps"] = {{"caustic", mapFigures(img.passMapPhotons[0], img.passMapBytes[0])},
                          {"direct", mapFigures(img.passMapPhotons[1], img.passMapBytes[1])},
                          {"global", mapFigures(img.passMapPhotons[2], img.passMapBytes[2])},
                          {"per", "pass (the largest; one pass is held at a time)"}};
    } else {
      j["photon_maps"] = {{"caustic", mapFigures(maps.caustic)},
                          {"direct", mapFigures(maps.direct)},
                          {"global", mapFigures(maps.global)},
                          {"build_seconds", maps.buildSeconds},
                          {"k", s.global.k}};
    }
    j["files"] = files;
    if (!o.quiet) {
      std::printf("camera     %s: %dx%d, %d samples, %lld eye paths, %.3f s; wrote %s\n", cam.name.c_str(),
                  img.width, img.height, cam.samples, (long long)img.eyePaths, seconds, files[0].c_str());
      if (progressive)
        std::printf("  progressive photon mapping: %d passes of %lld photons (stopped: %s)\n", img.passes,
                    (long long)light.photonsPerPass, img.stopReason.c_str());
      else
        std::printf("  k-nearest estimates (k %d; biased: the disc does not shrink)\n", s.global.k);
    }
    j["convergence"] = convergenceReport(cam, img, toSI, o.quiet);
    out.push_back(j);
  }
  return out;
}

}  // namespace grin::apps
