#pragma once
#include <CLI/CLI.hpp>

#include <string>

namespace grin::apps {

struct RenderOptions {
  std::string scene, outDir;
  long long photons = 100000;
  long long seed = -1;       ///< < 0: the scene's
  int threads = 0;
  double step = 0;           ///< > 0: replaces the scene's integrator step
  long long paths = 0;       ///< photon paths to write as VTP (0: none)
  // Cameras (docs/rendering.md): replace the scene's camera_settings.
  double quality = 0;        ///< > 0: target relative noise of the progressive passes
  double timeBudget = 0;     ///< > 0: seconds for the progressive passes of each camera
  int passes = 0;            ///< > 0: exactly this many progressive passes
  bool kNearest = false;     ///< the k-nearest estimate (biased) instead of progressive passes
  double maxMemoryGB = 4.0;  ///< refuse runs estimated to need more
  bool overwrite = false, quiet = false;
};

/// Registers `grin render SCENE -o DIR`: photons from the scene's sources to its receivers;
/// per receiver an EXR (linear float), a VTI and a tone-mapped PNG, plus summary.json.
CLI::App* addRender(CLI::App& app, RenderOptions& options);
int runRender(const RenderOptions& options);

struct CompareOptions {
  std::string a, b, png, json, labelA = "a", labelB = "b";
  bool overwrite = false;
};
/// Registers `grin compare A.exr B.exr`: relative L2 difference of two receiver images against
/// their photon noise; a side-by-side PNG with the difference, a JSON of the figures.
CLI::App* addCompare(CLI::App& app, CompareOptions& options);
int runCompare(const CompareOptions& options);

}  // namespace grin::apps
