// Each analytic medium from its scene-file entry (docs/scene-format.md): the fields it takes,
// checked with the JSON pointer in every message.
#include "grin/media/analytic.h"

#include <sstream>

#include "grin/io/field.h"

namespace grin {

MediumPtr HomogeneousMedium::fromJson(const Field& f) {
  f.allowOnly({"type", "n"});
  return std::make_shared<HomogeneousMedium>(f.at("n").positive());
}

MediumPtr ParabolicMedium::fromJson(const Field& f) {
  f.allowOnly({"type", "n0", "g", "origin", "axis"});
  const double g = f.at("g").nonNegative();
  return std::make_shared<ParabolicMedium>(f.at("n0").positive(), g, f.vec3Or("origin", {}),
                                           f.directionOr("axis", {0, 0, 1}));
}

MediumPtr LuneburgMedium::fromJson(const Field& f) {
  f.allowOnly({"type", "center", "radius"});
  return std::make_shared<LuneburgMedium>(f.vec3Or("center", {}), f.at("radius").positive());
}

MediumPtr FisheyeMedium::fromJson(const Field& f) {
  f.allowOnly({"type", "center", "radius", "n0"});
  return std::make_shared<FisheyeMedium>(f.vec3Or("center", {}), f.at("radius").positive(),
                                         f.at("n0").positive());
}

MediumPtr LinearN2Medium::fromJson(const Field& f) {
  f.allowOnly({"type", "origin", "a", "n0"});
  return std::make_shared<LinearN2Medium>(f.vec3Or("origin", {}), f.at("a").vec3(), f.at("n0").positive());
}

MediumPtr ExponentialMedium::fromJson(const Field& f) {
  f.allowOnly({"type", "ground", "up", "ns", "scale_height"});
  const double ns = f.at("ns").positive();
  return std::make_shared<ExponentialMedium>(f.vec3Or("ground", {}), f.directionOr("up", {0, 0, 1}), ns,
                                             f.at("scale_height").positive());
}

MediumPtr PolynomialMedium::fromJson(const Field& f) {
  f.allowOnly({"type", "n0", "nr2", "nr4", "nr6", "nz1", "nz2", "nz3", "origin", "axis"});
  Coefficients c;
  c.n0 = f.at("n0").positive();
  c.nr2 = f.numberOr("nr2", 0);
  c.nr4 = f.numberOr("nr4", 0);
  c.nr6 = f.numberOr("nr6", 0);
  c.nz1 = f.numberOr("nz1", 0);
  c.nz2 = f.numberOr("nz2", 0);
  c.nz3 = f.numberOr("nz3", 0);
  return std::make_shared<PolynomialMedium>(c, f.vec3Or("origin", {}), f.directionOr("axis", {0, 0, 1}));
}

MediumPtr ChromaticPolynomialMedium::fromJson(const Field& d, const PolynomialMedium& q) {
  static const char* const names[7] = {"n0", "nr2", "nr4", "nr6", "nz1", "nz2", "nz3"};
  d.allowOnly({"n0", "nr2", "nr4", "nr6", "nz1", "nz2", "nz3"});
  std::array<Dispersion, 7> laws;
  bool any = false;
  for (int i = 0; i < 7; ++i)
    if (d.has(names[i])) {
      laws[i] = Dispersion::fromJson(d.at(names[i]));
      any = true;
    }
  if (!any) d.fail("needs a law for at least one of the coefficients (n0, nr2, nr4, nr6, nz1, nz2, nz3)");
  auto c = std::make_shared<ChromaticPolynomialMedium>(q.coefficients(), laws, q.origin(), q.axis());
  for (double wl : {380.0, 420.0, 480.0, 550.0, 620.0, 700.0, 780.0}) {
    const double n0 = c->coefficientsAt(wl).n0;
    if (!(n0 > 0)) {
      std::ostringstream msg;
      msg << "the law makes n0 " << n0 << " <= 0 at " << wl << " nm";
      d.at("n0").fail(msg.str());
    }
  }
  return c;
}

MediumPtr ChromaticParabolicMedium::fromJson(const Field& d, const ParabolicMedium& p) {
  d.allowOnly({"n0", "g"});
  if (!d.has("n0") && !d.has("g")) d.fail("needs a law for \"n0\", \"g\" or both");
  const Dispersion n0Law = d.has("n0") ? Dispersion::fromJson(d.at("n0")) : Dispersion{};
  const Dispersion gLaw = d.has("g") ? Dispersion::fromJson(d.at("g")) : Dispersion{};
  auto c = std::make_shared<ChromaticParabolicMedium>(p.n0(), p.g(), n0Law, gLaw, p.origin(), p.axis());
  for (double wl : {380.0, 420.0, 480.0, 550.0, 620.0, 700.0, 780.0, n0Law.referenceNm, gLaw.referenceNm}) {
    std::ostringstream msg;
    if (!(c->n0At(wl) > 0)) {
      msg << "the law makes n0 " << c->n0At(wl) << " <= 0 at " << wl << " nm";
      d.at("n0").fail(msg.str());
    }
    if (!(c->gAt(wl) >= 0)) {
      msg << "the law makes g " << c->gAt(wl) << " < 0 at " << wl << " nm";
      d.at("g").fail(msg.str());
    }
  }
  return c;
}

}  // namespace grin
