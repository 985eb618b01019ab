#include "grin/media/dense.h"

#include <openvdb/tools/Prune.h>

#include <climits>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <functional>
#include <sstream>

#include "grin/error.h"
#include "grin/media/vdb.h"

namespace grin {

DenseIndexBlock denseActiveBlock(const openvdb::FloatGrid& grid, const std::string& label,
                                 int pad, double maxVoxels) {
  const openvdb::math::Transform& xf = grid.transform();
  checkAxisAlignedTransform(xf, label);
  openvdb::CoordBBox b = grid.evalActiveVoxelBoundingBox();
  if (b.empty()) b = openvdb::CoordBBox(openvdb::Coord(0), openvdb::Coord(0));
  // The box's size in 64 bits: voxels far apart (+-2e9) overflow OpenVDB's int Coord.
  std::int64_t lo[3], hi[3], dimL[3];
  for (int a = 0; a < 3; ++a) {
    lo[a] = std::int64_t(b.min()[a]) - pad;
    hi[a] = std::int64_t(b.max()[a]) + pad;
    dimL[a] = hi[a] - lo[a] + 1;
  }
  const double voxels = double(dimL[0]) * double(dimL[1]) * double(dimL[2]);
  if (voxels > maxVoxels || lo[0] < INT_MIN || lo[1] < INT_MIN || lo[2] < INT_MIN || hi[0] > INT_MAX ||
      hi[1] > INT_MAX || hi[2] > INT_MAX) {
    std::ostringstream s;
    s << label << ": the grid's active box (" << dimL[0] << " x " << dimL[1] << " x " << dimL[2]
      << " voxels, from voxel (" << b.min().x() << ", " << b.min().y() << ", " << b.min().z() << ") to ("
      << b.max().x() << ", " << b.max().y() << ", " << b.max().z() << ")) is too large for a dense block "
      << "(at most " << maxVoxels << " voxels)";
    throw Error(s.str());
  }
  b = openvdb::CoordBBox(openvdb::Coord(int(lo[0]), int(lo[1]), int(lo[2])),
                         openvdb::Coord(int(hi[0]), int(hi[1]), int(hi[2])));
  const openvdb::Coord dim{int(dimL[0]), int(dimL[1]), int(dimL[2])};
  DenseIndexBlock out;
  out.dims = {dim.x(), dim.y(), dim.z()};
  const openvdb::Vec3d o = xf.indexToWorld(b.min());
  out.origin = Vec3(o[0], o[1], o[2]);
  const openvdb::Vec3d h = gridSpacing(xf);
  out.spacing = Vec3(h[0], h[1], h[2]);
  out.reference = referenceIndex(grid);
  out.background = out.reference + grid.background();
  out.activeVoxels = grid.activeVoxelCount();
  out.values.resize(static_cast<std::size_t>(voxels));
  auto acc = grid.getConstAccessor();
  std::size_t id = 0;
  for (int k = b.min().z(); k <= b.max().z(); ++k)
    for (int j = b.min().y(); j <= b.max().y(); ++j)
      for (int i = b.min().x(); i <= b.max().x(); ++i)
        out.values[id++] = acc.getValue(openvdb::Coord(i, j, k));
  return out;
}

}  // namespace grin

namespace grin {

const char* gridEdgeName(GridEdge e) {
  return e == GridEdge::Linear ? "linear" : e == GridEdge::Clamp ? "clamp" : "background";
}

bool parseGridEdge(const std::string& name, GridEdge& out) {
  if (name == "linear") { out = GridEdge::Linear; return true; }
  if (name == "clamp") { out = GridEdge::Clamp; return true; }
  if (name == "background") { out = GridEdge::Background; return true; }
  return false;
}

double pruneTolerance(double tolerance, double relative, double range) {
  const double r = relative * range;
  return r > 0 && r < tolerance ? r : tolerance;
}

std::string pruneWarning(double tolerance, double range, const std::string& label) {
  if (!(range > 0) || !(tolerance > kPruneStepWarning * range)) return {};
  std::ostringstream s;
  s << label << ": pruning at tolerance " << tolerance << " leaves a step of up to that size in n "
    << "where the stored voxels end, " << 100 * tolerance / range << "% of the field's largest "
    << "deviation from the background (" << range << "); rays near that edge are deflected by it. "
    << "A smaller tolerance (or relative tolerance) stores the field's tail.";
  return s.str();
}

void checkGridPlacement(const Vec3& origin, const Vec3& spacing, const std::array<int, 3>& first,
                        const std::array<int, 3>& dims, const std::string& label,
                        const std::string& spacingName, const std::string& originName) {
  const bool cubic = spacing.y == spacing.x && spacing.z == spacing.x;
  auto spacingText = [&] {
    std::ostringstream s;
    if (cubic) s << spacing.x;
    else s << "(" << spacing.x << ", " << spacing.y << ", " << spacing.z << ")";
    return s.str();
  };
  for (int a = 0; a < 3; ++a)
    if (!std::isfinite(spacing[a]) || !(spacing[a] > 0)) {
      std::ostringstream s;
      s << label << ": " << spacingName << " " << spacingText() << " must be "
        << (cubic ? "a finite number > 0" : "finite and > 0 on every axis");
      throw Error(s.str());
    }
  // OpenVDB's scale maps refuse a determinant below 3 * 1e-15 ("Non-zero scale values required").
  const double minSpacing = std::cbrt(3e-15) * (1 + 1e-12);
  if (cubic ? spacing.x < minSpacing : spacing.x * spacing.y * spacing.z < minSpacing * minSpacing * minSpacing) {
    std::ostringstream s;
    s << label << ": " << spacingName << " " << spacingText() << " is below the smallest voxel a grid's "
      << "transform represents (" << minSpacing << " scene units"
      << (cubic ? "" : " for cubic voxels; dx dy dz must exceed its cube") << "); give the block in larger units";
    throw Error(s.str());
  }
  const double o[3] = {origin.x, origin.y, origin.z};
  for (int a = 0; a < 3; ++a) {
    // Beyond 2^52 spacings from 0 a double no longer tells neighbouring voxels apart.
    if (!std::isfinite(o[a]) || std::fabs(o[a]) > 0x1p52 * spacing[a]) {
      std::ostringstream s;
      s << label << ": " << originName << " " << o[a] << " (axis " << "xyz"[a] << ") must be finite and "
        << "within 2^52 voxels of 0 (" << 0x1p52 * spacing[a] << " at " << spacingName << " "
        << spacingText() << ")";
      throw Error(s.str());
    }
    const double lo = double(first[a]), hi = double(first[a]) + double(dims[a]) - 1;
    if (lo < -0x1p30 || hi > 0x1p30) {
      std::ostringstream s;
      s << label << ": voxel index " << (lo < -0x1p30 ? lo : hi) << " (axis " << "xyz"[a]
        << ") is beyond the +-2^30 that a grid indexes";
      throw Error(s.str());
    }
  }
}

openvdb::math::Transform::Ptr gridTransform(const Vec3& spacing, const Vec3& origin) {
  openvdb::math::Transform::Ptr xf;
  if (spacing.y == spacing.x && spacing.z == spacing.x) {
    xf = openvdb::math::Transform::createLinearTransform(spacing.x);
  } else {
    xf = std::make_shared<openvdb::math::Transform>(
        std::make_shared<openvdb::math::ScaleMap>(openvdb::Vec3d(spacing.x, spacing.y, spacing.z)));
  }
  xf->postTranslate(openvdb::Vec3d(origin.x, origin.y, origin.z));
  return xf;
}

openvdb::FloatGrid::Ptr indexGridFromDense(const std::vector<double>& n, const std::array<int, 3>& dims,
                                           const Vec3& origin, const Vec3& spacing,
                                           const DenseToGridOptions& o, const std::string& label) {
  openvdb::initialize();
  if (dims[0] < 1 || dims[1] < 1 || dims[2] < 1)
    throw Error(label + ": the block needs at least one point on every axis");
  if (n.size() != std::size_t(dims[0]) * dims[1] * dims[2])
    throw Error(label + ": " + std::to_string(n.size()) + " values for " + std::to_string(dims[0]) +
                " x " + std::to_string(dims[1]) + " x " + std::to_string(dims[2]) + " points");
  checkGridPlacement(origin, spacing, o.first, dims, label);
  if (!(o.tolerance >= 0)) throw Error(label + ": tolerance must be a number >= 0");
  if (!(o.relativeTolerance >= 0)) throw Error(label + ": relative tolerance must be a number >= 0");
  std::size_t id = 0;
  for (int k = 0; k < dims[2]; ++k)
    for (int j = 0; j < dims[1]; ++j)
      for (int i = 0; i < dims[0]; ++i, ++id)
        if (!std::isfinite(n[id]) || !(n[id] > 0)) {
          std::ostringstream s;
          s << label << ": n = " << n[id] << " at point (i, j, k) = (" << i << ", " << j << ", " << k
            << ") is not a valid refractive index (finite, > 0)";
          throw Error(s.str());
        }
  const double bg = std::isnan(o.background) ? n[0] : o.background;
  if (!(bg > 0) || !std::isfinite(bg)) throw Error(label + ": background index must be finite and > 0");
  const double ref = std::isnan(o.reference) ? bg : o.reference;
  if (!(ref >= 0) || !std::isfinite(ref)) throw Error(label + ": reference index must be finite and >= 0");
  // The grid stores n - reference in float: beyond float's range it would hold inf.
  auto fits = [&](double v) { return std::fabs(v - ref) <= double(FLT_MAX); };
  if (!fits(bg)) {
    std::ostringstream s;
    s << label << ": background index " << bg << " minus the reference " << ref
      << " does not fit the grid's float storage (at most " << FLT_MAX << ")";
    throw Error(s.str());
  }
  double range = 0;
  id = 0;
  for (int k = 0; k < dims[2]; ++k)
    for (int j = 0; j < dims[1]; ++j)
      for (int i = 0; i < dims[0]; ++i, ++id) {
        if (!fits(n[id])) {
          std::ostringstream s;
          s << label << ": n = " << n[id] << " at point (i, j, k) = (" << i << ", " << j << ", " << k
            << ") minus the reference " << ref << " does not fit the grid's float storage (at most "
            << FLT_MAX << ")";
          throw Error(s.str());
        }
        range = std::fmax(range, std::fabs(n[id] - bg));
      }
  const double tol = pruneTolerance(o.tolerance, o.relativeTolerance, range);
  if (o.warning) *o.warning = pruneWarning(tol, range, label);

  auto grid = openvdb::FloatGrid::create(float(bg - ref));
  setReferenceIndex(*grid, ref);
  grid->setName(o.gridName);
  grid->setTransform(gridTransform(spacing, origin));
  auto acc = grid->getAccessor();
  const int nx = dims[0], ny = dims[1], nz = dims[2];
  auto at = [&](int i, int j, int k) { return n[(std::size_t(k) * ny + j) * nx + i]; };
  // One voxel past each face, axis by axis (x, then y over the x-extended rows, then z), so that
  // corners continue a linear field too. An extrapolated index that would not be > 0 repeats the
  // edge value instead.
  const bool linear = o.edge == GridEdge::Linear;
  auto cont = [&](double edge, double inner) {
    const double v = linear ? 2 * edge - inner : edge;
    return v > 0 && std::isfinite(v) && fits(v) ? v : edge;
  };
  const int d[3] = {nx, ny, nz};
  std::function<double(int, int, int)> value = [&](int i, int j, int k) -> double {
    const int c[3] = {i, j, k};
    for (int a = 2; a >= 0; --a) {
      if (c[a] >= 0 && c[a] < d[a]) continue;
      int e[3] = {i, j, k}, f[3] = {i, j, k};
      e[a] = c[a] < 0 ? 0 : d[a] - 1;
      f[a] = d[a] < 2 ? e[a] : (c[a] < 0 ? 1 : d[a] - 2);
      return cont(value(e[0], e[1], e[2]), value(f[0], f[1], f[2]));
    }
    return at(i, j, k);
  };
  auto store = [&](int i, int j, int k, double v) {
    if (std::fabs(v - bg) > tol)
      acc.setValue(openvdb::Coord(o.first[0] + i, o.first[1] + j, o.first[2] + k), float(v - ref));
  };
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) store(i, j, k, at(i, j, k));
  if (o.edge != GridEdge::Background) {
    for (int k = -1; k <= nz; ++k)
      for (int j = -1; j <= ny; ++j)
        for (int i = -1; i <= nx; ++i) {
          const bool inside = i >= 0 && i < nx && j >= 0 && j < ny && k >= 0 && k < nz;
          if (inside) {
            i = nx - 1;  // the next one is the layer's
            continue;
          }
          store(i, j, k, value(i, j, k));
        }
  }
  openvdb::tools::prune(grid->tree(), float(tol));
  return grid;
}

}  // namespace grin
