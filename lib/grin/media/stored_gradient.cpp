#include "grin/media/stored_gradient.h"

#include <openvdb/io/File.h>
#include <openvdb/tools/Prune.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <climits>
#include <optional>

#include "grin/error.h"
#include "grin/file.h"
#include "grin/integrators.h"

namespace grin {

bool parseGradientStencil(const std::string& name, GradientStencil& out) {
  if (name == "central2") out = GradientStencil::Central2;
  else if (name == "central4") out = GradientStencil::Central4;
  else return false;
  return true;
}

const char* gradientStencilName(GradientStencil s) {
  return s == GradientStencil::Central4 ? "central4" : "central2";
}

openvdb::Vec3SGrid::Ptr gradientGrid(const openvdb::FloatGrid& n, GradientStencil stencil,
                                     const std::string& name) {
  const openvdb::math::Transform& xf = n.transform();
  checkAxisAlignedTransform(xf, "gradient: the index grid");
  const openvdb::Vec3d h = gridSpacing(xf);
  auto grad = openvdb::Vec3SGrid::create(openvdb::Vec3s(0, 0, 0));
  grad->setTransform(xf.copy());
  grad->setName(name);
  openvdb::CoordBBox b = n.evalActiveVoxelBoundingBox();
  if (b.empty()) return grad;
  const int reach = stencil == GradientStencil::Central4 ? 2 : 1;
  b.expand(reach);
  auto nacc = n.getConstAccessor();
  auto gacc = grad->getAccessor();
  // Differences of the stored values are differences of n (the reference cancels), in double.
  auto v = [&](int i, int j, int k) { return double(nacc.getValue(openvdb::Coord(i, j, k))); };
  for (int k = b.min().z(); k <= b.max().z(); ++k)
    for (int j = b.min().y(); j <= b.max().y(); ++j)
      for (int i = b.min().x(); i <= b.max().x(); ++i) {
        double g[3];
        const int off[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
        for (int a = 0; a < 3; ++a) {
          const int di = off[a][0], dj = off[a][1], dk = off[a][2];
          const double p1 = v(i + di, j + dj, k + dk), m1 = v(i - di, j - dj, k - dk);
          if (stencil == GradientStencil::Central2) {
            g[a] = (p1 - m1) / (2 * h[a]);
          } else {
            const double p2 = v(i + 2 * di, j + 2 * dj, k + 2 * dk), m2 = v(i - 2 * di, j - 2 * dj, k - 2 * dk);
            g[a] = (m2 - 8 * m1 + 8 * p1 - p2) / (12 * h[a]);
          }
        }
        if (g[0] != 0 || g[1] != 0 || g[2] != 0)
          gacc.setValue(openvdb::Coord(i, j, k), openvdb::Vec3s(float(g[0]), float(g[1]), float(g[2])));
      }
  openvdb::tools::prune(grad->tree());
  return grad;
}

openvdb::Vec3SGrid::Ptr readGradientGrid(const std::string& path, const std::string& gridName) {
  openvdb::initialize();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw Error(path + ": cannot open the .vdb file: no such file");
  openvdb::GridBase::Ptr base;
  std::string names;
  try {
    openvdb::io::File file(path);
    file.open(false);
    for (auto it = file.beginName(); it != file.endName(); ++it)
      names += (names.empty() ? "\"" : ", \"") + it.gridName() + "\"";
    if (file.hasGrid(gridName)) base = file.readGrid(gridName);
    file.close();
  } catch (const std::exception& e) {
    throw Error(path + ": cannot read the .vdb file (" + e.what() + ")");
  }
  if (!base) throw Error(path + ": no gradient grid named \"" + gridName + "\" (grids in the file: " + names + ")");
  auto grid = openvdb::gridPtrCast<openvdb::Vec3SGrid>(base);
  if (!grid) throw Error(path + ": grid \"" + gridName + "\" is a " + base->valueType() + " grid, not a Vec3 (vec3s) grid");
  for (auto it = grid->cbeginValueAll(); it; ++it) {
    const openvdb::Vec3s g = *it;
    if (!std::isfinite(g[0]) || !std::isfinite(g[1]) || !std::isfinite(g[2]))
      throw Error(path + ": grid \"" + gridName + "\" holds a value that is not finite");
  }
  return grid;
}

void writeVdbGrids(const std::vector<openvdb::GridBase::ConstPtr>& grids, const std::string& path) {
  openvdb::initialize();
  writeAtomically(path, "the .vdb file", [&](const std::string& tmp) {
    try {
      openvdb::io::File file(tmp);
      openvdb::GridCPtrVec v(grids.begin(), grids.end());
      file.write(v);
      file.close();
    } catch (const std::exception& e) {
      throw Error(path + ": cannot write the .vdb file (" + e.what() + ")");
    }
    return true;
  });
}

namespace {

std::atomic<std::uint64_t> gNextId{1};

/// One accessor per thread and medium (an accessor is not thread-safe; creating one is slow).
struct GradientAccessor {
  std::uint64_t id = 0;
  std::optional<openvdb::Vec3SGrid::ConstAccessor> acc;
};
thread_local GradientAccessor tAccessor;

/// The stencil of the cell a thread read last (medium id, cell i0, j0, k0): its 8 (trilinear) or
/// 64 (tricubic) gradient vectors, read once per cell and shared by the evaluations in it (the
/// stages of a step, the next steps). A plain struct: the thread_local needs no guard.
struct GradientCell {
  std::uint64_t id = 0;
  int i0 = INT_MIN, j0 = INT_MIN, k0 = INT_MIN;
  float v[64][3];  ///< index (c * 4 + b) * 4 + a for offsets (a, b, c); trilinear (c * 2 + b) * 2 + a
};
thread_local GradientCell tCell;

/// Catmull-Rom weights at fraction f for offsets -1, 0, 1, 2.
inline void catmullRom(double f, double w[4]) {
  const double f2 = f * f, f3 = f2 * f;
  w[0] = 0.5 * (-f3 + 2 * f2 - f);
  w[1] = 0.5 * (3 * f3 - 5 * f2 + 2);
  w[2] = 0.5 * (-3 * f3 + 4 * f2 + f);
  w[3] = 0.5 * (f3 - f2);
}

}  // namespace

StoredGradientMedium::StoredGradientMedium(std::shared_ptr<const VdbMedium> n, openvdb::Vec3SGrid::ConstPtr grad,
                                           const std::string& label)
    : mN(std::move(n)), mGrad(std::move(grad)), mId(gNextId.fetch_add(1)) {
  if (!mN || !mGrad) throw Error(label + ": no grid");
  const auto& a = mN->grid().transform();
  const auto& b = mGrad->transform();
  if (!(a == b))
    throw Error(label + ": the gradient grid's transform (voxel size and origin) must be the index grid's");
  const openvdb::Vec3d o = a.indexToWorld(openvdb::Vec3d(0, 0, 0));
  mOrigin = Vec3(o[0], o[1], o[2]);
  const openvdb::Vec3d h = gridSpacing(a);
  mInvH = Vec3(1.0 / h[0], 1.0 / h[1], 1.0 / h[2]);
}

StoredGradientMedium::~StoredGradientMedium() = default;

Vec3 StoredGradientMedium::gradient(const Vec3& r) const {
  const Vec3 p = timesEach(r - mOrigin, mInvH);
  const int i0 = int(std::floor(p.x)), j0 = int(std::floor(p.y)), k0 = int(std::floor(p.z));
  const double fx = p.x - i0, fy = p.y - j0, fz = p.z - k0;
  const bool cubic = mN->interpolation() == VdbInterpolation::Tricubic;
  GradientCell& cell = tCell;
  if (cell.id != mId || cell.i0 != i0 || cell.j0 != j0 || cell.k0 != k0) {
    GradientAccessor& t = tAccessor;
    if (t.id != mId) {
      t.acc.emplace(mGrad->getConstAccessor());
      t.id = mId;
    }
    const auto& acc = *t.acc;
    const int m = cubic ? 4 : 2, o = cubic ? -1 : 0;
    for (int c = 0; c < m; ++c)
      for (int b = 0; b < m; ++b)
        for (int a = 0; a < m; ++a) {
          const openvdb::Vec3s v = acc.getValue(openvdb::Coord(i0 + o + a, j0 + o + b, k0 + o + c));
          float* dst = cell.v[(c * m + b) * m + a];
          dst[0] = v[0];
          dst[1] = v[1];
          dst[2] = v[2];
        }
    cell.id = mId;
    cell.i0 = i0;
    cell.j0 = j0;
    cell.k0 = k0;
  }
  double g[3] = {0, 0, 0};
  if (!cubic) {
    for (int c = 0; c < 2; ++c)
      for (int b = 0; b < 2; ++b)
        for (int a = 0; a < 2; ++a) {
          const double w = (a ? fx : 1 - fx) * (b ? fy : 1 - fy) * (c ? fz : 1 - fz);
          const float* v = cell.v[(c * 2 + b) * 2 + a];
          g[0] += w * v[0];
          g[1] += w * v[1];
          g[2] += w * v[2];
        }
  } else {
    double wx[4], wy[4], wz[4];
    catmullRom(fx, wx);
    catmullRom(fy, wy);
    catmullRom(fz, wz);
    for (int c = 0; c < 4; ++c)
      for (int b = 0; b < 4; ++b) {
        const double wbc = wy[b] * wz[c];
        for (int a = 0; a < 4; ++a) {
          const double w = wx[a] * wbc;
          const float* v = cell.v[(c * 4 + b) * 4 + a];
          g[0] += w * v[0];
          g[1] += w * v[1];
          g[2] += w * v[2];
        }
      }
  }
  return Vec3(g[0], g[1], g[2]);
}

bool StoredGradientMedium::eval(const Vec3& r, IndexSample& out) const {
  if (!mN->eval(r, out)) return false;
  out.setGradient(gradient(r));
  return true;
}

bool StoredGradientMedium::sample(const Vec3& r, double, IndexSample& out) const { return eval(r, out); }

StepResult StoredGradientMedium::transfer(const RayState& s0, const IndexSample& S0, double dt,
                                          const StepSpec& spec) const {
  auto f = [this](const Vec3& r, IndexSample& S) { return eval(r, S); };
  return stepWith(f, s0, S0, dt, spec);
}

std::size_t StoredGradientMedium::memoryBytes() const {
  return sizeof(*this) + mN->memoryBytes() + std::size_t(mGrad->memUsage());
}

}  // namespace grin
