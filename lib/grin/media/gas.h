/// @file gas.h
/// @brief What a field holds, turned into the refractive index: n itself, a density through
/// Gladstone-Dale (n = 1 + K rho), or a gas temperature through the ideal-gas law and then
/// Gladstone-Dale (rho = p / (R_s T)). One arithmetic for every face (VTK filters, Python,
/// the ParaView plugin), so that equal fields give equal grids, bit for bit.
#pragma once

#include <array>
#include <string>
#include <vector>

namespace grin {

/// Gladstone-Dale constant of air at 589 nm (m^3/kg), the default of every face.
inline constexpr double kAirGladstoneDale = 2.26e-4;
/// Specific gas constant of dry air (J/(kg K)).
inline constexpr double kAirGasConstant = 287.05;
/// Standard atmospheric pressure (Pa), the default pressure of a temperature field.
inline constexpr double kStandardPressure = 101325.0;

/// K of dry air at a vacuum wavelength (nm): Edlen's (1966) dispersion formula for standard air
/// (15 degC, 101325 Pa), (n - 1) 1e8 = 8342.13 + 2406030 / (130 - s^2) + 15997 / (38.9 - s^2),
/// s = 1 / lambda in 1/um, divided by that air's density p / (R_s T) (1.2250 kg/m^3).
/// 2.2623e-4 at 589.3 nm, 2.2899e-4 at 450 nm, 2.2452e-4 at 800 nm. Throws grin::Error outside
/// 200 .. 2000 nm (where the formula was fitted, roughly).
double airGladstoneDale(double wavelengthNm);

enum class FieldQuantity { Index, Density, Temperature };
/// "n" | "index", "density", "temperature"; false on another name.
bool parseFieldQuantity(const std::string& name, FieldQuantity& out);
const char* fieldQuantityName(FieldQuantity q);

struct FieldToIndex {
  FieldQuantity quantity = FieldQuantity::Index;
  double K = kAirGladstoneDale;            ///< Gladstone-Dale constant (1 / density units)
  double pressure = kStandardPressure;     ///< a temperature field's pressure when no array is given
  double gasConstant = kAirGasConstant;    ///< R_s of the gas
};

/// n at every point of a block of `values` (x fastest: values[(k * ny + j) * nx + i]):
///   Index: n = v;  Density: n = 1 + K v;  Temperature: n = 1 + K (p / (R_s v)),
/// p the point's value of `pressure` (a block like values) or, when that is null,
/// options.pressure. Throws grin::Error "<label>[k, j, i] = v: <why>" on a value that is not
/// finite, a temperature or pressure <= 0, or an n that is not > 0 (points named as numpy
/// indexes them, [k, j, i]).
std::vector<double> indexFromField(const std::vector<double>& values, const std::vector<double>* pressure,
                                   const std::array<int, 3>& dims, const FieldToIndex& options,
                                   const std::string& label = "values");
/// The same over `size` values (and `pressureSize` pressures, or none when `pressure` is null)
/// in memory the caller holds: no copy of a large block on the way in.
std::vector<double> indexFromField(const double* values, std::size_t size, const double* pressure,
                                   std::size_t pressureSize, const std::array<int, 3>& dims,
                                   const FieldToIndex& options, const std::string& label = "values");

}  // namespace grin
