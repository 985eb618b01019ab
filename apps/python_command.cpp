// The commands written in Python run as `python -m grin.<module>`: this side only finds the
// interpreter and the package and hands over the arguments unchanged, so the option parsing, the
// checks and the messages are the module's own.
#include "python_command.h"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>

namespace fs = std::filesystem;

#ifndef GRIN_PYTHON_EXECUTABLE
#define GRIN_PYTHON_EXECUTABLE "python3"
#endif
#ifndef GRIN_PYTHON_PATH
#define GRIN_PYTHON_PATH ""
#endif

namespace grin::apps {

int execPythonModule(const char* argv0, const std::string& module, const std::vector<std::string>& args) {
  std::string py = GRIN_PYTHON_EXECUTABLE;
  if (const char* p = std::getenv("GRIN_PYTHON"); p && *p) py = p;
  std::error_code ec;
  fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (ec) self = fs::absolute(argv0, ec);
  setenv("GRIN_EXE", self.c_str(), 1);
  std::string path = GRIN_PYTHON_PATH;
  if (const char* old = std::getenv("PYTHONPATH"); old && *old) path += (path.empty() ? "" : ":") + std::string(old);
  if (!path.empty()) setenv("PYTHONPATH", path.c_str(), 1);
  std::vector<std::string> all = {py, "-m", module};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> cargs;
  for (std::string& s : all) cargs.push_back(s.data());
  cargs.push_back(nullptr);
  std::fflush(stdout);
  execvp(py.c_str(), cargs.data());
  std::fprintf(stderr, "grin: error: cannot run %s (the Python of this build, for %s): %s; set GRIN_PYTHON "
                       "to a Python with numpy, scipy, matplotlib and vtk (scripts/setup makes .venv/)\n",
               py.c_str(), module.c_str(), std::strerror(errno));
  return 1;
}

}  // namespace grin::apps
