// grin convert: analytic medium -> .vdb, .vti density -> .vdb index (Gladstone-Dale),
// .vdb index -> .vti (for ParaView).
#include "convert.h"
#include "checks.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "grin/error.h"
#include "grin/file.h"
#include "grin/media/dense.h"
#include "grin/media/gas.h"
#include "grin/media/stored_gradient.h"
#include "grin/media/vdb.h"
#include "grin/media/voxelize.h"
#include "grin/scene.h"
#include "grin_vtk/volume.h"

namespace fs = std::filesystem;

namespace grin::apps {

CLI::App* addConvert(CLI::App& app, ConvertOptions& o) {
  CLI::App* c = app.add_subcommand(
      "convert",
      "convert media: scene.json -> .vdb (voxelize its analytic medium), density .vti -> index "
      ".vdb (n = 1 + K rho), index .vdb -> .vti");
  c->add_option("input", o.input, "scene .json, .vti or .vdb")->required();
  c->add_option("-o,--output", o.output, "output .vdb or .vti")->required();
  c->add_option("--voxel-size", o.voxelSize,
                "json -> vdb: voxel size (scene units): one for cubic voxels, or three, dx dy dz (or "
                "dx,dy,dz), for box voxels")
      ->expected(1, 3)
      ->delimiter(',')
      ->check(kFinitePositive);
  c->add_option("--region", o.region, "json -> vdb: x0 y0 z0 x1 y1 z1 (default: the scene's bounds)")->expected(6);
  c->add_option("--background", o.background, "index outside the grid (default: n at the region's first corner / the image's first point)")->check(kFinitePositive);
  c->add_option("--tolerance", o.tolerance, "|n - background| at most this is not stored")->check(kFiniteNonNegative);
  c->add_option("--relative-tolerance", o.relativeTolerance,
                "nor |n - background| at most this times its largest value (the step pruning leaves "
                "stays this small beside the field; default 1e-4)")->check(kFiniteNonNegative);
  c->add_option("--edge", o.edge,
                "vti -> vdb: what interpolation reads beyond the image's faces: linear (the last two "
                "values continued), clamp (the edge value) or background (docs/vdb.md)")
      ->check(CLI::IsMember({"linear", "clamp", "background"}));
  c->add_option("--min-index", o.minIndex, "json -> vdb: clamp n below (a fiber's cladding)")->check(kFiniteNonNegative);
  auto* k = c->add_option("-K,--gladstone-dale", o.K, "vti -> vdb: Gladstone-Dale constant K, n = 1 + K rho")
                ->check(kFinitePositive);
  c->add_option("--wavelength", o.wavelength,
                "vti -> vdb: instead of -K, dry air's K at this vacuum wavelength in nm (200 .. 2000; "
                "Edlen's standard air, as grin schlieren takes it at the beam's wavelength)")
      ->check(kFinitePositive)
      ->excludes(k);
  c->add_option("--array", o.array, "vti -> vdb: the density point array");
  c->add_option("--grid", o.grid, "grid name (written, or read from a .vdb)");
  c->add_option("--reference", o.reference,
                 "store n - R in the grid (weak fields keep float's digits): background | none | R "
                 "(default: background for .vti, none for .json)");
  c->add_option("--gradient", o.gradient,
                 "-> vdb: also store grad n beside n, as the Vec3 grid \"grad_n\", by this stencil "
                 "(central2 | central4; read with a scene's \"gradient\": \"stored\")");
  c->add_flag("--overwrite", o.overwrite, "replace an existing output");
  c->add_flag("-q,--quiet", o.quiet, "print nothing but errors");
  addMaxMemoryOption(c, o.maxMemoryGB);
  return c;
}

namespace {

void report(const ConvertOptions& o, const openvdb::FloatGrid& g, double secs) {
  if (o.quiet) return;
  const double ref = referenceIndex(g);
  const openvdb::Vec3d h = gridSpacing(g.transform());
  std::printf("wrote      %s: grid \"%s\", voxel ", o.output.c_str(), g.getName().c_str());
  if (h[1] == h[0] && h[2] == h[0]) std::printf("%.6g", h[0]);
  else std::printf("%.6g x %.6g x %.6g", h[0], h[1], h[2]);
  std::printf(", background %.9g", ref + double(g.background()));
  if (ref != 0) std::printf(", stored as n - %.9g", ref);
  std::printf("\n");
  std::printf("active     %llu voxels, %llu leaves, %llu tiles, %.3f MB, %.3f s\n",
              (unsigned long long)g.activeVoxelCount(), (unsigned long long)g.tree().leafCount(),
              (unsigned long long)g.tree().activeTileCount(), g.memUsage() / 1048576.0, secs);
}

/// The index grid, and grad n beside it when --gradient asks.
void writeIndex(const ConvertOptions& o, const openvdb::FloatGrid::Ptr& g) {
  if (o.gradient.empty()) {
    writeVdbGrid(g, o.output);
    return;
  }
  GradientStencil st;
  if (!parseGradientStencil(o.gradient, st))
    throw Error("--gradient: unknown stencil \"" + o.gradient + "\" (known: central2, central4)");
  auto grad = gradientGrid(*g, st);
  grad->insertMeta("grin_gradient_stencil", openvdb::StringMetadata(gradientStencilName(st)));
  writeVdbGrids({g, grad}, o.output);
  if (!o.quiet)
    std::printf("gradient   grid \"%s\" (%s), %llu active voxels, %.3f MB\n", kGradientGridName,
                gradientStencilName(st), (unsigned long long)grad->activeVoxelCount(),
                grad->memUsage() / 1048576.0);
}

/// --reference: NaN for "background", 0 for "none", else the number; `dflt` when not given.
double referenceOption(const std::string& s, double dflt) {
  if (s.empty()) return dflt;
  if (s == "background") return NAN;
  if (s == "none") return 0;
  try {
    std::size_t used = 0;
    const double v = std::stod(s, &used);
    if (used == s.size() && std::isfinite(v) && v >= 0) return v;
  } catch (const std::exception&) {
  }
  throw Error("--reference: must be background, none or a number >= 0, got \"" + s + "\"");
}

std::string ext(const std::string& p) {
  std::string e = fs::path(p).extension().string();
  for (char& ch : e) ch = char(std::tolower(static_cast<unsigned char>(ch)));
  return e;
}

}  // namespace

int runConvert(const ConvertOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  auto secs = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  const std::string in = ext(o.input), out = ext(o.output);
  if (in == ".json" && out != ".vdb") throw Error(o.output + ": a scene converts to a .vdb");
  if (in == ".vti" && out != ".vdb") throw Error(o.output + ": a .vti converts to a .vdb");
  if (in == ".vdb" && out != ".vti") throw Error(o.output + ": a .vdb converts to a .vti");
  // A FIFO would block the reader, /dev/zero feed it without end; a folder is not "missing".
  requireRegularFile(o.input, in == ".json" ? "a scene file" : in == ".vti" ? "a .vti image" : "a .vdb file");
  OutputSet outputs(o.overwrite);
  outputs.addInput(o.input);
  outputs.add(o.output);
  outputs.check();
  if (in == ".json") {
    if (out != ".vdb") throw Error(o.output + ": a scene converts to a .vdb");
    if (!std::isnan(o.wavelength))
      throw Error("--wavelength: sets the Gladstone-Dale K of a density .vti; a scene's medium has its own index");
    if (o.voxelSize.empty()) throw Error("--voxel-size: required to voxelize " + o.input);
    if (o.voxelSize.size() != 1 && o.voxelSize.size() != 3)
      throw Error("--voxel-size: one size (cubic voxels) or three, dx dy dz (box voxels), got " +
                  std::to_string(o.voxelSize.size()));
    const std::vector<double>& vs = o.voxelSize;
    const Vec3 h = vs.size() == 3 ? Vec3(vs[0], vs[1], vs[2]) : Vec3(vs[0], vs[0], vs[0]);
    const Scene scene = loadScene(o.input);
    // Only the ambient medium is voxelized: a homogeneous one gives a grid of one value.
    if (isHomogeneous(*scene.medium)) {
      char n[32];
      std::snprintf(n, sizeof n, "%.9g", scene.medium->index(scene.bounds.lo));
      throw Error(o.input + ": /medium: the ambient medium \"" + scene.mediumNames[scene.ambient] +
                  "\" is homogeneous (n = " + n + "): its grid would hold one value; grin convert "
                  "voxelizes the ambient medium only, not the media inside objects");
    }
    if (scene.media.size() > 1) {
      std::string others;
      for (std::size_t i = 0; i < scene.media.size(); ++i)
        if (int(i) != scene.ambient) others += (others.empty() ? "\"" : ", \"") + scene.mediumNames[i] + "\"";
      std::fprintf(stderr, "warning: %s: only the ambient medium \"%s\" is voxelized, not the scene's other media (%s)\n",
                   o.input.c_str(), scene.mediumNames[scene.ambient].c_str(), others.c_str());
    }
    for (const auto& f : scene.inputFiles) outputs.addInput(f);
    outputs.check();
    VoxelizeOptions v;
    v.voxelSize = h.x;
    if (vs.size() == 3) v.voxelSizes = h;
    v.tolerance = o.tolerance;
    v.minIndex = o.minIndex;
    v.gridName = o.grid;
    v.region = scene.bounds;
    v.reference = referenceOption(o.reference, 0.0);
    v.relativeTolerance = o.relativeTolerance;
    // The scene's box holds the medium's own values up to its faces: the tricubic stencil reads
    // two voxels beyond them.
    v.margin = 2;
    std::string warning;
    v.warning = &warning;
    if (!o.region.empty()) {
      v.region.lo = Vec3(o.region[0], o.region[1], o.region[2]);
      v.region.hi = Vec3(o.region[3], o.region[4], o.region[5]);
      for (int a = 0; a < 3; ++a)
        if (!(v.region.hi[a] > v.region.lo[a])) throw Error("--region: max must exceed min on every axis");
    }
    // Voxels of the region (leaves of 4-byte floats where n varies; at most all of them).
    double voxels = 1;
    for (int a = 0; a < 3; ++a) voxels *= std::ceil((v.region.hi[a] - v.region.lo[a]) / h[a]) + 1 + 2 * v.margin;
    char what[64];
    std::snprintf(what, sizeof what, "a grid of up to %.3g voxels", voxels);
    checkMemory(o.input, {{"--voxel-size", voxels * 4.5, what}}, o.maxMemoryGB);
    const double n0 = scene.medium->index(v.region.lo);
    if (!(o.minIndex < 1e30)) {
      char got[32];
      std::snprintf(got, sizeof got, "%g", o.minIndex);
      throw Error(std::string("--min-index: must be below 1e30 (a grid stores float indices), got ") + got);
    }
    v.background = o.background > 0 ? o.background : std::fmax(n0, o.minIndex);
    if (!(v.background < 1e30)) throw Error("--background: must be below 1e30 (a grid stores float indices)");
    if (!(v.background > 0)) throw Error(o.input + ": no valid index at the region's corner; give --background");
    auto g = voxelize(*scene.medium, v);
    if (!warning.empty()) std::fprintf(stderr, "warning: %s: %s\n", o.input.c_str(), warning.c_str());
    writeIndex(o, g);
    outputs.commit();
    report(o, *g, secs());
    return 0;
  }
  if (in == ".vti") {
    if (out != ".vdb") throw Error(o.output + ": a .vti converts to a .vdb");
    double K = o.K;
    if (!std::isnan(o.wavelength)) {
      if (!(o.wavelength >= 200 && o.wavelength <= 2000)) {
        char got[32];
        std::snprintf(got, sizeof got, "%g", o.wavelength);
        throw Error(std::string("--wavelength: dry air's K is known from 200 to 2000 nm (Edlen's formula), got ") + got);
      }
      K = airGladstoneDale(o.wavelength);
    }
    if (!std::isfinite(K))
      throw Error("-K: the Gladstone-Dale constant is required to convert " + o.input +
                  " (or --wavelength NM: dry air's K at that wavelength)");
    if (!(K > 0))
      throw Error("-K: the Gladstone-Dale constant must be > 0 (n = 1 + K rho), got " + std::to_string(K));
    vtk::VtiToIndexOptions v;
    v.array = o.array;
    v.K = K;
    v.background = o.background;
    v.tolerance = o.tolerance;
    v.relativeTolerance = o.relativeTolerance;
    if (!parseGridEdge(o.edge, v.edge)) throw Error("--edge: unknown \"" + o.edge + "\" (known: linear, clamp, background)");
    std::string warning;
    v.warning = &warning;
    v.gridName = o.grid;
    const double r = referenceOption(o.reference, NAN);
    v.reference = std::isnan(r) ? -1.0 : r;
    auto g = vtk::vtiToIndexGrid(o.input, v);
    if (!warning.empty()) std::fprintf(stderr, "warning: %s\n", warning.c_str());
    writeIndex(o, g);
    outputs.commit();
    report(o, *g, secs());
    if (!o.quiet && !std::isnan(o.wavelength))
      std::printf("K          %.6g m^3/kg: dry air at %g nm\n", K, o.wavelength);
    return 0;
  }
  if (in == ".vdb") {
    if (out != ".vti") throw Error(o.output + ": a .vdb converts to a .vti");
    auto g = readVdbGrid(o.input, o.grid);
    vtk::indexGridToVti(*g, o.output);
    outputs.commit();
    if (!o.quiet)
      std::printf("wrote      %s: point array \"n\" over the active box of grid \"%s\" (%.3f s)\n",
                  o.output.c_str(), o.grid.c_str(), secs());
    return 0;
  }
  throw Error(o.input + ": unknown input kind (expected .json, .vti or .vdb)");
}

}  // namespace grin::apps
