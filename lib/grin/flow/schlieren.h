/// @file schlieren.h
/// @brief Flow images from exact curved rays: deflection, shadowgraph, schlieren (knife edge and
/// graded colour filter), background-oriented schlieren (BOS) and interferograms
/// (docs/flow-imaging.md, docs/method.md section 7).
///
/// A parallel beam of nx x ny rays, one at each pixel centre of a rectangle (the beam plane),
/// crosses the field along d. Every ray is traced on its curved path by the Tracer until it
/// leaves the box, then continued straight (in the index where it left) to the exit plane, the
/// plane normal to d through the box corner farthest along d. From its exit point, direction and
/// optical path come all the images:
///   deflection    eps = (d_e.u, d_e.v) / d_e.d   (the tangent of the exit angle, radians for small)
///   exit shift    the exit point minus the entry point, across the beam (scene units)
///   dOPL          L - n0 * Z_E: the optical path to the exit plane against the undisturbed beam
///                 (n0 everywhere, Z_E the distance from the beam plane to the exit plane)
///   interferogram 0.5 (1 + cos(2 pi dOPL / lambda)) (infinite fringe: the reference beam parallel
///                 to the undisturbed one); finite fringe, the reference beam tilted so that the
///                 undisturbed beam shows straight fringes of spacing Lambda with normal e_f (angle
///                 from u towards v): 0.5 (1 + cos(2 pi (dOPL / lambda - (x0 . e_f) / Lambda))), x0
///                 the pixel's beam-plane coordinates; an optical path difference dOPL moves the
///                 fringes by Lambda dOPL / lambda along +e_f
///   shadowgraph   the rays' landing points x_e + D eps on a screen at distance D behind the exit
///                 plane, counted on screen pixels of `screenBin` x `screenBin` beam pixels, each
///                 ray split between the four nearest pixel centres (bilinear): I/I0 = count /
///                 the undisturbed beam's count, one sigma sqrt(sum of squared shares) / the same
///                 (the noise of a beam of that many photons); and the irradiance as 1 / det J of the landing
///                 map (central differences over the beam grid; NaN past a caustic, det J <= 0),
///                 noise-free, at each ray's beam pixel
///   schlieren     a knife edge at the focus of a lens of focal length f; the source image (height
///                 a / (1 - c) across the edge, c the cutoff: the fraction the edge hides in the
///                 undisturbed beam) moves by f eps; along the edge normal e (angle from u) it
///                 uncovers more of itself: I/I0 = clamp(1 + f (eps . e) / a, 0, 1 / (1 - c)),
///                 linear in eps inside the range
///   colour        a graded filter at the focus: hue from the direction of f eps, saturation
///                 |f eps| / range (capped at 1), value 1 (RGB in [0, 1])
///   BOS           a background plane at Z_B behind the field's mid-plane (Z_E / 2 from the beam
///                 plane): a ray leaving at x_e with eps lands at x_e + (Z_E / 2 + Z_B - Z_E) eps
///                 instead of its entry point: the apparent displacement (scene units, and beam
///                 pixels: a telecentric camera with one pixel per beam pixel). The warped image of
///                 a random-dot pattern on that plane is the pattern at the landing points.
///                 With a camera at a finite distance Z_C in front of the mid-plane (a pinhole P on
///                 the beam axis, Z_C > Z_E / 2), the BOS rays are the camera's own: pixel (ix, iy)
///                 looks from P through its beam-plane point q, is traced through the field
///                 (exact, curved) and continued straight to the background plane, where it lands
///                 at B instead of the undisturbed B0 = P + (q - P)(Z_C + Z_B)/(Z_C - Z_E / 2). The
///                 displacement B - B0 (scene units, on the background) and the apparent shift in
///                 camera pixels, (B - B0)(Z_C - Z_E / 2)/(Z_C + Z_B) / pixel (the camera's pixels
///                 are the beam plane's, seen from P). Paraxially: B - B0 = Z_B eps(x_m) at the
///                 mid-plane crossing x_m = q Z_C / (Z_C - Z_E / 2), and the shift in the image
///                 M Z_B eps with M = f / (Z_C + Z_B) (docs/flow-imaging.md).
///                 The pattern on the background: random dots, or a grey image the user gives
///                 (BackgroundPattern, e.g. read from a PNG by grin_vtk), bilinear between its
///                 pixels, repeated beyond its edges.
/// Pixel (ix, iy) is element iy * nx + ix, ix along u, iy along v (row 0 at -v).
/// Results depend on the scene and spec alone, never on the thread count.
#pragma once

#include <cmath>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "grin/tracer.h"

namespace grin::flow {

struct BeamSpec {
  Vec3 center;                 ///< centre of the beam plane
  Vec3 direction{0, 0, 1};     ///< unit
  Vec3 u{1, 0, 0};             ///< unit, normal to direction; v = direction x u
  double width = 1, height = 1;
  int nx = 128, ny = 128;
  double wavelength = 550;     ///< nm (dispersive media; interferogram)
};

/// A grey background image for BOS: value(ix, iy) = grey[iy * nx + ix] in [0, 1], pixel (0, 0) at
/// (-width / 2, -height / 2) of the background plane's (u, v) coordinates (row 0 at -v), pixel
/// centres at half a pixel in, repeated periodically beyond its edges.
struct BackgroundPattern {
  int nx = 0, ny = 0;
  std::vector<float> grey;
  double width = 0, height = 0;  ///< scene units
  std::string source;            ///< where it came from (a file), for messages and summaries
  bool empty() const { return grey.empty(); }
  /// Bilinear between pixel centres, periodic.
  double at(double x, double y) const;
};

struct FlowSpec {
  BeamSpec beam;
  /// n0, the index of the undisturbed beam; NaN: the medium's index at the beam's centre.
  double referenceIndex = NAN;
  double unitMeters = 1e-3;    ///< metres per scene unit (the wavelength in scene units)
  // Shadowgraph
  double screenDistance = 0;   ///< D, behind the exit plane
  int screenBin = 4;           ///< beam pixels per screen pixel, per axis
  // Knife-edge schlieren
  double focalLength = 1000;   ///< f of the schlieren lens (scene units)
  double sourceImage = 1;      ///< a, the uncovered height of the source image (scene units)
  double knifeAngleDeg = 0;    ///< direction of the edge normal e from u towards v
  double cutoff = 0.5;         ///< c, the fraction of the source image the edge hides, [0, 1)
  double colorRange = NAN;     ///< colour filter: |f eps| at full saturation; NaN: sourceImage
  // Finite-fringe interferogram
  double fringeSpacing = NAN;  ///< Lambda on the beam plane (scene units); NaN: 8 beam pixels
  double fringeAngleDeg = 0;   ///< direction of the fringe normal e_f from u towards v
  // BOS
  double backgroundDistance = NAN;  ///< Z_B behind the mid-plane; NaN: Z_E (twice the half depth)
  double dotRadius = NAN;      ///< random dots: Gaussian radius (scene units); NaN: 1.2 beam pixels
  double dotSpacing = NAN;     ///< one dot per cell of this size; NaN: 4 dot radii
  std::uint64_t seed = 0;      ///< dot positions
  /// Z_C, the BOS camera's pinhole in front of the mid-plane; +inf: telecentric (the beam).
  double cameraDistance = INFINITY;
  /// A pattern file to load (grin_vtk::loadBackgroundPattern reads PNGs into `pattern`), and
  /// its size on the background plane (scene units; height 0: from the image's aspect).
  std::string patternFile;
  double patternWidth = NAN, patternHeight = 0;
  BackgroundPattern pattern;   ///< given: used instead of random dots
};

struct FlowImages {
  int nx = 0, ny = 0;
  double pixelWidth = 0, pixelHeight = 0;
  double n0 = 1, exitDistance = 0, backgroundPlane = 0, lambda = 0;  ///< scene units
  std::vector<double> epsX, epsY;          ///< deflection (tangent of the angle)
  std::vector<double> shiftX, shiftY;      ///< exit point minus entry point (scene units)
  std::vector<double> dOPL;                ///< scene units
  std::vector<double> fringes;             ///< [0, 1], infinite fringe
  std::vector<double> fringesFinite;       ///< [0, 1], finite fringe (tilted reference beam)
  double fringeSpacing = 0;                ///< Lambda used (scene units)
  std::vector<double> schlieren;           ///< I/I0
  std::vector<float> color;                ///< RGB per pixel, [0, 1]
  std::vector<double> bosX, bosY;          ///< scene units, on the background plane
  std::vector<double> bosPixelsX, bosPixelsY;  ///< the apparent shift in camera pixels
  std::vector<double> background, warped;  ///< the dot pattern undisturbed and as seen
  std::vector<double> shadowJacobian;      ///< I/I0 = 1 / det J, NaN past a caustic
  std::vector<std::uint8_t> valid;         ///< 1 where the ray reached the exit plane
  // Exit state of each ray on the exit plane (world)
  std::vector<Vec3> exitPoint, exitDirection;
  // Shadowgraph screen
  int sx = 0, sy = 0;
  std::vector<double> shadow, shadowSigma;  ///< I/I0 and one sigma
  std::vector<double> shadowCounts;        ///< rays landed (bilinear shares)
  std::int64_t raysLost = 0;               ///< rays that did not reach the exit plane
  TraceSummary trace;
};

/// Traces the beam through the tracer's world and forms every image. Throws grin::Error on a
/// beam that does not start inside the box, a background plane inside the field, or a spec out
/// of range. `progress(done, total)` is called now and then while the rays are traced (total:
/// every ray traced, the BOS camera's own rays included); an exception it throws stops the run.
FlowImages computeFlow(const Tracer& tracer, const FlowSpec& spec, int threads = 0,
                       const std::function<void(std::size_t, std::size_t)>& progress = {});

/// The rays computeFlow traces for `spec`: the beam's, and as many again for a BOS camera.
std::size_t flowRayCount(const FlowSpec& spec);

/// The colour filter's RGB for a spot displaced by (fx, fy) = f eps / range: hue from its
/// direction, saturation its length (capped at 1), value 1.
void filterColour(double fx, double fy, float rgb[3]);

/// The beam's seeds, pixel (ix, iy) at index iy * nx + ix.
std::vector<Seed> beamSeeds(const BeamSpec& beam);

/// The random-dot pattern at (x, y) of the background plane (scene units): a sum of Gaussian dots
/// of radius r, one at a random place in each cell of size `spacing`, capped at 1.
double dotPattern(double x, double y, double r, double spacing, std::uint64_t seed);

/// The "schlieren" section of a scene as a FlowSpec (docs/flow-imaging.md); defaults from the
/// scene's box (the beam fills the box's face at -z, along +z). Errors name `label` and the
/// field's JSON pointer.
FlowSpec parseFlowSpec(const std::string& sceneText, const std::string& label, const Box& bounds,
                       double unitMeters);

}  // namespace grin::flow
