#include "grin/media/gas.h"

#include <cmath>
#include <sstream>

#include "grin/error.h"

namespace grin {

double airGladstoneDale(double nm) {
  if (!(nm >= 200 && nm <= 2000))
    throw Error("air's Gladstone-Dale constant: wavelength " + std::to_string(nm) +
                " nm is outside 200 .. 2000 nm");
  const double s2 = (1000.0 / nm) * (1000.0 / nm);  // (1/um)^2
  const double nMinus1 = 1e-8 * (8342.13 + 2406030.0 / (130.0 - s2) + 15997.0 / (38.9 - s2));
  const double rho = kStandardPressure / (kAirGasConstant * 288.15);
  return nMinus1 / rho;
}

bool parseFieldQuantity(const std::string& name, FieldQuantity& out) {
  if (name == "n" || name == "index") out = FieldQuantity::Index;
  else if (name == "density") out = FieldQuantity::Density;
  else if (name == "temperature") out = FieldQuantity::Temperature;
  else return false;
  return true;
}

const char* fieldQuantityName(FieldQuantity q) {
  switch (q) {
    case FieldQuantity::Density: return "density";
    case FieldQuantity::Temperature: return "temperature";
    default: return "n";
  }
}

std::vector<double> indexFromField(const std::vector<double>& v, const std::vector<double>* p,
                                   const std::array<int, 3>& dims, const FieldToIndex& o,
                                   const std::string& label) {
  return indexFromField(v.data(), v.size(), p ? p->data() : nullptr, p ? p->size() : 0, dims, o, label);
}

std::vector<double> indexFromField(const double* v, std::size_t size, const double* p, std::size_t pressureSize,
                                   const std::array<int, 3>& dims, const FieldToIndex& o,
                                   const std::string& label) {
  const std::size_t count = std::size_t(dims[0]) * std::size_t(dims[1]) * std::size_t(dims[2]);
  if (size != count)
    throw Error(label + ": " + std::to_string(size) + " values for " + std::to_string(dims[0]) +
                " x " + std::to_string(dims[1]) + " x " + std::to_string(dims[2]) + " points");
  if (p && pressureSize != count) throw Error(label + ": the pressure block has the wrong size");
  if (!std::isfinite(o.K)) throw Error(label + ": the Gladstone-Dale constant K must be finite");
  if (o.quantity == FieldQuantity::Temperature && !p && !(o.pressure > 0 && std::isfinite(o.pressure)))
    throw Error(label + ": pressure must be finite and > 0 (pascal)");
  if (o.quantity == FieldQuantity::Temperature && !(o.gasConstant > 0 && std::isfinite(o.gasConstant)))
    throw Error(label + ": the gas constant must be finite and > 0 (J/(kg K))");
  auto fail = [&](std::size_t id, double value, const std::string& why) {
    const std::size_t i = id % dims[0], j = (id / dims[0]) % dims[1], k = id / (std::size_t(dims[0]) * dims[1]);
    std::ostringstream s;
    s.precision(17);
    s << label << "[" << k << ", " << j << ", " << i << "] = " << value << ": " << why;
    throw Error(s.str());
  };
  std::vector<double> n(count);
  for (std::size_t id = 0; id < count; ++id) {
    const double a = v[id];
    if (!std::isfinite(a)) fail(id, a, "not a finite number");
    switch (o.quantity) {
      case FieldQuantity::Index: n[id] = a; break;
      case FieldQuantity::Density: n[id] = 1.0 + o.K * a; break;
      case FieldQuantity::Temperature: {
        if (!(a > 0)) fail(id, a, "a temperature must be > 0 (kelvin)");
        const double pa = p ? p[id] : o.pressure;
        if (!(pa > 0) || !std::isfinite(pa)) fail(id, a, "the pressure there is not finite and > 0 (pascal)");
        n[id] = 1.0 + o.K * (pa / (o.gasConstant * a));
        break;
      }
    }
    if (!(n[id] > 0) || !std::isfinite(n[id])) {
      std::ostringstream s;
      s.precision(17);
      s << "the refractive index it gives as a " << fieldQuantityName(o.quantity) << ", " << n[id]
        << ", is not > 0";
      fail(id, a, s.str());
    }
  }
  return n;
}

}  // namespace grin
