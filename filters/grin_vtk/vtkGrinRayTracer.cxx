#include "grin_vtk/vtkGrinRayTracer.h"

#include <vtkDataArray.h>
#include <vtkDataSet.h>
#include <vtkDataSetAttributes.h>
#include <vtkExecutive.h>
#include <vtkImageData.h>
#include <vtkInformation.h>
#include <vtkInformationVector.h>
#include <vtkObjectFactory.h>
#include <vtkPointData.h>
#include <vtkPolyData.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <optional>

#include "grin/error.h"
#include "grin/scene.h"
#include "grin/settings.h"
#include "grin/tracer.h"
#include "grin_vtk/paths.h"

vtkStandardNewMacro(vtkGrinRayTracer);

struct vtkGrinRayTracer::Internals {
  grin::vtk::SceneSource scene;
  grin::vtk::FieldCache field;
  const grin::vtk::FieldMedium* last = nullptr;  ///< the field of the last run
};

vtkGrinRayTracer::vtkGrinRayTracer() : Impl(new Internals) {
  this->SetNumberOfInputPorts(2);
  this->SetNumberOfOutputPorts(1);
  // The field's array: the active point scalars unless SetInputArrayToProcess says otherwise.
  this->SetInputArrayToProcess(0, 0, 0, vtkDataObject::FIELD_ASSOCIATION_POINTS,
                               vtkDataSetAttributes::SCALARS);
}

vtkGrinRayTracer::~vtkGrinRayTracer() = default;

void vtkGrinRayTracer::SetSceneFileName(const char* path) {
  if (this->Impl->scene.setFile(path ? path : "")) this->Modified();
}

const char* vtkGrinRayTracer::GetSceneFileName() const {
  return this->Impl->scene.kind() == grin::vtk::SceneSource::Kind::File ? this->Impl->scene.file().c_str()
                                                                        : nullptr;
}

void vtkGrinRayTracer::SetSceneJSON(const char* text) {
  if (this->Impl->scene.setJson(text ? text : "")) this->Modified();
}

const char* vtkGrinRayTracer::GetSceneJSON() const {
  return this->Impl->scene.kind() == grin::vtk::SceneSource::Kind::Json ? this->Impl->scene.json().c_str()
                                                                        : nullptr;
}

void vtkGrinRayTracer::SetScene(const grin::Scene& scene) {
  this->Impl->scene.setScene(scene);
  this->Modified();
}

void vtkGrinRayTracer::SetSourceData(vtkDataSet* seeds) { this->SetInputData(1, seeds); }

vtkDataSet* vtkGrinRayTracer::GetSource() {
  if (this->GetNumberOfInputConnections(1) < 1) return nullptr;
  return vtkDataSet::SafeDownCast(this->GetExecutive()->GetInputData(1, 0));
}

void vtkGrinRayTracer::SetQuantity(int q) {
  q = std::clamp(q, int(INDEX), int(TEMPERATURE));
  if (q == this->GetQuantity()) return;
  this->FieldOpts.quantity = static_cast<grin::FieldQuantity>(q);
  this->Modified();
}

void vtkGrinRayTracer::SetGladstoneDaleToAir(double nm) {
  try {
    this->SetGladstoneDale(grin::airGladstoneDale(nm));
  } catch (const std::exception& e) {
    vtkErrorMacro(<< e.what());
  }
}

void vtkGrinRayTracer::SetInterpolation(int i) {
  const auto v = i <= TRILINEAR ? grin::VdbInterpolation::Trilinear : grin::VdbInterpolation::Tricubic;
  if (v == this->FieldOpts.interpolation) return;
  this->FieldOpts.interpolation = v;
  this->Modified();
}

std::uint64_t vtkGrinRayTracer::GetActiveVoxels() const {
  return this->Impl->last ? this->Impl->last->activeVoxels : 0;
}
std::size_t vtkGrinRayTracer::GetMediumMemory() const {
  return this->Impl->last ? this->Impl->last->memoryBytes : 0;
}
int vtkGrinRayTracer::GetMediumBuilds() const { return this->Impl->field.builds(); }

int vtkGrinRayTracer::FillInputPortInformation(int port, vtkInformation* info) {
  if (port < 0 || port > 1) return 0;
  info->Set(vtkAlgorithm::INPUT_REQUIRED_DATA_TYPE(), "vtkDataSet");
  info->Set(vtkAlgorithm::INPUT_IS_OPTIONAL(), 1);
  return 1;
}

namespace {

grin::IntegratorType toGrin(int type) {
  switch (type) {
    case vtkGrinRayTracer::EULER: return grin::IntegratorType::Euler;
    case vtkGrinRayTracer::RK4: return grin::IntegratorType::RK4;
    case vtkGrinRayTracer::ADAPTIVE: return grin::IntegratorType::Adaptive;
    case vtkGrinRayTracer::SYMPLECTIC: return grin::IntegratorType::Symplectic;
    default: return grin::IntegratorType::Sharma;
  }
}

/// Seeds from the input's points, `Direction` and `Wavelength` arrays. Throws grin::Error.
std::vector<grin::Seed> seedsFrom(vtkDataSet* input) {
  const vtkIdType n = input->GetNumberOfPoints();
  vtkDataArray* dir = input->GetPointData()->GetArray("Direction");
  if (!dir) throw grin::Error("the input has no point array \"Direction\" (3 components)");
  if (dir->GetNumberOfComponents() != 3)
    throw grin::Error("the point array \"Direction\" has " +
                      std::to_string(dir->GetNumberOfComponents()) + " components, not 3");
  vtkDataArray* wl = input->GetPointData()->GetArray("Wavelength");
  if (wl && wl->GetNumberOfComponents() != 1)
    throw grin::Error("the point array \"Wavelength\" has " +
                      std::to_string(wl->GetNumberOfComponents()) + " components, not 1");
  std::vector<grin::Seed> seeds(static_cast<std::size_t>(n));
  double p[3], d[3];
  for (vtkIdType i = 0; i < n; ++i) {
    input->GetPoint(i, p);
    dir->GetTuple(i, d);
    grin::Seed& s = seeds[static_cast<std::size_t>(i)];
    s.origin = {p[0], p[1], p[2]};
    s.direction = {d[0], d[1], d[2]};
    if (wl) {
      s.wavelength = wl->GetComponent(i, 0);
      if (!(s.wavelength > 0) || !std::isfinite(s.wavelength))
        throw grin::Error("the point array \"Wavelength\" holds " + std::to_string(s.wavelength) +
                          " at point " + std::to_string(i) + ": must be finite and > 0 (nm)");
    }
  }
  return seeds;
}

}  // namespace

int vtkGrinRayTracer::RequestData(vtkInformation*, vtkInformationVector** inputVector,
                                  vtkInformationVector* outputVector) {
  vtkPolyData* output = vtkPolyData::GetData(outputVector, 0);
  output->Initialize();
  try {
    // The field (port 0) and the seeds (port 1)
    Internals& in = *this->Impl;
    vtkDataSet* fieldData = vtkDataSet::GetData(inputVector[0], 0);
    vtkDataSet* seedData = vtkDataSet::GetData(inputVector[1], 0);
    if (fieldData && !seedData && !vtkImageData::SafeDownCast(fieldData) &&
        fieldData->GetPointData()->GetArray("Direction"))
      throw grin::Error("input port 0 is the field (the medium); connect the seed points with "
                        "SetSourceConnection (port 1)");
    in.last = nullptr;
    if (fieldData) {
      const grin::vtk::FieldArrays arrays =
          grin::vtk::fieldArraysFrom(this->GetInputArrayInformation(0),
                                     this->GetInputArrayInformation(1));
      in.last = &in.field.get(fieldData, arrays, this->FieldOpts, "vtkGrinRayTracer: the field");
    }
    const grin::Scene& scene = in.scene.scene(in.last, seedData != nullptr);
    const std::vector<grin::Seed> seeds = seedData ? seedsFrom(seedData) : scene.seeds;
    if (seeds.empty() && !seedData) throw grin::Error("no seeds: the scene has none and port 1 has no points");

    // Settings: the scene's, overridden where a parameter is set (vtkStreamTracer's convention:
    // 0 is unset), each checked as the scene file's values are.
    grin::TraceOverrides given;
    if (this->IntegratorType != USE_SCENE) given.integrator = grin::integratorName(toGrin(this->IntegratorType));
    if (this->InitialIntegrationStep > 0) given.step = this->InitialIntegrationStep;
    if (this->MaximumError > 0) given.tolerance = this->MaximumError;
    if (this->MaximumNumberOfSteps > 0) given.maxSteps = this->MaximumNumberOfSteps;
    if (this->MaximumPropagation > 0) given.maxPropagation = this->MaximumPropagation;
    static const grin::OverrideNames kNames{"IntegratorType", "InitialIntegrationStep", "MaximumError",
                                            "MaximumNumberOfSteps", "MaximumPropagation"};
    grin::TraceSettings settings = grin::applyOverrides(scene.settings, scene.bounds, given, kNames);
    settings.record = true;

    const grin::Tracer tracer(scene.world(), scene.bounds, settings);
    // Traced in chunks from this thread, so that progress events are sent from the thread
    // that runs the pipeline and an abort (SetAbortExecute) is seen between chunks. A ray does
    // not depend on the chunk it is traced in.
    std::vector<grin::RayPath> paths;
    paths.reserve(seeds.size());
    const std::size_t chunks = std::clamp<std::size_t>(seeds.size() / 64, 1, 50);
    const std::size_t per = (seeds.size() + chunks - 1) / chunks;
    this->UpdateProgress(0.0);
    for (std::size_t b = 0; b < seeds.size(); b += per) {
      if (this->GetAbortExecute()) break;
      const std::vector<grin::Seed> part(seeds.begin() + b,
                                         seeds.begin() + std::min(seeds.size(), b + per));
      std::vector<grin::RayPath> traced = tracer.traceAll(part, this->NumberOfThreads);
      for (grin::RayPath& p : traced) paths.push_back(std::move(p));
      this->UpdateProgress(double(paths.size()) / double(seeds.size()));
    }
    if (this->GetAbortExecute()) {
      output->Initialize();  // aborted: no partial set of rays
      return 1;
    }
    output->ShallowCopy(grin::vtk::pathsToPolyData(paths));
  } catch (const std::exception& e) {
    output->Initialize();
    vtkErrorMacro(<< e.what());
    return 0;
  }
  return 1;
}

void vtkGrinRayTracer::PrintSelf(ostream& os, vtkIndent indent) {
  this->Superclass::PrintSelf(os, indent);
  const char* source[] = {"(none)", "file", "JSON text", "object"};
  os << indent << "Scene: " << source[static_cast<int>(this->Impl->scene.kind())];
  if (this->Impl->scene.kind() == grin::vtk::SceneSource::Kind::File) os << " " << this->Impl->scene.file();
  os << "\n";
  os << indent << "Quantity: " << grin::fieldQuantityName(this->FieldOpts.quantity) << "\n";
  os << indent << "GladstoneDale: " << this->FieldOpts.K << "\n";
  os << indent << "Tolerance: " << this->FieldOpts.tolerance << "\n";
  os << indent << "Interpolation: " << grin::interpolationName(this->FieldOpts.interpolation) << "\n";
  os << indent << "IntegratorType: " << this->IntegratorType << "\n";
  os << indent << "InitialIntegrationStep: " << this->InitialIntegrationStep << "\n";
  os << indent << "MaximumError: " << this->MaximumError << "\n";
  os << indent << "MaximumNumberOfSteps: " << this->MaximumNumberOfSteps << "\n";
  os << indent << "MaximumPropagation: " << this->MaximumPropagation << "\n";
  os << indent << "NumberOfThreads: " << this->NumberOfThreads << "\n";
}
