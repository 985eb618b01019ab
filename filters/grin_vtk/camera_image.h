/// @file camera_image.h
/// @brief Camera images (lib/grin/light/camera.h) as VTK image data (.vti, one point array per
/// luminance part and their sum) and as tone-mapped PNG.
#pragma once

#include <vtkImageData.h>
#include <vtkSmartPointer.h>

#include <string>
#include <vector>

#include "grin/light/camera.h"
#include "grin_vtk/image.h"

namespace grin::vtk {

/// A W x H x 1 image (spacing 1, image row 0 at the top as y = H - 1) with point arrays
/// "Radiance" (the sum) and "DirectVision", "Caustic", "Direct", "Secondary".
vtkSmartPointer<vtkImageData> cameraImageToImageData(const CameraImage& image);

/// Writes cameraImageToImageData(image) as a .vti, whole or not at all. Throws grin::Error.
void writeCameraVti(const CameraImage& image, const std::string& path);

/// The exposure that "auto" means: 1 over the 99th percentile of the positive values (1 if none).
double autoExposure(const std::vector<double>& radiance);

/// Grey-scale tone map: v = exposure * radiance, clipped to [0, 1], sRGB-encoded.
RGBImage toneMap(const std::vector<double>& radiance, int width, int height, double exposure);

/// The sum and the four parts side by side (sum, direct vision, caustic, direct, secondary), one
/// exposure for all, separated by 4-pixel gaps.
RGBImage partsStrip(const CameraImage& image, double exposure);

}  // namespace grin::vtk
