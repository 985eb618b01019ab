#include "grin_vtk/field.h"

#include <vtkCellData.h>
#include <vtkDataArray.h>
#include <vtkDataObject.h>
#include <vtkImageData.h>
#include <vtkInformation.h>
#include <vtkMatrix3x3.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkResampleToImage.h>
#include <vtkSmartPointer.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "grin/error.h"
#include "grin/media/dense.h"

namespace grin::vtk {

bool FieldOptions::operator==(const FieldOptions& o) const {
  return quantity == o.quantity && K == o.K && pressure == o.pressure && gasConstant == o.gasConstant &&
         tolerance == o.tolerance && background == o.background && interpolation == o.interpolation &&
         resampleSpacing == o.resampleSpacing && resampleMaximumDimension == o.resampleMaximumDimension;
}

namespace {

std::string arrayNames(vtkFieldData* fd) {
  std::string names;
  for (int i = 0; i < fd->GetNumberOfArrays(); ++i) {
    const char* nm = fd->GetArrayName(i);
    names += std::string(names.empty() ? "\"" : ", \"") + (nm ? nm : "") + "\"";
  }
  return names.empty() ? std::string("none") : names;
}

vtkDataArray* pick(vtkDataSet* ds, const std::string& name, bool cells, const std::string& what,
                   const std::string& label) {
  vtkFieldData* fd = cells ? static_cast<vtkFieldData*>(ds->GetCellData()) : ds->GetPointData();
  vtkDataArray* a = name.empty() ? (cells ? ds->GetCellData()->GetScalars() : ds->GetPointData()->GetScalars())
                                 : fd->GetArray(name.c_str());
  const std::string where = cells ? "cell" : "point";
  if (!a) {
    if (name.empty())
      throw Error(label + ": the field has no active " + where + " scalars; choose the " + what +
                  " array with SetInputArrayToProcess (" + where + " arrays: " + arrayNames(fd) + ")");
    throw Error(label + ": the field has no " + where + " array \"" + name + "\" (" + where +
                " arrays: " + arrayNames(fd) + ")");
  }
  if (a->GetNumberOfComponents() != 1)
    throw Error(label + ": the " + what + " array \"" + (a->GetName() ? a->GetName() : "") + "\" has " +
                std::to_string(a->GetNumberOfComponents()) + " components; it must be scalar");
  return a;
}

/// Non-image data (or cell arrays) resampled onto uniform voxels.
vtkSmartPointer<vtkImageData> resample(vtkDataSet* ds, const FieldOptions& o, const std::string& label) {
  double b[6];
  ds->GetBounds(b);
  if (!(ds->GetNumberOfPoints() > 0) || !(b[1] >= b[0]))
    throw Error(label + ": the field data set is empty");
  double longest = 0;
  for (int a = 0; a < 3; ++a) longest = std::max(longest, b[2 * a + 1] - b[2 * a]);
  if (!(longest > 0)) throw Error(label + ": the field data set has no extent");
  double h = o.resampleSpacing;
  if (!(h > 0)) {
    if (o.resampleMaximumDimension < 2)
      throw Error(label + ": ResampleMaximumDimension must be >= 2");
    h = longest / (o.resampleMaximumDimension - 1);
  }
  int dims[3];
  double bounds[6];
  double voxels = 1;
  for (int a = 0; a < 3; ++a) {
    const double ext = b[2 * a + 1] - b[2 * a];
    dims[a] = std::max(2, int(std::floor(ext / h * (1 + 1e-12))) + 1);
    voxels *= dims[a];
    bounds[2 * a] = b[2 * a];
    bounds[2 * a + 1] = b[2 * a] + h * (dims[a] - 1);
  }
  if (voxels > 2e9)
    throw Error(label + ": resampling at spacing " + std::to_string(h) + " gives " +
                std::to_string(voxels) + " points: too many (raise ResampleSpacing)");
  vtkNew<vtkResampleToImage> r;
  r->SetInputDataObject(ds);
  r->SetUseInputBounds(false);
  r->SetSamplingBounds(bounds);
  r->SetSamplingDimensions(dims);
  r->Update();
  auto out = vtkSmartPointer<vtkImageData>::New();
  out->ShallowCopy(r->GetOutput());
  // vtkResampleToImage spaces by (hi - lo) / (dims - 1), which may round differently per axis:
  // the points were placed at lo + h i.
  out->SetSpacing(h, h, h);
  return out;
}

std::vector<double> valuesOf(vtkDataArray* a, vtkIdType n) {
  std::vector<double> v(static_cast<std::size_t>(n));
  for (vtkIdType i = 0; i < n; ++i) v[static_cast<std::size_t>(i)] = a->GetComponent(i, 0);
  return v;
}

}  // namespace

FieldArrays fieldArraysFrom(vtkInformation* f, vtkInformation* p) {
  FieldArrays out;
  if (f && f->Has(vtkDataObject::FIELD_NAME())) {
    out.name = f->Get(vtkDataObject::FIELD_NAME());
    out.cells = f->Has(vtkDataObject::FIELD_ASSOCIATION()) &&
                f->Get(vtkDataObject::FIELD_ASSOCIATION()) == vtkDataObject::FIELD_ASSOCIATION_CELLS;
  }
  if (p && p->Has(vtkDataObject::FIELD_NAME())) {
    out.pressure = p->Get(vtkDataObject::FIELD_NAME());
    out.pressureCells = p->Has(vtkDataObject::FIELD_ASSOCIATION()) &&
                        p->Get(vtkDataObject::FIELD_ASSOCIATION()) == vtkDataObject::FIELD_ASSOCIATION_CELLS;
  }
  return out;
}

FieldMedium fieldMedium(vtkDataSet* ds, const FieldArrays& arrays, const FieldOptions& o,
                        const std::string& label) {
  if (!ds) throw Error(label + ": no field on input port 0");
  // The field's array (and pressure), on the points of an image
  vtkDataArray* field = pick(ds, arrays.name, arrays.cells, "field", label);
  if (!arrays.pressure.empty()) pick(ds, arrays.pressure, arrays.pressureCells, "pressure", label);
  vtkImageData* img = vtkImageData::SafeDownCast(ds);
  vtkSmartPointer<vtkImageData> made;
  vtkDataArray* mask = nullptr;
  const bool resampled = !img || arrays.cells || (!arrays.pressure.empty() && arrays.pressureCells);
  if (resampled) {
    made = resample(ds, o, label);
    img = made;
    const std::string name = field->GetName() ? field->GetName() : "";
    field = img->GetPointData()->GetArray(name.c_str());
    if (!field) throw Error(label + ": the resampled field lost its array \"" + name + "\" (give it a name)");
    mask = img->GetPointData()->GetArray("vtkValidPointMask");
  }
  vtkDataArray* pressure = arrays.pressure.empty() ? nullptr : img->GetPointData()->GetArray(arrays.pressure.c_str());
  if (!arrays.pressure.empty() && !pressure)
    throw Error(label + ": the field has no point array \"" + arrays.pressure + "\" (the pressure)");

  double sp[3], org[3];
  int ext[6];
  img->GetSpacing(sp);
  img->GetOrigin(org);
  img->GetExtent(ext);
  const double* dm = img->GetDirectionMatrix()->GetData();
  for (int i = 0; i < 9; ++i)
    if (dm[i] != (i % 4 == 0 ? 1.0 : 0.0))
      throw Error(label + ": the field image is rotated (a direction matrix); grids are axis-aligned");
  if (!(sp[0] > 0 && sp[1] > 0 && sp[2] > 0))
    throw Error(label + ": the field's spacing must be > 0 on every axis (got " + std::to_string(sp[0]) +
                ", " + std::to_string(sp[1]) + ", " + std::to_string(sp[2]) + ")");
  const Vec3 h = blockSpacing(sp[0], sp[1], sp[2]);
  const std::array<int, 3> dims{ext[1] - ext[0] + 1, ext[3] - ext[2] + 1, ext[5] - ext[4] + 1};
  const vtkIdType count = img->GetNumberOfPoints();
  if (dims[0] < 1 || dims[1] < 1 || dims[2] < 1 || count != vtkIdType(dims[0]) * dims[1] * dims[2])
    throw Error(label + ": the field image is empty");
  const Vec3 origin(org[0] + h.x * ext[0], org[1] + h.y * ext[2], org[2] + h.z * ext[4]);

  // n from what the array holds
  FieldToIndex conv;
  conv.quantity = o.quantity;
  conv.K = o.K;
  conv.pressure = o.pressure;
  conv.gasConstant = o.gasConstant;
  std::vector<double> values = valuesOf(field, count), p;
  if (pressure) p = valuesOf(pressure, count);
  std::size_t firstValid = 0;
  if (mask) {  // points outside the data set: the background, after conversion
    bool found = false;
    for (vtkIdType i = 0; i < count; ++i) {
      if (mask->GetComponent(i, 0) != 0) {
        if (!found) firstValid = std::size_t(i);
        found = true;
      }
    }
    if (!found) throw Error(label + ": no resampled point lies inside the field data set");
    for (vtkIdType i = 0; i < count; ++i)
      if (mask->GetComponent(i, 0) == 0) {
        values[std::size_t(i)] = values[firstValid];
        if (pressure) p[std::size_t(i)] = p[firstValid];
      }
  }
  const std::string arrayLabel = label + ": array \"" + (field->GetName() ? field->GetName() : "") + "\"";
  std::vector<double> n = indexFromField(values, pressure ? &p : nullptr, dims, conv, arrayLabel);
  DenseToGridOptions g;
  g.tolerance = o.tolerance;
  g.background = o.background > 0 ? o.background : n[firstValid];
  if (mask)
    for (vtkIdType i = 0; i < count; ++i)
      if (mask->GetComponent(i, 0) == 0) n[std::size_t(i)] = g.background;
  openvdb::FloatGrid::Ptr grid = indexGridFromDense(n, dims, origin, h, g, arrayLabel);

  FieldMedium out;
  auto medium = std::make_shared<VdbMedium>(grid, o.interpolation, arrayLabel);
  out.medium = medium;
  out.dims = dims;
  out.spacing = h;
  out.resampled = resampled;
  out.bounds.lo = origin;
  out.bounds.hi = origin + Vec3(h.x * (dims[0] - 1), h.y * (dims[1] - 1), h.z * (dims[2] - 1));
  out.activeVoxels = medium->activeVoxelCount();
  out.memoryBytes = medium->memoryBytes();
  return out;
}

const FieldMedium& FieldCache::get(vtkDataSet* field, const FieldArrays& arrays, const FieldOptions& o,
                                   const std::string& label) {
  const vtkMTimeType t = field ? field->GetMTime() : 0;
  if (mHave && mData == field && mTime == t && mArrays.name == arrays.name && mArrays.cells == arrays.cells &&
      mArrays.pressure == arrays.pressure && mArrays.pressureCells == arrays.pressureCells && mOptions == o)
    return mMedium;
  mHave = false;
  mMedium = fieldMedium(field, arrays, o, label);
  mHave = true;
  mData = field;
  mTime = t;
  mArrays = arrays;
  mOptions = o;
  ++mBuilds;
  return mMedium;
}

bool SceneSource::setFile(const std::string& path) {
  if (mKind == Kind::File && mFile == path) return false;
  mKind = path.empty() ? Kind::None : Kind::File;
  mFile = path;
  mJson.clear();
  mScene.reset();
  mKey.clear();
  return true;
}

bool SceneSource::setJson(const std::string& text) {
  if (mKind == Kind::Json && mJson == text) return false;
  mKind = text.empty() ? Kind::None : Kind::Json;
  mJson = text;
  mFile.clear();
  mScene.reset();
  mKey.clear();
  return true;
}

void SceneSource::setScene(const Scene& scene) {
  mKind = Kind::Object;
  mFile.clear();
  mJson.clear();
  mScene = scene;
  mKey.clear();
}

const Scene& SceneSource::scene(const FieldMedium* field, bool seedsGiven) {
  if (mKind == Kind::Object) {
    if (field)
      throw Error("a scene given with SetScene has its media already: give the field's scene as a file "
                  "or JSON text (its medium is named \"field\")");
    return *mScene;
  }
  if (mKind == Kind::None && !field) throw Error("no scene (SetSceneFileName, SetSceneJSON or SetScene)");
  // What the scene is made from
  std::string key = std::to_string(int(mKind)) + "|" + (seedsGiven ? "s" : "-") + "|";
  if (field) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%p", static_cast<const void*>(field->medium.get()));
    key += buf;
  }
  if (mKind == Kind::File) {
    std::error_code ec;
    const auto stamp = std::filesystem::last_write_time(mFile, ec);
    key += "|" + mFile + "@" + (ec ? std::string("?") : std::to_string(stamp.time_since_epoch().count()));
  }
  if (mScene && key == mKey) return *mScene;
  mScene.reset();
  const std::string label = mKind == Kind::File ? mFile : mKind == Kind::Json ? "<SceneJSON>" : "<field>";
  const std::string text = mKind == Kind::File ? readSceneFile(mFile) : mKind == Kind::Json ? mJson : "{}";
  SceneContext context;
  context.seedsGiven = seedsGiven;
  if (field) {
    context.media = {{kFieldMediumName, field->medium}};
    context.defaultMedium = kFieldMediumName;
    context.defaultBounds = field->bounds;
  }
  mScene = parseScene(text, label, std::nullopt, context);
  mKey = key;
  return *mScene;
}

}  // namespace grin::vtk
