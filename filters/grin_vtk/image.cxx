#include "grin_vtk/image.h"

#include <vtkImageData.h>
#include <vtkPNGWriter.h>
#include <vtkSmartPointer.h>
#include <vtkUnsignedCharArray.h>
#include <vtkPointData.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "grin/error.h"
#include "grin/file.h"

namespace grin::vtk {

namespace {
// 5x7 glyphs, one byte a row, bit 4 the leftmost dot: printable ASCII (the symbols that titles
// and units use).
struct Glyph { char c; std::uint8_t rows[7]; };
const Glyph kFont[] = {
    {'0', {0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E}}, {'1', {0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E}},
    {'2', {0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F}}, {'3', {0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E}},
    {'4', {0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02}}, {'5', {0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E}},
    {'6', {0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E}}, {'7', {0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08}},
    {'8', {0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E}}, {'9', {0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C}},
    {'.', {0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C}}, {'-', {0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00}},
    {'+', {0x00, 0x04, 0x04, 0x1F, 0x04, 0x04, 0x00}}, {'=', {0x00, 0x00, 0x1F, 0x00, 0x1F, 0x00, 0x00}},
    {' ', {0, 0, 0, 0, 0, 0, 0}},
    {'A', {0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11}}, {'B', {0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E}},
    {'C', {0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E}}, {'D', {0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C}},
    {'E', {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F}}, {'F', {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10}},
    {'G', {0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F}}, {'H', {0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11}},
    {'I', {0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E}}, {'J', {0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C}},
    {'K', {0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11}}, {'L', {0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F}},
    {'M', {0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11}}, {'N', {0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11}},
    {'O', {0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E}}, {'P', {0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10}},
    {'Q', {0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D}}, {'R', {0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11}},
    {'S', {0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E}}, {'T', {0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04}},
    {'U', {0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E}}, {'V', {0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04}},
    {'W', {0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A}}, {'X', {0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11}},
    {'Y', {0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04}}, {'Z', {0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F}},
    {'a', {0x00, 0x00, 0x0E, 0x01, 0x0F, 0x11, 0x0F}}, {'b', {0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x1E}},
    {'c', {0x00, 0x00, 0x0E, 0x10, 0x10, 0x11, 0x0E}}, {'d', {0x01, 0x01, 0x0D, 0x13, 0x11, 0x11, 0x0F}},
    {'e', {0x00, 0x00, 0x0E, 0x11, 0x1F, 0x10, 0x0E}}, {'f', {0x06, 0x09, 0x08, 0x1C, 0x08, 0x08, 0x08}},
    {'g', {0x00, 0x00, 0x0F, 0x11, 0x0F, 0x01, 0x0E}}, {'h', {0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x11}},
    {'i', {0x04, 0x00, 0x0C, 0x04, 0x04, 0x04, 0x0E}}, {'j', {0x02, 0x00, 0x06, 0x02, 0x02, 0x12, 0x0C}},
    {'k', {0x10, 0x10, 0x12, 0x14, 0x18, 0x14, 0x12}}, {'l', {0x0C, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E}},
    {'m', {0x00, 0x00, 0x1A, 0x15, 0x15, 0x11, 0x11}}, {'n', {0x00, 0x00, 0x16, 0x19, 0x11, 0x11, 0x11}},
    {'o', {0x00, 0x00, 0x0E, 0x11, 0x11, 0x11, 0x0E}}, {'p', {0x00, 0x00, 0x1E, 0x11, 0x1E, 0x10, 0x10}},
    {'q', {0x00, 0x00, 0x0D, 0x13, 0x0F, 0x01, 0x01}}, {'r', {0x00, 0x00, 0x16, 0x19, 0x10, 0x10, 0x10}},
    {'s', {0x00, 0x00, 0x0E, 0x10, 0x0E, 0x01, 0x1E}}, {'t', {0x08, 0x08, 0x1C, 0x08, 0x08, 0x09, 0x06}},
    {'u', {0x00, 0x00, 0x11, 0x11, 0x11, 0x13, 0x0D}}, {'v', {0x00, 0x00, 0x11, 0x11, 0x11, 0x0A, 0x04}},
    {'w', {0x00, 0x00, 0x11, 0x11, 0x15, 0x15, 0x0A}}, {'x', {0x00, 0x00, 0x11, 0x0A, 0x04, 0x0A, 0x11}},
    {'y', {0x00, 0x00, 0x11, 0x11, 0x0F, 0x01, 0x0E}}, {'z', {0x00, 0x00, 0x1F, 0x02, 0x04, 0x08, 0x1F}},
    {'(', {0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02}}, {')', {0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08}},
    {'[', {0x0E, 0x08, 0x08, 0x08, 0x08, 0x08, 0x0E}}, {']', {0x0E, 0x02, 0x02, 0x02, 0x02, 0x02, 0x0E}},
    {'/', {0x00, 0x01, 0x02, 0x04, 0x08, 0x10, 0x00}}, {',', {0x00, 0x00, 0x00, 0x00, 0x0C, 0x04, 0x08}},
    {':', {0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x00}}, {';', {0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x04, 0x08}},
    {'_', {0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1F}}, {'%', {0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03}},
    {'\'', {0x0C, 0x04, 0x08, 0x00, 0x00, 0x00, 0x00}}, {'"', {0x0A, 0x0A, 0x0A, 0x00, 0x00, 0x00, 0x00}},
    {'<', {0x02, 0x04, 0x08, 0x10, 0x08, 0x04, 0x02}}, {'>', {0x08, 0x04, 0x02, 0x01, 0x02, 0x04, 0x08}},
    {'!', {0x04, 0x04, 0x04, 0x04, 0x04, 0x00, 0x04}}, {'?', {0x0E, 0x11, 0x01, 0x02, 0x04, 0x00, 0x04}},
    {'*', {0x00, 0x04, 0x15, 0x0E, 0x15, 0x04, 0x00}}, {'^', {0x04, 0x0A, 0x11, 0x00, 0x00, 0x00, 0x00}},
    {'|', {0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04}}, {'#', {0x0A, 0x0A, 0x1F, 0x0A, 0x1F, 0x0A, 0x0A}},
    {'~', {0x00, 0x00, 0x08, 0x15, 0x02, 0x00, 0x00}},
};
}  // namespace

void RGBImage::blend(int x, int y, const std::uint8_t c[3], double alpha) {
  if (x < 0 || y < 0 || x >= width || y >= height) return;
  std::uint8_t* p = &rgb[(std::size_t(y) * width + x) * 3];
  for (int k = 0; k < 3; ++k) p[k] = static_cast<std::uint8_t>(std::lround(p[k] * (1 - alpha) + c[k] * alpha));
}

void RGBImage::text(int x, int y, const std::string& s, int scale) {
  const std::uint8_t black[3] = {0, 0, 0};
  for (char ch : s) {
    for (const Glyph& g : kFont) {
      if (g.c != ch) continue;
      for (int r = 0; r < 7; ++r)
        for (int c = 0; c < 5; ++c)
          if (g.rows[r] & (0x10 >> c))
            for (int a = 0; a < scale; ++a)
              for (int b = 0; b < scale; ++b) blend(x + c * scale + a, y + r * scale + b, black, 1.0);
    }
    x += 6 * scale;
  }
}

void colormap(double u, std::uint8_t out[3]) {
  // Viridis sampled at nine points, linearly interpolated.
  static const double t[9][3] = {{68, 1, 84},    {71, 44, 122},  {59, 81, 139},
                                 {44, 113, 142}, {33, 144, 141}, {39, 173, 129},
                                 {92, 200, 99},  {170, 220, 50}, {253, 231, 37}};
  u = std::clamp(std::isfinite(u) ? u : 0.0, 0.0, 1.0) * 8.0;
  const int i = std::min(7, static_cast<int>(u));
  const double f = u - i;
  for (int k = 0; k < 3; ++k) out[k] = static_cast<std::uint8_t>(std::lround(t[i][k] * (1 - f) + t[i + 1][k] * f));
}

RGBImage plotPaths(const std::vector<RayPath>& paths, const Box& bounds, int axisH, int axisV,
                   int width) {
  const double spanH = bounds.hi[axisH] - bounds.lo[axisH];
  const double spanV = bounds.hi[axisV] - bounds.lo[axisV];
  const int margin = 20, bar = 190;
  const int plotW = width - 2 * margin - bar;
  int plotH = static_cast<int>(std::lround(plotW * spanV / spanH));
  double sx = plotW / spanH, sy = plotH / spanV;
  if (plotH < 120) { sy = 120 / spanV; plotH = 120; }  // stretch thin views vertically
  if (plotH > 1600) { plotH = 1600; sy = plotH / spanV; }
  RGBImage img(width, plotH + 2 * margin);
  const std::uint8_t grey[3] = {160, 160, 160};
  for (int x = margin; x <= margin + plotW; ++x) { img.blend(x, margin, grey, 1); img.blend(x, margin + plotH, grey, 1); }
  for (int y = margin; y <= margin + plotH; ++y) { img.blend(margin, y, grey, 1); img.blend(margin + plotW, y, grey, 1); }

  double nmin = INFINITY, nmax = -INFINITY;
  for (const RayPath& p : paths)
    for (double n : p.n) { nmin = std::min(nmin, n); nmax = std::max(nmax, n); }
  if (!(nmax > nmin)) { nmin = std::isfinite(nmin) ? nmin - 1e-3 : 1.0; nmax = nmin + 2e-3; }
  auto px = [&](const Vec3& r, double& x, double& y) {
    x = margin + (r[axisH] - bounds.lo[axisH]) * sx;
    y = margin + plotH - (r[axisV] - bounds.lo[axisV]) * sy;
  };
  for (const RayPath& p : paths) {
    for (std::size_t i = 1; i < p.r.size(); ++i) {
      double x0, y0, x1, y1;
      px(p.r[i - 1], x0, y0);
      px(p.r[i], x1, y1);
      const int nsub = std::max(1, static_cast<int>(std::ceil(std::hypot(x1 - x0, y1 - y0) * 2)));
      for (int k = 0; k <= nsub; ++k) {
        const double f = double(k) / nsub;
        std::uint8_t c[3];
        colormap(((p.n[i - 1] * (1 - f) + p.n[i] * f) - nmin) / (nmax - nmin), c);
        img.blend(static_cast<int>(x0 + (x1 - x0) * f), static_cast<int>(y0 + (y1 - y0) * f), c, 0.85);
      }
    }
  }
  // Colour bar with the range of n.
  const int bx = width - bar + 10, by = margin + 16, bh = std::max(60, plotH - 40);
  for (int y = 0; y < bh; ++y) {
    std::uint8_t c[3];
    colormap(1.0 - double(y) / (bh - 1), c);
    for (int x = 0; x < 24; ++x) img.blend(bx + x, by + y, c, 1.0);
  }
  // The axes: across and up.
  const char names[3] = {'x', 'y', 'z'};
  img.text(margin, margin + plotH + 3, std::string(1, names[axisV]) + " up, " + names[axisH] + " across", 2);
  char buf[32];
  img.text(bx, margin, "n", 2);
  // Enough digits to tell the ends apart (n 1.00026 to 1.00031 needs seven).
  const int digits = std::clamp(static_cast<int>(std::ceil(-std::log10((nmax - nmin) / std::fabs(nmax)))) + 2, 5, 12);
  std::snprintf(buf, sizeof buf, "%.*g", digits, nmax);
  img.text(bx + 30, by, buf, 2);
  std::snprintf(buf, sizeof buf, "%.*g", digits, nmin);
  img.text(bx + 30, by + bh - 14, buf, 2);
  return img;
}

RGBImage figure(const RGBImage& pic, const std::string& title, ColourBar bar, double lo, double hi,
                const std::string& units) {
  const int t = std::clamp(std::max(pic.width, pic.height) / 400, 2, 8);  // text scale
  const int line = 9 * t, pad = 4 * t;
  char hiText[32], loText[32];
  std::snprintf(hiText, sizeof hiText, "%.4g", hi);
  std::snprintf(loText, sizeof loText, "%.4g", lo);
  const int chars = int(std::max({std::strlen(hiText), std::strlen(loText), units.size()}));
  const int barW = bar == ColourBar::None ? 0 : 2 * pad + 5 * t + 6 * t * chars + pad;
  const int w = std::max(pic.width + 2 * pad + barW, int(title.size()) * 6 * t + 2 * pad);
  const int h = line + 2 * pad + std::max(pic.height, 3 * line) + pad;
  RGBImage out(w, h);
  out.text(pad, pad, title, t);
  const int py = line + 2 * pad;
  for (int y = 0; y < pic.height; ++y)
    std::memcpy(&out.rgb[(std::size_t(py + y) * w + pad) * 3], &pic.rgb[std::size_t(y) * pic.width * 3],
                std::size_t(pic.width) * 3);
  if (bar == ColourBar::None) return out;
  const int bx = pad + pic.width + 2 * pad, bw = 5 * t;
  const int by = py + line, bh = std::max(2, std::max(pic.height, 3 * line) - 2 * line);
  for (int y = 0; y < bh; ++y) {
    const double u = 1.0 - double(y) / (bh - 1);
    std::uint8_t c[3];
    if (bar == ColourBar::Grey) c[0] = c[1] = c[2] = std::uint8_t(std::lround(255 * u));
    else colormap(u, c);
    for (int x = 0; x < bw; ++x) out.blend(bx + x, by + y, c, 1.0);
  }
  const std::uint8_t frame[3] = {0, 0, 0};
  for (int x = -1; x <= bw; ++x) { out.blend(bx + x, by - 1, frame, 1.0); out.blend(bx + x, by + bh, frame, 1.0); }
  for (int y = -1; y <= bh; ++y) { out.blend(bx - 1, by + y, frame, 1.0); out.blend(bx + bw, by + y, frame, 1.0); }
  const int tx = bx + bw + pad;
  out.text(tx, by, hiText, t);
  out.text(tx, by + bh - 7 * t, loText, t);
  out.text(bx, py, units, t);
  return out;
}

void writePNG(const RGBImage& image, const std::string& path) {
  auto data = vtkSmartPointer<vtkImageData>::New();
  data->SetDimensions(image.width, image.height, 1);
  auto scalars = vtkSmartPointer<vtkUnsignedCharArray>::New();
  scalars->SetNumberOfComponents(3);
  scalars->SetNumberOfTuples(vtkIdType(image.width) * image.height);
  // VTK's image origin is the bottom-left pixel: flip rows.
  for (int y = 0; y < image.height; ++y)
    std::memcpy(scalars->GetPointer(vtkIdType(image.height - 1 - y) * image.width * 3),
                &image.rgb[std::size_t(y) * image.width * 3], std::size_t(image.width) * 3);
  data->GetPointData()->SetScalars(scalars);
  writeAtomically(path, "the PNG file", [&](const std::string& tmp) {
    auto writer = vtkSmartPointer<vtkPNGWriter>::New();
    // zlib level 1: about twice as fast as the default 5 for a few percent more bytes (measured
    // on flow images of random dots and smooth fields, docs/flow-imaging.md).
    writer->SetCompressionLevel(1);
    writer->SetFileName(tmp.c_str());
    writer->SetInputData(data);
    writer->Write();
    return writer->GetErrorCode() == 0;
  });
}

}  // namespace grin::vtk
