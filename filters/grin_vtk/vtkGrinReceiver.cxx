#include "grin_vtk/vtkGrinReceiver.h"

#include <vtkDataSet.h>
#include <vtkDataSetAttributes.h>
#include <vtkImageData.h>
#include <vtkInformation.h>
#include <vtkInformationVector.h>
#include <vtkObjectFactory.h>
#include <vtkStreamingDemandDrivenPipeline.h>

#include <algorithm>
#include <optional>

#include "grin/error.h"
#include "grin/light/photon_tracer.h"
#include "grin/media/analytic.h"
#include "grin/scene.h"
#include "grin_vtk/receiver.h"

vtkStandardNewMacro(vtkGrinReceiver);

struct vtkGrinReceiver::Internals {
  grin::vtk::SceneSource scene;
  grin::vtk::FieldCache field;
  const grin::vtk::FieldMedium* last = nullptr;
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

vtkGrinReceiver::vtkGrinReceiver() : Impl(new Internals) {
  this->SetNumberOfInputPorts(1);
  this->SetInputArrayToProcess(0, 0, 0, vtkDataObject::FIELD_ASSOCIATION_POINTS,
                               vtkDataSetAttributes::SCALARS);
}
vtkGrinReceiver::~vtkGrinReceiver() = default;

void vtkGrinReceiver::SetSceneFileName(const char* path) {
  if (this->Impl->scene.setFile(path ? path : "")) this->Modified();
}

void vtkGrinReceiver::SetSceneJSON(const char* text) {
  if (this->Impl->scene.setJson(text ? text : "")) this->Modified();
}

void vtkGrinReceiver::SetQuantity(int q) {
  q = std::clamp(q, int(INDEX), int(TEMPERATURE));
  if (q == this->GetQuantity()) return;
  this->FieldOpts.quantity = static_cast<grin::FieldQuantity>(q);
  this->Modified();
}

void vtkGrinReceiver::SetGladstoneDaleToAir(double nm) {
  try {
    this->SetGladstoneDale(grin::airGladstoneDale(nm));
  } catch (const std::exception& e) {
    vtkErrorMacro(<< e.what());
  }
}

void vtkGrinReceiver::SetInterpolation(int i) {
  const auto v = i <= TRILINEAR ? grin::VdbInterpolation::Trilinear : grin::VdbInterpolation::Tricubic;
  if (v == this->FieldOpts.interpolation) return;
  this->FieldOpts.interpolation = v;
  this->Modified();
}

std::uint64_t vtkGrinReceiver::GetActiveVoxels() const {
  return this->Impl->last ? this->Impl->last->activeVoxels : 0;
}
std::size_t vtkGrinReceiver::GetMediumMemory() const {
  return this->Impl->last ? this->Impl->last->memoryBytes : 0;
}
int vtkGrinReceiver::GetMediumBuilds() const { return this->Impl->field.builds(); }

int vtkGrinReceiver::FillInputPortInformation(int port, vtkInformation* info) {
  if (port != 0) return 0;
  info->Set(vtkAlgorithm::INPUT_REQUIRED_DATA_TYPE(), "vtkDataSet");
  info->Set(vtkAlgorithm::INPUT_IS_OPTIONAL(), 1);
  return 1;
}

int vtkGrinReceiver::RequestInformation(vtkInformation*, vtkInformationVector** inputVector,
                                        vtkInformationVector* outputVector) {
  vtkInformation* info = outputVector->GetInformationObject(0);
  try {
    // The receiver's grid needs the scene, not the field: a stand-in medium named "field", and
    // the field's box from its information when it is image data.
    const grin::Scene* scene = nullptr;
    if (this->GetNumberOfInputConnections(0) > 0) {
      grin::vtk::FieldMedium stand;
      stand.medium = std::make_shared<grin::HomogeneousMedium>(1.0);
      vtkInformation* fi = inputVector[0]->GetInformationObject(0);
      if (fi && fi->Has(vtkStreamingDemandDrivenPipeline::WHOLE_EXTENT()) && fi->Has(vtkDataObject::SPACING()) &&
          fi->Has(vtkDataObject::ORIGIN())) {
        int e[6];
        double sp[3], o[3];
        fi->Get(vtkStreamingDemandDrivenPipeline::WHOLE_EXTENT(), e);
        fi->Get(vtkDataObject::SPACING(), sp);
        fi->Get(vtkDataObject::ORIGIN(), o);
        for (int a = 0; a < 3; ++a) {
          stand.bounds.lo[a] = o[a] + sp[0] * e[2 * a];
          stand.bounds.hi[a] = o[a] + sp[0] * e[2 * a + 1];
        }
      } else {
        stand.bounds.lo = grin::Vec3(0, 0, 0);
        stand.bounds.hi = grin::Vec3(0, 0, 0);  // flat: the scene must give "bounds"
      }
      this->Impl->last = nullptr;
      scene = &this->Impl->scene.scene(&stand, false);
    } else {
      scene = &this->Impl->scene.scene(nullptr, false);
    }
    const grin::ReceiverSpec& s =
        scene->receivers[pickReceiver(*scene, this->ReceiverName, scene->file)];
    const int extent[6] = {0, s.nx - 1, 0, s.ny - 1, 0, 0};
    info->Set(vtkStreamingDemandDrivenPipeline::WHOLE_EXTENT(), extent, 6);
    const grin::Vec3 o = s.origin(), n = s.normal();
    info->Set(vtkDataObject::ORIGIN(), o.x, o.y, o.z);
    info->Set(vtkDataObject::SPACING(), s.pixelWidth(), s.pixelHeight(), 1.0);
    const double dir[9] = {s.u.x, s.v.x, n.x, s.u.y, s.v.y, n.y, s.u.z, s.v.z, n.z};
    info->Set(vtkDataObject::DIRECTION(), dir, 9);
  } catch (const std::exception& e) {
    vtkErrorMacro(<< e.what());
    return 0;
  }
  return 1;
}

int vtkGrinReceiver::RequestUpdateExtent(vtkInformation*, vtkInformationVector** inputVector,
                                         vtkInformationVector*) {
  // The whole field, whatever part of the receiver is asked for.
  vtkInformation* fi = inputVector[0]->GetInformationObject(0);
  if (fi && fi->Has(vtkStreamingDemandDrivenPipeline::WHOLE_EXTENT()))
    fi->Set(vtkStreamingDemandDrivenPipeline::UPDATE_EXTENT(),
            fi->Get(vtkStreamingDemandDrivenPipeline::WHOLE_EXTENT()), 6);
  return 1;
}

int vtkGrinReceiver::RequestData(vtkInformation*, vtkInformationVector** inputVector,
                                 vtkInformationVector* outputVector) {
  vtkImageData* output = vtkImageData::GetData(outputVector);
  this->Emitted = this->Received = this->Imbalance = 0;
  try {
    Internals& in = *this->Impl;
    vtkDataSet* fieldData = vtkDataSet::GetData(inputVector[0], 0);
    in.last = nullptr;
    if (fieldData) {
      const grin::vtk::FieldArrays arrays =
          grin::vtk::fieldArraysFrom(this->GetInputArrayInformation(0),
                                     this->GetInputArrayInformation(1));
      in.last = &in.field.get(fieldData, arrays, this->FieldOpts, "vtkGrinReceiver: the field");
    }
    const grin::Scene& scene = in.scene.scene(in.last, false);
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
  const char* source[] = {"(none)", "file", "JSON text", "object"};
  os << indent << "Scene: " << source[static_cast<int>(this->Impl->scene.kind())] << " "
     << this->Impl->scene.file() << "\n";
  os << indent << "ReceiverName: " << (this->ReceiverName.empty() ? "(first)" : this->ReceiverName)
     << "\n";
  os << indent << "NumberOfPhotons: " << this->NumberOfPhotons << "\n";
  os << indent << "Seed: " << this->Seed << "\n";
  os << indent << "NumberOfThreads: " << this->NumberOfThreads << "\n";
}
