// grin bench stability: how each integrator behaves on each hard case of bench/stability.h (the same set-ups
// as tests/test_stability.cpp, where the expected behaviour is asserted), and the random-ray run:
// N random rays (random media from the analytic set and three grids, edge-case parameters,
// degenerate seeds and directions, small step budgets), each traced with all five integrators,
// every output value checked finite. Counter-based randomness: ray i's case is a function of
// (seed, i) alone, so a run is reproducible and independent of the thread count.
#include "bench_stability.h"

#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <thread>

#include "grin/error.h"
#include "grin/file.h"
#include "grin/exact.h"
#include "grin/media/vdb.h"
#include "grin/media/voxelize.h"
#include "stability.h"

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace grin::apps {

bool drawChart(const char* argv0, const char* kind, const std::string& jsonPath,
               const std::string& png) {
  fs::path py = "python3";
  if (const char* p = std::getenv("GRIN_PYTHON")) py = p;
  else {
    std::error_code ec;
    const fs::path exe = fs::canonical(fs::path(argv0), ec);
    if (!ec) {
      const fs::path venv = exe.parent_path().parent_path().parent_path() / ".venv/bin/python";
      if (fs::exists(venv)) py = venv;
    }
  }
  const std::string cmd = "\"" + py.string() + "\" -m grin.charts " + kind + " \"" + jsonPath +
                          "\" \"" + png + "\"";
  if (std::system(cmd.c_str()) != 0) {
    std::fprintf(stderr, "grin: warning: no chart drawn (needs the grin Python package with "
                         "matplotlib: run scripts/setup); the figures are in %s\n", jsonPath.c_str());
    return false;
  }
  std::printf("wrote %s\n", png.c_str());
  return true;
}

namespace {

using Clock = std::chrono::steady_clock;
using stability::allFinite;
using stability::kIntegrators;
using stability::traceWith;

void writeText(const std::string& text, const fs::path& path) { writeTextAtomically(path.string(), text); }

// The demo fiber: n 1.50 on the axis, 1.45 at 0.5 mm.
constexpr double kN0 = 1.5;
double fiberG() { return std::sqrt((1 - (1.45 * 1.45) / (kN0 * kN0)) / 0.25); }
MediumPtr fiber() { return std::make_shared<ParabolicMedium>(kN0, fiberG(), Vec3(), Vec3(0, 0, 1)); }


RayState initialState(const Medium& m, const Seed& seed) {
  RayState s;
  s.r = seed.origin;
  s.T = normalize(seed.direction) * m.index(seed.origin);
  return s;
}

/// One cell of the table.
struct Cell {
  std::string reason;
  double metric = NAN;  ///< the case's error measure (see Case::metric)
  bool finite = true;
  std::int64_t steps = 0, rejected = 0;
  std::string note;
};

struct Case {
  std::string name, metric, expected;
  std::function<Cell(IntegratorType)> run;
};

Cell cellOf(const RayPath& p, double metric, std::string note = {}) {
  Cell c;
  c.reason = terminationName(p.reason);
  c.metric = metric;
  c.finite = allFinite(p);
  c.steps = p.steps + p.straightSegments;
  c.rejected = p.rejected;
  c.note = std::move(note);
  return c;
}

std::shared_ptr<VdbMedium> fiberGrid(double h, VdbInterpolation interp, double lz) {
  VoxelizeOptions o;
  o.region = {{-0.7, -0.7, -0.3}, {0.7, 0.7, lz + 0.3}};
  o.voxelSize = h;
  o.background = 1.45;
  o.minIndex = 1.45;
  return std::make_shared<VdbMedium>(voxelize(*fiber(), o), interp);
}

std::shared_ptr<VdbMedium> jumpGrid(double n1, double n2, double h, VdbInterpolation interp) {
  VoxelizeOptions o;
  o.region = {{-1.2, -1.2, -1.2}, {1.2, 1.2, 1.2}};
  o.voxelSize = h;
  o.background = n2;
  o.tolerance = 0;
  auto f = [=](const Vec3& r, double& n) { n = r.x < 0.5 * h ? n1 : n2; return true; };
  return std::make_shared<VdbMedium>(voxelize(f, o), interp);
}

using stability::catenaryY;
using stability::linearGrid;

std::vector<Case> hardCases() {
  std::vector<Case> cases;
  const double g = fiberG(), W = kN0 * g;

  cases.push_back({"mirage turning point", "max |r - exact parabola| over the points",
                   "turns at y_min exactly, comes back up (Euler: lags by D h t/2)",
                   [](IntegratorType type) {
    const double a = 0.2, th = 0.2;
    auto m = std::make_shared<LinearN2Medium>(Vec3(), Vec3(0, a, 0), 1.0);
    const Seed seed{{0, 0.5, 0}, {std::cos(th), -std::sin(th), 0}};
    const RayState s0 = initialState(*m, seed);
    const RayPath p = traceWith(m, {{-0.1, 0.0, -0.5}, {6, 1, 0.5}}, type, 0.037, seed);
    double worst = 0;
    for (std::size_t k = 0; k < p.r.size(); ++k)
      worst = std::max(worst, norm(p.r[k] - exact::linearN2(Vec3(), Vec3(0, a, 0), 1.0, s0, p.t[k]).r));
    return cellOf(p, worst);
  }});

  cases.push_back({"straight down the gradient (turns at n = 0)", "|y_end - 1| (1 = back at the top)",
                   "returns up the same line; x, z exactly 0", [](IntegratorType type) {
    auto m = std::make_shared<LinearN2Medium>(Vec3(), Vec3(0, 0.5, 0), 1.0);
    const RayPath p = traceWith(m, {{-1, -3, -1}, {1, 1, 1}}, type, 0.047, Seed{{0, 0, 0}, {0, -1, 0}});
    double off = 0;
    for (const Vec3& r : p.r) off = std::max({off, std::fabs(r.x), std::fabs(r.z)});
    std::ostringstream note;
    if (p.reason != Termination::LeftBox) note << "stopped at y = " << p.end.r.y;
    if (off > 0) note << " off the line by " << off;
    return cellOf(p, std::fabs(p.end.r.y - 1), note.str());
  }});

  cases.push_back({"steps far too large: stability limit z = W dt", "measured first z with growth (theory in note)",
                   "bounded below the limit, thrown out above", [W](IntegratorType type) {
    auto m = fiber();
    const double A0 = 1e-6 / fiberG();
    const Box box{{-0.5 / fiberG(), -0.5 / fiberG(), -1}, {0.5 / fiberG(), 0.5 / fiberG(), 1e9}};
    const Seed seed{{A0, 0, 0}, {0, 0, 1}};
    const double n = m->index(seed.origin);
    const double theory = stability::stabilityLimit(type);
    // First z (steps of 0.01) where 2000 steps multiply the amplitude by more than 10.
    double measured = NAN;
    RayPath last;
    for (double z = 0.01; z < 6; z += 0.01) {
      last = traceWith(m, box, type, z * n / W, seed, 1e-9, 2000, INFINITY, false);
      const RayState& e = last.end;
      const double amp = std::sqrt(e.r.x * e.r.x + e.r.y * e.r.y + (e.T.x * e.T.x + e.T.y * e.T.y) / (W * W));
      if (last.reason != Termination::MaxSteps || amp > 10 * A0) { measured = z; break; }
    }
    std::ostringstream note;
    note << "theory " << (type == IntegratorType::Adaptive ? "weakly unstable (rho-1 ~ 4e-6 z^8); adaptive steps" : "")
         << (type == IntegratorType::Adaptive ? "" : std::to_string(theory).substr(0, 6));
    if (type == IntegratorType::Adaptive) {
      // The adaptive integrator controls its own step: measured = accepted z starting from a
      // step 1000x too large (no invalid index: fish-eye).
      auto fe = std::make_shared<FisheyeMedium>(Vec3(), 1.0, 2.0);
      const Seed s{{0.5, 0, 0}, {0.3, 1, 0.2}};
      const RayPath p = traceWith(fe, {{-10, -10, -10}, {10, 10, 10}}, type, 1000, s, 1e-9, 100000, 10);
      Cell c = cellOf(p, measured, "started at step 1000: " + std::to_string(p.rejected) + " rejections, then controlled");
      return c;
    }
    Cell c = cellOf(last, measured, note.str());
    c.finite = c.finite && allFinite(last);
    return c;
  }});

  cases.push_back({"trilinear grid, adaptive: faces crossed", "(steps + rejected) per voxel face crossed",
                   "bounded per face, no stall (tricubic in note)", [](IntegratorType type) {
    const double h = 0.05, lz = 3;
    const Box box{{-1, -1, 0}, {1, 1, lz}};
    const Seed seed{{0.2, 0.05, 0}, {0.03, 0.1, 1}};
    const RayPath pt = traceWith(fiberGrid(h, VdbInterpolation::Trilinear, lz), box, type, 0.01, seed, 1e-9);
    const RayPath pc = traceWith(fiberGrid(h, VdbInterpolation::Tricubic, lz), box, type, 0.01, seed, 1e-9);
    std::int64_t faces = 0;
    for (std::size_t k = 1; k < pt.r.size(); ++k)
      for (int a = 0; a < 3; ++a)
        faces += std::llabs((long long)std::floor(pt.r[k][a] / h) - (long long)std::floor(pt.r[k - 1][a] / h));
    std::ostringstream note;
    note << pt.steps << "+" << pt.rejected << " over " << faces << " faces; tricubic " << pc.steps << "+" << pc.rejected;
    Cell c = cellOf(pt, double(pt.steps + pt.rejected) / std::max<std::int64_t>(faces, 1), note.str());
    c.finite = c.finite && allFinite(pc);
    return c;
  }});

  cases.push_back({"index jump 1.5 -> 1 in a trilinear grid, 30 deg", "|dir - Snell| after the ramp (step 0.01)",
                   "Ty conserved exactly; Snell to accuracy", [](IntegratorType type) {
    const double th = kPi / 6;
    const Seed seed{{-0.5, -0.6, 0.013}, {std::cos(th), std::sin(th), 0}};
    const RayPath p = traceWith(jumpGrid(1.5, 1.0, 0.1, VdbInterpolation::Trilinear),
                                {{-0.8, -0.8, -0.8}, {0.8, 0.8, 0.8}}, type, 0.01, seed, 1e-10);
    const double Ty = 1.5 * std::sin(th);
    const Vec3 want(std::sqrt(1 - Ty * Ty), Ty, 0);
    std::ostringstream note;
    note << "Ty drift " << std::fabs(p.end.T.y - Ty);
    return cellOf(p, norm(normalize(p.end.T) - want), note.str());
  }});

  cases.push_back({"rays along faces / edges / corners (linear-n grid, trilinear)", "max |y - catenary| of 3 rays",
                   "exact ray to float storage (~1e-6)", [](IntegratorType type) {
    auto m = linearGrid(VdbInterpolation::Trilinear);
    const Seed seeds[] = {{{-0.8, 0, 0}, {1, 0, 0}}, {{-0.8, -0.3, 0}, {1, 0.4, 0}}, {{-0.5, -0.5, -0.5}, {1, 1, 1}}};
    double worst = 0;
    RayPath p;
    bool finite = true;
    for (const Seed& s : seeds) {
      p = traceWith(m, {{-0.9, -0.9, -0.9}, {0.9, 0.9, 0.9}}, type, 0.02, s, 1e-10);
      finite = finite && allFinite(p);
      const Vec3 d = normalize(s.direction), e = p.end.r - s.origin;
      const double ux = d.x / std::hypot(d.x, d.z), uz = d.z / std::hypot(d.x, d.z);
      worst = std::max(worst, std::fabs(p.end.r.y - catenaryY(s, 1.3, 0.2, e.x * ux + e.z * uz)));
    }
    Cell c = cellOf(p, worst);
    c.finite = finite;
    return c;
  }});

  cases.push_back({"n close to 1: top of a ray in air (ns - 1 = 3e-4)", "|top height - exact| (km)",
                   "tops out at h_t = -H ln((c-1)/(ns-1))", [](IntegratorType type) {
    const double ns = 1.0003, H = 8, th = 0.01;
    auto m = std::make_shared<ExponentialMedium>(Vec3(), Vec3(0, 1, 0), ns, H);
    const Seed seed{{0, 0, 0}, {std::cos(th), std::sin(th), 0}};
    const double ht = -H * std::log((ns * std::cos(th) - 1) / (ns - 1));
    const RayPath p = traceWith(m, {{-1, -1, -1}, {2000, 20, 1}}, type, 2.0, seed, 1e-12);
    double top = -INFINITY;
    std::size_t k = 0;
    for (std::size_t i = 0; i < p.r.size(); ++i)
      if (p.r[i].y > top) { top = p.r[i].y; k = i; }
    IndexSample S;
    m->sample(p.r[k], 550, S);
    const double Ty = p.dir[k].y * S.n;
    return cellOf(p, std::fabs(top + Ty * Ty / (2 * std::fabs(S.D.y)) - ht));
  }});

  cases.push_back({"very long path: 2e5 steps at z = 0.3 in the fiber", "|E/E0 - 1|, E = transverse energy (|T|^2 - n^2 drift)",
                   "Sharma: det^N, RK4: |R|^2N, symplectic bounded", [W](IntegratorType type) {
    auto m = fiber();
    const Seed seed{{0.1, 0.05, 0}, {0.02, 0.05, 1}};
    const RayState s0 = initialState(*m, seed);
    auto E = [W](const RayState& s) { return s.T.x * s.T.x + s.T.y * s.T.y + W * W * (s.r.x * s.r.x + s.r.y * s.r.y); };
    const RayPath p = traceWith(m, {{-1, -1, -1}, {1, 1, 1e12}}, type, 0.3 * norm(s0.T) / W, seed, 1e-10,
                                200000, INFINITY, false);
    const RayState ex = exact::parabolic(kN0, fiberG(), s0, p.end.t);
    std::ostringstream note;
    note << "L error " << std::fabs(p.end.L - ex.L);
    return cellOf(p, std::fabs(E(p.end) / E(s0) - 1), note.str());
  }});

  cases.push_back({"trapped: Maxwell fish-eye, 3 loops", "|r_end - r0| after 3 circumferences",
                   "MaxPropagation exactly at 3 loops, back at the start", [](IntegratorType type) {
    auto m = std::make_shared<FisheyeMedium>(Vec3(), 1.0, 2.0);
    const Seed seed{{0.5, 0, 0}, {0.3, 1, 0.2}};
    const Vec3 q = seed.origin * (-1 / norm2(seed.origin)), d0 = normalize(seed.direction);
    const double rho = norm2(q - seed.origin) / (2 * norm(cross(q - seed.origin, d0)));
    const RayPath p = traceWith(m, {{-10, -10, -10}, {10, 10, 10}}, type, 0.002, seed, 1e-11,
                                10000000, 3 * 2 * kPi * rho, false);
    return cellOf(p, norm(p.end.r - seed.origin));
  }});

  cases.push_back({"grazing the Luneburg sphere from inside (|r0| = 1 - 1e-6)", "|end - exact exit line|",
                   "leaves at t = pi R/4, then straight", [](IntegratorType type) {
    auto m = std::make_shared<LuneburgMedium>(Vec3(), 1.0);
    const double a = 1 - 1e-6;
    const Seed seed{{a, 0, 0}, {0, 1, 0}};
    const Vec3 T0(0, std::sqrt(2 - a * a), 0);
    const Vec3 exitP = (seed.origin + T0) / std::sqrt(2.0), exitD = normalize(T0 - seed.origin);
    const Box box{{-3, -3, -3}, {3, 3, 3}};
    const RayPath p = traceWith(m, box, type, 0.001, seed, 1e-12);
    const Vec3 d = p.end.r - exitP;
    return cellOf(p, norm(d - exitD * dot(d, exitD)));
  }});

  cases.push_back({"steep layer: n 2.5 -> 1 within H = 1e-3", "| |T| - n | at the top (step 1e-4)",
                   "Tx exact; |T| = 1 above the layer", [](IntegratorType type) {
    auto m = std::make_shared<ExponentialMedium>(Vec3(), Vec3(0, 1, 0), 2.5, 1e-3);
    const RayPath p = traceWith(m, {{-1, 0, -1}, {1, 1, 1}}, type, 1e-4, Seed{{-0.5, 0, 0}, {0.3, 1, 0}}, 1e-10);
    return cellOf(p, std::fabs(norm(p.end.T) - p.endIndex));
  }});
  return cases;
}

/// A Markdown table cell: '|' escaped.
std::string cell(const std::string& t) {
  std::string out;
  for (char ch : t) { if (ch == '|') out += "\\|"; else out += ch; }
  return out;
}

std::string fmt(double v) {
  char b[32];
  if (std::isnan(v)) return "-";
  std::snprintf(b, sizeof b, v != 0 && (std::fabs(v) < 1e-2 || std::fabs(v) >= 1e4) ? "%.1e" : "%.3g", v);
  return b;
}

}  // namespace

int runBenchStability(const BenchOptions& o, const StabilityOptions& so, const char* argv0) {
  fs::create_directories(o.outDir);
  json out;
  out["benchmark"] = "stability";
  out["hardware_concurrency"] = std::thread::hardware_concurrency();
  std::ostringstream md;
  int rc = 0;

  if (!so.randomOnly) {
    const std::vector<Case> cases = hardCases();
    json table = json::array();
    md << "| case | metric | expected |";
    for (IntegratorType t : kIntegrators) md << " " << integratorName(t) << " |";
    md << "\n|---|---|---|";
    for (std::size_t k = 0; k < kIntegrators.size(); ++k) md << "---|";
    md << "\n";
    std::printf("stability: how each integrator behaves on each hard case\n");
    for (const Case& c : cases) {
      json row;
      row["case"] = c.name;
      row["metric"] = c.metric;
      row["expected"] = c.expected;
      md << "| " << cell(c.name) << " | " << cell(c.metric) << " | " << cell(c.expected) << " |";
      std::printf("\n%s\n  metric: %s; expected: %s\n", c.name.c_str(), c.metric.c_str(), c.expected.c_str());
      for (IntegratorType t : kIntegrators) {
        const Cell cell = c.run(t);
        row["integrators"][integratorName(t)] = {{"reason", cell.reason}, {"metric", std::isfinite(cell.metric) ? json(cell.metric) : json(nullptr)},
                                                 {"finite", cell.finite}, {"steps", cell.steps},
                                                 {"rejected", cell.rejected}, {"note", cell.note}};
        std::printf("  %-11s %-16s %10s  steps %8lld rejected %6lld%s  %s\n", integratorName(t), cell.reason.c_str(),
                    fmt(cell.metric).c_str(), (long long)cell.steps, (long long)cell.rejected,
                    cell.finite ? "" : "  NOT FINITE", cell.note.c_str());
        md << " " << fmt(cell.metric) << " (" << cell.reason << (cell.note.empty() ? "" : "; " + apps::cell(cell.note))
           << (cell.finite ? "" : "; NOT FINITE") << ") |";
        if (!cell.finite) rc = 1;
      }
      md << "\n";
      table.push_back(row);
    }
    json limits;
    for (IntegratorType t : kIntegrators) {
      json curve = json::array();
      for (double z = 0.05; z <= 4.0001; z += 0.05)
        curve.push_back({z, stability::spectralRadius(stability::stepMatrix(t, z))});
      limits[integratorName(t)] = {{"theory_limit", stability::stabilityLimit(t)}, {"spectral_radius", curve}};
    }
    out["table"] = table;
    out["linear_stability"] = limits;
  }

  if (!so.tableOnly) {
    std::printf("\nrandom rays: %llu, each with all 5 integrators (seed %llu)\n",
                (unsigned long long)so.rays, (unsigned long long)so.seed);
    const auto grids = stability::randomGrids();
    const auto t0 = Clock::now();
    stability::RandomRunResult r = stability::randomRayRun(so.rays, so.seed, so.threads, grids);
    r.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    json rr;
    rr["rays"] = r.rays;
    rr["traces"] = r.traces;
    rr["non_finite"] = r.nonFinite;
    rr["steps"] = r.steps;
    rr["evaluations"] = r.evaluations;
    rr["seconds"] = r.seconds;
    rr["seed"] = so.seed;
    rr["threads"] = so.threads > 0 ? so.threads : int(std::thread::hardware_concurrency());
    for (int k = 0; k < 5; ++k)
      for (int j = 0; j < kTerminationCount; ++j)
        if (r.reasons[k][j]) rr["reasons"][integratorName(kIntegrators[k])][terminationName(Termination(j))] = r.reasons[k][j];
    json fails = json::array();
    for (const auto& f : r.failures) fails.push_back({{"ray", f.first}, {"integrator", integratorName(kIntegrators[f.second])}});
    rr["failures"] = fails;
    out["random"] = rr;
    std::printf("  %llu traces, %llu steps, %.1f s (%.2f M traces/s): %llu with a value not finite\n",
                (unsigned long long)r.traces, (unsigned long long)r.steps, r.seconds,
                r.traces / r.seconds * 1e-6, (unsigned long long)r.nonFinite);
    for (int k = 0; k < 5; ++k) {
      std::printf("  %-11s", integratorName(kIntegrators[k]));
      for (int j = 1; j < kTerminationCount; ++j)
        if (r.reasons[k][j]) std::printf(" %s %lld", terminationName(Termination(j)), (long long)r.reasons[k][j]);
      std::printf("\n");
    }
    for (const auto& f : r.failures)
      std::printf("  not finite: ray %llu with %s\n", (unsigned long long)f.first, integratorName(kIntegrators[f.second]));
    md << "\nRandom rays: " << r.rays << " rays x 5 integrators = " << r.traces << " traces in "
       << fmt(r.seconds) << " s; traces with a non-finite output value: " << r.nonFinite << ".\n";
    if (r.nonFinite) rc = 1;
  }

  const fs::path jsonPath = fs::path(o.outDir) / "stability.json";
  std::ofstream(jsonPath) << out.dump(1) << "\n";
  std::printf("wrote %s\n", jsonPath.string().c_str());
  if (!so.randomOnly) {
    const fs::path mdPath = fs::path(o.outDir) / "stability.md";
    writeText(md.str(), mdPath);
    std::printf("wrote %s\n", mdPath.string().c_str());
    drawChart(argv0, "stability", jsonPath.string(), (fs::path(o.outDir) / "stability.png").string());
  }
  return rc;
}

}  // namespace grin::apps
