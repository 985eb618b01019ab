#include "grin_vtk/paths.h"

#include <vtkCallbackCommand.h>
#include <vtkCellArray.h>
#include <vtkCellData.h>
#include <vtkCommand.h>
#include <vtkDoubleArray.h>
#include <vtkIdTypeArray.h>
#include <vtkIntArray.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkXMLPolyDataWriter.h>

#include <cstdio>

#include "grin/error.h"
#include "grin/file.h"

namespace grin::vtk {

namespace {
vtkSmartPointer<vtkDoubleArray> makeArray(const char* name, int components, vtkIdType tuples) {
  auto a = vtkSmartPointer<vtkDoubleArray>::New();
  a->SetName(name);
  a->SetNumberOfComponents(components);
  a->SetNumberOfTuples(tuples);
  return a;
}
}  // namespace

vtkSmartPointer<vtkPolyData> pathsToPolyData(const std::vector<RayPath>& paths, std::int64_t firstSeed) {
  vtkIdType total = 0;
  for (const RayPath& p : paths) total += static_cast<vtkIdType>(p.r.size());
  auto points = vtkSmartPointer<vtkPoints>::New();
  points->SetDataTypeToDouble();
  points->SetNumberOfPoints(total);
  auto n = makeArray("RefractiveIndex", 1, total);
  auto L = makeArray("OpticalPathLength", 1, total);
  auto s = makeArray("ArcLength", 1, total);
  auto t = makeArray("RayParameter", 1, total);
  auto dir = makeArray("Direction", 3, total);

  auto lines = vtkSmartPointer<vtkCellArray>::New();
  auto seedIds = vtkSmartPointer<vtkIdTypeArray>::New();
  seedIds->SetName("SeedIds");
  auto reasons = vtkSmartPointer<vtkIntArray>::New();
  reasons->SetName("ReasonForTermination");
  auto events = vtkSmartPointer<vtkIntArray>::New();
  events->SetName("SurfaceEvent");
  events->SetNumberOfTuples(total);
  auto steps = vtkSmartPointer<vtkIdTypeArray>::New();
  steps->SetName("NumberOfSteps");

  vtkIdType id = 0;
  std::vector<vtkIdType> ids;
  for (std::size_t k = 0; k < paths.size(); ++k) {
    const RayPath& p = paths[k];
    ids.clear();
    for (std::size_t i = 0; i < p.r.size(); ++i, ++id) {
      points->SetPoint(id, p.r[i].x, p.r[i].y, p.r[i].z);
      n->SetValue(id, p.n[i]);
      L->SetValue(id, p.L[i]);
      s->SetValue(id, p.s[i]);
      t->SetValue(id, p.t[i]);
      dir->SetTuple3(id, p.dir[i].x, p.dir[i].y, p.dir[i].z);
      events->SetValue(id, i < p.event.size() ? p.event[i] : 0);
      ids.push_back(id);
    }
    if (ids.size() == 1) ids.push_back(ids.back());  // a ray that never started: a point
    lines->InsertNextCell(static_cast<vtkIdType>(ids.size()), ids.data());
    seedIds->InsertNextValue(static_cast<vtkIdType>(firstSeed + std::int64_t(k)));
    reasons->InsertNextValue(static_cast<int>(p.reason));
    steps->InsertNextValue(static_cast<vtkIdType>(p.steps + p.straightSegments));
  }
  auto pd = vtkSmartPointer<vtkPolyData>::New();
  pd->SetPoints(points);
  pd->SetLines(lines);
  for (auto& a : {n, L, s, t, dir}) pd->GetPointData()->AddArray(a);
  pd->GetPointData()->AddArray(events);
  pd->GetPointData()->SetActiveScalars("RefractiveIndex");
  pd->GetCellData()->AddArray(seedIds);
  pd->GetCellData()->AddArray(reasons);
  pd->GetCellData()->AddArray(steps);
  return pd;
}

bool parseCompression(const std::string& name, Compression& out) {
  if (name == "lz4") out = Compression::LZ4;
  else if (name == "zlib") out = Compression::ZLib;
  else if (name == "none") out = Compression::None;
  else return false;
  return true;
}

void writePolyData(vtkPolyData* data, const std::string& path, Compression compression,
                   const std::function<void(double)>& progress) {
  writeAtomically(path, "the VTP file", [&](const std::string& tmp) {
    auto writer = vtkSmartPointer<vtkXMLPolyDataWriter>::New();
    vtkNew<vtkCallbackCommand> onProgress;
    if (progress) {
      onProgress->SetClientData(const_cast<std::function<void(double)>*>(&progress));
      onProgress->SetCallback([](vtkObject*, unsigned long, void* client, void* call) {
        (*static_cast<const std::function<void(double)>*>(client))(*static_cast<double*>(call));
      });
      writer->AddObserver(vtkCommand::ProgressEvent, onProgress);
    }
    writer->SetFileName(tmp.c_str());
    writer->SetInputData(data);
    writer->SetDataModeToAppended();
    writer->EncodeAppendedDataOff();  // raw binary, not base64
    switch (compression) {
      case Compression::LZ4: writer->SetCompressorTypeToLZ4(); break;
      case Compression::ZLib: writer->SetCompressorTypeToZLib(); break;
      case Compression::None: writer->SetCompressorTypeToNone(); break;
    }
    return writer->Write() == 1;
  });
}

}  // namespace grin::vtk
