#pragma once
// Grid stepping against OpenVDB's plain sampler path, shared by
// `grin bench vdb` (section 1) and `grin bench limits`.
//
// What is compared, and how (the definition of "tricubic >= 3x the plain sampler"):
//  - the same grid: the clad demo fiber (n 1.5 on the axis, 1.45 at 0.5 mm and beyond)
//    voxelized at h = 0.02 mm over one pitch (1.25 M active voxels);
//  - the same ray and the same work: 2000 fixed Sharma steps of dt = pitch / 2000 / n0 from
//    r = (0.2, 0.05, 0.1) along (0.03, 0.1, 1), 3 evaluations of n and grad n a step, for every
//    row; the rows differ only in how an evaluation is made. So: the same step count, not the
//    same accuracy (each row's end point is printed beside its rate, as its distance from the
//    analytic medium's end point after the same steps);
//  - the plain path: OpenVDB's GridSampler<ConstAccessor, BoxSampler> on the n grid, and on a
//    Vec3SGrid of grad n beside it holding the analytic gradient at the voxels (its best case),
//    called through the same Sharma step template as grin's media;
//  - rates are steps per CPU second of the measuring thread; the rows are timed in turns
//    (round-robin, `rounds` rounds), so a change of the machine's load during the run affects
//    every row alike and the ratios hold better than the rates.
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "grin/media/voxelize.h"
#include "grin/medium.h"
#include "grin/vec3.h"

namespace grin::apps {

/// The clad demo fiber (n 1.50 on the axis, 1.45 at 0.5 mm and beyond): its axial n, its
/// gradient constant g, and its voxelization at h over one pitch (clad at 1.45), the grid of
/// both `grin bench vdb` and the grid stepping comparison.
constexpr double kCladFiberN0 = 1.5;
double cladFiberG();
VoxelizeOptions cladFiberVoxels(double h);
/// The comparison's ray in `fiber` (the clad fiber's medium): from r = (0.2, 0.05, 0.1) along
/// (0.03, 0.1, 1), 2000 Sharma steps of dt = pitch / 2000 / n0, about one pitch.
struct GridStepRay {
  RayState s0;
  IndexSample S0;
  int steps = 2000;
  double dt = 0;
};
GridStepRay gridStepRay(const Medium& fiber);

/// The same ray in this many steps (a render's step: 50 a pitch, 12 voxels), rows keyed with
/// the suffix, for the analytic medium, both kernels and the plain BoxSampler path.
constexpr int kCoarseSteps = 50;
inline constexpr const char* kCoarseSuffix = "_50_steps";

struct GridStepRow {
  std::string key;    ///< JSON key: "vdb_tricubic", "openvdb_box_sampler", ...
  std::string label;  ///< printed name
  double stepsPerSecond = 0;
  std::int64_t steps = 0;
  double cpuSeconds = 0;
  Vec3 end;           ///< end point after the ray's steps
};

struct GridStepOptions {
  double seconds = 1.0;  ///< CPU time per row over all rounds
  int rounds = 5;
  /// Also the accessor paths (grin's path before bricks) and OpenVDB's QuadraticSampler.
  bool all = true;
};

struct GridStepResult {
  double voxelSize = 0, dt = 0, voxelizeSeconds = 0;
  std::uint64_t activeVoxels = 0;
  int stepsPerRay = 0, rounds = 0;
  std::vector<GridStepRow> rows;
  nlohmann::json extra;  ///< bricks and stored-gradient memory figures
  const GridStepRow* row(const std::string& key) const;
  double rate(const std::string& key) const;
};

GridStepResult measureGridSteps(const GridStepOptions& options);
/// Prints the table (rate, ratio to the plain path, end-point deviation).
void printGridSteps(const GridStepResult& r);
/// {"voxel_size", "steps_per_second": {key: rate}, "end_deviation": {key: mm},
///  "ratio_tricubic_vs_plain", ...} (the layout `grin bench vdb` has written since it began).
nlohmann::json gridStepsJson(const GridStepResult& r);

/// The grid route as its grid outgrows the caches: the clad fiber voxelized at several voxel
/// sizes (some 1e5 to 1e8 active voxels), many rays spread over its core so that together they
/// read the whole grid, each ray one pitch of fixed Sharma steps. Two step sizes in voxels, the
/// same at every voxel size so that only the working set changes: 0.3 of a voxel (consecutive
/// evaluations in one brick) and 12 voxels (a render's step: a new brick at almost every
/// evaluation). The first pass over the rays builds the bricks it meets ("cold"); the second
/// reads them built ("warm"), from memory when they outgrow the caches.
struct GridCacheRow {
  double voxelSize = 0;
  std::uint64_t activeVoxels = 0;
  std::size_t gridBytes = 0, brickBytes = 0;
  std::string kernel;         ///< "trilinear" or "tricubic"
  double voxelsPerStep = 0;   ///< the step's length in voxels
  int rays = 0;
  std::int64_t steps = 0;     ///< steps of one pass
  double coldStepsPerSecond = 0, warmStepsPerSecond = 0;
  /// Warm, 8 rays a stage at a time (a wavefront), without and with each stage's values
  /// prefetched (VdbMedium::prefetch); their end points bitwise the plain loop's.
  double wavefrontStepsPerSecond = 0, prefetchStepsPerSecond = 0;
  bool wavefrontBitwise = false;
  double voxelizeSeconds = 0;
};
struct GridCacheOptions {
  std::vector<double> voxelSizes{0.04, 0.02, 0.01, 0.005};
  int rays = 2000;            ///< rays of the 12-voxel rows (the 0.3-voxel rows take a tenth)
};
std::vector<GridCacheRow> measureGridCache(const GridCacheOptions& options);
void printGridCache(const std::vector<GridCacheRow>& rows);
nlohmann::json gridCacheJson(const std::vector<GridCacheRow>& rows);

}  // namespace grin::apps
