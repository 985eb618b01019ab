// The camera's defaults against an independent reference where density estimation is hardest:
// the floor in a glass ball's shadow, where the ball focuses its caustic. The camera image is
// made as `grin render` makes it by default (progressive passes of 100 000 photons until the
// noise target). The reference is a light tracer of its own kind: the same scene with the floor
// a receiver, whose pixels bin the photons where they first land (an unbiased estimate of each
// bin's mean irradiance E, no density estimation). A Lambertian floor of albedo rho then has
// radiance rho E / pi, the camera's caustic part plus its direct part (the floor's radiance from
// later diffuse bounces is the camera's secondary part, which the receiver does not see).
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <vector>

#include "grin/light/camera.h"
#include "grin/light/photon_tracer.h"
#include "grin/light/scene_lights.h"
#include "grin/random.h"
#include "grin/scene.h"

using namespace grin;

namespace {

bool hitsSphere(const Vec3& o, const Vec3& d, double tMax, const Vec3& c, double r) {
  const Vec3 oc = o - c;
  const double b = dot(oc, d), cc = dot(oc, oc) - r * r, disc = b * b - cc * dot(d, d);
  if (disc < 0) return false;
  const double s = std::sqrt(disc), a = dot(d, d);
  const double t0 = (-b - s) / a, t1 = (-b + s) / a;
  return (t0 > 1e-9 && t0 < tMax) || (t1 > 1e-9 && t1 < tMax);
}

/// Mean radiance over zones of the shadow, camera against reference.
struct Zone {
  const char* name;
  double lo, hi;  // of the reference radiance, as fractions of its maximum
  double cam = 0, ref = 0;
  int pixels = 0;
};
}  // namespace

TEST_CASE("Default camera image of the glass ball agrees in its shadow with a light-tracing reference",
          "[camera][progressive][reference]") {
  const std::string path = GRIN_DATA_DIR "/scenes/glass_ball_camera.json";
  const Scene scene = loadScene(path);
  REQUIRE(scene.progressive.enabled);  // the default
  const Camera& cam = scene.cameras[0];
  const Vec3 light(0.6, 0.4, 1.5), ball(0, 0, 0.36);
  const double radius = 0.35, albedo = 0.7;

  // The camera, as grin render makes it by default.
  RenderInputs in = cameraInputs(scene);
  RenderSettings s = scene.cameraSettings;
  s.seed = scene.randomSeed;
  auto pass = [&](int i) {
    PhotonSettings p;
    p.photons = 100000;
    p.storePhotons = true;
    p.seed = mix64(scene.randomSeed + 1 + static_cast<std::uint64_t>(i));
    return renderPhotons(scene, p).photons;
  };
  const CameraImage img = renderCameraProgressive(cam, in, s, scene.progressive, pass);
  // The biased mode the defaults replaced: k = 64 nearest from one map of 100 000 photons.
  RenderInputs inK = in;
  const PhotonMaps maps = PhotonMaps::build(pass(0), needsDirectMap(in, s));
  inK.maps = &maps;
  const CameraImage imgK = renderCamera(cam, inK, s);

  // The reference: the floor is a receiver of 5 mm pixels over the shadow.
  std::ifstream f(path);
  nlohmann::json j = nlohmann::json::parse(f);
  REQUIRE(j["objects"][0]["name"] == "floor");
  j["objects"][0]["surface"] = "receiver";
  j["objects"][0].erase("albedo");
  j.erase("cameras");
  j.erase("camera_settings");
  const Vec3 centre = light + (ball - light) * (light.z / (light.z - ball.z));  // of the shadow
  const double side = 1.4;
  const int bins = 280;
  j["receivers"] = {{{"name", "floor"}, {"object", "floor"}, {"center", {centre.x, centre.y, 0.0}},
                     {"u", {1, 0, 0}}, {"size", {side, side}}, {"pixels", {bins, bins}}}};
  const Scene refScene = parseScene(j.dump(), "reference.json");
  PhotonSettings rp;
  rp.photons = 6000000;
  rp.seed = 977;
  const RenderResult ref = renderPhotons(refScene, rp);
  REQUIRE(ref.receivers.size() == 1);
  const ReceiverImage& E = ref.receivers[0];
  const double h = side / bins, x0 = centre.x - side / 2, y0 = centre.y - side / 2;
  auto irradiance = [&](const Vec3& x) {  // bilinear between bin centres
    const double fx = (x.x - x0) / h - 0.5, fy = (x.y - y0) / h - 0.5;
    const int ix = std::clamp(static_cast<int>(std::floor(fx)), 0, bins - 2);
    const int iy = std::clamp(static_cast<int>(std::floor(fy)), 0, bins - 2);
    const double ax = std::clamp(fx - ix, 0.0, 1.0), ay = std::clamp(fy - iy, 0.0, 1.0);
    const auto& v = E.irradiance;
    auto at = [&](int a, int b) { return v[std::size_t(iy + b) * bins + ix + a]; };
    return (1 - ax) * (1 - ay) * at(0, 0) + ax * (1 - ay) * at(1, 0) + (1 - ax) * ay * at(0, 1) + ax * ay * at(1, 1);
  };

  // Pixels that see only floor in the ball's full shadow: the reference averaged over the
  // pixel's footprint with 16 eye rays through it.
  std::vector<double> lRef(std::size_t(cam.width) * cam.height, -1.0);
  double maxRef = 0;
  for (int py = 0; py < cam.height; ++py)
    for (int px = 0; px < cam.width; ++px) {
      double sum = 0;
      bool usable = true;
      const int samples = 16;
      for (int k = 0; k < samples && usable; ++k) {
        CounterRng rng(5, (std::uint64_t(py) * cam.width + px) * samples + k);
        const Seed ray = cam.ray(px, py, rng);
        if (ray.direction.z >= 0) { usable = false; break; }
        const double t = -ray.origin.z / ray.direction.z;
        const Vec3 x = ray.origin + ray.direction * t;
        if (hitsSphere(ray.origin, ray.direction, t, ball, radius)) usable = false;  // sees the ball
        const Vec3 toLight = light - x;
        if (!hitsSphere(x, toLight, 1.0, ball, radius)) usable = false;  // lit floor or penumbra
        if (std::fabs(x.x - centre.x) > 0.45 * side || std::fabs(x.y - centre.y) > 0.45 * side) usable = false;
        sum += albedo / kPi * irradiance(x);
      }
      if (!usable) continue;
      const std::size_t p = std::size_t(py) * cam.width + px;
      lRef[p] = sum / samples;
      maxRef = std::max(maxRef, lRef[p]);
    }
  REQUIRE(maxRef > 0);

  auto zones = [&](const CameraImage& im) {
    std::vector<Zone> z = {{"caustic core", 0.3, 2}, {"caustic flank", 0.03, 0.3}, {"dark shadow", -1, 0.03}, {"whole shadow", -1, 2}};
    for (std::size_t p = 0; p < lRef.size(); ++p) {
      if (lRef[p] < 0) continue;
      const double c = im.parts[Caustic][p] + im.parts[DirectLight][p];
      for (Zone& zone : z)
        if (lRef[p] >= zone.lo * maxRef && lRef[p] < zone.hi * maxRef) {
          zone.cam += c;
          zone.ref += lRef[p];
          ++zone.pixels;
        }
    }
    return z;
  };
  const auto def = zones(img), knn = zones(imgK);
  // Measured (one run, docs/rendering.md): core 1.007, flank 1.072, whole shadow 1.045, dark
  // shadow 0.0010 against 0.00046 W/(m^2 sr); k-nearest 0.82, 1.13, 1.36 and 0.016. Photon
  // noise is well below these tolerances: the zones hold thousands of caustic photons of the
  // camera's 46 passes and of the reference's 6 M photons.
  const double tolerance[] = {0.05, 0.12, 0, 0.08};  // core, flank, (dark: below), whole
  for (std::size_t k = 0; k < def.size(); ++k) {
    const Zone& z = def[k];
    REQUIRE(z.pixels > 50);
    const double ratio = z.cam / z.ref, ratioK = knn[k].cam / knn[k].ref;
    INFO(z.name << ": " << z.pixels << " pixels, mean camera " << z.cam / z.pixels << ", reference "
                << z.ref / z.pixels << " W/(m^2 sr): camera/reference " << ratio << " (k-nearest " << ratioK
                << "), passes " << img.passes);
    if (k == 2) {
      // The dark shadow, where progressive radii shrink slowly (few photons arrive): the
      // radiance it gains over the reference, against the whole shadow's.
      const double leak = (z.cam - z.ref) / def[3].ref, leakK = (knn[2].cam - z.ref) / def[3].ref;
      INFO("dark shadow's excess " << leak << " of the shadow's light (k-nearest " << leakK << ")");
      CHECK(std::fabs(leak) < 0.05);
    } else {
      CHECK(std::fabs(ratio - 1) < tolerance[k]);
    }
  }
  // The check can fail: k-nearest estimation, the biased mode, misses the whole shadow by far
  // more (its blur carries the caustic's light into the shadow).
  INFO("k-nearest, whole shadow: camera/reference " << knn[3].cam / knn[3].ref);
  CHECK(knn[3].cam / knn[3].ref > 1.2);
}
