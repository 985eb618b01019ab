/// @file scene_lights.h
/// @brief What a scene's cameras read from its sources and media (docs/rendering.md): lights
/// for shadow rays, radiance of emitting objects, absorption.
#pragma once

#include <memory>
#include <vector>

#include "grin/light/camera.h"
#include "grin/scene.h"

namespace grin {

/// Shadow-ray lights for the scene's sources: points (any angular distribution) and LEDs whose
/// distribution stays within 90 degrees of the normal, as disks. If any source cannot be
/// sampled so (beams, area emitters, LEDs that shine backwards), none is: the direct map then
/// serves every point (shadow rays must stand for every source or for none).
std::vector<std::shared_ptr<const ShadowLight>> sceneShadowLights(const Scene& scene);

/// Lambertian radiance of each object's outward face from area sources (W/(unit^2 sr)).
std::vector<double> sceneObjectRadiance(const Scene& scene);

/// The scene's world, box, tracing settings, absorption, emitting objects and (unless
/// camera_settings turns shadow rays off) shadow-ray lights; maps left to the caller.
RenderInputs cameraInputs(const Scene& scene);

}  // namespace grin
