// The grid medium: convergence to exact rays as the voxels shrink, straight segments across
// constant space, sparse memory, and clear errors for bad .vdb input.
#include <catch2/catch.hpp>

#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <unistd.h>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "grin/error.h"
#include "grin/integrators.h"
#include "grin/media/dense.h"
#include "grin/media/stored_gradient.h"
#include "grin/media/vdb.h"
#include "grin/media/voxelize.h"
#include "grin/scene.h"
#include "helpers.h"

using namespace grin;
using namespace grin::test;
namespace fs = std::filesystem;

namespace {

constexpr double kA = 0.5;      // fiber core radius (mm); n = 1.45 there and beyond (cladding)
constexpr double kClad = 1.45;
constexpr double kLz = 3.0;     // traced fiber length, about a quarter pitch

/// The clad demo fiber as a grid: n = max(parabolic, 1.45), background 1.45.
std::shared_ptr<VdbMedium> fiberGrid(double h, VdbInterpolation interp) {
  VoxelizeOptions o;
  o.region = {{-0.7, -0.7, -0.3}, {0.7, 0.7, kLz + 0.3}};
  o.voxelSize = h;
  o.background = kClad;
  o.minIndex = kClad;
  return std::make_shared<VdbMedium>(voxelize(*fiber(), o), interp);
}

/// Three skew rays through the fiber core (start radius <= 0.25, amplitude < 0.3 < a).
const Seed kFiberSeeds[3] = {{{0.2, 0.05, 0}, {0.03, 0.1, 1}},
                             {{-0.1, 0.15, 0}, {0.05, -0.02, 1}},
                             {{0.0, -0.25, 0}, {-0.04, 0.06, 1}}};

/// RMS over kFiberSeeds of the transverse position error where the ray crosses z = kLz,
/// against the exact skew ray (z = Tz0 t exactly).
double fiberError(const std::shared_ptr<VdbMedium>& m, double step) {
  TraceSettings cfg;
  cfg.step = step;
  cfg.record = false;
  double sum = 0;
  for (const Seed& seed : kFiberSeeds) {
    const RayPath p = Tracer(m, {{-1, -1, 0}, {1, 1, kLz}}, cfg).trace(seed);
    REQUIRE(p.reason == Termination::LeftBox);
    REQUIRE(p.end.r.z == Approx(kLz));
    auto exactMedium = fiber();
    const RayState s0 = initialState(*exactMedium, seed);
    const RayState ex = exact::parabolic(kN0, fiberG(), s0, kLz / s0.T.z);
    const double e = std::hypot(p.end.r.x - ex.r.x, p.end.r.y - ex.r.y);
    sum += e * e;
  }
  return std::sqrt(sum / 3);
}

std::shared_ptr<VdbMedium> lensGrid(double h, VdbInterpolation interp) {
  VoxelizeOptions o;
  o.region = {{-1.3, -1.3, -1.3}, {1.3, 1.3, 1.3}};
  o.voxelSize = h;
  o.background = 1.0;
  return std::make_shared<VdbMedium>(voxelize(LuneburgMedium({}, 1.0), o), interp);
}

const Box kLensBox{{-2, -2, -1.5}, {2, 2, 3}};

/// The same lens sampled on box voxels (dx, dy, dz) over [-1.3, 1.3]^3 (a dense block; outside
/// the block and the lens n = 1).
std::shared_ptr<VdbMedium> lensGridBoxes(const Vec3& h, VdbInterpolation interp) {
  std::array<int, 3> dims;
  for (int a = 0; a < 3; ++a) dims[a] = int(std::floor(2.6 / h[a] + 1e-9)) + 1;
  const Vec3 origin(-1.3, -1.3, -1.3);
  std::vector<double> n;
  n.reserve(std::size_t(dims[0]) * dims[1] * dims[2]);
  for (int k = 0; k < dims[2]; ++k)
    for (int j = 0; j < dims[1]; ++j)
      for (int i = 0; i < dims[0]; ++i) {
        const Vec3 r = origin + timesEach(Vec3(i, j, k), h);
        const double r2 = dot(r, r);
        n.push_back(r2 < 1 ? std::sqrt(2 - r2) : 1.0);
      }
  DenseToGridOptions o;
  o.background = 1.0;
  o.reference = 0;
  o.edge = GridEdge::Background;
  return std::make_shared<VdbMedium>(indexGridFromDense(n, dims, origin, h, o), interp);
}

/// Where a ray parallel to z at height y0 through the unit Luneburg lens leaves the box z = 3:
/// it focuses at (0, 0, 1) and leaves the lens along -r_entry.
Vec3 lensExit(double y0) {
  const Vec3 dir = -Vec3(0, y0, -std::sqrt(1 - y0 * y0));
  return Vec3(0, 0, 1) + dir * ((3.0 - 1.0) / dir.z);
}

/// RMS error of the exit points of rays at heights 0.05, 0.15, ..., 0.55.
double lensError(const std::shared_ptr<VdbMedium>& m, double step) {
  TraceSettings cfg;
  cfg.step = step;
  cfg.record = false;
  double sum = 0;
  int count = 0;
  for (double y0 = 0.05; y0 < 0.6; y0 += 0.1, ++count) {
    const RayPath p = Tracer(m, kLensBox, cfg).trace(Seed{{0, y0, -1.5}, {0, 0, 1}});
    REQUIRE(p.reason == Termination::LeftBox);
    sum += norm2(p.end.r - lensExit(y0));
  }
  return std::sqrt(sum / count);
}

/// Least-squares slope of log(error) against log(h): the measured order.
double fittedOrder(const std::vector<double>& h, const std::vector<double>& e) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  const double n = double(h.size());
  for (std::size_t i = 0; i < h.size(); ++i) {
    const double x = std::log(h[i]), y = std::log(e[i]);
    sx += x; sy += y; sxx += x * x; sxy += x * y;
  }
  return (n * sxy - sx * sy) / (n * sxx - sx * sx);
}

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("grin_vdb_test_" + std::to_string(::getpid()));
    fs::create_directories(path);
  }
  ~TempDir() { std::error_code ec; fs::remove_all(path, ec); }
  std::string file(const std::string& name) const { return (path / name).string(); }
};

std::string errorOfRead(const std::string& path, const std::string& grid = "n") {
  try {
    readVdbGrid(path, grid);
  } catch (const Error& e) {
    return e.what();
  }
  return "(accepted)";
}

}  // namespace

TEST_CASE("vdb: the kernels reproduce what they must", "[vdb]") {
  // Trilinear reproduces linear fields, Catmull-Rom quadratics, with exact gradients; values at
  // voxel centres are the voxel values (both interpolate).
  const double h = 0.1;
  auto quad = [](const Vec3& r) { return 1.5 + 0.1 * r.x - 0.05 * r.y * r.y + 0.02 * r.x * r.z; };
  auto lin = [](const Vec3& r) { return 1.5 + 0.1 * r.x - 0.05 * r.y + 0.03 * r.z; };
  VoxelizeOptions o;
  o.region = {{-1, -1, -1}, {1, 1, 1}};
  o.voxelSize = h;
  o.background = 1.0;
  auto gq = voxelize([&](const Vec3& r, double& n) { n = quad(r); return true; }, o);
  auto gl = voxelize([&](const Vec3& r, double& n) { n = lin(r); return true; }, o);
  VdbMedium cubic(gq, VdbInterpolation::Tricubic), tril(gl, VdbInterpolation::Trilinear);
  for (const Vec3& r : {Vec3(0.013, -0.27, 0.33), Vec3(-0.41, 0.05, 0.6), Vec3(0.2, 0.3, -0.7)}) {
    IndexSample S;
    REQUIRE(cubic.sample(r, 550, S));
    CHECK(S.n == Approx(quad(r)).epsilon(1e-6));  // float storage: ~1e-7 relative
    CHECK(S.grad().x == Approx(0.1 + 0.02 * r.z).margin(2e-5));
    CHECK(S.grad().y == Approx(-0.1 * r.y).margin(2e-5));
    CHECK(S.grad().z == Approx(0.02 * r.x).margin(2e-5));
    REQUIRE(tril.sample(r, 550, S));
    CHECK(S.n == Approx(lin(r)).epsilon(1e-6));
    CHECK(S.grad().x == Approx(0.1).margin(2e-5));
    CHECK(S.grad().y == Approx(-0.05).margin(2e-5));
    CHECK(S.grad().z == Approx(0.03).margin(2e-5));
  }
  // n and grad n agree: a central difference of n matches grad n (tricubic, C1; the field is
  // quadratic, which the kernel reproduces, so the difference has no truncation error, and
  // e = 1e-3 keeps the kernel's float arithmetic, ~1e-10 in n, below 1e-7 in the quotient).
  const Vec3 r(0.123, 0.456, -0.321), e(1e-3, 0, 0);
  IndexSample a, b, c;
  cubic.sample(r, 550, a);
  cubic.sample(r + e, 550, b);
  cubic.sample(r - e, 550, c);
  CHECK((b.n - c.n) / 2e-3 == Approx(a.grad().x).margin(1e-6));
}

TEST_CASE("vdb: the tricubic brick kernel agrees with the accessor route and keeps no history", "[vdb]") {
  // A field varying in all three axes with cross terms, on voxels that straddle leaves (the
  // accessor route reads leaf buffers, in double; the brick kernel contracts the 64 values in
  // float on differences from the cell's voxel).
  const double h = 0.1;
  auto field = [](const Vec3& r) {
    return 1.5 + 0.1 * std::sin(3 * r.x) * std::cos(2 * r.y) + 0.05 * r.z * r.z + 0.02 * r.x * r.y * r.z;
  };
  VoxelizeOptions o;
  o.region = {{-1.2, -1.2, -1.2}, {1.2, 1.2, 1.2}};
  o.voxelSize = h;
  o.background = 1.5;
  auto g = voxelize([&](const Vec3& r, double& n) { n = field(r); return true; }, o);
  VdbMedium m(g, VdbInterpolation::Tricubic);
  std::uint64_t state = 12345;
  auto uniform = [&state] {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    return double(state >> 11) * (1.0 / 9007199254740992.0);
  };
  double maxDn = 0, maxDg = 0;
  for (int i = 0; i < 4000; ++i) {
    const Vec3 r(-0.9 + 1.8 * uniform(), -0.9 + 1.8 * uniform(), -0.9 + 1.8 * uniform());
    IndexSample a, b, c, d;
    REQUIRE(m.evalByAccessor(r, a));
    REQUIRE(m.eval(Vec3(5, 5, 5) - r, b));  // another cell first: the polynomial is made anew
    REQUIRE(m.eval(r, b));
    // A point of the same cell first: the kept polynomial is used.
    const Vec3 p = r / h, q = Vec3(std::floor(p.x) + 0.5, std::floor(p.y) + 0.5, std::floor(p.z) + 0.5) * h;
    REQUIRE(m.eval(q, c));
    REQUIRE(m.eval(r, d));
    CHECK(b.n == d.n);
    CHECK(b.D.x == d.D.x);
    CHECK(b.D.y == d.D.y);
    CHECK(b.D.z == d.D.z);
    maxDn = std::max(maxDn, std::fabs(a.n - b.n));
    maxDg = std::max(maxDg, norm(a.grad() - b.grad()));
  }
  // Float arithmetic on differences: ~1e-7 of the stencil's variation (<= 0.2 here) in n, that
  // over h in grad n; the float storage itself rounds n by 6e-8 relative.
  INFO("max |dn| " << maxDn << ", max |d grad n| " << maxDg);
  CHECK(maxDn < 1e-7);
  CHECK(maxDg < 2e-6);
  // A field constant along y and z has exactly zero gradient there, at any point.
  auto gx = voxelize([](const Vec3& r, double& n) { n = 1.4 + 0.05 * std::sin(4 * r.x); return true; }, o);
  VdbMedium mx(gx, VdbInterpolation::Tricubic);
  for (int i = 0; i < 200; ++i) {
    const Vec3 r(-0.9 + 1.8 * uniform(), -0.9 + 1.8 * uniform(), -0.9 + 1.8 * uniform());
    IndexSample s;
    REQUIRE(mx.eval(r, s));
    CHECK(s.D.y == 0.0);
    CHECK(s.D.z == 0.0);
  }
}

TEST_CASE("vdb: prefetch is a hint: every evaluation after it has the bits it has without it", "[vdb]") {
  // Points in built and unbuilt bricks, in constant blocks, outside the grid, far and not
  // finite: prefetch must read nothing it may not and change nothing eval returns.
  VoxelizeOptions o;
  o.region = {{-1, -1, -1}, {1, 1, 1}};
  o.voxelSize = 0.05;
  o.background = 1.4;
  o.minIndex = 1.4;
  auto g = voxelize([](const Vec3& r, double& n) { n = 1.4 + 0.1 * std::max(0.0, 0.6 - norm(r)); return true; }, o);
  for (VdbInterpolation k : {VdbInterpolation::Trilinear, VdbInterpolation::Tricubic}) {
    VdbMedium with(g, k), without(g, k);
    std::uint64_t state = 99;
    auto uniform = [&state] {
      state = state * 6364136223846793005ull + 1442695040888963407ull;
      return double(state >> 11) * (1.0 / 9007199254740992.0);
    };
    const double inf = std::numeric_limits<double>::infinity();
    std::vector<Vec3> pts = {Vec3(1e12, 0, 0), Vec3(-1e300, 2, 3), Vec3(std::nan(""), 0, 0), Vec3(inf, 0, 0),
                             Vec3(5, 5, 5), Vec3(0, 0, 0)};
    for (int i = 0; i < 3000; ++i) pts.emplace_back(-1.3 + 2.6 * uniform(), -1.3 + 2.6 * uniform(), -1.3 + 2.6 * uniform());
    int compared = 0;
    for (int pass = 0; pass < 2; ++pass)  // the first pass meets unbuilt bricks, the second built ones
      for (std::size_t i = 0; i < pts.size(); ++i) {
        with.prefetch(pts[i]);
        if (i + 1 < pts.size()) with.prefetch(pts[i + 1]);
        IndexSample a, b;
        const bool okA = with.eval(pts[i], a), okB = without.eval(pts[i], b);
        REQUIRE(okA == okB);
        if (!okA) continue;
        CHECK(a.n == b.n);
        CHECK(a.D.x == b.D.x);
        CHECK(a.D.y == b.D.y);
        CHECK(a.D.z == b.D.z);
        ++compared;
      }
    CHECK(compared > 5000);
    CHECK(with.bricksBuilt() == without.bricksBuilt());
  }
}

TEST_CASE("vdb: a Sharma step evaluates its last stage and its end point together with the bits of one at a time", "[vdb]") {
  // VdbMedium::transfer evaluates the last stage and the end point of a Sharma step in one call
  // (trilinear: side by side when both fall in one cell; tricubic, where the CPU has AVX: both
  // stencils in one pass of eight-lane vectors); a step through eval() takes them one at a time.
  // Both must give the same step, bit for bit, in cells kept or made anew, across cell and
  // block faces and in constant blocks.
  const double h = 0.1;
  VoxelizeOptions o;
  o.region = {{-1.2, -1.2, -1.2}, {1.2, 1.2, 1.2}};
  o.voxelSize = h;
  o.background = 1.5;
  auto g = voxelize([](const Vec3& r, double& n) {
    n = 1.5 + 0.1 * std::sin(3 * r.x) * std::cos(2 * r.y) + 0.05 * r.z * r.z + 0.02 * r.x * r.y * r.z;
    return true;
  }, o);
  std::uint64_t state = 777;
  auto uniform = [&state] {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    return double(state >> 11) * (1.0 / 9007199254740992.0);
  };
  for (VdbInterpolation interp : {VdbInterpolation::Tricubic, VdbInterpolation::Trilinear}) {
    VdbMedium m(g, interp);
    const StepSpec spec;  // Sharma
    auto single = [&m](const Vec3& r, IndexSample& S) { return m.eval(r, S); };
    int together = 0, steps = 0;
    for (int i = 0; i < 3000; ++i) {
      // From well inside the grid to past its edge (constant background blocks), steps from a
      // hundredth of a voxel to three voxels.
      RayState s;
      s.r = Vec3(-1.4 + 2.8 * uniform(), -1.4 + 2.8 * uniform(), -1.4 + 2.8 * uniform());
      IndexSample S;
      REQUIRE(m.sample(s.r, 550, S));
      s.T = normalize(Vec3(uniform() - 0.5, uniform() - 0.5, uniform() - 0.5)) * S.n;
      const double dt = h * std::pow(10.0, -2 + 2.5 * uniform()) / S.n;
      for (int k = 0; k < 4; ++k, ++steps) {
        const StepResult a = m.transfer(s, S, dt, spec);
        const StepResult b = stepSharma(single, s, S, dt);
        REQUIRE(a.valid == b.valid);
        REQUIRE(a.evaluations == b.evaluations);
        REQUIRE(a.end.r.x == b.end.r.x);
        REQUIRE(a.end.r.y == b.end.r.y);
        REQUIRE(a.end.r.z == b.end.r.z);
        REQUIRE(a.end.T.x == b.end.T.x);
        REQUIRE(a.end.T.y == b.end.T.y);
        REQUIRE(a.end.T.z == b.end.T.z);
        REQUIRE(a.end.L == b.end.L);
        REQUIRE(a.end.s == b.end.s);
        REQUIRE(a.endSample.n == b.endSample.n);
        REQUIRE(a.endSample.D.x == b.endSample.D.x);
        REQUIRE(a.endSample.D.y == b.endSample.D.y);
        REQUIRE(a.endSample.D.z == b.endSample.D.z);
        // The last stage and the end point in one cell (the side-by-side case).
        const Vec3 A = S.D * dt;
        IndexSample S2;
        REQUIRE(m.eval(s.r + s.T * (0.5 * dt) + A * (0.125 * dt), S2));
        const Vec3 B = S2.D * dt;
        const Vec3 r3 = (s.r + s.T * dt + B * (0.5 * dt)) / h, re = a.end.r / h;
        if (std::floor(r3.x) == std::floor(re.x) && std::floor(r3.y) == std::floor(re.y) &&
            std::floor(r3.z) == std::floor(re.z) && std::fabs(re.x) < 12 && std::fabs(re.y) < 12 &&
            std::fabs(re.z) < 12)
          ++together;
        s = a.end;
        S = a.endSample;
      }
    }
    INFO(interpolationName(interp) << ": " << together << " of " << steps << " steps with both in one cell");
    CHECK(together > steps / 2);
    CHECK(together < steps);
  }
}

TEST_CASE("vdb: bricks are found by array in a compact grid and by hash in a spread one, with the same values", "[vdb]") {
  // Two blobs of varying index: next to each other (the blocks' bounding box is small: an
  // array), then 60 blocks apart on every axis (a box of 61^3 blocks for a few bricks: a hash).
  // Either way an evaluation equals the accessor route's, and points between the blobs read
  // the background.
  const double h = 0.1;
  for (const double apart : {1.0, 48.0}) {
    auto blob = [](const Vec3& r, const Vec3& c) {
      const double d2 = norm2(r - c);
      return d2 < 0.25 ? 0.05 * (1 - d2 / 0.25) * (1 - d2 / 0.25) : 0.0;
    };
    const Vec3 c1(0.3, 0.3, 0.3), c2 = c1 + Vec3(apart, apart, apart);
    auto g = openvdb::FloatGrid::create(1.4f);
    g->setTransform(openvdb::math::Transform::createLinearTransform(h));
    auto acc = g->getAccessor();
    for (const Vec3& c : {c1, c2})
      for (int i = -8; i <= 8; ++i)
        for (int j = -8; j <= 8; ++j)
          for (int k = -8; k <= 8; ++k) {
            const openvdb::Coord q(int(std::lround(c.x / h)) + i, int(std::lround(c.y / h)) + j,
                                   int(std::lround(c.z / h)) + k);
            const Vec3 r(q.x() * h, q.y() * h, q.z() * h);
            acc.setValue(q, float(1.4 + blob(r, c1) + blob(r, c2)));
          }
    VdbMedium m(g, VdbInterpolation::Tricubic);
    INFO("blobs " << apart << " mm apart: " << m.brickCount() << " bricks, array of "
                  << m.blockArrayEntries());
    if (apart < 10)
      CHECK(m.blockArrayEntries() > 0);
    else
      CHECK(m.blockArrayEntries() == 0);
    std::uint64_t state = 99;
    auto uniform = [&state] {
      state = state * 6364136223846793005ull + 1442695040888963407ull;
      return double(state >> 11) * (1.0 / 9007199254740992.0);
    };
    for (int i = 0; i < 2000; ++i) {
      const Vec3& c = (i % 2) ? c2 : c1;
      const Vec3 r = c + Vec3(uniform() - 0.5, uniform() - 0.5, uniform() - 0.5) * 1.2;
      IndexSample a, b;
      REQUIRE(m.eval(r, a));
      REQUIRE(m.evalByAccessor(r, b));
      CHECK(std::fabs(a.n - b.n) < 1e-7);
      CHECK(norm(a.grad() - b.grad()) < 2e-6);
    }
    IndexSample mid;
    REQUIRE(m.eval((c1 + c2) * 0.5 + Vec3(0.01, 0.02, 0.03), mid));
    if (apart > 10) CHECK(mid.n == Approx(1.4).epsilon(1e-7));
  }
}

// The measured orders (least-squares slopes; documented in docs/vdb.md), voxels by sqrt 2:
//  fiber (smooth index), h 0.1 .. 0.025 mm: trilinear 1.47, tricubic 2.91. Catmull-Rom reproduces quadratics, so
//    n is O(h^3) and the ray follows at order ~3; trilinear's gradient is O(h) pointwise, its
//    error partly averaging out along the ray (order between 1 and 2, erratic with the ray's
//    phase against the lattice). Below h ~ 0.02 the tricubic error meets the float storage floor
//    (~1e-6: values rounded to 6e-8 relative, differenced over h).
//  lens: grad n jumps at the lens surface (from -1/R to 0), which no interpolation of voxel
//    values resolves better than O(h) in the deflection; h 0.1 .. 0.0177: trilinear 1.05,
//    tricubic 1.23 (first order, tricubic 2-10x more accurate at equal h).
TEST_CASE("vdb: the parabolic fiber converges to the exact rays as voxels shrink", "[vdb][convergence]") {
  // Steps of 0.002 mm make the integrator's own error negligible (< 1e-12) beside the grid's.
  const double step = 0.002;
  const std::vector<double> hs = {0.1, 0.0707, 0.05, 0.0354, 0.025};
  std::vector<double> eL, eC;
  for (double h : hs) {
    eL.push_back(fiberError(fiberGrid(h, VdbInterpolation::Trilinear), step));
    eC.push_back(fiberError(fiberGrid(h, VdbInterpolation::Tricubic), step));
  }
  const double pL = fittedOrder(hs, eL), pC = fittedOrder(hs, eC);
  std::ostringstream msg;
  for (std::size_t i = 0; i < hs.size(); ++i)
    msg << "h " << hs[i] << ": trilinear " << eL[i] << " tricubic " << eC[i] << "\n";
  INFO(msg.str() << "fitted orders: trilinear " << pL << " tricubic " << pC);
  CHECK(pL > 1.0);
  CHECK(pL < 2.5);
  CHECK(pC > 2.5);
  CHECK(pC < 4.0);
  for (std::size_t i = 0; i < hs.size(); ++i) CHECK(eC[i] < 0.1 * eL[i]);
}

TEST_CASE("vdb: the Luneburg lens converges to the exact focus as voxels shrink", "[vdb][convergence]") {
  const double step = 0.004;
  const std::vector<double> hs = {0.1, 0.0707, 0.05, 0.0354, 0.025, 0.0177};
  std::vector<double> eL, eC;
  for (double h : hs) {
    eL.push_back(lensError(lensGrid(h, VdbInterpolation::Trilinear), step));
    eC.push_back(lensError(lensGrid(h, VdbInterpolation::Tricubic), step));
  }
  const double pL = fittedOrder(hs, eL), pC = fittedOrder(hs, eC);
  std::ostringstream msg;
  for (std::size_t i = 0; i < hs.size(); ++i)
    msg << "h " << hs[i] << ": trilinear " << eL[i] << " tricubic " << eC[i] << "\n";
  INFO(msg.str() << "fitted orders: trilinear " << pL << " tricubic " << pC);
  CHECK(pL > 0.8);
  CHECK(pL < 2.0);
  CHECK(pC > 0.8);
  CHECK(pC < 2.0);
  for (std::size_t i = 0; i < hs.size(); ++i) CHECK(eC[i] < eL[i]);
  CHECK(eC.back() < 1e-3);  // 1 um at 0.0177-unit voxels
}

TEST_CASE("vdb: a ray across inactive space is one straight segment there", "[vdb][straight]") {
  const double h = 0.02;
  for (auto interp : {VdbInterpolation::Trilinear, VdbInterpolation::Tricubic}) {
    auto lens = lensGrid(h, interp);
    TraceSettings cfg;
    cfg.step = 0.004;
    // A ray that misses the lens but crosses the grid's bounding box at distance 1.25 from the
    // centre (the varying cells reach at most R + (1 + 3 sqrt 3) h = 1.124): one straight segment
    // from start to the box, no curved step, ending on the analytic line.
    const RayPath miss = Tracer(lens, kLensBox, cfg).trace(Seed{{0, 1.25, -1.5}, {0, 0.1, 1}});
    CHECK(miss.steps == 0);
    CHECK(miss.straightSegments == 1);
    const Vec3 expect(0, 1.25 + 0.1 * 4.5, 3.0);  // z from -1.5 to 3
    CHECK(norm(miss.end.r - expect) < 1e-12);
    // A ray that enters the lens: the first piece, through background, is one straight segment
    // that stops at the first varying cell: outside the sphere (nothing varies before it), and
    // within the stencil's reach of it.
    const RayPath hit = Tracer(lens, kLensBox, cfg).trace(Seed{{0, 0.5, -1.5}, {0, 0, 1}});
    REQUIRE(hit.r.size() > 2);
    CHECK(hit.r[1].x == 0.0);
    CHECK(std::fabs(hit.r[1].y - 0.5) < 1e-15);
    const double d = norm(hit.r[1]);
    const double reach = (interp == VdbInterpolation::Tricubic ? 3 : 2) * std::sqrt(3.0) * h + h;
    CHECK(d > 1.0);
    CHECK(d < 1.0 + reach);
    // ... and it leaves by a straight segment too: the last piece is straight to the box.
    CHECK(hit.straightSegments == 2);
    CHECK(hit.reason == Termination::LeftBox);
  }
}

TEST_CASE("vdb: a ray leaving the varying cells lands its last curved step on their boundary", "[vdb][straight][region]") {
  // The medium reports varying and constant cells as regions, with the signed distance to the
  // surface between them as level: the tracer shortens the step that would leave the varying
  // cells so that it ends on that surface (to the tracer's 1e-10 of the box), and the rest is
  // one straight segment, which in constant index is the exact straight line.
  const double h = 0.02;
  for (int grid = 0; grid < 4; ++grid) {
    const auto interp = grid % 2 ? VdbInterpolation::Tricubic : VdbInterpolation::Trilinear;
    INFO(interpolationName(interp) << (grid < 2 ? ", cubic voxels" : ", box voxels (0.02, 0.03, 0.025)"));
    auto lens = grid < 2 ? lensGrid(h, interp) : lensGridBoxes(Vec3(0.02, 0.03, 0.025), interp);
    TraceSettings cfg;
    cfg.step = 0.01;
    const double eps = cfg.boundaryTolerance * kLensBox.diagonal();
    for (double y0 : {0.2, 0.5, 0.8}) {
      INFO("y0 = " << y0);
      const RayPath p = Tracer(lens, kLensBox, cfg).trace(Seed{{0, y0, -1.5}, {0, 0, 1}});
      REQUIRE(p.reason == Termination::LeftBox);
      CHECK(p.straightSegments == 2);  // in to the first varying cell, out from the last one
      const std::size_t last = p.r.size() - 1;
      REQUIRE(last >= 3);
      // Every point of the curved part lies in the varying cells or on their boundary.
      for (std::size_t k = 1; k < last; ++k) CHECK(lens->regionLevel(1, p.r[k]) <= eps);
      // The last curved step ends on the boundary, just outside (the landing's side) ...
      const Vec3 exit = p.r[last - 1];
      CHECK(lens->regionLevel(1, exit) >= 0.0);
      CHECK(lens->regionLevel(1, exit) <= eps);
      CHECK_FALSE(lens->varyingAt(exit));
      CHECK(lens->varyingAt(p.r[last - 2]));
      // ... and what follows is the straight line from the exit state to the box, at the
      // background index 1 exactly: the first face it meets, by the slab formula.
      const Vec3 d = p.dir[last - 1];
      double tBox = INFINITY;
      for (int a = 0; a < 3; ++a)
        if (d[a] != 0) tBox = std::min(tBox, ((d[a] > 0 ? kLensBox.hi[a] : kLensBox.lo[a]) - exit[a]) / d[a]);
      const Vec3 expect = exit + d * tBox;
      CHECK(norm(p.end.r - expect) < 1e-12);
      CHECK(p.n[last] == 1.0);
      CHECK(p.n[last - 1] == 1.0);
    }
  }
}

TEST_CASE("vdb: a ray gliding along the face between varying and constant cells goes on", "[vdb][straight][region]") {
  // The plume at 1 mm voxels lost one beam ray of 75 600: it ran exactly along a cell face with
  // varying cells on one side and constant ones on the other, its direction leaning 1e-17 into
  // the varying side. In the constant cell the distance to the varying ones is 0, so each
  // straight segment was 1e-7 of a voxel long and never left the face (a million steps).
  // Here n falls linearly in x up to x = 10 and is 1 beyond; the ray runs along the first
  // face where constant cells begin, heading along z with that lean.
  for (auto interp : {VdbInterpolation::Trilinear, VdbInterpolation::Tricubic}) {
    INFO(interpolationName(interp));
    VoxelizeOptions o;
    o.region = {{0, 0, 0}, {20, 20, 20}};
    o.voxelSize = 1.0;
    o.background = 1.0;
    auto g = voxelize([](const Vec3& r, double& n) { n = 1.0 + 0.01 * std::max(0.0, 10.0 - r.x); return true; }, o);
    auto m = std::make_shared<VdbMedium>(g, interp);
    double face = -1;
    for (int i = 1; i < 20 && face < 0; ++i)
      if (m->varyingAt({i - 0.5, 10.5, 10.5}) && !m->varyingAt({i + 0.5, 10.5, 10.5})) face = i;
    REQUIRE(face > 5);
    TraceSettings cfg;
    cfg.step = 0.25;
    cfg.maxSteps = 10000;
    const Box box{{-1, -1, -1}, {21, 21, 21}};
    for (double lean : {-1e-17, 0.0, 1e-17}) {
      INFO("face x = " << face << ", lean " << lean);
      const RayPath p = Tracer(m, box, cfg).trace(Seed{{face, 10.5, 0.5}, {lean, 0, 1}});
      CHECK(p.reason == Termination::LeftBox);
      CHECK(p.r.size() < 200);
      // Along the face n is 1 on the constant side: the ray goes straight on to z = 21.
      CHECK(std::fabs(p.end.r.z - 21) < 1e-9);
      CHECK(std::fabs(p.end.r.x - face) < 1e-9);
    }
  }
}

TEST_CASE("vdb: the level of the varying region is -h exactly where a cell and its 26 neighbours vary, in [-h, 0] beside a constant cell", "[vdb][region]") {
  // Both kinds of block occur here: the lens is 20 voxels in radius, so whole 8^3 blocks lie
  // deep inside it (their level comes without reading a cell's flags) and others straddle its
  // edge. The classes are found from varyingAt at the 27 cells; a constant cell has grad n = 0
  // exactly, which checks varyingAt itself. Beside a constant cell the level is the distance to
  // it, clamped at one voxel (a corner neighbour can be farther than that).
  const double h = 0.05;
  for (auto interp : {VdbInterpolation::Trilinear, VdbInterpolation::Tricubic}) {
    INFO(interpolationName(interp));
    auto m = lensGrid(h, interp);
    std::int64_t deep = 0, edge = 0, edgeAbove = 0, constant = 0, bad = 0;
    const int n = 56;
    const Vec3 o(-1.4 + 0.37 * h, -1.4 + 0.61 * h, -1.4 + 0.13 * h);  // one point a cell, off its faces
    auto at = [&](int i, int j, int k) { return o + Vec3(i, j, k) * h; };
    for (int i = 1; i < n - 1; ++i)
      for (int j = 1; j < n - 1; ++j)
        for (int k = 1; k < n - 1; ++k) {
          const Vec3 p = at(i, j, k);
          bool all = true;
          for (int a = -1; a <= 1 && all; ++a)
            for (int b = -1; b <= 1 && all; ++b)
              for (int c = -1; c <= 1 && all; ++c) all = m->varyingAt(at(i + a, j + b, k + c));
          const double level = m->regionLevel(1, p);
          if (all) {
            ++deep;
            bad += level != -h;
          } else if (m->varyingAt(p)) {
            ++edge;
            bad += !(level >= -h && level <= 0);
            edgeAbove += level > -h;
          } else {
            ++constant;
            IndexSample S;
            REQUIRE(m->sample(p, 550, S));
            bad += !(level >= 0) || S.D.x != 0 || S.D.y != 0 || S.D.z != 0;
          }
        }
    INFO("deep " << deep << ", beside a constant cell " << edge << " (" << edgeAbove << " above -h), constant " << constant);
    CHECK(deep > 8 * 512);  // several whole blocks
    CHECK(edgeAbove > 1000);
    CHECK(constant > 1000);
    CHECK(bad == 0);
  }
}

namespace {
/// A block of constant index 1.5 in air, nx x 128 x 128 voxels of 0.01, its corner at the origin.
std::shared_ptr<VdbMedium> block(int nx, VdbInterpolation interp) {
  VoxelizeOptions o;
  o.region = {{0, 0, 0}, {(nx - 1) * 0.01, 1.27, 1.27}};
  o.voxelSize = 0.01;
  o.background = 1.0;
  auto g = voxelize([](const Vec3&, double& n) { n = 1.5; return true; }, o);
  return std::make_shared<VdbMedium>(g, interp);
}
}  // namespace

TEST_CASE("vdb: a constant grid prunes to tiles; a ray crosses a tile in one straight segment", "[vdb][memory][straight]") {
  auto m = block(128, VdbInterpolation::Tricubic);
  const openvdb::FloatTree& tree = m->grid().tree();
  CHECK(tree.leafCount() == 0);                       // no voxel storage at all
  CHECK(m->activeVoxelCount() == 128ull * 128 * 128);  // the block's volume in voxels
  CHECK(tree.activeTileCount() >= 1);
  const double dense = 128.0 * 128 * 128 * sizeof(float);
  CHECK(double(tree.memUsage()) < 0.05 * dense);

  // Normal incidence through the middle of a face: grad n is along the ray (symmetry), so the
  // ray is the straight line; inside the tile it is one straight segment at n = 1.5 exactly.
  TraceSettings cfg;
  cfg.step = 0.002;
  const Box box{{-0.5, -0.5, -0.5}, {3.0, 2.0, 2.0}};
  const Seed seed{{-0.5, 0.635, 0.635}, {1, 0, 0}};
  const RayPath p = Tracer(m, box, cfg).trace(seed);
  REQUIRE(p.reason == Termination::LeftBox);
  CHECK(std::fabs(p.end.r.x - 3.0) < 1e-12);
  CHECK(std::fabs(p.end.r.y - 0.635) < 1e-12);
  CHECK(std::fabs(p.end.r.z - 0.635) < 1e-12);
  bool tileSegment = false;
  for (std::size_t i = 1; i < p.r.size(); ++i)
    if (p.r[i].x - p.r[i - 1].x > 1.0 && p.n[i - 1] == 1.5) tileSegment = true;
  CHECK(tileSegment);
  CHECK(p.straightSegments == 3);  // air, tile, air
  // The cost does not grow with the length: a block twice as long costs the same curved steps
  // (those across its two faces only).
  const RayPath q = Tracer(block(256, VdbInterpolation::Tricubic), box, cfg).trace(seed);
  CHECK(q.straightSegments == 3);
  CHECK(std::llabs(q.steps - p.steps) <= 2);
  // The varying shell at each face is (2 + 3) cells of 0.01 thick at most: 50 steps of 0.002.
  CHECK(p.steps <= 2 * 26);
}

TEST_CASE("vdb: a fiber grid holds active voxels only inside the fiber", "[vdb][memory]") {
  const double h = 0.04;
  auto m = fiberGrid(h, VdbInterpolation::Tricubic);
  std::uint64_t count = 0, outside = 0, tiles = 0;
  for (auto it = m->grid().tree().cbeginValueOn(); it; ++it) {
    if (!it.isVoxelValue()) { ++tiles; continue; }
    const openvdb::Coord c = it.getCoord();
    if (!(std::hypot(c.x() * h, c.y() * h) < kA)) ++outside;
    ++count;
  }
  CHECK(tiles == 0);
  CHECK(outside == 0);
  CHECK(count == m->activeVoxelCount());
  // Geometry: pi a^2 / h^2 voxels per slice, slices from ceil(-0.3/h) to floor(3.3/h).
  const double slices = std::floor((kLz + 0.3) / h + 1e-9) - std::ceil(-0.3 / h - 1e-9) + 1;
  const double expected = kPi * kA * kA / (h * h) * slices;
  CHECK(double(count) == Approx(expected).epsilon(0.03));
  // Voxel storage only where the fiber is: leaves (8^3 blocks) only in the columns of blocks
  // that overlap the core's square [-a, a]^2, for the z blocks of the region.
  auto blocks = [h](double lo, double hi) {
    return (int(std::floor(hi / h + 1e-9)) >> 3) - (int(std::ceil(lo / h - 1e-9)) >> 3) + 1;
  };
  const int columns = blocks(-kA, kA) * blocks(-kA, kA);
  CHECK(m->grid().tree().leafCount() <= std::size_t(columns * blocks(-0.3, kLz + 0.3)));
}

TEST_CASE("vdb: a homogeneous medium allocates no grid", "[vdb][memory]") {
  VoxelizeOptions o;
  o.region = {{-1, -1, -1}, {1, 1, 1}};
  o.voxelSize = 0.01;
  o.background = 1.33;
  auto g = voxelize(HomogeneousMedium(1.33), o);
  CHECK(g->tree().leafCount() == 0);
  CHECK(g->activeVoxelCount() == 0);
  CHECK(g->tree().root().getTableSize() == 0);  // not even an internal node
  auto m = std::make_shared<VdbMedium>(g, VdbInterpolation::Tricubic);
  const RayPath p = Tracer(m, {{-1, -1, -1}, {1, 1, 1}}, TraceSettings{}).trace(Seed{{0, 0, 0}, {1, 1, 0}});
  CHECK(p.steps == 0);
  CHECK(p.straightSegments == 1);
  CHECK(norm(p.end.r - Vec3(1, 1, 0)) < 1e-12);
}

TEST_CASE("vdb: bad .vdb input is a clear error", "[vdb][errors]") {
  openvdb::initialize();
  TempDir dir;
  // Missing file.
  CHECK_THAT(errorOfRead(dir.file("none.vdb")),
             Catch::Contains("none.vdb") && Catch::Contains("no such file"));
  // Not a .vdb at all, and a truncated one.
  { std::ofstream(dir.file("junk.vdb")) << "this is not a vdb file"; }
  CHECK_THAT(errorOfRead(dir.file("junk.vdb")),
             Catch::Contains("junk.vdb") && Catch::Contains("not a readable .vdb file"));
  auto good = openvdb::FloatGrid::create(1.0f);
  good->setName("n");
  good->tree().setValue(openvdb::Coord(1, 2, 3), 1.2f);
  writeVdbGrid(good, dir.file("good.vdb"));
  CHECK_NOTHROW(readVdbGrid(dir.file("good.vdb"), "n"));
  {
    std::ifstream in(dir.file("good.vdb"), std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream(dir.file("cut.vdb"), std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  }
  CHECK_THAT(errorOfRead(dir.file("cut.vdb")), Catch::Contains("cut.vdb"));
  // Missing grid name: the message lists the grids present.
  CHECK_THAT(errorOfRead(dir.file("good.vdb"), "density"),
             Catch::Contains("no grid named \"density\"") && Catch::Contains("\"n\""));
  // Wrong type.
  auto vec = openvdb::Vec3SGrid::create();
  vec->setName("n");
  writeVdbGrid(vec, dir.file("vec.vdb"));
  CHECK_THAT(errorOfRead(dir.file("vec.vdb")),
             Catch::Contains("vec.vdb") && Catch::Contains("vec3s") && Catch::Contains("FloatGrid"));
  // NaN, non-positive values, non-positive background.
  auto nan = good->deepCopy();
  nan->tree().setValue(openvdb::Coord(4, 5, 6), std::nanf(""));
  writeVdbGrid(nan, dir.file("nan.vdb"));
  CHECK_THAT(errorOfRead(dir.file("nan.vdb")),
             Catch::Contains("nan.vdb") && Catch::Contains("invalid refractive index") &&
                 Catch::Contains("(4, 5, 6)"));
  auto neg = good->deepCopy();
  neg->tree().setValue(openvdb::Coord(-7, 0, 0), -1.0f);
  writeVdbGrid(neg, dir.file("neg.vdb"));
  CHECK_THAT(errorOfRead(dir.file("neg.vdb")),
             Catch::Contains("invalid refractive index -1") && Catch::Contains("(-7, 0, 0)"));
  auto zero = openvdb::FloatGrid::create(0.0f);
  zero->setName("n");
  writeVdbGrid(zero, dir.file("zero.vdb"));
  CHECK_THAT(errorOfRead(dir.file("zero.vdb")), Catch::Contains("background index"));

  // Through a scene: the error names the scene file and the field; a relative path is read from
  // the scene's folder.
  auto sceneText = [](const std::string& medium) {
    return std::string(R"({"bounds": {"min": [-1, -1, -1], "max": [1, 1, 1]}, "medium": )") +
           medium + R"(, "seeds": [{"type": "rays", "rays": [{"origin": [0, 0, 0], "direction": [1, 0, 0]}]}]})";
  };
  { std::ofstream(dir.file("s.json")) << sceneText(R"({"type": "vdb", "file": "good.vdb", "interpolation": "trilinear"})"); }
  const Scene sc = loadScene(dir.file("s.json"));
  CHECK(sc.medium->kind() == "vdb");
  // The grid's unit transform is honoured: the voxel (1, 2, 3) sits at world (1, 2, 3); half a
  // voxel away along x trilinear gives the mean with the background.
  CHECK(sc.medium->index(Vec3(1, 2, 3)) == Approx(1.2).epsilon(1e-7));
  CHECK(sc.medium->index(Vec3(1.5, 2, 3)) == Approx(1.1).epsilon(1e-7));
  auto sceneError = [&](const std::string& medium) {
    { std::ofstream(dir.file("bad.json")) << sceneText(medium); }
    try {
      loadScene(dir.file("bad.json"));
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  CHECK_THAT(sceneError(R"({"type": "vdb", "file": "missing.vdb"})"),
             Catch::Contains("bad.json: /medium/file:") && Catch::Contains("missing.vdb"));
  CHECK_THAT(sceneError(R"({"type": "vdb", "file": "good.vdb", "grid": "rho"})"),
             Catch::Contains("bad.json: /medium/grid:") && Catch::Contains("no grid named \"rho\""));
  CHECK_THAT(sceneError(R"({"type": "vdb", "file": "good.vdb", "interpolation": "cubic"})"),
             Catch::Contains("bad.json: /medium/interpolation: unknown interpolation"));
}

TEST_CASE("vdb: two grids of the read name, or a reference index that is not a number, are refused", "[vdb][errors]") {
  openvdb::initialize();
  TempDir dir;
  // Two grids named "n" of different values: taking either one would be a guess.
  auto a = openvdb::FloatGrid::create(1.0f);
  a->setName("n");
  a->tree().setValue(openvdb::Coord(0, 0, 0), 1.2f);
  auto b = openvdb::FloatGrid::create(1.0f);
  b->setName("n");
  b->tree().setValue(openvdb::Coord(0, 0, 0), 1.7f);
  writeVdbGrids({a, b}, dir.file("two.vdb"));
  CHECK_THAT(errorOfRead(dir.file("two.vdb")),
             Catch::Contains("two.vdb") && Catch::Contains("two grids named \"n\""));
  // Another grid name beside them is still read.
  auto c = a->deepCopy();
  c->setName("m");
  writeVdbGrids({a, c}, dir.file("distinct.vdb"));
  CHECK_NOTHROW(readVdbGrid(dir.file("distinct.vdb"), "m"));
  // grin_reference_index as a string: n = ref + value would read the string as 0.
  auto s = a->deepCopy();
  s->insertMeta(kReferenceIndexMeta, openvdb::StringMetadata("1.33"));
  writeVdbGrid(s, dir.file("string_ref.vdb"));
  CHECK_THAT(errorOfRead(dir.file("string_ref.vdb")),
             Catch::Contains("string_ref.vdb") && Catch::Contains("grid \"n\"") &&
                 Catch::Contains("grin_reference_index") && Catch::Contains("string"));
  // The double the writer stores is read.
  auto d = a->deepCopy();
  setReferenceIndex(*d, 1.0);
  writeVdbGrid(d, dir.file("double_ref.vdb"));
  CHECK(referenceIndex(*readVdbGrid(dir.file("double_ref.vdb"), "n")) == 1.0);
}

TEST_CASE("vdb: a grid that is not axis-aligned is refused alike by every reader", "[vdb][errors]") {
  openvdb::initialize();
  TempDir dir;
  auto make = [&](const std::string& name, openvdb::math::Transform::Ptr xf) {
    auto g = openvdb::FloatGrid::create(1.0f);
    g->setName("n");
    g->tree().setValue(openvdb::Coord(1, 2, 3), 1.2f);
    g->setTransform(xf);
    writeVdbGrid(g, dir.file(name));
    return g;
  };
  auto turned = openvdb::math::Transform::createLinearTransform(0.05);
  turned->postRotate(kPi / 2, openvdb::math::Z_AXIS);
  const auto rot = make("rot.vdb", turned);
  const auto mirror = make("mirror.vdb", openvdb::math::Transform::createLinearTransform(-0.05));
  auto uneven = openvdb::math::Transform::createLinearTransform(0.05);
  uneven->postScale(openvdb::Vec3d(1, 2, 1));
  const auto stretched = make("stretched.vdb", uneven);
  // The file reader (trace, grin convert rot.vdb -o o.vti, grin.read_vdb), the dense block and
  // the medium say the same.
  CHECK_THAT(errorOfRead(dir.file("rot.vdb")), Catch::Contains("rot.vdb") && Catch::Contains("rotation or shear"));
  CHECK_THROWS_WITH(denseActiveBlock(*rot, "rot"), Catch::Contains("rot: ") && Catch::Contains("rotation or shear"));
  CHECK_THROWS_WITH(VdbMedium(rot, VdbInterpolation::Tricubic, "rot"), Catch::Contains("rotation or shear"));
  // A negative scale is a mirror, not a rotation; unequal scales are named as such.
  CHECK_THAT(errorOfRead(dir.file("mirror.vdb")), Catch::Contains("negative axis (a mirror)") &&
                                                      !Catch::Contains("rotation"));
  CHECK_THROWS_WITH(VdbMedium(mirror, VdbInterpolation::Tricubic, "m"), Catch::Contains("a mirror"));
  // Unequal scales are box voxels: read, and their three spacings kept.
  CHECK(errorOfRead(dir.file("stretched.vdb")) == "(accepted)");
  const DenseIndexBlock b = denseActiveBlock(*stretched, "s");
  CHECK(b.spacing.x == 0.05);
  CHECK(b.spacing.y == Approx(0.1).epsilon(1e-15));
  CHECK(b.spacing.z == 0.05);
  CHECK_NOTHROW(VdbMedium(stretched, VdbInterpolation::Tricubic, "s"));
}

TEST_CASE("vdb: a dense block of voxels 4e9 apart is a clear error, not an overflow", "[vdb][errors]") {
  openvdb::initialize();
  auto g = openvdb::FloatGrid::create(1.0f);
  g->tree().setValue(openvdb::Coord(-2000000000, 0, 0), 1.2f);
  g->tree().setValue(openvdb::Coord(2000000000, 0, 0), 1.2f);
  // 4e9 + 5 voxels along x: beyond an int, and beyond any dense block.
  CHECK_THROWS_WITH(denseActiveBlock(*g, "far.vdb: grid 'n'"),
                    Catch::StartsWith("far.vdb: grid 'n': the grid's active box (4000000005 x 5 x 5 voxels") &&
                        Catch::Contains("too large for a dense block"));
  // Within an int but too large: the same message.
  auto h = openvdb::FloatGrid::create(1.0f);
  h->tree().setValue(openvdb::Coord(0, 0, 0), 1.2f);
  h->tree().setValue(openvdb::Coord(100000, 100000, 100000), 1.2f);
  CHECK_THROWS_WITH(denseActiveBlock(*h, "big"), Catch::Contains("too large for a dense block"));
}

namespace {
/// n and grad n of the medium at r (tricubic).
IndexSample evalAt(const VdbMedium& m, const Vec3& r) {
  IndexSample S;
  REQUIRE(m.eval(r, S));
  return S;
}
}  // namespace

TEST_CASE("vdb: a data block's faces: linear continues the field, clamp the edge value, background bends it", "[vdb][faces]") {
  openvdb::initialize();
  // n = 1.2 + 0.01 x - 0.02 y + 0.005 z on 9 x 7 x 6 points of spacing 0.1 from (-0.4, -0.3, 0).
  const std::array<int, 3> dims{9, 7, 6};
  const double h = 0.1;
  const Vec3 origin(-0.4, -0.3, 0.0), grad(0.01, -0.02, 0.005);
  std::vector<double> n;
  for (int k = 0; k < dims[2]; ++k)
    for (int j = 0; j < dims[1]; ++j)
      for (int i = 0; i < dims[0]; ++i) n.push_back(1.2 + dot(grad, origin + Vec3(i, j, k) * h));
  auto medium = [&](GridEdge edge) {
    DenseToGridOptions o;
    o.edge = edge;
    o.background = 1.0;
    return std::make_shared<VdbMedium>(indexGridFromDense(n, dims, origin, h, o), VdbInterpolation::Tricubic);
  };
  const Vec3 size = Vec3(dims[0] - 1, dims[1] - 1, dims[2] - 1) * h;
  auto at = [&](double fx, double fy, double fz) { return origin + Vec3(fx * size.x, fy * size.y, fz * size.z); };
  // Points on the faces, corners and edges included, and just inside them.
  std::vector<Vec3> pts;
  for (double fx : {0.0, 0.01, 0.5, 0.99, 1.0})
    for (double fy : {0.0, 0.03, 0.5, 0.97, 1.0})
      for (double fz : {0.0, 0.02, 0.5, 1.0}) pts.push_back(at(fx, fy, fz));
  const auto lin = medium(GridEdge::Linear);
  double worstN = 0, worstG = 0;
  for (const Vec3& r : pts) {
    const IndexSample S = evalAt(*lin, r);
    worstN = std::max(worstN, std::fabs(S.n - (1.2 + dot(grad, r))));
    worstG = std::max(worstG, norm(S.grad() - grad));
  }
  INFO("linear: |n - exact| " << worstN << ", |grad n - exact| " << worstG);
  // Float storage of the deviation from the background (0.2 +- 0.01): 1e-8 in n, and
  // differences of nearby floats over a voxel in grad n.
  CHECK(worstN < 2e-8);
  CHECK(worstG < 2e-6);
  // Background: inside the last cell n bends toward 1.0 (the gradient is off by a large
  // fraction of the field's own); clamp: n on the face is the data, its gradient normal to the
  // face halved at the face.
  const auto bg = medium(GridEdge::Background);
  const Vec3 face = at(0.5, 0.0, 0.5);  // on the face y = y0
  CHECK(norm(evalAt(*bg, face).grad() - grad) > 0.5);
  const auto cl = medium(GridEdge::Clamp);
  const IndexSample C = evalAt(*cl, face);
  CHECK(C.n == Approx(1.2 + dot(grad, face)).margin(2e-8));
  CHECK(C.grad().y == Approx(grad.y / 2).margin(1e-6));
  CHECK(C.grad().x == Approx(grad.x).margin(1e-6));
}

TEST_CASE("vdb: the pruning tolerance follows the field's own size", "[vdb][faces]") {
  CHECK(pruneTolerance(1e-7, 1e-4, 1e-6) == Approx(1e-10));
  CHECK(pruneTolerance(1e-7, 1e-4, 0.05) == 1e-7);  // glass: the absolute tolerance, as given
  CHECK(pruneTolerance(1e-7, INFINITY, 1e-6) == 1e-7);
  CHECK(pruneTolerance(1e-7, 1e-4, 0.0) == 1e-7);
  CHECK(pruneWarning(1e-10, 1e-6, "f").empty());
  CHECK_THAT(pruneWarning(1e-7, 1e-6, "f"), Catch::StartsWith("f: pruning at tolerance 1e-07") &&
                                                Catch::Contains("10% of the field's largest deviation"));
  // A Gaussian of dn 1e-6 from a block: the voxels stored reach exp(-r^2/s^2) = 1e-4 of the peak
  // at the defaults (radius 3.03 s), 0.1 at an absolute 1e-7 alone (1.52 s).
  const std::array<int, 3> dims{81, 1, 1};
  const double h = 0.02, s = 0.2;
  std::vector<double> n;
  for (int i = 0; i < dims[0]; ++i) {
    const double x = -0.8 + i * h;
    n.push_back(1.000293 + 1e-6 * std::exp(-x * x / (s * s)));
  }
  DenseToGridOptions o;
  o.background = 1.000293;
  o.edge = GridEdge::Background;
  std::string warning;
  o.warning = &warning;
  auto reach = [&](const openvdb::FloatGrid& g) {
    const openvdb::CoordBBox b = g.evalActiveVoxelBoundingBox();
    return (b.max().x() - b.min().x()) * h / 2;
  };
  const double dflt = reach(*indexGridFromDense(n, dims, {-0.8, 0, 0}, h, o));
  CHECK(warning.empty());
  o.relativeTolerance = INFINITY;
  const double coarse = reach(*indexGridFromDense(n, dims, {-0.8, 0, 0}, h, o));
  CHECK_THAT(warning, Catch::Contains("leaves a step"));
  CHECK(dflt == Approx(s * std::sqrt(std::log(1e4))).margin(h));
  CHECK(coarse == Approx(s * std::sqrt(std::log(10.0))).margin(h));
}

TEST_CASE("vdb: box voxels (dx, dy, dz) give n and grad n of the field, derived and stored alike", "[vdb][aniso]") {
  openvdb::initialize();
  // Catmull-Rom reproduces quadratics along each axis, so the tricubic kernel gives this field
  // and its gradient exactly (to the float storage) away from the faces, whatever the spacing
  // of each axis; central differences of a quadratic are its derivative, so the stored
  // gradient (central2) agrees too. Trilinear reproduces the linear part.
  const std::array<int, 3> dims{12, 14, 9};
  const Vec3 h(0.1, 0.05, 0.2), origin(-0.5, -0.3, 0.1);
  auto field = [](const Vec3& r, Vec3& g) {
    g = Vec3(0.01 + 0.02 * r.y, -0.04 * r.y + 0.02 * r.x, 0.03 * r.z);
    return 1.5 + 0.01 * r.x - 0.02 * r.y * r.y + 0.015 * r.z * r.z + 0.02 * r.x * r.y;
  };
  auto linear = [](const Vec3& r) { return 1.5 + 0.01 * r.x - 0.02 * r.y + 0.03 * r.z; };
  std::vector<double> nq, nl;
  for (int k = 0; k < dims[2]; ++k)
    for (int j = 0; j < dims[1]; ++j)
      for (int i = 0; i < dims[0]; ++i) {
        const Vec3 r = origin + timesEach(Vec3(i, j, k), h);
        Vec3 g;
        nq.push_back(field(r, g));
        nl.push_back(linear(r));
      }
  DenseToGridOptions o;
  o.background = 1.5;
  const auto gq = indexGridFromDense(nq, dims, origin, h, o);
  const auto gl = indexGridFromDense(nl, dims, origin, h, o);
  const openvdb::Vec3d s = gq->transform().voxelSize();
  CHECK(s[0] == 0.1);
  CHECK(s[1] == 0.05);
  CHECK(s[2] == 0.2);
  const auto tri = std::make_shared<VdbMedium>(gq, VdbInterpolation::Tricubic, "q");
  const auto lin = std::make_shared<VdbMedium>(gl, VdbInterpolation::Trilinear, "l");
  const StoredGradientMedium stored(tri, gradientGrid(*gq, GradientStencil::Central2), "q");
  CHECK(tri->spacing().y == 0.05);
  CHECK(tri->voxelSize() == 0.05);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0, 1);
  double worstN = 0, worstG = 0, worstStored = 0, worstLin = 0;
  for (int t = 0; t < 400; ++t) {
    // Cells 2 .. dims - 4 along each axis: the stencils (and the central differences of the
    // voxels they read) read the block only, not the linear layer beyond its faces.
    const Vec3 f(2 + u(rng) * (dims[0] - 6), 2 + u(rng) * (dims[1] - 6), 2 + u(rng) * (dims[2] - 6));
    const Vec3 r = origin + timesEach(f, h);
    Vec3 g;
    const double n = field(r, g);
    const IndexSample S = evalAt(*tri, r);
    worstN = std::max(worstN, std::fabs(S.n - n));
    worstG = std::max(worstG, norm(S.grad() - g));
    IndexSample T;
    REQUIRE(stored.sample(r, 550, T));
    worstStored = std::max(worstStored, norm(T.grad() - g));
    const IndexSample L = evalAt(*lin, r);
    worstLin = std::max(worstLin, norm(L.grad() - Vec3(0.01, -0.02, 0.03)) + std::fabs(L.n - linear(r)));
  }
  INFO("tricubic |dn| " << worstN << ", |d grad n| " << worstG << "; stored " << worstStored
                        << "; trilinear " << worstLin);
  // The stored deviations (|n - 1.5| < 0.02) are floats: 1e-9 in n, 1e-9 / h in grad n.
  CHECK(worstN < 1e-8);
  CHECK(worstG < 1e-6);
  CHECK(worstStored < 1e-6);
  CHECK(worstLin < 1e-6);
}

TEST_CASE("vdb: on box voxels a straight line meets the varying cells where geometry says", "[vdb][aniso]") {
  openvdb::initialize();
  // One voxel of another value at index (10, 10, 10), its varying cells around it. The entry
  // of a line from a constant cell, by hand: the parameters where it crosses the planes
  // index = integer of each axis, sorted; the first stretch between two of them whose cell (of
  // its midpoint) is in the mask starts at the entry, in world distance.
  auto g = openvdb::FloatGrid::create(1.0f);
  g->tree().setValue(openvdb::Coord(10, 10, 10), 1.01f);
  const Vec3 h(0.1, 0.05, 0.2), origin(1.0, -2.0, 0.5), inv(1 / h.x, 1 / h.y, 1 / h.z);
  g->setTransform(gridTransform(h, origin));
  const VdbMedium m(g, VdbInterpolation::Tricubic, "g");
  const openvdb::MaskTree& mask = m.varyingMask().tree();
  const Vec3 p(2.5, 6.5, 10.5);  // index coordinates of the start
  const Vec3 r = origin + timesEach(p, h);
  int checked = 0;
  for (const Vec3& dir : {Vec3(1, 0.5, 0), Vec3(1, 0.2, 0.1), Vec3(0.3, 1, -0.05), Vec3(1, 0.35, 0), Vec3(1, 0.1, 0.05)}) {
    const Vec3 w = normalize(dir);
    const Vec3 v = timesEach(w, inv);  // index units per unit of world distance
    std::vector<double> ts{0.0};
    for (int a = 0; a < 3; ++a)
      if (v[a] != 0)
        for (int c = -5; c <= 30; ++c) {
          const double t = (c - p[a]) / v[a];
          if (t > 0 && t < 5) ts.push_back(t);
        }
    std::sort(ts.begin(), ts.end());
    double entry = INFINITY;
    for (std::size_t k = 0; k + 1 < ts.size() && !std::isfinite(entry); ++k) {
      const Vec3 q = p + v * (0.5 * (ts[k] + ts[k + 1]));
      if (mask.isValueOn(openvdb::Coord(int(std::floor(q.x)), int(std::floor(q.y)), int(std::floor(q.z)))))
        entry = ts[k];
    }
    INFO("direction " << w.x << " " << w.y << " " << w.z);
    CHECK_FALSE(m.varyingAt(r));
    CHECK(m.distanceToVarying(r, w) == Approx(entry).epsilon(1e-12));
    if (std::isfinite(entry)) {
      ++checked;
      CHECK(m.varyingAt(r + w * (entry + 1e-9)));
      CHECK_FALSE(m.varyingAt(r + w * (entry - 1e-9)));
    }
  }
  CHECK(checked == 4);  // the third direction passes beside the cells
}

TEST_CASE("vdb: the Luneburg lens on box voxels focuses as on cubes of their edges", "[vdb][aniso]") {
  // The exit points of rays through the unit Luneburg lens against the exact focus (method.md
  // section 3): on voxels (0.02, 0.03, 0.025) the error is of the size of those on cubes of
  // 0.02 and 0.03, for both kernels: above half the finer's, below 1.5 times the coarser's (the
  // error is first order, set by the gradient's kink at the lens surface, and erratic with the
  // lattice's phase against that surface). Measured: trilinear 2.0e-3, 2.4e-2, boxes 6.2e-3;
  // tricubic 1.6e-3, 1.7e-3, boxes 1.1e-3.
  for (auto interp : {VdbInterpolation::Trilinear, VdbInterpolation::Tricubic}) {
    const double fine = lensError(lensGridBoxes(Vec3(0.02, 0.02, 0.02), interp), 0.004);
    const double coarse = lensError(lensGridBoxes(Vec3(0.03, 0.03, 0.03), interp), 0.004);
    const double boxes = lensError(lensGridBoxes(Vec3(0.02, 0.03, 0.025), interp), 0.004);
    INFO(interpolationName(interp) << ": cubes 0.02 " << fine << ", cubes 0.03 " << coarse << ", boxes " << boxes);
    CHECK(boxes < 0.1);
    CHECK(boxes > 0.5 * fine);
    CHECK(boxes < 1.5 * coarse);
  }
}

TEST_CASE("vdb: rays stepped in lanes have the bits of rays traced one by one", "[vdb][fastpath][lanes]") {
  // traceAll steps the runs of eight rays together on a tricubic grid where the CPU has
  // AVX-512F (VdbMedium::runLanes), evaluating the lanes' points four at a time, and refills a
  // lane with the next ray when one ends. Every path must be the one trace() gives alone, bit
  // for bit, however the rays' runs start and end (the clad fiber's core boundary, the box, the
  // others' ends, a range's last rays), recorded or not.
  const double h = 0.04;
  VoxelizeOptions o;
  o.region = {{-0.6, -0.6, 0}, {0.6, 0.6, 3}};
  o.voxelSize = h;
  o.background = 1.45;
  o.minIndex = 1.45;
  ParabolicMedium fiber(1.5, 0.5, Vec3(), Vec3(0, 0, 1));
  auto g = voxelize(fiber, o);
  auto m = std::make_shared<VdbMedium>(g, VdbInterpolation::Tricubic);
  const Box box{{-0.6, -0.6, 0}, {0.6, 0.6, 3}};
  std::uint64_t state = 4242;
  auto uniform = [&state] {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    return double(state >> 11) * (1.0 / 9007199254740992.0);
  };
  std::vector<Seed> seeds;
  for (int i = 0; i < 203; ++i) {  // not a multiple of the lanes: a range ends with lanes idle
    const double r = 0.55 * std::sqrt(uniform()), phi = 2 * kPi * uniform();
    const double th = 0.35 * uniform(), ps = 2 * kPi * uniform();
    seeds.push_back({{r * std::cos(phi), r * std::sin(phi), 0.05 + 0.5 * uniform()},
                     {std::sin(th) * std::cos(ps), std::sin(th) * std::sin(ps), std::cos(th)}});
  }
  for (bool record : {false, true})
    for (double step : {0.02, 0.3}) {
      TraceSettings cfg;
      cfg.step = step;
      cfg.record = record;
      const Tracer tracer(m, box, cfg);
      cfg.lanes = false;
      const Tracer alone(m, box, cfg);
      REQUIRE(alone.laneMedium() == nullptr);
      if (!tracer.laneMedium()) {
        WARN("this CPU has no AVX-512F (or GRIN_SIMD or GRIN_LANES turn it off): traceAll takes one ray at a time");
        return;
      }
      REQUIRE(tracer.laneMedium() == m.get());
      const std::vector<RayPath> ones = alone.traceAll(seeds, 1);
      for (int threads : {1, 2}) {
        const std::vector<RayPath> all = tracer.traceAll(seeds, threads);
        std::int64_t runSteps = 0, steps = 0;
        int reasons[kTerminationCount] = {};
        for (std::size_t i = 0; i < seeds.size(); ++i) {
          const RayPath& one = ones[i];
          const RayPath& laned = all[i];
          INFO("ray " << i << ", step " << step << ", record " << record << ", threads " << threads);
          REQUIRE(laned.reason == one.reason);
          REQUIRE(laned.steps == one.steps);
          REQUIRE(laned.runSteps == one.runSteps);
          REQUIRE(laned.straightSegments == one.straightSegments);
          REQUIRE(laned.evaluations == one.evaluations);
          REQUIRE(laned.end.r.x == one.end.r.x);
          REQUIRE(laned.end.r.y == one.end.r.y);
          REQUIRE(laned.end.r.z == one.end.r.z);
          REQUIRE(laned.end.T.x == one.end.T.x);
          REQUIRE(laned.end.T.y == one.end.T.y);
          REQUIRE(laned.end.T.z == one.end.T.z);
          REQUIRE(laned.end.L == one.end.L);
          REQUIRE(laned.end.s == one.end.s);
          REQUIRE(laned.endIndex == one.endIndex);
          REQUIRE(laned.r.size() == one.r.size());
          for (std::size_t k = 0; k < one.r.size(); ++k) {
            REQUIRE(laned.r[k].x == one.r[k].x);
            REQUIRE(laned.r[k].y == one.r[k].y);
            REQUIRE(laned.r[k].z == one.r[k].z);
            REQUIRE(laned.n[k] == one.n[k]);
            REQUIRE(laned.L[k] == one.L[k]);
          }
          runSteps += one.runSteps;
          steps += one.steps;
          ++reasons[static_cast<int>(one.reason)];
        }
        // The runs carry most steps, and rays leave the core at different times: the lanes'
        // runs start and end out of step.
        CHECK(runSteps > steps / 2);
        CHECK(reasons[static_cast<int>(Termination::LeftBox)] > 20);
      }
      // And one ray alone by trace(), the reference the one-at-a-time traceAll stands for.
      const RayPath t0 = tracer.trace(seeds[7]);
      CHECK(t0.end.r.x == ones[7].end.r.x);
      CHECK(t0.end.T.z == ones[7].end.T.z);
      CHECK(t0.evaluations == ones[7].evaluations);
    }
}

namespace {
/// One run for the lanes test: its start, its limits, and what it ended with.
struct LaneRun {
  RayState st;
  IndexSample S;
  StepRun run;
  StepResult next;
  bool hasNext = false;
  std::int64_t evaluations = 0;
  RunTask task;
};

struct LaneRunTally {
  std::int64_t steps = 0;
  int early = 0, invalid = 0;
  int invalidBeforeEnd = 0;  ///< of those, failed at a stage (2 evaluations), not at the end point
};

/// The runs through m's lanes (refilled as they end) and each through advance() alone: every
/// run must end the same, bit for bit.
LaneRunTally compareLaneRuns(const VdbMedium& m, const StepSpec& spec, const std::vector<LaneRun>& starts) {
  LaneRunTally tally;
  const std::unique_ptr<RunLanes> lanes = m.runLanes(spec);
  REQUIRE(lanes);
  REQUIRE(lanes->width() == 8);
  const int n = int(starts.size());
  std::vector<LaneRun> cases = starts, alone = starts;
  for (LaneRun& c : cases) {
    c.run.next = &c.next;
    c.run.hasNext = &c.hasNext;
    c.task = RunTask{&c.st, &c.S, &spec, &c.run, &c.evaluations, -1};
  }
  int next = 0;
  for (int j = 0; j < 8 && next < n; ++j) lanes->start(j, cases[next++].task);
  int ended = 0;
  while (ended < n) {
    const unsigned done = lanes->stepUntilEnd();
    REQUIRE(done != 0);
    for (int j = 0; j < 8; ++j)
      if (done >> j & 1) {
        ++ended;
        if (next < n) lanes->start(j, cases[next++].task);
      }
  }
  CHECK(lanes->stepUntilEnd() == 0);  // every lane free
  for (int i = 0; i < n; ++i) {
    LaneRun& a = alone[i];
    a.run.next = &a.next;
    a.run.hasNext = &a.hasNext;
    const std::int64_t k = m.advance(a.st, a.S, spec, a.run, a.evaluations);
    const LaneRun& c = cases[i];
    INFO("run " << i);
    REQUIRE(c.task.steps == k);
    REQUIRE(c.evaluations == a.evaluations);
    REQUIRE(c.st.r.x == a.st.r.x);
    REQUIRE(c.st.r.y == a.st.r.y);
    REQUIRE(c.st.r.z == a.st.r.z);
    REQUIRE(c.st.T.x == a.st.T.x);
    REQUIRE(c.st.T.y == a.st.T.y);
    REQUIRE(c.st.T.z == a.st.T.z);
    REQUIRE(c.st.t == a.st.t);
    REQUIRE(c.st.L == a.st.L);
    REQUIRE(c.st.s == a.st.s);
    REQUIRE(c.S.n == a.S.n);
    REQUIRE(c.S.D.x == a.S.D.x);
    REQUIRE(c.S.D.y == a.S.D.y);
    REQUIRE(c.S.D.z == a.S.D.z);
    REQUIRE(c.hasNext == a.hasNext);
    if (a.hasNext) {
      // The step that ended the run, handed on whole (its stale fields too, when it failed).
      REQUIRE(c.next.valid == a.next.valid);
      REQUIRE(c.next.evaluations == a.next.evaluations);
      REQUIRE(c.next.errorRatio == a.next.errorRatio);
      REQUIRE(c.next.end.r.x == a.next.end.r.x);
      REQUIRE(c.next.end.r.y == a.next.end.r.y);
      REQUIRE(c.next.end.r.z == a.next.end.r.z);
      REQUIRE(c.next.end.T.x == a.next.end.T.x);
      REQUIRE(c.next.end.T.y == a.next.end.T.y);
      REQUIRE(c.next.end.T.z == a.next.end.T.z);
      REQUIRE(c.next.end.t == a.next.end.t);
      REQUIRE(c.next.end.L == a.next.end.L);
      REQUIRE(c.next.end.s == a.next.end.s);
      REQUIRE(c.next.endSample.n == a.next.endSample.n);
      REQUIRE(c.next.endSample.D.x == a.next.endSample.D.x);
      REQUIRE(c.next.endSample.D.y == a.next.endSample.D.y);
      REQUIRE(c.next.endSample.D.z == a.next.endSample.D.z);
      tally.invalid += !a.next.valid;
      tally.invalidBeforeEnd += !a.next.valid && a.next.evaluations == 2;
    }
    tally.steps += k;
    tally.early += k > 0 && k < a.run.maxSteps && a.hasNext;
  }
  return tally;
}
}  // namespace

TEST_CASE("vdb: runs in lanes end where advance() ends them, with its bits", "[vdb][lanes]") {
  // The grid's lanes (VdbMedium::runLanes) on their own, eight runs at a time, a lane refilled
  // as soon as its run ends, each run against advance() alone: the same steps, evaluations, end
  // state and stopping step (StepRun::next), bit for bit. (1) The Luneburg lens's grid, from
  // inside the lens, its edge and beyond (constant cells: the run ends before its first step),
  // with a box, an arc-length cap and a step cap that end some runs early. (2) A slab of two
  // voxels of n = 0.001 in n = 2, where tricubic interpolation dips below zero: steps into it
  // fail at a stage, as the scalar step fails.
  StepSpec spec;
  spec.region = 1;
  {
    VoxelizeOptions o;
    o.region = {{-0.6, -0.6, -0.6}, {0.6, 0.6, 0.6}};
    o.voxelSize = 0.05;
    o.background = 1.0;
    LuneburgMedium lens(Vec3(), 0.5);
    VdbMedium m(voxelize(lens, o), VdbInterpolation::Tricubic);
    if (!m.runLanes(spec)) {
      WARN("this CPU has no AVX-512F (or GRIN_SIMD turns it off): the grid offers no lanes");
      return;
    }
    std::uint64_t state = 99;
    auto uniform = [&state] {
      state = state * 6364136223846793005ull + 1442695040888963407ull;
      return double(state >> 11) * (1.0 / 9007199254740992.0);
    };
    std::vector<LaneRun> starts(300);
    for (int i = 0; i < int(starts.size()); ++i) {
      LaneRun& c = starts[i];
      const double rad = (i % 10 == 0 ? 0.75 : 0.48) * std::cbrt(uniform());
      const double th = std::acos(2 * uniform() - 1), ph = 2 * kPi * uniform();
      c.st.r = Vec3(rad * std::sin(th) * std::cos(ph), rad * std::sin(th) * std::sin(ph), rad * std::cos(th));
      if (i % 37 == 0) c.st.r = Vec3(3e9, 0, 0);  // beyond the grid's index range: the background
      REQUIRE(m.eval(c.st.r, c.S));
      const double a = std::acos(2 * uniform() - 1), b = 2 * kPi * uniform();
      c.st.T = Vec3(std::sin(a) * std::cos(b), std::sin(a) * std::sin(b), std::cos(a)) * c.S.n;
      c.run.dt = 0.002 + 0.03 * uniform();
      c.run.maxSteps = i % 5 == 0 ? 3 + i % 7 : 100000;
      c.run.box = i % 3 == 0 ? Box{{-0.3, -0.3, -0.3}, {0.3, 0.3, 0.3}} : Box{{-1, -1, -1}, {1, 1, 1}};
      c.run.sMax = i % 4 == 0 ? 0.2 : INFINITY;
    }
    const LaneRunTally t = compareLaneRuns(m, spec, starts);
    // The runs take many steps, and many end on a check (box, arc length, region) mid-run.
    CHECK(t.steps > 20 * int(starts.size()));
    CHECK(t.early > int(starts.size()) / 4);
  }
  {
    auto g = openvdb::FloatGrid::create(2.0f);
    g->setTransform(openvdb::math::Transform::createLinearTransform(0.05));
    auto acc = g->getAccessor();
    for (int i = 0; i <= 1; ++i)
      for (int j = -14; j <= 14; ++j)
        for (int k = -14; k <= 14; ++k) acc.setValue(openvdb::Coord(i, j, k), 0.001f);
    VdbMedium m(g, VdbInterpolation::Tricubic);
    std::uint64_t state = 7;
    auto uniform = [&state] {
      state = state * 6364136223846793005ull + 1442695040888963407ull;
      return double(state >> 11) * (1.0 / 9007199254740992.0);
    };
    std::vector<LaneRun> starts(200);
    for (LaneRun& c : starts) {
      // In the varying cells before the slab, heading into it.
      c.st.r = Vec3(-0.095 + 0.04 * uniform(), 0.5 * uniform() - 0.25, 0.5 * uniform() - 0.25);
      REQUIRE(m.eval(c.st.r, c.S));
      REQUIRE(c.S.n > 0);
      const Vec3 d = normalize(Vec3(1, 0.4 * uniform() - 0.2, 0.4 * uniform() - 0.2));
      c.st.T = d * c.S.n;
      c.run.dt = (0.03 + 0.05 * uniform()) / c.S.n;  // 0.6 to 1.6 voxels: into the slab at once
      c.run.maxSteps = 100000;
      c.run.box = Box{{-1, -1, -1}, {1, 1, 1}};
    }
    const LaneRunTally t = compareLaneRuns(m, spec, starts);
    // Many runs end on a step that met no valid index at one of its stages. (A step whose
    // stages hold and whose end point alone fails is too rare to reach here.)
    CHECK(t.invalid > int(starts.size()) / 10);
    CHECK(t.invalidBeforeEnd > int(starts.size()) / 10);
    CHECK(t.steps > int(starts.size()) / 2);
  }
}
