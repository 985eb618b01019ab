// The VTK face: polylines and arrays as grin trace writes them, read back through VTK.
#include <catch2/catch.hpp>

#include <vtkCellData.h>
#include <vtkDataArray.h>
#include <vtkDataSetAttributes.h>
#include <vtkIdList.h>
#include <vtkPointData.h>
#include <vtkPolyData.h>
#include <vtkXMLPolyDataReader.h>

#include <filesystem>
#include <fstream>

#include "grin/error.h"
#include "grin/media/analytic.h"
#include "grin_vtk/image.h"
#include "grin_vtk/paths.h"

using namespace grin;
namespace gv = grin::vtk;
namespace fs = std::filesystem;

TEST_CASE("paths round-trip through a VTP file with their arrays", "[vtk]") {
  auto m = std::make_shared<ParabolicMedium>(1.5, 0.5, Vec3(), Vec3(0, 0, 1));
  TraceSettings cfg;
  cfg.step = 0.1;
  cfg.maxPropagation = 5;
  Tracer tracer(m, {{-1, -1, -1}, {1, 1, 10}}, cfg);
  std::vector<Seed> seeds = {{{0.1, 0, 0}, {0, 0, 1}}, {{0, 0.2, 0}, {0.1, 0, 1}}, {{5, 0, 0}, {0, 0, 1}}};
  const auto paths = tracer.traceAll(seeds);
  const fs::path dir = fs::temp_directory_path() / "grin_test_vtk";
  fs::create_directories(dir);
  const std::string file = (dir / "paths.vtp").string();
  gv::writePolyData(gv::pathsToPolyData(paths), file);

  auto reader = vtkSmartPointer<vtkXMLPolyDataReader>::New();
  reader->SetFileName(file.c_str());
  reader->Update();
  vtkPolyData* pd = reader->GetOutput();
  REQUIRE(pd->GetNumberOfLines() == 3);
  REQUIRE(pd->GetNumberOfPoints() == vtkIdType(paths[0].r.size() + paths[1].r.size() + paths[2].r.size()));
  for (const char* name : {"RefractiveIndex", "OpticalPathLength", "ArcLength", "RayParameter", "Direction"})
    REQUIRE(pd->GetPointData()->GetArray(name) != nullptr);
  CHECK(pd->GetPointData()->GetArray("Direction")->GetNumberOfComponents() == 3);
  auto* reasons = pd->GetCellData()->GetArray("ReasonForTermination");
  auto* ids = pd->GetCellData()->GetArray("SeedIds");
  REQUIRE(reasons);
  REQUIRE(ids);
  REQUIRE(pd->GetCellData()->GetArray("NumberOfSteps"));
  CHECK(reasons->GetTuple1(0) == int(Termination::MaxPropagation));
  CHECK(reasons->GetTuple1(2) == int(Termination::InvalidSeed));  // outside the box
  CHECK(ids->GetTuple1(1) == 1);
  // The second polyline carries the second seed's points in order, with its arc length.
  vtkNew<vtkIdList> cell;
  pd->GetCellPoints(1, cell);
  REQUIRE(cell->GetNumberOfIds() == vtkIdType(paths[1].r.size()));
  double p[3];
  pd->GetPoint(cell->GetId(cell->GetNumberOfIds() - 1), p);
  CHECK(p[0] == paths[1].end.r.x);
  CHECK(pd->GetPointData()->GetArray("ArcLength")->GetTuple1(cell->GetId(cell->GetNumberOfIds() - 1)) == Approx(5.0));
}

TEST_CASE("paths are read back bit for bit whatever the compression", "[vtk]") {
  auto m = std::make_shared<ParabolicMedium>(1.5, 0.5, Vec3(), Vec3(0, 0, 1));
  TraceSettings cfg;
  cfg.step = 0.05;
  Tracer tracer(m, {{-1, -1, -1}, {1, 1, 10}}, cfg);
  std::vector<Seed> seeds;
  for (int i = 0; i < 40; ++i) seeds.push_back({{0.01 * i, 0, 0}, {0, 0.004 * i, 1}});
  const auto written = gv::pathsToPolyData(tracer.traceAll(seeds));
  const fs::path dir = fs::temp_directory_path() / "grin_test_vtk";
  fs::create_directories(dir);
  gv::Compression none;
  CHECK_FALSE(gv::parseCompression("gzip", none));
  for (const char* name : {"lz4", "zlib", "none"}) {
    gv::Compression c;
    REQUIRE(gv::parseCompression(name, c));
    const std::string file = (dir / (std::string("paths_") + name + ".vtp")).string();
    gv::writePolyData(written, file, c);
    // The header names the compressor used (none: no compressor attribute).
    std::ifstream in(file);
    std::string header(512, '\0');
    in.read(&header[0], 512);
    const bool lz4 = header.find("vtkLZ4DataCompressor") != std::string::npos;
    const bool zlib = header.find("vtkZLibDataCompressor") != std::string::npos;
    CHECK(lz4 == (c == gv::Compression::LZ4));
    CHECK(zlib == (c == gv::Compression::ZLib));
    auto reader = vtkSmartPointer<vtkXMLPolyDataReader>::New();
    reader->SetFileName(file.c_str());
    reader->Update();
    vtkPolyData* pd = reader->GetOutput();
    REQUIRE(pd->GetNumberOfPoints() == written->GetNumberOfPoints());
    REQUIRE(pd->GetNumberOfLines() == 40);
    bool same = true;
    for (vtkIdType i = 0; i < pd->GetNumberOfPoints(); ++i) {
      double a[3], b[3];
      pd->GetPoint(i, a);
      written->GetPoint(i, b);
      same = same && a[0] == b[0] && a[1] == b[1] && a[2] == b[2];
    }
    // Every point and cell array, by name, value by value.
    auto sameArrays = [&same](vtkDataSetAttributes* got, vtkDataSetAttributes* put) {
      REQUIRE(got->GetNumberOfArrays() == put->GetNumberOfArrays());
      for (int k = 0; k < put->GetNumberOfArrays(); ++k) {
        vtkDataArray* wa = put->GetArray(k);
        vtkDataArray* ra = got->GetArray(wa->GetName());
        REQUIRE(ra);
        REQUIRE(ra->GetNumberOfTuples() == wa->GetNumberOfTuples());
        REQUIRE(ra->GetNumberOfComponents() == wa->GetNumberOfComponents());
        for (vtkIdType i = 0; i < wa->GetNumberOfTuples(); ++i)
          for (int c = 0; c < wa->GetNumberOfComponents(); ++c)
            same = same && ra->GetComponent(i, c) == wa->GetComponent(i, c);
      }
    };
    sameArrays(pd->GetPointData(), written->GetPointData());
    sameArrays(pd->GetCellData(), written->GetCellData());
    // And the lines' connectivity.
    vtkNew<vtkIdList> ra, wa;
    for (vtkIdType c = 0; c < written->GetNumberOfCells(); ++c) {
      pd->GetCellPoints(c, ra);
      written->GetCellPoints(c, wa);
      same = same && ra->GetNumberOfIds() == wa->GetNumberOfIds();
      for (vtkIdType i = 0; same && i < wa->GetNumberOfIds(); ++i) same = ra->GetId(i) == wa->GetId(i);
    }
    CHECK(same);
  }
}

TEST_CASE("a file that cannot be written is an error and leaves nothing behind", "[vtk][errors]") {
  std::vector<RayPath> none;
  const std::string file = "/nonexistent-dir/paths.vtp";
  CHECK_THROWS_AS(gv::writePolyData(gv::pathsToPolyData(none), file), Error);
  CHECK(!fs::exists(file));
}

TEST_CASE("the side view PNG is written", "[vtk][png]") {
  auto m = std::make_shared<ParabolicMedium>(1.5, 0.5, Vec3(), Vec3(0, 0, 1));
  TraceSettings cfg;
  cfg.step = 0.1;
  const Box box{{-1, -1, 0}, {1, 1, 10}};
  const auto paths = Tracer(m, box, cfg).traceAll({{{0.3, 0, 0}, {0, 0, 1}}});
  const gv::RGBImage img = gv::plotPaths(paths, box, 2, 0, 600);
  // The ray oscillates about the axis: its pixels are coloured (not white) above and below it.
  int coloured = 0;
  for (std::size_t i = 0; i < img.rgb.size(); i += 3)
    if (img.rgb[i] < 200 && img.rgb[i + 2] > img.rgb[i]) ++coloured;
  CHECK(coloured > 300);
  const fs::path file = fs::temp_directory_path() / "grin_test_side.png";
  gv::writePNG(img, file.string());
  CHECK(fs::file_size(file) > 1000);
}
