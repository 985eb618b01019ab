// Camera images against closed forms: a diffuse plane under a point source (L = rho I cos / (pi
// d^2)) seen directly and through a flat water surface (the n^2 law and Fresnel), the same plane
// read from photon maps, a Lambertian disk light (E = pi L R^2 / (h^2 + R^2) on its axis, and
// seen directly), a thin lens focused on the plane, a parabolic fiber that images a point after
// half a pitch, and images that do not depend on the thread count.
#include <catch2/catch.hpp>

#include <cmath>
#include <memory>
#include <numeric>
#include <sstream>

#include "grin/geometry/geometry.h"
#include "grin/geometry/optics.h"
#include "grin/light/camera.h"
#include "grin/media/analytic.h"
#include "grin/random.h"

using namespace grin;

namespace {

SceneObject object(ShapeType type, const Vec3& c, const Vec3& axisOrHalf, double radius, int inside,
                   int outside, SurfaceKind kind, double albedo = 0.8) {
  SceneObject o;
  o.shape.type = type;
  o.shape.center = c;
  if (type == ShapeType::Box) o.shape.half = axisOrHalf;
  else o.shape.axis = normalize(axisOrHalf);
  o.shape.radius = radius;
  o.insideMedium = inside;
  o.outsideMedium = outside;
  o.kind = kind;
  o.albedo = albedo;
  return o;
}

RenderInputs inputs(std::vector<MediumPtr> media, std::vector<SceneObject> objects, const Box& box) {
  RenderInputs in;
  in.world.media = std::move(media);
  in.world.ambient = 0;
  in.world.geometry = std::make_shared<Geometry>(std::move(objects), box, box.diagonal() / 100);
  in.bounds = box;
  return in;
}

Camera downCamera(const Vec3& pos, int res, double fov) {
  Camera c;
  c.position = pos;
  c.lookAt = pos - Vec3(0, 0, 1);
  c.up = {0, 1, 0};
  c.fovDeg = fov;
  c.width = c.height = res;
  c.samples = 1;
  c.jitter = false;
  return c;
}

/// The centre ray of pixel (px, py) of a camera looking down -z with image x along +x and
/// image up along +y (the pinhole model written out independently of Camera::ray).
Vec3 centreDirection(const Camera& c, int px, int py) {
  const double th = std::tan(0.5 * c.fovDeg * kPi / 180);
  const double sx = (2 * (px + 0.5) / c.width - 1) * th * c.width / c.height;
  const double sy = (1 - 2 * (py + 0.5) / c.height) * th;
  return normalize(Vec3(sx, sy, -1));
}

/// Radiance of a Lambertian plane z = 0 of albedo rho at x under an isotropic point source I at s.
double planeRadiance(const Vec3& x, const Vec3& s, double I, double rho) {
  const Vec3 d = s - x;
  const double r2 = norm2(d);
  return rho / kPi * I * (d.z / std::sqrt(r2)) / r2;
}

double mean(const std::vector<double>& v) { return std::accumulate(v.begin(), v.end(), 0.0) / v.size(); }
}  // namespace

TEST_CASE("Camera: a diffuse plane under a point source has the analytic radiance (shadow rays)", "[camera]") {
  const Box box{{-3, -3, -1}, {3, 3, 3}};
  const double rho = 0.6, I = 2.0;
  const Vec3 light(0.2, -0.1, 1.0);
  RenderInputs in = inputs({std::make_shared<HomogeneousMedium>(1.0)},
                           {object(ShapeType::Plane, {}, {0, 0, 1}, 0, 0, 0, SurfaceKind::Diffuse, rho)}, box);
  in.lights.push_back(std::make_shared<IsotropicPointLight>(light, I));
  const Camera cam = downCamera({0, 0, 2}, 24, 40);
  const CameraImage img = renderCamera(cam, in, RenderSettings{});
  const auto total = img.total();
  double worst = 0;
  for (int py = 0; py < cam.height; ++py)
    for (int px = 0; px < cam.width; ++px) {
      const Vec3 d = centreDirection(cam, px, py);
      const Vec3 x = cam.position + d * (2.0 / -d.z);
      const double L = planeRadiance(x, light, I, rho);
      const std::size_t i = std::size_t(py) * cam.width + px;
      worst = std::fmax(worst, std::fabs(total[i] - L) / L);
      REQUIRE(img.parts[DirectLight][i] == total[i]);
    }
  INFO("worst relative difference " << worst);
  CHECK(worst < 1e-9);
  CHECK(img.diffuseHits == cam.width * cam.height);
}

TEST_CASE("Camera: the n^2 law through a flat water surface", "[camera]") {
  // Water (n 1.33) below z = 1; the plane z = 0 and the source lie in it; the camera looks down
  // from the air (and, for comparison, from inside the water).
  const double nw = 1.33, rho = 0.5, I = 1.5;
  const Box box{{-3, -3, -1.5}, {3, 3, 3}};
  const Vec3 light(-0.15, 0.1, 0.5);
  RenderInputs in = inputs(
      {std::make_shared<HomogeneousMedium>(1.0), std::make_shared<HomogeneousMedium>(nw)},
      {object(ShapeType::Box, {0, 0, -0.25}, {2.5, 2.5, 1.25}, 0, 1, 0, SurfaceKind::Dielectric),
       object(ShapeType::Plane, {}, {0, 0, 1}, 0, 1, 1, SurfaceKind::Diffuse, rho)},
      box);
  in.lights.push_back(std::make_shared<IsotropicPointLight>(light, I));
  RenderSettings s;
  s.fresnel = FresnelMode::Split;

  SECTION("camera in the air: L T (1 / n)^2") {
    const Camera cam = downCamera({0, 0, 2.5}, 20, 30);
    const auto total = renderCamera(cam, in, s).total();
    double worst = 0;
    for (int py = 0; py < cam.height; ++py)
      for (int px = 0; px < cam.width; ++px) {
        const Vec3 d = centreDirection(cam, px, py);
        const Vec3 p1 = cam.position + d * (1.5 / -d.z);  // on the water surface
        const double cosI = -d.z, eta = 1.0 / nw;
        const double cosT = std::sqrt(1 - eta * eta * (1 - cosI * cosI));
        const Vec3 dt(d.x * eta, d.y * eta, -cosT);
        const Vec3 x = p1 + dt * (1.0 / cosT);
        // Fresnel transmission, unpolarised, written out.
        const double rs = (cosI - nw * cosT) / (cosI + nw * cosT);
        const double rp = (nw * cosI - cosT) / (nw * cosI + cosT);
        const double T = 1 - 0.5 * (rs * rs + rp * rp);
        const double L = planeRadiance(x, light, I, rho) * T / (nw * nw);
        worst = std::fmax(worst, std::fabs(total[std::size_t(py) * cam.width + px] - L) / L);
      }
    INFO("worst relative difference " << worst);
    CHECK(worst < 1e-7);
  }
  SECTION("an emitter under the water, seen from the air: Le T (1 / n)^2") {
    RenderInputs lit = in;
    const double Le = 3.0;
    lit.lights = {std::make_shared<DiskLight>(Vec3(0, 0, 0.2), Vec3(0, 0, 1), 2.0, Le)};
    const Camera cam = downCamera({0, 0, 2.5}, 10, 20);
    const CameraImage img = renderCamera(cam, lit, s);
    double worst = 0;
    for (int py = 0; py < cam.height; ++py)
      for (int px = 0; px < cam.width; ++px) {
        const Vec3 d = centreDirection(cam, px, py);
        const double cosI = -d.z, eta = 1.0 / nw;
        const double cosT = std::sqrt(1 - eta * eta * (1 - cosI * cosI));
        const double rs = (cosI - nw * cosT) / (cosI + nw * cosT);
        const double rp = (nw * cosI - cosT) / (nw * cosI + cosT);
        const double T = 1 - 0.5 * (rs * rs + rp * rp);
        const double L = Le * T / (nw * nw);
        worst = std::fmax(worst, std::fabs(img.parts[DirectVision][std::size_t(py) * cam.width + px] - L) / L);
      }
    INFO("worst relative difference " << worst);
    CHECK(worst < 1e-12);
  }
  SECTION("camera in the water: L itself") {
    const Camera cam = downCamera({0, 0, 0.9}, 16, 30);
    const auto total = renderCamera(cam, in, s).total();
    double worst = 0;
    for (int py = 0; py < cam.height; ++py)
      for (int px = 0; px < cam.width; ++px) {
        const Vec3 d = centreDirection(cam, px, py);
        const Vec3 x = cam.position + d * (0.9 / -d.z);
        const double L = planeRadiance(x, light, I, rho);
        worst = std::fmax(worst, std::fabs(total[std::size_t(py) * cam.width + px] - L) / L);
      }
    CHECK(worst < 1e-9);
  }
}

TEST_CASE("Camera: the plane read from photon maps matches the analytic radiance within kNN noise", "[camera]") {
  // Photons from an isotropic point source (power 4 pi I), stored where they meet z = 0: as
  // direct photons (read where no shadow ray is offered), caustic and global ones (each part
  // alone then equals the same radiance).
  const Box box{{-3, -3, -1}, {3, 3, 3}};
  const double rho = 0.7, I = 1.0;
  const Vec3 light(0, 0, 1);
  const std::size_t N = 300000;
  PhotonList photons;
  for (int cls = 0; cls < 3; ++cls)
    for (std::size_t i = 0; i < N; ++i) {
      CounterRng rng(100 + cls, i);
      const double cz = 2 * rng.uniform() - 1, phi = 2 * kPi * rng.uniform();
      if (cz >= 0) continue;
      const double sz = std::sqrt(1 - cz * cz);
      const Vec3 d(sz * std::cos(phi), sz * std::sin(phi), cz);
      Photon p;
      p.r = light + d * (light.z / -cz);
      p.r.z = 0;
      p.dir = d;
      p.normal = {0, 0, 1};
      p.power = 4 * kPi * I / N;
      p.index = i;
      p.viaSpecular = cls == 1;
      p.diffuseBounces = cls == 2 ? 1 : 0;
      photons.push_back(p);
    }
  const PhotonMaps maps = PhotonMaps::build(photons);
  REQUIRE(maps.direct.size() > N / 3);
  RenderInputs in = inputs({std::make_shared<HomogeneousMedium>(1.0)},
                           {object(ShapeType::Plane, {}, {0, 0, 1}, 0, 0, 0, SurfaceKind::Diffuse, rho)}, box);
  in.maps = &maps;
  RenderSettings s;
  s.direct.k = s.caustic.k = s.global.k = 100;
  const Camera cam = downCamera({0, 0, 2}, 16, 28);
  const CameraImage img = renderCamera(cam, in, s);
  for (int part : {Caustic, DirectLight, Secondary}) {
    std::vector<double> ratio;
    for (int py = 0; py < cam.height; ++py)
      for (int px = 0; px < cam.width; ++px) {
        const Vec3 d = centreDirection(cam, px, py);
        const Vec3 x = cam.position + d * (2.0 / -d.z);
        ratio.push_back(img.parts[part][std::size_t(py) * cam.width + px] / planeRadiance(x, light, I, rho));
      }
    double var = 0;
    const double m = mean(ratio);
    for (double r : ratio) var += (r - m) * (r - m);
    const double spread = std::sqrt(var / (ratio.size() - 1));
    INFO(imagePartName(part) << ": mean ratio " << m << ", spread " << spread << " (1/sqrt(k-2) = "
                             << 1 / std::sqrt(98.0) << ")");
    CHECK(m == Approx(1.0).margin(4 / std::sqrt(98.0 * ratio.size()) + 0.005));
    CHECK(spread == Approx(1 / std::sqrt(98.0)).epsilon(0.3));
  }
  CHECK(img.parts[DirectVision] == std::vector<double>(img.parts[0].size(), 0.0));
}

TEST_CASE("Camera: a Lambertian disk light seen directly and lighting the plane", "[camera]") {
  // Disk of radius R at height h facing down, radiance Le: on its axis E = pi Le R^2 / (h^2 + R^2).
  const double R = 0.3, h = 1.0, Le = 2.0, rho = 0.9;
  const Box box{{-3, -3, -1}, {3, 3, 3}};
  RenderInputs in = inputs({std::make_shared<HomogeneousMedium>(1.0)},
                           {object(ShapeType::Plane, {}, {0, 0, 1}, 0, 0, 0, SurfaceKind::Diffuse, rho)}, box);
  in.lights.push_back(std::make_shared<DiskLight>(Vec3(0, 0, h), Vec3(0, 0, -1), R, Le));
  SECTION("irradiance on the axis") {
    Camera cam;  // looking at the origin from the side, under the disk
    cam.position = {1.5, 0, 0.5};
    cam.lookAt = {0, 0, 0};
    cam.up = {0, 0, 1};
    cam.width = cam.height = 1;
    cam.fovDeg = 0.01;
    cam.samples = 20000;
    const CameraImage img = renderCamera(cam, in, RenderSettings{});
    const double E = kPi * Le * R * R / (h * h + R * R);
    CHECK(img.parts[DirectLight][0] == Approx(rho / kPi * E).epsilon(0.01));
  }
  SECTION("a large disk close to the plane: multiple importance sampling lowers the noise") {
    RenderInputs big = in;
    const double Rb = 2.0, hb = 0.2;
    big.lights = {std::make_shared<DiskLight>(Vec3(0, 0, hb), Vec3(0, 0, -1), Rb, Le)};
    Camera cam;  // 1600 pixels that all look at (nearly) the origin: one sample each
    cam.position = {0.15, 0, 0.1};
    cam.lookAt = {0, 0, 0};
    cam.up = {0, 0, 1};
    cam.width = cam.height = 40;
    cam.fovDeg = 0.01;
    cam.samples = 1;
    const double exact = rho / kPi * kPi * Le * Rb * Rb / (hb * hb + Rb * Rb);
    double spread[2];
    for (int mis = 0; mis < 2; ++mis) {
      RenderSettings s;
      s.mis = mis == 1;
      const auto v = renderCamera(cam, big, s).parts[DirectLight];
      const double m = mean(v);
      double var = 0;
      for (double x : v) var += (x - m) * (x - m);
      spread[mis] = std::sqrt(var / (v.size() - 1));
      INFO("mis " << mis << ": mean " << m << " exact " << exact << " spread " << spread[mis]);
      CHECK(m == Approx(exact).margin(4 * spread[mis] / std::sqrt(double(v.size()))));
    }
    INFO("spread without MIS " << spread[0] << ", with " << spread[1]);
    CHECK(spread[1] < 0.5 * spread[0]);
  }
  SECTION("seen directly from below") {
    Camera cam = downCamera({0.05, 0, 0.2}, 9, 20);
    cam.lookAt = cam.position + Vec3(0, 0, 1);  // looking up at the disk
    const CameraImage img = renderCamera(cam, in, RenderSettings{});
    for (double v : img.parts[DirectVision]) CHECK(v == Approx(Le).epsilon(1e-12));
  }
}

TEST_CASE("Camera: a thin lens focused on the plane sees it as the pinhole does", "[camera]") {
  const Box box{{-3, -3, -1}, {3, 3, 3}};
  const Vec3 light(0.3, 0.2, 0.8);
  RenderInputs in = inputs({std::make_shared<HomogeneousMedium>(1.0)},
                           {object(ShapeType::Plane, {}, {0, 0, 1}, 0, 0, 0, SurfaceKind::Diffuse, 0.5)}, box);
  in.lights.push_back(std::make_shared<IsotropicPointLight>(light, 1.0));
  Camera pin = downCamera({0, 0, 2}, 12, 30);
  Camera lens = pin;
  lens.projection = Projection::ThinLens;
  lens.aperture = 0.2;
  lens.focusDistance = 2.0;  // the plane
  lens.samples = 8;
  const auto a = renderCamera(pin, in, RenderSettings{}).total();
  const auto b = renderCamera(lens, in, RenderSettings{}).total();
  for (std::size_t i = 0; i < a.size(); ++i) CHECK(b[i] == Approx(a[i]).epsilon(1e-9));
  // Focused elsewhere the lens blurs: the brightest pixel gets darker.
  lens.focusDistance = 0.7;
  const auto c = renderCamera(lens, in, RenderSettings{}).total();
  CHECK(*std::max_element(c.begin(), c.end()) < 0.995 * *std::max_element(a.begin(), a.end()));
}

TEST_CASE("Camera: a parabolic fiber images a point after half a pitch where the exact ray says", "[camera]") {
  // n^2 = n0^2 (1 - g^2 r^2) along z; a pinhole at (x0, 0, 0) inside looks along +z. A diffuse
  // disk of radius a centred on the paraxial image (-x0, 0, pi n(x0) / W), W = n0 g, is seen by
  // exactly the pixels whose exact ray x(t) = x0 cos Wt + Tx0/W sin Wt lands within a of it
  // (a straight ray would land nowhere near it).
  const double n0 = 1.5, g = std::sqrt((1 - (1.45 * 1.45) / (n0 * n0)) / 0.25), W = n0 * g;
  const double x0 = 0.1, a = 0.05, E = 1.0, rho = 0.8;
  const double nP = n0 * std::sqrt(1 - g * g * x0 * x0);
  const double zh = kPi * nP / W;
  const Vec3 centre(-x0, 0, zh);
  const Box box{{-1, -1, -0.1}, {1, 1, zh + 0.5}};
  RenderInputs in = inputs({std::make_shared<ParabolicMedium>(n0, g, Vec3(), Vec3(0, 0, 1))},
                           {object(ShapeType::Disk, centre, {0, 0, -1}, a, 0, 0, SurfaceKind::Diffuse, rho)}, box);
  in.trace.step = 0.01;
  // Caustic photons uniform on the disk's lit face: E = 1 W/mm^2.
  const std::size_t N = 200000;
  PhotonList ps;
  for (std::size_t i = 0; i < N; ++i) {
    CounterRng rng(9, i);
    const double r = a * std::sqrt(rng.uniform()), phi = 2 * kPi * rng.uniform();
    Photon p;
    p.r = centre + Vec3(r * std::cos(phi), r * std::sin(phi), 0);
    p.normal = {0, 0, -1};
    p.power = E * kPi * a * a / N;
    p.viaSpecular = true;
    ps.push_back(p);
  }
  const PhotonMaps maps = PhotonMaps::build(ps);
  in.maps = &maps;
  Camera cam;
  cam.position = {x0, 0, 0};
  cam.lookAt = {x0, 0, 1};
  cam.up = {0, 1, 0};
  cam.fovDeg = 30;
  cam.width = cam.height = 25;
  cam.samples = 1;
  cam.jitter = false;
  const CameraImage img = renderCamera(cam, in, RenderSettings{});
  int seen = 0, dark = 0, mismatched = 0;
  std::vector<double> inner;
  for (int py = 0; py < cam.height; ++py)
    for (int px = 0; px < cam.width; ++px) {
      CounterRng unused(0, 0);
      const Seed sd = cam.ray(px, py, unused);  // the centre ray (no jitter)
      const Vec3 T0 = sd.direction * nP;
      const double t = zh / T0.z;
      const double xl = x0 * std::cos(W * t) + T0.x / W * std::sin(W * t);
      const double yl = T0.y / W * std::sin(W * t);
      const double d = std::hypot(xl - centre.x, yl - centre.y);
      const double v = img.parts[Caustic][std::size_t(py) * cam.width + px];
      if (std::fabs(d - a) < 0.002) continue;  // too close to the rim to call
      if (d < a) {
        ++seen;
        if (!(v > 0)) ++mismatched;
        const double npt = n0 * std::sqrt(1 - g * g * (xl * xl + yl * yl));
        if (d < a - 0.005) inner.push_back(v / (rho / kPi * E * (nP / npt) * (nP / npt)));
      } else {
        ++dark;
        if (v != 0) ++mismatched;
      }
    }
  INFO("pixels seeing the disk " << seen << ", dark " << dark << ", inner " << inner.size());
  CHECK(mismatched == 0);
  CHECK(seen > 100);
  CHECK(dark > 50);
  CHECK(mean(inner) == Approx(1.0).margin(0.03));
}

TEST_CASE("Camera: the same seed gives the same image on 1 and 2 threads (bitwise)", "[camera]") {
  const Box box{{-3, -3, -1}, {3, 3, 3}};
  RenderInputs in = inputs(
      {std::make_shared<HomogeneousMedium>(1.0), std::make_shared<HomogeneousMedium>(1.5)},
      {object(ShapeType::Plane, {}, {0, 0, 1}, 0, 0, 0, SurfaceKind::Diffuse, 0.7),
       object(ShapeType::Sphere, {0.1, 0, 0.4}, {0, 0, 1}, 0.35, 1, 0, SurfaceKind::Dielectric)},
      box);
  in.lights.push_back(std::make_shared<IsotropicPointLight>(Vec3(0.5, 0.5, 1.5), 1.0));
  in.lights.push_back(std::make_shared<DiskLight>(Vec3(0, 0.3, 1.0), Vec3(0, 0, -1), 0.25, 3.0));
  PhotonList ps;
  for (std::size_t i = 0; i < 20000; ++i) {
    CounterRng rng(4, i);
    Photon p;
    p.r = {4 * rng.uniform() - 2, 4 * rng.uniform() - 2, 0};
    p.normal = {0, 0, 1};
    p.power = 1e-4;
    p.viaSpecular = rng.uniform() < 0.5;
    p.diffuseBounces = rng.uniform() < 0.3 ? 1 : 0;
    ps.push_back(p);
  }
  const PhotonMaps maps = PhotonMaps::build(ps);
  in.maps = &maps;
  Camera cam;
  cam.projection = Projection::ThinLens;
  cam.aperture = 0.03;
  cam.position = {0.3, -1.5, 0.7};
  cam.lookAt = {0, 0, 0.4};
  cam.fovDeg = 60;
  cam.up = {0, 0, 1};
  cam.width = 20;
  cam.height = 14;
  cam.samples = 3;
  for (FresnelMode mode : {FresnelMode::Random, FresnelMode::Split}) {
    RenderSettings s;
    s.fresnel = mode;
    s.seed = 42;
    s.threads = 1;
    const CameraImage a = renderCamera(cam, in, s);
    s.threads = 2;
    const CameraImage b = renderCamera(cam, in, s);
    for (int k = 0; k < kImageParts; ++k) CHECK(a.parts[k] == b.parts[k]);
    CHECK(a.eyePaths == b.eyePaths);
    double dv = 0;
    for (double v : a.parts[DirectVision]) dv += v;
    CHECK(dv > 0);  // the disk light is in view
    s.seed = 43;
    const CameraImage c = renderCamera(cam, in, s);
    CHECK(c.parts[Caustic] != a.parts[Caustic]);  // another seed, other samples
  }
}

#include "grin/error.h"
#include "grin/scene.h"

namespace {
std::string cameraScene(const std::string& cameras, const std::string& extra = "") {
  return R"({"bounds": {"min": [-1, -1, -1], "max": [1, 1, 1]}, "medium": {"type": "homogeneous", "n": 1},
             "cameras": )" + cameras + extra + "}";
}
std::string cameraError(const std::string& text) {
  try {
    parseScene(text, "cam.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST_CASE("Scene cameras: parsed, and every fault named by file and field", "[camera][scene]") {
  const Scene s = parseScene(cameraScene(
      R"([{"name": "top", "position": [0, 0, 0.9], "look_at": [0, 0, 0], "fov_deg": 30,
           "resolution": [32, 16], "samples": 2, "exposure": "auto"},
          {"type": "thin_lens", "position": [0.5, 0, 0.5], "look_at": [0, 0, 0], "up": [0, 0, 1],
           "aperture": 0.01, "focus_distance": 0.7, "exposure": 2, "jitter": false}])",
      R"(, "seed": 5, "camera_settings": {"k": 40, "fresnel": "random", "progressive": {"passes": 4, "radius": 0.05}})"));
  REQUIRE(s.cameras.size() == 2);
  CHECK(s.seeds.empty());  // a camera scene needs no seeds
  CHECK(s.cameras[0].name == "top");
  CHECK(s.cameras[0].width == 32);
  CHECK(s.cameras[0].height == 16);
  CHECK(s.cameras[0].exposure == 0);
  CHECK(s.cameras[1].name == "camera1");
  CHECK(s.cameras[1].projection == Projection::ThinLens);
  CHECK(s.cameras[1].focusDistance == 0.7);
  CHECK_FALSE(s.cameras[1].jitter);
  CHECK(s.cameraSettings.global.k == 40);
  CHECK(s.cameraSettings.fresnel == FresnelMode::Random);
  CHECK(s.cameraSettings.seed == 5);
  CHECK(s.progressive.passes == 4);

  const std::string ok = R"("position": [0, 0, 0.9], "look_at": [0, 0, 0])";
  CHECK(cameraError(cameraScene("[{" + ok + R"(, "fov": 30}])")) ==
        "cam.json: /cameras/0: unknown field \"fov\" (allowed here: aperture, exposure, focus_distance, "
        "fov_deg, jitter, look_at, name, position, resolution, samples, type, up)");
  CHECK(cameraError(cameraScene("[{" + ok + R"(, "fov_deg": 180}])")) == "cam.json: /cameras/0/fov_deg: must be in (0, 180)");
  CHECK(cameraError(cameraScene("[{" + ok + R"(, "resolution": [0, 10]}])")) ==
        "cam.json: /cameras/0/resolution/0: must be between 1 and 16384, got 0");
  CHECK(cameraError(cameraScene("[{" + ok + R"(, "up": [0, 0, 1]}])")) ==
        "cam.json: /cameras/0/up: \"up\" must not be parallel to the view direction");
  CHECK(cameraError(cameraScene(R"([{"position": [0, 0, 0], "look_at": [0, 0, 0]}])")) ==
        "cam.json: /cameras/0/look_at: must differ from /position");
  CHECK(cameraError(cameraScene("[{" + ok + R"(, "type": "thin_lens"}])")) ==
        "cam.json: /cameras/0: a thin_lens camera needs \"aperture\" (the lens radius)");
  CHECK(cameraError(cameraScene("[{" + ok + R"(, "type": "fisheye"}])")) ==
        "cam.json: /cameras/0/type: unknown camera type \"fisheye\" (known: pinhole, thin_lens)");
  CHECK(cameraError(cameraScene("[{" + ok + R"(, "name": "a"}, {)" + ok + R"(, "name": "a"}])")) ==
        "cam.json: /cameras/1/name: another camera has this name");
  CHECK(cameraError(cameraScene("[{" + ok + R"(, "name": "../x"}])")) ==
        "cam.json: /cameras/0/name: must be a plain file name (no '/', not starting with '.')");
  CHECK(cameraError(cameraScene("[{" + ok + "}]", R"(, "camera_settings": {"fresnel": "both"})")) ==
        "cam.json: /camera_settings/fresnel: unknown mode \"both\" (known: split, random)");
  CHECK(cameraError(cameraScene("[{" + ok + "}]", R"(, "camera_settings": {"estimator": "knn"})")) ==
        "cam.json: /camera_settings/estimator: unknown estimator \"knn\" (known: progressive, k_nearest)");
  CHECK(cameraError(cameraScene("[{" + ok + "}]",
                                R"(, "camera_settings": {"estimator": "k_nearest", "progressive": {"passes": 3}})")) ==
        "cam.json: /camera_settings/progressive: the k_nearest estimator takes no progressive settings");
  CHECK(cameraError(cameraScene("[{" + ok + "}]", R"(, "camera_settings": {"progressive": {"alpha": 1}})")) ==
        "cam.json: /camera_settings/progressive/alpha: must be in (0, 1)");
}

TEST_CASE("Camera: progressive photon mapping converges on the analytic radiance", "[camera]") {
  // A point source low over the plane (h 0.3: E falls by half within 0.23): a wide first radius is
  // biased; the passes shrink it. Each pass emits the full power 4 pi I as direct photons.
  const Box box{{-3, -3, -1}, {3, 3, 3}};
  const double rho = 0.5, I = 1.0, h = 0.3;
  const Vec3 light(0, 0, h);
  RenderInputs in = inputs({std::make_shared<HomogeneousMedium>(1.0)},
                           {object(ShapeType::Plane, {}, {0, 0, 1}, 0, 0, 0, SurfaceKind::Diffuse, rho)}, box);
  const std::size_t M = 20000;
  auto pass = [&](int i) {
    PhotonList ps;
    for (std::size_t j = 0; j < M; ++j) {
      CounterRng rng(77, std::uint64_t(i) * M + j);
      const double cz = 2 * rng.uniform() - 1, phi = 2 * kPi * rng.uniform();
      if (cz >= 0) continue;
      const double sz = std::sqrt(1 - cz * cz);
      Photon p;
      p.r = light + Vec3(sz * std::cos(phi), sz * std::sin(phi), cz) * (h / -cz);
      p.r.z = 0;
      p.normal = {0, 0, 1};
      p.power = 4 * kPi * I / M;
      ps.push_back(p);
    }
    return ps;
  };
  const Camera cam = downCamera({0, 0, 1}, 8, 20);
  auto error = [&](int passes) {
    const CameraImage img = renderCameraProgressive(cam, in, RenderSettings{}, passes, 0.7, 0.2, pass);
    double m = 0;
    for (int py = 0; py < cam.height; ++py)
      for (int px = 0; px < cam.width; ++px) {
        const Vec3 d = centreDirection(cam, px, py);
        const Vec3 x = cam.position + d * (1.0 / -d.z);
        m += img.parts[DirectLight][std::size_t(py) * cam.width + px] / planeRadiance(x, light, I, rho);
      }
    return std::fabs(m / (cam.width * cam.height) - 1);
  };
  const double e1 = error(1), e20 = error(20), e400 = error(400);
  INFO("mean relative error after 1, 20, 400 passes: " << e1 << " " << e20 << " " << e400);
  CHECK(e1 > 0.1);
  CHECK(e20 < e1);
  CHECK(e400 < e20);
  CHECK(e400 < 0.04);  // the smoothing bias left at the final radius
}

TEST_CASE("Camera: an \"up\" near the view direction is judged by one rule, from a scene file and from the API",
          "[camera][scene][errors]") {
  // Looking down -z from (0, 0, 0.9); "up" tilted from the view axis by an angle of sine s.
  const auto upAt = [](double s) { return Vec3(s, 0, 1); };
  const auto json = [](double s) {
    std::ostringstream t;
    t.precision(17);
    t << R"([{"position": [0, 0, 0.9], "look_at": [0, 0, 0], "resolution": [2, 2], "samples": 1, "up": [)" << s
      << ", 0, 1]}]";
    return t.str();
  };
  const Box box{{-1, -1, -1}, {1, 1, 1}};
  RenderInputs in = inputs({std::make_shared<HomogeneousMedium>(1.0)},
                           {object(ShapeType::Plane, {}, {0, 0, 1}, 0, 0, 0, SurfaceKind::Diffuse, 0.5)}, box);
  Camera cam = downCamera({0, 0, 0.9}, 2, 40);
  const auto apiError = [&](double s) {
    cam.up = upAt(s);
    try {
      renderCamera(cam, in, RenderSettings{});
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  // Rejected below a sine of 1e-9 (here 1e-10 and 0), with the same words both ways.
  for (double s : {1e-10, 0.0}) {
    CAPTURE(s);
    const std::string api = apiError(s);
    CHECK(api == "up: \"up\" must not be parallel to the view direction");
    CHECK(cameraError(cameraScene(json(s))) == "cam.json: /cameras/0/" + api);
  }
  // Accepted above it, both ways.
  for (double s : {1e-8, 1e-3}) {
    CAPTURE(s);
    CHECK(apiError(s).empty());
    CHECK(cameraError(cameraScene(json(s))).empty());
  }
  // A zero "up" from the API has no frame either (a scene file cannot give one: "up" must be non-zero).
  cam.up = Vec3(0, 0, 0);
  CHECK_THROWS_WITH(renderCamera(cam, in, RenderSettings{}), "up: \"up\" must not be parallel to the view direction");
}
