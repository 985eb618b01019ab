#include "grin/light/scene_lights.h"

namespace grin {

std::vector<std::shared_ptr<const ShadowLight>> sceneShadowLights(const Scene& scene) {
  std::vector<std::shared_ptr<const ShadowLight>> out;
  for (const LightSource& src : scene.sources) {
    const double P = src.power;
    const AngularDistribution ang = src.angular;
    const AngularIntensity I = [P, ang](double theta) { return P * ang.intensityPerWatt(theta); };
    using T = AngularDistribution::Type;
    if (src.type == LightSource::Type::Point) {
      if (ang.type == T::Isotropic) out.push_back(std::make_shared<IsotropicPointLight>(src.position, P / (4 * kPi)));
      else out.push_back(std::make_shared<PointLight>(src.position, src.axis, I));
    } else if (src.type == LightSource::Type::Led) {
      const bool forward = ang.type == T::Lambertian || (ang.type == T::Cone && ang.halfAngle <= 0.5 * kPi) ||
                           (ang.type == T::Table && ang.tableAngles.back() <= 0.5 * kPi);
      if (!forward) return {};
      out.push_back(std::make_shared<DiskLight>(src.position, src.axis, src.radius, I));
    } else {
      return {};  // beams (a delta in direction) and area emitters: the direct map
    }
  }
  return out;
}

std::vector<double> sceneObjectRadiance(const Scene& scene) {
  std::vector<double> L(scene.geometry ? scene.geometry->objects().size() : 0, 0.0);
  for (const LightSource& src : scene.sources)
    if (src.type == LightSource::Type::Area && src.object >= 0 && src.object < static_cast<int>(L.size()) &&
        src.area > 0)
      L[src.object] += src.power / (kPi * src.area);
  return L;
}

RenderInputs cameraInputs(const Scene& scene) {
  RenderInputs in;
  in.world = scene.world();
  in.bounds = scene.bounds;
  in.trace = scene.settings;
  if (scene.cameraSettings.shadowRays) in.lights = sceneShadowLights(scene);
  in.absorption = scene.absorption;
  in.objectRadiance = sceneObjectRadiance(scene);
  return in;
}

}  // namespace grin
