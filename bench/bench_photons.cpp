// grin bench photons: forward photon tracing on the fiber experiment, from one run.
//  1. photons per second against threads (1, 2, ... hardware) on the graded fiber (analytic,
//     50 Sharma steps per pitch), on the stepped fiber (straight segments and 10 nested
//     cylinder meshes) and on the stepped fiber in air (10 nested analytic cylinders), with a
//     check that images are bitwise the same for every thread count;
//  2. receiver noise against photons: the relative L2 photon noise of the graded fiber's
//     receiver image, sqrt(sum sigma^2) / sqrt(sum E^2), over N = 5k ... 320k, its fitted slope
//     (the 1/sqrt(N) law: -0.5) and the time to reach 1% noise at the measured speed.
#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <thread>

#include "bench.h"
#include "bench_stability.h"
#include "grin/error.h"
#include "grin/file.h"
#include "grin/light/photon_tracer.h"
#include "grin/scene.h"

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace grin::apps {
namespace {


double relativeNoiseL2(const ReceiverImage& r) {
  double e = 0, v = 0;
  for (std::size_t i = 0; i < r.irradiance.size(); ++i) {
    e += r.irradiance[i] * r.irradiance[i];
    v += r.sigma[i] * r.sigma[i];
  }
  return e > 0 ? std::sqrt(v / e) : 0.0;
}

}  // namespace

int runBenchPhotons(const BenchOptions& o, const char* argv0) {
  fs::create_directories(o.outDir);
  const fs::path dir = scenesDir(argv0);
  const Scene graded = loadScene((dir / "fiber_led.json").string());
  const Scene stepped = loadScene((dir / "stepped_fiber_led.json").string());
  const Scene steppedAir = loadScene((dir / "stepped_fiber_air.json").string());
  const unsigned hw = std::max(1u, std::thread::hardware_concurrency());
  json out;
  out["benchmark"] = "photons";
  out["hardware_concurrency"] = hw;
  out["scenes"] = {(dir / "fiber_led.json").string(), (dir / "stepped_fiber_led.json").string(),
                   (dir / "stepped_fiber_air.json").string()};

  // 1. photons per second against threads
  const std::int64_t N = o.quick ? 20000 : 200000;
  std::printf("photons per second against threads (%lld photons per run)\n", (long long)N);
  json threads = json::array();
  for (const auto& [name, scene] : {std::pair<const char*, const Scene*>{"graded", &graded}, {"stepped", &stepped},
                                    {"stepped_air", &steppedAir}}) {
    double t1 = 0;
    std::vector<double> ref;
    for (unsigned t = 1; t <= hw; t *= 2) {
      PhotonSettings ps;
      ps.photons = N;
      ps.threads = static_cast<int>(t);
      ps.seed = 1;
      const RenderResult r = renderPhotons(*scene, ps);
      if (t == 1) { t1 = r.stats.seconds; ref = r.receivers[0].irradiance; }
      const bool same = r.receivers[0].irradiance == ref;
      const double pps = r.stats.photons / r.stats.seconds;
      std::printf("  %-8s threads %u: %.3f s, %.0f photons/s, speed-up %.2f, same image as 1 thread: %s\n",
                  name, t, r.stats.seconds, pps, t1 / r.stats.seconds, same ? "yes" : "NO");
      threads.push_back({{"scene", name}, {"threads", t}, {"photons", r.stats.photons},
                         {"seconds", r.stats.seconds}, {"photons_per_second", pps},
                         {"speedup", t1 / r.stats.seconds}, {"same_results", same},
                         {"curved_steps_per_photon", double(r.stats.steps) / r.stats.photons},
                         {"straight_segments_per_photon", double(r.stats.straightSegments) / r.stats.photons}});
    }
  }
  out["threads"] = threads;

  // 2. noise against photons
  std::printf("receiver noise against photons (graded fiber, all threads)\n");
  json noise = json::array();
  std::vector<double> lx, ly;
  double bestRate = 0;
  for (std::int64_t n = 5000; n <= (o.quick ? 20000 : 320000); n *= 2) {
    PhotonSettings ps;
    ps.photons = n;
    ps.seed = 2;
    const RenderResult r = renderPhotons(graded, ps);
    const double rel = relativeNoiseL2(r.receivers[0]);
    std::printf("  N %7lld: relative L2 noise %.4f, N^0.5 x noise %.3f, %.3f s\n", (long long)n, rel,
                rel * std::sqrt(double(n)), r.stats.seconds);
    noise.push_back({{"photons", n}, {"relative_noise", rel}, {"seconds", r.stats.seconds}});
    lx.push_back(std::log(double(n)));
    ly.push_back(std::log(rel));
    bestRate = std::max(bestRate, n / r.stats.seconds);
  }
  // Least-squares slope of log noise against log N.
  double mx = 0, my = 0;
  for (std::size_t i = 0; i < lx.size(); ++i) { mx += lx[i]; my += ly[i]; }
  mx /= lx.size();
  my /= ly.size();
  double sxy = 0, sxx = 0;
  for (std::size_t i = 0; i < lx.size(); ++i) { sxy += (lx[i] - mx) * (ly[i] - my); sxx += (lx[i] - mx) * (lx[i] - mx); }
  const double slope = sxy / sxx;
  // Photons for 1% noise from the law noise = c / sqrt(N), c from the largest run.
  const double c = noise.back()["relative_noise"].get<double>() * std::sqrt(noise.back()["photons"].get<double>());
  const double n1 = c * c / 1e-4;
  std::printf("  slope %.3f (1/sqrt(N) law: -0.5); 1%% noise needs %.3g photons: %.1f s at %.0f photons/s\n",
              slope, n1, n1 / bestRate, bestRate);
  out["noise"] = noise;
  out["noise_slope"] = slope;
  out["photons_for_1_percent"] = n1;
  out["seconds_for_1_percent"] = n1 / bestRate;
  out["photons_per_second_all_threads"] = bestRate;

  const fs::path js = fs::path(o.outDir) / "photons.json";
  writeTextAtomically(js.string(), out.dump(2) + "\n");
  std::printf("wrote %s\n", js.string().c_str());
  drawChart(argv0, "photons", js.string(), (fs::path(o.outDir) / "photons.png").string());
  return 0;
}

}  // namespace grin::apps
