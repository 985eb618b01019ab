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
