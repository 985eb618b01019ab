// grin bench camera: the photon maps' cost (build, memory, queries) and the camera's render rate
// on a straight-ray and a curved-ray scene, 1 and 2 threads, same images checked. One run.
#include "bench_camera.h"

#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "grin/file.h"
#include "grin/geometry/geometry.h"
#include "grin/light/camera.h"
#include "grin/media/analytic.h"
#include "grin/random.h"
#include "grin_vtk/camera_image.h"

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace grin::apps {
namespace {
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

/// Photons uniform on the square [-1, 1]^2 at z = 0, mixed classes, `total` watts.
PhotonList floorPhotons(std::size_t n, double total, std::uint64_t seed) {
  PhotonList ps(n);
  for (std::size_t i = 0; i < n; ++i) {
    CounterRng rng(seed, i);
    Photon& p = ps[i];
    p.r = {2 * rng.uniform() - 1, 2 * rng.uniform() - 1, 0};
    p.normal = {0, 0, 1};
    p.power = total / n;
    const double u = rng.uniform();
    p.viaSpecular = u < 0.3;
    p.diffuseBounces = u > 0.7 ? 1 : 0;
    p.index = i;
  }
  return ps;
}

SceneObject shape(ShapeType t, const Vec3& c, const Vec3& axis, double r, int in, int out, SurfaceKind k) {
  SceneObject o;
  o.shape.type = t;
  o.shape.center = c;
  o.shape.axis = normalize(axis);
  o.shape.radius = r;
  o.insideMedium = in;
  o.outsideMedium = out;
  o.kind = k;
  return o;
}
}  // namespace

CameraCase fiberHalfPitchCase(bool quick) {
  CameraCase c;
  c.name = "fiber_half_pitch";
  const double n0 = 1.5, g = std::sqrt((1 - (1.45 * 1.45) / (n0 * n0)) / 0.25);
  const double x0 = 0.1, zh = kPi * n0 * std::sqrt(1 - g * g * x0 * x0) / (n0 * g);
  c.description = "pinhole 0.1 mm off the axis of a parabolic fiber (n 1.50 to 1.45 at 0.5 mm), disk at the image half a pitch away, Sharma step 0.01 mm";
  const Box box{{-1, -1, -0.1}, {1, 1, zh + 0.5}};
  c.in.world.media = {std::make_shared<ParabolicMedium>(n0, g, Vec3(), Vec3(0, 0, 1))};
  c.in.world.geometry = std::make_shared<Geometry>(
      std::vector<SceneObject>{shape(ShapeType::Disk, {-x0, 0, zh}, {0, 0, -1}, 0.05, 0, 0, SurfaceKind::Diffuse)},
      box, box.diagonal() / 100);
  c.in.bounds = box;
  c.in.trace.step = 0.01;
  PhotonList ps;
  for (std::size_t i = 0; i < 200000; ++i) {
    CounterRng rng(9, i);
    const double r = 0.05 * std::sqrt(rng.uniform()), phi = 2 * kPi * rng.uniform();
    Photon p;
    p.r = {-x0 + r * std::cos(phi), r * std::sin(phi), zh};
    p.normal = {0, 0, -1};
    p.power = kPi * 0.05 * 0.05 / 200000;
    p.viaSpecular = true;
    ps.push_back(p);
  }
  c.maps = PhotonMaps::build(ps);
  c.cam.position = {x0, 0, 0};
  c.cam.lookAt = {x0, 0, 1};
  c.cam.fovDeg = 30;
  c.cam.width = c.cam.height = quick ? 32 : 96;
  c.cam.samples = quick ? 1 : 2;
  return c;
}

int runBenchCamera(const BenchOptions& o) {
  fs::create_directories(o.outDir);
  json out;
  out["benchmark"] = "camera";

  // Photon maps: build, memory, k-nearest queries per second (one thread).
  std::printf("photon maps (uniform photons on a square; queries on one thread)\n");
  std::printf("%10s %9s %9s | %12s %12s %12s  (k-nearest queries/s)\n", "photons", "build s", "MB", "k=16",
              "k=64", "k=256");
  json maps = json::array();
  const std::vector<std::size_t> sizes =
      o.quick ? std::vector<std::size_t>{10000, 100000} : std::vector<std::size_t>{10000, 100000, 1000000, 4000000};
  for (std::size_t n : sizes) {
    const PhotonList ps = floorPhotons(n, 4.0, 1);
    const auto t0 = Clock::now();
    const PhotonMap map(ps);
    const double build = since(t0);
    json row{{"photons", n}, {"build_seconds", build}, {"memory_bytes", map.memoryBytes()}};
    std::printf("%10zu %9.3f %9.1f |", n, build, map.memoryBytes() / 1048576.0);
    for (int k : {16, 64, 256}) {
      DensitySettings s;
      s.k = k;
      const int q = o.quick ? 2000 : 20000;
      double sink = 0;
      const auto t1 = Clock::now();
      for (int i = 0; i < q; ++i) {
        CounterRng rng(2, i);
        sink += map.irradiance({1.8 * rng.uniform() - 0.9, 1.8 * rng.uniform() - 0.9, 0}, {0, 0, 1}, s).irradiance;
      }
      const double rate = q / since(t1);
      row["queries_per_second_k" + std::to_string(k)] = rate;
      row["mean_irradiance_k" + std::to_string(k)] = sink / q;  // 1 W/m^2 expected
      std::printf(" %12.0f", rate);
    }
    std::printf("\n");
    maps.push_back(row);
  }
  out["photon_maps"] = maps;

  // Cameras: a glass ball on a lit floor (straight eye rays, Fresnel split) and a pinhole inside
  // a parabolic fiber looking at a disk half a pitch away (curved eye rays).
  using Case = CameraCase;
  std::vector<Case> cases(2);
  {
    Case& c = cases[0];
    c.name = "glass_ball_floor";
    c.description = "glass ball (n 1.5, r 0.35) on a diffuse floor, point and disk lights, 300k photons on the floor";
    const Box box{{-3, -3, -1}, {3, 3, 3}};
    c.in.world.media = {std::make_shared<HomogeneousMedium>(1.0), std::make_shared<HomogeneousMedium>(1.5)};
    c.in.world.geometry = std::make_shared<Geometry>(
        std::vector<SceneObject>{shape(ShapeType::Plane, {}, {0, 0, 1}, 0, 0, 0, SurfaceKind::Diffuse),
                                 shape(ShapeType::Sphere, {0, 0, 0.36}, {0, 0, 1}, 0.35, 1, 0, SurfaceKind::Dielectric)},
        box, box.diagonal() / 100);
    c.in.bounds = box;
    c.in.lights = {std::make_shared<IsotropicPointLight>(Vec3(0.6, 0.4, 1.5), 0.5),
                   std::make_shared<DiskLight>(Vec3(-0.8, 0, 1.5), Vec3(0.3, 0, -1), 0.3, 2.0)};
    c.maps = PhotonMaps::build(floorPhotons(300000, 4.0, 3));
    c.cam.position = {0.2, -2.2, 1.0};
    c.cam.lookAt = {0, 0, 0.3};
    c.cam.up = {0, 0, 1};
    c.cam.fovDeg = 40;
    c.cam.width = o.quick ? 64 : 240;
    c.cam.height = o.quick ? 48 : 180;
    c.cam.samples = o.quick ? 2 : 4;
  }
  cases[1] = fiberHalfPitchCase(o.quick);
  std::printf("\ncameras (eye paths per second; images compared bitwise between thread counts)\n");
  std::printf("%-18s %9s %8s | %10s %10s | %10s %10s | %7s %5s\n", "scene", "pixels", "samples", "1 thr s",
              "paths/s", "2 thr s", "paths/s", "speedup", "same");
  json cams = json::array();
  for (Case& c : cases) {
    c.in.maps = &c.maps;
    json row{{"scene", c.name}, {"description", c.description}, {"resolution", {c.cam.width, c.cam.height}},
             {"samples", c.cam.samples}};
    CameraImage first;
    double secs[2] = {0, 0};
    bool same = true;
    for (int threads : {1, 2}) {
      RenderSettings s;
      s.threads = threads;
      s.seed = 1;
      const CameraImage img = renderCamera(c.cam, c.in, s);
      secs[threads - 1] = img.seconds;
      row["threads_" + std::to_string(threads)] = {{"seconds", img.seconds},
                                                   {"eye_paths_per_second", img.eyePaths / img.seconds},
                                                   {"eye_paths", img.eyePaths},
                                                   {"map_lookups", img.mapLookups},
                                                   {"shadow_rays", img.shadowRays}};
      if (threads == 1) first = img;
      else
        for (int k = 0; k < kImageParts; ++k) same = same && img.parts[k] == first.parts[k];
    }
    row["same_images"] = same;
    row["speedup"] = secs[0] / secs[1];
    const double exposure = vtk::autoExposure(first.total());
    const std::string png = (fs::path(o.outDir) / ("camera_" + c.name + ".png")).string();
    vtk::writePNG(vtk::partsStrip(first, exposure), png);
    row["image"] = png;
    std::printf("%-18s %9d %8d | %10.3f %10.0f | %10.3f %10.0f | %7.2f %5s\n", c.name.c_str(),
                c.cam.width * c.cam.height, c.cam.samples, secs[0], first.eyePaths / secs[0], secs[1],
                first.eyePaths / secs[1], secs[0] / secs[1], same ? "yes" : "NO");
    cams.push_back(row);
  }
  out["cameras"] = cams;
  const std::string jsonPath = (fs::path(o.outDir) / "camera.json").string();
  writeTextAtomically(jsonPath, out.dump(2) + "\n");
  std::printf("wrote %s and the images camera_*.png (sum, direct vision, caustic, direct, secondary)\n",
              jsonPath.c_str());
  return 0;
}

}  // namespace grin::apps
