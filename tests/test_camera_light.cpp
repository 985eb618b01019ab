// Camera images from the forward photon tracer (renderPhotons) and scene files: the issue's test
// "a camera image of a diffuse plane lit by a known source matches the analytic radiance", with the
// photons read from the direct map and with shadow rays, in the air and through a water surface
// (the n^2 law), and absorbing water (Beer-Lambert on both the light's and the eye's path).
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <numeric>
#include <string>

#include "grin/light/camera.h"
#include "grin/light/photon_tracer.h"
#include "grin/light/scene_lights.h"
#include "grin/scene.h"

using namespace grin;

namespace {

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

/// A point source of power P (isotropic: I = P / 4 pi) at `light` over the diffuse plane z = 0
/// (albedo rho), optionally under water (n 1.33 below z = 1, absorption alpha), and a camera
/// looking down from (0, 0, camZ).
std::string planeScene(double P, const std::string& light, double rho, bool water, double alpha,
                       double camZ, bool shadowRays) {
  std::string media = water ? R"("media": {"air": {"type": "homogeneous", "n": 1},
       "water": {"type": "homogeneous", "n": 1.33, "absorption": )" + num(alpha) + R"(}},
       "medium": "air",)"
                            : R"("medium": {"type": "homogeneous", "n": 1},)";
  std::string objects = R"("objects": [{"name": "floor", "surface": "diffuse", "albedo": )" + num(rho) +
                        R"(, "shape": {"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1]})";
  if (water) {
    objects += R"(, "inside": "water", "outside": "water"},
      {"name": "pool", "inside": "water", "shape": {"type": "box", "center": [0, 0, -0.25], "size": [5, 5, 2.5]}}])";
  } else {
    objects += "}]";
  }
  return R"({"units": "m", "seed": 3, "bounds": {"min": [-3, -3, -1.5], "max": [3, 3, 3]}, )" + media + objects +
         R"(, "sources": [{"type": "point", "position": )" + light + R"(, "power": )" + num(P) +
         R"(, "distribution": {"type": "isotropic"}}],
      "cameras": [{"name": "c", "position": [0, 0, )" + num(camZ) +
         R"(], "look_at": [0, 0, 0], "fov_deg": 24, "resolution": [12, 12], "samples": 1, "jitter": false}],
      "camera_settings": {"k": 100, "shadow_rays": )" + (shadowRays ? "true" : "false") + "}}";
}

/// The centre ray of pixel (px, py) of a camera looking down -z (image x along +x, up along +y).
Vec3 centreDirection(const Camera& c, int px, int py) {
  const double th = std::tan(0.5 * c.fovDeg * kPi / 180);
  const double sx = (2 * (px + 0.5) / c.width - 1) * th * c.width / c.height;
  const double sy = (1 - 2 * (py + 0.5) / c.height) * th;
  return normalize(Vec3(sx, sy, -1));
}

struct Ratio {
  double mean = 0, worst = 0;
};

/// Renders camera 0 from `photons` and compares each pixel's direct part with the analytic
/// radiance of the plane seen through the water surface (if any):
/// rho I cos / (pi d^2) exp(-alpha (d + eye path in water)) T / n^2.
Ratio compare(const Scene& scene, const PhotonList& photons, const Vec3& light, double I, double rho, bool water,
              double alpha) {
  const PhotonMaps maps = PhotonMaps::build(photons);
  RenderInputs in = cameraInputs(scene);
  in.maps = &maps;
  const Camera& cam = scene.cameras[0];
  const CameraImage img = renderCamera(cam, in, scene.cameraSettings);
  // The direct part alone: under water, light reflected down by the surface (total internal
  // reflection beyond 48.8 degrees) adds a caustic and a secondary part on top.
  const auto& direct = img.parts[DirectLight];
  const double nw = 1.33;
  Ratio r;
  double sum = 0;
  for (int py = 0; py < cam.height; ++py)
    for (int px = 0; px < cam.width; ++px) {
      const Vec3 d = centreDirection(cam, px, py);
      Vec3 x;
      double factor = 1, eyePath = 0;
      if (water && cam.position.z > 1) {
        const Vec3 p1 = cam.position + d * ((cam.position.z - 1) / -d.z);
        const double cosI = -d.z, eta = 1 / nw;
        const double cosT = std::sqrt(1 - eta * eta * (1 - cosI * cosI));
        const Vec3 dt(d.x * eta, d.y * eta, -cosT);
        x = p1 + dt * (1 / cosT);
        eyePath = 1 / cosT;
        const double rs = (cosI - nw * cosT) / (cosI + nw * cosT), rp = (nw * cosI - cosT) / (nw * cosI + cosT);
        factor = (1 - 0.5 * (rs * rs + rp * rp)) / (nw * nw);
      } else {
        x = cam.position + d * (cam.position.z / -d.z);
        eyePath = norm(x - cam.position);
      }
      const Vec3 toL = light - x;
      const double d2 = norm2(toL), dist = std::sqrt(d2);
      const double a = water ? alpha : 0.0;
      const double L = rho / kPi * I * (toL.z / dist) / d2 * std::exp(-a * (dist + eyePath)) * factor;
      const double q = direct[std::size_t(py) * cam.width + px] / L;
      sum += q;
      r.worst = std::fmax(r.worst, std::fabs(q - 1));
    }
  r.mean = sum / (cam.width * cam.height);
  return r;
}
}  // namespace

TEST_CASE("Camera and photon tracer: a diffuse plane under a point source has the analytic radiance",
          "[camera][light]") {
  const double P = 4 * kPi, I = 1.0, rho = 0.6;  // I = 1 W/sr
  const Vec3 light(0.1, 0, 1);
  PhotonSettings ps;
  ps.photons = 400000;
  ps.seed = 3;
  SECTION("direct photons (no shadow rays)") {
    const Scene scene = parseScene(planeScene(P, "[0.1, 0, 1]", rho, false, 0, 2, false), "plane.json");
    const RenderResult res = renderPhotons(scene, ps);
    const Ratio r = compare(scene, res.photons, light, I, rho, false, 0);
    INFO("mean ratio " << r.mean << ", worst pixel " << r.worst);
    // k = 100: one pixel's noise is 1/sqrt(98) = 10 %; the mean of 144 about 1 %.
    CHECK(r.mean == Approx(1.0).margin(0.03));
    CHECK(r.worst < 0.45);
  }
  SECTION("shadow rays: exact") {
    const Scene scene = parseScene(planeScene(P, "[0.1, 0, 1]", rho, false, 0, 2, true), "plane.json");
    const Ratio r = compare(scene, {}, light, I, rho, false, 0);
    CHECK(r.worst < 1e-12);
  }
  SECTION("under absorbing water, seen from the air: the n^2 law and Beer-Lambert") {
    const double alpha = 0.3;
    const Vec3 wlight(0.1, 0, 0.6);
    for (bool shadow : {false, true}) {
      const Scene scene = parseScene(planeScene(P, "[0.1, 0, 0.6]", rho, true, alpha, 2.5, shadow), "water.json");
      REQUIRE(scene.absorption.size() == 2);
      const RenderResult res = renderPhotons(scene, ps);
      const Ratio r = compare(scene, res.photons, wlight, I, rho, true, alpha);
      INFO((shadow ? "shadow rays" : "direct photons") << ": mean ratio " << r.mean << ", worst " << r.worst);
      if (shadow) CHECK(r.worst < 1e-9);
      else CHECK(r.mean == Approx(1.0).margin(0.03));
    }
  }
}

TEST_CASE("The shipped camera scene loads", "[camera][scene]") {
  const Scene s = loadScene(GRIN_DATA_DIR "/scenes/glass_ball_camera.json");
  REQUIRE(s.cameras.size() == 1);
  CHECK(s.sources.size() == 1);
  CHECK(cameraInputs(s).lights.size() == 1);  // an isotropic point: shadow rays
}

TEST_CASE("Shadow rays follow a source's angular distribution (a Lambertian point facing down)", "[camera][light]") {
  // I(theta) = P cos(theta) / pi about the axis -z: L = rho / pi * I(theta) cos(theta) / d^2.
  const double P = 2.0, rho = 0.8;
  const Vec3 light(0.2, 0.1, 0.7);
  const std::string text = R"({"units": "m", "bounds": {"min": [-3, -3, -1], "max": [3, 3, 3]},
    "medium": {"type": "homogeneous", "n": 1},
    "objects": [{"name": "floor", "surface": "diffuse", "albedo": 0.8,
                 "shape": {"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1]}}],
    "sources": [{"type": "point", "position": [0.2, 0.1, 0.7], "axis": [0, 0, -1], "power": 2,
                 "distribution": {"type": "lambertian"}}],
    "cameras": [{"position": [0, 0, 2], "look_at": [0, 0, 0], "fov_deg": 30, "resolution": [9, 9],
                 "samples": 1, "jitter": false}]})";
  const Scene scene = parseScene(text, "lambert.json");
  const RenderInputs in = cameraInputs(scene);
  REQUIRE(in.lights.size() == 1);
  const Camera& cam = scene.cameras[0];
  const CameraImage img = renderCamera(cam, in, scene.cameraSettings);
  double worst = 0;
  for (int py = 0; py < cam.height; ++py)
    for (int px = 0; px < cam.width; ++px) {
      const Vec3 d = centreDirection(cam, px, py);
      const Vec3 x = cam.position + d * (2.0 / -d.z);
      const Vec3 toL = light - x;
      const double d2 = norm2(toL), c = toL.z / std::sqrt(d2);  // cos at the floor = cos at the source
      const double L = rho / kPi * (P * c / kPi) * c / d2;
      worst = std::fmax(worst, std::fabs(img.parts[DirectLight][std::size_t(py) * cam.width + px] / L - 1));
    }
  INFO("worst relative difference " << worst);
  CHECK(worst < 1e-9);
}
