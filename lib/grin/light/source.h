/// @file source.h
/// @brief Light sources: where photons start, in which direction, with how much power.
///
/// Kinds: a point, a small disk (LED) with an angular distribution about its normal, a
/// collimated beam with a disk cross-section, and an area emitter over a mesh object (uniform
/// over its area, Lambertian about each triangle's outward normal). Power is radiant power in
/// watts; the spectrum is a set of wavelengths with power fractions (spectrum.h).
/// Every draw comes from the caller's CounterRng: an emitted photon is a function of
/// (seed, photon index) only.
#pragma once

#include <string>
#include <vector>

#include "grin/geometry/mesh.h"
#include "grin/light/spectrum.h"
#include "grin/random.h"
#include "grin/vec3.h"

namespace grin {

class Field;
class Geometry;

/// Radiant intensity against the angle theta from the source's axis.
struct AngularDistribution {
  enum class Type { Isotropic, Lambertian, Cone, Table } type = Type::Isotropic;
  double halfAngle = 0;  ///< cone: radians
  /// table: I(theta) at increasing angles (radians, first 0), linear between, 0 beyond the last.
  std::vector<double> tableAngles, tableIntensity;

  /// Prepares the sampling table (call once after filling the fields).
  void prepare();
  /// Cosine of a drawn angle from the axis, and the azimuth, from two uniforms.
  double sampleCosTheta(double u) const;
  /// Radiant intensity per watt emitted, at angle theta (W/sr per W): integrates to 1 over the
  /// sphere.
  double intensityPerWatt(double theta) const;
  /// From a source's "distribution" (docs/scene-format.md): isotropic, lambertian, cone, table.
  static AngularDistribution fromJson(const Field& f);

 private:
  std::vector<double> mCdfTheta, mCdf;  ///< tabulated CDF of theta (table type)
  double mNorm = 1;                      ///< integral of I(theta) over the sphere (table type)
};

struct EmittedRay {
  Vec3 origin;
  Vec3 direction;  ///< unit
};

struct LightSource {
  enum class Type { Point, Led, Beam, Area } type = Type::Point;
  std::string name;
  double power = 1;          ///< watts
  Vec3 position;             ///< point; LED and beam: the disk centre
  Vec3 axis{0, 0, 1};        ///< LED: the normal; beam: the direction; point: the axis of `angular`
  double radius = 0;         ///< LED, beam: disk radius
  AngularDistribution angular;
  Spectrum spectrum;
  int object = -1;           ///< area: index of the emitting object
  /// area: the emitting triangles (copied from the object's mesh) and their area CDF.
  TriangleMesh mesh;
  std::vector<double> areaCdf;
  double area = 0;           ///< area: total (scene units^2)
  double offset = 0;         ///< area: start this far off the surface (scene units)

  /// Prepares tables (area CDF, angular CDF). Call once after filling the fields.
  void prepare();
  /// Draws one emitted ray.
  EmittedRay emit(CounterRng& rng) const;
};

/// Two unit vectors completing the unit `w` to a right-handed frame (u, v, w).
void orthonormalBasis(const Vec3& w, Vec3& u, Vec3& v);
/// A unit vector perpendicular to the unit `u` (the default "u" of seed grids and receivers).
Vec3 anyPerpendicular(const Vec3& u);

/// A scene's "sources" (docs/scene-format.md) in order, each prepared, inside `bounds`, an area
/// source on a mesh object of `geometry`; their powers must add up to a finite total.
std::vector<LightSource> sourcesFromJson(const Field& list, const Box& bounds, const Geometry* geometry);
/// The index in `geometry` of the object the string field `f` names (a scene's "object" fields).
int objectIndex(const Field& f, const Geometry* geometry);

}  // namespace grin
