/// @file image.h
/// @brief Pictures of results as PNG (through VTK's PNG writer): a side view of ray paths
/// coloured by n, with a labelled colour bar.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "grin/io/picture.h"
#include "grin/tracer.h"

namespace grin::vtk {

using grin::ColourBar;
using grin::colormap;
using grin::figure;
using grin::picture;
using grin::RGBImage;

/// Draws the paths projected onto the (axisH, axisV) plane of `bounds` (axis 0 = x, 1 = y,
/// 2 = z), coloured by the refractive index, with a colour bar labelled with the range of n.
RGBImage plotPaths(const std::vector<RayPath>& paths, const Box& bounds, int axisH, int axisV,
                   int width = 1200);

/// Writes a PNG through a temporary file renamed into place. Throws grin::Error.
void writePNG(const RGBImage& image, const std::string& path);

}  // namespace grin::vtk
