/// @file paths.h
/// @brief Ray paths as vtkPolyData: one polyline per seed, in seed order.
///
/// Point arrays: RefractiveIndex, OpticalPathLength, ArcLength, RayParameter (the t of
/// docs/method.md), Direction (unit, 3 components), SurfaceEvent (grin::SurfaceEvent: 0 none,
/// 1 refracted, 2 reflected, 3 total internal reflection, 4 mirror, 5 absorbed, 6 diffuse,
/// 7 received; a surface point is recorded on arrival with its event, then again on departure
/// with the new direction and index). Cell arrays: SeedIds, ReasonForTermination
/// (vtkStreamTracer's numbering where it applies), NumberOfSteps.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <vtkPolyData.h>
#include <vtkSmartPointer.h>

#include "grin/tracer.h"

namespace grin::vtk {

/// `firstSeed`: the SeedIds of paths[0] (a piece of a run split over processes).
vtkSmartPointer<vtkPolyData> pathsToPolyData(const std::vector<RayPath>& paths, std::int64_t firstSeed = 0);

/// How the XML writer compresses the arrays of a VTP file. Every VTK reader since 8.1 (ParaView
/// 5.5) reads all three. The points and arrays are doubles, which compress poorly: on 20 000
/// recorded fiber rays zlib made 57% of the raw size, LZ4 73%, and the whole `grin trace` run
/// took 27 s of user CPU with zlib against 2.2 s with LZ4 (docs/benchmarks.md, "Writing the
/// paths").
enum class Compression { LZ4, ZLib, None };

/// "lz4", "zlib" or "none"; false for anything else.
bool parseCompression(const std::string& name, Compression& out);

/// Writes `data` with VTK's XML writer (appended raw binary, compressed as asked) to `path`
/// through a temporary file in the same folder, renamed into place only when complete. Throws
/// grin::Error. `progress(fraction)`, if given, is called as the writer goes.
void writePolyData(vtkPolyData* data, const std::string& path, Compression compression = Compression::LZ4,
                   const std::function<void(double)>& progress = {});

}  // namespace grin::vtk
