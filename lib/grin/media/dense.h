/// @file dense.h
/// @brief An index grid's values as a dense block (for image data, numpy, ParaView).
#pragma once

#include <openvdb/openvdb.h>

#include <array>
#include <string>
#include <vector>

#include "grin/vec3.h"

namespace grin {

/// Values of a FloatGrid on the voxels of a box, x fastest then y then z. Point (i, j, k) of the
/// block is voxel box.min() + (i, j, k), at world position origin + spacing * (i, j, k).
struct DenseIndexBlock {
  std::array<int, 3> dims{0, 0, 0};
  Vec3 origin;
  double spacing = 1;
  double background = 1;
  std::uint64_t activeVoxels = 0;
  std::vector<float> values;
};

/// The grid over its active bounding box padded by `pad` voxels (2: the tricubic kernel's reach;
/// an empty grid gives the block around voxel 0). Throws grin::Error prefixed by `label` on a
/// non-linear or non-uniform transform or a box of more than `maxVoxels` voxels.
DenseIndexBlock denseActiveBlock(const openvdb::FloatGrid& grid, const std::string& label,
                                 int pad = 2, double maxVoxels = 2e9);

}  // namespace grin
