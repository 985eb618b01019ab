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
#include "grin/random.h"
#include "grin/tracer.h"

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace grin::apps {

namespace {

/// Segment cost against the number of analytic shapes: shapes spread over a
/// box (spheres, cylinders, boxes at random, sized so that they fill the same fraction of it at
/// every count) and shapes nested like the stepped fiber's shells (concentric cylinders), each
/// searched through the hierarchy of their boxes and by trying every shape; the first crossings
/// of the two are compared on every segment (mismatches must be 0).
json shapeScaling(bool quick) {
  using Clock = std::chrono::steady_clock;
  const Box box{{-1, -1, -1}, {1, 1, 1}};
  std::vector<int> counts = quick ? std::vector<int>{10, 100, 1000} : std::vector<int>{10, 100, 1000, 10000};
  json rows = json::array();
  std::printf("\n%8s %8s | %14s %14s | %8s %10s\n", "layout", "shapes", "hierarchy ns", "every shape ns",
              "ratio", "mismatches");
  for (const char* layout : {"spread", "nested"}) {
    for (int n : counts) {
      std::vector<SceneObject> objects;
      CounterRng rng(17, static_cast<std::uint64_t>(n));
      const double r = 0.5 * std::cbrt(0.2 / n);  // about 20% of the box filled, any n
      for (int i = 0; i < n; ++i) {
        SceneObject o;
        o.insideMedium = 0;
        o.outsideMedium = 0;
        Shape& sh = o.shape;
        if (layout[0] == 'n') {
          sh.type = ShapeType::Cylinder;
          sh.radius = 0.9 * std::sqrt((i + 1.0) / n);  // shells of equal area, as a stepped profile
          sh.length = 1.8 + 1e-4 * i / n;
        } else {
          const Vec3 c(-1 + 2 * rng.uniform(), -1 + 2 * rng.uniform(), -1 + 2 * rng.uniform());
          sh.center = c;
          switch (i % 3) {
            case 0: sh.type = ShapeType::Sphere; sh.radius = r; break;
            case 1: {
              sh.type = ShapeType::Cylinder;
              const double z = 2 * rng.uniform() - 1, phi = 2 * kPi * rng.uniform(), q = std::sqrt(1 - z * z);
              sh.axis = Vec3(q * std::cos(phi), q * std::sin(phi), z);
              sh.radius = 0.7 * r;
              sh.length = 2 * r;
              break;
            }
            default: sh.type = ShapeType::Box; sh.half = Vec3(r, 0.8 * r, 0.6 * r); break;
          }
        }
        objects.push_back(o);
      }
      const Geometry fast(objects, box, 0.1, ShapeSearch::Hierarchy);
      const Geometry brute(objects, box, 0.1, ShapeSearch::Brute);
      // Segments from random points to the box's far side, as a tracer's straight segments are.
      const int nSeg = 20000;
      std::vector<std::pair<Vec3, Vec3>> segs;
      for (int i = 0; i < nSeg; ++i) {
        const Vec3 a(-1 + 2 * rng.uniform(), -1 + 2 * rng.uniform(), -1 + 2 * rng.uniform());
        const double z = 2 * rng.uniform() - 1, phi = 2 * kPi * rng.uniform(), q = std::sqrt(1 - z * z);
        const Vec3 d(q * std::cos(phi), q * std::sin(phi), z);
        segs.push_back({a, a + d * box.exitDistance(a, d)});
      }
      auto time = [&](const Geometry& g, std::vector<SurfaceHit>& hits) {
        hits.assign(segs.size(), SurfaceHit{});
        int reps = 0;
        const auto t0 = Clock::now();
        double sec = 0;
        do {
          for (std::size_t i = 0; i < segs.size(); ++i) g.intersect(segs[i].first, segs[i].second, hits[i]);
          ++reps;
          sec = std::chrono::duration<double>(Clock::now() - t0).count();
        } while (sec < (quick ? 0.05 : 0.3));
        return sec / (double(reps) * double(segs.size()));
      };
      std::vector<SurfaceHit> hf, hb;
      const double tf = time(fast, hf), tb = time(brute, hb);
      int mismatches = 0;
      for (std::size_t i = 0; i < segs.size(); ++i)
        if (hf[i].object != hb[i].object || hf[i].u != hb[i].u || hf[i].prim != hb[i].prim) ++mismatches;
      std::printf("%8s %8d | %14.1f %14.1f | %8.1f %10d\n", layout, n, tf * 1e9, tb * 1e9, tb / tf, mismatches);
      rows.push_back({{"layout", layout}, {"shapes", n}, {"hierarchy_seconds_per_segment", tf},
                      {"brute_seconds_per_segment", tb}, {"mismatches", mismatches}});
    }
  }
  return rows;
}

}  // namespace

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
  out["shapes"] = shapeScaling(o.quick);
  const fs::path jsonPath = fs::path(o.outDir) / "geometry.json";
  writeTextAtomically(jsonPath.string(), out.dump(2) + "\n");
  std::printf("wrote %s\n", jsonPath.string().c_str());
  return drawChart(argv0, "geometry", jsonPath.string(), (fs::path(o.outDir) / "geometry.png").string()) ? 0 : 2;
}

}  // namespace grin::apps
