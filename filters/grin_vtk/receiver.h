/// @file receiver.h
/// @brief Receiver images as VTK image data (.vti, for ParaView) and as tone-mapped PNG with a
/// colour bar; a side-by-side picture of two images and their difference.
#pragma once

#include <vtkImageData.h>
#include <vtkSmartPointer.h>

#include <string>
#include <vector>

#include "grin/light/receiver.h"
#include "grin_vtk/image.h"

namespace grin::vtk {

/// The receiver grid as image data: one point per pixel centre, origin the centre of pixel
/// (0, 0), spacing the pixel size (scene units), direction matrix (u, v, u x v); point arrays
/// Irradiance (W/m^2), Illuminance (lux), PhotonNoise (one sigma of Irradiance, W/m^2).
vtkSmartPointer<vtkImageData> receiverToImageData(const ReceiverImage& image);
/// Writes receiverToImageData as .vti, whole or not at all. Throws grin::Error.
void writeReceiverVti(const ReceiverImage& image, const std::string& path);

/// A false-colour picture of values (nx by ny, row iy = 0 at the bottom of the picture), each
/// pixel `scale` screen pixels, linear from lo to hi, with a colour bar labelled lo and hi.
RGBImage plotImage(const std::vector<double>& values, int nx, int ny, double lo, double hi,
                   int scale);
/// A scale (screen pixels per image pixel) giving a picture about `target` pixels wide.
int plotScale(int nx, int target = 480);
/// Pictures next to each other, tops aligned, on white.
RGBImage sideBySide(const std::vector<RGBImage>& images, int gap = 10);

}  // namespace grin::vtk
