#include "grin/flow/flow_grid.h"

#include <cmath>

namespace grin::flow {
namespace {

/// u, v, d of the beam (u made normal to d), as computeFlow uses them.
void beamAxes(const BeamSpec& b, Vec3& u, Vec3& v, Vec3& d) {
  d = normalize(b.direction);
  u = normalize(b.u - d * dot(b.u, d));
  v = cross(d, u);
}

}  // namespace

FlowGrid beamGrid(const FlowImages& im, const FlowSpec& spec) {
  const BeamSpec& b = spec.beam;
  FlowGrid g;
  g.name = "beam";
  beamAxes(b, g.u, g.v, g.d);
  g.nx = im.nx;
  g.ny = im.ny;
  g.dx = im.pixelWidth;
  g.dy = im.pixelHeight;
  g.origin = b.center + g.d * im.exitDistance + g.u * (-0.5 * b.width + 0.5 * im.pixelWidth) +
             g.v * (-0.5 * b.height + 0.5 * im.pixelHeight);
  const std::string len = lengthUnitName(spec.unitMeters);
  g.arrays = {
      {"Deflection", {"eps_x", "eps_y"}, "rad (tangent of the exit angle)"},
      {"ExitShift", {"shift_x", "shift_y"}, len},
      {"DeltaOPL", {"dopl"}, len},
      {"Interferogram", {"interferogram"}, "I/I0 in [0, 1], infinite fringe"},
      {"InterferogramFiniteFringe", {"interferogram_finite"}, "I/I0 in [0, 1], tilted reference beam"},
      {"Schlieren", {"schlieren"}, "I/I0"},
      {"ColorSchlieren", {"color_schlieren"}, "RGB in [0, 1]"},
      {"BOSDisplacement", {"bos_x", "bos_y"}, len + " on the background"},
      {"BOSDisplacementPixels", {"bos_px_x", "bos_px_y"}, "camera pixels"},
      {"ShadowgraphJacobian", {"shadowgraph_jacobian"}, "I/I0"},
      {"Background", {"background"}, "grey in [0, 1]"},
      {"WarpedBackground", {"warped"}, "grey in [0, 1]"},
      {"Valid", {"valid"}, "1 where the ray reached the exit plane"},
  };
  g.activeScalars = "Schlieren";
  return g;
}

FlowGrid screenGrid(const FlowImages& im, const FlowSpec& spec) {
  const BeamSpec& b = spec.beam;
  FlowGrid g;
  g.name = "screen";
  beamAxes(b, g.u, g.v, g.d);
  g.nx = im.sx;
  g.ny = im.sy;
  g.dx = b.width / im.sx;
  g.dy = b.height / im.sy;
  g.origin = b.center + g.d * (im.exitDistance + spec.screenDistance) + g.u * (-0.5 * b.width + 0.5 * g.dx) +
             g.v * (-0.5 * b.height + 0.5 * g.dy);
  g.arrays = {
      {"Shadowgraph", {"shadowgraph"}, "I/I0 from ray counts"},
      {"ShadowgraphNoise", {"shadowgraph_sigma"}, "I/I0, one sigma"},
      {"RayCounts", {"ray_counts"}, "rays (bilinear shares)"},
  };
  g.activeScalars = "Shadowgraph";
  return g;
}

std::string lengthUnitName(double unitMeters) {
  const struct { double m; const char* name; } units[] = {
      {1, "m"}, {1e-2, "cm"}, {1e-3, "mm"}, {1e-6, "um"}, {1e-9, "nm"}};
  for (const auto& u : units)
    if (std::fabs(unitMeters - u.m) <= 1e-12 * u.m) return u.name;
  return "scene units";
}

const std::vector<double>* flowImage(const FlowImages& im, const std::string& key) {
  static const struct { const char* key; std::vector<double> FlowImages::*member; } kImages[] = {
      {"eps_x", &FlowImages::epsX}, {"eps_y", &FlowImages::epsY},
      {"shift_x", &FlowImages::shiftX}, {"shift_y", &FlowImages::shiftY},
      {"dopl", &FlowImages::dOPL}, {"interferogram", &FlowImages::fringes},
      {"interferogram_finite", &FlowImages::fringesFinite}, {"schlieren", &FlowImages::schlieren},
      {"bos_x", &FlowImages::bosX}, {"bos_y", &FlowImages::bosY},
      {"bos_px_x", &FlowImages::bosPixelsX}, {"bos_px_y", &FlowImages::bosPixelsY},
      {"shadowgraph_jacobian", &FlowImages::shadowJacobian}, {"background", &FlowImages::background},
      {"warped", &FlowImages::warped}, {"shadowgraph", &FlowImages::shadow},
      {"shadowgraph_sigma", &FlowImages::shadowSigma}, {"ray_counts", &FlowImages::shadowCounts},
  };
  for (const auto& e : kImages)
    if (key == e.key) return &(im.*e.member);
  return nullptr;
}

}  // namespace grin::flow
