// Camera images from progressive photon mapping, the default estimator (docs/rendering.md):
// the direct light of a point source on a plane per pixel against E = I cos(theta) / r^2 with the
// reported noise honest; caustic flux conserved by the density estimate; on a glass ball's
// focused caustic, the radius shrinking at the documented rate and the smoothing bias with it.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

#include "grin/light/camera.h"
#include "grin/light/photon_tracer.h"
#include "grin/light/scene_lights.h"
#include "grin/random.h"
#include "grin/scene.h"

using namespace grin;

namespace {

/// Pass i's photons of a scene: seeds independent of each other and of the scene's own.
std::function<PhotonList(int)> passes(const Scene& scene, std::int64_t photons, std::uint64_t salt) {
  return [&scene, photons, salt](int i) {
    PhotonSettings p;
    p.photons = photons;
    p.seed = mix64(salt * 1000003ULL + static_cast<std::uint64_t>(i));
    return renderPhotons(scene, p).photons;
  };
}
}  // namespace

TEST_CASE("Progressive (default): direct light of a point source on a plane, per pixel, with honest noise",
          "[camera][progressive]") {
  // I = 1 W/sr at 0.5 over a plane of albedo 0.5, no shadow rays: the direct map alone.
  const Scene scene = parseScene(R"({"units": "m", "bounds": {"min": [-2, -2, -1], "max": [2, 2, 2]},
    "medium": {"type": "homogeneous", "n": 1},
    "objects": [{"name": "floor", "surface": "diffuse", "albedo": 0.5,
                 "shape": {"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1]}}],
    "sources": [{"type": "point", "position": [0, 0, 0.5], "power": 12.566370614359172,
                 "distribution": {"type": "isotropic"}}],
    "cameras": [{"name": "c", "position": [0, 0, 1.5], "look_at": [0, 0, 0], "fov_deg": 70,
                 "resolution": [12, 12], "samples": 1, "jitter": false}],
    "camera_settings": {"shadow_rays": false}})",
                                 "plane.json");
  REQUIRE(scene.progressive.enabled);  // the default
  const Camera& cam = scene.cameras[0];
  const RenderInputs in = cameraInputs(scene);
  REQUIRE(in.lights.empty());
  const CameraImage img = renderCameraProgressive(cam, in, scene.cameraSettings, scene.progressive,
                                                  passes(scene, 20000, 1));
  CHECK(img.stopReason == "quality");
  const PartConvergence& c = img.convergence[DirectLight];
  CHECK(c.photonMap);
  CHECK(c.noisePhotons <= scene.progressive.quality);
  double ratio = 0, chi2 = 0;
  for (int py = 0; py < cam.height; ++py)
    for (int px = 0; px < cam.width; ++px) {
      CounterRng rng(0, 0);
      const Seed sd = cam.ray(px, py, rng);
      const Vec3 x = sd.origin + sd.direction * (sd.origin.z / -sd.direction.z);
      const Vec3 d = Vec3(0, 0, 0.5) - x;
      const double r = norm(d), E = 1.0 * (d.z / r) / (r * r), L = 0.5 / kPi * E;
      const std::size_t p = std::size_t(py) * cam.width + px;
      ratio += img.parts[DirectLight][p] / L;
      const double sigma = img.photonSigma[DirectLight][p];
      REQUIRE(sigma > 0);
      chi2 += std::pow((img.parts[DirectLight][p] - L) / sigma, 2);
    }
  const int n = cam.width * cam.height;
  ratio /= n;
  chi2 /= n;
  INFO("passes " << img.passes << ", mean ratio " << ratio << ", chi2/dof " << chi2 << ", noise "
                 << c.noisePhotons << ", radius median " << c.radiusMedian);
  CHECK(std::fabs(ratio - 1) < 0.01);
  // The spread of the passes is the noise: chi^2 per pixel near 1 (bias would raise it).
  CHECK(chi2 > 0.4);
  CHECK(chi2 < 2.0);
}

TEST_CASE("Progressive density estimation conserves a glass ball's caustic flux on the floor",
          "[camera][progressive]") {
  // The caustic irradiance summed over a fine grid of floor points (cell h^2) equals the flux of
  // the caustic photons landing in the grid's square: each photon is spread over the discs of
  // the points around it, pi R^2 / h^2 of them, each dividing by pi R^2.
  const Scene scene = loadScene(GRIN_DATA_DIR "/scenes/glass_ball_camera.json");
  const auto pass = passes(scene, 40000, 2);
  const double h = 0.01, half = 1.0, alpha = 0.7;
  const int n = static_cast<int>(std::lround(2 * half / h));
  std::vector<ProgressivePoint> pts;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      ProgressivePoint q;
      q.x = {-half + (i + 0.5) * h, -half + (j + 0.5) * h, 0};
      q.n = {0, 0, 1};
      q.radius = 0.03;
      pts.push_back(q);
    }
  DensitySettings s;
  const int P = 6;
  double flux = 0;
  for (int i = 0; i < P; ++i) {
    const PhotonMaps maps = PhotonMaps::build(pass(i), false);
    for (const StoredPhoton& ph : maps.caustic.photons())
      if (std::fabs(ph.r[0]) < half && std::fabs(ph.r[1]) < half) flux += ph.power;
    for (auto& q : pts) progressiveUpdate(q, maps.caustic, alpha, s);
  }
  flux /= P;
  double integral = 0;
  for (const auto& q : pts) integral += q.irradiance() * h * h;
  INFO("caustic flux in the square " << flux << " W, integrated irradiance " << integral << " W");
  REQUIRE(flux > 0.1);
  CHECK(std::fabs(integral / flux - 1) < 0.01);
}

TEST_CASE("Progressive photon mapping on a glass ball's focused caustic: radius and bias fall at the documented rate",
          "[camera][progressive]") {
  // Points on the floor across the caustic the ball focuses into its shadow. Documented rate
  // (docs/rendering.md): R_i^2 ~ i^(alpha - 1) where photons keep arriving; the smoothing
  // bias is (R^2 / 8) laplacian(E), so it falls with R^2. The bias is measured against bin
  // averages of the same photons (flux into a 2 cm cell over its area: unbiased for the cell):
  // the PPM estimate averaged over the cell differs from it only by what the discs carry across
  // the cell's edges, which shrinks with R.
  const Scene scene = loadScene(GRIN_DATA_DIR "/scenes/glass_ball_camera.json");
  const auto pass = passes(scene, 40000, 3);
  const double alpha = 0.7, cell = 0.02, h = 0.004;
  const int cellsPerSide = 20, sub = static_cast<int>(std::lround(cell / h));
  // The caustic's centre: its brightest cell in a first pass.
  Vec3 centre;
  {
    const PhotonMaps m = PhotonMaps::build(pass(1000), false);
    double best = 0;
    for (const StoredPhoton& a : m.caustic.photons()) {
      double f = 0;
      for (const StoredPhoton& b : m.caustic.photons())
        if (std::fabs(a.r[0] - b.r[0]) < 0.02 && std::fabs(a.r[1] - b.r[1]) < 0.02) f += b.power;
      if (f > best) {
        best = f;
        centre = a.position();
      }
    }
  }
  const double x0 = centre.x - 0.5 * cellsPerSide * cell, y0 = centre.y - 0.5 * cellsPerSide * cell;
  const int n = cellsPerSide * sub;
  std::vector<ProgressivePoint> pts;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      ProgressivePoint q;
      q.x = {x0 + (i + 0.5) * h, y0 + (j + 0.5) * h, 0};
      q.n = {0, 0, 1};
      q.radius = 0.03;
      pts.push_back(q);
    }
  const int cells = cellsPerSide * cellsPerSide;
  std::vector<double> binFlux(cells, 0.0);
  DensitySettings s;
  auto leakage = [&](int done) {  // L1 difference of the cell averages, relative to the flux
    std::vector<double> ppm(cells, 0.0);
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i)
        ppm[(j / sub) * cellsPerSide + i / sub] += pts[std::size_t(j) * n + i].irradiance() * h * h;
    double d = 0, f = 0;
    for (int k = 0; k < cells; ++k) {
      d += std::fabs(ppm[k] - binFlux[k] / done);
      f += binFlux[k] / done;
    }
    return d / f;
  };
  // The rate holds where photons keep arriving (N >> 1): the points with at least 20 photons
  // kept after the first 4 passes, the caustic's bright part.
  std::vector<std::size_t> bright;
  auto medianR2 = [&] {
    if (bright.empty())
      for (std::size_t k = 0; k < pts.size(); ++k)
        if (pts[k].photons >= 20) bright.push_back(k);
    std::vector<double> r;
    for (std::size_t k : bright) r.push_back(pts[k].radius * pts[k].radius);
    std::nth_element(r.begin(), r.begin() + r.size() / 2, r.end());
    return r[r.size() / 2];
  };
  std::vector<double> leak, r2;
  const int checkpoints[] = {4, 16, 64};
  int next = 0;
  for (int i = 0; i < 64; ++i) {
    const PhotonMaps maps = PhotonMaps::build(pass(i), false);
    for (const StoredPhoton& ph : maps.caustic.photons()) {
      const int ci = static_cast<int>(std::floor((ph.r[0] - x0) / cell)), cj = static_cast<int>(std::floor((ph.r[1] - y0) / cell));
      if (ci >= 0 && ci < cellsPerSide && cj >= 0 && cj < cellsPerSide) binFlux[cj * cellsPerSide + ci] += ph.power;
    }
    for (auto& q : pts) progressiveUpdate(q, maps.caustic, alpha, s);
    if (i + 1 == checkpoints[next]) {
      leak.push_back(leakage(i + 1));
      r2.push_back(medianR2());
      ++next;
      if (next == 3) break;
    }
  }
  const double slope = std::log(r2[2] / r2[0]) / std::log(16.0);
  INFO("caustic centre " << centre.x << " " << centre.y << "; median R^2 after 4, 16, 64 passes " << r2[0] << " "
                         << r2[1] << " " << r2[2] << " (slope " << slope << ", documented " << alpha - 1
                         << "); edge leakage " << leak[0] << " " << leak[1] << " " << leak[2]);
  CHECK(slope == Approx(alpha - 1).margin(0.06));
  CHECK(leak[1] < leak[0]);
  CHECK(leak[2] < leak[1]);
  // The leakage falls between R (an edge effect) and R^2 (smoothing of a curved field).
  INFO("bright points " << bright.size());
  CHECK(leak[2] / leak[0] < std::sqrt(r2[2] / r2[0]) + 0.1);
  CHECK(leak[2] / leak[0] > r2[2] / r2[0] - 0.1);
}
