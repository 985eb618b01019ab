#include "grin/file.h"

#include <filesystem>
#include <fstream>

#include "grin/error.h"

namespace grin {

void writeAtomically(const std::string& path, const std::string& what,
                     const std::function<bool(const std::string& tmp)>& write) {
  namespace fs = std::filesystem;
  const fs::path target(path);
  const fs::path tmp = target.parent_path() / (".~" + target.filename().string() + ".partial" +
                                               target.extension().string());
  std::error_code ec;
  bool ok = false;
  try {
    ok = write(tmp.string()) && fs::exists(tmp, ec);
  } catch (...) {
    fs::remove(tmp, ec);
    throw;
  }
  if (!ok) {
    fs::remove(tmp, ec);
    throw Error(path + ": could not write " + what);
  }
  fs::rename(tmp, target, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw Error(path + ": could not move the finished file into place: " + ec.message());
  }
}

void writeTextAtomically(const std::string& path, const std::string& text) {
  writeAtomically(path, "the file", [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    out << text;
    return static_cast<bool>(out);
  });
}

}  // namespace grin
