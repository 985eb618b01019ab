#include "grin/media/dense.h"

#include <openvdb/tools/Prune.h>

#include <cmath>
#include <sstream>

#include "grin/error.h"
#include "grin/media/vdb.h"

namespace grin {

DenseIndexBlock denseActiveBlock(const openvdb::FloatGrid& grid, const std::string& label,
                                 int pad, double maxVoxels) {
  const openvdb::math::Transform& xf = grid.transform();
  if (!xf.isLinear() || !xf.hasUniformScale())
    throw Error(label + ": the grid's transform must be linear with uniform voxels");
  openvdb::CoordBBox b = grid.evalActiveVoxelBoundingBox();
  if (b.empty()) b = openvdb::CoordBBox(openvdb::Coord(0), openvdb::Coord(0));
  b.expand(pad);
  const openvdb::Coord dim = b.dim();
  const double voxels = double(dim.x()) * dim.y() * dim.z();
  if (voxels > maxVoxels)
    throw Error(label + ": the grid's active box (" + std::to_string(dim.x()) + " x " +
                std::to_string(dim.y()) + " x " + std::to_string(dim.z()) +
                " voxels) is too large for a dense block");
  DenseIndexBlock out;
  out.dims = {dim.x(), dim.y(), dim.z()};
  const openvdb::Vec3d o = xf.indexToWorld(b.min());
  out.origin = Vec3(o[0], o[1], o[2]);
  out.spacing = xf.voxelSize()[0];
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

openvdb::FloatGrid::Ptr indexGridFromDense(const std::vector<double>& n, const std::array<int, 3>& dims,
                                           const Vec3& origin, double spacing,
                                           const DenseToGridOptions& o, const std::string& label) {
  openvdb::initialize();
  if (dims[0] < 1 || dims[1] < 1 || dims[2] < 1)
    throw Error(label + ": the block needs at least one point on every axis");
  if (n.size() != std::size_t(dims[0]) * dims[1] * dims[2])
    throw Error(label + ": " + std::to_string(n.size()) + " values for " + std::to_string(dims[0]) +
                " x " + std::to_string(dims[1]) + " x " + std::to_string(dims[2]) + " points");
  if (!(spacing > 0) || !std::isfinite(spacing)) throw Error(label + ": spacing must be a number > 0");
  if (!isFinite(origin)) throw Error(label + ": origin must be finite");
  if (!(o.tolerance >= 0)) throw Error(label + ": tolerance must be >= 0");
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
  auto grid = openvdb::FloatGrid::create(float(bg - ref));
  setReferenceIndex(*grid, ref);
  grid->setName(o.gridName);
  auto xf = openvdb::math::Transform::createLinearTransform(spacing);
  xf->postTranslate(openvdb::Vec3d(origin.x, origin.y, origin.z));
  grid->setTransform(xf);
  auto acc = grid->getAccessor();
  id = 0;
  for (int k = 0; k < dims[2]; ++k)
    for (int j = 0; j < dims[1]; ++j)
      for (int i = 0; i < dims[0]; ++i, ++id)
        if (std::fabs(n[id] - bg) > o.tolerance) acc.setValue(openvdb::Coord(i, j, k), float(n[id] - ref));
  openvdb::tools::prune(grid->tree(), float(o.tolerance));
  return grid;
}

}  // namespace grin
