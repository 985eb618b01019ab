#include "grin/light/receiver.h"

#include <cmath>
#include <stdexcept>

namespace grin {

long ReceiverSpec::pixelOf(const Vec3& p) const {
  const Vec3 d = p - center;
  const double x = dot(d, u) / width + 0.5, y = dot(d, v) / height + 0.5;
  if (!(x >= 0 && x < 1 && y >= 0 && y < 1)) return -1;
  const long ix = std::min<long>(static_cast<long>(x * nx), nx - 1);
  const long iy = std::min<long>(static_cast<long>(y * ny), ny - 1);
  return iy * nx + ix;
}

Vec3 ReceiverSpec::origin() const {
  return center - u * (0.5 * width - 0.5 * pixelWidth()) - v * (0.5 * height - 0.5 * pixelHeight());
}

double ReceiverImage::norm2() const {
  double s = 0;
  for (double x : irradiance) s += x * x;
  return s;
}

ImageComparison compareImages(const std::vector<double>& a, const std::vector<double>& sa,
                              const std::vector<double>& b, const std::vector<double>& sb) {
  if (a.size() != b.size() || sa.size() != a.size() || sb.size() != b.size())
    throw std::invalid_argument("compareImages: images of different sizes");
  ImageComparison c;
  double na = 0, diff = 0, noise = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const double d = a[i] - b[i], var = sa[i] * sa[i] + sb[i] * sb[i];
    na += a[i] * a[i];
    diff += d * d;
    noise += var;
    if (var > 0) {
      c.chi2 += d * d / var;
      ++c.dof;
    }
  }
  if (na > 0) {
    c.relativeL2 = std::sqrt(diff / na);
    c.expectedNoiseL2 = std::sqrt(noise / na);
  }
  return c;
}

ImageComparison compareImages(const ReceiverImage& a, const ReceiverImage& b) {
  return compareImages(a.irradiance, a.sigma, b.irradiance, b.sigma);
}

}  // namespace grin
