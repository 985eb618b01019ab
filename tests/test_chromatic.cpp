// GRIN glass whose profile depends on the wavelength: a Selfoc rod with n0(l) and g(l), each from
// a law of its own, against the closed-form ray of the parabolic profile at each wavelength.
#include <catch2/catch.hpp>

#include <cmath>
#include <string>

#include "grin/error.h"
#include "grin/media/analytic.h"
#include "grin/scene.h"
#include "grin/tracer.h"

using namespace grin;

namespace {

std::string rod(const std::string& dispersion, double length) {
  return R"({"bounds": {"min": [-1, -1, 0], "max": [1, 1, )" + std::to_string(length) + R"(]},
    "medium": {"type": "parabolic", "n0": 1.6, "g": 0.3, "dispersion": )" + dispersion + R"(},
    "integrator": {"type": "sharma", "step": 0.005, "max_steps": 1000000},
    "seeds": [{"type": "rays", "rays": [{"origin": [0.2, 0, 0], "direction": [0, 0, 1]}]}]})";
}

// Cauchy laws per coefficient: n0 = 1.6 + 0.01 (1/l^2 - 1/l_ref^2), g = 0.3 + 0.004 (1/l^2 -
// 1/l_ref^2) per mm (l in um, l_ref 587.6 nm).
const std::string kLaws = R"({"n0": {"law": "cauchy", "B": 0.01}, "g": {"law": "cauchy", "B": 0.004}})";
double cauchy(double v, double B, double nm) { return v + B * (1 / (nm * nm * 1e-6) - 1 / (587.6 * 587.6 * 1e-6)); }
}  // namespace

TEST_CASE("a Selfoc rod with chromatic n0 and g crosses its axis at the period of g at each wavelength",
          "[chromatic][exact]") {
  // n^2 = n0^2 (1 - g^2 rho^2): a ray launched parallel to the axis at rho0 is
  // rho(z) = rho0 cos(W z), W = g / sqrt(1 - g^2 rho0^2) (z = n(rho0) t), whatever n0: it crosses the
  // axis at z = (m + 1/2) pi / W, a period of 2 pi / W, about 2 pi / g(l).
  const Scene sc = parseScene(rod(kLaws, 45));
  const auto* m = dynamic_cast<const ChromaticParabolicMedium*>(sc.medium.get());
  REQUIRE(m);
  const Tracer tracer(sc.world(), sc.bounds, sc.settings);
  double previousPeriod = 0;
  for (double nm : {450.0, 587.6, 656.3}) {
    const double g = cauchy(0.3, 0.004, nm), n0 = cauchy(1.6, 0.01, nm);
    CHECK(m->gAt(nm) == Approx(g).epsilon(1e-14));
    CHECK(sc.medium->index({0, 0, 1}, nm) == Approx(n0).epsilon(1e-14));
    const double W = g / std::sqrt(1 - g * g * 0.04);
    Seed seed{{0.2, 0, 0}, {0, 0, 1}};
    seed.wavelength = nm;
    const RayPath p = tracer.trace(seed);
    REQUIRE(p.reason == Termination::LeftBox);
    // Axis crossings: between two recorded points of opposite x, from the earlier one along its
    // direction (x'' = -W^2 x vanishes at the crossing: the error is of the step cubed).
    std::vector<double> crossings;
    for (std::size_t i = 1; i < p.r.size(); ++i)
      if ((p.r[i - 1].x > 0) != (p.r[i].x > 0))
        crossings.push_back(p.r[i - 1].z - p.r[i - 1].x * p.dir[i - 1].z / p.dir[i - 1].x);
    INFO(nm << " nm: g " << g << ", W " << W);
    REQUIRE(crossings.size() >= 4);
    for (std::size_t k = 0; k < crossings.size(); ++k) CHECK(crossings[k] == Approx((k + 0.5) * kPi / W).epsilon(1e-9));
    const double period = crossings[2] - crossings[0];
    CHECK(period == Approx(2 * kPi / W).epsilon(1e-9));
    // Blue is bent more (g larger): the period shortens towards the blue.
    if (previousPeriod > 0) CHECK(period > previousPeriod);
    previousPeriod = period;
  }
  // Each wavelength its own path.
  CHECK(sc.medium->wavelengthGroups({450, 587.6, 656.3, 450}).size() == 3);
}

TEST_CASE("a law per coefficient: only for a parabolic medium, and never a negative g", "[chromatic][scene][errors]") {
  auto fails = [](const std::string& text, const std::string& needle) {
    try {
      parseScene(text, "rod.json");
      FAIL("accepted");
    } catch (const Error& e) {
      const std::string what = e.what();
      INFO(what);
      CHECK(what.find("rod.json") != std::string::npos);
      CHECK(what.find(needle) != std::string::npos);
    }
  };
  fails(rod(R"({"g": {"law": "cauchy", "B": -0.5}})", 10), "/medium/dispersion/g");
  fails(rod(R"({"n0": {"law": "cauchy", "B": 0.01}, "k": 1})", 10), "/medium/dispersion");
  fails(rod(R"({})", 10), "needs a law");
  const std::string lune = R"({"bounds": {"min": [-1, -1, -1], "max": [1, 1, 1]},
    "medium": {"type": "luneburg", "radius": 0.5, "dispersion": {"g": {"law": "cauchy", "B": 0.01}}},
    "seeds": [{"type": "rays", "rays": [{"origin": [0, 0, -0.9], "direction": [0, 0, 1]}]}]})";
  fails(lune, "is for a \"parabolic\" medium");
  fails(R"({"bounds": {"min": [-1, -1, 0], "max": [1, 1, 1]}, "medium": {"type": "polynomial", "n0": 1.5, "dispersion": {"g": {"law": "cauchy", "B": 0.01}}}, "seeds": [{"type": "rays", "rays": [{"origin": [0, 0, 0.1], "direction": [0, 0, 1]}]}]})", "/medium/dispersion");
}

TEST_CASE("a Gradient 3 polynomial with chromatic coefficients is, at each wavelength, the polynomial of its coefficients there",
          "[chromatic]") {
  // Two routes to one ray: the chromatic medium at l, and a plain polynomial medium built from
  // the coefficients the laws give at l (Cauchy offsets checked by hand): the same path bit for bit.
  const std::string text = R"({"bounds": {"min": [-1, -1, 0], "max": [1, 1, 20]},
    "medium": {"type": "polynomial", "n0": 1.6, "nr2": -0.02, "nr4": 0.001, "nz1": 0.001,
               "dispersion": {"n0": {"law": "cauchy", "B": 0.01}, "nr2": {"law": "cauchy", "B": -0.002, "reference_nm": 550}}},
    "integrator": {"type": "sharma", "step": 0.01, "max_steps": 1000000},
    "seeds": [{"type": "rays", "rays": [{"origin": [0.3, 0, 0], "direction": [0, 0, 1]}]}]})";
  const Scene sc = parseScene(text);
  const auto* m = dynamic_cast<const ChromaticPolynomialMedium*>(sc.medium.get());
  REQUIRE(m);
  for (double nm : {450.0, 550.0, 656.3}) {
    const PolynomialMedium::Coefficients c = m->coefficientsAt(nm);
    CHECK(c.n0 == Approx(cauchy(1.6, 0.01, nm)).epsilon(1e-14));
    CHECK(c.nr2 == Approx(-0.02 - 0.002 * (1 / (nm * nm * 1e-6) - 1 / (550.0 * 550.0 * 1e-6))).epsilon(1e-13));
    CHECK(c.nr4 == 0.001);
    CHECK(c.nz1 == 0.001);
    auto plain = std::make_shared<PolynomialMedium>(c, Vec3(), Vec3(0, 0, 1));
    Seed seed{{0.3, 0, 0}, {0, 0, 1}};
    seed.wavelength = nm;
    const RayPath p = Tracer(sc.world(), sc.bounds, sc.settings).trace(seed);
    const RayPath q = Tracer(World{{plain}, 0, nullptr}, sc.bounds, sc.settings).trace(seed);
    INFO(nm << " nm");
    REQUIRE(p.r.size() == q.r.size());
    bool same = true;
    for (std::size_t k = 0; k < p.r.size(); ++k) same = same && p.r[k].x == q.r[k].x && p.r[k].z == q.r[k].z;
    CHECK(same);
  }
  CHECK(sc.medium->wavelengthGroups({450, 550, 450}).size() == 2);
}
