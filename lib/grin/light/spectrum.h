/// @file spectrum.h
/// @brief Sampled spectra of sources, the photopic luminous efficiency V(lambda), and dispersion
/// laws applied on a medium's base index.
#pragma once

#include <string>
#include <vector>

namespace grin {

class Field;

/// A source's spectrum: power fractions at chosen wavelengths (nm); the weights sum to 1.
struct Spectrum {
  std::vector<double> wavelengths{550.0};
  std::vector<double> weights{1.0};
  /// From a source's "spectrum" (docs/scene-format.md): the weights normalised to sum to 1.
  static Spectrum fromJson(const Field& f);
};

/// CIE 1924 photopic luminous efficiency V(lambda), linear between the tabulated 10 nm values
/// (380-780 nm; 0 outside). Peak 1 at 555 nm.
double photopicV(double wavelengthNm);
/// Maximum luminous efficacy of photopic vision, lm/W.
constexpr double kLumensPerWatt = 683.0;

/// Wavelength dependence added to a medium's base index (docs/method.md section 4, item 2):
///   n(r, lambda) = n_base(r) + Delta(lambda) - Delta(lambda_ref),
/// so that at the reference wavelength the medium is exactly its base profile.
///   Cauchy:    Delta = B / lambda^2 + C / lambda^4              (lambda in micrometres)
///   Sellmeier: Delta = sqrt(1 + sum_i B_i lambda^2 / (lambda^2 - C_i))  (C_i in micrometres^2)
struct Dispersion {
  enum class Law { None, Cauchy, Sellmeier } law = Law::None;
  double referenceNm = 587.6;       ///< the helium d line by default
  double cauchyB = 0, cauchyC = 0;  ///< um^2, um^4
  std::vector<double> sellmeierB, sellmeierC;
  /// Delta(lambda) - Delta(lambda_ref).
  double offset(double wavelengthNm) const;
  double delta(double wavelengthNm) const;
  /// From a medium's "dispersion" law (docs/scene-format.md), finite across the visible.
  static Dispersion fromJson(const Field& f);
};

}  // namespace grin
