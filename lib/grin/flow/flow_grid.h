/// @file flow_grid.h
/// @brief The flow images (schlieren.h) as named arrays on grids placed in world coordinates:
/// one description that every face writes from (the grin program's flow.vti and shadowgraph.vti,
/// Scene.schlieren() in Python, the VTK/ParaView Grin Schlieren filter), so that the three give
/// the same arrays at the same place (docs/flow-imaging.md).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "grin/flow/schlieren.h"

namespace grin::flow {

/// One array of a grid: a scalar image (one key) or a vector (two keys: x and y, z = 0), or the
/// RGB colour schlieren ("color_schlieren", 3 floats a pixel), or the 0/1 mask ("valid").
struct FlowArray {
  std::string name;               ///< VTK array name, e.g. "Deflection"
  std::vector<std::string> keys;  ///< images of FlowImages by key (flowImage), as Python names them
  std::string units;              ///< e.g. "rad", "scene units", "camera pixels", "I/I0"
  int components() const { return keys.size() == 1 && keys[0] != "color_schlieren" ? 1 : 3; }
};

/// A grid of nx x ny points in the plane through `origin` spanned by u and v (normal d): point
/// (ix, iy) at origin + ix dx u + iy dy v. The VTK direction matrix has columns u, v, d.
struct FlowGrid {
  std::string name;  ///< "beam" (on the exit plane) or "screen" (the shadowgraph screen)
  int nx = 0, ny = 0;
  double dx = 0, dy = 0;
  Vec3 origin, u, v, d;
  std::vector<FlowArray> arrays;
  std::string activeScalars;
};

/// The beam grid on the exit plane: one point per beam pixel at the exit point of its
/// undisturbed ray (pixel centres), with every per-ray image.
FlowGrid beamGrid(const FlowImages& images, const FlowSpec& spec);
/// The shadowgraph screen at distance D behind the exit plane: Shadowgraph (I/I0 from ray
/// counts), ShadowgraphNoise (one sigma), RayCounts.
FlowGrid screenGrid(const FlowImages& images, const FlowSpec& spec);

/// The name of a length unit of `unitMeters` metres ("mm", "m", ...; "scene units" for others).
std::string lengthUnitName(double unitMeters);

/// The double image a key names (row iy * nx + ix), or null for "color_schlieren", "valid" and
/// unknown keys.
const std::vector<double>* flowImage(const FlowImages& images, const std::string& key);

}  // namespace grin::flow
