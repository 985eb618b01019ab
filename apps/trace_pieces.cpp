#include "trace_pieces.h"

#include <vtkCellData.h>
#include <vtkDataArray.h>
#include <vtkPointData.h>
#include <vtkType.h>

#include <cstring>
#include <filesystem>
#include <sstream>

#include "grin/error.h"
#include "grin/file.h"
#include "grin_vtk/paths.h"

namespace fs = std::filesystem;

namespace grin::apps {
namespace {

template <class T>
void put(std::string& b, const T& v) {
  b.append(reinterpret_cast<const char*>(&v), sizeof(T));
}
template <class T>
void putVector(std::string& b, const std::vector<T>& v) {
  put(b, static_cast<std::uint64_t>(v.size()));
  b.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
}

struct Reader {
  const std::string& b;
  std::size_t at = 0;
  void need(std::size_t n) const {
    if (at + n > b.size()) throw Error("path exchange: a truncated message");
  }
  template <class T>
  T get() {
    need(sizeof(T));
    T v;
    // Plain data sent as bytes (RayState, Vec3: doubles with a copy of their own, no other state).
    std::memcpy(static_cast<void*>(&v), b.data() + at, sizeof(T));
    at += sizeof(T);
    return v;
  }
  template <class T>
  void getVector(std::vector<T>& v) {
    const auto n = get<std::uint64_t>();
    need(n * sizeof(T));
    v.resize(n);
    std::memcpy(static_cast<void*>(v.data()), b.data() + at, n * sizeof(T));
    at += n * sizeof(T);
  }
};

/// The XML type name of a VTK array (VTK's file format).
const char* xmlType(const vtkDataArray* a) {
  const int size = const_cast<vtkDataArray*>(a)->GetDataTypeSize();
  switch (const_cast<vtkDataArray*>(a)->GetDataType()) {
    case VTK_FLOAT: return "Float32";
    case VTK_DOUBLE: return "Float64";
    case VTK_UNSIGNED_CHAR:
    case VTK_UNSIGNED_SHORT:
    case VTK_UNSIGNED_INT:
    case VTK_UNSIGNED_LONG:
    case VTK_UNSIGNED_LONG_LONG:
      return size == 1 ? "UInt8" : size == 2 ? "UInt16" : size == 4 ? "UInt32" : "UInt64";
    default:
      return size == 1 ? "Int8" : size == 2 ? "Int16" : size == 4 ? "Int32" : "Int64";
  }
}

void arraysXml(std::ostringstream& x, vtkFieldData* data, const char* tag, const char* scalars) {
  x << "    <" << tag;
  if (scalars) x << " Scalars=\"" << scalars << "\"";
  x << ">\n";
  for (int k = 0; k < data->GetNumberOfArrays(); ++k)
    if (vtkDataArray* a = data->GetArray(k))
      x << "      <PDataArray type=\"" << xmlType(a) << "\" Name=\"" << a->GetName()
        << "\" NumberOfComponents=\"" << a->GetNumberOfComponents() << "\"/>\n";
  x << "    </" << tag << ">\n";
}
}  // namespace

void seedRange(std::size_t seeds, int rank, int ranks, std::size_t& first, std::size_t& last) {
  first = seeds * std::size_t(rank) / std::size_t(ranks);
  last = seeds * std::size_t(rank + 1) / std::size_t(ranks);
}

std::string packPaths(const std::vector<RayPath>& paths) {
  std::string b;
  put(b, static_cast<std::uint64_t>(paths.size()));
  for (const RayPath& p : paths) {
    putVector(b, p.r);
    putVector(b, p.dir);
    putVector(b, p.n);
    putVector(b, p.L);
    putVector(b, p.s);
    putVector(b, p.t);
    putVector(b, p.event);
    put(b, p.reason);
    for (std::int64_t v : {p.surfaceEvents, p.mediumMismatches, p.steps, p.runSteps, p.straightSegments,
                           p.rejected, p.evaluations})
      put(b, v);
    put(b, p.lastObject);
    put(b, p.endMedium);
    put(b, p.end);
    put(b, p.endIndex);
  }
  return b;
}

void unpackPaths(const std::string& bytes, std::vector<RayPath>& out) {
  Reader in{bytes};
  const auto n = in.get<std::uint64_t>();
  for (std::uint64_t k = 0; k < n; ++k) {
    RayPath p;
    in.getVector(p.r);
    in.getVector(p.dir);
    in.getVector(p.n);
    in.getVector(p.L);
    in.getVector(p.s);
    in.getVector(p.t);
    in.getVector(p.event);
    p.reason = in.get<Termination>();
    for (std::int64_t* v : {&p.surfaceEvents, &p.mediumMismatches, &p.steps, &p.runSteps, &p.straightSegments,
                            &p.rejected, &p.evaluations})
      *v = in.get<std::int64_t>();
    p.lastObject = in.get<int>();
    p.endMedium = in.get<int>();
    p.end = in.get<RayState>();
    p.endIndex = in.get<double>();
    out.push_back(std::move(p));
  }
}

std::vector<std::string> pieceFiles(const std::string& pvtp, int pieces) {
  const fs::path p(pvtp);
  std::vector<std::string> files;
  for (int k = 0; k < pieces; ++k)
    files.push_back((p.parent_path() / p.stem() / (p.stem().string() + "_" + std::to_string(k) + ".vtp")).string());
  return files;
}

void writePiecedPaths(const std::vector<RayPath>& paths, const std::vector<std::size_t>& offsets,
                      const std::string& pvtp, vtk::Compression compression) {
  const int pieces = static_cast<int>(offsets.size()) - 1;
  const auto files = pieceFiles(pvtp, pieces);
  vtkSmartPointer<vtkPolyData> first;
  for (int k = 0; k < pieces; ++k) {
    const std::vector<RayPath> part(paths.begin() + std::ptrdiff_t(offsets[k]),
                                    paths.begin() + std::ptrdiff_t(offsets[k + 1]));
    auto pd = vtk::pathsToPolyData(part, std::int64_t(offsets[k]));
    vtk::writePolyData(pd, files[k], compression);
    if (k == 0) first = pd;
  }
  std::ostringstream x;
  x << "<?xml version=\"1.0\"?>\n"
    << "<VTKFile type=\"PPolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n"
    << "  <PPolyData GhostLevel=\"0\">\n";
  arraysXml(x, first->GetPointData(), "PPointData", "RefractiveIndex");
  arraysXml(x, first->GetCellData(), "PCellData", nullptr);
  x << "    <PPoints>\n      <PDataArray type=\"Float64\" Name=\"Points\" NumberOfComponents=\"3\"/>\n"
    << "    </PPoints>\n";
  for (const auto& f : files)
    x << "    <Piece Source=\"" << (fs::path(pvtp).stem() / fs::path(f).filename()).string() << "\"/>\n";
  x << "  </PPolyData>\n</VTKFile>\n";
  writeTextAtomically(pvtp, x.str());
}

}  // namespace grin::apps
