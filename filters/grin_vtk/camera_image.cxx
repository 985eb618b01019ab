#include "grin_vtk/camera_image.h"

#include <vtkDoubleArray.h>
#include <vtkPointData.h>
#include <vtkXMLImageDataWriter.h>

#include <algorithm>
#include <cmath>

#include "grin/file.h"

namespace grin::vtk {

namespace {
const char* arrayName(int part) {
  switch (part) {
    case DirectVision: return "DirectVision";
    case Caustic: return "Caustic";
    case DirectLight: return "Direct";
    case Secondary: return "Secondary";
  }
  return "?";
}

vtkSmartPointer<vtkDoubleArray> flipped(const std::vector<double>& v, int w, int h, const char* name) {
  auto a = vtkSmartPointer<vtkDoubleArray>::New();
  a->SetName(name);
  a->SetNumberOfTuples(vtkIdType(w) * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      a->SetValue(vtkIdType(h - 1 - y) * w + x, v[std::size_t(y) * w + x]);
  return a;
}

std::uint8_t srgb(double v) {
  v = std::clamp(std::isfinite(v) ? v : 0.0, 0.0, 1.0);
  const double s = v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1 / 2.4) - 0.055;
  return static_cast<std::uint8_t>(std::lround(255 * s));
}
}  // namespace

vtkSmartPointer<vtkImageData> cameraImageToImageData(const CameraImage& image) {
  auto data = vtkSmartPointer<vtkImageData>::New();
  data->SetDimensions(image.width, image.height, 1);
  data->SetSpacing(1, 1, 1);
  data->SetOrigin(0, 0, 0);
  auto total = flipped(image.total(), image.width, image.height, "Radiance");
  data->GetPointData()->AddArray(total);
  data->GetPointData()->SetActiveScalars("Radiance");
  for (int k = 0; k < kImageParts; ++k)
    data->GetPointData()->AddArray(flipped(image.parts[k], image.width, image.height, arrayName(k)));
  return data;
}

void writeCameraVti(const CameraImage& image, const std::string& path) {
  auto data = cameraImageToImageData(image);
  writeAtomically(path, "the VTI file", [&](const std::string& tmp) {
    auto writer = vtkSmartPointer<vtkXMLImageDataWriter>::New();
    writer->SetFileName(tmp.c_str());
    writer->SetInputData(data);
    writer->SetDataModeToAppended();
    writer->EncodeAppendedDataOff();
    return writer->Write() == 1;
  });
}

double autoExposure(const std::vector<double>& radiance) {
  std::vector<double> v;
  for (double x : radiance)
    if (x > 0 && std::isfinite(x)) v.push_back(x);
  if (v.empty()) return 1.0;
  const std::size_t i = std::min(v.size() - 1, static_cast<std::size_t>(0.99 * v.size()));
  std::nth_element(v.begin(), v.begin() + i, v.end());
  return 1.0 / v[i];
}

RGBImage toneMap(const std::vector<double>& radiance, int width, int height, double exposure) {
  RGBImage img(width, height, 0);
  for (std::size_t i = 0; i < radiance.size(); ++i) {
    const std::uint8_t c = srgb(exposure * radiance[i]);
    for (int k = 0; k < 3; ++k) img.rgb[3 * i + k] = c;
  }
  return img;
}

RGBImage partsStrip(const CameraImage& image, double exposure) {
  const int gap = 4, w = image.width, h = image.height;
  RGBImage strip(5 * w + 4 * gap, h, 255);
  std::vector<const std::vector<double>*> panels;
  const std::vector<double> total = image.total();
  panels.push_back(&total);
  for (const auto& p : image.parts) panels.push_back(&p);
  for (std::size_t k = 0; k < panels.size(); ++k) {
    const RGBImage t = toneMap(*panels[k], w, h, exposure);
    for (int y = 0; y < h; ++y)
      std::copy_n(&t.rgb[std::size_t(y) * w * 3], std::size_t(w) * 3,
                  &strip.rgb[(std::size_t(y) * strip.width + k * (w + gap)) * 3]);
  }
  return strip;
}

}  // namespace grin::vtk
