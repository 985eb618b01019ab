// The stored gradient (lib/grin/media/stored_gradient.h): the stencils' exactness and orders,
// the interpolation of the stored grid, rays through a stored-gradient fiber against the exact
// ray, and the file route (grin convert --gradient -> "gradient": "stored") equal to the
// gradient made at load.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <unistd.h>

#include "grin/exact.h"
#include "grin/media/analytic.h"
#include "grin/media/stored_gradient.h"
#include "grin/media/voxelize.h"
#include "grin/scene.h"
#include "grin/tracer.h"

using namespace grin;

namespace {

/// n = 1.2 + a x + b x^2 + c y z on voxels of h over [-1, 1]^3 (world = h * index).
openvdb::FloatGrid::Ptr polynomialGrid(double h, double a, double b, double c) {
  openvdb::initialize();
  auto g = openvdb::FloatGrid::create(0.0f);
  setReferenceIndex(*g, 1.2);
  g->setTransform(openvdb::math::Transform::createLinearTransform(h));
  auto acc = g->getAccessor();
  const int m = int(std::round(1.0 / h));
  for (int k = -m; k <= m; ++k)
    for (int j = -m; j <= m; ++j)
      for (int i = -m; i <= m; ++i) {
        const double x = h * i, y = h * j, z = h * k;
        acc.setValue(openvdb::Coord(i, j, k), float(a * x + b * x * x + c * y * z));
      }
  return g;
}

double gaussian(double x) { return 0.05 * std::exp(-x * x / 0.09); }
double gaussianSlope(double x) { return -2 * x / 0.09 * gaussian(x); }

/// Largest error of the stencil's x-gradient of a Gaussian in x, at voxels of h.
double stencilError(GradientStencil st, double h) {
  auto g = openvdb::FloatGrid::create(0.0f);
  setReferenceIndex(*g, 1.0);
  g->setTransform(openvdb::math::Transform::createLinearTransform(h));
  // Doubles would be better than the grid's floats here; the step h is large enough that the
  // truncation error (h^2, h^4) stays well above float rounding / h.
  auto acc = g->getAccessor();
  const int m = int(std::round(1.0 / h));
  for (int i = -m; i <= m; ++i) acc.setValue(openvdb::Coord(i, 0, 0), float(gaussian(h * i)));
  auto grad = gradientGrid(*g, st);
  auto gacc = grad->getConstAccessor();
  double worst = 0;
  for (int i = -m / 2; i <= m / 2; ++i)
    worst = std::fmax(worst, std::fabs(gacc.getValue(openvdb::Coord(i, 0, 0))[0] - gaussianSlope(h * i)));
  return worst;
}

}  // namespace

TEST_CASE("gradient stencils: exact on polynomials of their degree, and of order 2 and 4",
          "[vdb][gradient]") {
  // central2 is exact for quadratics, central4 for quartics (both for the bilinear y z term).
  const double h = 0.05, a = 0.01, b = 0.004, c = 0.003;
  auto n = polynomialGrid(h, a, b, c);
  for (auto st : {GradientStencil::Central2, GradientStencil::Central4}) {
    auto grad = gradientGrid(*n, st);
    auto acc = grad->getConstAccessor();
    double worst = 0;
    for (int k = -15; k <= 15; k += 5)
      for (int j = -15; j <= 15; j += 5)
        for (int i = -15; i <= 15; i += 5) {
          const double x = h * i, y = h * j, z = h * k;
          const openvdb::Vec3s gv = acc.getValue(openvdb::Coord(i, j, k));
          worst = std::fmax(worst, std::fabs(gv[0] - (a + 2 * b * x)));
          worst = std::fmax(worst, std::fabs(gv[1] - c * z));
          worst = std::fmax(worst, std::fabs(gv[2] - c * y));
        }
    // Float storage of n (~1e-9 absolute near 0.01) over 2h, and of the gradient itself.
    INFO(gradientStencilName(st));
    CHECK(worst < 3e-7);
  }
  // Orders: halving h divides the error by ~4 (central2) and ~16 (central4).
  const double e2a = stencilError(GradientStencil::Central2, 0.04), e2b = stencilError(GradientStencil::Central2, 0.02);
  const double e4a = stencilError(GradientStencil::Central4, 0.04), e4b = stencilError(GradientStencil::Central4, 0.02);
  CHECK(std::log2(e2a / e2b) == Approx(2.0).margin(0.15));
  CHECK(std::log2(e4a / e4b) == Approx(4.0).margin(0.4));
  CHECK(e4b < e2b / 20);
}

TEST_CASE("the stored gradient is read with n's interpolation and reproduces what it can",
          "[vdb][gradient]") {
  // A linear gradient field is reproduced exactly by trilinear and Catmull-Rom interpolation
  // between voxels; n itself still comes from the index kernel.
  const double h = 0.05, a = 0.01, b = 0.004, c = 0.0;
  auto n = polynomialGrid(h, a, b, c);
  for (auto interp : {VdbInterpolation::Trilinear, VdbInterpolation::Tricubic}) {
    auto base = std::make_shared<VdbMedium>(n, interp);
    StoredGradientMedium m(base, gradientGrid(*n, GradientStencil::Central2));
    double worst = 0;
    for (const Vec3& r : {Vec3(0.013, -0.27, 0.31), Vec3(-0.4444, 0.1, 0.0), Vec3(0.2, 0.2, -0.37)}) {
      IndexSample S, B;
      REQUIRE(m.sample(r, 550, S));
      REQUIRE(base->sample(r, 550, B));
      CHECK(S.n == B.n);
      worst = std::fmax(worst, norm(S.grad() - Vec3(a + 2 * b * r.x, 0, 0)));
    }
    INFO(interpolationName(interp));
    CHECK(worst < 1e-6);
  }
  // A transform that is not n's is refused.
  auto other = openvdb::Vec3SGrid::create();
  other->setTransform(openvdb::math::Transform::createLinearTransform(2 * h));
  CHECK_THROWS_WITH(StoredGradientMedium(std::make_shared<VdbMedium>(n, VdbInterpolation::Tricubic), other),
                    Catch::Contains("must be the index grid's"));
}

TEST_CASE("the stored gradient's bricks read what the grid holds: across blocks, in tiles, beyond its box",
          "[vdb][gradient]") {
  // A user's gradient grid: a linear field (g = (0.02 + 0.01 x, -0.03, 0.005 z)) written on
  // voxels -20 .. 19 (blocks -3 .. 2), a tile of constant gradient beside them, and a non-zero
  // background. Interpolation reproduces linear fields, so every point reads the field where
  // its stencil lies in the voxels, the tile's value inside the tile, and the background beyond
  // everything, whichever brick (or none) holds it.
  const double h = 0.1;
  auto n = polynomialGrid(h, 0.01, 0.0, 0.0);
  auto grad = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.25f, -0.5f, 0.125f));
  grad->setTransform(n->transform().copy());
  auto field = [h](int i, int, int k) { return openvdb::Vec3s(float(0.02 + 0.01 * h * i), -0.03f, float(0.005 * h * k)); };
  {
    auto acc = grad->getAccessor();
    for (int i = -20; i < 20; ++i)
      for (int j = -20; j < 20; ++j)
        for (int k = -20; k < 20; ++k) acc.setValue(openvdb::Coord(i, j, k), field(i, j, k));
    grad->tree().fill(openvdb::CoordBBox(openvdb::Coord(64, 0, 0), openvdb::Coord(127, 63, 63)),
                      openvdb::Vec3s(0.5f, 0.5f, 0.5f), true);
  }
  for (auto interp : {VdbInterpolation::Trilinear, VdbInterpolation::Tricubic}) {
    StoredGradientMedium m(std::make_shared<VdbMedium>(n, interp), grad);
    INFO(interpolationName(interp));
    double worst = 0;
    // Inside the voxels (stencil reach <= 2), across block faces (multiples of 8 voxels).
    for (double x = -1.55; x < 1.55; x += 0.0731)
      for (const double y : {-1.2, -0.81, 0.0, 0.79, 1.6})
        for (const double z : {-1.61, -0.8, 0.05, 0.8, 1.55}) {
          const Vec3 g = m.gradient(Vec3(x, y, z));
          worst = std::fmax(worst, norm(g - Vec3(0.02 + 0.01 * x, -0.03, 0.005 * z)));
        }
    CHECK(worst < 1e-7);
    CHECK(norm(m.gradient(Vec3(9.6, 3.2, 3.2)) - Vec3(0.5, 0.5, 0.5)) < 1e-7);  // inside the tile
    CHECK(norm(m.gradient(Vec3(40, -30, 20)) - Vec3(0.25, -0.5, 0.125)) == 0.0);  // far beyond
    CHECK(norm(m.gradient(Vec3(-4.5, 0, 0)) - Vec3(0.25, -0.5, 0.125)) == 0.0);   // near, outside
  }
}

TEST_CASE("rays through a stored-gradient fiber grid: the exact ray, and the file route",
          "[vdb][gradient]") {
  const double n0 = 1.5, gfib = std::sqrt((1 - 1.45 * 1.45 / (n0 * n0)) / 0.25);
  auto fiber = std::make_shared<ParabolicMedium>(n0, gfib, Vec3(), Vec3(0, 0, 1));
  const double len = 3.0;
  const Box box{{-0.6, -0.6, 0}, {0.6, 0.6, len}};
  const Seed seed{{0.2, 0.05, 0}, {0.03, 0.1, 1}};
  RayState s0;
  s0.r = seed.origin;
  s0.T = normalize(seed.direction) * fiber->index(seed.origin);
  const RayState ex = exact::parabolic(n0, gfib, s0, len / s0.T.z);
  TraceSettings cfg;
  cfg.step = 0.005;
  cfg.record = false;
  auto missAt = [&](double h, GradientStencil st, bool stored = true) {
    VoxelizeOptions vo;
    vo.region = {{-0.7, -0.7, -0.3}, {0.7, 0.7, len + 0.3}};
    vo.voxelSize = h;
    vo.background = 1.45;
    vo.minIndex = 1.45;
    auto grid = voxelize(*fiber, vo);
    auto base = std::make_shared<VdbMedium>(grid, VdbInterpolation::Tricubic);
    MediumPtr m = base;
    if (stored) m = std::make_shared<StoredGradientMedium>(base, gradientGrid(*grid, st));
    return norm(Tracer(m, box, cfg).trace(seed).end.r - ex.r);
  };
  // The error falls with the voxel size (the stencil's and the kernel's error together).
  const double e80 = missAt(0.08, GradientStencil::Central4), e40 = missAt(0.04, GradientStencil::Central4);
  const double c80 = missAt(0.08, GradientStencil::Central2), d80 = missAt(0.08, GradientStencil::Central2, false);
  INFO("central4 h 0.08: " << e80 << ", h 0.04: " << e40 << "; central2 h 0.08: " << c80
                           << "; derived h 0.08: " << d80);
  CHECK(e40 < e80 / 3);
  CHECK(e80 < c80);
  CHECK(e40 < 1e-5);

  // grin convert --gradient's grid, read back with "gradient": "stored", gives the paths of the
  // gradient made at load by the same stencil, bit for bit.
  const auto dir = std::filesystem::temp_directory_path() / ("grin_stored_gradient_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  VoxelizeOptions vo;
  vo.region = {{-0.7, -0.7, -0.3}, {0.7, 0.7, len + 0.3}};
  vo.voxelSize = 0.04;
  vo.background = 1.45;
  vo.minIndex = 1.45;
  auto grid = voxelize(*fiber, vo);
  const std::string file = (dir / "fiber.vdb").string();
  writeVdbGrids({grid, gradientGrid(*grid, GradientStencil::Central4)}, file);
  auto scene = [&](const std::string& gradient) {
    return parseScene(R"({"bounds": {"min": [-0.6, -0.6, 0], "max": [0.6, 0.6, 3]},
      "medium": {"type": "vdb", "file": ")" + file + R"(", "gradient": ")" + gradient + R"("},
      "integrator": {"type": "rk4", "step": 0.005},
      "seeds": [{"type": "rays", "rays": [{"origin": [0.2, 0.05, 0], "direction": [0.03, 0.1, 1]}]}]})");
  };
  const Scene stored = scene("stored"), atLoad = scene("central4"), derived = scene("derived");
  CHECK(stored.medium->kind() == "vdb+stored_gradient");
  CHECK(derived.medium->kind() == "vdb");
  const RayPath a = Tracer(stored.world(), stored.bounds, stored.settings).trace(stored.seeds[0]);
  const RayPath b = Tracer(atLoad.world(), atLoad.bounds, atLoad.settings).trace(atLoad.seeds[0]);
  REQUIRE(a.r.size() == b.r.size());
  REQUIRE(a.r.size() > 10);
  bool same = true;
  for (std::size_t i = 0; i < a.r.size(); ++i) same = same && a.r[i].x == b.r[i].x && a.r[i].y == b.r[i].y && a.r[i].z == b.r[i].z;
  CHECK(same);
  CHECK_THROWS_WITH(scene("sobel"), Catch::Contains("/medium/gradient: unknown gradient \"sobel\""));
  std::filesystem::remove_all(dir);
}
