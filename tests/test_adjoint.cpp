// The discrete adjoint (lib/grin/adjoint.h): gradients against central finite differences of the
// same forward computation, against the closed form of the parabolic fiber, and invariance of
// every bit under the thread count and the state budget.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "grin/adjoint.h"
#include "grin/geometry/geometry.h"
#include "grin/media/analytic.h"
#include "grin/media/dense.h"
#include "grin/media/vdb.h"
#include "grin/tracer.h"

using namespace grin;

namespace {

/// A smooth field with some random texture: n = 1.2 + 0.05 (a blob) + 0.005 (noise).
std::vector<double> randomField(int N, std::uint32_t seed) {
  std::mt19937 gen(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<double> v(std::size_t(N) * N * N);
  for (int k = 0; k < N; ++k)
    for (int j = 0; j < N; ++j)
      for (int i = 0; i < N; ++i) {
        const double x = (i - N / 2.0) / N, y = (j - N / 2.0) / N, z = (k - N / 2.0) / N;
        v[(std::size_t(k) * N + j) * N + i] = 1.2 + 0.05 * std::exp(-6 * (x * x + 2 * y * y + z * z)) + 0.005 * u(gen);
      }
  return v;
}

struct Problem {
  std::vector<GradientRay> rays;
  std::vector<RayLossWeights> w;
  GradientSettings s;
};

/// Rays across the block from its -z side, a few oblique, with random loss weights.
Problem problem(int N, double h, int nRays, std::uint32_t seed) {
  std::mt19937 gen(seed);
  std::uniform_real_distribution<double> u(0, 1), c(-1, 1);
  Problem p;
  const double L = (N - 1) * h;
  p.s.box = Box{{0.5 * h, 0.5 * h, 0.5 * h}, {L - 0.5 * h, L - 0.5 * h, L - 0.5 * h}};
  p.s.step = 0.37 * h;
  for (int i = 0; i < nRays; ++i) {
    GradientRay r;
    r.origin = Vec3(L * (0.25 + 0.5 * u(gen)), L * (0.25 + 0.5 * u(gen)), 0.6 * h);
    r.direction = Vec3(0.3 * c(gen), 0.3 * c(gen), 1.0);
    p.rays.push_back(r);
    RayLossWeights w;
    w.endPoint = Vec3(c(gen), c(gen), c(gen));
    w.endDirection = Vec3(c(gen), c(gen), c(gen)) * L;
    w.opticalPath = c(gen);
    p.w.push_back(w);
  }
  return p;
}

double loss(const std::vector<GradientRayEnd>& e, const std::vector<RayLossWeights>& w) {
  double sum = 0;
  for (std::size_t i = 0; i < e.size(); ++i)
    if (e[i].valid)
      sum += dot(w[i].endPoint, e[i].r) + dot(w[i].endDirection, e[i].direction) + w[i].opticalPath * e[i].L;
  return sum;
}

/// Median relative error of the adjoint against central differences over `count` voxels drawn
/// among those the rays' stencils reach (the gradient elsewhere is exactly 0).
double medianFdError(DiffGrid& grid, const Problem& p, const std::vector<double>& g, int count,
                     std::uint32_t seed, double eps) {
  std::vector<std::size_t> reached;
  for (std::size_t i = 0; i < g.size(); ++i)
    if (g[i] != 0) reached.push_back(i);
  REQUIRE(reached.size() > std::size_t(count));
  std::mt19937 gen(seed);
  std::shuffle(reached.begin(), reached.end(), gen);
  double scale = 0;
  for (double x : g) scale = std::max(scale, std::fabs(x));
  std::vector<double> errs;
  for (int q = 0; q < count; ++q) {
    const std::size_t i = reached[std::size_t(q)];
    const double v0 = grid.values()[i];
    grid.values()[i] = v0 + eps;
    const double lp = loss(traceForward(grid, p.s, p.rays), p.w);
    grid.values()[i] = v0 - eps;
    const double lm = loss(traceForward(grid, p.s, p.rays), p.w);
    grid.values()[i] = v0;
    const double fd = (lp - lm) / (2 * eps);
    // Relative to the voxel's own gradient, floored at 1e-3 of the largest (a voxel barely
    // touched has a gradient at the level of the differences' rounding).
    errs.push_back(std::fabs(fd - g[i]) / std::max(std::fabs(g[i]), 1e-3 * scale));
  }
  std::sort(errs.begin(), errs.end());
  return errs[errs.size() / 2];
}

}  // namespace

TEST_CASE("grid gradients equal central finite differences", "[adjoint]") {
  const int N = 10;
  const double h = 0.1;
  for (GridKernel kernel : {GridKernel::Trilinear, GridKernel::Tricubic}) {
    INFO((kernel == GridKernel::Trilinear ? "trilinear" : "tricubic"));
    DiffGrid grid(randomField(N, 7), N, N, N, Vec3(0, 0, 0), h, 1.2, kernel);
    const Problem p = problem(N, h, 24, 11);
    const GradientResult r = traceGradient(grid, p.s, p.rays, p.w);
    for (const auto& e : r.ends) REQUIRE(e.reason == 1);
    const double err = medianFdError(grid, p, r.gradient, 40, 3, 1e-6);
    INFO("median relative error " << err);
    CHECK(err < 1e-6);
  }
}

TEST_CASE("gradients through the maximum propagation equal finite differences", "[adjoint]") {
  const int N = 10;
  const double h = 0.1;
  DiffGrid grid(randomField(N, 8), N, N, N, Vec3(0, 0, 0), h, 1.2, GridKernel::Tricubic);
  Problem p = problem(N, h, 16, 12);
  p.s.maxPropagation = 0.5;  // ends inside the box, landed on s = 0.5
  const GradientResult r = traceGradient(grid, p.s, p.rays, p.w);
  for (const auto& e : r.ends) {
    REQUIRE(e.reason == 4);
    CHECK(e.s == Approx(0.5).epsilon(1e-13));
  }
  const double err = medianFdError(grid, p, r.gradient, 30, 4, 1e-6);
  INFO("median relative error " << err);
  CHECK(err < 1e-6);
}

TEST_CASE("gradients do not depend on the thread count or the state budget, bit for bit", "[adjoint]") {
  const int N = 12;
  const double h = 0.1;
  DiffGrid grid(randomField(N, 9), N, N, N, Vec3(0, 0, 0), h, 1.2, GridKernel::Tricubic);
  Problem p = problem(N, h, 300, 13);
  p.s.step = 0.05 * h;  // about 200 steps a ray
  p.s.threads = 1;
  const GradientResult one = traceGradient(grid, p.s, p.rays, p.w);
  p.s.threads = 2;
  const GradientResult two = traceGradient(grid, p.s, p.rays, p.w);
  // A store of 8 states: every ray is reversed from checkpoints, two levels deep.
  const GradientResult small = traceGradient(grid, p.s, p.rays, p.w, 8);
  CHECK(one.recomputedSteps == 0);
  CHECK(small.recomputedSteps > one.steps);
  REQUIRE(one.gradient.size() == two.gradient.size());
  std::size_t diff2 = 0, diffSmall = 0;
  for (std::size_t i = 0; i < one.gradient.size(); ++i) {
    diff2 += one.gradient[i] != two.gradient[i];
    diffSmall += one.gradient[i] != small.gradient[i];
  }
  CHECK(diff2 == 0);
  CHECK(diffSmall == 0);
  for (std::size_t i = 0; i < one.ends.size(); ++i) {
    CHECK(one.ends[i].r.x == two.ends[i].r.x);
    CHECK(one.ends[i].L == small.ends[i].L);
  }
}

TEST_CASE("parabolic fiber: d exit point / d g is the closed form, d / d n0 vanishes", "[adjoint][parabolic]") {
  // A ray launched parallel to the axis at x0 stays in the plane y = 0 with
  // x(z) = x0 cos(g gamma z), gamma = 1 / sqrt(1 - g^2 x0^2) (Tz = n(x0) is conserved and
  // omega = n0 g), whatever n0: so d x(Z) / d g = -x0 Z gamma^3 sin(g gamma Z), d x / d n0 = 0.
  const double n0 = 1.5, g = 0.3, Z = 7.0;
  const DiffParabolic fiber(n0, g, Vec3(0, 0, 0), Vec3(0, 0, 1));
  GradientSettings s;
  s.box = Box{{-3, -3, 0}, {3, 3, Z}};
  s.step = 2e-3;
  for (double x0 : {0.2, 0.5, 1.1}) {
    std::vector<GradientRay> rays{{Vec3(x0, 0, 0), Vec3(0, 0, 1)}};
    RayLossWeights w;
    w.endPoint = Vec3(1, 0, 0);
    const GradientResult r = traceGradient(fiber, s, rays, {w});
    REQUIRE(r.ends[0].reason == 1);
    const double gam = 1 / std::sqrt(1 - g * g * x0 * x0);
    CHECK(r.ends[0].r.x == Approx(x0 * std::cos(g * gam * Z)).epsilon(1e-10));
    const double dxdg = -x0 * Z * gam * gam * gam * std::sin(g * gam * Z);
    INFO("x0 " << x0);
    CHECK(r.gradient[1] == Approx(dxdg).epsilon(1e-9));
    CHECK(std::fabs(r.gradient[0]) < 1e-9 * std::fabs(dxdg));
  }
  // On the axis n = n0 all the way: the optical path is n0 Z, so d L / d n0 = Z and d L / d g = 0.
  RayLossWeights wl;
  wl.opticalPath = 1;
  const GradientResult a = traceGradient(fiber, s, {{Vec3(0, 0, 0), Vec3(0, 0, 1)}}, {wl});
  CHECK(a.gradient[0] == Approx(Z).epsilon(1e-11));  // 3500 steps of rounding
  CHECK(std::fabs(a.gradient[1]) < 1e-11);
}

TEST_CASE("the adjoint's forward trace is the tracer's", "[adjoint]") {
  // The parabolic fiber: the same Sharma steps, so the same path to the landing tolerance.
  const double n0 = 1.5, g = 0.3, Z = 7.0;
  const Box box{{-3, -3, 0}, {3, 3, Z}};
  TraceSettings cfg;
  cfg.step = 0.01;
  const Tracer tracer(std::make_shared<ParabolicMedium>(n0, g, Vec3(0, 0, 0), Vec3(0, 0, 1)), box, cfg);
  GradientSettings s;
  s.box = box;
  s.step = cfg.step;
  const DiffParabolic fiber(n0, g, Vec3(0, 0, 0), Vec3(0, 0, 1));
  const Seed seed{{0.4, 0.1, 0.0}, {0.05, -0.02, 1}};
  const RayPath p = tracer.trace(seed);
  const auto e = traceForward(fiber, s, {{seed.origin, seed.direction}});
  REQUIRE(p.reason == Termination::LeftBox);
  CHECK(e[0].reason == 1);
  CHECK(norm(e[0].r - p.end.r) < 1e-9);
  CHECK(e[0].L == Approx(p.end.L).epsilon(1e-10));

  // A grid: the tracer's float kernel and straight runs through constant cells agree with the
  // double kernel to float rounding of the values and the steps' truncation error.
  const int N = 10;
  const double h = 0.1;
  const std::vector<double> v = randomField(N, 5);
  DenseToGridOptions o;
  o.background = 1.2;
  auto vdb = std::make_shared<VdbMedium>(indexGridFromDense(v, {N, N, N}, Vec3(0, 0, 0), h, o, "test"),
                                         VdbInterpolation::Tricubic);
  const DiffGrid grid(v, N, N, N, Vec3(0, 0, 0), h, 1.2, GridKernel::Tricubic, o.edge);
  const Problem pr = problem(N, h, 8, 21);
  TraceSettings gc;
  gc.step = pr.s.step;
  const Tracer gt(vdb, pr.s.box, gc);
  const auto ends = traceForward(grid, pr.s, pr.rays);
  for (std::size_t i = 0; i < pr.rays.size(); ++i) {
    const RayPath q = gt.trace({pr.rays[i].origin, pr.rays[i].direction});
    CHECK(norm(ends[i].r - q.end.r) < 1e-6);
    CHECK(ends[i].L == Approx(q.end.L).epsilon(1e-7));
  }
}

TEST_CASE("gradients through refraction at a sphere and a tilted mirror equal finite differences",
          "[adjoint][surfaces]") {
  const int N = 10;
  const double h = 0.1;
  DiffGrid grid(randomField(N, 10), N, N, N, Vec3(0, 0, 0), h, 1.2, GridKernel::Tricubic);
  for (int mirror = 0; mirror < 2; ++mirror) {
    INFO((mirror ? "mirror" : "glass sphere"));
    SceneObject ob;
    ob.name = mirror ? "mirror" : "lens";
    if (mirror) {
      ob.kind = SurfaceKind::Mirror;
      ob.mediaDeclared = false;
      ob.shape.type = ShapeType::Plane;
      ob.shape.center = Vec3(0.45, 0.45, 0.6);
      ob.shape.axis = normalize(Vec3(0.25, 0.1, -1));
    } else {
      ob.insideMedium = 1;
      ob.shape.type = ShapeType::Sphere;
      ob.shape.center = Vec3(0.45, 0.45, 0.45);
      ob.shape.radius = 0.2;
    }
    Problem p = problem(N, h, 16, 14);
    p.s.geometry = std::make_shared<Geometry>(std::vector<SceneObject>{ob}, p.s.box, 0.05);
    p.s.indices = {0.0, 1.5};
    p.s.differentiated = 0;
    p.s.ambient = 0;
    p.s.threads = 2;
    const GradientResult r = traceGradient(grid, p.s, p.rays, p.w);
    p.s.threads = 1;
    const GradientResult r1 = traceGradient(grid, p.s, p.rays, p.w);
    CHECK(std::equal(r.gradient.begin(), r.gradient.end(), r1.gradient.begin()));  // bit for bit
    int events = 0;
    for (const auto& e : r.ends) {
      REQUIRE(e.valid);
      events += e.surfaceEvents;
    }
    CHECK(events >= 12);
    // Voxels before the surface (z < 0.25): their gradient flows back through the events.
    std::vector<double> upstream = r.gradient;
    for (int k = 3; k < N; ++k)
      for (int j = 0; j < N; ++j)
        for (int i = 0; i < N; ++i) upstream[(std::size_t(k) * N + j) * N + i] = 0;
    const double err = medianFdError(grid, p, upstream, 20, 5, 1e-6);
    INFO("median relative error " << err);
    CHECK(err < 1e-5);
  }
}

TEST_CASE("the states a ray holds for its reverse sweep are bounded, whatever its steps", "[adjoint]") {
  // A weak parabolic fiber (pitch 628) over 1000 units of length: 100 and 10 000 steps a ray.
  const DiffParabolic fiber(1.5, 0.01, Vec3(0, 0, 0), Vec3(0, 0, 1));
  GradientSettings s;
  s.box = Box{{-3, -3, 0}, {3, 3, 1000}};
  RayLossWeights w;
  w.endPoint = Vec3(1, 1, 0);
  const std::vector<GradientRay> ray{{Vec3(0.3, 0.1, 0), Vec3(0.005, 0.002, 1)}};
  s.step = 1000.0 / 100;
  const GradientResult shortRay = traceGradient(fiber, s, ray, {w});
  s.step = 1000.0 / 10000;
  const GradientResult longRay = traceGradient(fiber, s, ray, {w});
  REQUIRE(shortRay.ends[0].steps >= 100);
  REQUIRE(longRay.ends[0].steps >= 10000);
  CHECK(shortRay.peakStates <= std::size_t(shortRay.ends[0].steps) + 1);
  CHECK(shortRay.recomputedSteps == 0);
  // Below one store and one level of segments (each at most steps / store long).
  CHECK(longRay.peakStates <= kStateBudget + 10000 / kStateBudget + 16);
  CHECK(longRay.recomputedSteps <= longRay.steps);
}

namespace {

const char* kernelName(GridKernel k) { return k == GridKernel::Trilinear ? "trilinear" : "tricubic"; }

/// Rays along +x through a box one and a half voxels wider than the block on every side, each
/// passing within a voxel of a y or z face (inside or outside the block), with random loss
/// weights: their stencils read the faces' voxels and the edge layer beyond them.
Problem faceProblem(int N, double h, int nRays, std::uint32_t seed) {
  std::mt19937 gen(seed);
  std::uniform_real_distribution<double> u(0, 1), c(-1, 1);
  Problem p;
  const double L = (N - 1) * h;
  p.s.box = Box{{-1.5 * h, -1.5 * h, -1.5 * h}, {L + 1.5 * h, L + 1.5 * h, L + 1.5 * h}};
  p.s.step = 0.37 * h;
  const double nearFace[4] = {-0.6 * h, 0.3 * h, L - 0.4 * h, L + 0.7 * h};
  for (int i = 0; i < nRays; ++i) {
    GradientRay r;
    const double across = nearFace[i % 4], along = L * (0.2 + 0.6 * u(gen));
    r.origin = i % 8 < 4 ? Vec3(-1.4 * h, across, along) : Vec3(-1.4 * h, along, across);
    r.direction = Vec3(1.0, 0.04 * c(gen), 0.04 * c(gen));
    p.rays.push_back(r);
    RayLossWeights w;
    w.endPoint = Vec3(c(gen), c(gen), c(gen));
    w.endDirection = Vec3(c(gen), c(gen), c(gen)) * L;
    w.opticalPath = c(gen);
    p.w.push_back(w);
  }
  return p;
}

/// randomField with a steep fall toward the x = 0 face (n 0.55 there, about 1.2 one voxel in),
/// so that the linear layer's continuation 2 * 0.55 - 1.2 is not > 0 and repeats the edge value.
std::vector<double> guardField(int N, std::uint32_t seed) {
  std::vector<double> v = randomField(N, seed);
  for (int k = 0; k < N; ++k)
    for (int j = 0; j < N; ++j) v[(std::size_t(k) * N + j) * N] = 0.55;
  return v;
}

}  // namespace

TEST_CASE("gradients at the block's faces equal finite differences for every edge mode", "[adjoint][edge]") {
  // The edge layer is part of the model: a layer voxel is a linear function of the block's
  // values (2, -1 along the axis, recursively; clamp 1; 1 where the guard repeats the edge), so
  // the face voxels' gradients carry it and central differences see it.
  const int N = 8;
  const double h = 0.1;
  for (GridEdge edge : {GridEdge::Linear, GridEdge::Clamp, GridEdge::Background})
    for (GridKernel kernel : {GridKernel::Trilinear, GridKernel::Tricubic})
      for (int guard = 0; guard < (edge == GridEdge::Linear ? 2 : 1); ++guard) {
        INFO(gridEdgeName(edge) << ", " << kernelName(kernel) << (guard ? ", guard at x = 0" : ""));
        DiffGrid grid(guard ? guardField(N, 31) : randomField(N, 31), N, N, N, Vec3(0, 0, 0), h, 1.2,
                      kernel, edge);
        const Problem p = faceProblem(N, h, 16, 32);
        const GradientResult r = traceGradient(grid, p.s, p.rays, p.w);
        for (const auto& e : r.ends) REQUIRE(e.reason == 1);
        // Only the voxels on a face or next to one.
        std::vector<double> face = r.gradient;
        auto rim = [&](int a) { return a <= 1 || a >= N - 2; };
        for (std::size_t id = 0; id < face.size(); ++id) {
          const int i = int(id % N), j = int(id / N % N), k = int(id / (std::size_t(N) * N));
          if (!(rim(i) || rim(j) || rim(k))) face[id] = 0;
        }
        const double err = medianFdError(grid, p, face, 40, 33, 1e-6);
        INFO("median relative error " << err);
        CHECK(err < 1e-6);
      }
}

TEST_CASE("the adjoint's forward trace is the tracer's at the block's faces", "[adjoint][edge]") {
  // grin's grid stores the edge layer that DenseToGridOptions::edge asks for; the adjoint's
  // double kernel reads the same layer, so rays grazing the faces end where the tracer's end,
  // to the float storage of the values (as in the block's interior).
  const int N = 8;
  const double h = 0.1;
  for (GridEdge edge : {GridEdge::Linear, GridEdge::Clamp, GridEdge::Background})
    for (GridKernel kernel : {GridKernel::Trilinear, GridKernel::Tricubic})
      for (int guard = 0; guard < (edge == GridEdge::Linear ? 2 : 1); ++guard) {
        INFO(gridEdgeName(edge) << ", " << kernelName(kernel) << (guard ? ", guard at x = 0" : ""));
        const std::vector<double> v = guard ? guardField(N, 41) : randomField(N, 41);
        DenseToGridOptions o;
        o.background = 1.2;
        o.tolerance = 0;
        o.edge = edge;
        auto vdb = std::make_shared<VdbMedium>(
            indexGridFromDense(v, {N, N, N}, Vec3(0, 0, 0), h, o, "test"),
            kernel == GridKernel::Trilinear ? VdbInterpolation::Trilinear : VdbInterpolation::Tricubic);
        const DiffGrid grid(v, N, N, N, Vec3(0, 0, 0), h, 1.2, kernel, edge);
        // n itself on a lattice through the block, its layer and a voxel of background beyond
        // (points off the voxels, so every stencil weight is used): the float grid's to float
        // rounding of the stored values (about 1e-7 of n).
        double worstN = 0;
        const double L = (N - 1) * h;
        for (double z = -2.2 * h; z < L + 2.2 * h; z += 0.29 * h)
          for (double y = -2.2 * h; y < L + 2.2 * h; y += 0.31 * h)
            for (double x = -2.2 * h; x < L + 2.2 * h; x += 0.37 * h) {
              IndexSample a, b;
              REQUIRE(grid.eval({x, y, z}, a));
              REQUIRE(vdb->sample({x, y, z}, 550e-9, b));
              worstN = std::max(worstN, std::fabs(a.n - b.n));
            }
        INFO("largest difference of n " << worstN);
        CHECK(worstN < 4e-7);
        const Problem pr = faceProblem(N, h, 16, 42);
        TraceSettings gc;
        gc.step = pr.s.step;
        const Tracer gt(vdb, pr.s.box, gc);
        const auto ends = traceForward(grid, pr.s, pr.rays);
        double worst = 0, worstL = 0;
        for (std::size_t i = 0; i < pr.rays.size(); ++i) {
          const RayPath q = gt.trace({pr.rays[i].origin, pr.rays[i].direction});
          REQUIRE(ends[i].reason == 1);
          REQUIRE(q.reason == Termination::LeftBox);
          worst = std::max(worst, norm(ends[i].r - q.end.r));
          worstL = std::max(worstL, std::fabs(ends[i].L - q.end.L));
        }
        INFO("largest end point difference " << worst / h << " voxels, optical path " << worstL);
        // The guard's field falls by 0.65 over a voxel: the rays bend hard there and carry the
        // float rounding of n further (it still agrees to 2e-7 in n above).
        const double tol = (guard ? 1e-5 : 1e-6) * h;
        CHECK(worst < tol);
        CHECK(worstL < tol);
      }
}
