/// @file vtkGrinReceiver.h
/// @brief A VTK source: photon-mapped irradiance on one receiver of a grin scene, as image data.
///
/// The scene (sources, media, surfaces, receivers) comes from a JSON file (SetSceneFileName) or
/// JSON text (SetSceneJSON). Input port 0 (optional) is a field from the pipeline, taken as
/// vtkGrinRayTracer takes it (grin_vtk/field.h: the array by SetInputArrayToProcess, Quantity,
/// GladstoneDale, Pressure or a pressure array, Tolerance, Interpolation, resampling of non-image
/// data): a grid medium named "field", the default "medium", with the field's box the default
/// "bounds" (a non-image field needs "bounds" in the scene: the receiver's grid is given before
/// the field is resampled), rebuilt only when the input's MTime or a field property changes. RequestData traces NumberOfPhotons photons from the scene's sources
/// (grin::renderPhotons, the light of `grin render`) and outputs the receiver chosen by
/// ReceiverName (empty: the first) as grin::vtk::receiverToImageData makes it: nx x ny x 1
/// points on the pixel centres, origin pixel (0, 0), spacing the pixel size, direction matrix
/// (u, v, u x v) of the receiver's grid, point arrays Irradiance [W/m^2], Illuminance [lux] and
/// PhotonNoise (one sigma of Irradiance). RequestInformation gives the whole extent, origin,
/// spacing and direction before any photon is traced.
///
/// Seed (default: the scene's "seed") and NumberOfPhotons decide the image; NumberOfThreads
/// (0: all cores) does not. Progress events come from the pipeline's thread between waves of
/// photons; SetAbortExecute(1) stops the run and leaves an empty output. After a run,
/// GetReceivedPower / GetEmittedPower / GetEnergyImbalance give the energy budget of all sources.
/// Errors (a scene that does not load, no sources, no such receiver) go through vtkErrorMacro and
/// leave an empty output.
///
/// @warning Links Debian's C++ VTK: in ParaView or next to a PyPI VTK use grin.vtk.Receiver.
#pragma once

#include <memory>
#include <string>

#include <vtkImageAlgorithm.h>

#include "grin_vtk/field.h"

class vtkGrinReceiver : public vtkImageAlgorithm {
 public:
  static vtkGrinReceiver* New();
  vtkTypeMacro(vtkGrinReceiver, vtkImageAlgorithm)
  void PrintSelf(ostream& os, vtkIndent indent) override;

  /// The scene JSON file (replaces JSON text).
  void SetSceneFileName(const char* path);
  /// The scene as JSON text (replaces a file).
  void SetSceneJSON(const char* text);
  /// The receiver to output (empty: the scene's first).
  vtkSetStdStringFromCharMacro(ReceiverName);
  vtkGetCharFromStdStringMacro(ReceiverName);

  vtkSetClampMacro(NumberOfPhotons, vtkIdType, 1, VTK_ID_MAX);
  vtkGetMacro(NumberOfPhotons, vtkIdType);
  /// The random seed; negative: the scene's.
  vtkSetMacro(Seed, vtkTypeInt64);
  vtkGetMacro(Seed, vtkTypeInt64);
  vtkSetClampMacro(NumberOfThreads, int, 0, VTK_INT_MAX);
  vtkGetMacro(NumberOfThreads, int);

  enum Quantities { INDEX = 0, DENSITY = 1, TEMPERATURE = 2 };
  enum Interpolations { TRILINEAR = 0, TRICUBIC = 1 };
  /// The field (input port 0): what its array holds, and how it becomes a grid (vtkGrinRayTracer).
  void SetQuantity(int q);
  int GetQuantity() const { return static_cast<int>(this->FieldOpts.quantity); }
  GRIN_FIELD_PROPERTY(GladstoneDale, double, K)
  void SetGladstoneDaleToAir(double wavelengthNm);
  GRIN_FIELD_PROPERTY(Pressure, double, pressure)
  GRIN_FIELD_PROPERTY(GasConstant, double, gasConstant)
  GRIN_FIELD_PROPERTY(Tolerance, double, tolerance)
  GRIN_FIELD_PROPERTY(Background, double, background)
  void SetInterpolation(int i);
  int GetInterpolation() const { return static_cast<int>(this->FieldOpts.interpolation); }
  GRIN_FIELD_PROPERTY(ResampleSpacing, double, resampleSpacing)
  GRIN_FIELD_PROPERTY(ResampleMaximumDimension, int, resampleMaximumDimension)
  std::uint64_t GetActiveVoxels() const;
  std::size_t GetMediumMemory() const;
  int GetMediumBuilds() const;

  /// The last run's energy budget over all sources (watts).
  double GetEmittedPower() const { return this->Emitted; }
  double GetReceivedPower() const { return this->Received; }
  /// (emitted - accounted) / emitted of the last run (0 to rounding).
  double GetEnergyImbalance() const { return this->Imbalance; }

 protected:
  vtkGrinReceiver();
  ~vtkGrinReceiver() override;
  int FillInputPortInformation(int port, vtkInformation* info) override;
  int RequestInformation(vtkInformation*, vtkInformationVector**, vtkInformationVector*) override;
  int RequestUpdateExtent(vtkInformation*, vtkInformationVector**, vtkInformationVector*) override;
  int RequestData(vtkInformation*, vtkInformationVector**, vtkInformationVector*) override;

  std::string ReceiverName;
  vtkIdType NumberOfPhotons = 100000;
  vtkTypeInt64 Seed = -1;
  int NumberOfThreads = 0;
  double Emitted = 0, Received = 0, Imbalance = 0;
  grin::vtk::FieldOptions FieldOpts;

 private:
  vtkGrinReceiver(const vtkGrinReceiver&) = delete;
  void operator=(const vtkGrinReceiver&) = delete;
  struct Internals;
  std::unique_ptr<Internals> Impl;
};
