/// @file clearance.h
/// @brief How far the surfaces are: the Chebyshev distance, in mask cells, from every cell of a
/// box to the nearest cell that a surface touches (Geometry::mayHit), built once.
///
/// The tracer's fast path asks it for a box around the ray that holds no surface, and lets a run
/// of plain steps go on inside it: a surface costs nothing until the ray can reach it.
#pragma once

#include <cstdint>
#include <vector>

#include "grin/vec3.h"

namespace grin {

class Geometry;

class Clearance {
 public:
  /// Cells of `geometry.cellSize()` over `bounds` (as the mask numbers them: cell i holds
  /// [i c, (i + 1) c)). Empty (every query answers "no room") when the grid would exceed
  /// `maxCells` cells.
  Clearance(const Geometry& geometry, const Box& bounds, std::size_t maxCells = std::size_t(1) << 24);

  /// A box holding p in which no surface lies (per the mask), as large as the distance field
  /// allows: the cube of cells within Chebyshev distance k - 1 of p's cell, where k is that
  /// cell's distance to the nearest surface cell, shrunk by a millionth of a cell. False when p's
  /// cell touches a surface or lies outside the grid.
  bool freeBox(const Vec3& p, Box& out) const;

  /// The distance of p's cell from the nearest surface cell, in cells (0: a surface cell, or
  /// outside the grid; capped at 255).
  int cells(const Vec3& p) const;

  bool empty() const { return mDist.empty(); }
  std::size_t memoryBytes() const { return mDist.size(); }

 private:
  double mCell = 1;
  int mLo[3] = {0, 0, 0};
  int mDim[3] = {0, 0, 0};
  std::vector<std::uint8_t> mDist;
  long index(const Vec3& p, int c[3]) const;
};

}  // namespace grin
