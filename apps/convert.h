#pragma once
#include <CLI/CLI.hpp>

#include <string>
#include <vector>

namespace grin::apps {

struct ConvertOptions {
  std::string input, output, grid = "n", array = "density";
  std::string gradient;  ///< --gradient STENCIL: also write grad n as a Vec3 grid "grad_n"
  std::vector<double> voxelSize;  ///< json -> vdb: one size (cubic voxels) or three (dx, dy, dz)
  double background = -1, tolerance = 1e-7, minIndex = 0, K = NAN;
  double wavelength = NAN;  ///< vti -> vdb: K of dry air at this vacuum wavelength (nm), not -K
  std::vector<double> region;
  std::string reference;  ///< "" (json: n, vti: background), "background", "none" or a number
  double relativeTolerance = 1e-4;  ///< prune at most this of the field's largest |n - background|
  std::string edge = "linear";  ///< vti -> vdb: what the stencil reads beyond the image's faces
  double maxMemoryGB = 4.0;  ///< refuse grids estimated to need more
  bool overwrite = false, quiet = false;
};

/// Registers `grin convert` on the app: an analytic scene medium to .vdb (--voxel-size), a .vti
/// density to an index .vdb (Gladstone-Dale, -K), a .vdb index grid to .vti. Chosen by the
/// input's extension.
CLI::App* addConvert(CLI::App& app, ConvertOptions& options);
int runConvert(const ConvertOptions& options);

}  // namespace grin::apps
