// Photon maps: k-nearest-neighbour irradiance against irradiance fields known in closed form
// (photons drawn synthetically from CounterRng), the surface filter, independence of the photon
// order, and progressive radius reduction converging on a curved field.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "grin/light/photon_map.h"
#include "grin/random.h"

using namespace grin;

namespace {

Photon onPlane(double x, double y, double power, std::uint64_t index) {
  Photon p;
  p.r = {x, y, 0};
  p.dir = {0, 0, -1};
  p.normal = {0, 0, 1};
  p.power = power;
  p.index = index;
  return p;
}

/// N photons uniform on [-1, 1]^2 (z = 0) carrying `total` watts: E = total / 4 W/m^2.
PhotonList uniformSquare(std::size_t N, double total, std::uint64_t seed) {
  PhotonList ps;
  for (std::size_t i = 0; i < N; ++i) {
    CounterRng rng(seed, i);
    const double x = 2 * rng.uniform() - 1, y = 2 * rng.uniform() - 1;
    ps.push_back(onPlane(x, y, total / N, i));
  }
  return ps;
}

double mean(const std::vector<double>& v) { return std::accumulate(v.begin(), v.end(), 0.0) / v.size(); }
double stddev(const std::vector<double>& v) {
  const double m = mean(v);
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / (v.size() - 1));
}
}  // namespace

TEST_CASE("k-nearest irradiance of uniform photons on a plane: unbiased, noise 1/sqrt(k-2)", "[photonmap]") {
  const double total = 4.0;  // E = 1 W/m^2
  const std::size_t N = 400000;
  const PhotonMap map(uniformSquare(N, total, 7));
  DensitySettings s;
  s.k = 100;
  // Query points far enough apart (r_k ~ 0.016) that their estimates are independent.
  std::vector<double> est;
  for (int i = 0; i < 15; ++i)
    for (int j = 0; j < 15; ++j) {
      const Vec3 x(-0.84 + 0.12 * i, -0.84 + 0.12 * j, 0);
      const IrradianceEstimate e = map.irradiance(x, {0, 0, 1}, s);
      REQUIRE(e.photons == s.k);
      est.push_back(e.irradiance);
    }
  const double sigma = 1.0 / std::sqrt(s.k - 2.0);  // relative noise of one estimate
  const double m = mean(est);
  INFO("mean " << m << "  spread " << stddev(est) << "  expected spread " << sigma);
  CHECK(std::fabs(m - 1.0) < 4 * sigma / std::sqrt(double(est.size())));
  // The spread is the estimator's own (Gamma) noise plus the binomial noise of the photons.
  CHECK(stddev(est) == Approx(sigma).epsilon(0.2));
}

TEST_CASE("The surface filter keeps photons of other surfaces and of the other side out", "[photonmap]") {
  PhotonList ps = uniformSquare(100000, 4.0, 11);
  const std::size_t n0 = ps.size();
  // The back face of a thin sheet (normal -z, 1e-5 below) and a wall across the plane (x = 0.3).
  for (std::size_t i = 0; i < n0; i += 2) {
    Photon b = ps[i];
    b.r.z = -1e-5;
    b.normal = {0, 0, -1};
    b.power *= 10;
    ps.push_back(b);
    Photon w = ps[i];
    w.r = {0.3, w.r.x, w.r.y + 1};
    w.normal = {-1, 0, 0};
    w.power *= 10;
    ps.push_back(w);
  }
  const PhotonMap map(std::move(ps));
  DensitySettings s;
  s.k = 60;
  s.maxPlaneDistance = 1e-6;
  std::vector<double> est, unfiltered;
  DensitySettings none = s;
  none.minNormalCos = -2;
  none.maxPlaneDistance = 1e9;
  for (int i = 0; i < 20; ++i) {
    const Vec3 x(0.3 - 0.005 * i, -0.5 + 0.05 * i, 0);  // near and at the wall's foot
    est.push_back(map.irradiance(x, {0, 0, 1}, s).irradiance);
    unfiltered.push_back(map.irradiance(x, {0, 0, 1}, none).irradiance);
  }
  CHECK(mean(est) == Approx(1.0).epsilon(4 / std::sqrt(58.0 * est.size())));
  CHECK(mean(unfiltered) > 3.0);  // without the filter the back face alone adds ~5 W/m^2
}

TEST_CASE("A linear irradiance ramp is estimated without bias in the interior", "[photonmap]") {
  // Photon density (and E) proportional to 1 + a x on [-1, 1]^2: E(x) = P (1 + a x) / 4.
  const double a = 0.8, P = 4.0;
  const std::size_t N = 400000;
  PhotonList ps;
  for (std::size_t i = 0; i < N; ++i) {
    CounterRng rng(3, i);
    // Inverse CDF of (1 + a x)/2 on [-1, 1]: F(x) = ((x + 1) + a (x^2 - 1)/2) / 2.
    const double u = rng.uniform();
    const double x = (-1 + std::sqrt(1 - 2 * a * (1 - a / 2 - 2 * u))) / a;
    const double y = 2 * rng.uniform() - 1;
    ps.push_back(onPlane(x, y, P / N, i));
  }
  // Check the sampler itself against its law: the mean of x is a/3.
  double mx = 0;
  for (const Photon& p : ps) mx += p.r.x;
  REQUIRE(mx / N == Approx(a / 3).margin(0.005));
  const PhotonMap map(std::move(ps));
  DensitySettings s;
  s.k = 100;
  for (double x : {-0.6, 0.0, 0.6}) {
    std::vector<double> est;
    // Three columns about x (their mean irradiance is E(x) for a linear field), 40 points each,
    // far enough apart to be independent.
    for (double dx : {-0.04, 0.0, 0.04})
      for (int j = 0; j < 40; ++j)
        est.push_back(map.irradiance({x + dx, -0.78 + 0.04 * j, 0}, {0, 0, 1}, s).irradiance);
    const double exact = P * (1 + a * x) / 4;
    const double tol = 4 / std::sqrt(98.0 * est.size());  // 4 sigma of the mean, relative
    INFO("x " << x << " mean " << mean(est) << " exact " << exact);
    CHECK(mean(est) == Approx(exact).epsilon(tol));
  }
}

TEST_CASE("An estimate is a function of the photon set, not of its order", "[photonmap]") {
  PhotonList ps = uniformSquare(50000, 4.0, 5);
  PhotonList shuffled = ps;
  std::reverse(shuffled.begin(), shuffled.end());
  std::rotate(shuffled.begin(), shuffled.begin() + 12345, shuffled.end());
  const PhotonMap a(std::move(ps)), b(std::move(shuffled));
  DensitySettings s;
  s.k = 50;
  for (int i = 0; i < 50; ++i) {
    const Vec3 x(-0.9 + 0.036 * i, 0.3 - 0.01 * i, 0);
    const auto ea = a.irradiance(x, {0, 0, 1}, s), eb = b.irradiance(x, {0, 0, 1}, s);
    REQUIRE(ea.irradiance == eb.irradiance);  // bitwise
    REQUIRE(a.fluxWithin(x, {0, 0, 1}, 0.05, s) == b.fluxWithin(x, {0, 0, 1}, 0.05, s));
  }
}

TEST_CASE("PhotonMaps sorts photons by path class", "[photonmap]") {
  PhotonList ps(6);
  ps[0].viaSpecular = true;                      // caustic
  ps[1].viaSpecular = false;                     // direct
  ps[2].diffuseBounces = 1;                      // global
  ps[3].diffuseBounces = 2; ps[3].viaSpecular = true;  // global
  ps[4].viaSpecular = true;
  ps[5].viaSpecular = false;
  const PhotonMaps m = PhotonMaps::build(ps);
  CHECK(m.caustic.size() == 2);
  CHECK(m.direct.size() == 2);
  CHECK(m.global.size() == 2);
  CHECK(m.memoryBytes() >= 6 * sizeof(StoredPhoton));
}

TEST_CASE("Progressive radius reduction converges on a curved irradiance field", "[photonmap]") {
  // A Gaussian spot, E(r) = P / (2 pi sigma^2) exp(-r^2 / (2 sigma^2)), each pass emitting P.
  const double P = 1.0, sigma = 0.1;
  const int M = 4000, passes = 400;
  const double alpha = 0.7;
  DensitySettings s;
  std::vector<ProgressivePoint> pts;
  std::vector<double> exact;
  for (int q = 0; q < 8; ++q) {
    ProgressivePoint p;
    const double phi = 2 * kPi * q / 8;
    p.x = {0.5 * sigma * std::cos(phi), 0.5 * sigma * std::sin(phi), 0};
    p.n = {0, 0, 1};
    p.radius = sigma;  // a large start radius: a biased first estimate
    pts.push_back(p);
    exact.push_back(P / (2 * kPi * sigma * sigma) * std::exp(-0.125));
  }
  auto error = [&] {  // relative error of the mean over the points (all share one exact value)
    double m = 0;
    for (const auto& p : pts) m += p.irradiance();
    return std::fabs(m / pts.size() - exact[0]) / exact[0];
  };
  std::vector<double> errs;
  for (int i = 0; i < passes; ++i) {
    PhotonList ps;
    for (int j = 0; j < M; ++j) {
      CounterRng rng(17, std::uint64_t(i) * M + j);
      const double u1 = 1 - rng.uniform(), u2 = rng.uniform();
      const double r = sigma * std::sqrt(-2 * std::log(u1));
      ps.push_back(onPlane(r * std::cos(2 * kPi * u2), r * std::sin(2 * kPi * u2), P / M, j));
    }
    const PhotonMap map(std::move(ps));
    for (auto& p : pts) progressiveUpdate(p, map, alpha, s);
    if (i + 1 == 1 || i + 1 == 10 || i + 1 == 100 || i + 1 == passes) errs.push_back(error());
  }
  INFO("errors after 1, 10, 100, 400 passes: " << errs[0] << " " << errs[1] << " " << errs[2] << " "
                                                << errs[3] << "; final radius " << pts[0].radius);
  CHECK(errs[0] > 0.05);  // the first pass is biased by the wide disc
  CHECK(errs[1] < errs[0]);
  CHECK(errs[2] < errs[1]);
  CHECK(errs[3] < errs[2]);
  // What is left is mostly the disc's smoothing bias, (R^2 / 8) laplacian(E) / E =
  // -0.22 (R / sigma)^2 at r = sigma / 2: a few per cent at the final radius.
  CHECK(errs[3] < 0.05);
  CHECK(pts[0].radius < 0.4 * sigma);
}
