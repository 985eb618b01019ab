#include "grin_vtk/flow_images.h"

#include <nlohmann/json.hpp>
#include <vtkDoubleArray.h>
#include <vtkPNGReader.h>
#include <png.h>
#include <vtkFloatArray.h>
#include <vtkPointData.h>
#include <vtkUnsignedCharArray.h>
#include <vtkXMLImageDataWriter.h>

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>
#include <mutex>

#include "grin/error.h"
#include "grin/flow/flow_grid.h"
#include "grin/file.h"
#include "grin/io/exr.h"
#include "grin_vtk/image.h"
#include "grin_vtk/receiver.h"

namespace grin::vtk {
namespace {

using json = nlohmann::json;

void writeVti(vtkImageData* data, const std::string& path) {
  writeAtomically(path, "the VTI file", [&](const std::string& tmp) {
    auto w = vtkSmartPointer<vtkXMLImageDataWriter>::New();
    w->SetFileName(tmp.c_str());
    w->SetInputData(data);
    // Raw appended binary with LZ4 rather than VTK's default zlib with base64: less CPU to write
    // and to read for a file a little larger (docs/flow-imaging.md).
    w->SetDataModeToAppended();
    w->EncodeAppendedDataOff();
    w->SetCompressorTypeToLZ4();
    return w->Write() == 1;
  });
}

/// Row iy = 0 (bottom) becomes the EXR's last row.
ExrChannel channel(const std::string& name, const std::vector<double>& v, int nx, int ny) {
  ExrChannel c{name, std::vector<float>(v.size())};
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix)
      c.pixels[std::size_t(ny - 1 - iy) * nx + ix] = float(v[std::size_t(iy) * nx + ix]);
  return c;
}

/// Finite range of v; symmetric about 0 when `symmetric`.
std::pair<double, double> range(const std::vector<double>& v, bool symmetric) {
  double lo = INFINITY, hi = -INFINITY;
  for (double x : v)
    if (std::isfinite(x)) { lo = std::min(lo, x); hi = std::max(hi, x); }
  if (!(hi >= lo)) return {0, 1};
  if (symmetric) {
    const double m = std::max(std::fabs(lo), std::fabs(hi));
    return {-m, m > 0 ? m : 1};
  }
  return {lo, hi > lo ? hi : lo + 1};
}

RGBImage colour(const std::vector<float>& rgb, int nx, int ny) {
  const int s = plotScale(nx);
  RGBImage img(nx * s, ny * s);
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix) {
      const float* p = &rgb[3 * (std::size_t(iy) * nx + ix)];
      std::uint8_t c[3];
      for (int k = 0; k < 3; ++k) c[k] = std::uint8_t(std::lround(255 * std::clamp(p[k], 0.0f, 1.0f)));
      for (int b = 0; b < s; ++b) {
        std::uint8_t* row = &img.rgb[(std::size_t((ny - 1 - iy) * s + b) * img.width + std::size_t(ix) * s) * 3];
        for (int a = 0; a < s; ++a) std::memcpy(row + 3 * a, c, 3);
      }
    }
  return img;
}

/// A titled figure of v with its colour bar and units.
void writeFigure(const std::string& path, const std::vector<double>& v, int nx, int ny, double lo, double hi,
                 ColourBar scale, const std::string& title, const std::string& units) {
  writePNG(figure(picture(v, nx, ny, lo, hi, scale, plotScale(nx)), title, scale, lo, hi, units), path);
}

}  // namespace

vtkSmartPointer<vtkImageData> flowGridToImageData(const flow::FlowGrid& g, const flow::FlowImages& im,
                                                  bool share) {
  auto data = vtkSmartPointer<vtkImageData>::New();
  data->SetDimensions(g.nx, g.ny, 1);
  data->SetOrigin(g.origin.x, g.origin.y, g.origin.z);
  data->SetSpacing(g.dx, g.dy, 1.0);
  const double dir[9] = {g.u.x, g.v.x, g.d.x, g.u.y, g.v.y, g.d.y, g.u.z, g.v.z, g.d.z};
  data->SetDirectionMatrix(dir);
  const vtkIdType n = vtkIdType(g.nx) * g.ny;
  for (const flow::FlowArray& a : g.arrays) {
    vtkSmartPointer<vtkDataArray> arr;
    if (a.keys[0] == "color_schlieren") {
      auto f = vtkSmartPointer<vtkFloatArray>::New();
      f->SetNumberOfComponents(3);
      f->SetNumberOfTuples(n);
      std::copy(im.color.begin(), im.color.end(), f->GetPointer(0));
      arr = f;
    } else if (a.keys[0] == "valid") {
      auto c = vtkSmartPointer<vtkUnsignedCharArray>::New();
      c->SetNumberOfTuples(n);
      std::copy(im.valid.begin(), im.valid.end(), c->GetPointer(0));
      arr = c;
    } else {
      auto d = vtkSmartPointer<vtkDoubleArray>::New();
      const std::vector<double>* x = flow::flowImage(im, a.keys[0]);
      if (!x || vtkIdType(x->size()) != n) throw Error("flow images: no image " + a.keys[0]);
      if (a.keys.size() == 1) {
        if (share) {
          // The writer reads the images where they are (save = 1: VTK never frees them).
          d->SetArray(const_cast<double*>(x->data()), n, 1);
        } else {
          d->SetNumberOfTuples(n);
          std::copy(x->begin(), x->end(), d->GetPointer(0));
        }
      } else {
        const std::vector<double>* y = flow::flowImage(im, a.keys[1]);
        if (!y || vtkIdType(y->size()) != n) throw Error("flow images: no image " + a.keys[1]);
        d->SetNumberOfComponents(3);
        d->SetNumberOfTuples(n);
        double* p = d->GetPointer(0);
        for (vtkIdType i = 0; i < n; ++i) {
          p[3 * i] = (*x)[std::size_t(i)];
          p[3 * i + 1] = (*y)[std::size_t(i)];
          p[3 * i + 2] = 0.0;
        }
      }
      arr = d;
    }
    arr->SetName(a.name.c_str());
    data->GetPointData()->AddArray(arr);
  }
  data->GetPointData()->SetActiveScalars(g.activeScalars.c_str());
  return data;
}

vtkSmartPointer<vtkImageData> flowToImageData(const flow::FlowImages& im, const flow::FlowSpec& spec) {
  return flowGridToImageData(flow::beamGrid(im, spec), im, false);
}

vtkSmartPointer<vtkImageData> shadowgraphToImageData(const flow::FlowImages& im,
                                                     const flow::FlowSpec& spec) {
  return flowGridToImageData(flow::screenGrid(im, spec), im, false);
}

std::vector<std::string> flowImageFiles() {
  return {"flow.vti", "shadowgraph.vti", "deflection.exr", "deflection_x.png", "deflection_y.png",
          "shadowgraph.exr", "shadowgraph.png", "shadowgraph_jacobian.png", "schlieren.exr",
          "schlieren.png", "color_schlieren.exr", "color_schlieren.png", "bos.exr", "bos_x.png",
          "bos_y.png", "bos_background.png", "bos_warped.png", "interferogram.exr",
          "interferogram.png", "interferogram_finite.png", "dopl.png", "summary.json"};
}

void writeFlowImages(const flow::FlowImages& im, const flow::FlowSpec& spec, const std::string& dir,
                     const std::string& extra, const std::function<void(std::size_t, std::size_t)>& progress) {
  namespace fs = std::filesystem;
  auto P = [&](const char* f) { return (fs::path(dir) / f).string(); };
  // An open output set makes the folder itself (and removes it if the run fails).
  if (OutputSet::beginWrite(P("flow.vti")).empty()) fs::create_directories(dir);
  const int nx = im.nx, ny = im.ny;
  const std::string len = flow::lengthUnitName(spec.unitMeters);

  // One job a file, the largest first; run on the task arena's threads (each file is written
  // whole or not at all, and the images are only read).
  std::vector<std::function<void()>> jobs;
  const flow::FlowGrid beam = flow::beamGrid(im, spec), screen = flow::screenGrid(im, spec);
  jobs.push_back([&] { writeVti(flowGridToImageData(beam, im, true), P("flow.vti")); });
  jobs.push_back([&] {
    writeExr(P("bos.exr"), nx, ny,
             {channel("dx", im.bosX, nx, ny), channel("dy", im.bosY, nx, ny),
              channel("dx_px", im.bosPixelsX, nx, ny), channel("dy_px", im.bosPixelsY, nx, ny),
              channel("background", im.background, nx, ny), channel("warped", im.warped, nx, ny)});
  });
  jobs.push_back([&] {
    writeExr(P("interferogram.exr"), nx, ny,
             {channel("fringes", im.fringes, nx, ny), channel("finite", im.fringesFinite, nx, ny),
              channel("dOPL", im.dOPL, nx, ny)});
  });
  jobs.push_back([&] {
    std::vector<double> r(im.valid.size()), g(r.size()), bl(r.size());
    for (std::size_t i = 0; i < r.size(); ++i) {
      r[i] = im.color[3 * i];
      g[i] = im.color[3 * i + 1];
      bl[i] = im.color[3 * i + 2];
    }
    writeExr(P("color_schlieren.exr"), nx, ny,
             {channel("R", r, nx, ny), channel("G", g, nx, ny), channel("B", bl, nx, ny)});
  });
  jobs.push_back([&] {
    writeExr(P("deflection.exr"), nx, ny, {channel("eps_x", im.epsX, nx, ny), channel("eps_y", im.epsY, nx, ny)});
  });
  jobs.push_back([&] { writeExr(P("schlieren.exr"), nx, ny, {channel("I", im.schlieren, nx, ny)}); });
  jobs.push_back([&] { writeVti(flowGridToImageData(screen, im, true), P("shadowgraph.vti")); });
  jobs.push_back([&] {
    writeExr(P("shadowgraph.exr"), im.sx, im.sy,
             {channel("I", im.shadow, im.sx, im.sy), channel("sigma", im.shadowSigma, im.sx, im.sy)});
  });
  auto symmetric = [&](const char* file, const std::vector<double>& v, const std::string& title,
                       const std::string& units) {
    jobs.push_back([&, file, title, units] {
      const auto [lo, hi] = range(v, true);
      writeFigure(P(file), v, nx, ny, lo, hi, ColourBar::Viridis, title, units);
    });
  };
  symmetric("deflection_x.png", im.epsX, "deflection eps_x", "rad");
  symmetric("deflection_y.png", im.epsY, "deflection eps_y", "rad");
  symmetric("bos_x.png", im.bosPixelsX, "BOS displacement x", "camera px");
  symmetric("bos_y.png", im.bosPixelsY, "BOS displacement y", "camera px");
  // Grey about I/I0 = 1, stretched to the largest departure (at least 1%).
  auto about1 = [](const std::vector<double>& v) {
    double m = 0.01;
    for (double x : v)
      if (std::isfinite(x)) m = std::max(m, std::fabs(x - 1));
    return std::min(m, 1.0);
  };
  jobs.push_back([&] {
    const double m = about1(im.shadow);
    writeFigure(P("shadowgraph.png"), im.shadow, im.sx, im.sy, 1 - m, 1 + m, ColourBar::Grey,
                "shadowgraph (ray counts), D = " + std::to_string(spec.screenDistance).substr(0, 8) + " " + len, "I/I0");
  });
  jobs.push_back([&] {
    const double m = about1(im.shadowJacobian);
    writeFigure(P("shadowgraph_jacobian.png"), im.shadowJacobian, nx, ny, 1 - m, 1 + m, ColourBar::Grey,
                "shadowgraph (1 / det J)", "I/I0");
  });
  jobs.push_back([&] {
    writeFigure(P("schlieren.png"), im.schlieren, nx, ny, 0.0, 1.0 / (1.0 - spec.cutoff), ColourBar::Grey,
                "knife-edge schlieren", "I/I0");
  });
  jobs.push_back([&] {
    // The key: the filter's colour wheel, u across and v up, its rim |f eps| = range.
    const RGBImage pic = colour(im.color, nx, ny);
    const int r = std::max(30, std::min(pic.width, pic.height) / 4);
    RGBImage wheel(2 * r + 1, 2 * r + 1);
    for (int y = -r; y <= r; ++y)
      for (int x = -r; x <= r; ++x) {
        if (x * x + y * y > r * r) continue;
        float c[3];
        flow::filterColour(double(x) / r, double(-y) / r, c);
        std::uint8_t* p = &wheel.rgb[(std::size_t(y + r) * wheel.width + std::size_t(x + r)) * 3];
        for (int k = 0; k < 3; ++k) p[k] = std::uint8_t(std::lround(255 * std::clamp(c[k], 0.0f, 1.0f)));
      }
    char caption[64];
    std::snprintf(caption, sizeof caption, "rim: f eps = %.3g %s", std::isfinite(spec.colorRange) ? spec.colorRange : spec.sourceImage, len.c_str());
    writePNG(figure(pic, "colour schlieren (hue: direction of deflection)", wheel, caption), P("color_schlieren.png"));
  });
  jobs.push_back([&] {
    writeFigure(P("bos_background.png"), im.background, nx, ny, 0.0, 1.0, ColourBar::Grey, "BOS background",
                "grey");
  });
  jobs.push_back([&] {
    writeFigure(P("bos_warped.png"), im.warped, nx, ny, 0.0, 1.0, ColourBar::Grey, "BOS background as seen",
                "grey");
  });
  jobs.push_back([&] {
    writeFigure(P("interferogram.png"), im.fringes, nx, ny, 0.0, 1.0, ColourBar::Grey,
                "interferogram (infinite fringe)", "I/I0");
  });
  jobs.push_back([&] {
    char t[96];
    std::snprintf(t, sizeof t, "interferogram (finite fringe, %.4g %s at %.4g deg)", im.fringeSpacing, len.c_str(),
                  spec.fringeAngleDeg);
    writeFigure(P("interferogram_finite.png"), im.fringesFinite, nx, ny, 0.0, 1.0, ColourBar::Grey, t, "I/I0");
  });
  jobs.push_back([&] {
    const auto [lo, hi] = range(im.dOPL, false);
    writeFigure(P("dopl.png"), im.dOPL, nx, ny, lo, hi, ColourBar::Viridis, "optical path difference dOPL", len);
  });

  std::mutex mutex;
  std::size_t done = 0;
  const std::size_t total = jobs.size() + 1;
  tbb::parallel_for(std::size_t(0), jobs.size(), [&](std::size_t k) {
    jobs[k]();
    if (!progress) return;
    std::lock_guard<std::mutex> lock(mutex);
    progress(++done, total);
  }, tbb::simple_partitioner());

  const flow::BeamSpec& b = spec.beam;
  json s;
  s["beam"] = {{"center", {b.center.x, b.center.y, b.center.z}},
               {"direction", {b.direction.x, b.direction.y, b.direction.z}},
               {"u", {b.u.x, b.u.y, b.u.z}}, {"size", {b.width, b.height}},
               {"pixels", {b.nx, b.ny}}, {"wavelength_nm", b.wavelength}};
  s["reference_index"] = im.n0;
  s["exit_plane_distance"] = im.exitDistance;
  s["background_plane_distance"] = im.backgroundPlane;
  s["wavelength_scene_units"] = im.lambda;
  s["interferogram"] = {{"fringe_spacing", im.fringeSpacing}, {"fringe_angle_deg", spec.fringeAngleDeg}};
  {
    // Where each grid lies (world coordinates) and its arrays with their units.
    auto grid = [](const flow::FlowGrid& g) {
      json a = json::object();
      for (const auto& x : g.arrays) a[x.name] = x.units;
      return json{{"origin", {g.origin.x, g.origin.y, g.origin.z}}, {"spacing", {g.dx, g.dy}},
                  {"points", {g.nx, g.ny}}, {"u", {g.u.x, g.u.y, g.u.z}}, {"v", {g.v.x, g.v.y, g.v.z}},
                  {"arrays", a}};
    };
    s["grids"] = {{"flow.vti", grid(beam)}, {"shadowgraph.vti", grid(screen)}};
  }
  s["unit_meters"] = spec.unitMeters;
  s["shadowgraph"] = {{"distance", spec.screenDistance}, {"bin", spec.screenBin},
                      {"pixels", {im.sx, im.sy}}};
  s["knife_edge"] = {{"focal_length", spec.focalLength}, {"source_image", spec.sourceImage},
                     {"angle_deg", spec.knifeAngleDeg}, {"cutoff", spec.cutoff}};
  s["bos"] = {{"background_distance", im.backgroundPlane - 0.5 * im.exitDistance},
              {"camera", std::isfinite(spec.cameraDistance) ? json(spec.cameraDistance) : json("telecentric")},
              {"pattern", spec.pattern.empty() ? json("random dots") : json(spec.pattern.source)}};
  s["rays"] = im.valid.size();
  s["rays_lost"] = im.raysLost;
  s["curved_steps"] = im.trace.steps;
  s["straight_segments"] = im.trace.straightSegments;
  s["seconds"] = im.trace.seconds;
  s["files"] = {
      {"flow.vti", "beam grid on the exit plane (see grids): Deflection (rad), ExitShift, DeltaOPL (" + len +
                   "), BOSDisplacement (" + len + ", on the background), BOSDisplacementPixels (camera pixels), "
                   "Interferogram, InterferogramFiniteFringe, Schlieren, ShadowgraphJacobian (I/I0), Background, "
                   "WarpedBackground ([0, 1]), ColorSchlieren (RGB), Valid (0/1)"},
      {"shadowgraph.vti", "screen at distance D: Shadowgraph (I/I0), ShadowgraphNoise (1 sigma), RayCounts"},
      {"deflection.exr", "eps_x, eps_y: tangent of the exit angle (rad)"},
      {"shadowgraph.exr", "I: I/I0 from ray counts, sigma: one sigma"},
      {"schlieren.exr", "I: I/I0 behind the knife edge"},
      {"color_schlieren.exr", "R, G, B in [0, 1]"},
      {"bos.exr", "dx, dy (" + len + ", on the background), dx_px, dy_px (camera pixels), background, warped ([0, 1])"},
      {"interferogram.exr", "fringes ([0, 1], infinite fringe), finite ([0, 1], tilted reference), dOPL (" + len + ")"}};
  if (!extra.empty()) s.merge_patch(json::parse(extra));
  // Paths are bytes, JSON is UTF-8: a name that is not valid UTF-8 is written with U+FFFD.
  writeTextAtomically(P("summary.json"), s.dump(2, ' ', false, json::error_handler_t::replace) + "\n");
  if (progress) progress(total, total);
}

namespace {

/// libpng's simplified reader, opened on `path` (its header read): freed when it goes.
struct PngImage {
  png_image image{};
  explicit PngImage(const std::string& path) {
    requireRegularFile(path, "a PNG image (the BOS pattern)");
    image.version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_file(&image, path.c_str()))
      throw Error(path + ": not a readable PNG image (the BOS pattern): libpng: " + image.message);
  }
  ~PngImage() { png_image_free(&image); }
  PngImage(const PngImage&) = delete;
  PngImage& operator=(const PngImage&) = delete;
};

}  // namespace

void pngDimensions(const std::string& path, int& width, int& height) {
  PngImage png(path);
  // PNG allows 2^31 - 1 a side; what is read is bounded by the caller's memory check.
  width = int(png.image.width);
  height = int(png.image.height);
}

void loadBackgroundPattern(flow::FlowSpec& spec) {
  if (spec.patternFile.empty() || !spec.pattern.empty()) return;
  const std::string& path = spec.patternFile;
  {
    // Every row decoded (and every chunk's checksum checked) before VTK reads the file.
    PngImage png(path);
    png.image.format = PNG_FORMAT_RGBA;
    std::vector<png_byte> pixels(PNG_IMAGE_SIZE(png.image));
    if (!png_image_finish_read(&png.image, nullptr, pixels.data(), 0, nullptr))
      throw Error(path + ": not a readable PNG image (the BOS pattern): libpng: " + png.image.message);
  }
  auto reader = vtkSmartPointer<vtkPNGReader>::New();
  if (!reader->CanReadFile(path.c_str())) throw Error(path + ": not a PNG image (the BOS pattern)");
  reader->SetFileName(path.c_str());
  reader->Update();
  vtkImageData* img = reader->GetOutput();
  vtkDataArray* a = img ? img->GetPointData()->GetScalars() : nullptr;
  int dims[3] = {0, 0, 0};
  if (img) img->GetDimensions(dims);
  if (!a || dims[0] < 1 || dims[1] < 1) throw Error(path + ": the PNG holds no image");
  const int comps = a->GetNumberOfComponents();
  const double full = a->GetDataType() == VTK_UNSIGNED_SHORT ? 65535.0 : 255.0;
  flow::BackgroundPattern& p = spec.pattern;
  p.nx = dims[0];
  p.ny = dims[1];
  p.grey.resize(std::size_t(p.nx) * p.ny);
  // Grey: the luminance of RGB (Rec. 709 weights), or the one channel; alpha ignored. VTK's
  // row 0 is the PNG's bottom row: the image stands upright with v up.
  for (vtkIdType i = 0; i < vtkIdType(p.grey.size()); ++i) {
    double g;
    if (comps >= 3)
      g = 0.2126 * a->GetComponent(i, 0) + 0.7152 * a->GetComponent(i, 1) + 0.0722 * a->GetComponent(i, 2);
    else
      g = a->GetComponent(i, 0);
    p.grey[std::size_t(i)] = float(g / full);
  }
  p.width = std::isfinite(spec.patternWidth) ? spec.patternWidth : spec.beam.width;
  p.height = spec.patternHeight > 0 ? spec.patternHeight : p.width * p.ny / p.nx;
  p.source = path;
}

}  // namespace grin::vtk
