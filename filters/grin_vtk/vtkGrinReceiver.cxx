#include "grin_vtk/vtkGrinReceiver.h"

#include <vtkImageData.h>
#include <vtkInformation.h>
#include <vtkInformationVector.h>
#include <vtkObjectFactory.h>
#include <vtkStreamingDemandDrivenPipeline.h>

#include <optional>

#include "grin/error.h"
#include "grin/light/photon_tracer.h"
#include "grin/scene.h"
#include "grin_vtk/receiver.h"

vtkStandardNewMacro(vtkGrinReceiver);

struct vtkGrinReceiver::Internals {
  std::string file, json;
  bool fromFile = true;
  std::optional<grin::Scene> scene;

  const grin::Scene& load() {
    scene = fromFile ? grin::loadScene(file) : grin::parseScene(json, "<SceneJSON>");
    return *scene;
  }
};

namespace {
/// Thrown from the progress callback (on the pipeline's thread) when the run is aborted.
struct Aborted {};

int pickReceiver(const grin::Scene& scene, const std::string& name, const std::string& label) {
  if (scene.receivers.empty()) throw grin::Error(label + ": the scene has no receiver");
  if (name.empty()) return 0;
  std::string names;
  for (std::size_t k = 0; k < scene.receivers.size(); ++k) {
    if (scene.receivers[k].name == name) return static_cast<int>(k);
    names += (k ? ", " : "") + scene.receivers[k].name;
  }
  throw grin::Error(label + ": no receiver named '" + name + "' (the scene has " + names + ")");
}
}  // namespace

vtkGrinReceiver::vtkGrinReceiver() : Impl(new Internals) { this->SetNumberOfInputPorts(0); }
vtkGrinReceiver::~vtkGrinReceiver() = default;

void vtkGrinReceiver::SetSceneFileName(const char* path) {
  this->Impl->file = path ? path : "";
  this->Impl->fromFile = true;
  this->Modified();
}

void vtkGrinReceiver::SetSceneJSON(const char* text) {
  this->Impl->json = text ? text : "";
  this->Impl->fromFile = false;
  this->Modified();
}

int vtkGrinReceiver::RequestInformation(vtkInformation*, vtkInformationVector**,
                                        vtkInformationVector* outputVector) {
  vtkInformation* info = outputVector->GetInformationObject(0);
  try {
    const grin::Scene& scene = this->Impl->load();
    const grin::ReceiverSpec& s =
        scene.receivers[pickReceiver(scene, this->ReceiverName, scene.file)];
    const int extent[6] = {0, s.nx - 1, 0, s.ny - 1, 0, 0};
    info->Set(vtkStreamingDemandDrivenPipeline::WHOLE_EXTENT(), extent, 6);
    const grin::Vec3 o = s.origin(), n = s.normal();
    info->Set(vtkDataObject::ORIGIN(), o.x, o.y, o.z);
    info->Set(vtkDataObject::SPACING(), s.pixelWidth(), s.pixelHeight(), 1.0);
    const double dir[9] = {s.u.x, s.v.x, n.x, s.u.y, s.v.y, n.y, s.u.z, s.v.z, n.z};
    info->Set(vtkDataObject::DIRECTION(), dir, 9);
  } catch (const std::exception& e) {
    vtkErrorMacro(<< e.what());
    this->Impl->scene.reset();
    return 0;
  }
  return 1;
}

int vtkGrinReceiver::RequestData(vtkInformation*, vtkInformationVector**,
                                 vtkInformationVector* outputVector) {
  vtkImageData* output = vtkImageData::GetData(outputVector);
  this->Emitted = this->Received = this->Imbalance = 0;
  try {
    const grin::Scene& scene = this->Impl->scene ? *this->Impl->scene : this->Impl->load();
    const int k = pickReceiver(scene, this->ReceiverName, scene.file);
    grin::PhotonSettings settings;
    settings.photons = this->NumberOfPhotons;
    settings.seed = this->Seed >= 0 ? static_cast<std::uint64_t>(this->Seed) : scene.randomSeed;
    settings.threads = this->NumberOfThreads;
    settings.storePhotons = false;
    settings.progress = [this](std::int64_t done, std::int64_t total) {
      this->UpdateProgress(double(done) / double(total));
      if (this->GetAbortExecute()) throw Aborted{};
    };
    this->UpdateProgress(0.0);
    grin::RenderResult result;
    try {
      result = grin::renderPhotons(scene, settings);
    } catch (const Aborted&) {
      output->Initialize();
      return 1;
    }
    const grin::EnergyBudget total = result.total();
    this->Emitted = total.emitted;
    this->Received = total.received;
    this->Imbalance = total.relativeImbalance();
    output->ShallowCopy(grin::vtk::receiverToImageData(result.receivers[k]));
  } catch (const std::exception& e) {
    output->Initialize();
    vtkErrorMacro(<< e.what());
    return 0;
  }
  return 1;
}

void vtkGrinReceiver::PrintSelf(ostream& os, vtkIndent indent) {
  this->Superclass::PrintSelf(os, indent);
  os << indent << "Scene: "
     << (this->Impl->fromFile ? "file " + this->Impl->file : std::string("JSON text")) << "\n";
  os << indent << "ReceiverName: " << (this->ReceiverName.empty() ? "(first)" : this->ReceiverName)
     << "\n";
  os << indent << "NumberOfPhotons: " << this->NumberOfPhotons << "\n";
  os << indent << "Seed: " << this->Seed << "\n";
  os << indent << "NumberOfThreads: " << this->NumberOfThreads << "\n";
}
