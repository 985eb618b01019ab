#include "grin/media/vdb.h"
#include "grin/media/vdb_pair.h"

#include <openvdb/io/Stream.h>
#include <openvdb/math/DDA.h>
#include <openvdb/math/Ray.h>
#include <openvdb/tools/Morphology.h>
#include <openvdb/tools/Prune.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>

#include "grin/error.h"
#include "grin/file.h"
#include "grin/io/field.h"
#include "grin/media/stored_gradient.h"
#include "grin/integrators.h"

namespace grin {

const char* interpolationName(VdbInterpolation i) {
  return i == VdbInterpolation::Trilinear ? "trilinear" : "tricubic";
}

bool parseInterpolation(const std::string& name, VdbInterpolation& out) {
  if (name == "trilinear") { out = VdbInterpolation::Trilinear; return true; }
  if (name == "tricubic") { out = VdbInterpolation::Tricubic; return true; }
  return false;
}

namespace {

/// n and grad n of the trilinear kernel over the 2x2x2 voxel values v[i][j][k] at fraction
/// (tx, ty, tz) of the cell: the exact derivative of the same kernel, so the two agree.
inline bool trilinearKernel(const double (&v)[2][2][2], double tx, double ty, double tz,
                            const Vec3& invH, IndexSample& out, double reference) {
  const double wx[2] = {1 - tx, tx}, wy[2] = {1 - ty, ty}, wz[2] = {1 - tz, tz};
  double n = 0, gx = 0, gy = 0, gz = 0;
  for (int i = 0; i < 2; ++i) {
    const double sx = i ? 1.0 : -1.0;
    double a = 0, ay = 0, az = 0;
    for (int j = 0; j < 2; ++j) {
      const double sy = j ? 1.0 : -1.0;
      const double b = wz[0] * v[i][j][0] + wz[1] * v[i][j][1];
      const double bz = v[i][j][1] - v[i][j][0];
      a += wy[j] * b;
      ay += sy * b;
      az += wy[j] * bz;
    }
    n += wx[i] * a;
    gx += sx * a;
    gy += wx[i] * ay;
    gz += wx[i] * az;
  }
  out.n = reference + n;
  out.setGradient(timesEach(Vec3(gx, gy, gz), invH));
  return out.n > 0;
}


using FloatAcc = openvdb::tree::ValueAccessor<const openvdb::FloatTree, false>;
using MaskAcc = openvdb::tree::ValueAccessor<const openvdb::MaskTree, false>;
using RayT = openvdb::math::Ray<double>;
constexpr int kTopLevel = openvdb::MaskTree::RootNodeType::ChildNodeType::LEVEL;
using HDDA = openvdb::math::VolumeHDDA<openvdb::MaskTree, RayT, kTopLevel>;

std::atomic<std::uint64_t> gNextId{1};

/// One accessor pair per thread, for the medium used last on that thread (unsafe accessors:
/// they do not register with the tree, so a stale one is only ever replaced, never used).
struct ThreadCache {
  std::uint64_t id = 0;
  std::optional<FloatAcc> f;
  std::optional<MaskAcc> m;
};
thread_local ThreadCache tCache;

inline ThreadCache& cacheFor(std::uint64_t id, const openvdb::FloatTree& t,
                             const openvdb::MaskTree& m) {
  ThreadCache& c = tCache;
  if (c.id != id) {
    c.f.emplace(t);
    c.m.emplace(m);
    c.id = id;
  }
  return c;
}

std::string coordText(const openvdb::Coord& c) {
  std::ostringstream s;
  s << "(" << c.x() << ", " << c.y() << ", " << c.z() << ")";
  return s.str();
}

/// Catmull-Rom weights and their derivatives at fraction f of the cell [1, 2] of a 4-stencil.
__attribute__((always_inline)) inline void catmullRom(double f, double w[4], double d[4]) {
  const double f2 = f * f, f3 = f2 * f;
  w[0] = 0.5 * (-f3 + 2 * f2 - f);
  w[1] = 0.5 * (3 * f3 - 5 * f2 + 2);
  w[2] = 0.5 * (-3 * f3 + 4 * f2 + f);
  w[3] = 0.5 * (f3 - f2);
  d[0] = 0.5 * (-3 * f2 + 4 * f - 1);
  d[1] = 0.5 * (9 * f2 - 10 * f);
  d[2] = 0.5 * (-9 * f2 + 8 * f + 1);
  d[3] = 0.5 * (3 * f2 - 2 * f);
}

constexpr double kFar = 1e9;  // index coordinates beyond this read the background

/// std::floor(v) for |v| < kFar, the same double (a signed zero included): std::floor is a call
/// into libm in this SSE2 build (no roundsd), about 25 instructions, three times an evaluation.
__attribute__((always_inline)) inline double floorNear(double v) {
  const double t = double(int(v));  // toward zero
  return t == v ? v : (t > v ? t - 1 : t);
}

/// Catmull-Rom weights in float (for the SIMD kernel).
__attribute__((always_inline)) inline void catmullRomF(float f, float w[4], float d[4]) {
  const float f2 = f * f, f3 = f2 * f;
  w[0] = 0.5f * (-f3 + 2 * f2 - f);
  w[1] = 0.5f * (3 * f3 - 5 * f2 + 2);
  w[2] = 0.5f * (-3 * f3 + 4 * f2 + f);
  w[3] = 0.5f * (f3 - f2);
  d[0] = 0.5f * (-3 * f2 + 4 * f - 1);
  d[1] = 0.5f * (9 * f2 - 10 * f);
  d[2] = 0.5f * (-9 * f2 + 8 * f + 1);
  d[3] = 0.5f * (3 * f2 - 2 * f);
}

typedef float F4 __attribute__((vector_size(16)));
__attribute__((always_inline)) inline F4 load4(const float* p) {
  F4 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
__attribute__((always_inline)) inline float sum4(F4 v) { return (v[0] + v[1]) + (v[2] + v[3]); }

/// Key of the 8^3 block whose origin is `o` (multiples of 8).
inline std::uint64_t blockKey(int x, int y, int z) {
  const std::uint64_t m = (1u << 21) - 1;
  return ((std::uint64_t(x >> 3) & m) << 42) | ((std::uint64_t(y >> 3) & m) << 21) |
         (std::uint64_t(z >> 3) & m);
}

/// Signed distance (index units, clamped to 1) from the point at fraction f of its cell to the
/// surface between varying and constant cells; `varying(dx, dy, dz)` tells the neighbours.
template <class V>
inline double cellLevel(bool inside, const V& varying, const Vec3& f) {
  const double lo[3] = {f.x, f.y, f.z}, hi[3] = {1 - f.x, 1 - f.y, 1 - f.z};
  double best2 = 1.0;
  for (int i = -1; i <= 1; ++i) {
    const double ax = i < 0 ? lo[0] : i > 0 ? hi[0] : 0.0;
    for (int j = -1; j <= 1; ++j) {
      const double ay = j < 0 ? lo[1] : j > 0 ? hi[1] : 0.0;
      for (int k = -1; k <= 1; ++k) {
        if (!(i | j | k)) continue;
        const double az = k < 0 ? lo[2] : k > 0 ? hi[2] : 0.0;
        const double d2 = ax * ax + ay * ay + az * az;
        if (d2 < best2 && varying(i, j, k) != inside) best2 = d2;
      }
    }
  }
  const double d = std::sqrt(best2);
  return inside ? -d : d;
}

}  // namespace

/// The brick a thread read last: one compare finds it again (a plain struct, so the
/// thread_local needs no guard).
struct VdbMedium::BlockRef {
  std::uint64_t id = 0;
  int kx = INT_MIN, ky = INT_MIN, kz = INT_MIN;  ///< block origin
  const float* data = nullptr;                   ///< brick, or null: a constant block
  const std::uint8_t* flags = nullptr;
  float value = 0;                               ///< the constant block's index
  bool deep = false;                             ///< mDeep of its slot: no cell flag need be read
};

namespace {
thread_local VdbMedium::BlockRef tBlock;
}  // namespace

double referenceIndex(const openvdb::GridBase& grid) {
  const auto m = grid.getMetadata<openvdb::DoubleMetadata>(kReferenceIndexMeta);
  return m ? m->value() : 0.0;
}

void setReferenceIndex(openvdb::GridBase& grid, double reference) {
  if (reference == 0) grid.removeMeta(kReferenceIndexMeta);
  else grid.insertMeta(kReferenceIndexMeta, openvdb::DoubleMetadata(reference));
}

void checkIndexGrid(const openvdb::FloatGrid& grid, const std::string& label) {
  // referenceIndex reads only a double: metadata of another type would be taken as 0.
  const openvdb::Metadata::ConstPtr meta = grid[kReferenceIndexMeta];
  if (meta && meta->typeName() != openvdb::DoubleMetadata::staticTypeName())
    throw Error(label + ": metadata \"" + kReferenceIndexMeta + "\" is of type " + meta->typeName() +
                "; the reference index must be a double");
  const double ref = referenceIndex(grid);
  if (!std::isfinite(ref) || ref < 0)
    throw Error(label + ": reference index (metadata \"" + kReferenceIndexMeta + "\") " +
                std::to_string(ref) + " is not a finite number >= 0");
  const double bg = ref + grid.background();
  if (!std::isfinite(bg) || !(bg > 0))
    throw Error(label + ": background index " + std::to_string(bg) +
                " is not a finite number > 0");
  for (auto it = grid.tree().cbeginValueAll(); it; ++it) {
    const double v = ref + *it;
    if (!std::isfinite(v) || !(v > 0)) {
      std::ostringstream s;
      s << label << ": invalid refractive index " << v << " at "
        << (it.isTileValue() ? "tile " : "voxel ") << coordText(it.getCoord())
        << " (must be finite and > 0)";
      throw Error(s.str());
    }
  }
}

void checkAxisAlignedTransform(const openvdb::math::Transform& xf, const std::string& label) {
  if (!xf.isLinear()) throw Error(label + ": the grid's transform must be linear (a scale and a translation)");
  const openvdb::Vec3d o = xf.indexToWorld(openvdb::Vec3d(0, 0, 0));
  openvdb::Vec3d w[3];
  for (int a = 0; a < 3; ++a) {
    openvdb::Vec3d e(0, 0, 0);
    e[a] = 1;
    w[a] = xf.indexToWorld(e) - o;
  }
  double off = 0, big = 0;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) {
      big = std::fmax(big, std::fabs(w[a][b]));
      if (a != b) off = std::fmax(off, std::fabs(w[a][b]));
    }
  if (!std::isfinite(big) || !(big > 0)) throw Error(label + ": the grid's voxel size must be finite and > 0");
  if (off > 1e-9 * big)
    throw Error(label + ": the grid's transform must be a scale and a translation (it has a rotation or shear)");
  std::ostringstream s;
  s << label << ": the grid's scale (" << w[0][0] << ", " << w[1][1] << ", " << w[2][2] << ")";
  if (w[0][0] < 0 || w[1][1] < 0 || w[2][2] < 0)
    throw Error(s.str() + " has a negative axis (a mirror); grids must have a scale > 0 on every axis");
  if (!(w[0][0] > 0 && w[1][1] > 0 && w[2][2] > 0)) throw Error(s.str() + " must be > 0 on every axis");
}

openvdb::Vec3d gridSpacing(const openvdb::math::Transform& xf) {
  openvdb::Vec3d h = xf.voxelSize();
  // Scales within 1e-9 of each other are one spacing (a cubic grid's transform, rounded), so
  // such a grid is sampled with one inverse spacing on every axis.
  for (int a = 1; a < 3; ++a)
    if (std::fabs(h[a] - h[0]) <= 1e-9 * h[0]) h[a] = h[0];
  return h;
}

VdbMedium::VdbMedium(openvdb::FloatGrid::ConstPtr grid, VdbInterpolation interp,
                     const std::string& label)
    : mGrid(std::move(grid)), mInterp(interp), mId(gNextId++) {
  if (!mGrid) throw Error(label + ": no grid");
  const openvdb::math::Transform& xf = mGrid->transform();
  checkAxisAlignedTransform(xf, label);
  const openvdb::Vec3d o = xf.indexToWorld(openvdb::Vec3d(0, 0, 0));
  const openvdb::Vec3d h = gridSpacing(xf);
  mSpacing = Vec3(h[0], h[1], h[2]);
  mH = std::fmin(h[0], std::fmin(h[1], h[2]));
  mOrigin = Vec3(o[0], o[1], o[2]);
  mInvH = Vec3(1.0 / h[0], 1.0 / h[1], 1.0 / h[2]);
  // Index units along each axis per unit of the smallest spacing: (1, 1, 1) exactly for cubic
  // voxels, so their lines through the mask are the unit direction itself.
  mAspect = Vec3(mH / h[0], mH / h[1], mH / h[2]);
  mRef = referenceIndex(*mGrid);
  mBg = mRef + mGrid->background();
  checkIndexGrid(*mGrid, label);
  buildMask(label);
  indexBricks();
  openvdb::tools::prune(mMask->tree());
}

namespace {
/// Bounds of the mask build on tiles (leaves are bounded by the grid's own memory): face voxels
/// of tiles examined, and voxels marked there (a mask voxel and its share of a brick each).
constexpr std::uint64_t kMaxMaskVoxels = std::uint64_t(1) << 25;
constexpr std::uint64_t kMaxTileFaceVoxels = std::uint64_t(1) << 26;
}  // namespace

void VdbMedium::buildMask(const std::string& label) {
  using openvdb::Coord;
  const openvdb::FloatTree& tree0 = mGrid->tree();
  std::uint64_t faceVoxels = 0;
  for (auto it = tree0.cbeginValueAll(); it; ++it) {
    if (!it.isTileValue() || *it == mGrid->background()) continue;
    openvdb::CoordBBox b;
    it.getBoundingBox(b);
    const openvdb::Coord d = b.dim();
    faceVoxels += 2 * (std::uint64_t(d.x()) * d.y() + std::uint64_t(d.y()) * d.z() + std::uint64_t(d.x()) * d.z());
    if (faceVoxels > kMaxTileFaceVoxels) {
      std::ostringstream m;
      m << label << ": tiles of constant index with faces of more than " << kMaxTileFaceVoxels
        << " voxels (one spans " << d.x() << " x " << d.y() << " x " << d.z() << " voxels at "
        << coordText(b.min()) << "): too large a region to bound with a mask of voxels; resample "
        << "the grid coarser or store only the region where n varies";
      throw Error(m.str());
    }
  }
  std::uint64_t marked = 0;
  auto mark = [&] {
    if (++marked > kMaxMaskVoxels)
      throw Error(label + ": the index changes across the faces of tiles at more than " +
                  std::to_string(kMaxMaskVoxels) + " voxels (the limit of a medium's mask): resample "
                  "the grid coarser or store only the region where n varies");
  };
  mMask = openvdb::MaskGrid::create(false);
  auto macc = mMask->getAccessor();
  auto acc = mGrid->getConstUnsafeAccessor();
  const openvdb::FloatTree& tree = mGrid->tree();
  static const Coord nb[6] = {Coord(1, 0, 0),  Coord(-1, 0, 0), Coord(0, 1, 0),
                              Coord(0, -1, 0), Coord(0, 0, 1),  Coord(0, 0, -1)};
  // (a) both voxels of every face-adjacent pair with different values. Leaf voxels against all
  // six neighbours; tiles of non-background value along their faces (pairs inside a tile are
  // equal; background tiles meet other values only where a leaf or such a tile is).
  for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) {
    for (openvdb::Index i = 0; i < openvdb::FloatTree::LeafNodeType::SIZE; ++i) {
      const Coord c = leaf->offsetToGlobalCoord(i);
      const float v = leaf->getValue(i);
      for (const Coord& d : nb) {
        if (acc.getValue(c + d) != v) {
          macc.setValueOn(c);
          macc.setValueOn(c + d);
        }
      }
    }
  }
  for (auto it = tree.cbeginValueAll(); it; ++it) {
    if (!it.isTileValue() || *it == mGrid->background()) continue;
    openvdb::CoordBBox b;
    it.getBoundingBox(b);
    const float v = *it;
    for (int a = 0; a < 3; ++a) {
      const int u = (a + 1) % 3, w = (a + 2) % 3;
      for (int side = 0; side < 2; ++side) {
        Coord c;
        c[a] = side ? b.max()[a] : b.min()[a];
        Coord d(0, 0, 0);
        d[a] = side ? 1 : -1;
        for (c[u] = b.min()[u]; c[u] <= b.max()[u]; ++c[u])
          for (c[w] = b.min()[w]; c[w] <= b.max()[w]; ++c[w])
            if (acc.getValue(c + d) != v) {
              mark();
              macc.setValueOn(c);
              macc.setValueOn(c + d);
            }
      }
    }
  }
  // (b) the cells whose stencil reaches such a voxel: the stencil of cell c is [c, c+1]
  // (trilinear) or [c-1, c+2] (tricubic), so dilate by 1 or 2 in the max norm.
  const int reach = mInterp == VdbInterpolation::Trilinear ? 1 : 2;
  if (!mMask->tree().empty())
    openvdb::tools::dilateActiveValues(mMask->tree(), reach, openvdb::tools::NN_FACE_EDGE_VERTEX,
                                       openvdb::tools::IGNORE_TILES);
  mMaskBox = mMask->evalActiveVoxelBoundingBox();
}

bool VdbMedium::evalByAccessor(const Vec3& r, IndexSample& out) const {
  const Vec3 p = toIndex(r);
  if (!(std::fabs(p.x) < kFar && std::fabs(p.y) < kFar && std::fabs(p.z) < kFar)) {
    if (!isFinite(p)) return false;
    out.n = mBg;
    out.setGradient(Vec3());
    return true;
  }
  ThreadCache& cache = cacheFor(mId, mGrid->tree(), mMask->tree());
  FloatAcc& acc = *cache.f;
  const double fx = floorNear(p.x), fy = floorNear(p.y), fz = floorNear(p.z);
  const openvdb::Coord c{int(fx), int(fy), int(fz)};
  const double tx = p.x - fx, ty = p.y - fy, tz = p.z - fz;
  const int lx = c.x() & 7, ly = c.y() & 7, lz = c.z() & 7;

  if (mInterp == VdbInterpolation::Trilinear) {
    double v[2][2][2];
    if (lx < 7 && ly < 7 && lz < 7) {
      const auto* leaf = acc.probeConstLeaf(c);
      if (!leaf) {  // the whole stencil lies in one tile: constant
        out.n = mRef + acc.getValue(c);
        out.setGradient(Vec3());
        return true;
      }
      const float* data = leaf->buffer().data();
      const int base = (lx << 6) | (ly << 3) | lz;
      for (int i = 0; i < 2; ++i)
        for (int j = 0; j < 2; ++j)
          for (int k = 0; k < 2; ++k) v[i][j][k] = data[base + (i << 6) + (j << 3) + k];
    } else {
      for (int i = 0; i < 2; ++i)
        for (int j = 0; j < 2; ++j)
          for (int k = 0; k < 2; ++k)
            v[i][j][k] = acc.getValue(c.offsetBy(i, j, k));
    }
    return trilinearKernel(v, tx, ty, tz, mInvH, out, mRef);
  }

  // The 16 rows along z of the 4x4x4 stencil: for row (i, j), two base pointers (z block 0 and
  // 1) and an offset; the z-contraction is done while reading.
  double wx[4], dx[4], wy[4], dy[4], wz[4], dz[4];
  catmullRom(tx, wx, dx);
  catmullRom(ty, wy, dy);
  catmullRom(tz, wz, dz);
  double B[4][4], BZ[4][4];
  const openvdb::Coord s0 = c.offsetBy(-1, -1, -1);
  const int sx = s0.x() & 7, sy = s0.y() & 7, sz = s0.z() & 7;
  if (sx <= 4 && sy <= 4 && sz <= 4) {  // the stencil lies in one leaf (or one tile)
    const auto* leaf = acc.probeConstLeaf(c);
    if (!leaf) {
      out.n = mRef + acc.getValue(c);
      out.setGradient(Vec3());
      return true;
    }
    const float* data = leaf->buffer().data() + ((sx << 6) | (sy << 3) | sz);
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) {
        const float* row = data + (i << 6) + (j << 3);
        B[i][j] = wz[0] * row[0] + wz[1] * row[1] + wz[2] * row[2] + wz[3] * row[3];
        BZ[i][j] = dz[0] * row[0] + dz[1] * row[1] + dz[2] * row[2] + dz[3] * row[3];
      }
  } else {
    // The stencil straddles leaves: probe each of the (at most 8) leaves once, then read their
    // buffers (a missing leaf is a tile, read from a leaf-sized block of its value).
    const float* data[8];
    const int nbx = sx > 4 ? 2 : 1, nby = sy > 4 ? 2 : 1, nbz = sz > 4 ? 2 : 1;
    for (int bx = 0; bx < nbx; ++bx)
      for (int by = 0; by < nby; ++by)
        for (int bz = 0; bz < nbz; ++bz) {
          const openvdb::Coord q = s0.offsetBy(bx * 8, by * 8, bz * 8);
          const int bi = bx * 4 + by * 2 + bz;
          const auto* leaf = acc.probeConstLeaf(q);
          if (leaf) {
            data[bi] = leaf->buffer().data();
          } else {  // per thread; rare (tile edges only)
            thread_local float tileBlock[8][512];
            std::fill(tileBlock[bi], tileBlock[bi] + 512, acc.getValue(q));
            data[bi] = tileBlock[bi];
          }
        }
    for (int i = 0; i < 4; ++i) {
      const int x = sx + i, bx = x >> 3, ox = (x & 7) << 6;
      for (int j = 0; j < 4; ++j) {
        const int y = sy + j, by = y >> 3, o = ox | ((y & 7) << 3);
        const float* p0 = data[bx * 4 + by * 2];
        const float* p1 = data[bx * 4 + by * 2 + 1];
        double b = 0, bz = 0;
        for (int k = 0; k < 4; ++k) {
          const int z = sz + k;
          const double val = (z >> 3 ? p1 : p0)[o | (z & 7)];
          b += wz[k] * val;
          bz += dz[k] * val;
        }
        B[i][j] = b;
        BZ[i][j] = bz;
      }
    }
  }
  double n = 0, gx = 0, gy = 0, gz = 0;
  for (int i = 0; i < 4; ++i) {
    double a = 0, ay = 0, az = 0;
    for (int j = 0; j < 4; ++j) {
      a += wy[j] * B[i][j];
      ay += dy[j] * B[i][j];
      az += wy[j] * BZ[i][j];
    }
    n += wx[i] * a;
    gx += dx[i] * a;
    gy += wx[i] * ay;
    gz += wx[i] * az;
  }
  out.n = mRef + n;
  out.setGradient(timesEach(Vec3(gx, gy, gz), mInvH));
  return out.n > 0;
}

struct VdbMedium::Brick {
  float v[kBrick];          ///< voxel values, block voxels -1 .. 9 per axis
  std::uint8_t f[kFlags];   ///< cells -1 .. 8: bit 0 varying, bit 1 deep inside
};

VdbMedium::~VdbMedium() {
  for (std::size_t i = 0; i < mBrickIndex.size(); ++i) delete mSlots[i].load();
}

void VdbMedium::indexBricks() {
  const std::size_t n = mMask->tree().leafCount();
  mSlots.reset(new std::atomic<const Brick*>[n]);
  mDeep.reset(new std::atomic<bool>[n]);
  mBrickIndex.reserve(n);
  std::uint32_t slot = 0;
  int lo[3] = {INT_MAX, INT_MAX, INT_MAX}, hi[3] = {INT_MIN, INT_MIN, INT_MIN};
  std::vector<openvdb::Coord> blocks;  // (origin / 8) of slot i
  blocks.reserve(n);
  for (auto leaf = mMask->tree().cbeginLeaf(); leaf; ++leaf, ++slot) {
    mSlots[slot].store(nullptr, std::memory_order_relaxed);
    mDeep[slot].store(false, std::memory_order_relaxed);
    const openvdb::Coord o = leaf->origin();
    mBrickIndex.emplace(blockKey(o.x(), o.y(), o.z()), slot);
    blocks.emplace_back(o.x() >> 3, o.y() >> 3, o.z() >> 3);
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], blocks.back()[a]);
      hi[a] = std::max(hi[a], blocks.back()[a]);
    }
  }
  // The same index as an array over the blocks' bounding box, where that is small (at most 16
  // slots a brick, beyond a floor of 64 Ki): one multiply-add a look-up instead of a hash.
  if (n == 0) return;
  std::uint64_t cells = 1;
  for (int a = 0; a < 3; ++a) cells *= std::uint64_t(std::int64_t(hi[a]) - lo[a] + 1);
  if (cells > std::max<std::uint64_t>(16 * std::uint64_t(n), 1u << 16)) return;
  for (int a = 0; a < 3; ++a) {
    mDenseMin[a] = lo[a];
    mDenseDim[a] = hi[a] - lo[a] + 1;
  }
  mDenseSlots.assign(cells, kNoSlot);
  for (std::uint32_t i = 0; i < blocks.size(); ++i)
    mDenseSlots[denseIndex(blocks[i].x(), blocks[i].y(), blocks[i].z())] = i;
}

const VdbMedium::Brick& VdbMedium::brick(std::uint32_t slot, const openvdb::Coord& o) const {
  if (const Brick* done = mSlots[slot].load(std::memory_order_acquire)) return *done;
  // Each brick reads the 27 blocks around its own, one probe each (leaf buffer or tile value).
  using openvdb::Coord;
  using FloatLeaf = openvdb::FloatTree::LeafNodeType;
  using MaskLeaf = openvdb::MaskTree::LeafNodeType;
  auto made = std::make_unique<Brick>();
  ThreadCache& cache = cacheFor(mId, mGrid->tree(), mMask->tree());
  FloatAcc& acc = *cache.f;
  MaskAcc& macc = *cache.m;
  std::uint8_t vary[kF][kF][kF], e1[kF][kF][kF], e2[kF][kF][kF];
  float* v = made->v;
  for (int bx = -1; bx <= 1; ++bx)
    for (int by = -1; by <= 1; ++by)
      for (int bz = -1; bz <= 1; ++bz) {
        const Coord q = o.offsetBy(8 * bx, 8 * by, 8 * bz);
        const FloatLeaf* leaf = acc.probeConstLeaf(q);
        const float tile = leaf ? 0.0f : acc.getValue(q);
        // The part of block (bx, by, bz) inside the brick's range -1 .. 9.
        const int x0 = std::max(8 * bx, -1), x1 = std::min(8 * bx + 7, kB - 2);
        const int y0 = std::max(8 * by, -1), y1 = std::min(8 * by + 7, kB - 2);
        const int z0 = std::max(8 * bz, -1), z1 = std::min(8 * bz + 7, kB - 2);
        for (int i = x0; i <= x1; ++i)
          for (int j = y0; j <= y1; ++j)
            for (int k = z0; k <= z1; ++k)
              v[((i + 1) * kB + (j + 1)) * kB + (k + 1)] =
                  leaf ? leaf->getValue(((i - 8 * bx) << 6) | ((j - 8 * by) << 3) | (k - 8 * bz)) : tile;
        if (x0 > kF - 2 || y0 > kF - 2 || z0 > kF - 2) continue;  // the flags reach 8
        const MaskLeaf* mleaf = macc.probeConstLeaf(q);
        const bool mtile = mleaf ? false : macc.isValueOn(q);
        for (int i = x0; i <= std::min(x1, kF - 2); ++i)
          for (int j = y0; j <= std::min(y1, kF - 2); ++j)
            for (int k = z0; k <= std::min(z1, kF - 2); ++k)
              vary[i + 1][j + 1][k + 1] =
                  mleaf ? mleaf->isValueOn(((i - 8 * bx) << 6) | ((j - 8 * by) << 3) | (k - 8 * bz)) : mtile;
      }
  // Deep inside: the cell and its 26 neighbours vary (the boundary is >= 1 voxel away): the
  // 3x3x3 minimum, one axis at a time.
  std::memcpy(e1, vary, sizeof vary);
  for (int i = 0; i < kF; ++i)
    for (int j = 0; j < kF; ++j)
      for (int k = 1; k < kF - 1; ++k) e1[i][j][k] = vary[i][j][k - 1] & vary[i][j][k] & vary[i][j][k + 1];
  std::memcpy(e2, e1, sizeof e1);
  for (int i = 0; i < kF; ++i)
    for (int j = 1; j < kF - 1; ++j)
      for (int k = 0; k < kF; ++k) e2[i][j][k] = e1[i][j - 1][k] & e1[i][j][k] & e1[i][j + 1][k];
  for (int i = 0; i < kF; ++i)
    for (int j = 0; j < kF; ++j)
      for (int k = 0; k < kF; ++k) {
        const bool inner = i > 0 && i < kF - 1 && j > 0 && j < kF - 1 && k > 0 && k < kF - 1;
        const bool deep = inner && (e2[i - 1][j][k] & e2[i][j][k] & e2[i + 1][j][k]);
        made->f[(i * kF + j) * kF + k] = std::uint8_t(vary[i][j][k] | (deep ? 2 : 0));
      }
  bool deep = true;
  for (int i = 1; i <= 8; ++i)
    for (int j = 1; j <= 8; ++j)
      for (int k = 1; k <= 8; ++k) deep = deep && (made->f[(i * kF + j) * kF + k] & 2);
  // Before the brick is published: a thread that sees the brick sees this. A thread that loses
  // the race below stores the same value.
  mDeep[slot].store(deep, std::memory_order_relaxed);
  const Brick* expected = nullptr;
  if (mSlots[slot].compare_exchange_strong(expected, made.get(), std::memory_order_acq_rel)) {
    mBuilt.fetch_add(1, std::memory_order_relaxed);
    return *made.release();
  }
  return *expected;  // another thread was first: the same values
}

std::size_t VdbMedium::brickBytes() const {
  return bricksBuilt() * sizeof(Brick) + mBrickIndex.size() * (sizeof(std::atomic<const Brick*>) + sizeof(std::atomic<bool>)) +
         mBrickIndex.size() * (sizeof(std::uint64_t) + sizeof(std::uint32_t) + 2 * sizeof(void*)) +
         mBrickIndex.bucket_count() * sizeof(void*) + mDenseSlots.size() * sizeof(std::uint32_t);
}

namespace {

/// Catmull-Rom along one axis in difference form: with the stencil's values x0..x3 and their
/// differences d = (x1 - x0, x2 - x1, x3 - x2), the interpolant at fraction t of the cell
/// [x1, x2] is x1 + u . d and its derivative e . d (u and e in lanes 0-2, lane 3 zero; the
/// weights of x0..x3 summing to 1 and their derivatives to 0 is what makes this exact). So a
/// field that does not vary along the axis gets exactly x1 and exactly zero slope, and at t = 0
/// (u = 0 exactly) the kernel gives the voxel value. w: the plain weights of x0..x3, for rows
/// that are not differenced. Horner's rule on constant lane vectors.
struct AxisWeights {
  F4 w, u, e;
};
__attribute__((always_inline)) inline AxisWeights axisWeights(double t) {
  const float f = float(t);
  const F4 F = {f, f, f, f};
  const F4 w3 = {-0.5f, 1.5f, -1.5f, 0.5f}, w2 = {1.0f, -2.5f, 2.0f, -0.5f}, w1 = {-0.5f, 0.0f, 0.5f, 0.0f},
           w0 = {0.0f, 1.0f, 0.0f, 0.0f};
  const F4 u3 = {0.5f, -1.0f, 0.5f, 0.0f}, u2 = {-1.0f, 1.5f, -0.5f, 0.0f}, u1 = {0.5f, 0.5f, 0.0f, 0.0f};
  const F4 e2 = {1.5f, -3.0f, 1.5f, 0.0f}, e1 = {-2.0f, 3.0f, -1.0f, 0.0f}, e0 = {0.5f, 0.5f, 0.0f, 0.0f};
  return {((w3 * F + w2) * F + w1) * F + w0, ((u3 * F + u2) * F + u1) * F, (e2 * F + e1) * F + e0};
}

template <int L>
__attribute__((always_inline)) inline F4 splat(F4 v) {
  typedef int I4 __attribute__((vector_size(16)));
  const I4 m = {L, L, L, L};
  return __builtin_shuffle(v, m);
}

/// The lane sums of four vectors, (sum a, sum b, sum c, sum d), each as (a0 + a2) + (a1 + a3).
__attribute__((always_inline)) inline F4 sums4(F4 a, F4 b, F4 c, F4 d) {
  typedef int I4 __attribute__((vector_size(16)));
  const F4 ab = __builtin_shuffle(a, b, I4{0, 4, 1, 5}) + __builtin_shuffle(a, b, I4{2, 6, 3, 7});
  const F4 cd = __builtin_shuffle(c, d, I4{0, 4, 1, 5}) + __builtin_shuffle(c, d, I4{2, 6, 3, 7});
  return __builtin_shuffle(ab, cd, I4{0, 1, 4, 5}) + __builtin_shuffle(ab, cd, I4{2, 3, 6, 7});
}

/// n and grad n of the tricubic kernel at fraction (tx, ty, tz) of the cell whose 4x4x4 stencil
/// starts at `b` (brick layout: 16 rows of 4 values along z, kB apart in y, kB^2 in x): one
/// direct contraction of the 64 values in four-lane float vectors along z, in difference form
/// on every axis (AxisWeights), relative to the cell's own voxel v0 (exact differences of
/// nearby floats). Each x slice is contracted in y (its value row A and d/dy row AY, sharing the
/// row differences); x then gives the value, d/dx and d/dy rows (N, GX, GY), and z finishes
/// them, d/dz from N's lane differences. The weights are shared by n and the three
/// derivatives, and nothing is kept between evaluations, so the result is a function of the
/// point alone. The float arithmetic errs by ~1e-7 of the stencil's variation (about 1e-10 in
/// n), far below the float storage's own ~1e-7 of n.
__attribute__((always_inline)) inline bool tricubicDirect(const float* b, double tx, double ty, double tz,
                                                         double reference, const Vec3& invH, IndexSample& out) {
  typedef int I4 __attribute__((vector_size(16)));
  constexpr int kB = VdbMedium::kB;
  const AxisWeights x = axisWeights(tx), y = axisWeights(ty), z = axisWeights(tz);
  const float v0 = b[(kB + 1) * kB + 1];
  const F4 V0 = {v0, v0, v0, v0};
  const F4 uy0 = splat<0>(y.u), uy1 = splat<1>(y.u), uy2 = splat<2>(y.u);
  const F4 ey0 = splat<0>(y.e), ey1 = splat<1>(y.e), ey2 = splat<2>(y.e);
  F4 A[4], AY[4];
  for (int i = 0; i < 4; ++i) {
    const float* row = b + i * kB * kB;
    const F4 r0 = load4(row), r1 = load4(row + kB), r2 = load4(row + 2 * kB), r3 = load4(row + 3 * kB);
    const F4 d1 = r1 - r0, d2 = r2 - r1, d3 = r3 - r2;
    A[i] = (r1 - V0) + ((uy0 * d1 + uy1 * d2) + uy2 * d3);
    AY[i] = (ey0 * d1 + ey1 * d2) + ey2 * d3;
  }
  const F4 D1 = A[1] - A[0], D2 = A[2] - A[1], D3 = A[3] - A[2];
  const F4 N = A[1] + ((splat<0>(x.u) * D1 + splat<1>(x.u) * D2) + splat<2>(x.u) * D3);
  const F4 GX = (splat<0>(x.e) * D1 + splat<1>(x.e) * D2) + splat<2>(x.e) * D3;
  const F4 GY = (splat<0>(x.w) * AY[0] + splat<1>(x.w) * AY[1]) + (splat<2>(x.w) * AY[2] + splat<3>(x.w) * AY[3]);
  // N's lane differences (N1 - N0, N2 - N1, N3 - N2, 0): the z rows of value and d/dz.
  const F4 zero = {0.0f, 0.0f, 0.0f, 0.0f};
  const F4 dN = __builtin_shuffle(N, zero, I4{1, 2, 3, 4}) - __builtin_shuffle(N, zero, I4{0, 1, 2, 4});
  const F4 S = sums4(dN * z.u, dN * z.e, GX * z.w, GY * z.w);
  const double n = reference + (double(v0) + (double(N[1]) + double(S[0])));
  out.n = n;
  out.setGradient(timesEach(Vec3(S[2], S[3], S[1]), invH));
  return n > 0;
}

}  // namespace

namespace vdb_detail {
TricubicPairFn tricubicPairKernel() {
  static_assert(kPairRow == VdbMedium::kB, "vdb_pair.h's row length is the brick's");
  if (const char* e = std::getenv("GRIN_SIMD"); e && std::string(e) == "none") return nullptr;
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx") ? &tricubicPairAvx : nullptr;
}

TricubicQuadFn tricubicQuadKernel() {
  if (const char* e = std::getenv("GRIN_SIMD"); e && (std::string(e) == "none" || std::string(e) == "avx"))
    return nullptr;
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx512f") ? &tricubicQuadAvx512 : nullptr;
}
}  // namespace vdb_detail

namespace {
/// The two-point tricubic kernel this CPU runs, null: the one-point kernel twice.
const vdb_detail::TricubicPairFn gTricubicPair = vdb_detail::tricubicPairKernel();
/// The four-point one, null: no lanes (VdbMedium::runLanes).
const vdb_detail::TricubicQuadFn gTricubicQuad = vdb_detail::tricubicQuadKernel();
}  // namespace

std::uint32_t VdbMedium::slotOf(int kx, int ky, int kz) const {
  if (!mDenseSlots.empty()) {
    const int bx = kx >> 3, by = ky >> 3, bz = kz >> 3;
    if (unsigned(bx - mDenseMin[0]) < unsigned(mDenseDim[0]) && unsigned(by - mDenseMin[1]) < unsigned(mDenseDim[1]) &&
        unsigned(bz - mDenseMin[2]) < unsigned(mDenseDim[2]))
      return mDenseSlots[denseIndex(bx, by, bz)];
    return kNoSlot;
  }
  const auto it = mBrickIndex.find(blockKey(kx, ky, kz));
  return it != mBrickIndex.end() ? it->second : kNoSlot;
}

void VdbMedium::lookupBlock(const openvdb::Coord& key, BlockRef& ref) const {
  ref.id = mId;
  ref.kx = key.x();
  ref.ky = key.y();
  ref.kz = key.z();
  const std::uint32_t slot = slotOf(key.x(), key.y(), key.z());
  if (slot != kNoSlot) {
    const Brick& b = brick(slot, key);
    ref.data = b.v;
    ref.flags = b.f;
    ref.deep = mDeep[slot].load(std::memory_order_relaxed);
  } else {  // no varying cell in the block: one constant index
    ref.data = nullptr;
    ref.flags = nullptr;
    ref.deep = false;
    ref.value = mGrid->tree().getValue(key);
  }
}

template <class Ref>
__attribute__((always_inline)) inline void VdbMedium::holdBlock(int cx, int cy, int cz, Ref& ref) const {
  const int kx = cx & ~7, ky = cy & ~7, kz = cz & ~7;
  if (ref.kx != kx || ref.ky != ky || ref.kz != kz || ref.id != mId) lookupBlock(openvdb::Coord(kx, ky, kz), ref);
}

namespace {
/// The first value of cell (cx, cy, cz)'s tricubic stencil in the brick `ref` holds: the stencil
/// starts one voxel below the cell.
template <class Ref>
__attribute__((always_inline)) inline const float* tricubicStencil(const Ref& ref, int cx, int cy, int cz) {
  constexpr int kB = VdbMedium::kB;
  return ref.data + ((cx - ref.kx) * kB + (cy - ref.ky)) * kB + (cz - ref.kz);
}
}  // namespace

template <class Ref>
__attribute__((always_inline)) inline void VdbMedium::trilinearValues(int cx, int cy, int cz, const Ref& ref,
                                                                      double (&v)[2][2][2]) const {
  const float* b = ref.data + ((cx - ref.kx + 1) * kB + (cy - ref.ky + 1)) * kB + (cz - ref.kz + 1);
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) {
      const float* row = b + (i * kB + j) * kB;
      v[i][j][0] = row[0];
      v[i][j][1] = row[1];
    }
}

template <class Ref>
__attribute__((always_inline)) inline bool VdbMedium::evalIn(const Vec3& r, IndexSample& out,
                                                             Ref& ref) const {
  const Vec3 p = toIndex(r);
  if (!(std::fabs(p.x) < kFar && std::fabs(p.y) < kFar && std::fabs(p.z) < kFar)) {
    if (!isFinite(p)) return false;
    out.n = mBg;
    out.D = Vec3();
    return true;
  }
  const double fx = floorNear(p.x), fy = floorNear(p.y), fz = floorNear(p.z);
  const int cx = int(fx), cy = int(fy), cz = int(fz);
  const double tx = p.x - fx, ty = p.y - fy, tz = p.z - fz;
  holdBlock(cx, cy, cz, ref);
  if (!ref.data) {
    out.n = mRef + ref.value;
    out.D = Vec3();
    return true;
  }
  if (mInterp == VdbInterpolation::Trilinear) {
    double v[2][2][2];
    trilinearValues(cx, cy, cz, ref, v);
    return trilinearKernel(v, tx, ty, tz, mInvH, out, mRef);
  }
  return tricubicDirect(tricubicStencil(ref, cx, cy, cz), tx, ty, tz, mRef, mInvH, out);
}

/// The evaluator the integrators call: one point, or two that do not depend on each other.
struct VdbMedium::PointEval {
  const VdbMedium* m;
  BlockRef* ref;
  GRIN_INLINE bool operator()(const Vec3& r, IndexSample& S) const { return m->evalIn(r, S, *ref); }
  /// evalIn at two points (bit 0: the first's result, bit 1: the second's), each with the bits
  /// evalIn gives it; trilinear, two in one varying cell share one read of its 8 values.
  GRIN_INLINE int pair(const Vec3& ra, IndexSample& a, const Vec3& rb, IndexSample& b) const {
    const bool trilinear = m->mInterp == VdbInterpolation::Trilinear;
    if (trilinear || gTricubicPair) {
      const Vec3 pa = m->toIndex(ra), pb = m->toIndex(rb);
      if (std::fabs(pa.x) < kFar && std::fabs(pa.y) < kFar && std::fabs(pa.z) < kFar && std::fabs(pb.x) < kFar &&
          std::fabs(pb.y) < kFar && std::fabs(pb.z) < kFar) {
        const double fa[3] = {floorNear(pa.x), floorNear(pa.y), floorNear(pa.z)};
        const double fb[3] = {floorNear(pb.x), floorNear(pb.y), floorNear(pb.z)};
        const int ax = int(fa[0]), ay = int(fa[1]), az = int(fa[2]);
        const int bx = int(fb[0]), by = int(fb[1]), bz = int(fb[2]);
        if (trilinear) {
          if (ax == bx && ay == by && az == bz) {  // one cell: one read of its values
            m->holdBlock(ax, ay, az, *ref);
            if (ref->data) {  // (a constant block: below, as evalIn takes it)
              double v[2][2][2];
              m->trilinearValues(ax, ay, az, *ref, v);
              const bool okA = trilinearKernel(v, pa.x - fa[0], pa.y - fa[1], pa.z - fa[2], m->mInvH, a, m->mRef);
              return int(okA) |
                     int(trilinearKernel(v, pb.x - fb[0], pb.y - fb[1], pb.z - fb[2], m->mInvH, b, m->mRef)) << 1;
            }
          }
        } else {
          // Tricubic: both stencils in one pass of eight-lane vectors (vdb_pair.h), each result
          // the one-point kernel's bit for bit.
          m->holdBlock(ax, ay, az, *ref);
          if (ref->data) {
            const float* sa = tricubicStencil(*ref, ax, ay, az);
            m->holdBlock(bx, by, bz, *ref);
            if (ref->data) {
              const double t[6] = {pa.x - fa[0], pa.y - fa[1], pa.z - fa[2], pb.x - fb[0], pb.y - fb[1], pb.z - fb[2]};
              vdb_detail::PairResult pr;
              gTricubicPair(sa, tricubicStencil(*ref, bx, by, bz), t, m->mRef, pr);
              a.n = pr.n[0];
              a.setGradient(timesEach(Vec3(pr.g[0][0], pr.g[0][1], pr.g[0][2]), m->mInvH));
              b.n = pr.n[1];
              b.setGradient(timesEach(Vec3(pr.g[1][0], pr.g[1][1], pr.g[1][2]), m->mInvH));
              return int(pr.n[0] > 0) | int(pr.n[1] > 0) << 1;
            }
          }
        }
      }
    }
    // Tricubic without AVX (the second point's stencil rows are in the cache anyway), apart,
    // far or in a constant block: one after the other, each as evalIn takes it.
    const bool okA = m->evalIn(ra, a, *ref);
    return int(okA) | int(m->evalIn(rb, b, *ref)) << 1;
  }
};

bool VdbMedium::eval(const Vec3& r, IndexSample& out) const { return evalIn(r, out, tBlock); }

void VdbMedium::prefetch(const Vec3& r) const {
  const Vec3 p = toIndex(r);
  if (!(std::fabs(p.x) < kFar && std::fabs(p.y) < kFar && std::fabs(p.z) < kFar)) return;
  const int cx = int(floorNear(p.x)), cy = int(floorNear(p.y)), cz = int(floorNear(p.z));
  const int kx = cx & ~7, ky = cy & ~7, kz = cz & ~7;
  const std::uint32_t slot = slotOf(kx, ky, kz);
  if (slot == kNoSlot) return;
  const Brick* b = mSlots[slot].load(std::memory_order_acquire);
  if (!b) return;
  // The stencil's rows along z: 4 x 4 from one voxel below the cell (tricubic), 2 x 2 from the
  // cell (trilinear); each row of 4 floats lies in at most two cache lines.
  const int lo = mInterp == VdbInterpolation::Tricubic ? 0 : 1, w = mInterp == VdbInterpolation::Tricubic ? 4 : 2;
  const float* base = b->v + ((cx - kx + lo) * kB + (cy - ky + lo)) * kB + (cz - kz + lo);
  for (int i = 0; i < w; ++i)
    for (int j = 0; j < w; ++j) {
      const float* row = base + (i * kB + j) * kB;
      __builtin_prefetch(row);
      // The row's last value, where it lies in the next cache line.
      if ((reinterpret_cast<std::uintptr_t>(row) & 63) > std::uintptr_t(64 - 4 * w)) __builtin_prefetch(row + w - 1);
    }
}

bool VdbMedium::sample(const Vec3& r, double, IndexSample& out) const { return eval(r, out); }

StepResult VdbMedium::transfer(const RayState& s0, const IndexSample& S0, double dt,
                               const StepSpec& spec) const {
  const PointEval f{this, &tBlock};  // one thread-local look-up a step
  return stepWith(f, s0, S0, dt, spec);
}

std::int64_t VdbMedium::advance(RayState& st, IndexSample& S, const StepSpec& spec, const StepRun& run,
                                std::int64_t& evaluations) const {
  const double dt = run.dt, tol = spec.tolerance;
  const PointEval f{this, &tBlock};
  auto go = [&](const auto& step) GRIN_LAMBDA_INLINE {
    return advanceRun(*this, step, st, S, spec, run, evaluations);
  };
  switch (spec.type) {
    case IntegratorType::Euler:
      return go([&](const RayState& a, const IndexSample& b, StepResult& o)
                    GRIN_LAMBDA_INLINE { stepEulerInto(f, a, b, dt, o); });
    case IntegratorType::RK4:
      return go([&](const RayState& a, const IndexSample& b, StepResult& o)
                    GRIN_LAMBDA_INLINE { stepRK4Into(f, a, b, dt, o); });
    case IntegratorType::Symplectic:
      return go([&](const RayState& a, const IndexSample& b, StepResult& o)
                    GRIN_LAMBDA_INLINE { stepSymplecticInto(f, a, b, dt, o); });
    case IntegratorType::Adaptive:
      return go([&](const RayState& a, const IndexSample& b, StepResult& o)
                    GRIN_LAMBDA_INLINE { stepRKN64Into(f, a, b, dt, tol, o); });
    case IntegratorType::Sharma:
      break;
  }
  return go([&](const RayState& a, const IndexSample& b, StepResult& o)
                GRIN_LAMBDA_INLINE { stepSharmaInto(f, a, b, dt, o); });
}

StepResult VdbMedium::transferByAccessor(const RayState& s0, const IndexSample& S0, double dt) const {
  auto f = [this](const Vec3& r, IndexSample& S) { return evalByAccessor(r, S); };
  return stepSharma(f, s0, S0, dt);
}

template <class Ref>
__attribute__((always_inline)) inline bool VdbMedium::varyingIn(const Vec3& r, Ref& ref) const {
  const Vec3 p = toIndex(r);
  if (!(std::fabs(p.x) < kFar && std::fabs(p.y) < kFar && std::fabs(p.z) < kFar)) return false;
  const int cx = int(floorNear(p.x)), cy = int(floorNear(p.y)), cz = int(floorNear(p.z));
  holdBlock(cx, cy, cz, ref);
  if (ref.deep) return true;
  if (!ref.flags) return false;
  return ref.flags[((cx - ref.kx + 1) * kF + (cy - ref.ky + 1)) * kF + (cz - ref.kz + 1)] & 1;
}

bool VdbMedium::varyingAt(const Vec3& r) const { return varyingIn(r, tBlock); }

double VdbMedium::slowLevel(const openvdb::Coord& c, const Vec3& f) const {
  const openvdb::MaskTree& t = mMask->tree();
  const bool inside = t.isValueOn(c);
  return cellLevel(inside, [&](int i, int j, int k) { return t.isValueOn(c.offsetBy(i, j, k)); }, f);
}

template <class Ref>
__attribute__((always_inline)) inline double VdbMedium::regionLevelIn(int reg, const Vec3& r, Ref& ref) const {
  const Vec3 p = toIndex(r);
  double d;  // index units, negative in varying cells
  if (!(std::fabs(p.x) < kFar && std::fabs(p.y) < kFar && std::fabs(p.z) < kFar)) {
    if (!isFinite(p)) return NAN;
    d = 1.0;
  } else {
    const double fx = floorNear(p.x), fy = floorNear(p.y), fz = floorNear(p.z);
    const int cx = int(fx), cy = int(fy), cz = int(fz);
    const Vec3 f(p.x - fx, p.y - fy, p.z - fz);
    holdBlock(cx, cy, cz, ref);
    if (ref.deep) {
      d = -1.0;
    } else if (ref.flags) {
      const std::uint8_t* fl = ref.flags + ((cx - ref.kx + 1) * kF + (cy - ref.ky + 1)) * kF + (cz - ref.kz + 1);
      if (*fl & 2) d = -1.0;
      else
        d = cellLevel(*fl & 1, [fl](int i, int j, int k) { return bool(fl[(i * kF + j) * kF + k] & 1); }, f);
    } else {
      d = slowLevel(openvdb::Coord(cx, cy, cz), f);
    }
  }
  return (reg == 1 ? d : -d) * mH;
}

double VdbMedium::regionLevel(int reg, const Vec3& r) const { return regionLevelIn(reg, r, tBlock); }

double VdbMedium::distanceToVarying(const Vec3& r, const Vec3& u) const {
  if (mMaskBox.empty()) return INFINITY;
  const Vec3 p = toIndex(r);
  // The line in index space, its parameter in units of the smallest spacing (world distance /
  // mH), whatever the aspect of the voxels.
  const Vec3 ui = timesEach(u, mAspect);
  RayT ray(openvdb::Vec3d(p.x, p.y, p.z), openvdb::Vec3d(ui.x, ui.y, ui.z), 0.0,
           std::numeric_limits<double>::max());
  // Cells are [c, c+1): the mask's cells span [min, max + 1] in index coordinates.
  const openvdb::BBoxd box(mMaskBox.min().asVec3d(), (mMaskBox.max() + openvdb::Coord(1)).asVec3d());
  double t0, t1;
  if (!ray.intersects(box, t0, t1)) return INFINITY;
  ThreadCache& cache = cacheFor(mId, mGrid->tree(), mMask->tree());
  MaskAcc& macc = *cache.m;
  double start = std::max(t0, 0.0);
  HDDA hdda;
  while (start < t1) {
    ray.setTimes(start, t1);
    const RayT::TimeSpan span = hdda.march(ray, macc);
    if (span.t0 < 0) return INFINITY;  // no varying node ahead
    // Inside nodes that hold varying cells: voxel by voxel to the first varying cell.
    openvdb::math::DDA<RayT, 0> dda(ray, span.t0, std::min(span.t1, t1));
    do {
      if (macc.isValueOn(dda.voxel())) return dda.time() * mH;
    } while (dda.step());
    if (!(span.t1 > start)) break;
    start = span.t1;
  }
  return INFINITY;
}

template <class Ref>
__attribute__((always_inline)) inline TransferLimit VdbMedium::transferLimitIn(const RayState& s, Ref& ref) const {
  const double tn = norm(s.T);
  if (!(tn > 0)) return {};
  if (varyingIn(s.r, ref)) return {INFINITY, false};
  const Vec3 u = s.T / tn;
  const double d = distanceToVarying(s.r, u);
  if (!std::isfinite(d)) return {INFINITY, true};
  // A hair past the entry into the varying cell, so that the next step starts inside it.
  const double reach = d + 1e-7 * mH;
  // A ray gliding along a face between constant and varying cells, leaning into the varying
  // side by less than the coordinates resolve, meets them at once and never enters them: the
  // straight hair would repeat without end. Curved steps from here, as in a varying cell.
  if (!varyingIn(s.r + u * reach, ref)) return {INFINITY, false};
  return {reach / tn, true};
}

TransferLimit VdbMedium::transferLimit(const RayState& s, const IndexSample& S, double) const {
  (void)S;
  return transferLimitIn(s, tBlock);
}

unsigned VdbMedium::evalPoints(const vdb_detail::LanePoints& p, const int* which, int n, IndexSample* out,
                               BlockRef* const* refs) const {
  unsigned ok = 0;
  const float* stencil[4];
  double t[12];
  int who[4];
  int q = 0;
  // The points gathered so far through the four-point kernel; the free quarters repeat the first.
  auto flush = [&] {
    for (int j = q; j < 4; ++j) {
      stencil[j] = stencil[0];
      t[3 * j] = t[0];
      t[3 * j + 1] = t[1];
      t[3 * j + 2] = t[2];
    }
    vdb_detail::QuadResult res;
    gTricubicQuad(stencil, t, mRef, res);
    for (int j = 0; j < q; ++j) {
      IndexSample& o = out[who[j]];
      o.n = res.n[j];
      o.setGradient(timesEach(Vec3(res.g[j][0], res.g[j][1], res.g[j][2]), mInvH));
      if (res.n[j] > 0) ok |= 1u << who[j];
    }
    q = 0;
  };
  for (int k = 0; k < n; ++k) {
    const int i = which[k];
    BlockRef& ref = *refs[k];
    if (!(p.near >> i & 1)) {  // far, or not a number: as evalIn takes it
      if (evalIn(Vec3(p.x[i], p.y[i], p.z[i]), out[i], ref)) ok |= 1u << i;
      continue;
    }
    // evalIn from its block on, the cell and fractions found in the lanes (vdb_pair.h); its
    // kernel is the four-point one for the gathered points.
    const int cx = p.cx[i], cy = p.cy[i], cz = p.cz[i];
    holdBlock(cx, cy, cz, ref);
    if (!ref.data) {
      out[i].n = mRef + ref.value;
      out[i].D = Vec3();
      ok |= 1u << i;
      continue;
    }
    stencil[q] = tricubicStencil(ref, cx, cy, cz);
    t[3 * q] = p.fx[i];
    t[3 * q + 1] = p.fy[i];
    t[3 * q + 2] = p.fz[i];
    who[q] = i;
    if (++q == 4) flush();
  }
  if (q) flush();
  return ok;
}

/// Eight rays' tricubic Sharma runs in lock step. Each lane holds what advanceRunLoop (medium.h)
/// holds for one ray, its own block cache among it, and goes through that loop's checks in its
/// order; each stage of the step evaluates every busy lane's point in evalPoints (the middle
/// stages in one call, the last stages with the end points in another), its arithmetic in
/// eight-lane double vectors (vdb_pair.h), so every lane's run is the one advance() takes, bit
/// for bit.
class VdbMedium::Lanes final : public RunLanes {
 public:
  static constexpr int kWidth = 8;
  explicit Lanes(const VdbMedium& m) : mM(m) {
    mFrame = {m.mOrigin.x, m.mOrigin.y, m.mOrigin.z, m.mInvH.x, m.mInvH.y, m.mInvH.z, kFar};
    // Every lane's inputs are set before any step reads them (a step's idle lanes then compute
    // on what an earlier ray left there, and nothing reads their results).
    for (int i = 0; i < kWidth; ++i) {
      mSteps.rx[i] = mSteps.ry[i] = mSteps.rz[i] = mSteps.Tx[i] = mSteps.Ty[i] = mSteps.Tz[i] = 0;
      mSteps.t[i] = mSteps.L[i] = mSteps.s[i] = mSteps.h[i] = 0;
      mSteps.n0[i] = mSteps.n2[i] = mSteps.n3[i] = 1;
      mSteps.D0x[i] = mSteps.D0y[i] = mSteps.D0z[i] = mSteps.D2x[i] = mSteps.D2y[i] = mSteps.D2z[i] = 0;
      mSteps.D3x[i] = mSteps.D3y[i] = mSteps.D3z[i] = 0;
    }
  }
  int width() const override { return kWidth; }

  void start(int i, RunTask& task) override {
    Lane& l = mL[i];
    l.task = &task;
    l.buf[0] = StepResult();
    l.buf[1] = StepResult();
    l.buf[0].end = *task.st;
    l.buf[0].endSample = *task.S;
    l.cur = &l.buf[0];
    l.nxt = &l.buf[1];
    l.k = 0;
    l.evals = 0;
    mBusy |= 1u << i;
  }

  unsigned stepUntilEnd() override {
    unsigned ended = 0;
    while (mBusy) {
      // advanceRunLoop's checks before a step.
      for (int i = 0; i < kWidth; ++i)
        if (mBusy >> i & 1) {
          Lane& l = mL[i];
          bool go = l.k < l.task->run->maxSteps;
          if (go) {
            const TransferLimit lim = mM.transferLimitIn(l.cur->end, l.ref);
            go = !(lim.straight || !(lim.dtMax >= l.task->run->dt));
          }
          if (!go) ended |= finish(i);
        }
      if (ended || !mBusy) break;
      sharma();
      for (int i = 0; i < kWidth; ++i)
        if (mBusy >> i & 1 && !keep(mL[i])) ended |= finish(i);
      if (ended) break;
    }
    return ended;
  }

 private:
  struct Lane {
    RunTask* task = nullptr;
    BlockRef ref;
    StepResult buf[2];
    StepResult* cur = nullptr;
    StepResult* nxt = nullptr;
    std::int64_t k = 0, evals = 0;
  };

  unsigned finish(int i) {
    Lane& l = mL[i];
    RunTask& t = *l.task;
    *t.evaluations += l.evals;
    *t.st = l.cur->end;
    *t.S = l.cur->endSample;
    t.steps = l.k;
    mBusy &= ~(1u << i);
    return 1u << i;
  }

  // The step taken: kept (true), or the one that ends the run (false), as advanceRunLoop does.
  bool keep(Lane& l) const {
    l.evals += l.nxt->evaluations;
    const StepRun& run = *l.task->run;
    const Vec3& p = l.nxt->end.r;
    const Box& box = run.box;
    if (!l.nxt->valid ||
        !(p.x >= box.lo.x && p.x <= box.hi.x && p.y >= box.lo.y && p.y <= box.hi.y && p.z >= box.lo.z &&
          p.z <= box.hi.z) ||
        !finiteStepFast(*l.nxt) || l.nxt->end.s > run.sMax || mM.regionLevelIn(l.task->spec->region, p, l.ref) > 0 ||
        (run.maxD2 < INFINITY && !(norm2(l.nxt->endSample.D) <= run.maxD2))) {
      if (run.next) {
        *run.next = *l.nxt;
        *run.hasNext = true;
      }
      return false;
    }
    std::swap(l.cur, l.nxt);
    ++l.k;
    if (run.record) run.record(run.context, l.cur->end, l.cur->endSample);
    return true;
  }

  // stepSharmaInto (integrators.h) for every busy lane: the stages' arithmetic in eight-lane
  // double vectors (vdb_pair.h), expression for expression, the points evaluated in evalPoints.
  void sharma() {
    vdb_detail::LaneSteps& v = mSteps;
    int lane[kWidth];
    int m = 0;
    for (int i = 0; i < kWidth; ++i)
      if (mBusy >> i & 1) {
        const Lane& l = mL[i];
        const RayState& s0 = l.cur->end;
        const IndexSample& S0 = l.cur->endSample;
        v.rx[m] = s0.r.x;
        v.ry[m] = s0.r.y;
        v.rz[m] = s0.r.z;
        v.Tx[m] = s0.T.x;
        v.Ty[m] = s0.T.y;
        v.Tz[m] = s0.T.z;
        v.t[m] = s0.t;
        v.L[m] = s0.L;
        v.s[m] = s0.s;
        v.h[m] = l.task->run->dt;
        v.n0[m] = S0.n;
        v.D0x[m] = S0.D.x;
        v.D0y[m] = S0.D.y;
        v.D0z[m] = S0.D.z;
        StepResult& out = *l.nxt;
        out.valid = true;
        out.errorRatio = 0.0;
        out.evaluations = 2;
        lane[m++] = i;
      }
    vdb_detail::LanePoints& p = mPoints;
    vdb_detail::lanesMiddleAvx512(v, p, mFrame);
    BlockRef* refs[2 * kWidth];
    int which[2 * kWidth];
    IndexSample S2[kWidth];
    for (int j = 0; j < m; ++j) {
      refs[j] = &mL[lane[j]].ref;
      which[j] = j;
    }
    const unsigned ok2 = mM.evalPoints(p, which, m, S2, refs);
    // The last stage and the end point of the lanes whose middle stage held.
    int c = 0;
    for (int j = 0; j < m; ++j) {
      v.n2[j] = S2[j].n;
      v.D2x[j] = S2[j].D.x;
      v.D2y[j] = S2[j].D.y;
      v.D2z[j] = S2[j].D.z;
      if (!(ok2 >> j & 1)) {
        mL[lane[j]].nxt->valid = false;
        continue;
      }
      refs[2 * c] = refs[2 * c + 1] = &mL[lane[j]].ref;
      which[2 * c] = j;
      which[2 * c + 1] = kWidth + j;
      ++c;
    }
    vdb_detail::lanesLastAvx512(v, p, mFrame);
    IndexSample S3e[2 * kWidth];
    const unsigned ok3 = mM.evalPoints(p, which, 2 * c, S3e, refs);
    for (int q = 0; q < c; ++q) {
      const int j = which[2 * q];
      v.n3[j] = S3e[j].n;
      v.D3x[j] = S3e[j].D.x;
      v.D3y[j] = S3e[j].D.y;
      v.D3z[j] = S3e[j].D.z;
    }
    vdb_detail::lanesFinishAvx512(v);
    for (int q = 0; q < c; ++q) {
      const int j = which[2 * q];
      StepResult& out = *mL[lane[j]].nxt;
      if (!(ok3 >> j & 1)) {
        out.valid = false;
        continue;
      }
      out.end.r = Vec3(p.x[kWidth + j], p.y[kWidth + j], p.z[kWidth + j]);
      out.endSample = S3e[kWidth + j];
      ++out.evaluations;
      if (!(ok3 >> (kWidth + j) & 1)) out.valid = false;
      out.end.T = Vec3(v.eTx[j], v.eTy[j], v.eTz[j]);
      out.end.t = v.et[j];
      out.end.L = v.eL[j];
      out.end.s = v.es[j];
    }
  }

  vdb_detail::LaneSteps mSteps;
  vdb_detail::LanePoints mPoints;
  vdb_detail::GridFrame mFrame;
  const VdbMedium& mM;
  Lane mL[kWidth];
  unsigned mBusy = 0;
};

std::unique_ptr<RunLanes> VdbMedium::runLanes(const StepSpec& spec) const {
  if (spec.type != IntegratorType::Sharma || mInterp != VdbInterpolation::Tricubic || !gTricubicQuad) return nullptr;
  return std::make_unique<Lanes>(*this);
}

std::size_t VdbMedium::memoryBytes() const {
  return sizeof(*this) + mGrid->memUsage() + mMask->memUsage() + brickBytes();
}

namespace {

struct PastTheEnd : std::exception {
  const char* what() const noexcept override { return "the file ends before the data it declares"; }
};

/// The bytes of a .vdb file as a stream that throws on any read or seek past their end, so that
/// OpenVDB never goes on with a value a failed read left unset (OpenVDB 10's bloscFromStream
/// does, on a truncated file).
class BoundedBuffer : public std::streambuf {
 public:
  BoundedBuffer(const char* data, std::size_t size) {
    char* p = const_cast<char*>(data);  // read only: no put area
    setg(p, p, p + size);
  }

 protected:
  int_type underflow() override { throw PastTheEnd(); }
  pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode) override {
    const off_type size = egptr() - eback();
    const off_type base = dir == std::ios_base::beg ? 0 : dir == std::ios_base::cur ? gptr() - eback() : size;
    if (off > size || off < -size || base + off < 0 || base + off > size) throw PastTheEnd();
    setg(eback(), eback() + base + off, egptr());
    return pos_type(base + off);
  }
  pos_type seekpos(pos_type p, std::ios_base::openmode m) override {
    return seekoff(off_type(p), std::ios_base::beg, m);
  }
};

}  // namespace

openvdb::FloatGrid::Ptr readVdbGridFromBytes(const char* data, std::size_t size, const std::string& path,
                                             const std::string& gridName) {
  openvdb::initialize();
  (void)vdbGuardCalls();  // links the checked block reader (vdb_guard.cpp) into every program
  openvdb::GridPtrVecPtr grids;
  try {
    BoundedBuffer buffer(data, size);
    std::istream in(&buffer);
    in.exceptions(std::ios::failbit | std::ios::badbit);
    openvdb::io::Stream stream(in, false);
    grids = stream.getGrids();
  } catch (const PastTheEnd& e) {
    throw Error(path + ": not a readable .vdb file (" + std::to_string(size) + " bytes: " + e.what() +
                "; truncated?)");
  } catch (const std::exception& e) {
    throw Error(path + ": not a readable .vdb file (" + e.what() + ")");
  }
  openvdb::GridBase::Ptr base;
  std::string names;
  for (const auto& g : *grids) {
    if (!g) continue;
    // Two grids of one name: which one a reader takes is OpenVDB's choice, not the user's.
    if (g->getName() == gridName && base)
      throw Error(path + ": two grids named \"" + gridName + "\"; rename one (grin reads one grid by name)");
    if (!base && g->getName() == gridName) base = g;
    names += (names.empty() ? "\"" : ", \"") + g->getName() + "\"";
  }
  if (!base)
    throw Error(path + ": no grid named \"" + gridName + "\" (grids in the file: " +
                (names.empty() ? std::string("none") : names) + ")");
  auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(base);
  if (!grid)
    throw Error(path + ": grid \"" + gridName + "\" has type " + base->type() +
                "; a refractive index grid must be a FloatGrid (float scalar)");
  checkIndexGrid(*grid, path + ": grid \"" + gridName + "\"");
  checkAxisAlignedTransform(grid->transform(), path + ": grid \"" + gridName + "\"");
  openvdb::tools::prune(grid->tree());  // constant leaves become tiles
  return grid;
}

openvdb::FloatGrid::Ptr readVdbGrid(const std::string& path, const std::string& gridName) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw Error(path + ": is a folder, not a .vdb file");
  if (!std::filesystem::exists(path, ec)) throw Error(path + ": cannot open the .vdb file: no such file");
  if (!std::filesystem::is_regular_file(path, ec))
    throw Error(path + ": not a regular file (a .vdb must be a file of known length)");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path + ": cannot open the .vdb file: " + std::strerror(errno));
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) throw Error(path + ": cannot open the .vdb file: " + ec.message());
  std::string bytes;
  try {
    bytes.resize(size);
  } catch (const std::bad_alloc&) {
    throw Error(path + ": " + std::to_string(size) + " bytes do not fit in memory");
  }
  in.read(bytes.data(), static_cast<std::streamsize>(size));
  if (static_cast<std::uintmax_t>(in.gcount()) != size) throw Error(path + ": read error");
  return readVdbGridFromBytes(bytes.data(), bytes.size(), path, gridName);
}

void writeVdbGrid(const openvdb::GridBase::ConstPtr& grid, const std::string& path) {
  openvdb::initialize();
  writeAtomically(path, "the .vdb file", [&](const std::string& tmp) {
    try {
      openvdb::io::File file(tmp);
      openvdb::GridCPtrVec grids{grid};
      file.write(grids);
      file.close();
    } catch (const std::exception& e) {
      throw Error(path + ": cannot write the .vdb file (" + e.what() + ")");
    }
    return true;
  });
}

MediumPtr VdbMedium::fromJson(const Field& f) {
  f.allowOnly({"type", "file", "grid", "interpolation", "made_by", "gradient", "gradient_grid"});
  const Field file = f.at("file");
  const std::filesystem::path p = file.inputPath();
  const std::string gridName = f.has("grid") ? f.at("grid").string() : std::string("n");
  VdbInterpolation interp = VdbInterpolation::Tricubic;
  if (f.has("interpolation") && !parseInterpolation(f.at("interpolation").string(), interp))
    f.at("interpolation").fail("unknown interpolation \"" + f.at("interpolation").string() +
                               "\" (known: trilinear, tricubic)");
  // A grid made by a command (not shipped): the message says how to make it.
  std::error_code ec;
  if (f.has("made_by") && !std::filesystem::exists(p, ec))
    file.fail(p.string() + ": no such file; make it with: " + f.at("made_by").string());
  openvdb::FloatGrid::Ptr grid;
  std::shared_ptr<VdbMedium> medium;
  try {
    grid = readVdbGrid(p.string(), gridName);
    medium = std::make_shared<VdbMedium>(grid, interp, p.string() + ": grid \"" + gridName + "\"");
  } catch (const Error& e) {
    (f.has("grid") && std::string(e.what()).find("no grid named") != std::string::npos ? f.at("grid")
                                                                                       : file)
        .fail(e.what());
  }
  // grad n: the kernel's own ("derived"), a Vec3 grid in the file ("stored"), or one made now
  // from n by a stencil (stored_gradient.h).
  const std::string how = f.has("gradient") ? f.at("gradient").string() : std::string("derived");
  if (how == "derived") {
    if (f.has("gradient_grid")) f.at("gradient_grid").fail("is read only with \"gradient\": \"stored\"");
    return medium;
  }
  GradientStencil st;
  openvdb::Vec3SGrid::Ptr grad;
  if (how == "stored") {
    const std::string gname = f.has("gradient_grid") ? f.at("gradient_grid").string() : std::string(kGradientGridName);
    try {
      grad = readGradientGrid(p.string(), gname);
    } catch (const Error& e) {
      (f.has("gradient_grid") ? f.at("gradient_grid") : f.at("gradient")).fail(e.what());
    }
  } else if (parseGradientStencil(how, st)) {
    grad = gradientGrid(*grid, st);
  } else {
    f.at("gradient").fail("unknown gradient \"" + how + "\" (known: derived, stored, central2, central4)");
  }
  return std::make_shared<StoredGradientMedium>(medium, grad, p.string() + ": gradient");
}

}  // namespace grin
