#include "grin/flow/phase_object.h"

#include "grin/io/field.h"

namespace grin {

MediumPtr GaussianMedium::fromJson(const Field& f) {
  f.allowOnly({"type", "n0", "amplitude", "sigma", "sigma_z", "origin", "axis"});
  return std::make_shared<GaussianMedium>(f.at("n0").positive(), f.at("amplitude").number(),
                                          f.at("sigma").positive(), f.positiveOr("sigma_z", INFINITY),
                                          f.vec3Or("origin", {}), f.directionOr("axis", {0, 0, 1}));
}

}  // namespace grin
