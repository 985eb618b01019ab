// The smallest complete VTK pipeline around grin, top to bottom:
//
//   vtkLineSource        N seed points across the fiber's entrance face, (-0.4,0,0)..(0.4,0,0)
//   vtkArrayCalculator   gives every point the vector array "Direction" = (0, 0.1, 1)
//   vtkGrinRayTracer     traces a curved ray from every point through the scene's medium
//   vtkXMLPolyDataWriter writes the polylines with their arrays (open it in ParaView)
//
// Usage: grin_example_pipeline SCENE.json OUT.vtp [RAYS]     (RAYS: 9 unless given)
// e.g.   build/bin/grin_example_pipeline data/scenes/fiber.json out/example.vtp
#include <vtkArrayCalculator.h>
#include <vtkCallbackCommand.h>
#include <vtkCommand.h>
#include <vtkCellData.h>
#include <vtkDataArray.h>
#include <vtkLineSource.h>
#include <vtkNew.h>
#include <vtkPolyData.h>
#include <vtkXMLPolyDataWriter.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "grin_vtk/vtkGrinRayTracer.h"

int main(int argc, char** argv) {
  if (argc < 3 || argc > 4) {
    std::fprintf(stderr, "usage: %s SCENE.json OUT.vtp [RAYS]\n", argv[0]);
    return 2;
  }
  const int rays = argc == 4 ? std::atoi(argv[3]) : 9;
  if (rays < 2) {
    std::fprintf(stderr, "%s: RAYS must be a number >= 2\n", argv[0]);
    return 2;
  }

  // Seeds: points on a line across the entrance face (z = 0) of the fiber
  vtkNew<vtkLineSource> line;
  line->SetPoint1(-0.4, 0, 0);
  line->SetPoint2(0.4, 0, 0);
  line->SetResolution(rays - 1);
  line->SetOutputPointsPrecision(vtkAlgorithm::DOUBLE_PRECISION);  // float would move seeds ~1e-8

  // Initial directions: a constant vector, slightly tilted out of the x-z plane (skew rays)
  vtkNew<vtkArrayCalculator> direction;
  direction->SetInputConnection(line->GetOutputPort());
  direction->SetAttributeTypeToPointData();
  direction->SetFunction("0.1*jHat + kHat");
  direction->SetResultArrayName("Direction");

  // Tracer: medium, box and integrator settings from the scene file
  vtkNew<vtkGrinRayTracer> tracer;
  tracer->SetSourceConnection(direction->GetOutputPort());
  tracer->SetSceneFileName(argv[1]);
  tracer->SetIntegratorTypeToSharma();
  // The tracer reports a bad scene or input as an ErrorEvent: count them and print them.
  int errors = 0;
  vtkNew<vtkCallbackCommand> onError;
  onError->SetClientData(&errors);
  onError->SetCallback([](vtkObject*, unsigned long, void* count, void* message) {
    ++*static_cast<int*>(count);
    std::fprintf(stderr, "grin_example_pipeline: %s\n", static_cast<const char*>(message));
  });
  tracer->AddObserver(vtkCommand::ErrorEvent, onError);

  // Writer: one polyline per seed with RefractiveIndex, OpticalPathLength, ArcLength, ...
  vtkNew<vtkXMLPolyDataWriter> writer;
  writer->SetInputConnection(tracer->GetOutputPort());
  writer->SetFileName(argv[2]);
  if (writer->Write() != 1 || errors > 0) {
    std::fprintf(stderr, "%s: the pipeline failed\n", argv[0]);
    return 1;
  }

  vtkPolyData* paths = tracer->GetOutput();
  std::printf("%lld rays, %lld points -> %s\n", static_cast<long long>(paths->GetNumberOfLines()),
              static_cast<long long>(paths->GetNumberOfPoints()), argv[2]);
  return 0;
}
