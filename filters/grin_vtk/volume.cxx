#include "grin_vtk/volume.h"

#include <openvdb/tools/Prune.h>
#include <vtkDataArray.h>
#include <vtkDoubleArray.h>
#include <vtkFloatArray.h>
#include <vtkImageData.h>
#include <vtkMatrix3x3.h>
#include <vtkPointData.h>
#include <vtkSmartPointer.h>
#include <vtkXMLImageDataReader.h>
#include <vtkXMLImageDataWriter.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <sstream>

#include "grin/error.h"
#include "grin/file.h"
#include "grin/media/dense.h"
#include "grin/media/vdb.h"
#include "grin_vtk/messages.h"

namespace grin::vtk {

openvdb::FloatGrid::Ptr vtiToIndexGrid(const std::string& path, const VtiToIndexOptions& o) {
  openvdb::initialize();
  requireRegularFile(path, "a .vti image");  // a FIFO would block the reader, /dev/zero feed it without end
  if (!std::isfinite(o.K)) throw Error(path + ": the Gladstone-Dale constant K must be finite");
  auto reader = vtkSmartPointer<vtkXMLImageDataReader>::New();
  if (!reader->CanReadFile(path.c_str())) throw Error(path + ": not a VTK XML image data (.vti) file");
  reader->SetFileName(path.c_str());
  takeVtkMessages();
  reader->Update();
  const std::string said = takeVtkMessages();
  vtkImageData* img = reader->GetOutput();
  if (reader->GetErrorCode() != 0 || !img || img->GetNumberOfPoints() == 0)
    throw Error(path + (said.empty() ? std::string(": no image data in the file")
                                     : ": not a readable .vti file (VTK: " + said + ")"));
  vtkDataArray* rho = img->GetPointData()->GetArray(o.array.c_str());
  if (!rho) {
    std::string names;
    for (int i = 0; i < img->GetPointData()->GetNumberOfArrays(); ++i) {
      const char* nm = img->GetPointData()->GetArrayName(i);
      names += std::string(names.empty() ? "\"" : ", \"") + (nm ? nm : "") + "\"";
    }
    throw Error(path + ": no point-data array \"" + o.array + "\" (arrays: " +
                (names.empty() ? std::string("none") : names) + ")");
  }
  if (rho->GetNumberOfComponents() != 1)
    throw Error(path + ": array \"" + o.array + "\" has " +
                std::to_string(rho->GetNumberOfComponents()) + " components; a density is scalar");
  double sp[3], org[3];
  int ext[6];
  img->GetSpacing(sp);
  img->GetOrigin(org);
  img->GetExtent(ext);
  // A grid's axes are the scene's: an image turned by its direction matrix would be read as if
  // it were not.
  if (vtkMatrix3x3* dir = img->GetDirectionMatrix()) {
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b)
        if (dir->GetElement(a, b) != (a == b ? 1.0 : 0.0)) {
          std::ostringstream s;
          s << path << ": the image has a direction matrix other than the identity (row " << a
            << ": " << dir->GetElement(a, 0) << " " << dir->GetElement(a, 1) << " " << dir->GetElement(a, 2)
            << "); grids are axis-aligned: resample the image onto the scene's axes first";
          throw Error(s.str());
        }
  }
  const std::array<int, 3> dims{ext[1] - ext[0] + 1, ext[3] - ext[2] + 1, ext[5] - ext[4] + 1};
  const grin::Vec3 spacing = grin::blockSpacing(sp[0], sp[1], sp[2]);
  grin::checkGridPlacement({org[0], org[1], org[2]}, spacing, {ext[0], ext[2], ext[4]}, dims,
                           path, "Spacing", "Origin");
  std::vector<double> n(static_cast<std::size_t>(dims[0]) * dims[1] * dims[2]);
  vtkIdType id = 0;
  for (int k = ext[4]; k <= ext[5]; ++k)
    for (int j = ext[2]; j <= ext[3]; ++j)
      for (int i = ext[0]; i <= ext[1]; ++i, ++id) {
        const double v = 1.0 + o.K * rho->GetComponent(id, 0);
        if (!std::isfinite(v) || !(v > 0)) {
          std::ostringstream s;
          s << path << ": array \"" << o.array << "\": n = 1 + K rho = " << v << " at point (" << i
            << ", " << j << ", " << k << ") is not a valid refractive index (finite, > 0)";
          throw Error(s.str());
        }
        n[std::size_t(id)] = v;
      }
  const double bg = o.background > 0 ? o.background : n[0];
  if (!(bg > 0) || !std::isfinite(bg)) throw Error(path + ": background index must be finite and > 0");
  grin::DenseToGridOptions g;
  g.background = bg;
  g.tolerance = o.tolerance;
  g.relativeTolerance = o.relativeTolerance;
  g.reference = o.reference < 0 ? bg : o.reference;
  g.edge = o.edge;
  g.first = {ext[0], ext[2], ext[4]};
  g.gridName = o.gridName;
  g.warning = o.warning;
  return grin::indexGridFromDense(n, dims, {org[0], org[1], org[2]}, spacing, g,
                                  path + ": array \"" + o.array + "\"");
}

vtkSmartPointer<vtkImageData> indexGridToImageData(const openvdb::FloatGrid& grid,
                                                   const std::string& path) {
  const DenseIndexBlock block = denseActiveBlock(grid, path);
  auto img = vtkSmartPointer<vtkImageData>::New();
  img->SetOrigin(block.origin.x, block.origin.y, block.origin.z);
  img->SetSpacing(block.spacing.x, block.spacing.y, block.spacing.z);
  img->SetDimensions(block.dims[0], block.dims[1], block.dims[2]);
  auto arr = vtkSmartPointer<vtkFloatArray>::New();
  arr->SetName(block.reference != 0 ? "dn" : "n");
  arr->SetNumberOfTuples(vtkIdType(block.values.size()));
  std::copy(block.values.begin(), block.values.end(), arr->GetPointer(0));
  if (block.reference != 0) {
    auto n = vtkSmartPointer<vtkDoubleArray>::New();
    n->SetName("n");
    n->SetNumberOfTuples(vtkIdType(block.values.size()));
    for (std::size_t i = 0; i < block.values.size(); ++i)
      n->SetValue(vtkIdType(i), block.reference + double(block.values[i]));
    img->GetPointData()->SetScalars(n);
    img->GetPointData()->AddArray(arr);
  } else {
    img->GetPointData()->SetScalars(arr);
  }
  return img;
}

void indexGridToVti(const openvdb::FloatGrid& grid, const std::string& path) {
  vtkSmartPointer<vtkImageData> img = indexGridToImageData(grid, path);
  writeAtomically(path, "the .vti file", [&](const std::string& tmp) {
    auto w = vtkSmartPointer<vtkXMLImageDataWriter>::New();
    w->SetFileName(tmp.c_str());
    w->SetInputData(img);
    w->SetDataModeToBinary();
    w->SetCompressorTypeToZLib();
    return w->Write() == 1;
  });
}

}  // namespace grin::vtk
