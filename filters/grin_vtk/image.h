/// @file image.h
/// @brief Pictures of results as PNG (through VTK's PNG writer): a side view of ray paths
/// coloured by n, with a labelled colour bar.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "grin/tracer.h"

namespace grin::vtk {

struct RGBImage {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;  ///< row 0 at the top
  RGBImage(int w, int h, std::uint8_t fill = 255) : width(w), height(h), rgb(std::size_t(w) * h * 3, fill) {}
  void blend(int x, int y, const std::uint8_t c[3], double alpha);
  /// Draws text in a 5x7 pixel font (printable ASCII), `scale` px a dot, 6 x scale px a character.
  void text(int x, int y, const std::string& s, int scale = 2);
};

/// The viridis-like colour of u in [0, 1].
void colormap(double u, std::uint8_t out[3]);

/// Draws the paths projected onto the (axisH, axisV) plane of `bounds` (axis 0 = x, 1 = y,
/// 2 = z), coloured by the refractive index, with a colour bar labelled with the range of n.
RGBImage plotPaths(const std::vector<RayPath>& paths, const Box& bounds, int axisH, int axisV,
                   int width = 1200);

/// The colour scale of a figure's bar.
enum class ColourBar { None, Grey, Viridis };

/// `picture` framed for reading: `title` above it and, for a bar, a colour bar beside it from lo
/// (bottom) to hi (top) with both values and `units` written on it. Text grows with the picture.
RGBImage figure(const RGBImage& picture, const std::string& title, ColourBar bar, double lo, double hi,
                const std::string& units);

/// Writes a PNG through a temporary file renamed into place. Throws grin::Error.
void writePNG(const RGBImage& image, const std::string& path);

}  // namespace grin::vtk
