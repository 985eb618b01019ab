#pragma once
#include <string>
#include <vector>

namespace grin::apps {

/// Runs a command written in Python (`grin reconstruct`, `grin bench reconstruct`): replaces this
/// process with `PYTHON -m MODULE ARGS...`, PYTHON the interpreter the build was configured with
/// (GRIN_PYTHON overrides it), the package's folders of this build first on PYTHONPATH and this
/// program's path in GRIN_EXE (the module calls `grin convert`). Returns only on failure, with
/// the message printed and exit code 1.
int execPythonModule(const char* argv0, const std::string& module, const std::vector<std::string>& args);

}  // namespace grin::apps
