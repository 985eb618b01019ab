/// @file field.h
/// @brief A field from a VTK pipeline as a grin medium: what vtkGrinRayTracer and
/// vtkGrinReceiver do with the data set on their input port 0 (vtkStreamTracer's convention).
///
/// vtkImageData with the array on its points is taken as it is, one voxel per point (its spacing
/// may differ per axis: box voxels); any other
/// vtkDataSet (an unstructured CFD mesh, cell data, rectilinear grids) is first resampled to
/// image data by vtkResampleToImage with uniform voxels of ResampleSpacing (or, when that is 0,
/// ResampleMaximumDimension points along the longest side), points outside the data set taking
/// the background. The array's values become n through lib/grin/media/gas.h (the index, a
/// density through Gladstone-Dale, a temperature through the ideal-gas law at a constant
/// pressure or a second array's), and n a sparse grid (lib/grin/media/dense.h, the arithmetic of
/// `grin convert`: equal values give equal grids, bit for bit) stored as the deviation from the
/// background: voxels within Tolerance of it stay inactive.
#pragma once

#include <vtkDataSet.h>

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "grin/media/gas.h"
#include "grin/media/vdb.h"
#include "grin/scene.h"

namespace grin::vtk {

struct FieldOptions {
  FieldQuantity quantity = FieldQuantity::Index;
  double K = kAirGladstoneDale;          ///< Gladstone-Dale constant (1 / the density's unit)
  double pressure = kStandardPressure;   ///< a temperature field's pressure without a pressure array
  double gasConstant = kAirGasConstant;  ///< R_s (J/(kg K))
  double tolerance = 1e-7;               ///< |n - background| <= tolerance: inactive voxel
  double background = 0;                 ///< n outside the field; <= 0: n at its first (valid) point
  VdbInterpolation interpolation = VdbInterpolation::Tricubic;
  double resampleSpacing = 0;            ///< voxel size for non-image inputs; 0: from the next
  int resampleMaximumDimension = 100;    ///< points along the longest side when resampling
  bool operator==(const FieldOptions& o) const;
};

/// Which arrays of the data set hold the field and (optionally) the pressure.
struct FieldArrays {
  std::string name;             ///< empty: the active point scalars
  bool cells = false;           ///< the array is cell data
  std::string pressure;         ///< empty: FieldOptions::pressure
  bool pressureCells = false;
};

struct FieldMedium {
  MediumPtr medium;
  Box bounds;                       ///< the box of the image's points (the default scene bounds)
  std::array<int, 3> dims{0, 0, 0};
  Vec3 spacing;                     ///< (dx, dy, dz)
  bool resampled = false;
  std::uint64_t activeVoxels = 0;
  std::size_t memoryBytes = 0;      ///< the grid and the medium's own structures when built
};

/// Builds the medium. Throws grin::Error prefixed by `label` (a missing or vector array, a
/// rotated image or one of spacing <= 0, a flat field, invalid values naming the point).
FieldMedium fieldMedium(vtkDataSet* field, const FieldArrays& arrays, const FieldOptions& options,
                        const std::string& label);

/// The medium of the last input, rebuilt only when the data set, its MTime, the arrays or the
/// options change.
class FieldCache {
 public:
  const FieldMedium& get(vtkDataSet* field, const FieldArrays& arrays, const FieldOptions& options,
                         const std::string& label);
  /// Media built so far (a test that nothing is rebuilt without a change).
  int builds() const { return mBuilds; }
  /// Changes whenever the medium is rebuilt.
  std::uint64_t generation() const { return std::uint64_t(mBuilds); }
  void clear() { mHave = false; }

 private:
  bool mHave = false;
  const void* mData = nullptr;
  vtkMTimeType mTime = 0;
  FieldArrays mArrays;
  FieldOptions mOptions;
  FieldMedium mMedium;
  int mBuilds = 0;
};

/// The field's arrays as SetInputArrayToProcess chose them (index 0: the field, 1: a pressure),
/// from the algorithm's input array information.
FieldArrays fieldArraysFrom(vtkInformation* fieldInfo, vtkInformation* pressureInfo);

/// Where a filter's scene comes from (a file, JSON text, a grin::Scene built in code, or nothing
/// but a field), and the scene made last: made again only when the file's modification time,
/// the text, the field's medium or whether seeds come from a port change. Around a field the
/// scene names its medium "field" and gets these defaults (grin::SceneContext): "medium":
/// "field" and the field's box as "bounds" when the JSON gives none, "seeds" optional when seed
/// points come from a port.
class SceneSource {
 public:
  enum class Kind { None, File, Json, Object };
  /// Each returns false when nothing changed.
  bool setFile(const std::string& path);
  bool setJson(const std::string& text);
  void setScene(const Scene& scene);
  Kind kind() const { return mKind; }
  const std::string& file() const { return mFile; }
  const std::string& json() const { return mJson; }
  /// `field` may be null (the scene's own media). Throws grin::Error.
  const Scene& scene(const FieldMedium* field, bool seedsGiven);

 private:
  Kind mKind = Kind::None;
  std::string mFile, mJson;
  std::optional<Scene> mScene;
  std::string mKey;  ///< what mScene was made from
};

/// The medium's name in the scene ("medium": "field" is the default when a field is given).
inline constexpr const char* kFieldMediumName = "field";

}  // namespace grin::vtk

/// Setters and getters for FieldOptions members of a filter (member FieldOpts), as VTK's macros
/// make them: a change marks the filter modified.
#define GRIN_FIELD_PROPERTY(Name, type, member)            \
  void Set##Name(type value) {                              \
    if (!(this->FieldOpts.member == value)) {               \
      this->FieldOpts.member = value;                       \
      this->Modified();                                     \
    }                                                       \
  }                                                         \
  type Get##Name() const { return this->FieldOpts.member; }
