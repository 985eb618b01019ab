/// @file vtkGrinRayTracer.h
/// @brief A VTK filter that traces a curved ray from every seed point through a grin scene,
/// taking the medium from the pipeline as vtkStreamTracer takes its vector field.
///
/// Input port 0 (optional): the field, any vtkDataSet (grin_vtk/field.h): vtkImageData as it is,
/// anything else resampled to uniform voxels (ResampleSpacing, ResampleMaximumDimension). The
/// array is chosen with SetInputArrayToProcess(0, 0, 0, FIELD_ASSOCIATION_POINTS, name) (the
/// active scalars without it); a pressure array for a temperature field with
/// SetInputArrayToProcess(1, ...). Quantity says what it holds: the index n, a density
/// (Gladstone-Dale n = 1 + K rho) or a temperature (ideal gas rho = p / (R_s T) at Pressure or
/// the pressure array, then Gladstone-Dale). The field becomes a sparse grid medium named
/// "field" (voxels within Tolerance of the background stay inactive; GetActiveVoxels,
/// GetMediumMemory), rebuilt only when the input's MTime or a field property changes. The
/// scene then gives what the field does not; "medium" defaults to "field" and "bounds" to the
/// field's box, and the scene may be left out altogether.
///
/// Input port 1 (SetSourceConnection, optional): the seed points, any vtkDataSet whose points
/// are the ray origins, with a 3-component point array `Direction` (need not be unit) and
/// optionally a 1-component `Wavelength` array (nanometres; 550 without it). Without seeds the
/// scene's own are traced.
///
/// The scene (medium and bounding box, and the integrator settings used by default) comes from
/// a JSON file (SetSceneFileName), JSON text (SetSceneJSON) or a grin::Scene built in code
/// (SetScene, not with a field); setting one of the three replaces the others.
///
/// Output: the polylines and arrays of `grin trace` (grin::vtk::pathsToPolyData): one polyline per
/// seed point, in point order, SeedIds = the seed's point id; point arrays RefractiveIndex,
/// OpticalPathLength, ArcLength, RayParameter, Direction; cell arrays SeedIds,
/// ReasonForTermination (vtkStreamTracer's numbers where they mean the same), NumberOfSteps.
///
/// Parameters follow vtkStreamTracer where the meaning is the same. Each has a "use the scene's
/// value" default (IntegratorType USE_SCENE = -1, the others 0):
///  - IntegratorType: EULER, RK4, ADAPTIVE (error-controlled, like RUNGE_KUTTA45), SHARMA,
///    SYMPLECTIC (the numbering of grin.vtk.RayTracer);
///  - InitialIntegrationStep: arc length of a step at the seed (adaptive: the first step), in the
///    scene's length unit (vtkStreamTracer's LENGTH_UNIT);
///  - MaximumError: the adaptive integrator's local error per unit arc length;
///  - MaximumNumberOfSteps, MaximumPropagation (arc length);
///  - NumberOfThreads (0: all cores; the paths do not depend on it).
///
/// Errors (a scene that does not load, a missing field array, no Direction array, a bad
/// Wavelength, seeds connected to port 0) are reported with vtkErrorMacro (an ErrorEvent
/// observer receives the message) and RequestData returns 0 with an empty output.
///
/// @warning The filter links Debian's C++ VTK. Do not load it into a process that already has
/// another VTK (a PyPI wheel, ParaView): use grin.vtk.FieldRayTracer there (docs/paraview.md).
#pragma once

#include <memory>
#include <string>

#include <vtkPolyDataAlgorithm.h>

#include "grin_vtk/field.h"

class vtkGrinRayTracer : public vtkPolyDataAlgorithm {
 public:
  static vtkGrinRayTracer* New();
  vtkTypeMacro(vtkGrinRayTracer, vtkPolyDataAlgorithm)
  void PrintSelf(ostream& os, vtkIndent indent) override;

  enum Integrators { USE_SCENE = -1, EULER = 0, RK4 = 1, ADAPTIVE = 2, SHARMA = 3, SYMPLECTIC = 4 };

  enum Quantities { INDEX = 0, DENSITY = 1, TEMPERATURE = 2 };
  enum Interpolations { TRILINEAR = 0, TRICUBIC = 1 };

  /// The seed points (input port 1), as vtkStreamTracer's source.
  void SetSourceConnection(vtkAlgorithmOutput* output) { this->SetInputConnection(1, output); }
  void SetSourceData(vtkDataSet* seeds);
  vtkDataSet* GetSource();

  /// What the field's array holds.
  void SetQuantity(int q);
  int GetQuantity() const { return static_cast<int>(this->FieldOpts.quantity); }
  void SetQuantityToIndex() { this->SetQuantity(INDEX); }
  void SetQuantityToDensity() { this->SetQuantity(DENSITY); }
  void SetQuantityToTemperature() { this->SetQuantity(TEMPERATURE); }
  /// Gladstone-Dale K (1 / the density's unit; air at 589 nm, 2.26e-4 m^3/kg, by default).
  GRIN_FIELD_PROPERTY(GladstoneDale, double, K)
  /// K = air's at this vacuum wavelength (nm), grin::airGladstoneDale.
  void SetGladstoneDaleToAir(double wavelengthNm);
  /// A temperature field's pressure (Pa) without a pressure array; R_s of the gas (air's).
  GRIN_FIELD_PROPERTY(Pressure, double, pressure)
  GRIN_FIELD_PROPERTY(GasConstant, double, gasConstant)
  /// |n - background| <= Tolerance: the voxel stays inactive.
  GRIN_FIELD_PROPERTY(Tolerance, double, tolerance)
  /// n outside the field; 0: n at its first point.
  GRIN_FIELD_PROPERTY(Background, double, background)
  void SetInterpolation(int i);
  int GetInterpolation() const { return static_cast<int>(this->FieldOpts.interpolation); }
  void SetInterpolationToTrilinear() { this->SetInterpolation(TRILINEAR); }
  void SetInterpolationToTricubic() { this->SetInterpolation(TRICUBIC); }
  /// Non-image fields: the voxel size of the resampling (0: ResampleMaximumDimension points
  /// along the longest side, 100 by default).
  GRIN_FIELD_PROPERTY(ResampleSpacing, double, resampleSpacing)
  GRIN_FIELD_PROPERTY(ResampleMaximumDimension, int, resampleMaximumDimension)
  /// The field's medium after the last run: active voxels, bytes, and how often it was built.
  std::uint64_t GetActiveVoxels() const;
  std::size_t GetMediumMemory() const;
  int GetMediumBuilds() const;

  /// The scene JSON file; read again when the file changes.
  void SetSceneFileName(const char* path);
  const char* GetSceneFileName() const;
  /// The scene as JSON text.
  void SetSceneJSON(const char* text);
  const char* GetSceneJSON() const;
  /// A scene built in code (copied; its medium is shared).
  void SetScene(const grin::Scene& scene);

  vtkSetClampMacro(IntegratorType, int, USE_SCENE, SYMPLECTIC);
  vtkGetMacro(IntegratorType, int);
  void SetIntegratorTypeToSceneDefault() { this->SetIntegratorType(USE_SCENE); }
  void SetIntegratorTypeToEuler() { this->SetIntegratorType(EULER); }
  void SetIntegratorTypeToRK4() { this->SetIntegratorType(RK4); }
  void SetIntegratorTypeToAdaptive() { this->SetIntegratorType(ADAPTIVE); }
  void SetIntegratorTypeToSharma() { this->SetIntegratorType(SHARMA); }
  void SetIntegratorTypeToSymplectic() { this->SetIntegratorType(SYMPLECTIC); }

  /// 0: the scene's step.
  vtkSetClampMacro(InitialIntegrationStep, double, 0.0, VTK_DOUBLE_MAX);
  vtkGetMacro(InitialIntegrationStep, double);
  /// 0: the scene's tolerance.
  vtkSetClampMacro(MaximumError, double, 0.0, VTK_DOUBLE_MAX);
  vtkGetMacro(MaximumError, double);
  /// 0: the scene's limit.
  vtkSetClampMacro(MaximumNumberOfSteps, vtkIdType, 0, VTK_ID_MAX);
  vtkGetMacro(MaximumNumberOfSteps, vtkIdType);
  /// 0: the scene's limit (infinite unless the scene sets one).
  vtkSetClampMacro(MaximumPropagation, double, 0.0, VTK_DOUBLE_MAX);
  vtkGetMacro(MaximumPropagation, double);
  /// 0: all cores.
  vtkSetClampMacro(NumberOfThreads, int, 0, VTK_INT_MAX);
  vtkGetMacro(NumberOfThreads, int);

 protected:
  vtkGrinRayTracer();
  ~vtkGrinRayTracer() override;

  int FillInputPortInformation(int port, vtkInformation* info) override;
  int RequestData(vtkInformation*, vtkInformationVector**, vtkInformationVector*) override;

  int IntegratorType = USE_SCENE;
  double InitialIntegrationStep = 0;
  double MaximumError = 0;
  vtkIdType MaximumNumberOfSteps = 0;
  double MaximumPropagation = 0;
  int NumberOfThreads = 0;
  grin::vtk::FieldOptions FieldOpts;

 private:
  vtkGrinRayTracer(const vtkGrinRayTracer&) = delete;
  void operator=(const vtkGrinRayTracer&) = delete;

  struct Internals;
  std::unique_ptr<Internals> Impl;
};
