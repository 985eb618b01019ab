// grin bench geometry: the cost of surfaces on curved rays, gated by the mask of cells that
// surfaces touch and ungated, over triangle counts; build time and memory. One run.
#include "bench_geometry.h"

#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "bench_stability.h"
#include "grin/error.h"
#include "grin/file.h"
#include "grin/geometry/geometry.h"
#include "grin/media/analytic.h"
#include "grin/tracer.h"

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace grin::apps {

int runBenchGeometry(const BenchOptions& o, const char* argv0) {
  using Clock = std::chrono::steady_clock;
  fs::create_directories(o.outDir);
  // A curving medium filling a 20-wide box; a sphere mesh of radius 1 (a receiver) near its top.
  const Box box{{-10, -10, -10}, {10, 10, 10}};
  auto medium = std::make_shared<LinearN2Medium>(Vec3(), Vec3(0.01, 0.0, 0.0), 1.2);
  std::vector<Seed> seeds;
  for (int i = 0; i < 10; ++i)
    for (int j = 0; j < 10; ++j) seeds.push_back({{-1.5 + 0.3 * i, -1.5 + 0.3 * j, -9.5}, {0, 0, 1}});
  TraceSettings cfg;
  cfg.step = 0.05;
  const std::vector<int> rings = o.quick ? std::vector<int>{16, 64} : std::vector<int>{16, 50, 160, 500, 1000};
  json out;
  out["benchmark"] = "geometry";
  out["scene"] = "linear n^2 medium (curved rays) in a 20^3 box, UV-sphere mesh receiver of radius 1; 100 parallel rays, step 0.05";
  json rows = json::array();
  std::printf("%10s %9s %8s %8s %9s | %12s %12s | %10s %10s | %8s\n", "triangles", "build s", "MB",
              "Embree B/tri", "cells",
              "gated us/ray", "ungated", "queries/st", "ungated", "speed-up");
  for (int r : rings) {
    SceneObject obj;
    obj.isMesh = true;
    obj.mesh = makeSphereMesh({0.3, 0.0, 6.0}, 1.0, r, 2 * r);
    obj.kind = SurfaceKind::Receiver;
    const std::size_t tris = obj.mesh.triangles.size();
    auto geo = std::make_shared<Geometry>(std::vector<SceneObject>{obj}, box, 0.1);
    World w{{medium}, 0, geo};
    json row;
    row["triangles"] = tris;
    row["build_seconds"] = geo->buildSeconds();
    row["memory_bytes"] = geo->memoryBytes();
    row["embree_bytes"] = geo->embreeBytes();
    row["embree_peak_bytes"] = geo->embreePeakBytes();
    row["mesh_bytes"] = obj.mesh.memoryBytes();
    row["mask_cells"] = geo->maskCells();
    for (bool gated : {true, false}) {
      TraceSettings c = cfg;
      c.gating = gated;
      Tracer tracer(w, box, c);
      geo->resetQueries();
      TraceSummary sum;
      const auto t0 = Clock::now();
      int reps = 0;
      do {
        sum = TraceSummary{};
        geo->resetQueries();
        tracer.traceAll(seeds, 1, {}, &sum);
        ++reps;
      } while (std::chrono::duration<double>(Clock::now() - t0).count() < (o.quick ? 0.05 : 0.5));
      const double sec = std::chrono::duration<double>(Clock::now() - t0).count() / reps;
      const double steps = double(sum.steps + sum.straightSegments);
      const char* key = gated ? "gated" : "ungated";
      row[key] = {{"seconds_per_ray", sec / seeds.size()},
                  {"queries_per_step", geo->queries() / steps},
                  {"steps", sum.steps},
                  {"received", sum.reasons[static_cast<int>(Termination::HitReceiver)]}};
    }
    const double g = row["gated"]["seconds_per_ray"], u = row["ungated"]["seconds_per_ray"];
    row["speedup"] = u / g;
    std::printf("%10zu %9.3f %8.1f %8.1f %9zu | %12.2f %12.2f | %10.4f %10.4f | %8.2f\n", tris,
                geo->buildSeconds(), geo->memoryBytes() / 1048576.0,
                double(geo->embreeBytes()) / double(tris), geo->maskCells(), g * 1e6, u * 1e6,
                row["gated"]["queries_per_step"].get<double>(),
                row["ungated"]["queries_per_step"].get<double>(), u / g);
    rows.push_back(row);
  }
  out["rows"] = rows;
  const fs::path jsonPath = fs::path(o.outDir) / "geometry.json";
  writeTextAtomically(jsonPath.string(), out.dump(2) + "\n");
  std::printf("wrote %s\n", jsonPath.string().c_str());
  return drawChart(argv0, "geometry", jsonPath.string(), (fs::path(o.outDir) / "geometry.png").string()) ? 0 : 2;
}

}  // namespace grin::apps
