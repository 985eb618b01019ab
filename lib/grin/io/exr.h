/// @file exr.h
/// @brief Linear float images as OpenEXR files (scan lines, 32-bit float channels, ZIP).
///
/// Row 0 is the top of the picture (EXR's convention); callers with images whose row 0 is at
/// the bottom (receiver grids along +v) flip when they fill the channels.
#pragma once

#include <string>
#include <vector>

namespace grin {

struct ExrChannel {
  std::string name;          ///< e.g. "Y", "irradiance"
  std::vector<float> pixels; ///< width * height, row-major, row 0 at the top
};

/// Writes the channels whole or not at all (writeAtomically). Throws grin::Error naming `path`.
void writeExr(const std::string& path, int width, int height, const std::vector<ExrChannel>& channels);

/// Reads every channel of a scan-line EXR as float. Throws grin::Error naming `path`.
std::vector<ExrChannel> readExr(const std::string& path, int& width, int& height);

}  // namespace grin
