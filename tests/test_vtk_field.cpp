// The field from the pipeline (grin_vtk/field.h): vtkGrinRayTracer and vtkGrinReceiver with the
// medium on input port 0 give the paths and images of the .vti -> `grin convert` -> .vdb + scene
// file route bit for bit; the density and temperature routes are the same arithmetic; the medium
// is rebuilt only on a change; non-image data is resampled; errors are clear.
#include <catch2/catch.hpp>

#include <vtkCallbackCommand.h>
#include <vtkCellArray.h>
#include <vtkCommand.h>
#include <vtkDoubleArray.h>
#include <vtkFloatArray.h>
#include <vtkIdList.h>
#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkRectilinearGrid.h>
#include <vtkXMLImageDataWriter.h>

#include <cmath>
#include <functional>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>
#include <unistd.h>

#include "grin/media/gas.h"
#include "grin/media/vdb.h"
#include "grin_vtk/volume.h"
#include "grin_vtk/vtkGrinRayTracer.h"
#include "grin_vtk/vtkGrinReceiver.h"

using namespace grin;
namespace fs = std::filesystem;

namespace {

constexpr int kN = 33;           // points per axis over [-1, 1]
constexpr double kH = 2.0 / (kN - 1);
constexpr double kK = 0.01;      // n = 1 + K rho

double rhoAt(double x, double y, double z) {
  return 2.0 * std::exp(-(x * x + 0.6 * y * y + z * z) / 0.25);
}

/// A density blob on a 33^3 image over [-1, 1]^3 (array "rho", doubles).
vtkSmartPointer<vtkImageData> densityImage() {
  auto img = vtkSmartPointer<vtkImageData>::New();
  img->SetDimensions(kN, kN, kN);
  img->SetOrigin(-1, -1, -1);
  img->SetSpacing(kH, kH, kH);
  vtkNew<vtkDoubleArray> rho;
  rho->SetName("rho");
  rho->SetNumberOfTuples(vtkIdType(kN) * kN * kN);
  vtkIdType id = 0;
  for (int k = 0; k < kN; ++k)
    for (int j = 0; j < kN; ++j)
      for (int i = 0; i < kN; ++i) rho->SetValue(id++, rhoAt(-1 + kH * i, -1 + kH * j, -1 + kH * k));
  img->GetPointData()->AddArray(rho);
  vtkNew<vtkDoubleArray> other;  // a second array, so that the choice matters
  other->SetName("other");
  other->SetNumberOfTuples(rho->GetNumberOfTuples());
  other->Fill(7.0);
  img->GetPointData()->AddArray(other);
  img->GetPointData()->SetActiveScalars("other");
  return img;
}

fs::path tempDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("grin_vtk_field_" + name + "_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

/// The file route: .vti -> vtiToIndexGrid (`grin convert`'s arithmetic) -> .vdb.
std::string vdbOf(vtkImageData* img, const fs::path& dir) {
  const std::string vti = (dir / "rho.vti").string(), vdb = (dir / "rho.vdb").string();
  vtkNew<vtkXMLImageDataWriter> w;
  w->SetFileName(vti.c_str());
  w->SetInputData(img);
  w->SetDataModeToBinary();
  REQUIRE(w->Write() == 1);
  grin::vtk::VtiToIndexOptions o;
  o.array = "rho";
  o.K = kK;
  writeVdbGrid(grin::vtk::vtiToIndexGrid(vti, o), vdb);
  return vdb;
}

const char* kBounds = R"("bounds": {"min": [-1, -1, -1], "max": [1, 1, 1]})";
const char* kIntegrator = R"("integrator": {"type": "rk4", "step": 0.01})";

vtkSmartPointer<vtkPolyData> beamSeeds(int n) {
  auto pd = vtkSmartPointer<vtkPolyData>::New();
  vtkNew<vtkPoints> pts;
  pts->SetDataTypeToDouble();
  vtkNew<vtkDoubleArray> dir;
  dir->SetName("Direction");
  dir->SetNumberOfComponents(3);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      pts->InsertNextPoint(-0.6 + 1.2 * i / (n - 1), -0.6 + 1.2 * j / (n - 1), -1);
      dir->InsertNextTuple3(0.01 * i, 0, 1);
    }
  pd->SetPoints(pts);
  pd->GetPointData()->AddArray(dir);
  return pd;
}

/// Every point and array value of two outputs equal, bit for bit.
bool samePolyData(vtkPolyData* a, vtkPolyData* b) {
  if (a->GetNumberOfPoints() != b->GetNumberOfPoints() || a->GetNumberOfLines() != b->GetNumberOfLines())
    return false;
  for (vtkIdType i = 0; i < a->GetNumberOfPoints(); ++i) {
    double p[3], q[3];
    a->GetPoint(i, p);
    b->GetPoint(i, q);
    if (p[0] != q[0] || p[1] != q[1] || p[2] != q[2]) return false;
  }
  for (const char* name : {"RefractiveIndex", "OpticalPathLength", "Direction"}) {
    vtkDataArray* x = a->GetPointData()->GetArray(name);
    vtkDataArray* y = b->GetPointData()->GetArray(name);
    if (!x || !y) return false;
    for (vtkIdType i = 0; i < x->GetNumberOfTuples(); ++i)
      for (int c = 0; c < x->GetNumberOfComponents(); ++c)
        if (x->GetComponent(i, c) != y->GetComponent(i, c)) return false;
  }
  return true;
}

struct ErrorLog {
  std::vector<std::string> messages;
  vtkNew<vtkCallbackCommand> command;
  explicit ErrorLog(vtkObject* watched) {
    command->SetClientData(this);
    command->SetCallback([](vtkObject*, unsigned long, void* self, void* msg) {
      static_cast<ErrorLog*>(self)->messages.emplace_back(static_cast<const char*>(msg));
    });
    watched->AddObserver(vtkCommand::ErrorEvent, command);
  }
  bool has(const std::string& text) const {
    for (const auto& m : messages)
      if (m.find(text) != std::string::npos) return true;
    return false;
  }
};

}  // namespace

TEST_CASE("air's Gladstone-Dale constant: Edlen's standard air", "[vtk][field]") {
  // The refractivity of standard air (15 degC, 101325 Pa) is 2.7653e-4 at the HeNe line
  // (632.99 nm) and 2.7717e-4 at the sodium D line (589.3 nm); its density is 1.2250 kg/m^3.
  CHECK(airGladstoneDale(632.99) * 1.2250 == Approx(2.7653e-4).epsilon(2e-4));
  CHECK(airGladstoneDale(589.3) * 1.2250 == Approx(2.7717e-4).epsilon(3e-4));
  CHECK(airGladstoneDale(589.3) == Approx(kAirGladstoneDale).epsilon(2e-3));
  // Normal dispersion: K falls with wavelength.
  CHECK(airGladstoneDale(400) > airGladstoneDale(500));
  CHECK(airGladstoneDale(500) > airGladstoneDale(1000));
  CHECK_THROWS_WITH(airGladstoneDale(100), Catch::Contains("outside 200 .. 2000 nm"));
}

TEST_CASE("the field on port 0 gives the .vdb + scene file route's ray paths bit for bit",
          "[vtk][field]") {
  const fs::path dir = tempDir("paths");
  vtkSmartPointer<vtkImageData> img = densityImage();
  const std::string vdb = vdbOf(img, dir);
  const std::string fileScene = std::string("{") + kBounds + ", " + kIntegrator +
                                R"(, "medium": {"type": "vdb", "file": ")" + vdb +
                                R"(", "interpolation": "tricubic"}})";
  vtkSmartPointer<vtkPolyData> seeds = beamSeeds(7);

  vtkNew<vtkGrinRayTracer> byFile;
  byFile->SetSceneJSON(fileScene.c_str());
  byFile->SetSourceData(seeds);
  byFile->Update();
  REQUIRE(byFile->GetOutput()->GetNumberOfLines() == 49);

  // The pipeline route: no medium and no bounds in the scene (the field's by default).
  vtkNew<vtkGrinRayTracer> byField;
  ErrorLog log(byField);
  byField->SetInputData(img);
  byField->SetInputArrayToProcess(0, 0, 0, vtkDataObject::FIELD_ASSOCIATION_POINTS, "rho");
  byField->SetQuantityToDensity();
  byField->SetGladstoneDale(kK);
  byField->SetSceneJSON((std::string("{") + kIntegrator + "}").c_str());
  byField->SetSourceData(seeds);
  byField->Update();
  INFO((log.messages.empty() ? std::string() : log.messages[0]));
  REQUIRE(log.messages.empty());
  CHECK(samePolyData(byFile->GetOutput(), byField->GetOutput()));
  // The rays did bend (the blob is a lens): the comparison is not of straight lines.
  vtkDataArray* d = byField->GetOutput()->GetPointData()->GetArray("Direction");
  double dmax = 0;
  for (vtkIdType i = 0; i < d->GetNumberOfTuples(); ++i) dmax = std::fmax(dmax, std::fabs(d->GetComponent(i, 1)));
  CHECK(dmax > 1e-3);

  // Active voxels: the points whose n differs from the background (n at point 0) by more than
  // the tolerance (1e-7, and at most 1e-4 of the largest difference), and the voxels of the
  // layer around the image where the last two values continued linearly do (docs/vdb.md), counted
  // here from the formula's values.
  std::uint64_t expected = 0;
  vtkDataArray* rho = img->GetPointData()->GetArray("rho");
  const double bg = 1.0 + kK * rho->GetComponent(0, 0);
  auto nAt = [&](int i, int j, int k) {
    return 1.0 + kK * rho->GetComponent((vtkIdType(k) * kN + j) * kN + i, 0);
  };
  double range = 0;
  for (int k = 0; k < kN; ++k)
    for (int j = 0; j < kN; ++j)
      for (int i = 0; i < kN; ++i) range = std::fmax(range, std::fabs(nAt(i, j, k) - bg));
  const double tol = std::fmin(1e-7, 1e-4 * range);
  // Beyond a face: 2 n(edge) - n(next in), the axes taken z, y, x.
  std::function<double(int, int, int)> layered = [&](int i, int j, int k) -> double {
    if (k < 0 || k >= kN) {
      const int e = k < 0 ? 0 : kN - 1, f = k < 0 ? 1 : kN - 2;
      return 2 * layered(i, j, e) - layered(i, j, f);
    }
    if (j < 0 || j >= kN) {
      const int e = j < 0 ? 0 : kN - 1, f = j < 0 ? 1 : kN - 2;
      return 2 * layered(i, e, k) - layered(i, f, k);
    }
    if (i < 0 || i >= kN) {
      const int e = i < 0 ? 0 : kN - 1, f = i < 0 ? 1 : kN - 2;
      return 2 * layered(e, j, k) - layered(f, j, k);
    }
    return nAt(i, j, k);
  };
  for (int k = -1; k <= kN; ++k)
    for (int j = -1; j <= kN; ++j)
      for (int i = -1; i <= kN; ++i) expected += std::fabs(layered(i, j, k) - bg) > tol;
  CHECK(byField->GetActiveVoxels() == expected);
  CHECK(byField->GetMediumMemory() > expected * sizeof(float));

  // Rebuilt only on a change of the input or of a field property.
  CHECK(byField->GetMediumBuilds() == 1);
  byField->SetMaximumPropagation(5);
  byField->Update();
  CHECK(byField->GetMediumBuilds() == 1);
  byField->SetTolerance(1e-3);
  byField->Update();
  CHECK(byField->GetMediumBuilds() == 2);
  CHECK(byField->GetActiveVoxels() < expected);
  rho->Modified();
  byField->Update();
  CHECK(byField->GetMediumBuilds() == 3);
  byField->Update();
  CHECK(byField->GetMediumBuilds() == 3);
  fs::remove_all(dir);
}

TEST_CASE("a field on box voxels (dx, dy, dz) gives the .vdb + scene file route's paths bit for bit",
          "[vtk][field][aniso]") {
  const fs::path dir = tempDir("aniso");
  vtkSmartPointer<vtkImageData> img = densityImage();
  img->SetSpacing(kH, 1.25 * kH, 0.8 * kH);  // the box [-1, 1] x [-1, 1.5] x [-1, 0.6]
  const std::string vdb = vdbOf(img, dir);
  const openvdb::FloatGrid::Ptr grid = readVdbGrid(vdb, "n");
  const openvdb::Vec3d h = grid->transform().voxelSize();
  CHECK(h[0] == kH);
  CHECK(h[1] == 1.25 * kH);
  CHECK(h[2] == 0.8 * kH);
  double b[6];
  img->GetBounds(b);  // the field's box, the default bounds of the pipeline route
  std::ostringstream box;
  box.precision(17);
  box << R"("bounds": {"min": [)" << b[0] << ", " << b[2] << ", " << b[4] << R"(], "max": [)" << b[1] << ", "
      << b[3] << ", " << b[5] << "]}, ";
  CHECK(b[3] == Approx(1.5));
  CHECK(b[5] == Approx(0.6));
  const std::string fileScene = "{" + box.str() + kIntegrator + R"(, "medium": {"type": "vdb", "file": ")" + vdb +
                                R"("}})";
  vtkSmartPointer<vtkPolyData> seeds = beamSeeds(7);
  vtkNew<vtkGrinRayTracer> byFile;
  byFile->SetSceneJSON(fileScene.c_str());
  byFile->SetSourceData(seeds);
  byFile->Update();
  REQUIRE(byFile->GetOutput()->GetNumberOfLines() == 49);
  vtkNew<vtkGrinRayTracer> byField;
  ErrorLog log(byField);
  byField->SetInputData(img);
  byField->SetInputArrayToProcess(0, 0, 0, vtkDataObject::FIELD_ASSOCIATION_POINTS, "rho");
  byField->SetQuantityToDensity();
  byField->SetGladstoneDale(kK);
  byField->SetSceneJSON((std::string("{") + kIntegrator + "}").c_str());
  byField->SetSourceData(seeds);
  byField->Update();
  INFO((log.messages.empty() ? std::string() : log.messages[0]));
  REQUIRE(log.messages.empty());
  CHECK(samePolyData(byFile->GetOutput(), byField->GetOutput()));
  // The field's box (the default bounds) is the image's: every ray ends on z = 0.6.
  vtkPolyData* out = byField->GetOutput();
  vtkNew<vtkIdList> ids;
  out->GetLines()->InitTraversal();
  int ended = 0;
  while (out->GetLines()->GetNextCell(ids)) {
    double p[3];
    out->GetPoint(ids->GetId(ids->GetNumberOfIds() - 1), p);
    ended += std::fabs(p[2] - b[5]) < 1e-9;
  }
  CHECK(ended == 49);
}

TEST_CASE("a temperature field, at a constant pressure or a pressure array, is the density route",
          "[vtk][field]") {
  // rho = p / (R_s T): a field of T whose rho is exactly the blob's gives the same grid.
  const double p0 = 90000.0;
  vtkSmartPointer<vtkImageData> img = densityImage();
  vtkDataArray* rho = img->GetPointData()->GetArray("rho");
  vtkNew<vtkDoubleArray> T, P, dens;
  T->SetName("T");
  P->SetName("p");
  dens->SetName("dens");
  for (vtkIdType i = 0; i < rho->GetNumberOfTuples(); ++i) {
    const double t = 300.0 - 100.0 * rho->GetComponent(i, 0) / 2.0;
    T->InsertNextValue(t);
    P->InsertNextValue(p0);
    dens->InsertNextValue(p0 / (kAirGasConstant * t));
  }
  img->GetPointData()->AddArray(T);
  img->GetPointData()->AddArray(P);
  img->GetPointData()->AddArray(dens);
  vtkSmartPointer<vtkPolyData> seeds = beamSeeds(5);
  auto run = [&](int quantity, const char* array, const char* pressure) {
    auto t = vtkSmartPointer<vtkGrinRayTracer>::New();
    t->SetInputData(img);
    t->SetInputArrayToProcess(0, 0, 0, vtkDataObject::FIELD_ASSOCIATION_POINTS, array);
    if (pressure) t->SetInputArrayToProcess(1, 0, 0, vtkDataObject::FIELD_ASSOCIATION_POINTS, pressure);
    t->SetQuantity(quantity);
    t->SetGladstoneDaleToAir(532);
    t->SetPressure(p0);
    t->SetSceneJSON((std::string("{") + kIntegrator + "}").c_str());
    t->SetSourceData(seeds);
    t->Update();
    return t;
  };
  auto byDensity = run(vtkGrinRayTracer::DENSITY, "dens", nullptr);
  auto byT = run(vtkGrinRayTracer::TEMPERATURE, "T", nullptr);
  auto byTp = run(vtkGrinRayTracer::TEMPERATURE, "T", "p");
  REQUIRE(byDensity->GetOutput()->GetNumberOfLines() == 25);
  CHECK(byDensity->GetGladstoneDale() == airGladstoneDale(532));
  CHECK(samePolyData(byDensity->GetOutput(), byT->GetOutput()));
  CHECK(samePolyData(byDensity->GetOutput(), byTp->GetOutput()));
  // The air's K at 532 nm reached the grid: at 589.3 nm the rays differ.
  auto at589 = run(vtkGrinRayTracer::DENSITY, "dens", nullptr);
  at589->SetGladstoneDaleToAir(589.3);
  at589->Update();
  CHECK_FALSE(samePolyData(byDensity->GetOutput(), at589->GetOutput()));
}

TEST_CASE("vtkGrinReceiver with the field on port 0 gives the file route's image bit for bit",
          "[vtk][field][receiver]") {
  const fs::path dir = tempDir("receiver");
  vtkSmartPointer<vtkImageData> img = densityImage();
  const std::string vdb = vdbOf(img, dir);
  const std::string rest =
      std::string(kBounds) + ", " + kIntegrator + R"(, "units": "m",
    "objects": [{"name": "plane", "shape": {"type": "plane", "point": [0, 0, 0.9], "normal": [0, 0, 1]},
                 "surface": "receiver"}],
    "sources": [{"type": "point", "position": [0, 0, -0.9], "power": 1}],
    "receivers": [{"name": "screen", "object": "plane", "size": [1.6, 1.6], "pixels": [12, 12]}], "seed": 3)";
  vtkNew<vtkGrinReceiver> byFile;
  byFile->SetSceneJSON(("{" + rest + R"(, "medium": {"type": "vdb", "file": ")" + vdb +
                        R"(", "interpolation": "tricubic"}})").c_str());
  byFile->SetNumberOfPhotons(20000);
  byFile->Update();
  vtkNew<vtkGrinReceiver> byField;
  ErrorLog log(byField);
  byField->SetInputData(img);
  byField->SetInputArrayToProcess(0, 0, 0, vtkDataObject::FIELD_ASSOCIATION_POINTS, "rho");
  byField->SetQuantity(vtkGrinReceiver::DENSITY);
  byField->SetGladstoneDale(kK);
  byField->SetSceneJSON(("{" + rest + "}").c_str());
  byField->SetNumberOfPhotons(20000);
  byField->Update();
  INFO((log.messages.empty() ? std::string() : log.messages[0]));
  REQUIRE(log.messages.empty());
  vtkDataArray* a = byFile->GetOutput()->GetPointData()->GetArray("Irradiance");
  vtkDataArray* b = byField->GetOutput()->GetPointData()->GetArray("Irradiance");
  REQUIRE(a);
  REQUIRE(b);
  REQUIRE(a->GetNumberOfTuples() == 144);
  REQUIRE(b->GetNumberOfTuples() == 144);
  bool same = true, lit = false;
  for (vtkIdType i = 0; i < 144; ++i) {
    same = same && a->GetComponent(i, 0) == b->GetComponent(i, 0);
    lit = lit || a->GetComponent(i, 0) > 0;
  }
  CHECK(same);
  CHECK(lit);
  CHECK(byField->GetActiveVoxels() > 0);
  CHECK(byField->GetMediumBuilds() == 1);
  fs::remove_all(dir);
}

TEST_CASE("non-image fields are resampled onto uniform voxels at the spacing given",
          "[vtk][field]") {
  // The blob on a rectilinear grid with the image's coordinates: resampled at the image's
  // spacing, its points fall on the same places and the rays agree with the image route.
  vtkSmartPointer<vtkImageData> img = densityImage();
  vtkNew<vtkRectilinearGrid> rg;
  rg->SetDimensions(kN, kN, kN);
  vtkNew<vtkDoubleArray> xs;
  for (int i = 0; i < kN; ++i) xs->InsertNextValue(-1 + kH * i);
  rg->SetXCoordinates(xs);
  rg->SetYCoordinates(xs);
  rg->SetZCoordinates(xs);
  rg->GetPointData()->AddArray(img->GetPointData()->GetArray("rho"));
  vtkSmartPointer<vtkPolyData> seeds = beamSeeds(5);
  auto run = [&](vtkDataSet* field) {
    auto t = vtkSmartPointer<vtkGrinRayTracer>::New();
    t->SetInputData(field);
    t->SetInputArrayToProcess(0, 0, 0, vtkDataObject::FIELD_ASSOCIATION_POINTS, "rho");
    t->SetQuantityToDensity();
    t->SetGladstoneDale(kK);
    t->SetResampleSpacing(kH);
    t->SetSceneJSON((std::string("{") + kIntegrator + "}").c_str());
    t->SetSourceData(seeds);
    t->Update();
    return t;
  };
  auto a = run(img), b = run(rg);
  REQUIRE(a->GetOutput()->GetNumberOfLines() == 25);
  REQUIRE(b->GetOutput()->GetNumberOfLines() == 25);
  CHECK(b->GetActiveVoxels() == a->GetActiveVoxels());
  double worst = 0;
  for (vtkIdType i = 0; i < std::min(a->GetOutput()->GetNumberOfPoints(), b->GetOutput()->GetNumberOfPoints()); ++i) {
    double p[3], q[3];
    a->GetOutput()->GetPoint(i, p);
    b->GetOutput()->GetPoint(i, q);
    for (int c = 0; c < 3; ++c) worst = std::fmax(worst, std::fabs(p[c] - q[c]));
  }
  CHECK(a->GetOutput()->GetNumberOfPoints() == b->GetOutput()->GetNumberOfPoints());
  CHECK(worst < 1e-9);
  // Half the resolution: 17 points a side.
  auto c = run(rg);
  c->SetResampleSpacing(2 * kH);
  c->Update();
  CHECK(c->GetActiveVoxels() < a->GetActiveVoxels());
  CHECK(c->GetActiveVoxels() <= 19u * 19u * 19u);  // and the layer around them
}

TEST_CASE("the field route's errors are clear", "[vtk][field][errors]") {
  vtkSmartPointer<vtkImageData> img = densityImage();
  vtkNew<vtkGrinRayTracer> t;
  ErrorLog log(t);
  t->SetInputData(img);
  t->SetSourceData(beamSeeds(2));
  SECTION("a missing array names those there are") {
    t->SetInputArrayToProcess(0, 0, 0, vtkDataObject::FIELD_ASSOCIATION_POINTS, "nope");
    t->Update();
    CHECK(log.has("no point array \"nope\""));
    CHECK(log.has("\"rho\""));
  }
  SECTION("a negative index names the point") {
    t->SetInputArrayToProcess(0, 0, 0, vtkDataObject::FIELD_ASSOCIATION_POINTS, "rho");
    t->SetQuantityToDensity();
    t->SetGladstoneDale(-1);
    t->Update();
    CHECK(log.has("array \"rho\"["));
    CHECK(log.has("is not > 0"));
  }
  SECTION("seeds on port 0") {
    vtkNew<vtkGrinRayTracer> old;
    ErrorLog l2(old);
    old->SetInputData(beamSeeds(2));
    old->SetSceneJSON((std::string("{") + kBounds + R"(, "medium": {"type": "homogeneous", "n": 1}})").c_str());
    old->Update();
    CHECK(l2.has("connect the seed points with SetSourceConnection"));
  }
  SECTION("a scene naming another medium keeps its own; the field is there as \"field\"") {
    t->SetInputArrayToProcess(0, 0, 0, vtkDataObject::FIELD_ASSOCIATION_POINTS, "rho");
    t->SetSceneJSON((std::string("{") + kBounds + R"(, "medium": "nothing"})").c_str());
    t->Update();
    CHECK(log.has("no medium named \"nothing\""));
  }
  CHECK(t->GetOutput()->GetNumberOfLines() == 0);
}
