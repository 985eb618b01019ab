// Light transport: sources, photon tracing, receivers, energy budgets. Each case
// states a law of radiometry or optics and checks the photon estimate against it within photon
// noise (z-scores, chi-square), or an identity (energy budget, thread independence) exactly.
#include <catch2/catch.hpp>

#include <sys/resource.h>

#include <cmath>
#include <functional>
#include <sstream>
#include <string>

#include "grin/error.h"
#include "grin/light/photon_tracer.h"
#include "grin/light/spectrum.h"
#include "grin/media/dispersive.h"
#include "grin/scene.h"

using namespace grin;

namespace {

std::string errorOf(const std::string& text) {
  try {
    parseScene(text, "s.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "(accepted)";
}

RenderResult run(const Scene& s, std::int64_t photons, std::uint64_t seed = 1, int threads = 0) {
  PhotonSettings ps;
  ps.photons = photons;
  ps.seed = seed;
  ps.threads = threads;
  return renderPhotons(s, ps);
}

/// A point source of 1 W at the origin in vacuum (units m), a receiver plane z = d with a
/// 2 x 2 m grid of 20 x 20 pixels.
std::string pointScene(const std::string& distribution, double d) {
  return R"({"units": "m", "bounds": {"min": [-3, -3, -3], "max": [3, 3, 3]},
    "medium": {"type": "homogeneous", "n": 1},
    "objects": [{"name": "screen", "shape": {"type": "plane", "point": [0, 0, )" + std::to_string(d) +
         R"(], "normal": [0, 0, 1]}, "surface": "receiver"}],
    "sources": [{"type": "point", "position": [0, 0, 0], "axis": [0, 0, 1], "power": 1,
                 "distribution": )" + distribution + R"(}],
    "receivers": [{"object": "screen", "u": [1, 0, 0], "size": [2, 2], "pixels": [20, 20]}]})";
}

/// Pixel-averaged analytic irradiance E = I(theta) cos(theta) / r^2 on the plane z = d (8 x 8
/// midpoint sub-samples per pixel).
double pixelIrradiance(const ReceiverSpec& r, int ix, int iy, double d,
                       const std::function<double(double)>& I) {
  double sum = 0;
  const int m = 8;
  for (int a = 0; a < m; ++a)
    for (int b = 0; b < m; ++b) {
      const double x = -r.width / 2 + (ix + (a + 0.5) / m) * r.pixelWidth();
      const double y = -r.height / 2 + (iy + (b + 0.5) / m) * r.pixelHeight();
      const double r2 = x * x + y * y + d * d, c = d / std::sqrt(r2);
      sum += I(std::acos(c)) * c / r2;
    }
  return sum / (m * m);
}

struct ChiSquare {
  double chi2 = 0;
  int dof = 0;
  double reduced() const { return chi2 / dof; }
};

/// Chi-square of a receiver image against the analytic irradiance, with the binomial variance
/// of the photon count each pixel expects (N photons of power P / N).
ChiSquare chiSquare(const ReceiverImage& img, double d, double P, std::int64_t N,
                    const std::function<double(double)>& I) {
  ChiSquare c;
  const double A = img.pixelAreaM2, w = P / double(N);
  for (int iy = 0; iy < img.spec.ny; ++iy)
    for (int ix = 0; ix < img.spec.nx; ++ix) {
      const double E = pixelIrradiance(img.spec, ix, iy, d, I);
      const double p = E * A / P;  // probability that one photon lands in the pixel
      const double measured = img.irradiance[std::size_t(iy) * img.spec.nx + ix];
      if (p == 0) {  // no light expected: none may arrive
        if (measured > 0) c.chi2 = INFINITY;
        continue;
      }
      const double sigma = w * std::sqrt(double(N) * p * (1 - p)) / A;
      const double z = (measured - E) / sigma;
      c.chi2 += z * z;
      ++c.dof;
    }
  return c;
}

}  // namespace

TEST_CASE("point source in vacuum: inverse-square and cosine laws within photon noise", "[light]") {
  const double d = 1.0;
  const std::int64_t N = 400000;
  SECTION("isotropic: E = (P / 4 pi) cos(theta) / r^2") {
    const Scene s = parseScene(pointScene(R"({"type": "isotropic"})", d));
    const RenderResult r = run(s, N);
    const auto I = [](double) { return 1.0 / (4 * kPi); };
    const ChiSquare c = chiSquare(r.receivers[0], d, 1.0, N, I);
    INFO("chi2/dof " << c.reduced() << " over " << c.dof << " pixels");
    // 400 degrees of freedom: chi2/dof has standard deviation sqrt(2/400) = 0.071.
    CHECK(c.reduced() > 1 - 4 * 0.071);
    CHECK(c.reduced() < 1 + 4 * 0.071);
    // The photon-noise estimate of the run matches the binomial one (pixel at the centre).
    const auto& img = r.receivers[0];
    const std::size_t mid = 10 * 20 + 10;
    const double p = pixelIrradiance(img.spec, 10, 10, d, I) * img.pixelAreaM2;
    const double sigmaExpected = std::sqrt(double(N) * p * (1 - p)) / double(N) / img.pixelAreaM2;
    CHECK(img.sigma[mid] == Approx(sigmaExpected).epsilon(0.1));
    // Power on the 2 x 2 square: P Omega / 4 pi, Omega = 4 asin(a^2 / (a^2 + d^2)), a = 1.
    const double frac = 4 * std::asin(0.5) / (4 * kPi);
    const double sig = std::sqrt(frac * (1 - frac) / N);
    CHECK(std::fabs(img.powerOnGrid - frac) < 4 * sig);
    // The energy budget closes to rounding.
    const EnergyBudget b = r.total();
    CHECK(b.emitted == Approx(1.0).epsilon(1e-12));
    CHECK(std::fabs(b.relativeImbalance()) < 1e-12);
    CHECK(b.received + b.escaped == Approx(1.0).epsilon(1e-12));
  }
  SECTION("Lambertian: E = (P cos(theta) / pi) cos(theta) / r^2") {
    const Scene s = parseScene(pointScene(R"({"type": "lambertian"})", d));
    const RenderResult r = run(s, N, 7);
    const ChiSquare c = chiSquare(r.receivers[0], d, 1.0, N, [](double t) { return std::cos(t) / kPi; });
    INFO("chi2/dof " << c.reduced());
    CHECK(c.reduced() > 1 - 4 * 0.071);
    CHECK(c.reduced() < 1 + 4 * 0.071);
    CHECK(std::fabs(r.total().relativeImbalance()) < 1e-12);
  }
  SECTION("a table reproducing a cone of 30 degrees") {
    const Scene s = parseScene(pointScene(
        R"({"type": "table", "angles_deg": [0, 30, 30.0001, 90], "intensity": [1, 1, 0, 0]})", d));
    const RenderResult r = run(s, N, 3);
    const double I0 = 1.0 / (2 * kPi * (1 - std::cos(30 * kPi / 180)));
    const ChiSquare c = chiSquare(r.receivers[0], d, 1.0, N,
                                  [&](double t) { return t <= 30 * kPi / 180 ? I0 : 0.0; });
    INFO("chi2/dof " << c.reduced());
    // Pixels cut by the cone's edge see the table's linear ramp only in their sub-samples.
    CHECK(c.reduced() < 1.5);
    CHECK(r.receivers[0].power == Approx(1.0).epsilon(1e-12));  // the whole cone lands on the grid
  }
}

TEST_CASE("same seed, same images and budgets bitwise for 1 and 2 threads", "[light]") {
  const Scene s = parseScene(pointScene(R"({"type": "isotropic"})", 1.0));
  const RenderResult a = run(s, 30000, 5, 1), b = run(s, 30000, 5, 2);
  CHECK(a.receivers[0].irradiance == b.receivers[0].irradiance);
  CHECK(a.receivers[0].sigma == b.receivers[0].sigma);
  CHECK(a.total().received == b.total().received);
  CHECK(a.total().escaped == b.total().escaped);
  const RenderResult c = run(s, 30000, 6, 2);
  CHECK(a.receivers[0].irradiance != c.receivers[0].irradiance);  // the seed does matter
}

TEST_CASE("Fresnel: a dielectric slab at normal incidence transmits (1-R)^2 / (1-R^2)", "[light]") {
  const double n = 1.5, R = std::pow((n - 1) / (n + 1), 2);
  const double T = (1 - R) * (1 - R) / (1 - R * R);
  const Scene s = parseScene(R"({"units": "mm", "bounds": {"min": [-5, -5, -5], "max": [5, 5, 5]},
    "media": {"air": {"type": "homogeneous", "n": 1}, "glass": {"type": "homogeneous", "n": 1.5}},
    "medium": "air",
    "objects": [{"name": "slab", "shape": {"type": "box", "center": [0, 0, 0], "size": [8, 8, 1]}, "inside": "glass"},
                {"name": "screen", "shape": {"type": "plane", "point": [0, 0, 3], "normal": [0, 0, 1]}, "surface": "receiver"}],
    "sources": [{"type": "beam", "center": [0, 0, -3], "direction": [0, 0, 1], "radius": 1, "power": 2}],
    "receivers": [{"object": "screen", "size": [4, 4], "pixels": [4, 4]}]})");
  const std::int64_t N = 100000;
  const RenderResult r = run(s, N);
  const double t = r.receivers[0].power / 2.0;
  const double sigma = std::sqrt(T * (1 - T) / N);
  INFO("transmitted " << t << ", expected " << T << " +- " << sigma);
  CHECK(std::fabs(t - T) < 4 * sigma);
  // Reflected light leaves the box backwards: the budget closes to rounding.
  CHECK(r.total().escaped / 2.0 == Approx(1 - t).epsilon(1e-9));
  CHECK(std::fabs(r.total().relativeImbalance()) < 1e-12);
}

TEST_CASE("Beer-Lambert: an absorbing slab transmits exp(-alpha d)", "[light]") {
  // Index-matched slab (n = 1 inside and out): no Fresnel reflection, absorption only.
  auto slab = [](double alpha) {
    return parseScene(R"({"units": "mm", "bounds": {"min": [-5, -5, -5], "max": [5, 5, 5]},
      "media": {"air": {"type": "homogeneous", "n": 1},
                "ink": {"type": "homogeneous", "n": 1, "absorption": )" + std::to_string(alpha) + R"(}},
      "medium": "air",
      "objects": [{"name": "slab", "shape": {"type": "box", "center": [0, 0, 0], "size": [8, 8, 2]}, "inside": "ink"},
                  {"name": "screen", "shape": {"type": "plane", "point": [0, 0, 3], "normal": [0, 0, 1]}, "surface": "receiver"}],
      "sources": [{"type": "beam", "center": [0, 0, -3], "direction": [0, 0, 1], "radius": 1, "power": 1}],
      "receivers": [{"object": "screen", "size": [4, 4], "pixels": [2, 2]}]})");
  };
  SECTION("alpha d = 1: above the roulette threshold, power is attenuated exactly") {
    const RenderResult r = run(slab(0.5), 20000);
    CHECK(r.receivers[0].power == Approx(std::exp(-1.0)).epsilon(1e-9));
    CHECK(r.total().absorbedMedia == Approx(1 - std::exp(-1.0)).epsilon(1e-9));
    CHECK(std::fabs(r.total().relativeImbalance()) < 1e-12);
  }
  SECTION("alpha d = 4: Russian roulette keeps the expectation") {
    const std::int64_t N = 100000;
    const RenderResult r = run(slab(2.0), N);
    const double T = std::exp(-4.0), wMin = 0.05;  // the default roulette threshold
    // Survivors carry wMin each, with probability T / wMin: binomial noise.
    const double p = T / wMin, sigma = wMin * std::sqrt(p * (1 - p) / N);
    INFO("transmitted " << r.receivers[0].power << ", expected " << T << " +- " << sigma);
    CHECK(std::fabs(r.receivers[0].power - T) < 4 * sigma);
    CHECK(r.total().rouletteKilled > 0);
    CHECK(std::fabs(r.total().relativeImbalance()) < 1e-12);
  }
}

TEST_CASE("Luneburg lens: a collimated beam focuses to a spot at the far pole", "[light]") {
  // The receiver stands 0.01 mm past the pole (R / 1000): rays leave the pole at up to 53
  // degrees, spreading by at most 0.013 mm there.
  const double R = 10;
  const Scene s = parseScene(R"({"units": "mm", "bounds": {"min": [-12, -12, -12], "max": [12, 12, 14]},
    "medium": {"type": "luneburg", "center": [0, 0, 0], "radius": 10},
    "objects": [{"name": "screen", "shape": {"type": "plane", "point": [0, 0, 10.01], "normal": [0, 0, 1]}, "surface": "receiver"}],
    "sources": [{"type": "beam", "center": [0, 0, -11], "direction": [0, 0, 1], "radius": 8, "power": 1}],
    "receivers": [{"object": "screen", "size": [2, 2], "pixels": [50, 50]}],
    "integrator": {"type": "sharma", "step": 0.05}})");
  const RenderResult r = run(s, 20000);
  const ReceiverImage& img = r.receivers[0];
  // Everything arrives, on the grid.
  CHECK(img.power == Approx(1.0).epsilon(1e-9));
  CHECK(img.powerOnGrid == Approx(1.0).epsilon(1e-9));
  // Centroid at the pole, RMS radius small against the lens radius.
  double sw = 0, sx = 0, sy = 0, sr2 = 0;
  for (int iy = 0; iy < img.spec.ny; ++iy)
    for (int ix = 0; ix < img.spec.nx; ++ix) {
      const double w = img.irradiance[std::size_t(iy) * img.spec.nx + ix];
      const double x = -1 + (ix + 0.5) * img.spec.pixelWidth(), y = -1 + (iy + 0.5) * img.spec.pixelHeight();
      sw += w; sx += w * x; sy += w * y; sr2 += w * (x * x + y * y);
    }
  const double cx = sx / sw, cy = sy / sw, rms = std::sqrt(sr2 / sw);
  INFO("centroid (" << cx << ", " << cy << "), rms radius " << rms);
  CHECK(std::hypot(cx, cy) < 0.01);
  CHECK(rms < 0.005 * R);
}

TEST_CASE("the fiber experiment: step counts, and the stepped fiber's guiding", "[light][fiber]") {
  const Scene graded = loadScene(GRIN_DATA_DIR "/scenes/fiber_led.json");
  const Scene stepped = loadScene(GRIN_DATA_DIR "/scenes/stepped_fiber_led.json");
  const double pitch = 2 * kPi / 0.512076;
  const std::int64_t N = 40000;
  Scene g20 = graded, g100 = graded;
  g20.settings.step = pitch / 20;
  g100.settings.step = pitch / 100;
  const RenderResult a = run(g20, N, 11), b = run(g100, N, 12), c = run(stepped, N, 13);
  {  // 20 vs 100 steps per pitch agree within noise (independent seeds)
    const ImageComparison cmp = compareImages(a.receivers[0], b.receivers[0]);
    INFO("relative L2 " << cmp.relativeL2 << ", noise " << cmp.expectedNoiseL2 << ", chi2/dof " << cmp.reducedChi2());
    CHECK(cmp.reducedChi2() < 1.3);
    CHECK(cmp.relativeL2 < 1.3 * cmp.expectedNoiseL2);
  }
  {  // graded and stepped fiber both guide all the LED's light to the receiver, centred
    // The images themselves differ (docs/light.md: the staircase profile skips each ray's
    // turning region and shortens its period, so one pitch of it does not refocus); what both
    // profiles must share is the guiding: every photon of the 12 degree cone stays in the core
    // and reaches the receiver, and the light is centred on the axis.
    for (const RenderResult* r : {&b, &c}) {
      const ReceiverImage& img = r->receivers[0];
      CHECK(img.powerOnGrid == Approx(r->total().emitted).epsilon(1e-12));
      double sw = 0, sx = 0, sy = 0, outside = 0;
      for (int iy = 0; iy < img.spec.ny; ++iy)
        for (int ix = 0; ix < img.spec.nx; ++ix) {
          const double w = img.irradiance[std::size_t(iy) * img.spec.nx + ix];
          const double x = -0.5 + (ix + 0.5) * img.spec.pixelWidth(), y = -0.5 + (iy + 0.5) * img.spec.pixelHeight();
          sw += w; sx += w * x; sy += w * y;
          if (std::hypot(x, y) > 0.5 + img.spec.pixelWidth()) outside += w;
        }
      CHECK(outside == 0);
      CHECK(std::hypot(sx / sw, sy / sw) < 0.01);  // mm; the spot is 0.1-0.5 mm across
    }
  }
  // Budgets close.
  {
    for (const RenderResult* r : {&a, &b, &c}) CHECK(std::fabs(r->total().relativeImbalance()) < 1e-12);
  }
}

TEST_CASE("spectra: illuminance, wavelength groups and dispersion", "[light]") {
  const std::string base = R"({"units": "m", "bounds": {"min": [-3, -3, -3], "max": [3, 3, 3]},
    "media": {"air": {"type": "homogeneous", "n": 1}, "glass": {"type": "homogeneous", "n": 1.5 MEDIUM_EXTRA}},
    "medium": "air",
    "objects": [{"name": "slab", "shape": {"type": "box", "center": [0, 0, 0], "size": [4, 4, 1]}, "inside": "glass"},
                {"name": "screen", "shape": {"type": "plane", "point": [0, 0, 2], "normal": [0, 0, 1]}, "surface": "receiver"}],
    "sources": [{"type": "beam", "center": [0, 0, -2], "direction": [0, 0, 1], "radius": 0.5, "power": 1,
                 "spectrum": {"wavelengths": [450, 550, 650], "weights": [1, 2, 1]}}],
    "receivers": [{"object": "screen", "size": [2, 2], "pixels": [1, 1]}]})";
  auto make = [&](const std::string& extra) {
    std::string t = base;
    t.replace(t.find("MEDIUM_EXTRA"), 12, extra);
    return parseScene(t);
  };
  SECTION("a scene without dispersion traces all wavelengths as one group") {
    const Scene s = make("");
    CHECK(sourceWavelengthGroups(s, s.sources[0]).size() == 1);
    const RenderResult r = run(s, 20000);
    CHECK(r.stats.traces == r.stats.photons);
    // Illuminance = 683 lm/W times the V-weighted power fraction, over the same irradiance.
    const double v = (photopicV(450) + 2 * photopicV(550) + photopicV(650)) / 4;
    CHECK(r.receivers[0].illuminance[0] == Approx(683 * v * r.receivers[0].irradiance[0]).epsilon(1e-12));
    CHECK(photopicV(550) == Approx(0.99495));
    CHECK(photopicV(555) > 0.99);
  }
  SECTION("a Cauchy medium splits them; n(lambda_ref) is the base index") {
    const Scene s = make(R"(, "dispersion": {"law": "cauchy", "B": 0.0042, "reference_nm": 550})");
    CHECK(sourceWavelengthGroups(s, s.sources[0]).size() == 3);
    const Medium& glass = *s.media[1];
    CHECK(glass.index({0, 0, 0}, 550) == Approx(1.5).epsilon(1e-15));
    CHECK(glass.index({0, 0, 0}, 450) == Approx(1.5 + 0.0042 / (0.45 * 0.45) - 0.0042 / (0.55 * 0.55)).epsilon(1e-14));
    const RenderResult r = run(s, 20000);
    CHECK(r.stats.traces == 3 * r.stats.photons);
    // Each wavelength's slab transmission (1-R)/(1+R) with its own n, weighted by the spectrum.
    double T = 0;
    for (auto [wl, w] : {std::pair{450.0, 0.25}, {550.0, 0.5}, {650.0, 0.25}}) {
      const double n = glass.index({0, 0, 0}, wl), R = std::pow((n - 1) / (n + 1), 2);
      T += w * (1 - R) / (1 + R);
    }
    const double sigma = std::sqrt(T * (1 - T) / 20000);
    CHECK(std::fabs(r.receivers[0].power - T) < 4 * sigma);
    CHECK(std::fabs(r.total().relativeImbalance()) < 1e-12);
  }
  SECTION("Sellmeier (BK7 coefficients) on a base index") {
    Dispersion d;
    d.law = Dispersion::Law::Sellmeier;
    d.sellmeierB = {1.03961212, 0.231792344, 1.01046945};
    d.sellmeierC = {0.00600069867, 0.0200179144, 103.560653};
    // BK7 n_d = 1.5168 at 587.6 nm, n_F - n_C = 0.00806 (Abbe number 64.17).
    CHECK(d.delta(587.56) == Approx(1.5168).epsilon(1e-4));
    CHECK(d.delta(486.13) - d.delta(656.27) == Approx(0.00806).epsilon(0.01));
  }
}

TEST_CASE("malformed sources and receivers are rejected by name", "[light]") {
  const std::string head = R"({"bounds": {"min": [-1, -1, -1], "max": [1, 1, 1]}, "medium": {"type": "homogeneous", "n": 1},
    "objects": [{"name": "screen", "shape": {"type": "plane", "point": [0, 0, 0.5], "normal": [0, 0, 1]}, "surface": "receiver"},
                {"name": "glass", "shape": {"type": "sphere", "radius": 0.1}}], )";
  auto withSources = [&](const std::string& s) { return head + R"("sources": )" + s + "}"; };
  CHECK(errorOf(withSources(R"([{"type": "point", "position": [0, 0, 0], "power": -1}])")) ==
        "s.json: /sources/0/power: must be a number > 0, got -1");
  CHECK(errorOf(withSources(R"([{"type": "laser", "power": 1}])")) ==
        "s.json: /sources/0/type: unknown source type \"laser\" (known: point, led, beam, area)");
  CHECK(errorOf(withSources(R"([{"type": "point", "position": [0, 0, 5], "power": 1}])")) ==
        "s.json: /sources/0/position: lies outside /bounds");
  CHECK(errorOf(withSources(R"([{"type": "point", "position": [0, 0, 0], "power": 1, "distribution": {"type": "cone"}}])")) ==
        "s.json: /sources/0/distribution: missing required field \"half_angle_deg\"");
  CHECK(errorOf(withSources(R"([{"type": "point", "position": [0, 0, 0], "power": 1, "colour": 1}])"))
            .rfind("s.json: /sources/0: unknown field \"colour\"", 0) == 0);
  CHECK(errorOf(withSources(R"([{"type": "area", "object": "glass", "power": 1}])")) ==
        "s.json: /sources/0/object: an area source needs a mesh object, \"glass\" is a shape");
  CHECK(errorOf(withSources(R"([{"type": "point", "position": [0, 0, 0], "power": 1,
      "spectrum": {"wavelengths": [500, 600], "weights": [1]}}])")) ==
        "s.json: /sources/0/spectrum/weights: must have one weight per wavelength");
  const std::string src = R"("sources": [{"type": "point", "position": [0, 0, 0], "power": 1}], )";
  auto withReceivers = [&](const std::string& r) { return head + src + R"("receivers": )" + r + "}"; };
  CHECK(errorOf(withReceivers(R"([{"object": "glass", "size": [1, 1]}])")) ==
        "s.json: /receivers/0/object: object \"glass\" has surface \"dielectric\", not \"receiver\"");
  CHECK(errorOf(withReceivers(R"([{"object": "wall", "size": [1, 1]}])")) ==
        "s.json: /receivers/0/object: no object named \"wall\" in /objects");
  CHECK(errorOf(withReceivers(R"([{"object": "screen", "size": [1, 0]}])")) ==
        "s.json: /receivers/0/size/1: must be a number > 0, got 0");
  CHECK(errorOf(withReceivers(R"([{"object": "screen", "size": [1, 1], "pixels": [0, 4]}])")) ==
        "s.json: /receivers/0/pixels/0: must be between 1 and 16384, got 0");
  CHECK(errorOf(head + src + R"("units": "furlong"})") ==
        "s.json: /units: unknown unit \"furlong\" (known: m, cm, mm, um, nm)");
  CHECK(errorOf(R"({"bounds": {"min": [-1, -1, -1], "max": [1, 1, 1]},
      "medium": {"type": "homogeneous", "n": 1, "absorption": -2}, "seeds": []})") ==
        "s.json: /medium/absorption: must be a number >= 0, got -2");
  CHECK(errorOf(R"({"bounds": {"min": [-1, -1, -1], "max": [1, 1, 1]},
      "medium": {"type": "homogeneous", "n": 1, "dispersion": {"law": "abbe"}}, "seeds": []})") ==
        "s.json: /medium/dispersion/law: unknown dispersion law \"abbe\" (known: cauchy, sellmeier)");
  // A scene with sources needs no ray seeds; renderPhotons needs sources.
  const Scene noSources = parseScene(head + R"("seeds": [{"type": "rays", "rays": [{"origin": [0, 0, 0], "direction": [0, 0, 1]}]}]})", "s.json");
  CHECK_THROWS_WITH(run(noSources, 10), "s.json: /sources: the scene has no light sources");
}

TEST_CASE("A receiver laid across media counts no surface met from an unexpected side; a dielectric does",
          "[light][faces]") {
  // A beam inside a glass rod meets a plane across the rod. Given neither "inside" nor
  // "outside", the plane's sides are the ambient air: for a receiver (it stops the photon) that
  // is no fault, for a dielectric (its optics use the media) it is.
  auto scene = [](const std::string& surface) {
    return R"({"bounds": {"min": [-2, -2, -3], "max": [2, 2, 3]},
      "media": {"glass": {"type": "homogeneous", "n": 1.5}}, "medium": {"type": "homogeneous", "n": 1},
      "objects": [{"name": "rod", "inside": "glass",
                   "shape": {"type": "cylinder", "center": [0, 0, 0], "axis": [0, 0, 1], "radius": 0.5, "length": 4}},
                  {"name": "screen", "surface": ")" + surface + R"(",
                   "shape": {"type": "plane", "point": [0, 0, 1], "normal": [0, 0, 1]}}],
      "sources": [{"type": "beam", "center": [0, 0, -1], "direction": [0, 0, 1], "radius": 0.1, "power": 1}],
      "receivers": [{"object": "screen", "size": [1, 1], "pixels": [4, 4]}]})";
  };
  PhotonSettings ps;
  ps.photons = 200;
  const RenderResult r = renderPhotons(parseScene(scene("receiver"), "receiver.json"), ps);
  CHECK(r.stats.mediumMismatches == 0);
  CHECK(r.receivers.at(0).power == Approx(1.0).epsilon(1e-12));  // every photon lands on it
  // The same plane as a dielectric (no receivers then): each photon meets it from the glass.
  std::string text = scene("dielectric");
  text = text.substr(0, text.find(R"(,
      "receivers")")) + "}";
  const RenderResult d = renderPhotons(parseScene(text, "dielectric.json"), ps);
  CHECK(d.stats.mediumMismatches >= ps.photons);
}

TEST_CASE("a large receiver holds its images once and not once for each batch in flight", "[light][reliability]") {
  // 1500 x 1500 pixels: 54 MB a set of (sum, sum2, luminous) images. Batches in flight hold only
  // the pixels their photons reached, so the run holds the sum and the result (two sets) for
  // any thread count, and the images are bitwise those of one thread.
  std::string text = pointScene(R"({"type": "lambertian"})", 1.0);
  const std::string grid = R"("pixels": [20, 20])";
  text.replace(text.find(grid), grid.size(), R"("pixels": [1500, 1500])");
  const Scene s = parseScene(text, "large.json");
  const double set = 3.0 * 8 * 1500.0 * 1500.0;
  CHECK(renderPhotonsImageBytes(s, 1) == 2 * set);
  CHECK(renderPhotonsImageBytes(s, 64) == 2 * set);

  rusage before{};
  getrusage(RUSAGE_SELF, &before);
  const RenderResult a = run(s, 40 * 1024, 3, 4);
  rusage after{};
  getrusage(RUSAGE_SELF, &after);
  const double grownBytes = 1024.0 * double(after.ru_maxrss - before.ru_maxrss);
  INFO("peak grew by " << grownBytes / 1e6 << " MB; one image set is " << set / 1e6 << " MB");
  // Dense batch images (4 threads: up to 16 in flight) would add a set per batch held.
  CHECK(grownBytes < 3.0 * set);

  const RenderResult b = run(s, 40 * 1024, 3, 1);
  REQUIRE(a.receivers.size() == 1);
  // (compared as bools: Catch would print 2.25 M values)
  const bool sameIrradiance = a.receivers[0].irradiance == b.receivers[0].irradiance;
  const bool sameSigma = a.receivers[0].sigma == b.receivers[0].sigma;
  const bool sameIlluminance = a.receivers[0].illuminance == b.receivers[0].illuminance;
  CHECK(sameIrradiance);
  CHECK(sameSigma);
  CHECK(sameIlluminance);
  // The pixels hold the power that landed on the grid (energy kept through the sparse sums).
  double onGrid = 0;
  for (double e : a.receivers[0].irradiance) onGrid += e * a.receivers[0].pixelAreaM2;
  CHECK(a.receivers[0].powerOnGrid > 0.1);
  CHECK(onGrid == Approx(a.receivers[0].powerOnGrid).epsilon(1e-12));
}

// Its LED point (z = 0.1) lies inside the innermost shell (a 256-sided mesh, cap at z = 0.05),
// and the long ray Geometry::mediumAt casts from it crosses that shell's side 2.7e-9 mm from a
// vertical edge, within float's rounding: the two triangles there both counted, the parity said
// outside, and the photon started in the next shell's medium (n 1.495), meeting the shell's side
// from inside with the wrong medium.
TEST_CASE("the stepped fiber's photon 129778 of seed 20 meets every surface from the side it is on",
          "[light][faces]") {
  const Scene scene = loadScene(GRIN_DATA_DIR "/scenes/stepped_fiber_led.json");
  PhotonSettings ps;
  ps.seed = 20;
  ps.photons = 2 * 129778;  // two paths spread over the range: photons 0 and 129778
  ps.threads = 1;
  const std::vector<RayPath> paths = tracePhotonPaths(scene, ps, 2);
  REQUIRE(paths.size() == 2);
  const RayPath& p = paths[1];
  REQUIRE(!p.n.empty());
  CHECK(p.n[0] == 1.5);  // the innermost shell's index at the LED
  std::ostringstream trail;  // the path, for the message
  trail.precision(17);
  for (std::size_t i = 0; i < p.r.size(); ++i)
    trail << "\n  " << p.r[i].x << " " << p.r[i].y << " " << p.r[i].z << "  n " << p.n[i] << "  event " << p.event[i];
  INFO("events " << p.surfaceEvents << ", reason " << terminationName(p.reason) << trail.str());
  CHECK(p.mediumMismatches == 0);
}
