// Rays against the exact solutions of docs/method.md section 3.
#include <catch2/catch.hpp>

#include "helpers.h"

using namespace grin;
using namespace grin::test;

TEST_CASE("skew rays in the parabolic fiber follow the exact solution", "[exact][parabolic]") {
  auto m = fiber();
  const Seed seeds[] = {{{0.2, 0.05, 0}, {0.03, 0.1, 1}},
                        {{-0.3, 0.1, 0}, {0.05, -0.08, 1}},
                        {{0.0, 0.25, 0}, {0.12, 0.0, 1}}};
  for (const Seed& seed : seeds) {
    TraceSettings cfg;
    cfg.integrator = IntegratorType::Sharma;
    cfg.step = pitch() / 2000;
    cfg.maxPropagation = 2 * pitch();
    const RayPath p = Tracer(m, fiberBox(), cfg).trace(seed);
    REQUIRE(p.reason == Termination::MaxPropagation);
    double Lerr, serr;
    const double err = parabolicError(p, seed, &Lerr, &serr);
    INFO("position " << err << " optical path " << Lerr << " arc length " << serr);
    CHECK(err < 1e-10);
    CHECK(Lerr < 1e-10);
    CHECK(serr < 1e-10);
    CHECK(p.end.s == Approx(2 * pitch()).epsilon(1e-12));
    // Every recorded point lies on the exact ray (not only the end).
    const RayState s0 = initialState(*m, seed);
    double worst = 0;
    for (std::size_t i = 0; i < p.r.size(); ++i)
      worst = std::max(worst, norm(p.r[i] - exact::parabolic(kN0, fiberG(), s0, p.t[i]).r));
    CHECK(worst < 1e-10);
  }
}

TEST_CASE("parallel rays through the Luneburg lens meet at the far side", "[exact][luneburg]") {
  const double R = 2.0;
  auto m = std::make_shared<LuneburgMedium>(Vec3(1, 0, 0), R);
  const Box box{{-3, -3, -3}, {5, 3, 3}};
  const Vec3 focus = Vec3(1, 0, 0) + Vec3(0, 0, R);
  for (IntegratorType type : {IntegratorType::Sharma, IntegratorType::Adaptive}) {
    for (double h : {0.1, 0.5, 1.0, 1.5, 1.9}) {
      TraceSettings cfg;
      cfg.integrator = type;
      cfg.step = 0.002;
      cfg.tolerance = 1e-11;
      const Seed seed{{1 + h, 0.3 * h, -2.9}, {0, 0, 1}};
      const RayPath p = Tracer(m, box, cfg).trace(seed);
      REQUIRE(p.reason == Termination::LeftBox);
      // After the lens the ray is straight: its line passes through the focus.
      const Vec3 u = p.dir.back();
      const Vec3 d = focus - p.end.r;
      const double miss = norm(d - u * dot(d, u));
      // ... leaving along -r0/R, r0 the entry point relative to the centre.
      const Vec3 r0 = Vec3(h, 0.3 * h, -std::sqrt(R * R - h * h * 1.09));
      INFO(integratorName(type) << " h " << h << " miss " << miss);
      CHECK(miss < 1e-8);
      CHECK(norm(u - (-r0 / R)) < 1e-8);
      CHECK(std::fabs(p.endIndex - 1.0) < 1e-15);
    }
  }
}

TEST_CASE("linear n^2: exact parabola through the turning point", "[exact][linear]") {
  // A mirage: n rises with height y, a ray aimed slightly down bends back up.
  const Vec3 o(0, 0, 0), a(0, 2e-4, 0);
  const double n0 = 1.0003;
  auto m = std::make_shared<LinearN2Medium>(o, a, n0);
  const Box box{{-1, -10, -1}, {2000, 200, 1}};
  const Seed seed{{0, 1, 0}, {1, -0.01, 0}};
  for (IntegratorType type : {IntegratorType::Sharma, IntegratorType::RK4,
                              IntegratorType::Symplectic, IntegratorType::Adaptive}) {
    TraceSettings cfg;
    cfg.integrator = type;
    cfg.step = 7.3;  // large: the scheme is exact for constant D whatever the step
    cfg.tolerance = 1e-6;
    cfg.maxPropagation = 1500;
    const RayPath p = Tracer(m, box, cfg).trace(seed);
    REQUIRE(p.reason == Termination::MaxPropagation);
    const RayState s0 = initialState(*m, seed);
    const RayState ex = exact::linearN2(o, a, n0, s0, p.end.t);
    double minY = 1e9;
    for (const Vec3& r : p.r) minY = std::min(minY, r.y);
    INFO(integratorName(type));
    CHECK(p.dir.front().y < 0);
    CHECK(p.dir.back().y > 0);           // it turned
    CHECK(minY < 1.0 - 0.1);
    CHECK(norm(p.end.r - ex.r) < 1e-9);  // round-off over 1500 length units
    CHECK(norm(p.end.T - ex.T) < 1e-12);
    if (type != IntegratorType::Symplectic) CHECK(std::fabs(p.end.L - ex.L) < 1e-9);
  }
}

TEST_CASE("a homogeneous medium gives one straight segment to the box", "[exact][homogeneous]") {
  auto m = std::make_shared<HomogeneousMedium>(1.33);
  const Box box{{0, 0, 0}, {10, 10, 10}};
  TraceSettings cfg;
  const Seed seed{{1, 2, 3}, {1, 0.5, 0.25}};
  const RayPath p = Tracer(m, box, cfg).trace(seed);
  CHECK(p.reason == Termination::LeftBox);
  CHECK(p.steps == 0);
  CHECK(p.straightSegments == 1);
  REQUIRE(p.r.size() == 2);
  CHECK(p.end.r.x == Approx(10.0));
  CHECK(p.end.r.y == Approx(2 + 9 * 0.5));
  CHECK(p.end.L == Approx(1.33 * norm(p.end.r - seed.origin)));
  CHECK(p.end.s == Approx(norm(p.end.r - seed.origin)));
}
