// libFuzzer target: the scene parser (docs/fuzzing.md). Any input is a scene or a grin::Error.
#include <cstddef>
#include <cstdint>
#include <string>

#include "grin/error.h"
#include "grin/scene.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    grin::parseScene(text, "<fuzz>");
  } catch (const grin::Error&) {
  }
  return 0;
}
