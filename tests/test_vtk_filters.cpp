// vtkGrinRayTracer in real VTK pipelines: seeds in, polylines out, against the exact parabolic
// rays and against grin's own tracer through the C++ API; its parameters and its errors.
#include <catch2/catch.hpp>

#include <vtkArrayCalculator.h>
#include <vtkCallbackCommand.h>
#include <vtkCellData.h>
#include <vtkCommand.h>
#include <vtkDoubleArray.h>
#include <vtkIdList.h>
#include <vtkLineSource.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkXMLPolyDataReader.h>
#include <vtkXMLPolyDataWriter.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>
#include <algorithm>

#include <vtkImageData.h>
#include <vtkInformation.h>
#include <vtkStreamingDemandDrivenPipeline.h>

#include "grin/exact.h"
#include "grin/media/vdb.h"
#include "grin/scene.h"
#include "grin_vtk/vtkGrinRayTracer.h"
#include "grin_vtk/vtkGrinReceiver.h"
#include "grin_vtk/vtkGrinVDBReader.h"
#include "helpers.h"

using namespace grin;
using namespace grin::test;
namespace fs = std::filesystem;

namespace {

// Rays land on MaximumPropagation to boundary_tolerance (1e-10) of the box diagonal (~101 here).
constexpr double kLanding = 1e-10 * 102;

// The demo fiber of helpers.h (n0 1.5, g = fiberG()) in a box 2 mm wide and 100 mm long.
std::string fiberJSON(double step = 0.005, const std::string& extra = "") {
  std::ostringstream s;
  s.precision(17);
  s << R"({"bounds": {"min": [-1, -1, -1], "max": [1, 1, 100]},
           "medium": {"type": "parabolic", "n0": 1.5, "g": )" << fiberG() << R"(},
           "integrator": {"type": "sharma", "step": )" << step << extra << R"(},
           "seeds": [{"type": "rays", "rays": [{"origin": [0, 0, 0], "direction": [0, 0, 1]}]}]})";
  return s.str();
}

const std::vector<Seed> kSeeds = {{{0.2, 0.05, 0}, {0.03, 0.1, 1}},
                                  {{-0.3, 0.1, 0}, {0.05, -0.08, 1}},
                                  {{0.0, 0.25, 0}, {0.12, 0.0, 1}}};

vtkSmartPointer<vtkPolyData> seedPoints(const std::vector<Seed>& seeds, bool withDirection = true) {
  auto pd = vtkSmartPointer<vtkPolyData>::New();
  vtkNew<vtkPoints> pts;
  pts->SetDataTypeToDouble();  // float points would move the seeds by ~1e-8
  vtkNew<vtkDoubleArray> dir;
  dir->SetName("Direction");
  dir->SetNumberOfComponents(3);
  for (const Seed& s : seeds) {
    pts->InsertNextPoint(s.origin.x, s.origin.y, s.origin.z);
    dir->InsertNextTuple3(s.direction.x, s.direction.y, s.direction.z);
  }
  pd->SetPoints(pts);
  if (withDirection) pd->GetPointData()->AddArray(dir);
  return pd;
}

/// Collects the messages of ErrorEvents of the object it observes.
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

/// Points of polyline `cell` of `pd`.
std::vector<vtkIdType> cellPoints(vtkPolyData* pd, vtkIdType cell) {
  vtkNew<vtkIdList> ids;
  pd->GetCellPoints(cell, ids);
  std::vector<vtkIdType> out(static_cast<std::size_t>(ids->GetNumberOfIds()));
  for (vtkIdType i = 0; i < ids->GetNumberOfIds(); ++i) out[static_cast<std::size_t>(i)] = ids->GetId(i);
  return out;
}

Vec3 pointOf(vtkPolyData* pd, vtkIdType id) {
  double p[3];
  pd->GetPoint(id, p);
  return {p[0], p[1], p[2]};
}

/// End-point distance of polyline `cell` from the exact parabolic ray of `seed` at the same t.
double exactMiss(vtkPolyData* pd, vtkIdType cell, const Seed& seed) {
  const auto ids = cellPoints(pd, cell);
  const double t = pd->GetPointData()->GetArray("RayParameter")->GetTuple1(ids.back());
  const RayState ex = exact::parabolic(kN0, fiberG(), initialState(*fiber(), seed), t);
  return norm(pointOf(pd, ids.back()) - ex.r);
}

}  // namespace

TEST_CASE("seeds -> vtkGrinRayTracer -> XML writer -> reader: the exact parabolic rays",
          "[vtk][filters]") {
  vtkNew<vtkGrinRayTracer> tracer;
  tracer->SetSourceData(seedPoints(kSeeds));
  tracer->SetSceneJSON(fiberJSON().c_str());
  tracer->SetMaximumPropagation(2 * pitch());
  const fs::path file = fs::temp_directory_path() / "grin_test_filters" / "paths.vtp";
  fs::create_directories(file.parent_path());
  vtkNew<vtkXMLPolyDataWriter> writer;
  writer->SetInputConnection(tracer->GetOutputPort());
  writer->SetFileName(file.string().c_str());
  REQUIRE(writer->Write() == 1);
  vtkNew<vtkXMLPolyDataReader> reader;
  reader->SetFileName(file.string().c_str());
  reader->Update();
  vtkPolyData* pd = reader->GetOutput();

  REQUIRE(pd->GetNumberOfLines() == vtkIdType(kSeeds.size()));
  for (const char* name : {"RefractiveIndex", "OpticalPathLength", "ArcLength", "RayParameter", "Direction"})
    REQUIRE(pd->GetPointData()->GetArray(name));
  for (const char* name : {"SeedIds", "ReasonForTermination", "NumberOfSteps"})
    REQUIRE(pd->GetCellData()->GetArray(name));
  for (vtkIdType k = 0; k < vtkIdType(kSeeds.size()); ++k) {
    const Seed& seed = kSeeds[std::size_t(k)];
    const auto ids = cellPoints(pd, k);
    CHECK(pd->GetCellData()->GetArray("SeedIds")->GetTuple1(k) == k);
    CHECK(pd->GetCellData()->GetArray("ReasonForTermination")->GetTuple1(k) == int(Termination::MaxPropagation));
    CHECK(norm(pointOf(pd, ids.front()) - seed.origin) == 0.0);
    // Arc length ends on MaximumPropagation; n on the polyline is the medium's n there.
    CHECK(pd->GetPointData()->GetArray("ArcLength")->GetTuple1(ids.back()) == Approx(2 * pitch()).margin(kLanding));
    CHECK(pd->GetPointData()->GetArray("RefractiveIndex")->GetTuple1(ids.back()) ==
          Approx(fiber()->index(pointOf(pd, ids.back()))).epsilon(1e-12));
    // Sharma at step 0.005 over two pitches: fourth order puts the end within 1e-9 of exact.
    const double miss = exactMiss(pd, k, seed);
    INFO("seed " << k << ": end point " << miss << " from the exact ray");
    CHECK(miss < 1e-9);
  }
}

TEST_CASE("vtkGrinRayTracer gives grin::Tracer's paths for every integrator and setting",
          "[vtk][filters]") {
  struct Case {
    int vtkType;
    IntegratorType type;
  };
  const Case cases[] = {{vtkGrinRayTracer::EULER, IntegratorType::Euler},
                        {vtkGrinRayTracer::RK4, IntegratorType::RK4},
                        {vtkGrinRayTracer::ADAPTIVE, IntegratorType::Adaptive},
                        {vtkGrinRayTracer::SHARMA, IntegratorType::Sharma},
                        {vtkGrinRayTracer::SYMPLECTIC, IntegratorType::Symplectic}};
  const Scene scene = parseScene(fiberJSON(0.02));
  for (const Case& c : cases) {
    vtkNew<vtkGrinRayTracer> tracer;
    tracer->SetSourceData(seedPoints(kSeeds));
    tracer->SetScene(scene);
    tracer->SetIntegratorType(c.vtkType);
    tracer->SetInitialIntegrationStep(0.03);
    tracer->SetMaximumError(1e-7);
    tracer->SetMaximumPropagation(7.5);
    tracer->SetNumberOfThreads(2);
    tracer->Update();
    vtkPolyData* pd = tracer->GetOutput();

    TraceSettings cfg = scene.settings;
    cfg.integrator = c.type;
    cfg.step = 0.03;
    cfg.tolerance = 1e-7;
    cfg.maxPropagation = 7.5;
    const auto paths = Tracer(scene.medium, scene.bounds, cfg).traceAll(kSeeds, 1);
    INFO(integratorName(c.type));
    REQUIRE(pd->GetNumberOfLines() == vtkIdType(paths.size()));
    for (std::size_t k = 0; k < paths.size(); ++k) {
      const auto ids = cellPoints(pd, vtkIdType(k));
      REQUIRE(ids.size() == paths[k].r.size());
      CHECK(norm(pointOf(pd, ids.back()) - paths[k].end.r) == 0.0);
      CHECK(pd->GetCellData()->GetArray("NumberOfSteps")->GetTuple1(vtkIdType(k)) ==
            paths[k].steps + paths[k].straightSegments);
    }
  }
}

TEST_CASE("vtkGrinRayTracer's limits: MaximumNumberOfSteps, MaximumPropagation, the scene's own",
          "[vtk][filters]") {
  vtkNew<vtkGrinRayTracer> tracer;
  tracer->SetSourceData(seedPoints(kSeeds));
  tracer->SetSceneJSON(fiberJSON(0.02, R"(, "max_propagation": 3)").c_str());
  tracer->Update();
  vtkPolyData* pd = tracer->GetOutput();
  // The scene's max_propagation applies while MaximumPropagation is 0.
  for (vtkIdType k = 0; k < 3; ++k) {
    CHECK(pd->GetCellData()->GetArray("ReasonForTermination")->GetTuple1(k) == int(Termination::MaxPropagation));
    CHECK(pd->GetPointData()->GetArray("ArcLength")->GetTuple1(cellPoints(pd, k).back()) == Approx(3.0).margin(kLanding));
  }
  tracer->SetMaximumPropagation(1.25);
  tracer->Update();
  CHECK(pd->GetPointData()->GetArray("ArcLength")->GetTuple1(cellPoints(pd, 0).back()) == Approx(1.25).margin(kLanding));
  tracer->SetMaximumNumberOfSteps(10);
  tracer->Update();
  for (vtkIdType k = 0; k < 3; ++k) {
    CHECK(pd->GetCellData()->GetArray("ReasonForTermination")->GetTuple1(k) == int(Termination::MaxSteps));
    CHECK(pd->GetCellData()->GetArray("NumberOfSteps")->GetTuple1(k) == 10);
    CHECK(cellPoints(pd, k).size() == 11);
  }
}

TEST_CASE("vtkGrinRayTracer reads the scene file, and traces the scene's seeds without input",
          "[vtk][filters]") {
  const std::string fiberFile = std::string(GRIN_DATA_DIR) + "/scenes/fiber.json";
  const Scene scene = loadScene(fiberFile);
  vtkNew<vtkGrinRayTracer> tracer;
  tracer->SetSceneFileName(fiberFile.c_str());
  tracer->Update();
  vtkPolyData* pd = tracer->GetOutput();
  REQUIRE(pd->GetNumberOfLines() == vtkIdType(scene.seeds.size()));
  const auto paths = Tracer(scene.medium, scene.bounds, scene.settings).traceAll(scene.seeds);
  for (std::size_t k = 0; k < paths.size(); ++k)
    CHECK(norm(pointOf(pd, cellPoints(pd, vtkIdType(k)).back()) - paths[k].end.r) == 0.0);

  // A changed file is read again on the next update.
  const fs::path file = fs::temp_directory_path() / "grin_test_filters" / "scene.json";
  fs::create_directories(file.parent_path());
  std::ofstream(file) << fiberJSON(0.02, R"(, "max_propagation": 2)");
  tracer->SetSceneFileName(file.string().c_str());
  tracer->SetSourceData(seedPoints(kSeeds));
  tracer->Update();
  CHECK(pd->GetPointData()->GetArray("ArcLength")->GetTuple1(cellPoints(pd, 0).back()) == Approx(2.0).margin(kLanding));
  const auto firstTime = fs::last_write_time(file);
  std::ofstream(file) << fiberJSON(0.02, R"(, "max_propagation": 4)");
  fs::last_write_time(file, firstTime + std::chrono::seconds(5));  // a later time, surely
  tracer->Modified();
  tracer->Update();
  CHECK(pd->GetPointData()->GetArray("ArcLength")->GetTuple1(cellPoints(pd, 0).back()) == Approx(4.0).margin(kLanding));
}

TEST_CASE("a Wavelength array is read and checked", "[vtk][filters]") {
  auto seeds = seedPoints(kSeeds);
  vtkNew<vtkDoubleArray> wl;
  wl->SetName("Wavelength");
  for (double w : {450.0, 550.0, 650.0}) wl->InsertNextValue(w);
  seeds->GetPointData()->AddArray(wl);
  vtkNew<vtkGrinRayTracer> tracer;
  ErrorLog log(tracer);
  tracer->SetSourceData(seeds);
  tracer->SetSceneJSON(fiberJSON(0.02).c_str());
  tracer->SetMaximumPropagation(5);
  tracer->Update();
  CHECK(log.messages.empty());
  CHECK(tracer->GetOutput()->GetNumberOfLines() == 3);
  wl->SetValue(1, -1.0);
  wl->Modified();
  tracer->Update();
  CHECK(log.has("\"Wavelength\" holds -1"));
  CHECK(tracer->GetOutput()->GetNumberOfLines() == 0);
}

TEST_CASE("vtkGrinRayTracer reports errors and leaves an empty output", "[vtk][filters][errors]") {
  vtkNew<vtkGrinRayTracer> tracer;
  ErrorLog log(tracer);
  vtkPolyData* pd = tracer->GetOutput();

  SECTION("no scene") {
    tracer->SetSourceData(seedPoints(kSeeds));
    tracer->Update();
    CHECK(log.has("no scene"));
  }
  SECTION("a scene with a bad field names it") {
    tracer->SetSourceData(seedPoints(kSeeds));
    tracer->SetSceneFileName((std::string(GRIN_TEST_DATA_DIR) + "/bad_medium.json").c_str());
    tracer->Update();
    CHECK(log.has("bad_medium.json: /medium/n0: must be a number > 0"));
  }
  SECTION("a missing scene file") {
    tracer->SetSourceData(seedPoints(kSeeds));
    tracer->SetSceneFileName("/nonexistent/scene.json");
    tracer->Update();
    CHECK(log.has("/nonexistent/scene.json: cannot open"));
  }
  SECTION("no Direction array, then a 2-component one") {
    tracer->SetSceneJSON(fiberJSON().c_str());
    tracer->SetSourceData(seedPoints(kSeeds, false));
    tracer->Update();
    CHECK(log.has("no point array \"Direction\""));
    CHECK(pd->GetNumberOfPoints() == 0);
    auto seeds = seedPoints(kSeeds);
    seeds->GetPointData()->GetArray("Direction")->SetNumberOfComponents(2);
    tracer->SetSourceData(seeds);
    tracer->Update();
    CHECK(log.has("has 2 components, not 3"));
  }
  SECTION("a step the scene file would refuse names the parameter") {
    tracer->SetSceneJSON(fiberJSON(0.02).c_str());
    tracer->SetSourceData(seedPoints(kSeeds));
    tracer->SetInitialIntegrationStep(1e6);
    tracer->Update();
    std::string said;
    for (const auto& m : log.messages) said += m + "\n";
    INFO(said);
    CHECK(log.has("InitialIntegrationStep: a step of 1e+06 is longer than the diagonal"));
    tracer->SetInitialIntegrationStep(0);  // the scene's step again, for the recovery below
  }
  CHECK(pd->GetNumberOfPoints() == 0);
  CHECK(pd->GetNumberOfLines() == 0);

  // The same filter recovers once its input and scene are right.
  log.messages.clear();
  tracer->SetSceneJSON(fiberJSON(0.02).c_str());
  tracer->SetSourceData(seedPoints(kSeeds));
  tracer->SetMaximumPropagation(1);
  tracer->Update();
  CHECK(log.messages.empty());
  CHECK(pd->GetNumberOfLines() == 3);
}

TEST_CASE("a vtkLineSource + vtkArrayCalculator pipeline feeds the tracer", "[vtk][filters]") {
  vtkNew<vtkLineSource> line;
  line->SetPoint1(-0.4, 0, 0);
  line->SetPoint2(0.4, 0, 0);
  line->SetResolution(4);
  line->SetOutputPointsPrecision(vtkAlgorithm::DOUBLE_PRECISION);
  vtkNew<vtkArrayCalculator> calc;
  calc->SetInputConnection(line->GetOutputPort());
  calc->SetFunction("0.1*jHat + kHat");
  calc->SetResultArrayName("Direction");
  vtkNew<vtkGrinRayTracer> tracer;
  tracer->SetSourceConnection(calc->GetOutputPort());
  tracer->SetSceneJSON(fiberJSON().c_str());
  tracer->SetMaximumPropagation(pitch());
  tracer->Update();
  vtkPolyData* pd = tracer->GetOutput();
  REQUIRE(pd->GetNumberOfLines() == 5);
  for (vtkIdType k = 0; k < 5; ++k) {
    const Seed seed{{-0.4 + 0.2 * k, 0, 0}, {0, 0.1, 1}};
    CHECK(exactMiss(pd, k, seed) < 1e-9);
  }
}

TEST_CASE("vtkGrinVDBReader puts the index grid's voxels on image points in world space",
          "[vtk][vdb]") {
  // A 4 x 3 x 2 block of voxels at index (10..13, -5..-3, 7..8), voxel 0.5, translated (1, 2, 3)
  openvdb::initialize();
  auto grid = openvdb::FloatGrid::create(1.0f);
  grid->setName("n");
  auto xf = openvdb::math::Transform::createLinearTransform(0.5);
  xf->postTranslate(openvdb::Vec3d(1, 2, 3));
  grid->setTransform(xf);
  auto value = [](int i, int j, int k) { return 1.2f + 0.01f * float(i + 4 * j + 12 * k); };
  {
    auto acc = grid->getAccessor();
    for (int k = 0; k < 2; ++k)
      for (int j = 0; j < 3; ++j)
        for (int i = 0; i < 4; ++i) acc.setValue(openvdb::Coord(10 + i, -5 + j, 7 + k), value(i, j, k));
  }
  const fs::path file = fs::temp_directory_path() / "grin_test_filters" / "block.vdb";
  fs::create_directories(file.parent_path());
  writeVdbGrid(grid, file.string());

  vtkNew<vtkGrinVDBReader> reader;
  ErrorLog log(reader);
  reader->SetFileName(file.string().c_str());
  reader->UpdateInformation();
  int whole[6];
  reader->GetOutputInformation(0)->Get(vtkStreamingDemandDrivenPipeline::WHOLE_EXTENT(), whole);
  // The active box padded by 2 voxels on each side: 8 x 7 x 6 points
  CHECK(whole[1] - whole[0] == 7);
  CHECK(whole[3] - whole[2] == 6);
  CHECK(whole[5] - whole[4] == 5);
  reader->Update();
  vtkImageData* img = reader->GetOutput();
  CHECK(log.messages.empty());
  REQUIRE(img->GetNumberOfPoints() == 8 * 7 * 6);
  double sp[3], org[3];
  img->GetSpacing(sp);
  img->GetOrigin(org);
  CHECK(sp[0] == 0.5);
  CHECK(sp[1] == 0.5);
  CHECK(sp[2] == 0.5);
  // origin: the world position of index (10 - 2, -5 - 2, 7 - 2) = (1 + 4, 2 - 3.5, 3 + 2.5)
  double first[3];
  img->GetPoint(0, first);
  CHECK(first[0] == 5.0);
  CHECK(first[1] == -1.5);
  CHECK(first[2] == 5.5);
  auto* n = img->GetPointData()->GetArray("n");
  REQUIRE(n);
  for (int k = 0; k < 2; ++k)
    for (int j = 0; j < 3; ++j)
      for (int i = 0; i < 4; ++i) {
        double world[3] = {1 + 0.5 * (10 + i), 2 + 0.5 * (-5 + j), 3 + 0.5 * (7 + k)};
        const vtkIdType id = img->FindPoint(world);
        REQUIRE(id >= 0);
        double p[3];
        img->GetPoint(id, p);
        CHECK(std::hypot(p[0] - world[0], p[1] - world[1], p[2] - world[2]) < 1e-12);
        CHECK(n->GetTuple1(id) == value(i, j, k));
      }
  CHECK(n->GetTuple1(0) == 1.0);  // padding: the background

  SECTION("a grid that is not there, a file that is not there") {
    reader->SetGridName("rho");
    reader->Update();
    CHECK(log.has("rho"));
    CHECK(reader->GetOutput()->GetNumberOfPoints() == 0);
    log.messages.clear();
    reader->SetGridName("n");
    reader->SetFileName("/nonexistent/grid.vdb");
    reader->Update();
    CHECK(log.has("/nonexistent/grid.vdb"));
    CHECK(reader->GetOutput()->GetNumberOfPoints() == 0);
  }
}

// Run by the ctest test example.pipeline_output on the file the example program wrote
// (apps/example_pipeline.cpp: RAYS seeds from (-0.4,0,0) to (0.4,0,0), Direction (0,0.1,1),
// data/scenes/fiber.json, Sharma at the scene's step 0.02). Hidden: it needs that file.
TEST_CASE("the example pipeline's VTP holds the exact parabolic rays", "[.example]") {
  const char* file = std::getenv("GRIN_EXAMPLE_VTP");
  const char* raysText = std::getenv("GRIN_EXAMPLE_RAYS");
  REQUIRE(file);
  REQUIRE(raysText);
  const int rays = std::atoi(raysText);
  const Scene scene = loadScene(std::string(GRIN_DATA_DIR) + "/scenes/fiber.json");
  vtkNew<vtkXMLPolyDataReader> reader;
  reader->SetFileName(file);
  reader->Update();
  vtkPolyData* pd = reader->GetOutput();
  REQUIRE(pd->GetNumberOfLines() == rays);
  for (const char* name : {"RefractiveIndex", "OpticalPathLength", "ArcLength", "RayParameter", "Direction"})
    REQUIRE(pd->GetPointData()->GetArray(name));
  for (const char* name : {"SeedIds", "ReasonForTermination", "NumberOfSteps"})
    REQUIRE(pd->GetCellData()->GetArray(name));
  // fiber.json's medium: n0 1.5, g 0.512076 about the z axis.
  const double n0 = 1.5, g = 0.512076;
  for (vtkIdType k = 0; k < rays; ++k) {
    const Seed seed{{-0.4 + 0.8 * k / (rays - 1), 0, 0}, {0, 0.1, 1}};
    const auto ids = cellPoints(pd, k);
    CHECK(norm(pointOf(pd, ids.front()) - seed.origin) < 1e-15);
    const double t = pd->GetPointData()->GetArray("RayParameter")->GetTuple1(ids.back());
    RayState s0;
    s0.r = seed.origin;
    s0.T = normalize(seed.direction) * scene.medium->index(seed.origin);
    const RayState ex = exact::parabolic(n0, g, s0, t);
    const double miss = norm(pointOf(pd, ids.back()) - ex.r);
    INFO("ray " << k << " ends " << miss << " from the exact ray");
    // Sharma, 4th order, step 0.02 over 12.5 mm: well inside 1e-7.
    CHECK(miss < 1e-7);
    // Every ray leaves through the far face of the box (z = 12.5) or a side.
    CHECK(pd->GetCellData()->GetArray("ReasonForTermination")->GetTuple1(k) == int(Termination::LeftBox));
  }
}

TEST_CASE("vtkGrinRayTracer reports progress from the pipeline's thread and honours an abort",
          "[vtk][filters][progress]") {
  // 640 seeds: traced in chunks, a ProgressEvent after each, rising to 1; the paths equal
  // grin::Tracer's whatever the chunking. An observer that aborts after the first event
  // leaves an empty output.
  std::vector<Seed> seeds;
  for (int i = 0; i < 640; ++i)
    seeds.push_back({{0.001 * (i % 40) - 0.02, 0.001 * (i / 40), 0}, {0.02, 0.01 * (i % 7), 1}});
  const std::string json = fiberJSON(0.05, R"(, "max_propagation": 3)");
  const Scene scene = parseScene(json);
  const auto expected = Tracer(scene.world(), scene.bounds, scene.settings).traceAll(seeds);

  struct Seen {
    std::vector<double> values;
    std::thread::id thread;
    bool otherThread = false;
    bool abortAfterFirst = false;
  } seen;
  seen.thread = std::this_thread::get_id();
  vtkNew<vtkCallbackCommand> observer;
  observer->SetClientData(&seen);
  observer->SetCallback([](vtkObject* caller, unsigned long, void* client, void* data) {
    auto* s = static_cast<Seen*>(client);
    s->values.push_back(*static_cast<double*>(data));
    if (std::this_thread::get_id() != s->thread) s->otherThread = true;
    if (s->abortAfterFirst && s->values.size() == 2) static_cast<vtkAlgorithm*>(caller)->SetAbortExecute(1);
  });

  vtkNew<vtkGrinRayTracer> tracer;
  tracer->SetSceneJSON(json.c_str());
  tracer->SetSourceData(seedPoints(seeds));
  tracer->AddObserver(vtkCommand::ProgressEvent, observer);
  tracer->Update();
  vtkPolyData* pd = tracer->GetOutput();
  REQUIRE(pd->GetNumberOfLines() == vtkIdType(seeds.size()));
  CHECK_FALSE(seen.otherThread);
  REQUIRE(seen.values.size() >= 5);
  CHECK(seen.values.front() == 0.0);
  CHECK(seen.values.back() == 1.0);
  CHECK(std::is_sorted(seen.values.begin(), seen.values.end()));
  for (std::size_t k = 0; k < seeds.size(); ++k)
    CHECK(norm(pointOf(pd, cellPoints(pd, vtkIdType(k)).back()) - expected[k].end.r) == 0.0);

  seen.values.clear();
  seen.abortAfterFirst = true;
  tracer->Modified();
  tracer->Update();
  CHECK(tracer->GetOutput()->GetNumberOfLines() == 0);
  CHECK(seen.values.size() == 2);  // 0, then the first chunk; no more after the abort
}

namespace {
// A point source of 1 W, isotropic, 1 m below a receiving plane; the grid is tilted in the plane
// (u along (1, 1, 0)/sqrt 2) so that the direction matrix matters.
std::string receiverJSON(const std::string& name = "screen") {
  return R"({"units": "m", "bounds": {"min": [-3, -3, -3], "max": [3, 3, 3]},
    "medium": {"type": "homogeneous", "n": 1},
    "objects": [{"name": "plane", "shape": {"type": "plane", "point": [0, 0, 1], "normal": [0, 0, 1]},
                 "surface": "receiver"}],
    "sources": [{"type": "point", "position": [0, 0, 0], "power": 1}],
    "receivers": [{"name": ")" + name + R"(", "object": "plane", "u": [0.70710678118654752, 0.70710678118654752, 0],
                   "size": [2, 1], "pixels": [16, 8]}], "seed": 7})";
}
}  // namespace

TEST_CASE("vtkGrinReceiver: irradiance on the receiver's grid, inverse-square law, budget, seed",
          "[vtk][filters][receiver]") {
  vtkNew<vtkGrinReceiver> rec;
  rec->SetSceneJSON(receiverJSON().c_str());
  rec->SetNumberOfPhotons(200000);
  rec->UpdateInformation();
  int extent[6];
  rec->GetOutputInformation(0)->Get(vtkStreamingDemandDrivenPipeline::WHOLE_EXTENT(), extent);
  CHECK(extent[1] == 15);
  CHECK(extent[3] == 7);
  rec->Update();
  vtkImageData* img = rec->GetOutput();
  REQUIRE(img->GetNumberOfPoints() == 16 * 8);
  double spacing[3];
  img->GetSpacing(spacing);
  CHECK(spacing[0] == Approx(2.0 / 16));
  CHECK(spacing[1] == Approx(1.0 / 8));
  vtkDataArray* E = img->GetPointData()->GetArray("Irradiance");
  vtkDataArray* sigma = img->GetPointData()->GetArray("PhotonNoise");
  REQUIRE(E);
  REQUIRE(sigma);
  REQUIRE(img->GetPointData()->GetArray("Illuminance"));
  // Every point sits on the plane z = 1, in the tilted grid, and its irradiance is the inverse-
  // square and cosine law I cos(theta) / r^2 = (1 / 4 pi) / r^3 within photon noise.
  double chi2 = 0;
  for (vtkIdType i = 0; i < img->GetNumberOfPoints(); ++i) {
    double p[3];
    img->GetPoint(i, p);  // applies the direction matrix
    CHECK(p[2] == Approx(1.0).margin(1e-12));
    const double r = std::sqrt(p[0] * p[0] + p[1] * p[1] + 1.0);
    const double exact = 1.0 / (4 * kPi * r * r * r);
    const double z = (E->GetTuple1(i) - exact) / sigma->GetTuple1(i);
    chi2 += z * z;
  }
  // Pixel-centre value against the pixel average: curvature of 1/r^3 over a pixel is < 1 % here.
  CHECK(chi2 / img->GetNumberOfPoints() < 1.6);
  // The four corners of the grid: centre +- 1 along u, +- 0.5 along v (pixel centres inset).
  double p0[3];
  img->GetPoint(0, p0);
  const double s2 = std::sqrt(0.5);
  const double ux = -(1 - 1.0 / 16), vy = -(0.5 - 0.5 / 8);
  CHECK(p0[0] == Approx(ux * s2 - vy * s2).margin(1e-12));
  CHECK(p0[1] == Approx(ux * s2 + vy * s2).margin(1e-12));
  // Energy: the plane, clipped to the box (a 6 x 6 square at distance 1), takes the fraction
  // 4 atan(a^2 / (d sqrt(2 a^2 + d^2))) / (4 pi) of the light (a = 3, d = 1); the budget closes.
  const double f = std::atan(9 / std::sqrt(19.0)) / kPi;
  CHECK(rec->GetEmittedPower() == Approx(1.0));
  CHECK(rec->GetReceivedPower() == Approx(f).margin(4 * std::sqrt(f * (1 - f) / 200000)));
  CHECK(std::fabs(rec->GetEnergyImbalance()) < 1e-12);

  // Same seed, same image, whatever the thread count; another seed, another image.
  std::vector<double> first(img->GetNumberOfPoints());
  for (vtkIdType i = 0; i < img->GetNumberOfPoints(); ++i) first[i] = E->GetTuple1(i);
  rec->SetNumberOfThreads(1);
  rec->Update();
  bool same = true;
  for (vtkIdType i = 0; i < img->GetNumberOfPoints(); ++i)
    same = same && rec->GetOutput()->GetPointData()->GetArray("Irradiance")->GetTuple1(i) == first[i];
  CHECK(same);
  rec->SetSeed(8);
  rec->Update();
  same = true;
  for (vtkIdType i = 0; i < img->GetNumberOfPoints(); ++i)
    same = same && rec->GetOutput()->GetPointData()->GetArray("Irradiance")->GetTuple1(i) == first[i];
  CHECK_FALSE(same);
}

TEST_CASE("vtkGrinReceiver reports errors and aborts with an empty output", "[vtk][filters][receiver]") {
  std::string message;
  vtkNew<vtkCallbackCommand> onError;
  onError->SetClientData(&message);
  onError->SetCallback([](vtkObject*, unsigned long, void* client, void* data) {
    *static_cast<std::string*>(client) = static_cast<const char*>(data);
  });
  vtkNew<vtkGrinReceiver> rec;
  rec->AddObserver(vtkCommand::ErrorEvent, onError);
  rec->SetSceneJSON(receiverJSON().c_str());
  rec->SetReceiverName("elsewhere");
  rec->Update();
  CHECK(message.find("no receiver named 'elsewhere'") != std::string::npos);
  CHECK(message.find("screen") != std::string::npos);
  CHECK(rec->GetOutput()->GetNumberOfPoints() == 0);

  message.clear();
  rec->SetReceiverName("");
  rec->SetSceneJSON(fiberJSON().c_str());  // no sources, no receivers
  rec->Update();
  CHECK(message.find("no receiver") != std::string::npos);

  // An abort from a progress observer: the run stops, the output is empty.
  rec->SetSceneJSON(receiverJSON().c_str());
  rec->SetNumberOfPhotons(2000000);
  vtkNew<vtkCallbackCommand> onProgress;
  onProgress->SetCallback([](vtkObject* caller, unsigned long, void*, void* data) {
    if (*static_cast<double*>(data) > 0) static_cast<vtkAlgorithm*>(caller)->SetAbortExecute(1);
  });
  rec->AddObserver(vtkCommand::ProgressEvent, onProgress);
  rec->Update();
  CHECK(rec->GetOutput()->GetNumberOfPoints() == 0);
}
