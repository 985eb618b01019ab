/// @file volume.h
/// @brief Index grids to and from VTK image data (.vti), for flow-simulation input and for
/// looking at grids in ParaView. lib/ knows nothing of VTK: the conversions live here.
#pragma once

#include <openvdb/openvdb.h>
#include <vtkImageData.h>
#include <vtkSmartPointer.h>

#include <string>

#include "grin/media/dense.h"

namespace grin::vtk {

struct VtiToIndexOptions {
  std::string array = "density";  ///< point-data array holding the density rho
  double K = 0;                   ///< Gladstone-Dale constant: n = 1 + K rho (units of 1/rho)
  double background = -1;         ///< index outside the image; < 0: n at the image's first point
  double tolerance = 1e-7;        ///< |n - background| <= tolerance: not stored
  double relativeTolerance = grin::kRelativeTolerance;  ///< and at most this of the largest |n - bg|
  grin::GridEdge edge = grin::GridEdge::Linear;  ///< what the stencil reads beyond the image's faces
  std::string* warning = nullptr;  ///< receives grin::pruneWarning() when given
  /// Store n - reference in the grid (vdb.h, weak fields): < 0 the background (the default,
  /// which keeps a weak perturbation's seven digits), 0 n itself, > 0 that value.
  double reference = -1;
  std::string gridName = "n";
};

/// Reads a .vti and makes an index grid through Gladstone-Dale, n = 1 + K rho, one voxel per
/// image point, the grid's transform the image's origin and (uniform) spacing, by
/// grin::indexGridFromDense (the same grid as a Python block of those values). Throws
/// grin::Error naming the file and the array on a missing file, a missing or multi-component
/// array, non-uniform spacing, a direction matrix other than the identity (grids are axis-aligned),
/// a spacing or origin a grid cannot represent, or an index that is not finite and > 0.
openvdb::FloatGrid::Ptr vtiToIndexGrid(const std::string& path, const VtiToIndexOptions& options);

/// The grid's index over its active bounding box (padded by 2 voxels, the smooth kernel's reach)
/// as image data with point array "n" (float; double for a deviation grid, and then also
/// "dn", the stored deviation from the reference, in float): image point (i, j, k) is voxel b.min() + (i, j, k), the
/// origin the world position of b.min(), the spacing the voxel size. Throws grin::Error
/// (prefixed by `label`) on a non-uniform or non-linear transform or a box too large to be dense.
vtkSmartPointer<vtkImageData> indexGridToImageData(const openvdb::FloatGrid& grid,
                                                   const std::string& label = "grid");

/// Writes indexGridToImageData(grid) as a .vti. Throws grin::Error.
void indexGridToVti(const openvdb::FloatGrid& grid, const std::string& path);

}  // namespace grin::vtk
