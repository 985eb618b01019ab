// `grin trace` over several processes (docs/mpi.md): each traces a contiguous range of the
// seeds, the paths travel to rank 0 (packed), which writes them as one VTP or as a parallel VTP
// (.pvtp, ParaView's convention: one piece file per process in a folder beside it,
// NAME/NAME_k.vtp, as ParaView 5.11's writer makes them).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "grin/tracer.h"
#include "grin_vtk/paths.h"

namespace grin::apps {

/// The seeds [first, last) of process `rank` of `ranks` among `seeds`: contiguous, in order.
void seedRange(std::size_t seeds, int rank, int ranks, std::size_t& first, std::size_t& last);

/// Paths as bytes and back (appending to `out`, in order); the processes run the same build.
std::string packPaths(const std::vector<RayPath>& paths);
void unpackPaths(const std::string& bytes, std::vector<RayPath>& out);

/// The piece files of NAME.pvtp: NAME/NAME_0.vtp ... beside it.
std::vector<std::string> pieceFiles(const std::string& pvtp, int pieces);

/// Writes `pvtp` (the summary file naming the pieces, with the arrays of pathsToPolyData) and
/// every piece k from paths [offsets[k], offsets[k + 1]) (written atomically, as all outputs),
/// compressed as asked.
void writePiecedPaths(const std::vector<RayPath>& paths, const std::vector<std::size_t>& offsets,
                      const std::string& pvtp, vtk::Compression compression = vtk::Compression::LZ4);

}  // namespace grin::apps
