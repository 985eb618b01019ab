/// @file scene.h
/// @brief The JSON scene format (docs/scene-format.md): load, validate, build.
///
/// Every error names the file, the JSON pointer of the field and what is wrong, e.g.
///   fiber.json: /medium/n0: must be a number > 0, got -1.5
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "grin/medium.h"
#include "grin/geometry/geometry.h"
#include "grin/light/receiver.h"
#include "grin/light/source.h"
#include "grin/light/camera.h"
#include "grin/tracer.h"

namespace grin {

struct Scene {
  std::string file;             ///< where it was read from ("<string>" for text)
  std::string name;
  MediumPtr medium;             ///< the ambient medium (fills space outside every object)
  std::vector<MediumPtr> media;             ///< every medium, the ambient one included
  std::vector<std::string> mediumNames;     ///< their names ("ambient" for an inline medium)
  int ambient = 0;                          ///< index of `medium` in `media`
  std::shared_ptr<const Geometry> geometry; ///< surfaces, or null
  /// Media and surfaces as the tracer takes them.
  World world() const { return World{media, ambient, geometry}; }
  Box bounds;
  std::vector<Seed> seeds;
  TraceSettings settings;
  std::uint64_t randomSeed = 0;  ///< the seed of counter-based random streams
  /// Light transport (docs/scene-format.md, "sources", "receivers").
  double unitMeters = 1e-3;              ///< metres per scene length unit ("units", default mm)
  std::vector<double> absorption;        ///< per medium: Beer-Lambert coefficient, 1/scene unit
  std::vector<LightSource> sources;
  std::vector<ReceiverSpec> receivers;
  // Camera images (docs/rendering.md): "cameras" and "camera_settings".
  std::vector<Camera> cameras;
  RenderSettings cameraSettings;          ///< density estimation, Fresnel branching, shadow rays
  ProgressiveSettings progressive;        ///< progressive photon mapping (the default) or k-nearest
  std::vector<std::string> inputFiles;    ///< files the scene reads (meshes, grids)
};

/// Why `step` is no integrator step for a scene in `box` (empty if it is one): steps shorter
/// than 1e-12 of the box diagonal never move a ray, steps longer than it leave at once.
std::string stepFault(double step, const Box& box);

/// Reads and validates a scene file. Throws grin::Error naming the file and field.
/// `randomSeed`, when given, replaces the file's "seed" (random seed generators use it).
Scene loadScene(const std::string& path, std::optional<std::uint64_t> randomSeed = {});
/// Parses scene text; `label` names it in messages.
Scene parseScene(const std::string& text, const std::string& label = "<string>",
                 std::optional<std::uint64_t> randomSeed = {});

/// Media built elsewhere (numpy arrays, a VTK pipeline), by name.
using NamedMedia = std::vector<std::pair<std::string, MediumPtr>>;
/// parseScene with media given in memory: the JSON names them like those of its "media" (as
/// "medium", an object's "inside" / "outside"); a name in both is an error.
Scene parseScene(const std::string& text, const std::string& label,
                 std::optional<std::uint64_t> randomSeed, const NamedMedia& media);

/// What a pipeline gives a scene besides its JSON (a field on a VTK filter's input port, seed
/// points on another): media in memory, and defaults for what the JSON leaves out.
struct SceneContext {
  NamedMedia media;
  std::string defaultMedium;         ///< the ambient medium's name when the JSON has no "medium"
  std::optional<Box> defaultBounds;  ///< the box when the JSON has no "bounds"
  bool seedsGiven = false;           ///< the seeds come from elsewhere: "seeds" may be left out
};
Scene parseScene(const std::string& text, const std::string& label,
                 std::optional<std::uint64_t> randomSeed, const SceneContext& context);
/// The text of a scene file (what loadScene parses). Throws grin::Error naming the file.
std::string readSceneFile(const std::string& path);

}  // namespace grin
