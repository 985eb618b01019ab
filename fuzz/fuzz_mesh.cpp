// libFuzzer target: the mesh loader (Assimp, then grin's checks; docs/fuzzing.md). The first
// byte picks the format (OBJ, PLY, STL), the rest is the file.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <fstream>
#include <string>

#include "grin/error.h"
#include "grin/geometry/mesh.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  static const char* kExt[3] = {".obj", ".ply", ".stl"};
  static const std::string base = "/tmp/grin_fuzz_mesh_" + std::to_string(::getpid());
  const std::string path = base + kExt[data[0] % 3];
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data + 1), static_cast<std::streamsize>(size - 1));
  }
  try {
    grin::loadMesh(path);
  } catch (const grin::Error&) {
  }
  ::unlink(path.c_str());
  return 0;
}
