#include "grin/media/voxelize.h"

#include <openvdb/tools/Prune.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <atomic>
#include <cmath>
#include <mutex>
#include <sstream>
#include <vector>

#include "grin/error.h"
#include "grin/media/dense.h"
#include "grin/media/vdb.h"

namespace grin {

openvdb::FloatGrid::Ptr voxelize(const std::function<bool(const Vec3&, double&)>& index,
                                 const VoxelizeOptions& o) {
  openvdb::initialize();
  const bool box = !(o.voxelSizes.x == 0 && o.voxelSizes.y == 0 && o.voxelSizes.z == 0);
  const Vec3 h = box ? o.voxelSizes : Vec3(o.voxelSize, o.voxelSize, o.voxelSize);
  for (int a = 0; a < 3; ++a)
    if (!(h[a] > 0) || !std::isfinite(h[a]))
      throw Error(box ? "voxelize: voxel sizes must be numbers > 0 on every axis"
                      : "voxelize: voxel size must be a number > 0");
  if (!(o.background > 0) || !std::isfinite(o.background))
    throw Error("voxelize: background index must be a number > 0");
  if (!(o.tolerance >= 0)) throw Error("voxelize: tolerance must be >= 0");
  openvdb::Coord lo, hi;
  for (int a = 0; a < 3; ++a) {
    if (!(o.region.hi[a] >= o.region.lo[a])) throw Error("voxelize: empty region");
    const double l = std::ceil(o.region.lo[a] / h[a] - 1e-9), u = std::floor(o.region.hi[a] / h[a] + 1e-9);
    if (std::fabs(l) > 1e8 || std::fabs(u) > 1e8) throw Error("voxelize: region too large for the voxel size");
    lo[a] = int(l);
    hi[a] = int(u);
  }
  if (o.margin < 0 || o.margin > 64) throw Error("voxelize: margin must be 0 .. 64 voxels");
  if (!(o.relativeTolerance >= 0)) throw Error("voxelize: relative tolerance must be >= 0");
  const double ref = std::isnan(o.reference) ? o.background : o.reference;
  if (!(ref >= 0) || !std::isfinite(ref)) throw Error("voxelize: reference index must be a number >= 0");
  auto grid = openvdb::FloatGrid::create(float(o.background - ref));
  setReferenceIndex(*grid, ref);
  grid->setName(o.gridName);
  // Three equal sizes give the cubic grid's uniform transform, as one size does.
  if (h.y == h.x && h.z == h.x) {
    grid->setTransform(openvdb::math::Transform::createLinearTransform(h.x));
  } else {
    grid->setTransform(std::make_shared<openvdb::math::Transform>(
        std::make_shared<openvdb::math::ScaleMap>(openvdb::Vec3d(h.x, h.y, h.z))));
  }
  grid->setGridClass(openvdb::GRID_UNKNOWN);
  if (hi.x() < lo.x() || hi.y() < lo.y() || hi.z() < lo.z()) return grid;

  // The region's own voxels, and the margin's beyond them.
  const openvdb::Coord in0 = lo, in1 = hi;
  lo = lo - openvdb::Coord(o.margin);
  hi = hi + openvdb::Coord(o.margin);
  auto sample = [&](const openvdb::Coord& c, double& n) {
    const Vec3 r(c.x() * h.x, c.y() * h.y, c.z() * h.z);
    if (index(r, n) && std::isfinite(n) && n > 0) return true;
    const bool inRegion = c.x() >= in0.x() && c.y() >= in0.y() && c.z() >= in0.z() && c.x() <= in1.x() &&
                          c.y() <= in1.y() && c.z() <= in1.z();
    if (inRegion) return false;
    Vec3 q = r;
    for (int a = 0; a < 3; ++a) q[a] = std::fmin(std::fmax(r[a], o.region.lo[a]), o.region.hi[a]);
    return index(q, n) && std::isfinite(n) && n > 0;
  };
  auto failAt = [](const openvdb::Coord& c, const Vec3& h) {
    std::ostringstream s;
    s << "voxelize: the medium has no valid index at (" << c.x() * h.x << ", " << c.y() * h.y << ", "
      << c.z() * h.z << ")";
    return s.str();
  };

  using Leaf = openvdb::FloatTree::LeafNodeType;
  const openvdb::Coord b0(lo.x() & ~7, lo.y() & ~7, lo.z() & ~7);
  const int nbx = ((hi.x() - b0.x()) >> 3) + 1, nby = ((hi.y() - b0.y()) >> 3) + 1,
            nbz = ((hi.z() - b0.z()) >> 3) + 1;
  const std::int64_t nb = std::int64_t(nbx) * nby * nbz;
  std::vector<Leaf*> leaves(static_cast<std::size_t>(nb), nullptr);
  std::atomic<bool> failed{false};
  std::string failure;
  std::mutex failMutex;
  const float bg = float(o.background - ref);
  auto outside = [&](const openvdb::Coord& c) {
    return c.x() < lo.x() || c.y() < lo.y() || c.z() < lo.z() || c.x() > hi.x() || c.y() > hi.y() ||
           c.z() > hi.z();
  };
  // The voxels of block b in the box, their index sampled (at least minIndex) and handed to
  // visit(c, n); false, with the failure recorded for the caller to throw, where the medium has
  // no index.
  auto sampleBlock = [&](const openvdb::Coord& origin, auto&& visit) {
    for (int i = 0; i < 8; ++i)
      for (int j = 0; j < 8; ++j)
        for (int k = 0; k < 8; ++k) {
          const openvdb::Coord c = origin.offsetBy(i, j, k);
          if (outside(c)) continue;
          double n = NAN;
          if (!sample(c, n)) {
            std::lock_guard<std::mutex> lock(failMutex);
            if (!failed) {
              failure = failAt(c, h);
              failed = true;
            }
            return false;
          }
          visit(c, std::fmax(n, o.minIndex));
        }
    return true;
  };
  auto blockOrigin = [&](std::int64_t b) {
    const int bx = int(b % nbx), by = int((b / nbx) % nby), bz = int(b / (std::int64_t(nbx) * nby));
    return b0 + openvdb::Coord(bx * 8, by * 8, bz * 8);
  };
  // The field's largest deviation from the background first, for the relative tolerance.
  double tol = o.tolerance;
  if (o.tolerance > 0 && std::isfinite(o.relativeTolerance)) {
    double range = 0;
    tbb::parallel_for(tbb::blocked_range<std::int64_t>(0, nb), [&](const tbb::blocked_range<std::int64_t>& rg) {
      double local = 0;
      for (std::int64_t b = rg.begin(); b != rg.end() && !failed; ++b)
        sampleBlock(blockOrigin(b), [&](const openvdb::Coord&, double n) {
          local = std::fmax(local, std::fabs(n - o.background));
        });
      std::lock_guard<std::mutex> lock(failMutex);
      range = std::fmax(range, local);
    });
    if (failed) throw Error(failure);
    tol = pruneTolerance(o.tolerance, o.relativeTolerance, range);
    if (o.warning) *o.warning = pruneWarning(tol, range, "voxelize");
  }
  tbb::parallel_for(tbb::blocked_range<std::int64_t>(0, nb), [&](const tbb::blocked_range<std::int64_t>& range) {
    for (std::int64_t b = range.begin(); b != range.end() && !failed; ++b) {
      const openvdb::Coord origin = blockOrigin(b);
      Leaf* leaf = nullptr;
      sampleBlock(origin, [&](const openvdb::Coord& c, double n) {
        if (std::fabs(n - o.background) <= tol) return;
        if (!leaf) leaf = new Leaf(origin, bg, false);
        leaf->setValueOn(c, float(n - ref));
      });
      leaves[static_cast<std::size_t>(b)] = leaf;
    }
  });
  openvdb::FloatTree& tree = grid->tree();
  for (Leaf* l : leaves)
    if (l) {
      if (failed) delete l;
      else tree.addLeaf(l);
    }
  if (failed) throw Error(failure);
  openvdb::tools::prune(tree, float(tol));
  return grid;
}

openvdb::FloatGrid::Ptr voxelize(const Medium& medium, const VoxelizeOptions& options,
                                 double wavelength) {
  return voxelize(
      [&medium, wavelength](const Vec3& r, double& n) {
        IndexSample S;
        if (!medium.sample(r, wavelength, S)) return false;
        n = S.n;
        return true;
      },
      options);
}

}  // namespace grin
