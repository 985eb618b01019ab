#include "grin_vtk/vtkGrinRayTracer.h"

#include <vtkDataArray.h>
#include <vtkDataSet.h>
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
#include "grin/tracer.h"
#include "grin_vtk/paths.h"

vtkStandardNewMacro(vtkGrinRayTracer);

/// Where the scene comes from, and the last scene loaded from a file (reused while the file's
/// name and modification time stay the same).
struct vtkGrinRayTracer::Internals {
  enum class Source { None, File, Json, Object } source = Source::None;
  std::string fileName, json;
  std::optional<grin::Scene> scene;  ///< the loaded (or given) scene
  std::string loadedKey;             ///< what `scene` was loaded from
};

vtkGrinRayTracer::vtkGrinRayTracer() : Impl(new Internals) {
  this->SetNumberOfInputPorts(1);
  this->SetNumberOfOutputPorts(1);
}

vtkGrinRayTracer::~vtkGrinRayTracer() = default;

void vtkGrinRayTracer::SetSceneFileName(const char* path) {
  const std::string p = path ? path : "";
  if (this->Impl->source == Internals::Source::File && this->Impl->fileName == p) return;
  this->Impl->source = p.empty() ? Internals::Source::None : Internals::Source::File;
  this->Impl->fileName = p;
  this->Impl->json.clear();
  this->Impl->scene.reset();
  this->Impl->loadedKey.clear();
  this->Modified();
}

const char* vtkGrinRayTracer::GetSceneFileName() const {
  return this->Impl->source == Internals::Source::File ? this->Impl->fileName.c_str() : nullptr;
}

void vtkGrinRayTracer::SetSceneJSON(const char* text) {
  const std::string t = text ? text : "";
  if (this->Impl->source == Internals::Source::Json && this->Impl->json == t) return;
  this->Impl->source = t.empty() ? Internals::Source::None : Internals::Source::Json;
  this->Impl->json = t;
  this->Impl->fileName.clear();
  this->Impl->scene.reset();
  this->Impl->loadedKey.clear();
  this->Modified();
}

const char* vtkGrinRayTracer::GetSceneJSON() const {
  return this->Impl->source == Internals::Source::Json ? this->Impl->json.c_str() : nullptr;
}

void vtkGrinRayTracer::SetScene(const grin::Scene& scene) {
  this->Impl->source = Internals::Source::Object;
  this->Impl->fileName.clear();
  this->Impl->json.clear();
  this->Impl->scene = scene;
  this->Impl->loadedKey.clear();
  this->Modified();
}

int vtkGrinRayTracer::FillInputPortInformation(int port, vtkInformation* info) {
  if (port != 0) return 0;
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
    // Scene
    Internals& in = *this->Impl;
    switch (in.source) {
      case Internals::Source::None:
        throw grin::Error("no scene (SetSceneFileName, SetSceneJSON or SetScene)");
      case Internals::Source::File: {
        std::error_code ec;
        const auto stamp = std::filesystem::last_write_time(in.fileName, ec);
        const std::string key =
            in.fileName + "@" + (ec ? std::string("?") : std::to_string(stamp.time_since_epoch().count()));
        if (!in.scene || in.loadedKey != key) {
          in.scene.reset();
          in.scene = grin::loadScene(in.fileName);
          in.loadedKey = key;
        }
        break;
      }
      case Internals::Source::Json:
        if (!in.scene) in.scene = grin::parseScene(in.json, "<SceneJSON>");
        break;
      case Internals::Source::Object:
        break;
    }
    const grin::Scene& scene = *in.scene;

    // Seeds
    vtkDataSet* input = vtkDataSet::GetData(inputVector[0], 0);
    const std::vector<grin::Seed> seeds = input ? seedsFrom(input) : scene.seeds;

    // Settings: the scene's, overridden where a parameter is set
    grin::TraceSettings settings = scene.settings;
    if (this->IntegratorType != USE_SCENE) settings.integrator = toGrin(this->IntegratorType);
    if (this->InitialIntegrationStep > 0) settings.step = this->InitialIntegrationStep;
    if (this->MaximumError > 0) settings.tolerance = this->MaximumError;
    if (this->MaximumNumberOfSteps > 0) settings.maxSteps = this->MaximumNumberOfSteps;
    if (this->MaximumPropagation > 0) settings.maxPropagation = this->MaximumPropagation;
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
  os << indent << "Scene: " << source[static_cast<int>(this->Impl->source)];
  if (this->Impl->source == Internals::Source::File) os << " " << this->Impl->fileName;
  os << "\n";
  os << indent << "IntegratorType: " << this->IntegratorType << "\n";
  os << indent << "InitialIntegrationStep: " << this->InitialIntegrationStep << "\n";
  os << indent << "MaximumError: " << this->MaximumError << "\n";
  os << indent << "MaximumNumberOfSteps: " << this->MaximumNumberOfSteps << "\n";
  os << indent << "MaximumPropagation: " << this->MaximumPropagation << "\n";
  os << indent << "NumberOfThreads: " << this->NumberOfThreads << "\n";
}
