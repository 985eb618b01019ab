#include "grin_vtk/flow_images.h"

#include <nlohmann/json.hpp>
#include <vtkDoubleArray.h>
#include <vtkPNGReader.h>
#include <png.h>
#include <vtkPointData.h>
#include <vtkFloatArray.h>
#include <vtkPointData.h>
#include <vtkUnsignedCharArray.h>
#include <vtkXMLImageDataWriter.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "grin/error.h"
#include "grin/file.h"
#include "grin/io/exr.h"
#include "grin_vtk/image.h"
#include "grin_vtk/receiver.h"

namespace grin::vtk {
namespace {

using json = nlohmann::json;

void addArray(vtkImageData* data, const char* name, const std::vector<double>& a,
              const std::vector<double>* b = nullptr, double scale = 1.0) {
  auto arr = vtkSmartPointer<vtkDoubleArray>::New();
  arr->SetName(name);
  arr->SetNumberOfComponents(b ? 3 : 1);
  arr->SetNumberOfTuples(vtkIdType(a.size()));
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (b) {
      const double t[3] = {a[i] * scale, (*b)[i] * scale, 0.0};
      arr->SetTuple(vtkIdType(i), t);
    } else {
      arr->SetValue(vtkIdType(i), a[i]);
    }
  }
  data->GetPointData()->AddArray(arr);
}

void writeVti(vtkImageData* data, const std::string& path) {
  writeAtomically(path, "the VTI file", [&](const std::string& tmp) {
    auto w = vtkSmartPointer<vtkXMLImageDataWriter>::New();
    w->SetFileName(tmp.c_str());
    w->SetInputData(data);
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

/// Grey picture of v (row 0 at the bottom) from lo (black) to hi (white); NaN is red.
RGBImage grey(const std::vector<double>& v, int nx, int ny, double lo, double hi) {
  const int s = plotScale(nx);
  RGBImage img(nx * s, ny * s);
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix) {
      const double x = v[std::size_t(iy) * nx + ix];
      std::uint8_t c[3] = {200, 0, 0};
      if (std::isfinite(x)) {
        const auto g = std::uint8_t(std::lround(255 * std::clamp((x - lo) / (hi - lo), 0.0, 1.0)));
        c[0] = c[1] = c[2] = g;
      }
      for (int a = 0; a < s; ++a)
        for (int b = 0; b < s; ++b) img.blend(ix * s + a, (ny - 1 - iy) * s + b, c, 1.0);
    }
  return img;
}

RGBImage colour(const std::vector<float>& rgb, int nx, int ny) {
  const int s = plotScale(nx);
  RGBImage img(nx * s, ny * s);
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix) {
      const float* p = &rgb[3 * (std::size_t(iy) * nx + ix)];
      std::uint8_t c[3];
      for (int k = 0; k < 3; ++k) c[k] = std::uint8_t(std::lround(255 * std::clamp(p[k], 0.0f, 1.0f)));
      for (int a = 0; a < s; ++a)
        for (int b = 0; b < s; ++b) img.blend(ix * s + a, (ny - 1 - iy) * s + b, c, 1.0);
    }
  return img;
}

RGBImage falseColour(const std::vector<double>& v, int nx, int ny, bool symmetric) {
  const auto [lo, hi] = range(v, symmetric);
  return plotImage(v, nx, ny, lo, hi, plotScale(nx));
}

}  // namespace

vtkSmartPointer<vtkImageData> flowToImageData(const flow::FlowImages& im, const flow::FlowSpec& spec) {
  const flow::BeamSpec& b = spec.beam;
  const Vec3 d = normalize(b.direction), u = normalize(b.u - d * dot(b.u, d)), v = cross(d, u);
  auto data = vtkSmartPointer<vtkImageData>::New();
  data->SetDimensions(im.nx, im.ny, 1);
  const Vec3 o = b.center + d * im.exitDistance + u * (-0.5 * b.width + 0.5 * im.pixelWidth) +
                 v * (-0.5 * b.height + 0.5 * im.pixelHeight);
  data->SetOrigin(o.x, o.y, o.z);
  data->SetSpacing(im.pixelWidth, im.pixelHeight, 1.0);
  const double dir[9] = {u.x, v.x, d.x, u.y, v.y, d.y, u.z, v.z, d.z};
  data->SetDirectionMatrix(dir);
  addArray(data, "Deflection", im.epsX, &im.epsY);
  addArray(data, "ExitShift", im.shiftX, &im.shiftY);
  addArray(data, "DeltaOPL", im.dOPL);
  addArray(data, "Interferogram", im.fringes);
  addArray(data, "Schlieren", im.schlieren);
  auto rgb = vtkSmartPointer<vtkFloatArray>::New();
  rgb->SetName("ColorSchlieren");
  rgb->SetNumberOfComponents(3);
  rgb->SetNumberOfTuples(vtkIdType(im.valid.size()));
  std::copy(im.color.begin(), im.color.end(), rgb->GetPointer(0));
  data->GetPointData()->AddArray(rgb);
  addArray(data, "BOSDisplacement", im.bosX, &im.bosY);
  addArray(data, "BOSDisplacementPixels", im.bosPixelsX, &im.bosPixelsY);
  addArray(data, "ShadowgraphJacobian", im.shadowJacobian);
  addArray(data, "Background", im.background);
  addArray(data, "WarpedBackground", im.warped);
  auto valid = vtkSmartPointer<vtkUnsignedCharArray>::New();
  valid->SetName("Valid");
  valid->SetNumberOfTuples(vtkIdType(im.valid.size()));
  std::copy(im.valid.begin(), im.valid.end(), valid->GetPointer(0));
  data->GetPointData()->AddArray(valid);
  data->GetPointData()->SetActiveScalars("Schlieren");
  return data;
}

vtkSmartPointer<vtkImageData> shadowgraphToImageData(const flow::FlowImages& im,
                                                     const flow::FlowSpec& spec) {
  const flow::BeamSpec& b = spec.beam;
  const Vec3 d = normalize(b.direction), u = normalize(b.u - d * dot(b.u, d)), v = cross(d, u);
  auto data = vtkSmartPointer<vtkImageData>::New();
  data->SetDimensions(im.sx, im.sy, 1);
  const double cw = b.width / im.sx, ch = b.height / im.sy;
  const Vec3 o = b.center + d * (im.exitDistance + spec.screenDistance) +
                 u * (-0.5 * b.width + 0.5 * cw) + v * (-0.5 * b.height + 0.5 * ch);
  data->SetOrigin(o.x, o.y, o.z);
  data->SetSpacing(cw, ch, 1.0);
  const double dir[9] = {u.x, v.x, d.x, u.y, v.y, d.y, u.z, v.z, d.z};
  data->SetDirectionMatrix(dir);
  addArray(data, "Shadowgraph", im.shadow);
  addArray(data, "ShadowgraphNoise", im.shadowSigma);
  addArray(data, "RayCounts", im.shadowCounts);
  data->GetPointData()->SetActiveScalars("Shadowgraph");
  return data;
}

std::vector<std::string> flowImageFiles() {
  return {"flow.vti", "shadowgraph.vti", "deflection.exr", "deflection_x.png", "deflection_y.png",
          "shadowgraph.exr", "shadowgraph.png", "shadowgraph_jacobian.png", "schlieren.exr",
          "schlieren.png", "color_schlieren.exr", "color_schlieren.png", "bos.exr", "bos_x.png",
          "bos_y.png", "bos_background.png", "bos_warped.png", "interferogram.exr",
          "interferogram.png", "dopl.png", "summary.json"};
}

void writeFlowImages(const flow::FlowImages& im, const flow::FlowSpec& spec, const std::string& dir,
                     const std::string& extra) {
  namespace fs = std::filesystem;
  auto P = [&](const char* f) { return (fs::path(dir) / f).string(); };
  // An open output set makes the folder itself (and removes it if the run fails).
  if (OutputSet::beginWrite(P("flow.vti")).empty()) fs::create_directories(dir);
  const int nx = im.nx, ny = im.ny;
  writeVti(flowToImageData(im, spec), P("flow.vti"));
  writeVti(shadowgraphToImageData(im, spec), P("shadowgraph.vti"));

  writeExr(P("deflection.exr"), nx, ny, {channel("eps_x", im.epsX, nx, ny), channel("eps_y", im.epsY, nx, ny)});
  writePNG(falseColour(im.epsX, nx, ny, true), P("deflection_x.png"));
  writePNG(falseColour(im.epsY, nx, ny, true), P("deflection_y.png"));

  writeExr(P("shadowgraph.exr"), im.sx, im.sy,
           {channel("I", im.shadow, im.sx, im.sy), channel("sigma", im.shadowSigma, im.sx, im.sy)});
  {
    // Grey about I/I0 = 1, stretched to the largest departure (at least 1%).
    auto about1 = [](const std::vector<double>& v) {
      double m = 0.01;
      for (double x : v)
        if (std::isfinite(x)) m = std::max(m, std::fabs(x - 1));
      return std::min(m, 1.0);
    };
    const double ms = about1(im.shadow), mj = about1(im.shadowJacobian);
    writePNG(grey(im.shadow, im.sx, im.sy, 1 - ms, 1 + ms), P("shadowgraph.png"));
    writePNG(grey(im.shadowJacobian, nx, ny, 1 - mj, 1 + mj), P("shadowgraph_jacobian.png"));
  }
  writeExr(P("schlieren.exr"), nx, ny, {channel("I", im.schlieren, nx, ny)});
  writePNG(grey(im.schlieren, nx, ny, 0.0, 1.0 / (1.0 - spec.cutoff)), P("schlieren.png"));
  {
    std::vector<double> r(im.valid.size()), g(r.size()), bl(r.size());
    for (std::size_t i = 0; i < r.size(); ++i) {
      r[i] = im.color[3 * i];
      g[i] = im.color[3 * i + 1];
      bl[i] = im.color[3 * i + 2];
    }
    writeExr(P("color_schlieren.exr"), nx, ny,
             {channel("R", r, nx, ny), channel("G", g, nx, ny), channel("B", bl, nx, ny)});
    writePNG(colour(im.color, nx, ny), P("color_schlieren.png"));
  }
  {
    const std::vector<double>& px = im.bosPixelsX;
    const std::vector<double>& py = im.bosPixelsY;
    writeExr(P("bos.exr"), nx, ny,
             {channel("dx", im.bosX, nx, ny), channel("dy", im.bosY, nx, ny),
              channel("dx_px", px, nx, ny), channel("dy_px", py, nx, ny),
              channel("background", im.background, nx, ny), channel("warped", im.warped, nx, ny)});
    writePNG(falseColour(px, nx, ny, true), P("bos_x.png"));
    writePNG(falseColour(py, nx, ny, true), P("bos_y.png"));
    writePNG(grey(im.background, nx, ny, 0.0, 1.0), P("bos_background.png"));
    writePNG(grey(im.warped, nx, ny, 0.0, 1.0), P("bos_warped.png"));
  }
  writeExr(P("interferogram.exr"), nx, ny,
           {channel("fringes", im.fringes, nx, ny), channel("dOPL", im.dOPL, nx, ny)});
  writePNG(grey(im.fringes, nx, ny, 0.0, 1.0), P("interferogram.png"));
  writePNG(falseColour(im.dOPL, nx, ny, false), P("dopl.png"));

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
  const std::string len = "scene units";
  s["files"] = {
      {"flow.vti", "beam grid on the exit plane: Deflection (rad), ExitShift, DeltaOPL, "
                   "BOSDisplacement (" + len + ", on the background), BOSDisplacementPixels (camera pixels), Interferogram, "
                   "Schlieren, ShadowgraphJacobian, Background, WarpedBackground (I/I0 or [0, 1]), "
                   "ColorSchlieren (RGB)"},
      {"shadowgraph.vti", "screen at distance D: Shadowgraph (I/I0), ShadowgraphNoise (1 sigma), RayCounts"},
      {"deflection.exr", "eps_x, eps_y: tangent of the exit angle (rad)"},
      {"shadowgraph.exr", "I: I/I0 from ray counts, sigma: one sigma"},
      {"schlieren.exr", "I: I/I0 behind the knife edge"},
      {"color_schlieren.exr", "R, G, B in [0, 1]"},
      {"bos.exr", "dx, dy (" + len + ", on the background), dx_px, dy_px (camera pixels), background, warped ([0, 1])"},
      {"interferogram.exr", "fringes ([0, 1]), dOPL (" + len + ")"}};
  if (!extra.empty()) s.merge_patch(json::parse(extra));
  // Paths are bytes, JSON is UTF-8: a name that is not valid UTF-8 is written with U+FFFD.
  writeTextAtomically(P("summary.json"), s.dump(2, ' ', false, json::error_handler_t::replace) + "\n");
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
