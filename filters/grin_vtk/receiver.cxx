#include "grin_vtk/receiver.h"

#include <vtkDoubleArray.h>
#include <vtkMatrix3x3.h>
#include <vtkPointData.h>
#include <vtkXMLImageDataWriter.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "grin/file.h"

namespace grin::vtk {

vtkSmartPointer<vtkImageData> receiverToImageData(const ReceiverImage& image) {
  const ReceiverSpec& s = image.spec;
  auto data = vtkSmartPointer<vtkImageData>::New();
  data->SetDimensions(s.nx, s.ny, 1);
  const Vec3 o = s.origin(), n = s.normal();
  data->SetOrigin(o.x, o.y, o.z);
  data->SetSpacing(s.pixelWidth(), s.pixelHeight(), 1.0);
  const double dir[9] = {s.u.x, s.v.x, n.x, s.u.y, s.v.y, n.y, s.u.z, s.v.z, n.z};
  data->SetDirectionMatrix(dir);
  auto add = [&](const char* name, const std::vector<double>& v) {
    auto a = vtkSmartPointer<vtkDoubleArray>::New();
    a->SetName(name);
    a->SetNumberOfTuples(static_cast<vtkIdType>(v.size()));
    for (std::size_t i = 0; i < v.size(); ++i) a->SetValue(static_cast<vtkIdType>(i), v[i]);
    data->GetPointData()->AddArray(a);
  };
  add("Irradiance", image.irradiance);
  add("Illuminance", image.illuminance);
  add("PhotonNoise", image.sigma);
  data->GetPointData()->SetActiveScalars("Irradiance");
  return data;
}

void writeReceiverVti(const ReceiverImage& image, const std::string& path) {
  auto data = receiverToImageData(image);
  writeAtomically(path, "the VTI file", [&](const std::string& tmp) {
    auto w = vtkSmartPointer<vtkXMLImageDataWriter>::New();
    w->SetFileName(tmp.c_str());
    w->SetInputData(data);
    return w->Write() == 1;
  });
}

int plotScale(int nx, int target) { return std::max(1, target / std::max(1, nx)); }

RGBImage plotImage(const std::vector<double>& values, int nx, int ny, double lo, double hi,
                   int scale) {
  const int margin = 10, bar = 150;
  RGBImage img(nx * scale + 2 * margin + bar, std::max(ny * scale, 120) + 2 * margin);
  if (!(hi > lo)) hi = lo + 1;
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix) {
      std::uint8_t c[3];
      const double u = std::clamp((values[std::size_t(iy) * nx + ix] - lo) / (hi - lo), 0.0, 1.0);
      colormap(u, c);
      for (int a = 0; a < scale; ++a)
        for (int b = 0; b < scale; ++b)
          img.blend(margin + ix * scale + a, margin + (ny - 1 - iy) * scale + b, c, 1.0);
    }
  const int bx = margin + nx * scale + 12, by = margin + 8, bh = std::max(60, ny * scale - 24);
  for (int y = 0; y < bh; ++y) {
    std::uint8_t c[3];
    colormap(1.0 - double(y) / (bh - 1), c);
    for (int x = 0; x < 20; ++x) img.blend(bx + x, by + y, c, 1.0);
  }
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3e", hi);
  img.text(bx + 26, by, buf, 2);
  std::snprintf(buf, sizeof buf, "%.3e", lo);
  img.text(bx + 26, by + bh - 14, buf, 2);
  return img;
}

RGBImage sideBySide(const std::vector<RGBImage>& images, int gap) {
  int w = 0, h = 0;
  for (const auto& im : images) { w += im.width + gap; h = std::max(h, im.height); }
  RGBImage out(std::max(1, w - gap), std::max(1, h));
  int x0 = 0;
  for (const auto& im : images) {
    for (int y = 0; y < im.height; ++y)
      std::copy(im.rgb.begin() + std::size_t(y) * im.width * 3, im.rgb.begin() + std::size_t(y + 1) * im.width * 3,
                out.rgb.begin() + (std::size_t(y) * out.width + x0) * 3);
    x0 += im.width + gap;
  }
  return out;
}

}  // namespace grin::vtk
