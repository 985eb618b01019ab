/// @file picture.h
/// @brief RGB pictures of results, drawn without any library: a 5x7 bitmap font, a viridis-like
/// colour map, and figures (a title, the picture, a colour bar with its ends and units). The VTK
/// face writes them as PNG (grin_vtk/image.h); the Python module hands them to numpy.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace grin {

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

/// The colour scale of a picture and of a figure's bar.
enum class ColourBar { None, Grey, Viridis };

/// Picture of v (nx x ny, row 0 at the bottom, `scale` px a value) from lo to hi in grey (black
/// to white) or viridis; NaN is red.
RGBImage picture(const std::vector<double>& v, int nx, int ny, double lo, double hi, ColourBar bar, int scale);

/// `picture` framed for reading: `title` above it and, for a bar, a colour bar beside it from lo
/// (bottom) to hi (top) with both values and `units` written on it. Text grows with the picture.
RGBImage figure(const RGBImage& picture, const std::string& title, ColourBar bar, double lo, double hi,
                const std::string& units);

/// `picture` with `title` above it and, beside it, `key` (a legend drawn by the caller, e.g. a
/// colour wheel) with `caption` above the key.
RGBImage figure(const RGBImage& picture, const std::string& title, const RGBImage& key,
                const std::string& caption);

}  // namespace grin
