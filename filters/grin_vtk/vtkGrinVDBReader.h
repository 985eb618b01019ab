/// @file vtkGrinVDBReader.h
/// @brief Reads an index grid (an OpenVDB FloatGrid of n, as the `vdb` scene medium uses) from a
/// .vdb file as vtkImageData, to look at it in a VTK pipeline next to the rays traced through it.
///
/// The image covers the grid's active voxels padded by 2 (grin::vtk::indexGridToImageData,
/// volume.h): point array "n", origin the world position of the first voxel, spacing the voxel
/// size, so image points sit exactly on the grid's voxel centres in world space. GridName picks
/// the grid ("n" unless set, as in scenes). Errors (missing file, no such grid, a grid that is not
/// an index grid) go through vtkErrorMacro and leave an empty output.
#pragma once

#include <memory>
#include <string>

#include <vtkImageAlgorithm.h>

class vtkGrinVDBReader : public vtkImageAlgorithm {
 public:
  static vtkGrinVDBReader* New();
  vtkTypeMacro(vtkGrinVDBReader, vtkImageAlgorithm)
  void PrintSelf(ostream& os, vtkIndent indent) override;

  vtkSetStringMacro(FileName);
  vtkGetStringMacro(FileName);
  vtkSetStringMacro(GridName);
  vtkGetStringMacro(GridName);

 protected:
  vtkGrinVDBReader();
  ~vtkGrinVDBReader() override;

  int RequestInformation(vtkInformation*, vtkInformationVector**, vtkInformationVector*) override;
  int RequestData(vtkInformation*, vtkInformationVector**, vtkInformationVector*) override;

  char* FileName = nullptr;
  char* GridName = nullptr;

 private:
  vtkGrinVDBReader(const vtkGrinVDBReader&) = delete;
  void operator=(const vtkGrinVDBReader&) = delete;

  struct Internals;
  std::unique_ptr<Internals> Impl;
  bool Load();  ///< reads the grid into Impl->image unless already read; false after an error
};
