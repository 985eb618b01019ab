#include "grin/geometry/clearance.h"

#include <algorithm>
#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "grin/geometry/geometry.h"

namespace grin {

Clearance::Clearance(const Geometry& geometry, const Box& bounds, std::size_t maxCells) {
  mCell = geometry.cellSize();
  if (!(mCell > 0) || !isFinite(bounds.lo) || !isFinite(bounds.hi)) return;
  double total = 1;
  for (int i = 0; i < 3; ++i) {
    const double lo = std::floor(bounds.lo[i] / mCell), hi = std::floor(bounds.hi[i] / mCell);
    if (!(hi - lo + 1 < 1e9)) return;
    mLo[i] = static_cast<int>(lo);
    mDim[i] = static_cast<int>(hi - lo) + 1;
    total *= mDim[i];
  }
  if (!(total <= double(maxCells))) return;
  // The field on a copy padded by one cell a side, whose border reads 0 (never entered), so
  // that a neighbour is one offset and no bounds test.
  const long px = mDim[0] + 2, py = mDim[1] + 2, pz = mDim[2] + 2;
  std::vector<std::uint8_t> pad(static_cast<std::size_t>(px * py * pz), 0);
  auto at = [&](int x, int y, int z) { return ((z + 1) * py + (y + 1)) * px + (x + 1); };
  // Surface cells (0; others 255): the mask's own answer for a box strictly inside each cell,
  // slices of z in parallel (on the threads of the calling arena; Geometry::mayHit is
  // thread-safe).
  const double in = 1e-6 * mCell;
  tbb::parallel_for(tbb::blocked_range<int>(0, mDim[2]), [&](const tbb::blocked_range<int>& zs) {
    for (int z = zs.begin(); z != zs.end(); ++z)
      for (int y = 0; y < mDim[1]; ++y)
        for (int x = 0; x < mDim[0]; ++x) {
          const Vec3 lo((mLo[0] + x) * mCell + in, (mLo[1] + y) * mCell + in, (mLo[2] + z) * mCell + in);
          const Vec3 hi = lo + Vec3(mCell - 2 * in, mCell - 2 * in, mCell - 2 * in);
          pad[static_cast<std::size_t>(at(x, y, z))] = geometry.mayHit(Box{lo, hi}) ? 0 : 255;
        }
  });
  // Breadth first over the 26 neighbours: the Chebyshev distance to the nearest surface cell
  // (unique, whatever the order of a level's cells).
  std::vector<long> front;
  for (int z = 0; z < mDim[2]; ++z)
    for (int y = 0; y < mDim[1]; ++y)
      for (int x = 0; x < mDim[0]; ++x)
        if (pad[static_cast<std::size_t>(at(x, y, z))] == 0) front.push_back(at(x, y, z));
  long offsets[26];
  int no = 0;
  for (int dz = -1; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx)
        if (dx || dy || dz) offsets[no++] = (dz * py + dy) * px + dx;
  std::vector<long> next;
  for (int d = 1; d < 255 && !front.empty(); ++d) {
    next.clear();
    const auto dd = static_cast<std::uint8_t>(d);
    for (const long k : front)
      for (const long o : offsets) {
        std::uint8_t& v = pad[static_cast<std::size_t>(k + o)];
        if (v > dd) {
          v = dd;
          next.push_back(k + o);
        }
      }
    front.swap(next);
  }
  mDist.resize(static_cast<std::size_t>(long(mDim[0]) * mDim[1] * mDim[2]));
  std::size_t k = 0;
  for (int z = 0; z < mDim[2]; ++z)
    for (int y = 0; y < mDim[1]; ++y)
      for (int x = 0; x < mDim[0]; ++x) mDist[k++] = pad[static_cast<std::size_t>(at(x, y, z))];
}

long Clearance::index(const Vec3& p, int c[3]) const {
  for (int i = 0; i < 3; ++i) {
    const double f = std::floor(p[i] / mCell) - mLo[i];
    if (!(f >= 0 && f < mDim[i])) return -1;
    c[i] = static_cast<int>(f);
  }
  return (long(c[2]) * mDim[1] + c[1]) * mDim[0] + c[0];
}

int Clearance::cells(const Vec3& p) const {
  if (mDist.empty()) return 0;
  int c[3];
  const long k = index(p, c);
  return k < 0 ? 0 : mDist[static_cast<std::size_t>(k)];
}

bool Clearance::freeBox(const Vec3& p, Box& out) const {
  if (mDist.empty()) return false;
  int c[3];
  const long k = index(p, c);
  if (k < 0) return false;
  const int d = mDist[static_cast<std::size_t>(k)];
  if (d == 0) return false;
  // Cells within Chebyshev distance d - 1 of c hold no surface. Cells outside the grid are not
  // known: the box stops at the grid's edge (the tracer's box lies inside it).
  const double in = 1e-6 * mCell;
  for (int i = 0; i < 3; ++i) {
    const int lo = std::max(c[i] - (d - 1), 0), hi = std::min(c[i] + (d - 1), mDim[i] - 1);
    out.lo[i] = (mLo[i] + lo) * mCell + in;
    out.hi[i] = (mLo[i] + hi + 1) * mCell - in;
  }
  return true;
}

}  // namespace grin
