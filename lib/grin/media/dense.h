/// @file dense.h
/// @brief An index grid's values as a dense block (for image data, numpy, ParaView).
#pragma once

#include <openvdb/openvdb.h>

#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "grin/vec3.h"

namespace grin {

/// Stored values of a FloatGrid on the voxels of a box, x fastest then y then z. Point (i, j, k) of the
/// block is voxel box.min() + (i, j, k), at world position origin + spacing * (i, j, k).
struct DenseIndexBlock {
  std::array<int, 3> dims{0, 0, 0};
  Vec3 origin;
  double spacing = 1;
  double background = 1;   ///< n outside the grid (the reference included)
  double reference = 0;    ///< n = reference + value (vdb.h: deviation grids); 0: values are n
  std::uint64_t activeVoxels = 0;
  std::vector<float> values;
};

/// The grid over its active bounding box padded by `pad` voxels (2: the tricubic kernel's reach;
/// an empty grid gives the block around voxel 0). Throws grin::Error prefixed by `label` on a
/// non-linear or non-uniform transform or a box of more than `maxVoxels` voxels.
DenseIndexBlock denseActiveBlock(const openvdb::FloatGrid& grid, const std::string& label,
                                 int pad = 2, double maxVoxels = 2e9);

}  // namespace grin

namespace grin {

struct DenseToGridOptions {
  double background = NAN;  ///< index outside the block; NaN: n at point (0, 0, 0)
  double tolerance = 1e-7;  ///< |n - background| <= tolerance: not stored
  double reference = NAN;   ///< store n - reference (vdb.h, weak fields); NaN: the background; 0: n
  std::string gridName = "n";
};

/// An index grid from a dense block of n: n[(k * ny + j) * nx + i] is voxel (i, j, k) at world
/// position origin + spacing * (i, j, k). The same arithmetic as `grin convert` of a .vti
/// (grin_vtk/volume.h), so equal values give equal grids, bit for bit. Throws grin::Error
/// prefixed by `label` on a wrong size, a spacing that is not > 0, or an n that is not finite
/// and > 0 (naming the point).
openvdb::FloatGrid::Ptr indexGridFromDense(const std::vector<double>& n, const std::array<int, 3>& dims,
                                           const Vec3& origin, double spacing,
                                           const DenseToGridOptions& options,
                                           const std::string& label = "array");

}  // namespace grin
