/// @file receiver.h
/// @brief Receivers: surface objects of kind "receiver" mapped to a pixel grid, recording the
/// power of the photons that reach them as irradiance (W/m^2) and illuminance (lux).
///
/// A receiver's grid is a rectangle (centre, unit axes u and v, width and height, nx by ny
/// pixels) in the plane through `center` with normal u x v. A hit on the receiving object is
/// projected along that normal onto the grid: for a plane or disk in that plane this is the
/// point itself; for a curved mesh the image is irradiance per unit of projected area.
/// Photons that reach the object outside the grid count as received but land in no pixel.
#pragma once

#include <string>
#include <vector>

#include "grin/vec3.h"

namespace grin {

class Field;
class Geometry;

struct ReceiverSpec {
  std::string name;
  int object = -1;        ///< index of the receiving object (kind receiver)
  Vec3 center;
  Vec3 u{1, 0, 0}, v{0, 1, 0};  ///< unit, orthogonal: the grid's axes
  double width = 1, height = 1; ///< scene units
  int nx = 64, ny = 64;

  Vec3 normal() const { return cross(u, v); }
  double pixelWidth() const { return width / nx; }
  double pixelHeight() const { return height / ny; }
  /// Pixel of point p (projected), or -1 outside the grid.
  long pixelOf(const Vec3& p) const;
  /// Centre of pixel (0, 0) (the VTI origin).
  Vec3 origin() const;
};

/// One receiver's result. Images are row-major, ix fastest, iy along v; float for output,
/// but accumulated in double.
/// A scene's "receivers" (docs/scene-format.md): each on an object of `geometry` with surface
/// "receiver" (one receiver an object), its grid across the normal, its size a sane fraction of
/// the diagonal of `bounds`.
std::vector<ReceiverSpec> receiversFromJson(const Field& list, const Box& bounds, const Geometry* geometry);

struct ReceiverImage {
  ReceiverSpec spec;
  std::vector<double> irradiance;   ///< W/m^2
  std::vector<double> illuminance;  ///< lux (683 lm/W times V(lambda)-weighted irradiance)
  std::vector<double> sigma;        ///< one-sigma photon noise of irradiance, W/m^2
  double power = 0;                 ///< watts received on the whole object
  double powerOnGrid = 0;           ///< watts that landed in a pixel
  std::int64_t hits = 0;            ///< photon traces that reached the object
  double pixelAreaM2 = 0;

  /// Sum over pixels of irradiance^2 (for relative norms).
  double norm2() const;
};

/// Agreement of two images of the same grid (docs/method.md section 6's claim): the relative L2
/// difference ||a - b|| / ||a|| against the one expected from photon noise alone,
/// sqrt(sum(sigma_a^2 + sigma_b^2)) / ||a||, and the chi-square of the difference over pixels
/// where either image has noise (dof = their count).
struct ImageComparison {
  double relativeL2 = 0;
  double expectedNoiseL2 = 0;
  double chi2 = 0;
  long dof = 0;
  /// chi2 per degree of freedom; 1 within noise.
  double reducedChi2() const { return dof > 0 ? chi2 / dof : 0.0; }
};
ImageComparison compareImages(const ReceiverImage& a, const ReceiverImage& b);
/// The same on bare arrays (values and one-sigma noise of each).
ImageComparison compareImages(const std::vector<double>& a, const std::vector<double>& sa,
                              const std::vector<double>& b, const std::vector<double>& sb);

}  // namespace grin
