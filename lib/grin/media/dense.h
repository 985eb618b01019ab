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

/// The product axis by axis (a.x b.x, a.y b.y, a.z b.z): a world vector in a grid's index units
/// (b the inverse spacings), or an index one in world units.
constexpr Vec3 timesEach(const Vec3& a, const Vec3& b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }

/// Stored values of a FloatGrid on the voxels of a box, x fastest then y then z. Point (i, j, k) of the
/// block is voxel box.min() + (i, j, k), at world position origin + (i dx, j dy, k dz).
struct DenseIndexBlock {
  std::array<int, 3> dims{0, 0, 0};
  Vec3 origin;
  Vec3 spacing{1, 1, 1};   ///< (dx, dy, dz)
  double background = 1;   ///< n outside the grid (the reference included)
  double reference = 0;    ///< n = reference + value (vdb.h: deviation grids); 0: values are n
  std::uint64_t activeVoxels = 0;
  std::vector<float> values;
};

/// The grid over its active bounding box padded by `pad` voxels (2: the tricubic kernel's reach;
/// an empty grid gives the block around voxel 0). Throws grin::Error prefixed by `label` on a
/// transform that is not a scale and a translation, or a box of more than `maxVoxels` voxels.
DenseIndexBlock denseActiveBlock(const openvdb::FloatGrid& grid, const std::string& label,
                                 int pad = 2, double maxVoxels = 2e9);

}  // namespace grin

namespace grin {

/// What the interpolation stencil reads beyond a data block's faces (docs/vdb.md, "Faces of a
/// data block"). The tricubic kernel at a point of the block's last cell reads one voxel past
/// the face; with `Background` that voxel holds the background, so n bends toward it inside the
/// block. `Linear` and `Clamp` store one more layer of voxels around the block: the last two
/// values continued linearly (a linear field stays linear up to the faces) or the edge value
/// repeated. Beyond that layer the grid holds the background.
enum class GridEdge { Linear, Clamp, Background };
const char* gridEdgeName(GridEdge);
/// Parses "linear" | "clamp" | "background"; false on an unknown name.
bool parseGridEdge(const std::string& name, GridEdge& out);

/// The tolerance below which a voxel is not stored: `tolerance`, but at most `relative` times
/// the field's largest deviation from the background `range` (so that the step pruning leaves
/// at the field's edge stays small beside the field itself).
double pruneTolerance(double tolerance, double relative, double range);
/// The relative tolerance that grids are built with unless told otherwise.
inline constexpr double kRelativeTolerance = 1e-4;
/// Pruning at tolerance t puts a step of up to t into n at the edge of the stored voxels; a
/// step above this fraction of the field's range deflects rays near that edge visibly
/// (several times the fraction, in a flow image), and the builders warn.
inline constexpr double kPruneStepWarning = 1e-3;
/// The warning (empty when there is none) for pruning a field of `range` at `tolerance`.
std::string pruneWarning(double tolerance, double range, const std::string& label);

/// Refuses a placement OpenVDB cannot represent: a spacing (dx, dy, dz) not finite and > 0 or
/// too small for its transforms (their determinant, dx dy dz, must exceed 3e-15: cubic voxels
/// below 1.45e-5), an origin not finite or so far out that a voxel's position loses its
/// spacing, or voxel coordinates beyond what a grid indexes (`first` .. `first + dims - 1`,
/// within +-2^30).
void checkGridPlacement(const Vec3& origin, const Vec3& spacing, const std::array<int, 3>& first,
                        const std::array<int, 3>& dims, const std::string& label,
                        const std::string& spacingName = "spacing", const std::string& originName = "origin");

struct DenseToGridOptions {
  double background = NAN;  ///< index outside the block; NaN: n at point (0, 0, 0)
  double tolerance = 1e-7;  ///< |n - background| <= this (see pruneTolerance): not stored
  double relativeTolerance = kRelativeTolerance;  ///< and at most this of the largest |n - background|
  double reference = NAN;   ///< store n - reference (vdb.h, weak fields); NaN: the background; 0: n
  GridEdge edge = GridEdge::Linear;  ///< what the stencil reads beyond the block's faces
  std::array<int, 3> first{0, 0, 0};  ///< grid index of point (0, 0, 0)
  std::string gridName = "n";
  std::string* warning = nullptr;  ///< receives pruneWarning() when given
};

/// An index grid from a dense block of n: n[(k * ny + j) * nx + i] is voxel first + (i, j, k) at
/// world position origin + spacing * (first + (i, j, k)), axis by axis (spacing (dx, dy, dz);
/// the grid's transform is a uniform scale when the three are equal, so cubic grids are those
/// of a single spacing), with the layer that options.edge asks for around it. The same arithmetic as `grin convert` of a .vti
/// (grin_vtk/volume.h), so equal values give equal grids, bit for bit. Throws grin::Error
/// prefixed by `label` on a wrong size, a placement checkGridPlacement refuses, or an n that is
/// not finite and > 0 (naming the point).
openvdb::FloatGrid::Ptr indexGridFromDense(const std::vector<double>& n, const std::array<int, 3>& dims,
                                           const Vec3& origin, const Vec3& spacing,
                                           const DenseToGridOptions& options,
                                           const std::string& label = "array");
/// The same with cubic voxels of edge `spacing`.
inline openvdb::FloatGrid::Ptr indexGridFromDense(const std::vector<double>& n, const std::array<int, 3>& dims,
                                                  const Vec3& origin, double spacing,
                                                  const DenseToGridOptions& options,
                                                  const std::string& label = "array") {
  return indexGridFromDense(n, dims, origin, Vec3(spacing, spacing, spacing), options, label);
}
/// A block's spacing given per axis (an image's), the y and z spacings within 1e-9 of dx taken
/// as dx: one spacing, cubic voxels, as a grid's transform gives them back (gridSpacing).
inline Vec3 blockSpacing(double dx, double dy, double dz) {
  return {dx, std::fabs(dy - dx) <= 1e-9 * dx ? dx : dy, std::fabs(dz - dx) <= 1e-9 * dx ? dx : dz};
}
/// The transform of a grid of voxels (dx, dy, dz) whose index (0, 0, 0) lies at `origin`: a
/// uniform scale when the three are equal, else a scale per axis.
openvdb::math::Transform::Ptr gridTransform(const Vec3& spacing, const Vec3& origin);

}  // namespace grin
