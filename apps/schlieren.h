#pragma once
#include <CLI/CLI.hpp>

#include <string>

namespace grin::apps {

struct SchlierenOptions {
  std::string scene, outDir, integrator;
  double step = 0;
  int threads = 0;
  double maxMemoryGB = 4.0;  ///< --max-memory (apps/checks.h)
  bool overwrite = false, quiet = false;
};

/// Registers `grin schlieren SCENE.json -o DIR`: the scene's parallel beam through its medium,
/// every ray traced on its curved path; deflection, shadowgraph, schlieren, BOS and interferogram
/// images (EXR, VTI, PNG) and summary.json (docs/flow-imaging.md).
CLI::App* addSchlieren(CLI::App& app, SchlierenOptions& options);
int runSchlieren(const SchlierenOptions& options);

}  // namespace grin::apps
