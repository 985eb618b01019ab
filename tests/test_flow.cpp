// Flow images (lib/grin/flow/): the exact curved rays against the closed forms of docs/method.md
// section 7 and section 3: a weak Gaussian phase object in the paraxial limit, a linear n^2 slab
// (exact constant deflection), a Luneburg lens (every parallel ray through the far pole), and a
// weak field stored in a grid as its deviation from the background.
#include <catch2/catch.hpp>

#include <cmath>
#include <memory>

#include "grin/flow/phase_object.h"
#include "grin/flow/schlieren.h"
#include "grin/media/analytic.h"
#include "grin/media/vdb.h"
#include "grin/media/voxelize.h"
#include "grin/scene.h"

using namespace grin;
using namespace grin::flow;

namespace {

// The phase object: n = n0 + A exp(-rho^2/s^2) exp(-(z - zc)^2/sz^2), in a box 1.2 on a side.
constexpr double kN0 = 1.000293, kS = 0.2, kSz = 0.12, kZc = 0.6, kHalf = 0.6;
const double kW = std::sqrt(kPi) * kSz;  // integral of the z profile
const Box kBox{{-kHalf, -kHalf, 0}, {kHalf, kHalf, 2 * kZc}};

MediumPtr gaussian(double A) {
  return std::make_shared<GaussianMedium>(kN0, A, kS, kSz, Vec3(0, 0, kZc), Vec3(0, 0, 1));
}

/// A line of rays across x (3 rows, for the shadowgraph's Jacobian), the beam filling the box.
FlowSpec lineSpec(int nx = 61) {
  FlowSpec s;
  s.beam.center = Vec3(0, 0, 0);
  s.beam.width = 2 * kHalf;
  s.beam.height = 3 * 2 * kHalf / nx;
  s.beam.nx = nx;
  s.beam.ny = 3;
  s.referenceIndex = kN0;
  s.screenDistance = 50;
  s.backgroundDistance = 20;
  return s;
}

TraceSettings fine() {
  TraceSettings t;
  t.integrator = IntegratorType::Sharma;
  t.step = 0.004;
  return t;
}

/// The paraxial closed forms at (x, y): eps_x, dOPL and the shadowgraph on a screen at D_eff
/// behind the object's mid-plane, to first order in A.
struct Paraxial {
  double A;
  double g(double x, double y) const { return std::exp(-(x * x + y * y) / (kS * kS)); }
  double k() const { return 2 * A * kW / (kN0 * kS * kS); }
  double epsX(double x, double y) const { return -k() * x * g(x, y); }
  double dOPL(double x, double y) const { return A * g(x, y) * kW; }
  double shadow(double x, double y, double Deff) const {
    const double r2 = (x * x + y * y) / (kS * kS);
    return 1 + Deff * k() * g(x, y) * (2 - 2 * r2);
  }
};

/// Largest |exact - closed form| / max |closed form| over the middle row.
template <class F, class G>
double relativeError(const FlowImages& im, const F& exact, const G& model) {
  double err = 0, scale = 0;
  const int iy = 1;
  for (int ix = 0; ix < im.nx; ++ix) {
    const std::size_t i = std::size_t(iy) * im.nx + ix;
    const double x = -kHalf + (ix + 0.5) * im.pixelWidth, y = 0;
    REQUIRE(im.valid[i]);
    err = std::max(err, std::fabs(exact(i) - model(x, y)));
    scale = std::max(scale, std::fabs(model(x, y)));
  }
  return err / scale;
}

}  // namespace

TEST_CASE("flow: a weak Gaussian phase object converges to the paraxial closed forms", "[flow]") {
  double lastEps = INFINITY, lastOpl = INFINITY;
  for (double A : {1e-3, 1e-4, 1e-5}) {
    const Tracer tracer(gaussian(A), kBox, fine());
    const FlowSpec spec = lineSpec();
    const FlowImages im = computeFlow(tracer, spec);
    const Paraxial p{A};
    const double eEps = relativeError(im, [&](std::size_t i) { return im.epsX[i]; },
                                      [&](double x, double y) { return p.epsX(x, y); });
    const double eOpl = relativeError(im, [&](std::size_t i) { return im.dOPL[i]; },
                                      [&](double x, double y) { return p.dOPL(x, y); });
    // BOS: the background lies Z_B behind the mid-plane, the object's centre: Z_B eps.
    const double eBos = relativeError(im, [&](std::size_t i) { return im.bosX[i]; },
                                      [&](double x, double y) { return 20 * p.epsX(x, y); });
    // Shadowgraph: the landing shift is (D + Z_E - z_c) eps. Its perturbation I - 1.
    const double Deff = spec.screenDistance + 2 * kZc - kZc;
    const double eSh = relativeError(im, [&](std::size_t i) { return im.shadowJacobian[i] - 1; },
                                     [&](double x, double y) { return p.shadow(x, y, Deff) - 1; });
    // Errors of order A W / s^2 (the paraxial model's own neglect) and less: they shrink with A.
    CHECK(eEps < 20 * A + 1e-5);
    CHECK(eOpl < 20 * A + 1e-5);
    CHECK(eBos < 20 * A + 1e-4);
    // The shadowgraph's linear model holds while the landing shift's gradient D_eff k is small
    // (0.54 at A = 1e-3: caustics near); its error is of that order, plus the Jacobian's
    // central differences, ~(h/s)^2/6 relative (0.4% at these pixels).
    const double kD = Deff * p.k();
    INFO("A = " << A << ": eps " << eEps << ", dOPL " << eOpl << ", BOS " << eBos
                << ", shadowgraph " << eSh << " (D_eff k = " << kD << ")");
    if (kD < 0.1) CHECK(eSh < 0.01 + 2 * kD);
    if (A < 1e-3) {
      CHECK(eEps < lastEps);
      CHECK(eOpl < lastOpl);
    }
    lastEps = eEps;
    lastOpl = eOpl;
    // Knife edge along u: linear in eps_x inside its range, by its model.
    for (std::size_t i = 0; i < im.valid.size(); ++i)
      CHECK(im.schlieren[i] == Approx(std::clamp(1 + spec.focalLength * im.epsX[i] / spec.sourceImage, 0.0, 2.0)));
    // Shadowgraph by counts: no ray lost, every ray counted once (nothing leaves the screen here).
    double counted = 0;
    for (double c : im.shadowCounts) counted += c;
    CHECK(im.raysLost == 0);
    CHECK(counted == Approx(double(im.valid.size())).epsilon(1e-12));
  }
}

TEST_CASE("flow: a linear n^2 slab deflects every ray by its exact constant angle", "[flow]") {
  // n^2 = n0^2 + a y: D = (0, a/2, 0); T_z = n(y0) is conserved, t_exit = Lz / n(y0),
  // T_y = a t / 2, y = y0 + a t^2 / 4, L = n(y0)^2 t + a^2 t^3 / 12.
  const double n0 = 1.2, a = 0.02, Lz = 2.0;
  const Box box{{-1, -1, 0}, {1, 1, Lz}};
  auto m = std::make_shared<LinearN2Medium>(Vec3(), Vec3(0, a, 0), n0);
  FlowSpec spec;
  spec.beam.center = Vec3(0, 0, 0);
  spec.beam.width = 1.6;
  spec.beam.height = 1.6;
  spec.beam.nx = 5;
  spec.beam.ny = 7;
  spec.referenceIndex = n0;
  TraceSettings t;
  t.step = 0.05;
  const FlowImages im = computeFlow(Tracer(m, box, t), spec);
  for (int iy = 0; iy < im.ny; ++iy)
    for (int ix = 0; ix < im.nx; ++ix) {
      const std::size_t i = std::size_t(iy) * im.nx + ix;
      const double y0 = -0.8 + (iy + 0.5) * im.pixelHeight;
      const double ny2 = n0 * n0 + a * y0, te = Lz / std::sqrt(ny2);
      REQUIRE(im.valid[i]);
      CHECK(im.epsX[i] == Approx(0).margin(1e-15));
      CHECK(im.epsY[i] == Approx(a * Lz / (2 * ny2)).epsilon(1e-12));
      CHECK(im.shiftY[i] == Approx(a * te * te / 4).epsilon(1e-10));
      CHECK(im.dOPL[i] + n0 * Lz == Approx(ny2 * te + a * a * te * te * te / 12).epsilon(1e-12));
    }
}

TEST_CASE("flow: a Luneburg lens focuses every parallel ray on its far pole", "[flow]") {
  const double R = 1.0;
  const Box box{{-1.2, -1.2, -1.0}, {1.2, 1.2, 1.5}};
  auto m = std::make_shared<LuneburgMedium>(Vec3(), R);
  FlowSpec spec;
  spec.beam.center = Vec3(0, 0, -1.0);
  spec.beam.width = 2.0;
  spec.beam.height = 2.0;
  spec.beam.nx = 15;
  spec.beam.ny = 15;
  spec.referenceIndex = 1.0;
  TraceSettings t;
  t.integrator = IntegratorType::Adaptive;
  t.tolerance = 1e-12;
  t.step = 0.01;
  const FlowImages im = computeFlow(Tracer(m, box, t), spec);
  const Vec3 pole(0, 0, R);
  int focused = 0;
  double worst = 0, maxEps = 0;
  for (std::size_t i = 0; i < im.valid.size(); ++i) {
    const Vec3 r0 = beamSeeds(spec.beam)[i].origin;
    if (std::hypot(r0.x, r0.y) > 0.9 * R) continue;  // grazing rays and rays that miss
    REQUIRE(im.valid[i]);
    // Distance from the pole to the exit line.
    const Vec3 w = pole - im.exitPoint[i];
    const double dist = norm(w - im.exitDirection[i] * dot(w, im.exitDirection[i]));
    worst = std::max(worst, dist);
    maxEps = std::max(maxEps, std::hypot(im.epsX[i], im.epsY[i]));
    ++focused;
  }
  INFO("rays " << focused << ", worst miss " << worst << ", largest deflection " << maxEps);
  CHECK(focused > 100);
  CHECK(worst < 1e-10);  // measured 2e-15
  CHECK(maxEps > 1.5);  // strong deflection: far from any paraxial model
}

TEST_CASE("flow: a weak field stored as its deviation keeps its digits down to dn = 1e-6", "[flow][vdb]") {
  // The Gaussian voxelized at h = 0.02 (s / 10) into a tricubic grid, once as n (float) and once
  // as n - n0 (float, the reference n0 in the metadata). The grid's deflection against the
  // analytic medium's (both exact curved rays): the interpolation's own error, the same for every
  // A when the digits are kept.
  for (double A : {1e-4, 1e-5, 1e-6}) {
    const FlowSpec spec = lineSpec(41);
    const FlowImages exact = computeFlow(Tracer(gaussian(A), kBox, fine()), spec);
    double errs[2];
    for (int deviation = 0; deviation < 2; ++deviation) {
      VoxelizeOptions o;
      o.region = {{-kHalf - 0.1, -kHalf - 0.1, -0.1}, {kHalf + 0.1, kHalf + 0.1, 2 * kZc + 0.1}};
      o.voxelSize = 0.02;
      o.background = kN0;
      o.tolerance = 0;
      o.reference = deviation ? NAN : 0.0;
      auto grid = voxelize(*gaussian(A), o);
      auto vdb = std::make_shared<VdbMedium>(grid, VdbInterpolation::Tricubic);
      if (deviation) CHECK(vdb->reference() == kN0);
      const FlowImages im = computeFlow(Tracer(vdb, kBox, fine()), spec);
      errs[deviation] = relativeError(im, [&](std::size_t i) { return im.epsX[i]; },
                                      [&](double x, double) {
                                        const int ix = int(std::lround((x + kHalf) / im.pixelWidth - 0.5));
                                        return exact.epsX[std::size_t(im.nx) + ix];
                                      });
    }
    INFO("A = " << A << ": grid of n errs " << errs[0] << ", grid of n - n0 errs " << errs[1]);
    CHECK(errs[1] < 0.006);  // measured 0.38% at every A (n stored as float: 0.75%, 9.1%, 61%)
    if (A <= 1e-5) CHECK(errs[1] < errs[0]);
  }
}

TEST_CASE("flow: the schlieren section of a scene is read with errors naming the field", "[flow]") {
  const std::string text = R"({"bounds": {"min": [-1, -1, 0], "max": [1, 1, 2]},
    "medium": {"type": "gaussian", "n0": 1.0003, "amplitude": 1e-5, "sigma": 0.3},
    "schlieren": {"beam": {"pixels": [8, 4]}, "knife_edge": {"cutoff": 1.5}}})";
  const Scene scene = parseScene(text, "s.json");
  CHECK_THROWS_WITH(parseFlowSpec(text, "s.json", scene.bounds, scene.unitMeters),
                    Catch::Contains("s.json: /schlieren/knife_edge/cutoff: must be in [0, 1)"));
  std::string good = text;
  good.replace(good.find("1.5"), 3, "0.25");
  const FlowSpec s = parseFlowSpec(good, "s.json", scene.bounds, scene.unitMeters);
  CHECK(s.beam.nx == 8);
  CHECK(s.beam.ny == 4);
  CHECK(s.cutoff == 0.25);
  CHECK(s.beam.width == 2);
  CHECK(s.beam.center.z == 0);
  // Deterministic for any thread count.
  const Tracer tracer(scene.world(), scene.bounds, scene.settings);
  const FlowImages a = computeFlow(tracer, s, 1), b = computeFlow(tracer, s, 2);
  for (std::size_t i = 0; i < a.epsX.size(); ++i) {
    CHECK(a.epsX[i] == b.epsX[i]);
    CHECK(a.dOPL[i] == b.dOPL[i]);
  }
}

TEST_CASE("flow: the schlieren section is read by the scene's JSON reader, with its limits and words",
          "[flow]") {
  const std::string box = R"("bounds": {"min": [-1, -1, 0], "max": [1, 1, 2]},
    "medium": {"type": "gaussian", "n0": 1.0003, "amplitude": 1e-5, "sigma": 0.3})";
  const Box bounds{{-1, -1, 0}, {1, 1, 2}};
  const auto fault = [&](const std::string& schlieren) {
    try {
      parseFlowSpec("{" + box + R"(, "schlieren": )" + schlieren + "}", "s.json", bounds, 1e-3);
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  // A key given twice would silently keep one of the two values.
  CHECK(fault(R"({"knife_edge": {"cutoff": 0.2, "cutoff": 0.4}})") ==
        "s.json: /schlieren/knife_edge/cutoff: duplicate key \"cutoff\" (a key may appear once)");
  // Every message names the file, the pointer and what is allowed, and says what it got.
  CHECK(fault(R"({"beam": {"pixels": [8, 4, 2]}})") == "s.json: /schlieren/beam/pixels: must be [nx, ny], got [8,4,2]");
  CHECK(fault(R"({"beam": {"pixels": [8, 0]}})") ==
        "s.json: /schlieren/beam/pixels/1: must be between 1 and 16384, got 0");
  CHECK(fault(R"({"beam": {"size": [1, "2"]}})") == "s.json: /schlieren/beam/size/1: must be a number, got \"2\"");
  CHECK(fault(R"({"knife_edge": {"angle": 3}})") ==
        "s.json: /schlieren/knife_edge: unknown field \"angle\" (allowed here: angle_deg, cutoff, "
        "focal_length, source_image)");
  CHECK(fault(R"({"bos": {"pattern": 7}})") == "s.json: /schlieren/bos/pattern: must be the path of a PNG image, got 7");
  CHECK(fault(R"({"shadowgraph": []})") == "s.json: /schlieren/shadowgraph: must be an object, got []");
  CHECK(fault(R"({"beam": {"center": [0, 0, 1], "direction": [0, 0, 0]}})") ==
        "s.json: /schlieren/beam/direction: must be a non-zero vector");
  // A direction whose length over- or underflows a double is the same direction: the beam runs
  // along it (the length of [1e200, 0, 1e200] is infinite, that of [1e-200, 0, 1e-200] zero).
  for (const char* d : {"[1e200, 0, 1e200]", "[1e-200, 0, 1e-200]"}) {
    INFO(d);
    const FlowSpec s = parseFlowSpec("{" + box + R"(, "schlieren": {"beam": {"center": [0, 0, 1], "direction": )" +
                                         d + "}}}",
                                     "s.json", bounds, 1e-3);
    CHECK(s.beam.direction.x == Approx(std::sqrt(0.5)).epsilon(1e-15));
    CHECK(s.beam.direction.y == 0);
    CHECK(s.beam.direction.z == Approx(std::sqrt(0.5)).epsilon(1e-15));
  }
}

TEST_CASE("flow: BOS through a camera at a finite distance against the closed form", "[flow][bos]") {
  // The camera's pinhole Z_C in front of the object's mid-plane (z = z_c = Z_E / 2), the
  // background Z_B behind it. Camera pixel at beam-plane x0 looks through the mid-plane at
  // x_m = x0 Z_C / (Z_C - Z_E/2); paraxially its ray is deflected by eps(x_m) there, so the
  // background point it sees moves by Z_B eps(x_m), and the image by
  // (Z_C - Z_E/2)/(Z_C + Z_B) Z_B eps(x_m) / pixel: the BOS sensitivity M Z_B, M = f/(Z_C + Z_B).
  const double zB = 20, zC = 5;
  for (double A : {1e-4, 1e-5}) {
    const Tracer tracer(gaussian(A), kBox, fine());
    FlowSpec spec = lineSpec();
    spec.beam.width = 0.8;   // camera rays through the mid-plane within |x_m| < 0.45
    spec.backgroundDistance = zB;
    spec.cameraDistance = zC;
    const FlowImages im = computeFlow(tracer, spec);
    const Paraxial p{A};
    const double stretch = zC / (zC - kZc);                 // x_m / x0
    const double toImage = (zC - kZc) / (zC + zB);
    double err = 0, errPx = 0, scale = 0;
    for (int ix = 0; ix < im.nx; ++ix) {
      const std::size_t i = std::size_t(im.nx) + ix;          // the middle row, y = 0
      const double x0 = -0.4 + (ix + 0.5) * im.pixelWidth;
      const double model = zB * p.epsX(x0 * stretch, 0);
      REQUIRE(std::isfinite(im.bosX[i]));
      err = std::max(err, std::fabs(im.bosX[i] - model));
      errPx = std::max(errPx, std::fabs(im.bosPixelsX[i] - model * toImage / im.pixelWidth));
      scale = std::max(scale, std::fabs(model));
      CHECK(std::fabs(im.bosY[i]) < 1e-3 * scale + 1e-15);   // no deflection across y = 0
    }
    INFO("A = " << A << ": BOS " << err / scale << ", in pixels " << errPx / (scale * toImage / im.pixelWidth));
    // The paraxial model's neglect (order A W / s^2) and the camera ray's obliquity through the
    // object's depth (x changes by x_m W / Z_C across it: the deflection is sampled along a
    // slanted line, a relative error of order (W / Z_C)^2 (s / x)^0 ~ 1e-3 here).
    CHECK(err / scale < 0.02);
    CHECK(errPx / (scale * toImage / im.pixelWidth) < 0.02);
    // The sensitivity: the telecentric camera's image shift is Z_B eps(x0) in beam pixels; this
    // camera's is smaller by (Z_C - Z_E/2)/(Z_C + Z_B) at the same mid-plane point.
    CHECK(toImage < 0.2);
  }
  // A camera inside the field is refused.
  FlowSpec bad = lineSpec();
  bad.cameraDistance = 0.3;
  CHECK_THROWS_WITH(computeFlow(Tracer(gaussian(1e-5), kBox, fine()), bad),
                    Catch::Contains("BOS camera"));
}

TEST_CASE("flow: a BOS background pattern the user gives is read bilinearly and warped", "[flow][bos]") {
  // A linear ramp pattern g(x) = (x + w/2) / w over one period: the warped value minus the
  // undisturbed one is the displacement over w (inside a period, away from the wrap).
  FlowSpec spec = lineSpec();
  spec.backgroundDistance = 20;
  BackgroundPattern& pat = spec.pattern;
  pat.nx = 400;
  pat.ny = 2;
  pat.width = 4.0;
  pat.height = 1.0;
  for (int j = 0; j < pat.ny; ++j)
    for (int i = 0; i < pat.nx; ++i) pat.grey.push_back(float((i + 0.5) / pat.nx));
  CHECK(pat.at(0.0, 0.0) == Approx(0.5).margin(1e-6));
  CHECK(pat.at(-1.0, 0.3) == Approx(0.25).margin(1e-6));
  CHECK(pat.at(3.0, 0.3) == Approx(0.25).margin(1e-6));  // periodic
  const FlowImages im = computeFlow(Tracer(gaussian(1e-4), kBox, fine()), spec);
  double worst = 0;
  for (int ix = 5; ix < im.nx - 5; ++ix) {
    const std::size_t i = std::size_t(im.nx) + ix;
    worst = std::max(worst, std::fabs((im.warped[i] - im.background[i]) - im.bosX[i] / pat.width));
  }
  CHECK(worst < 1e-6);
}

namespace {

/// The fringe maxima along row iy of a finite-fringe image: the x of each local maximum
/// (beam-plane coordinates), refined by the parabola through it and its two neighbours.
std::vector<double> fringeMaxima(const FlowImages& im, double width, int iy) {
  std::vector<double> xs;
  const double* I = &im.fringesFinite[std::size_t(iy) * im.nx];
  for (int ix = 1; ix + 1 < im.nx; ++ix)
    if (I[ix] > I[ix - 1] && I[ix] >= I[ix + 1]) {
      const double off = 0.5 * (I[ix - 1] - I[ix + 1]) / (I[ix - 1] - 2 * I[ix] + I[ix + 1]);
      xs.push_back(-0.5 * width + (ix + 0.5 + off) * im.pixelWidth);
    }
  return xs;
}

}  // namespace

TEST_CASE("flow: a finite-fringe interferogram has straight fringes of the given spacing and direction, "
          "moved by dOPL / lambda", "[flow][fringes]") {
  // A homogeneous medium: straight rays, dOPL = (n - n0) Z_E exactly. The tilted reference beam
  // gives fringes of normal e = (cos a, sin a) and spacing S: along a row the maxima are S / cos a
  // apart, and k rows up they sit k dy tan a to the left; a phase object of dOPL moves them by
  // S (dOPL / lambda) along e, i.e. S (dOPL / lambda) / cos a along the row.
  const double S = 0.1, a = 30 * kPi / 180, lambdaMm = 532e-6, Z = 1.0;
  const Box box{{-0.5, -0.5, 0}, {0.5, 0.5, Z}};
  FlowSpec spec;
  spec.beam.center = Vec3(0, 0, 0);
  spec.beam.width = spec.beam.height = 1.0;
  spec.beam.nx = 400;
  spec.beam.ny = 40;
  spec.beam.wavelength = 532;
  spec.referenceIndex = 1.0003;
  spec.fringeSpacing = S;
  spec.fringeAngleDeg = 30;
  TraceSettings t;
  t.step = 0.05;
  const double fringesShift = 0.3;  // dOPL / lambda of the phase object
  const double dn = fringesShift * lambdaMm / Z;
  const FlowImages ref = computeFlow(Tracer(std::make_shared<HomogeneousMedium>(1.0003), box, t), spec);
  const FlowImages obj = computeFlow(Tracer(std::make_shared<HomogeneousMedium>(1.0003 + dn), box, t), spec);
  CHECK(ref.fringeSpacing == S);
  REQUIRE(obj.dOPL[0] == Approx(fringesShift * lambdaMm).epsilon(1e-9));

  const double period = S / std::cos(a);
  for (int iy : {0, 17, 39}) {
    const std::vector<double> r = fringeMaxima(ref, 1.0, iy), o = fringeMaxima(obj, 1.0, iy);
    REQUIRE(r.size() >= 7);
    // Straight and evenly spaced: every gap the period.
    for (std::size_t k = 1; k < r.size(); ++k) CHECK(r[k] - r[k - 1] == Approx(period).margin(2e-3 * period));
    // Where the fringes sit: x cos a + y sin a = m S.
    const double y = -0.5 + (iy + 0.5) * ref.pixelHeight;
    for (double x : r) {
      const double m = (x * std::cos(a) + y * std::sin(a)) / S;
      CHECK(m - std::round(m) == Approx(0).margin(2e-3));
    }
    // The phase object moves each fringe by S dOPL / lambda along e.
    for (double x : o) {
      const double m = (x * std::cos(a) + y * std::sin(a)) / S - fringesShift;
      CHECK(m - std::round(m) == Approx(0).margin(2e-3));
    }
  }
  // The infinite-fringe image of a uniform dOPL is uniform.
  for (double f : obj.fringes) CHECK(f == Approx(0.5 * (1 + std::cos(2 * kPi * fringesShift))).margin(1e-9));
}
