#include "grin/media/dense.h"

#include "grin/error.h"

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
  out.background = grid.background();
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
