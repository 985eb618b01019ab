// grin bench integrators: error against cost for every integrator on media with exact solutions,
// the tracer's overhead over the bare Sharma arithmetic, and the adaptive integrator's cost at a
// relative error of 1e-10 against fixed-step Sharma. All figures from one run.
#include "bench.h"
#include "bare.h"
#include "bench_stability.h"

#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <thread>

#include "grin/error.h"
#include "grin/file.h"
#include "grin/exact.h"
#include "grin/media/analytic.h"
#include "grin/tracer.h"

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace grin::apps {

std::filesystem::path scenesDir(const char* argv0) {
  std::error_code ec;
  const fs::path exe = fs::canonical(fs::path(argv0), ec);
  if (!ec) {
    const fs::path d = exe.parent_path().parent_path().parent_path() / "data" / "scenes";
    if (fs::exists(d / "fiber_led.json")) return d;
  }
  return fs::path("data") / "scenes";
}

namespace {

using Clock = std::chrono::steady_clock;

/// Seconds per call of f, repeated until `budget` seconds have passed (at least twice).
template <class F>
double timePerCall(const F& f, double budget) {
  int reps = 0;
  const auto t0 = Clock::now();
  double el = 0;
  do {
    f();
    ++reps;
    el = std::chrono::duration<double>(Clock::now() - t0).count();
  } while (el < budget || reps < 2);
  return el / reps;
}

struct Case {
  std::string name;
  MediumPtr medium;
  Box box;
  Seed seed;
  double length;  // arc length to trace (max propagation), or inf to run to the box
  // The exact end point for the traced end state.
  std::function<double(const RayPath&)> positionError;
  std::function<double(const RayPath&)> opticalPathError;
};

// Parabolic fiber of the demo: n 1.50 on the axis, 1.45 at rho = 0.5 mm; a skew ray, one pitch.
Case parabolicCase() {
  const double n0 = 1.5, g = std::sqrt((1 - (1.45 * 1.45) / (n0 * n0)) / 0.25);
  Case c;
  c.name = "parabolic";
  c.medium = std::make_shared<ParabolicMedium>(n0, g, Vec3(), Vec3(0, 0, 1));
  c.box = {{-1, -1, -1}, {1, 1, 40}};
  c.seed = {{0.2, 0, 0}, {0, 0.1, 1}};
  c.length = 2 * kPi / g;  // about one pitch
  auto exactAt = [n0, g, c](const RayPath& p) {
    RayState s0;
    s0.r = c.seed.origin;
    IndexSample S;
    c.medium->sample(s0.r, 550, S);
    s0.T = normalize(c.seed.direction) * S.n;
    return exact::parabolic(n0, g, s0, p.end.t);
  };
  c.positionError = [exactAt](const RayPath& p) { return norm(p.end.r - exactAt(p).r); };
  c.opticalPathError = [exactAt](const RayPath& p) { return std::fabs(p.end.L - exactAt(p).L); };
  return c;
}

// Luneburg lens R = 1 in air: a ray parallel to z at height 0.5 enters, focuses at R*T0 on the
// far side, leaves along -r0/R; traced until it has left the sphere by 0.5.
Case luneburgCase() {
  const double R = 1.0;
  Case c;
  c.name = "luneburg";
  c.medium = std::make_shared<LuneburgMedium>(Vec3(), R);
  c.box = {{-2, -2, -2}, {2, 2, 2}};
  const double h = 0.5;
  c.seed = {{h, 0, -1.5}, {0, 0, 1}};
  const Vec3 r0(h, 0, -std::sqrt(R * R - h * h));  // entry point
  const Vec3 exitPoint(0, 0, R), exitDir = normalize(-r0);
  const double before = 1.5 - std::sqrt(R * R - h * h);
  c.length = INFINITY;
  // Inside, optical path = int n^2 dt over t in [0, pi R/2] with n^2 = 2 - |r|^2/R^2:
  // |r|^2 = R^2 + R (r0.T0) sin(2t/R) and r0.T0 = r0.z: L_in = (pi R/2) - (r0.z/R) * R^2... below.
  const double tin = kPi * R / 2;
  const double Lin = 2 * tin - (R * R * tin + R * r0.z * (R / 2) * (1 - std::cos(2 * tin / R))) / (R * R);
  c.positionError = [exitPoint, exitDir](const RayPath& p) {
    // Distance of the end point from the exact exit line.
    const Vec3 d = p.end.r - exitPoint;
    return norm(d - exitDir * dot(d, exitDir));
  };
  c.opticalPathError = [exitPoint, exitDir, before, Lin](const RayPath& p) {
    const double after = dot(p.end.r - exitPoint, exitDir);
    return std::fabs(p.end.L - (before + Lin + after));
  };
  return c;
}

json runCase(const Case& c, IntegratorType type, double step, double tol, double budget) {
  TraceSettings cfg;
  cfg.integrator = type;
  cfg.step = step;
  cfg.tolerance = tol;
  cfg.maxPropagation = c.length;
  cfg.maxSteps = 100000000;
  Tracer tracer(c.medium, c.box, cfg);
  RayPath p = tracer.trace(c.seed);
  const double sec = timePerCall([&] { p = tracer.trace(c.seed); }, budget);
  const double len = p.end.s;
  json j;
  j["step"] = step;
  if (type == IntegratorType::Adaptive) j["tolerance"] = tol;
  j["steps"] = p.steps;
  j["evaluations"] = p.evaluations;
  j["seconds"] = sec;
  j["position_error"] = c.positionError(p);
  j["relative_error"] = c.positionError(p) / len;
  j["optical_path_error"] = c.opticalPathError(p);
  j["invariant_drift"] = std::fabs(norm(p.end.T) - p.endIndex);
  j["reason"] = terminationName(p.reason);
  return j;
}

/// Cost (key) at which a run reaches relative error `target`, by log-log interpolation between
/// the bracketing runs of a series sorted by cost. NaN if the series never brackets it.
double costAt(const json& series, const char* key, double target) {
  for (std::size_t i = 1; i < series.size(); ++i) {
    const double e0 = series[i - 1]["relative_error"], e1 = series[i]["relative_error"];
    if (e0 >= target && e1 <= target && e0 > e1) {
      const double c0 = series[i - 1][key], c1 = series[i][key];
      const double f = (std::log(target) - std::log(e0)) / (std::log(e1) - std::log(e0));
      return std::exp(std::log(c0) + f * (std::log(c1) - std::log(c0)));
    }
  }
  return NAN;
}

void writeJson(const json& j, const fs::path& path) { writeTextAtomically(path.string(), j.dump(2) + "\n"); }

}  // namespace

int runBench(const BenchOptions& o, const char* argv0) {
  const double budget = o.quick ? 0.002 : 0.05;
  fs::create_directories(o.outDir);
  json out;
  out["benchmark"] = "integrators";
  out["threads"] = 1;
  out["hardware_concurrency"] = std::thread::hardware_concurrency();
  out["quick"] = o.quick;

  const std::vector<std::pair<IntegratorType, std::vector<int>>> fixed = {
      {IntegratorType::Euler, o.quick ? std::vector<int>{100, 1000} : std::vector<int>{100, 300, 1000, 3000, 10000, 30000, 100000}},
      {IntegratorType::RK4, o.quick ? std::vector<int>{50, 200} : std::vector<int>{25, 50, 100, 200, 400, 800, 1600, 3200}},
      {IntegratorType::Sharma, o.quick ? std::vector<int>{50, 200} : std::vector<int>{25, 50, 100, 200, 400, 800, 1600, 3200}},
      {IntegratorType::Symplectic, o.quick ? std::vector<int>{50, 200} : std::vector<int>{25, 50, 100, 200, 400, 800, 1600, 3200}},
  };
  const std::vector<double> tols = o.quick ? std::vector<double>{1e-6, 1e-9}
                                           : std::vector<double>{1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12, 1e-13};
  for (const Case& c : {parabolicCase(), luneburgCase()}) {
    const double L = std::isfinite(c.length) ? c.length : 3.5;
    json media;
    std::printf("%s: end-point error against the exact ray\n", c.name.c_str());
    std::printf("  %-11s %9s %11s %12s %12s %12s\n", "integrator", "steps", "evaluations", "time/ray s", "rel. error", "L error");
    for (const auto& [type, counts] : fixed) {
      json series = json::array();
      for (int n : counts) {
        json r = runCase(c, type, L / n, 0, budget);
        series.push_back(r);
        std::printf("  %-11s %9lld %11lld %12.3e %12.3e %12.3e\n", integratorName(type),
                    r["steps"].get<long long>(), r["evaluations"].get<long long>(),
                    r["seconds"].get<double>(), r["relative_error"].get<double>(),
                    r["optical_path_error"].get<double>());
      }
      media[integratorName(type)] = series;
    }
    json series = json::array();
    for (double tol : tols) {
      json r = runCase(c, IntegratorType::Adaptive, L / 50, tol, budget);
      series.push_back(r);
      std::printf("  %-11s %9lld %11lld %12.3e %12.3e %12.3e  (tol %.0e)\n", "adaptive",
                  r["steps"].get<long long>(), r["evaluations"].get<long long>(),
                  r["seconds"].get<double>(), r["relative_error"].get<double>(),
                  r["optical_path_error"].get<double>(), tol);
    }
    media["adaptive"] = series;
    out["media"][c.name] = media;

    const double target = 1e-10;
    const double ea = costAt(media["adaptive"], "evaluations", target);
    const double es = costAt(media["sharma"], "evaluations", target);
    const double ta = costAt(media["adaptive"], "seconds", target);
    const double ts = costAt(media["sharma"], "seconds", target);
    out["adaptive_vs_sharma"][c.name] = {{"target_relative_error", target},
                                         {"adaptive_evaluations", ea}, {"sharma_evaluations", es},
                                         {"evaluation_ratio", ea / es},
                                         {"adaptive_seconds", ta}, {"sharma_seconds", ts},
                                         {"time_ratio", ta / ts}};
    std::printf("  at relative error 1e-10: adaptive needs %.0f evaluations, Sharma %.0f: ratio %.2f"
                " (time ratio %.2f)\n\n", ea, es, ea / es, ta / ts);
  }

  // Tracer overhead against the bare arithmetic, same ray, same steps.
  {
    const Case c = parabolicCase();
    const long nsteps = 4000;
    const double step = c.length / 1000;
    TraceSettings cfg;
    cfg.integrator = IntegratorType::Sharma;
    cfg.step = step;
    cfg.maxSteps = nsteps;
    Box box{{-1, -1, -1}, {1, 1, 1e9}};
    Tracer tracer(c.medium, box, cfg);
    RayPath p;
    Vec3 end;
    const double reps = o.quick ? 0.01 : 0.3;
    TraceSettings quiet = cfg;
    quiet.record = false;
    Tracer bareTracer(c.medium, box, quiet);
    // The same without runs handed to the medium: every step through the general path.
    TraceSettings general = cfg, generalQuiet = quiet;
    general.fastPath = generalQuiet.fastPath = false;
    Tracer generalTracer(c.medium, box, general), generalQuietTracer(c.medium, box, generalQuiet);
    double tb = 1e300, tt = 1e300, tn = 1e300, tg = 1e300, tgn = 1e300;
    for (int round = 0; round < 3; ++round) {  // interleaved, best of three
      tb = std::min(tb, timePerCall([&] { bareSharma(1.5, std::sqrt((1 - (1.45 * 1.45) / 2.25) / 0.25), c.seed, step, nsteps, end); }, reps));
      tt = std::min(tt, timePerCall([&] { p = tracer.trace(c.seed); }, reps));
      tn = std::min(tn, timePerCall([&] { bareTracer.trace(c.seed); }, reps));
      tg = std::min(tg, timePerCall([&] { generalTracer.trace(c.seed); }, reps));
      tgn = std::min(tgn, timePerCall([&] { generalQuietTracer.trace(c.seed); }, reps));
    }
    const double perBare = tb / nsteps, perTracer = tt / p.steps, perNoRec = tn / p.steps;
    const double perGeneral = tg / p.steps, perGeneralNoRec = tgn / p.steps;
    out["overhead"] = {{"steps", nsteps}, {"bare_seconds_per_step", perBare},
                       {"tracer_seconds_per_step", perTracer}, {"ratio", perTracer / perBare},
                       {"tracer_no_recording_seconds_per_step", perNoRec},
                       {"ratio_no_recording", perNoRec / perBare},
                       {"general_path_seconds_per_step", perGeneral},
                       {"general_path_no_recording_seconds_per_step", perGeneralNoRec},
                       {"ratio_general_path", perGeneral / perBare},
                       {"ratio_general_path_no_recording", perGeneralNoRec / perBare},
                       {"bare_end_vs_tracer_end", norm(end - p.end.r)}};
    std::printf("overhead: bare Sharma %.2f ns/step (%.1f M steps/s); tracer %.2f ns/step with "
                "recording (ratio %.2f), %.2f ns/step without (ratio %.2f); every step through "
                "the general path: %.2f (ratio %.2f), %.2f without recording (ratio %.2f)\n",
                perBare * 1e9, 1e-6 / perBare, perTracer * 1e9, perTracer / perBare,
                perNoRec * 1e9, perNoRec / perBare, perGeneral * 1e9, perGeneral / perBare,
                perGeneralNoRec * 1e9, perGeneralNoRec / perBare);
  }

  const fs::path jsonPath = fs::path(o.outDir) / "integrators.json";
  const fs::path pngPath = fs::path(o.outDir) / "integrators.png";
  writeJson(out, jsonPath);
  std::printf("wrote %s\n", jsonPath.string().c_str());
  if (!drawChart(argv0, "integrators", jsonPath.string(), pngPath.string())) return 2;
  return 0;
}

}  // namespace grin::apps
