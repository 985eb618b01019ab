#include "grin/light/spectrum.h"

#include <cmath>

namespace grin {
namespace {
// CIE 1924 photopic luminous efficiency function, 380 to 780 nm in 10 nm steps (the standard
// tabulation, as in CIE 018 / ISO 23539).
constexpr double kV[] = {
    0.000039, 0.000120, 0.000396, 0.001210, 0.004000, 0.011600, 0.023000, 0.038000, 0.060000,
    0.090980, 0.139020, 0.208020, 0.323000, 0.503000, 0.710000, 0.862000, 0.954000, 0.994950,
    0.995000, 0.952000, 0.870000, 0.757000, 0.631000, 0.503000, 0.381000, 0.265000, 0.175000,
    0.107000, 0.061000, 0.032000, 0.017000, 0.008210, 0.004102, 0.002091, 0.001047, 0.000520,
    0.000249, 0.000120, 0.000060, 0.000030, 0.000015};
constexpr int kCount = sizeof(kV) / sizeof(kV[0]);
}  // namespace

double photopicV(double wl) {
  const double x = (wl - 380.0) / 10.0;
  if (!(x >= 0) || x > kCount - 1) return 0.0;
  const int i = std::min(static_cast<int>(x), kCount - 2);
  const double f = x - i;
  return kV[i] * (1 - f) + kV[i + 1] * f;
}

double Dispersion::delta(double wl) const {
  const double um = wl * 1e-3, l2 = um * um;
  switch (law) {
    case Law::None: return 0.0;
    case Law::Cauchy: return cauchyB / l2 + cauchyC / (l2 * l2);
    case Law::Sellmeier: {
      double s = 1.0;
      for (std::size_t i = 0; i < sellmeierB.size(); ++i) s += sellmeierB[i] * l2 / (l2 - sellmeierC[i]);
      return std::sqrt(s);
    }
  }
  return 0.0;
}

double Dispersion::offset(double wl) const {
  if (law == Law::None) return 0.0;
  return delta(wl) - delta(referenceNm);
}

}  // namespace grin
