// libFuzzer target: the .vdb reader and the grid medium built from it (docs/fuzzing.md).
#include <cstddef>
#include <cstdint>

#include "grin/error.h"
#include "grin/media/vdb.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    auto grid = grin::readVdbGridFromBytes(reinterpret_cast<const char*>(data), size, "<fuzz>", "n");
    grin::VdbMedium m(grid, grin::VdbInterpolation::Tricubic, "<fuzz>");
    grin::IndexSample s;
    m.eval(grin::Vec3(0.5, 0.5, 0.5), s);
  } catch (const grin::Error&) {
  }
  return 0;
}
