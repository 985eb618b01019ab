/// @file vdb.h
/// @brief The grid medium: n in a sparse OpenVDB FloatGrid, the tree as acceleration structure.
///
/// n is the grid's value field (active and inactive values alike: the tree's getValue), its
/// background the index of the surrounding medium. Voxel values sit at integer index coordinates
/// (OpenVDB's convention); the grid's transform must be a positive scale along each axis plus a
/// translation: the voxels may be boxes (dx, dy, dz), as CFD grids are, or cubes.
///
/// Weak fields: a grid may store the deviation from a reference index instead of n itself (the
/// grid's double metadata "grin_reference_index", n = reference + value; absent: 0). Air flows
/// perturb n by 1e-6 .. 1e-4 on top of 1.0003: as floats of n those keep 1 to 3 digits (the
/// float step near 1 is 1.2e-7), as floats of n - 1.0003 all seven. The kernel adds the reference
/// in double after interpolating the stored values.
///
/// Interpolation, chosen per medium:
///  - trilinear: the 2x2x2 stencil; n is C0, grad n (the exact derivative of the same kernel)
///    jumps at every voxel face;
///  - tricubic: Catmull-Rom in each axis over the 4x4x4 stencil. It interpolates the voxel values,
///    reproduces quadratics, and is C1: grad n (again the exact derivative of the same kernel) is
///    continuous, so the ray's curvature is continuous.
/// n and grad n always come from one kernel, so they agree.
///
/// Acceleration (docs/method.md section 4): a mask of "varying cells" is built once. The index cell
/// c = [c, c+1)^3 is varying when the kernel's stencil for points in it holds two different
/// values; found exactly as (a) both voxels of every face-adjacent pair of different values,
/// (b) dilated by the stencil's reach (1 cell trilinear, 2 tricubic). Everywhere else n is
/// exactly constant. transferLimit() at a point of a constant cell marches the straight line
/// through the mask tree with OpenVDB's hierarchical DDA (nodes, then voxels, in index space,
/// clipped to the mask's bounding box) and returns {the exact t where it enters the first varying
/// cell, straight}; the tracer takes one straight segment there. Inside varying cells the
/// tracer takes curved steps. A ray thus pays for the varying cells it crosses, not its length.
///
/// Region boundaries: region() is 1 in varying cells, 0 in constant ones, and regionLevel() is
/// the signed distance to the surface between them (clamped at one voxel), so the tracer lands a
/// curved step that leaves the varying cells exactly on that surface and goes on straight.
///
/// Speed: every 8^3 block of cells that holds a varying cell gets, the first time a ray needs
/// it, a dense brick of the voxel values it reads, the block plus an apron of one voxel below
/// and two above (11^3 floats), and a byte per cell (with an apron of one) of varying /
/// deep-inside flags (and per block, beside its slot, whether all its cells are deep inside, so
/// that a step's end there reads no flag). A per-thread cache of
/// the current brick (one compare when consecutive evaluations stay in the block) makes every
/// stencil a set of contiguous rows read straight from memory: no accessor, no leaf-boundary
/// case. The kernel works on differences from the stencil's own voxel in float SIMD (exact
/// differences of nearby floats, so no accuracy is lost against the float storage). Blocks
/// without a brick are constant: their one value is cached instead. Tricubic: every evaluation
/// contracts the cell's 64 values directly (16 rows of 4 along z, y then x then z, the x and y
/// weights shared by n and the three derivatives), with nothing kept between evaluations: a
/// fixed step of the usual size (a fiftieth of a pitch is ten voxels and more) lands in a new
/// cell at almost every stage, so a per-cell polynomial would be made for one use. Results are
/// a function of the point alone. The two evaluations of a Sharma step that do not depend on each
/// other (its last stage and its end point) are one call; tricubic, on a CPU with AVX, their two
/// stencils go through one pass of eight-lane vectors (media/vdb_pair.h), each point in one half
/// with the one-point kernel's operations in its order, so the bits are the same and the two
/// chains of dependent operations run side by side. Rays in lanes (runLanes, on a CPU with
/// AVX-512F): Tracer::traceAll steps eight rays' runs together, each stage evaluating every
/// lane's point through a four-point kernel (a point in each 128-bit quarter of sixteen-lane
/// vectors, again the one-point kernel's operations in its order), each lane with its own block
/// cache and the run loop's checks; every path is the one-ray path bit for bit. The environment
/// variable GRIN_SIMD=none keeps the portable kernel, GRIN_SIMD=avx the AVX one and no lanes
/// (for comparisons).
#pragma once

#include <openvdb/openvdb.h>

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "grin/media/dense.h"
#include "grin/medium.h"

namespace grin {

namespace vdb_detail {
struct LanePoints;  // media/vdb_pair.h
}

enum class VdbInterpolation { Trilinear, Tricubic };
const char* interpolationName(VdbInterpolation);
/// Parses "trilinear" | "tricubic"; false on an unknown name.
bool parseInterpolation(const std::string& name, VdbInterpolation& out);

class Field;

class VdbMedium final : public Medium {
 public:
  /// Takes the grid (shared, read only). Throws grin::Error (prefixed by `label`) on a rotated,
  /// sheared or mirrored transform, or NaN / non-positive values (background included).
  VdbMedium(openvdb::FloatGrid::ConstPtr grid, VdbInterpolation interp,
            const std::string& label = "grid");
  /// From a scene file's "vdb" medium entry (docs/scene-format.md): the grid read from its file
  /// (relative to the scene's folder), with grad n derived by the kernel, read from a stored
  /// Vec3 grid or made by a stencil (a StoredGradientMedium then).
  static MediumPtr fromJson(const Field& f);

  std::string kind() const override { return "vdb"; }
  bool sample(const Vec3& r, double wavelength, IndexSample& out) const override;
  TransferLimit transferLimit(const RayState& s, const IndexSample& S,
                              double wavelength) const override;
  /// 1 in a varying cell, 0 in a constant one.
  int region(const Vec3& r) const override { return varyingAt(r) ? 1 : 0; }
  /// Signed world distance from r to the surface between varying and constant cells, clamped
  /// to one voxel: negative inside region `reg`, positive outside, continuous.
  double regionLevel(int reg, const Vec3& r) const override;
  StepResult transfer(const RayState& s0, const IndexSample& S0, double dt,
                      const StepSpec& spec) const override;
  /// The run of steps with the step, the limit and the region level called directly (the class
  /// is final), one loop per integrator: each step as transfer() takes it, bit for bit.
  std::int64_t advance(RayState& st, IndexSample& S, const StepSpec& spec, const StepRun& run,
                       std::int64_t& evaluations) const override;
  /// Tricubic Sharma runs, where the CPU has AVX-512F: lanes of eight rays whose stages are
  /// evaluated four points at a time by the four-point kernel (vdb_pair.h). Null otherwise.
  std::unique_ptr<RunLanes> runLanes(const StepSpec& spec) const override;
  std::size_t memoryBytes() const override;

  /// n and grad n by the medium's kernel (the fast path the integrators use: bricks).
  bool eval(const Vec3& r, IndexSample& out) const;
  /// The same kernel read through a per-thread OpenVDB ValueAccessor and the leaf buffers (the
  /// path before bricks; kept so that `grin bench vdb` measures both in one run). Equal to
  /// eval() to float rounding.
  bool evalByAccessor(const Vec3& r, IndexSample& out) const;
  /// A Sharma step evaluated through evalByAccessor (for the benchmark).
  StepResult transferByAccessor(const RayState& s0, const IndexSample& S0, double dt) const;
  /// Asks the memory for the voxel values eval(r) will read (a hint: no result changes), so that
  /// a tracer holding several rays can have their next points' values fetched at once while it
  /// works on the others. A grid larger than the caches costs a trip to memory at almost every
  /// evaluation of a long step; one ray waits for each in turn, several rays overlap them.
  /// Does nothing where the block's brick is not built yet or r is outside the grid's range.
  void prefetch(const Vec3& r) const;
  /// True when the index cell holding r is varying (curved steps there).
  bool varyingAt(const Vec3& r) const;
  /// World distance along the unit direction u from r to the first varying cell (r in a
  /// constant cell), +inf when the line meets none.
  double distanceToVarying(const Vec3& r, const Vec3& u) const;

  const openvdb::FloatGrid& grid() const { return *mGrid; }
  const openvdb::MaskGrid& varyingMask() const { return *mMask; }
  VdbInterpolation interpolation() const { return mInterp; }
  /// The smallest of the three spacings (the voxel size of a cubic grid).
  double voxelSize() const { return mH; }
  /// The voxel's edges along x, y and z (world units).
  const Vec3& spacing() const { return mSpacing; }
  double background() const { return mBg; }
  /// The reference index added to every stored value (0: the grid stores n).
  double reference() const { return mRef; }
  std::uint64_t activeVoxelCount() const { return mGrid->activeVoxelCount(); }
  /// Bytes of the bricks and flags (the speed's price in memory), included in memoryBytes().
  std::size_t brickBytes() const;
  /// Blocks that may get a brick (those holding a varying cell), and those built so far.
  std::size_t brickCount() const { return mBrickIndex.size(); }
  std::size_t bricksBuilt() const { return mBuilt.load(std::memory_order_relaxed); }
  /// Entries of the array that finds a block's brick (0: the grid's blocks spread too far for
  /// one, and a hash finds them).
  std::size_t blockArrayEntries() const { return mDenseSlots.size(); }

  /// Brick geometry: values for block voxels -1 .. 9 per axis, flags for cells -1 .. 8.
  static constexpr int kB = 11, kBrick = kB * kB * kB, kF = 10, kFlags = kF * kF * kF;
  struct BlockRef;  // per-thread cache entry (vdb.cpp)
  struct Brick;     // values and flags of one block (vdb.cpp)
  ~VdbMedium() override;
  VdbMedium(const VdbMedium&) = delete;
  VdbMedium& operator=(const VdbMedium&) = delete;

 private:
  void buildMask(const std::string& label);
  void indexBricks();
  const Brick& brick(std::uint32_t slot, const openvdb::Coord& origin) const;
  /// The brick slot of the block whose origin is (kx, ky, kz), or kNoSlot (a constant block).
  std::uint32_t slotOf(int kx, int ky, int kz) const;
  void lookupBlock(const openvdb::Coord& key, BlockRef& ref) const;
  template <class Ref> bool evalIn(const Vec3& r, IndexSample& out, Ref& ref) const;
  /// Makes the block of cell (cx, cy, cz) the one `ref` holds (one compare when it already is).
  template <class Ref> void holdBlock(int cx, int cy, int cz, Ref& ref) const;
  struct PointEval;  // the integrators' evaluator (vdb.cpp)
  class Lanes;       // runLanes' lanes (vdb.cpp)
  /// varyingAt, regionLevel and transferLimit through the block cache `ref` (theirs: the
  /// thread's), so that rays stepped side by side each keep their own block.
  template <class Ref> bool varyingIn(const Vec3& r, Ref& ref) const;
  template <class Ref> double regionLevelIn(int reg, const Vec3& r, Ref& ref) const;
  template <class Ref> TransferLimit transferLimitIn(const RayState& s, Ref& ref) const;
  /// n and grad n at the points which[0..n) of p (cells and fractions found), point which[k]
  /// through the block cache refs[k] into out[which[k]], each with the bits evalIn gives it;
  /// the mask (bit which[k]) of those evalIn would return true for.
  unsigned evalPoints(const vdb_detail::LanePoints& p, const int* which, int n, IndexSample* out,
                      BlockRef* const* refs) const;
  /// The trilinear kernel's 2x2x2 voxel values of cell (cx, cy, cz), from the brick `ref` holds.
  template <class Ref> void trilinearValues(int cx, int cy, int cz, const Ref& ref, double (&v)[2][2][2]) const;
  double slowLevel(const openvdb::Coord& c, const Vec3& f) const;
  Vec3 toIndex(const Vec3& r) const { return timesEach(r - mOrigin, mInvH); }

  openvdb::FloatGrid::ConstPtr mGrid;
  openvdb::MaskGrid::Ptr mMask;
  VdbInterpolation mInterp;
  Vec3 mOrigin;          ///< world position of index (0, 0, 0)
  Vec3 mSpacing{1, 1, 1};  ///< voxel edges along x, y, z
  Vec3 mInvH{1, 1, 1};     ///< their inverses: index units per world unit
  Vec3 mAspect{1, 1, 1};   ///< mH / spacing, per axis
  double mH = 1;           ///< the smallest spacing: the unit of the region level and the mask's lines
  double mBg = 1;
  double mRef = 0;       ///< n = mRef + stored value
  openvdb::CoordBBox mMaskBox;  ///< bounding box of the varying cells (empty: none)
  std::unordered_map<std::uint64_t, std::uint32_t> mBrickIndex;  ///< block key -> slot
  /// The same as an array over the blocks' bounding box (empty where that would be large):
  /// slot of block (bx, by, bz) (origin / 8), or kNoSlot.
  std::vector<std::uint32_t> mDenseSlots;
  int mDenseMin[3] = {0, 0, 0}, mDenseDim[3] = {0, 0, 0};
  static constexpr std::uint32_t kNoSlot = 0xffffffffu;
  std::size_t denseIndex(int bx, int by, int bz) const {
    return (std::size_t(bx - mDenseMin[0]) * std::size_t(mDenseDim[1]) + std::size_t(by - mDenseMin[1])) *
               std::size_t(mDenseDim[2]) + std::size_t(bz - mDenseMin[2]);
  }
  /// Bricks, built on first use by whichever thread needs one (so memory follows the blocks
  /// that rays visit), published with compare-and-swap; read only after that.
  std::unique_ptr<std::atomic<const Brick*>[]> mSlots;
  /// Per slot, set with its brick: every cell of the block itself is deep inside the varying
  /// region (bit 1 of each of its flags). Kept apart from the bricks so that finding a block,
  /// which happens at almost every step, reads none of the brick's cache lines.
  std::unique_ptr<std::atomic<bool>[]> mDeep;
  mutable std::atomic<std::size_t> mBuilt{0};
  std::uint64_t mId;            ///< keys the per-thread accessor cache
};

/// Name of the grid metadata (double) holding the reference index of a deviation grid.
inline constexpr const char* kReferenceIndexMeta = "grin_reference_index";
/// The grid's reference index: n = reference + value (0 when the grid stores n itself).
double referenceIndex(const openvdb::GridBase& grid);
/// Sets (or, for 0, removes) the grid's reference index metadata.
void setReferenceIndex(openvdb::GridBase& grid, double reference);

/// Reads grid `gridName` from a .vdb file. Throws grin::Error naming the file and the grid on a
/// missing or corrupt file, a missing grid (listing those present), a grid that is not a
/// FloatGrid, or invalid values (NaN, n <= 0).
openvdb::FloatGrid::Ptr readVdbGrid(const std::string& path, const std::string& gridName);
/// readVdbGrid on the bytes of a .vdb file (`path` names it in messages). Any read past the end
/// of the bytes is an error: a truncated file never reaches OpenVDB's unchecked reads.
openvdb::FloatGrid::Ptr readVdbGridFromBytes(const char* data, std::size_t size, const std::string& path,
                                             const std::string& gridName);
/// Calls so far of grin's checked replacement for OpenVDB 10's io::bloscFromStream
/// (media/vdb_guard.cpp), which checks each block's declared size before it reads the block.
std::uint64_t vdbGuardCalls();
/// Calls so far of grin's checks in front of OpenVDB 10's readers of a file's variable-length
/// fields (metadata, grid descriptors, transforms, the grid count; media/vdb_guard.cpp), which
/// refuse a length longer than the rest of the file before OpenVDB allocates it.
std::uint64_t vdbHeaderGuardCalls();
/// Grids whose tree topology grin has checked so far before OpenVDB 10 read it (media/vdb_guard.cpp:
/// the library leaks the nodes it has made when a topology read throws).
std::uint64_t vdbTopologyChecks();
/// Writes one grid to a .vdb file, whole or not at all (writeAtomically). Throws grin::Error.
void writeVdbGrid(const openvdb::GridBase::ConstPtr& grid, const std::string& path);
/// Throws grin::Error ("<label>: ...") unless the transform is a positive scale along each axis
/// and a translation (what VdbMedium, dense blocks and the readers take): it names a rotation or
/// shear, a mirror (a negative scale) and a non-linear transform apart. The scales may differ.
void checkAxisAlignedTransform(const openvdb::math::Transform& xf, const std::string& label);
/// The voxel's edges (dx, dy, dz) of such a transform; scales within 1e-9 of the x scale are
/// taken as equal to it (one spacing, cubic voxels).
openvdb::Vec3d gridSpacing(const openvdb::math::Transform& xf);
/// Throws grin::Error ("<label>: ...") if any index of the grid (reference + background, tiles,
/// voxels) is NaN, infinite or <= 0.
void checkIndexGrid(const openvdb::FloatGrid& grid, const std::string& label);

}  // namespace grin
