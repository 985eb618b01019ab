/// @file vtkGrinRayTracer.h
/// @brief A VTK filter that traces a curved ray from every input point through a grin scene.
///
/// Input port 0: any vtkDataSet whose points are the ray origins, with a 3-component point array
/// `Direction` (need not be unit) and optionally a 1-component `Wavelength` array (nanometres;
/// 550 without it). The scene (medium and bounding box, and the integrator settings used by
/// default) comes from a JSON file (SetSceneFileName), JSON text (SetSceneJSON) or a grin::Scene
/// built in code (SetScene); setting one of the three replaces the others. With no input
/// connection the scene's own seeds are traced.
///
/// Output: the polylines and arrays of `grin trace` (grin::vtk::pathsToPolyData): one polyline per
/// input point, in point order, SeedIds = the input point id; point arrays RefractiveIndex,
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
/// Errors (a scene that does not load, no Direction array, a bad Wavelength) are reported with
/// vtkErrorMacro (an ErrorEvent observer receives the message) and RequestData returns 0 with an
/// empty output.
///
/// @warning The filter links Debian's C++ VTK. Do not load it into a process that already has
/// another VTK (a PyPI wheel, ParaView): use grin.vtk.RayTracer there (docs/paraview.md).
#pragma once

#include <memory>
#include <string>

#include <vtkPolyDataAlgorithm.h>

namespace grin {
struct Scene;
}

class vtkGrinRayTracer : public vtkPolyDataAlgorithm {
 public:
  static vtkGrinRayTracer* New();
  vtkTypeMacro(vtkGrinRayTracer, vtkPolyDataAlgorithm)
  void PrintSelf(ostream& os, vtkIndent indent) override;

  enum Integrators { USE_SCENE = -1, EULER = 0, RK4 = 1, ADAPTIVE = 2, SHARMA = 3, SYMPLECTIC = 4 };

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

 private:
  vtkGrinRayTracer(const vtkGrinRayTracer&) = delete;
  void operator=(const vtkGrinRayTracer&) = delete;

  struct Internals;
  std::unique_ptr<Internals> Impl;
};
