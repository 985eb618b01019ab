// Convergence orders, invariants, reversibility, the adaptive tolerance, and determinism.
#include <catch2/catch.hpp>

#include <chrono>
#include <cmath>

#include "grin/integrators.h"
#include "helpers.h"

using namespace grin;
using namespace grin::test;

namespace {
const Seed kSeed{{0.2, 0.05, 0}, {0.03, 0.1, 1}};

double errorAt(IntegratorType type, int nsteps, double* Lerr = nullptr) {
  TraceSettings cfg;
  cfg.integrator = type;
  cfg.step = pitch() / nsteps;
  cfg.maxPropagation = pitch();
  const RayPath p = Tracer(fiber(), fiberBox(), cfg).trace(kSeed);
  return parabolicError(p, kSeed, Lerr);
}
}  // namespace

TEST_CASE("measured convergence order of each fixed-step integrator", "[convergence]") {
  struct Row { IntegratorType type; int order; int n; };
  for (const Row& row : {Row{IntegratorType::Euler, 1, 4000}, Row{IntegratorType::RK4, 4, 50},
                         Row{IntegratorType::Sharma, 4, 50}, Row{IntegratorType::Symplectic, 4, 50}}) {
    double L1, L2, L3;
    const double e1 = errorAt(row.type, row.n, &L1);
    const double e2 = errorAt(row.type, 2 * row.n, &L2);
    const double e3 = errorAt(row.type, 4 * row.n, &L3);
    const double p1 = std::log2(e1 / e2), p2 = std::log2(e2 / e3);
    const double q2 = std::log2(L2 / L3);
    INFO(integratorName(row.type) << ": errors " << e1 << " " << e2 << " " << e3 << " orders "
                                  << p1 << " " << p2 << "; optical path order " << q2);
    CHECK(std::fabs(p2 - row.order) < 0.25);
    CHECK(std::fabs(p1 - row.order) < 0.4);
    CHECK(q2 > row.order - 0.5);  // optical path to the order of the positions (or better)
  }
}

TEST_CASE("RKN6(4) pair: sixth order, fourth-order embedded estimate", "[convergence][adaptive]") {
  // Fixed steps of the pair on the fiber, outside the tracer: order of the solution and of the
  // error estimate (the tableau's transcription is checked by its orders, not by its digits).
  auto m = fiber();
  auto f = [&m](const Vec3& r, IndexSample& S) { return m->eval(r, 550, S); };
  auto run = [&](int n, double* est) {
    RayState s = initialState(*m, kSeed);
    const RayState s0 = s;
    IndexSample S;
    m->eval(s.r, 550, S);
    const double dt = pitch() / kN0 / n;
    double worst = 0;
    for (int i = 0; i < n; ++i) {
      StepResult r = stepRKN64(f, s, S, dt, 1.0);
      worst = std::max(worst, r.errorRatio);
      s = r.end;
      S = r.endSample;
    }
    *est = worst;
    return norm(s.r - exact::parabolic(kN0, fiberG(), s0, s.t).r);
  };
  double est1, est2, est3;
  const double e1 = run(20, &est1), e2 = run(40, &est2), e3 = run(80, &est3);
  INFO("errors " << e1 << " " << e2 << " " << e3 << " estimates " << est1 << " " << est2 << " " << est3);
  CHECK(std::log2(e1 / e2) == Approx(6).margin(0.35));
  CHECK(std::log2(e2 / e3) == Approx(6).margin(0.35));
  // The estimate is a local error per unit length of a 4th-order embedded solution: h^4.
  CHECK(std::log2(est2 / est3) == Approx(4).margin(0.35));
  // The weights satisfy the conditions every Nystrom method does.
  const RKN64Tableau& k = rkn64();
  double sb = 0, sbb = 0, se = 0, seb = 0;
  for (int j = 0; j < 6; ++j) { sb += k.b[j]; sbb += k.bbar[j]; se += k.e[j]; seb += k.ebar[j]; }
  CHECK(sb == Approx(1.0).margin(1e-14));
  CHECK(sbb == Approx(0.5).margin(1e-14));
  CHECK(se == Approx(0.0).margin(1e-14));
  CHECK(seb == Approx(0.0).margin(1e-14));
  for (int i = 1; i < 6; ++i) {
    double row = 0;
    for (int j = 0; j < i; ++j) row += k.a[i][j];
    CHECK(row == Approx(0.5 * k.c[i] * k.c[i]).margin(1e-14));
  }
}

TEST_CASE("the adaptive integrator meets its tolerance", "[adaptive]") {
  double previous = INFINITY;
  std::int64_t previousSteps = 0;
  for (double tol : {1e-5, 1e-7, 1e-9}) {
    TraceSettings cfg;
    cfg.integrator = IntegratorType::Adaptive;
    cfg.tolerance = tol;
    cfg.step = 0.5;
    cfg.maxPropagation = pitch();
    const RayPath p = Tracer(fiber(), fiberBox(), cfg).trace(kSeed);
    REQUIRE(p.reason == Termination::MaxPropagation);
    const double rel = parabolicError(p, kSeed) / p.end.s;
    INFO("tolerance " << tol << ": relative end error " << rel << " in " << p.steps << " steps, "
                      << p.rejected << " rejected");
    // The local error per unit length is held below tol; over one pitch of a stable oscillation
    // the global error per unit length stays within a small multiple of it.
    CHECK(rel < 3 * tol);
    // A tighter tolerance buys accuracy with more steps.
    CHECK(rel < previous);
    CHECK(p.steps > previousSteps);
    previous = rel;
    previousSteps = p.steps;
  }
}

TEST_CASE("|T| = n along the ray", "[invariant]") {
  for (IntegratorType type : {IntegratorType::RK4, IntegratorType::Sharma,
                              IntegratorType::Symplectic, IntegratorType::Adaptive}) {
    TraceSettings cfg;
    cfg.integrator = type;
    cfg.step = pitch() / 200;
    cfg.tolerance = 1e-9;
    cfg.maxPropagation = 5 * pitch();
    const RayPath p = Tracer(fiber(), fiberBox(), cfg).trace(kSeed);
    double worst = 0;
    auto m = fiber();
    for (std::size_t i = 0; i < p.r.size(); ++i) {
      // |T| is not recorded; rebuild it from the unit direction: check n through the end state
      worst = std::max(worst, std::fabs(p.n[i] - m->index(p.r[i])));
    }
    INFO(integratorName(type) << " |T|-n at the end " << norm(p.end.T) - p.endIndex);
    CHECK(worst < 1e-14);  // recorded n is the index at the recorded point
    CHECK(std::fabs(norm(p.end.T) - p.endIndex) < 1e-7);
  }
}

TEST_CASE("symplectic: |T| - n stays bounded over long paths where Euler drifts", "[invariant]") {
  auto drift = [](IntegratorType type, double pitches) {
    TraceSettings cfg;
    cfg.integrator = type;
    cfg.step = pitch() / 40;
    cfg.maxPropagation = pitches * pitch();
    cfg.record = false;
    const RayPath p = Tracer(fiber(), {{-1, -1, -1}, {1, 1, 1e6}}, cfg).trace(kSeed);
    return std::fabs(norm(p.end.T) - p.endIndex);
  };
  const double s10 = drift(IntegratorType::Symplectic, 10), s1000 = drift(IntegratorType::Symplectic, 1000);
  INFO("symplectic drift after 10 pitches " << s10 << ", after 1000 " << s1000);
  CHECK(s1000 < 1e-5);
  CHECK(s1000 < 20 * std::max(s10, 1e-12));  // bounded: no secular growth
  CHECK(drift(IntegratorType::Euler, 10) > 100 * s10);
}

TEST_CASE("reversibility: tracing back from the end returns to the start", "[reversibility]") {
  for (IntegratorType type : {IntegratorType::Sharma, IntegratorType::RK4,
                              IntegratorType::Symplectic, IntegratorType::Adaptive}) {
    TraceSettings cfg;
    cfg.integrator = type;
    cfg.step = pitch() / 400;
    cfg.tolerance = 1e-11;
    cfg.maxPropagation = 1.3 * pitch();
    Tracer tracer(fiber(), fiberBox(), cfg);
    const RayPath fwd = tracer.trace(kSeed);
    const RayPath back = tracer.trace(Seed{fwd.end.r, -fwd.end.T});
    INFO(integratorName(type) << ": return distance " << norm(back.end.r - kSeed.origin));
    CHECK(norm(back.end.r - kSeed.origin) < 1e-8);
    CHECK(norm(normalize(-back.end.T) - normalize(kSeed.direction)) < 1e-8);
    CHECK(back.end.L == Approx(fwd.end.L).epsilon(1e-10));
  }
}

TEST_CASE("same paths whatever the thread count", "[determinism]") {
  std::vector<Seed> seeds;
  for (int i = 0; i < 300; ++i)
    seeds.push_back({{0.001 * i, 0.0005 * i, 0}, {0.001 * (i % 7), 0.0007 * (i % 11), 1}});
  TraceSettings cfg;
  cfg.integrator = IntegratorType::Adaptive;
  cfg.maxPropagation = 2 * pitch();
  Tracer tracer(fiber(), fiberBox(), cfg);
  const auto one = tracer.traceAll(seeds, 1), two = tracer.traceAll(seeds, 2);
  REQUIRE(one.size() == two.size());
  for (std::size_t i = 0; i < one.size(); ++i) {
    REQUIRE(one[i].r.size() == two[i].r.size());
    for (std::size_t k = 0; k < one[i].r.size(); ++k) {
      REQUIRE(one[i].r[k].x == two[i].r[k].x);
      REQUIRE(one[i].r[k].y == two[i].r[k].y);
      REQUIRE(one[i].r[k].z == two[i].r[k].z);
    }
  }
}

TEST_CASE("traceAll reports progress rising to the total about every hundredth of the rays", "[determinism]") {
  std::vector<Seed> seeds;
  for (int i = 0; i < 1000; ++i) seeds.push_back({{0.0001 * i, 0, 0}, {0.0003 * (i % 13), 0, 1}});
  TraceSettings cfg;
  cfg.maxPropagation = 0.2 * pitch();
  cfg.record = false;
  const Tracer tracer(fiber(), fiberBox(), cfg);
  for (int threads : {1, 2}) {
    std::vector<std::pair<std::size_t, std::size_t>> calls;
    const auto t0 = std::chrono::steady_clock::now();
    const auto paths = tracer.traceAll(seeds, threads, [&](std::size_t d, std::size_t t) { calls.emplace_back(d, t); });
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    INFO("threads " << threads);
    REQUIRE(paths.size() == seeds.size());
    REQUIRE(!calls.empty());
    CHECK(calls.back().first == seeds.size());  // the last report is the whole
    for (std::size_t k = 0; k < calls.size(); ++k) {
      CHECK(calls[k].second == seeds.size());
      if (k > 0) CHECK(calls[k].first > calls[k - 1].first);  // rising, never repeated
    }
    // One report for each hundredth passed (10 rays here), give or take the ranges' ends, and
    // the heartbeat: each thread reports at least every 0.1 s besides, so a slow run (a
    // sanitizer's build, a loaded machine) may add up to one a thread per tenth of a second.
    INFO("calls " << calls.size() << " in " << seconds << " s");
    CHECK(calls.size() >= 50);
    CHECK(calls.size() <= 101 + std::size_t(threads) * (1 + std::size_t(seconds / 0.1)));
  }
}

namespace {
// An index with a hole: valid for x < 0.5 only (as a grid with NaN voxels would be).
class HoleMedium final : public SmoothMedium<HoleMedium> {
 public:
  std::string kind() const override { return "hole"; }
  bool eval(const Vec3& r, double, IndexSample& out) const {
    if (r.x >= 0.5) return false;
    out.n = 1.5 + 0.01 * r.y;
    out.setGradient(Vec3(0, 0.01, 0));
    return true;
  }
};
}  // namespace

TEST_CASE("a ray that meets an invalid index stops with InvalidIndex, no NaN", "[invalid]") {
  for (IntegratorType type : {IntegratorType::Sharma, IntegratorType::Adaptive, IntegratorType::Euler}) {
    TraceSettings cfg;
    cfg.integrator = type;
    cfg.step = 0.03;
    const RayPath p = Tracer(std::make_shared<HoleMedium>(), {{-3, -3, -3}, {3, 3, 3}}, cfg)
                          .trace(Seed{{0, 0, 0}, {1, 0.2, 0.1}});
    INFO(integratorName(type));
    CHECK(p.reason == Termination::InvalidIndex);
    CHECK(p.end.r.x < 0.5);
    CHECK(p.end.r.x > 0.5 - 1e-6);  // it closed in on the edge of the valid region
    for (std::size_t i = 0; i < p.r.size(); ++i) {
      REQUIRE(isFinite(p.r[i]));
      REQUIRE(std::isfinite(p.n[i]));
      REQUIRE(p.n[i] > 0);
    }
  }
  // The parabolic profile gives no index beyond rho = 1/g: a seed there cannot start.
  auto m = std::make_shared<ParabolicMedium>(1.5, 1.0, Vec3(), Vec3(0, 0, 1));
  const RayPath q = Tracer(m, {{-3, -3, -3}, {3, 3, 3}}, TraceSettings{}).trace(Seed{{1.5, 0, 0}, {0, 0, 1}});
  CHECK(q.reason == Termination::InvalidIndex);
  CHECK(q.r.size() == 1);
  CHECK(std::isfinite(q.n[0]));
}

TEST_CASE("limits stop trapped rays cleanly", "[limits]") {
  TraceSettings cfg;
  cfg.step = 0.01;
  cfg.maxSteps = 777;
  const RayPath p = Tracer(fiber(), fiberBox(), cfg).trace(kSeed);
  CHECK(p.reason == Termination::MaxSteps);
  CHECK(p.steps == 777);
  CHECK(p.r.size() == 778);
}
