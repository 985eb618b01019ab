/// @file voxelize.h
/// @brief Builds a sparse index grid from a medium (or any index function) over a region.
///
/// Only what the scene needs is modelled: a voxel is active, and stored, only where its index
/// differs from the background by more than the tolerance; leaves holding no such voxel are
/// never allocated, and leaves whose values agree to the tolerance are pruned to tiles. So a
/// medium that equals the background everywhere gives an empty tree (no nodes at all).
#pragma once

#include <openvdb/openvdb.h>

#include <functional>
#include <string>

#include "grin/medium.h"

namespace grin {

struct VoxelizeOptions {
  Box region;                 ///< world box; voxels whose centres lie in it are sampled
  double voxelSize = 0.01;    ///< world units; index (0,0,0) sits at the world origin
  /// Box voxels (dx, dy, dz), voxel (i, j, k) at (i dx, j dy, k dz) (docs/vdb.md, "Box voxels");
  /// (0, 0, 0), the default: voxelSize on every axis.
  Vec3 voxelSizes{0, 0, 0};
  double background = 1.0;    ///< index of the surrounding medium (the grid's background)
  double tolerance = 1e-7;    ///< |n - background| <= tolerance: not stored
  /// ... nor at most this times the largest |n - background| of the region (grin::pruneTolerance)
  double relativeTolerance = 1e-4;
  /// Voxels sampled beyond the region on every side: the interpolation stencil at a point of the
  /// region reads up to 2 voxels out (tricubic), so a margin of 2 gives the medium's own values
  /// everywhere inside the region. Where the medium has no index in the margin, the value at the
  /// nearest point of the region is stored.
  int margin = 0;
  std::string* warning = nullptr;  ///< receives grin::pruneWarning() when given
  double minIndex = 0.0;      ///< n is clamped below at this (e.g. a fiber's cladding index)
  /// Store n - reference (in float) with the reference as grid metadata (vdb.h, weak fields);
  /// 0: store n itself. NaN: the background.
  double reference = 0.0;
  std::string gridName = "n";
};

/// `index(r, n)` returns false where no valid index exists (an error). Throws grin::Error.
openvdb::FloatGrid::Ptr voxelize(const std::function<bool(const Vec3&, double&)>& index,
                                 const VoxelizeOptions& options);
openvdb::FloatGrid::Ptr voxelize(const Medium& medium, const VoxelizeOptions& options,
                                 double wavelength = 550.0);

}  // namespace grin
