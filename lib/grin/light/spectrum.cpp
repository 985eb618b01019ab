#include "grin/light/spectrum.h"

#include <algorithm>
#include <cmath>

#include "grin/io/field.h"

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

Dispersion Dispersion::fromJson(const Field& f) {
  f.allowOnly({"law", "B", "C", "reference_nm"});
  Dispersion d;
  const std::string law = f.at("law").string();
  d.referenceNm = f.positiveOr("reference_nm", 587.6);
  if (law == "cauchy") {
    d.law = Dispersion::Law::Cauchy;
    d.cauchyB = f.at("B").number();
    d.cauchyC = f.numberOr("C", 0);
  } else if (law == "sellmeier") {
    d.law = Dispersion::Law::Sellmeier;
    const Field B = f.at("B"), C = f.at("C");
    if (B.array().size() != C.array().size() || B.array().empty())
      C.fail("must have as many terms as \"B\" (at least one)");
    for (std::size_t i = 0; i < B.array().size(); ++i) {
      d.sellmeierB.push_back(B.at(i).number());
      d.sellmeierC.push_back(C.at(i).nonNegative());
    }
  } else {
    f.at("law").fail("unknown dispersion law \"" + law + "\" (known: cauchy, sellmeier)");
  }
  for (double wl : {d.referenceNm, 380.0, 550.0, 780.0})
    if (!std::isfinite(d.delta(wl))) f.fail("the law has no finite index at " + std::to_string(wl) + " nm");
  return d;
}

Spectrum Spectrum::fromJson(const Field& f) {
  f.allowOnly({"wavelengths", "weights"});
  Spectrum sp;
  sp.wavelengths.clear();
  sp.weights.clear();
  const Field W = f.at("wavelengths");
  if (W.array().empty()) W.fail("needs at least one wavelength");
  for (std::size_t i = 0; i < W.array().size(); ++i) sp.wavelengths.push_back(W.at(i).positive());
  if (f.has("weights")) {
    const Field P = f.at("weights");
    if (P.array().size() != W.array().size()) P.fail("must have one weight per wavelength");
    for (std::size_t i = 0; i < P.array().size(); ++i) sp.weights.push_back(P.at(i).nonNegative());
  } else {
    sp.weights.assign(sp.wavelengths.size(), 1.0);
  }
  double sum = 0;
  for (double w : sp.weights) sum += w;
  if (!(sum > 0)) f.at("weights").fail("must not be all zero");
  if (!std::isfinite(sum)) {
    // Weights near the largest double overflow their sum: scaled by the largest first (only
    // then, so that the weights of every other spectrum stay bit for bit).
    const double top = *std::max_element(sp.weights.begin(), sp.weights.end());
    sum = 0;
    for (double& w : sp.weights) sum += (w /= top);
  }
  for (double& w : sp.weights) w /= sum;
  return sp;
}

}  // namespace grin
