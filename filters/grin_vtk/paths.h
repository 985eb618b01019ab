/// @file paths.h
/// @brief Ray paths as vtkPolyData: one polyline per seed, in seed order.
///
/// Point arrays: RefractiveIndex, OpticalPathLength, ArcLength, RayParameter (the t of
/// METHOD.md), Direction (unit, 3 components), SurfaceEvent (grin::SurfaceEvent: 0 none,
/// 1 refracted, 2 reflected, 3 total internal reflection, 4 mirror, 5 absorbed, 6 diffuse,
/// 7 received; a surface point is recorded on arrival with its event, then again on departure
/// with the new direction and index). Cell arrays: SeedIds, ReasonForTermination
/// (vtkStreamTracer's numbering where it applies), NumberOfSteps.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <vtkPolyData.h>
#include <vtkSmartPointer.h>

#include "grin/tracer.h"

namespace grin::vtk {

/// `firstSeed`: the SeedIds of paths[0] (a piece of a run split over processes).
vtkSmartPointer<vtkPolyData> pathsToPolyData(const std::vector<RayPath>& paths, std::int64_t firstSeed = 0);

/// Writes `data` with VTK's XML writer (binary, zlib) to `path` through a temporary file in the
/// same folder, renamed into place only when complete. Throws grin::Error.
void writePolyData(vtkPolyData* data, const std::string& path);

}  // namespace grin::vtk
