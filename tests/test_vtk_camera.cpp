// Camera images through VTK: the VTI arrays and their orientation, read back; the tone map.
#include <catch2/catch.hpp>

#include <vtkDataArray.h>
#include <vtkImageData.h>
#include <vtkPointData.h>
#include <vtkXMLImageDataReader.h>

#include <cmath>
#include <filesystem>

#include "grin_vtk/camera_image.h"

using namespace grin;
namespace fs = std::filesystem;
namespace gv = grin::vtk;

TEST_CASE("A camera image round-trips through a VTI file, one array per part", "[vtk][camera]") {
  CameraImage img;
  img.width = 3;
  img.height = 2;
  for (int k = 0; k < kImageParts; ++k) {
    img.parts[k].resize(6);
    for (int i = 0; i < 6; ++i) img.parts[k][i] = (k + 1) * 10 + i;  // pixel i = y * 3 + x
  }
  const fs::path dir = fs::temp_directory_path() / "grin_test_vtk_camera";
  fs::create_directories(dir);
  const std::string path = (dir / "c.vti").string();
  gv::writeCameraVti(img, path);
  auto reader = vtkSmartPointer<vtkXMLImageDataReader>::New();
  reader->SetFileName(path.c_str());
  reader->Update();
  vtkImageData* d = reader->GetOutput();
  int dims[3];
  d->GetDimensions(dims);
  CHECK(dims[0] == 3);
  CHECK(dims[1] == 2);
  CHECK(dims[2] == 1);
  const char* names[] = {"DirectVision", "Caustic", "Direct", "Secondary"};
  vtkDataArray* total = d->GetPointData()->GetArray("Radiance");
  REQUIRE(total);
  for (int k = 0; k < kImageParts; ++k) {
    vtkDataArray* a = d->GetPointData()->GetArray(names[k]);
    REQUIRE(a);
    // The picture's top row (y = 0) is the image's last row in VTK (y up).
    for (int y = 0; y < 2; ++y)
      for (int x = 0; x < 3; ++x) CHECK(a->GetTuple1((1 - y) * 3 + x) == img.parts[k][y * 3 + x]);
  }
  CHECK(total->GetTuple1(3) == 10 + 20 + 30 + 40);  // picture pixel (0, 0): the sum of the parts
  fs::remove_all(dir);
}

TEST_CASE("Tone map: exposure, clipping, sRGB; automatic exposure at the 99th percentile", "[vtk][camera]") {
  const std::vector<double> L = {0, 0.5, 1, 4};
  const gv::RGBImage t = gv::toneMap(L, 4, 1, 0.5);
  CHECK(int(t.rgb[0]) == 0);
  CHECK(int(t.rgb[3]) == std::lround(255 * (1.055 * std::pow(0.25, 1 / 2.4) - 0.055)));
  CHECK(int(t.rgb[9]) == 255);  // 2 clipped to 1
  std::vector<double> v(1000);
  for (int i = 0; i < 1000; ++i) v[i] = i + 1;
  CHECK(gv::autoExposure(v) == Approx(1.0 / 991));
  CHECK(gv::autoExposure({0, 0}) == 1.0);
}
