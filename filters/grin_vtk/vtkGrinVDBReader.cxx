#include "grin_vtk/vtkGrinVDBReader.h"

#include <vtkImageData.h>
#include <vtkInformation.h>
#include <vtkInformationVector.h>
#include <vtkObjectFactory.h>
#include <vtkSmartPointer.h>
#include <vtkStreamingDemandDrivenPipeline.h>

#include <filesystem>

#include "grin/media/vdb.h"
#include "grin_vtk/volume.h"

vtkStandardNewMacro(vtkGrinVDBReader);

/// The image of the last grid read, and what it was read from (file, grid, modification time).
struct vtkGrinVDBReader::Internals {
  vtkSmartPointer<vtkImageData> image;
  std::string key;
};

vtkGrinVDBReader::vtkGrinVDBReader() : Impl(new Internals) {
  this->SetNumberOfInputPorts(0);
  this->SetGridName("n");
}

vtkGrinVDBReader::~vtkGrinVDBReader() {
  this->SetFileName(nullptr);
  this->SetGridName(nullptr);
}

bool vtkGrinVDBReader::Load() {
  try {
    if (!this->FileName || !*this->FileName) throw std::runtime_error("no file name (SetFileName)");
    const std::string grid = this->GridName ? this->GridName : "n";
    std::error_code ec;
    const auto stamp = std::filesystem::last_write_time(this->FileName, ec);
    const std::string key = std::string(this->FileName) + "\n" + grid + "\n" +
                            (ec ? std::string("?") : std::to_string(stamp.time_since_epoch().count()));
    if (this->Impl->image && this->Impl->key == key) return true;
    this->Impl->image = nullptr;
    openvdb::FloatGrid::Ptr g = grin::readVdbGrid(this->FileName, grid);
    this->Impl->image = grin::vtk::indexGridToImageData(*g, std::string(this->FileName) + ": grid \"" + grid + "\"");
    this->Impl->key = key;
    return true;
  } catch (const std::exception& e) {
    this->Impl->image = nullptr;
    this->Impl->key.clear();
    vtkErrorMacro(<< e.what());
    return false;
  }
}

int vtkGrinVDBReader::RequestInformation(vtkInformation*, vtkInformationVector**,
                                         vtkInformationVector* outputVector) {
  vtkInformation* out = outputVector->GetInformationObject(0);
  if (!this->Load()) {  // RequestData will not run: empty the output here
    if (vtkImageData* output = vtkImageData::GetData(outputVector, 0)) output->Initialize();
    const int empty[6] = {0, -1, 0, -1, 0, -1};
    out->Set(vtkStreamingDemandDrivenPipeline::WHOLE_EXTENT(), empty, 6);
    return 0;
  }
  vtkImageData* img = this->Impl->image;
  out->Set(vtkStreamingDemandDrivenPipeline::WHOLE_EXTENT(), img->GetExtent(), 6);
  out->Set(vtkDataObject::ORIGIN(), img->GetOrigin(), 3);
  out->Set(vtkDataObject::SPACING(), img->GetSpacing(), 3);
  vtkDataObject::SetPointDataActiveScalarInfo(out, VTK_FLOAT, 1);
  return 1;
}

int vtkGrinVDBReader::RequestData(vtkInformation*, vtkInformationVector**,
                                  vtkInformationVector* outputVector) {
  vtkImageData* output = vtkImageData::GetData(outputVector, 0);
  output->Initialize();
  if (!this->Load()) return 0;
  output->ShallowCopy(this->Impl->image);
  return 1;
}

void vtkGrinVDBReader::PrintSelf(ostream& os, vtkIndent indent) {
  this->Superclass::PrintSelf(os, indent);
  os << indent << "FileName: " << (this->FileName ? this->FileName : "(none)") << "\n";
  os << indent << "GridName: " << (this->GridName ? this->GridName : "(none)") << "\n";
}
