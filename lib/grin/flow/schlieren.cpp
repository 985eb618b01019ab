#include "grin/flow/schlieren.h"

#include <algorithm>
#include <cmath>

#include "grin/error.h"
#include "grin/random.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

namespace grin::flow {
namespace {

/// HSV (h in [0, 1), s, v in [0, 1]) to RGB.
void hsvToRgb(double h, double s, double v, float out[3]) {
  h = (h - std::floor(h)) * 6.0;
  const int i = std::min(5, int(h));
  const double f = h - i, p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  const double rgb[6][3] = {{v, t, p}, {q, v, p}, {p, v, t}, {p, q, v}, {t, p, v}, {v, p, q}};
  for (int k = 0; k < 3; ++k) out[k] = float(rgb[i][k]);
}

}  // namespace

void filterColour(double fx, double fy, float rgb[3]) {
  hsvToRgb(std::atan2(fy, fx) / (2 * kPi), std::min(1.0, std::hypot(fx, fy)), 1.0, rgb);
}

std::vector<Seed> beamSeeds(const BeamSpec& b) {
  const Vec3 v = cross(b.direction, b.u);
  std::vector<Seed> seeds;
  seeds.reserve(std::size_t(b.nx) * b.ny);
  for (int iy = 0; iy < b.ny; ++iy)
    for (int ix = 0; ix < b.nx; ++ix) {
      const double x = b.width * ((ix + 0.5) / b.nx - 0.5);
      const double y = b.height * ((iy + 0.5) / b.ny - 0.5);
      seeds.push_back({b.center + b.u * x + v * y, b.direction, b.wavelength});
    }
  return seeds;
}

double dotPattern(double x, double y, double r, double spacing, std::uint64_t seed) {
  const double cx = std::floor(x / spacing), cy = std::floor(y / spacing);
  double sum = 0;
  for (int i = -1; i <= 1; ++i)
    for (int j = -1; j <= 1; ++j) {
      const std::int64_t a = std::int64_t(cx) + i, b = std::int64_t(cy) + j;
      CounterRng rng(seed, (std::uint64_t(a) * 0x9e3779b97f4a7c15ULL) ^ std::uint64_t(b));
      const double px = (a + rng.uniform()) * spacing, py = (b + rng.uniform()) * spacing;
      const double d2 = (x - px) * (x - px) + (y - py) * (y - py);
      sum += std::exp(-d2 / (2 * r * r));
    }
  return std::min(1.0, sum);
}

double BackgroundPattern::at(double x, double y) const {
  if (empty()) return NAN;
  // Pixel coordinates: centre of pixel (0, 0) at (-w/2 + pw/2, -h/2 + ph/2).
  const double fx = (x + 0.5 * width) / width * nx - 0.5, fy = (y + 0.5 * height) / height * ny - 0.5;
  const double x0 = std::floor(fx), y0 = std::floor(fy);
  const double tx = fx - x0, ty = fy - y0;
  auto px = [&](double i, double j) {
    const long long a = ((static_cast<long long>(i) % nx) + nx) % nx;
    const long long b = ((static_cast<long long>(j) % ny) + ny) % ny;
    return double(grey[std::size_t(b) * nx + std::size_t(a)]);
  };
  return (1 - ty) * ((1 - tx) * px(x0, y0) + tx * px(x0 + 1, y0)) +
         ty * ((1 - tx) * px(x0, y0 + 1) + tx * px(x0 + 1, y0 + 1));
}

std::size_t flowRayCount(const FlowSpec& spec) {
  const std::size_t n = std::size_t(std::max(spec.beam.nx, 0)) * std::size_t(std::max(spec.beam.ny, 0));
  return std::isfinite(spec.cameraDistance) ? 2 * n : n;
}

FlowImages computeFlow(const Tracer& tracer, const FlowSpec& spec, int threads,
                       const std::function<void(std::size_t, std::size_t)>& progress) {
  const BeamSpec& b = spec.beam;
  if (b.nx < 1 || b.ny < 1) throw Error("schlieren: the beam needs at least one pixel");
  if (!(b.width > 0) || !(b.height > 0)) throw Error("schlieren: the beam's size must be > 0");
  if (!(spec.cutoff >= 0 && spec.cutoff < 1)) throw Error("schlieren: cutoff must be in [0, 1)");
  if (spec.screenBin < 1) throw Error("schlieren: screen bin must be >= 1");
  if (!(std::isnan(spec.fringeSpacing) || spec.fringeSpacing > 0))
    throw Error("schlieren: the fringe spacing must be > 0");
  const Vec3 d = normalize(b.direction);
  const Vec3 u = normalize(b.u - d * dot(b.u, d));
  const Vec3 v = cross(d, u);
  const Box& box = tracer.bounds();
  if (!box.contains(b.center)) throw Error("schlieren: the beam's centre lies outside the scene's box");

  FlowImages out;
  out.nx = b.nx;
  out.ny = b.ny;
  out.pixelWidth = b.width / b.nx;
  out.pixelHeight = b.height / b.ny;
  // The exit plane: through the box corner farthest along d.
  double zE = -INFINITY;
  for (int k = 0; k < 8; ++k) {
    const Vec3 c((k & 1) ? box.hi.x : box.lo.x, (k & 2) ? box.hi.y : box.lo.y,
                 (k & 4) ? box.hi.z : box.lo.z);
    zE = std::max(zE, dot(c - b.center, d));
  }
  out.exitDistance = zE;
  out.n0 = std::isfinite(spec.referenceIndex) ? spec.referenceIndex
                                              : tracer.medium().index(b.center, b.wavelength);
  if (!(out.n0 > 0)) throw Error("schlieren: no valid index at the beam's centre (give reference_index)");
  out.lambda = b.wavelength * 1e-9 / spec.unitMeters;
  const double zB = std::isfinite(spec.backgroundDistance) ? spec.backgroundDistance : zE;
  out.backgroundPlane = 0.5 * zE + zB;
  if (!(out.backgroundPlane >= zE))
    throw Error("schlieren: the BOS background (" + std::to_string(zB) +
                " behind the mid-plane) lies inside the field; it must be at least " +
                std::to_string(0.5 * zE));
  const double dotR = std::isfinite(spec.dotRadius) ? spec.dotRadius : 1.2 * out.pixelWidth;
  const double dotS = std::isfinite(spec.dotSpacing) ? spec.dotSpacing : 4 * dotR;
  if (!spec.patternFile.empty() && spec.pattern.empty())
    throw Error("schlieren: the BOS pattern " + spec.patternFile + " was not loaded (a PNG is read by the "
                "grin program and the VTK face)");
  auto pattern = [&](double x, double y) {
    return spec.pattern.empty() ? dotPattern(x, y, dotR, dotS, spec.seed) : spec.pattern.at(x, y);
  };
  const bool camera = std::isfinite(spec.cameraDistance);
  if (camera && !(spec.cameraDistance > 0.5 * zE))
    throw Error("schlieren: the BOS camera (" + std::to_string(spec.cameraDistance) +
                " in front of the mid-plane) lies inside the field; it must be farther than " +
                std::to_string(0.5 * zE));

  // Trace: only the end states.
  TraceSettings settings = tracer.settings();
  settings.record = false;
  const Tracer quiet(tracer.world(), box, settings);
  const std::vector<Seed> seeds = beamSeeds(b);
  const std::size_t total = flowRayCount(spec);
  // The beam's rays, then the camera's: one count from 0 to `total`.
  auto report = [&](std::size_t offset) -> std::function<void(std::size_t, std::size_t)> {
    if (!progress) return {};
    return [&progress, offset, total](std::size_t done, std::size_t) { progress(offset + done, total); };
  };
  const std::vector<RayPath> paths = quiet.traceAll(seeds, threads, report(0), &out.trace);

  const std::size_t N = seeds.size();
  auto nan = [N] { return std::vector<double>(N, NAN); };
  out.epsX = nan(); out.epsY = nan(); out.shiftX = nan(); out.shiftY = nan();
  out.dOPL = nan(); out.fringes = nan(); out.fringesFinite = nan(); out.schlieren = nan(); out.bosX = nan(); out.bosY = nan();
  out.bosPixelsX = nan(); out.bosPixelsY = nan();
  out.background = nan(); out.warped = nan(); out.shadowJacobian = nan();
  out.color.assign(3 * N, 0.0f);
  out.valid.assign(N, 0);
  out.exitPoint.assign(N, Vec3(NAN, NAN, NAN));
  out.exitDirection.assign(N, Vec3(NAN, NAN, NAN));
  std::vector<double> landX(N, NAN), landY(N, NAN);  // shadowgraph screen, beam coordinates

  out.fringeSpacing = std::isfinite(spec.fringeSpacing) ? spec.fringeSpacing : 8 * out.pixelWidth;
  const double fa = spec.fringeAngleDeg * kPi / 180;
  const double fcx = std::cos(fa) / out.fringeSpacing, fcy = std::sin(fa) / out.fringeSpacing;
  const double th = spec.knifeAngleDeg * kPi / 180;
  const Vec3 e(std::cos(th), std::sin(th), 0);
  const double sMax = 1.0 / (1.0 - spec.cutoff);
  const double cRange = std::isfinite(spec.colorRange) ? spec.colorRange : spec.sourceImage;
  // Each pixel from its own ray alone: the same on any number of threads.
  tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
  auto forEachRay = [&](const std::function<void(std::size_t)>& f) {
    arena.execute([&] {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, N, 4096), [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t i = r.begin(); i != r.end(); ++i) f(i);
      });
    });
  };
  forEachRay([&](std::size_t i) {
    const Vec3 r0 = seeds[i].origin - b.center;
    const double x0 = dot(r0, u), y0 = dot(r0, v);
    if (!camera) out.background[i] = pattern(x0, y0);
    const RayPath& p = paths[i];
    const double tn = norm(p.end.T);
    if (p.reason != Termination::LeftBox || !(tn > 0)) return;
    const Vec3 de = p.end.T / tn;
    const double dz = dot(de, d);
    if (!(dz > 1e-12)) return;
    // Straight on to the exit plane, in the index where the ray left the box.
    const double z = dot(p.end.r - b.center, d);
    const double s = (zE - z) / dz;
    const Vec3 pe = p.end.r + de * s;
    const double L = p.end.L + p.endIndex * s;
    out.valid[i] = 1;
    out.exitPoint[i] = pe;
    out.exitDirection[i] = de;
    const double ex = dot(de, u) / dz, ey = dot(de, v) / dz;
    const double xe = dot(pe - b.center, u), ye = dot(pe - b.center, v);
    out.epsX[i] = ex;
    out.epsY[i] = ey;
    out.shiftX[i] = xe - x0;
    out.shiftY[i] = ye - y0;
    out.dOPL[i] = L - out.n0 * zE;
    out.fringes[i] = 0.5 * (1 + std::cos(2 * kPi * out.dOPL[i] / out.lambda));
    out.fringesFinite[i] = 0.5 * (1 + std::cos(2 * kPi * (out.dOPL[i] / out.lambda - (x0 * fcx + y0 * fcy))));
    out.schlieren[i] =
        std::clamp(1 + spec.focalLength * (ex * e.x + ey * e.y) / spec.sourceImage, 0.0, sMax);
    const double fx = spec.focalLength * ex / cRange, fy = spec.focalLength * ey / cRange;
    filterColour(fx, fy, &out.color[3 * i]);
    if (!camera) {
      const double zb = out.backgroundPlane - zE;
      const double bx = xe + zb * ex, by = ye + zb * ey;
      out.bosX[i] = bx - x0;
      out.bosY[i] = by - y0;
      out.bosPixelsX[i] = out.bosX[i] / out.pixelWidth;
      out.bosPixelsY[i] = out.bosY[i] / out.pixelHeight;
      out.warped[i] = pattern(bx, by);
    }
    landX[i] = xe + spec.screenDistance * ex;
    landY[i] = ye + spec.screenDistance * ey;
  });
  for (std::size_t i = 0; i < N; ++i) out.raysLost += out.valid[i] ? 0 : 1;

  // BOS through a camera at Z_C: its own rays from the pinhole P through each beam-plane point.
  if (camera) {
    const double zP = 0.5 * zE - spec.cameraDistance;  // < 0: in front of the beam plane
    const Vec3 P = b.center + d * zP;
    const double zb = out.backgroundPlane;
    const double toBg = (zb - zP) / (0 - zP);           // (Z_C + Z_B) / (Z_C - Z_E / 2)
    const double toImage = 1.0 / toBg;
    std::vector<Seed> cam = seeds;
    for (Seed& sd : cam) sd.direction = normalize(sd.origin - P);
    const std::vector<RayPath> cpaths = quiet.traceAll(cam, threads, report(N), nullptr);
    forEachRay([&](std::size_t i) {
      const Vec3 q = seeds[i].origin;
      const Vec3 B0 = P + (q - P) * toBg;
      const double b0x = dot(B0 - b.center, u), b0y = dot(B0 - b.center, v);
      out.background[i] = pattern(b0x, b0y);
      const RayPath& p = cpaths[i];
      const double tn = norm(p.end.T);
      if (p.reason != Termination::LeftBox || !(tn > 0)) return;
      const Vec3 de = p.end.T / tn;
      const double dz = dot(de, d);
      if (!(dz > 1e-12)) return;
      const Vec3 B = p.end.r + de * ((zb - dot(p.end.r - b.center, d)) / dz);
      const double bx = dot(B - b.center, u), by = dot(B - b.center, v);
      out.bosX[i] = bx - b0x;
      out.bosY[i] = by - b0y;
      out.bosPixelsX[i] = out.bosX[i] * toImage / out.pixelWidth;
      out.bosPixelsY[i] = out.bosY[i] * toImage / out.pixelHeight;
      out.warped[i] = pattern(bx, by);
    });
  }

  // Shadowgraph as ray density: 1 / det of the landing map's Jacobian (per unit beam area).
  const int nx = b.nx, ny = b.ny;
  auto at = [nx](int ix, int iy) { return std::size_t(iy) * nx + ix; };
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix) {
      if (nx < 2 || ny < 2) break;
      const int xa = std::max(ix - 1, 0), xb = std::min(ix + 1, nx - 1);
      const int ya = std::max(iy - 1, 0), yb = std::min(iy + 1, ny - 1);
      const double hx = (xb - xa) * out.pixelWidth, hy = (yb - ya) * out.pixelHeight;
      const double j11 = (landX[at(xb, iy)] - landX[at(xa, iy)]) / hx;
      const double j21 = (landY[at(xb, iy)] - landY[at(xa, iy)]) / hx;
      const double j12 = (landX[at(ix, yb)] - landX[at(ix, ya)]) / hy;
      const double j22 = (landY[at(ix, yb)] - landY[at(ix, ya)]) / hy;
      const double det = j11 * j22 - j12 * j21;
      if (det > 0) out.shadowJacobian[at(ix, iy)] = 1.0 / det;
    }

  // Shadowgraph as ray counts on the screen (serial: the same for any thread count). Each ray
  // is split between the four nearest screen pixel centres (bilinear weights; between the
  // outermost centres and the screen's edge it goes to the edge pixels), and the sum is divided
  // by the same sum for the undisturbed beam (the rays at their entry points).
  out.sx = std::max(1, nx / spec.screenBin);
  out.sy = std::max(1, ny / spec.screenBin);
  const double cw = b.width / out.sx, ch = b.height / out.sy;
  const std::size_t S = std::size_t(out.sx) * out.sy;
  out.shadowCounts.assign(S, 0.0);
  std::vector<double> ref(S, 0.0), w2(S, 0.0);
  auto splat = [&](double x, double y, std::vector<double>& acc, std::vector<double>* sq) {
    const double px = std::clamp((x + 0.5 * b.width) / cw - 0.5, 0.0, double(out.sx - 1));
    const double py = std::clamp((y + 0.5 * b.height) / ch - 0.5, 0.0, double(out.sy - 1));
    const int i0 = std::min(int(px), out.sx - 1), j0 = std::min(int(py), out.sy - 1);
    const int i1 = std::min(i0 + 1, out.sx - 1), j1 = std::min(j0 + 1, out.sy - 1);
    const double tx = px - i0, ty = py - j0;
    const int is[4] = {i0, i1, i0, i1}, js[4] = {j0, j0, j1, j1};
    const double ws[4] = {(1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty};
    for (int q = 0; q < 4; ++q) {
      const std::size_t k = std::size_t(js[q]) * out.sx + is[q];
      acc[k] += ws[q];
      if (sq) (*sq)[k] += ws[q] * ws[q];
    }
  };
  for (std::size_t i = 0; i < N; ++i) {
    const Vec3 r0 = seeds[i].origin - b.center;
    splat(dot(r0, u), dot(r0, v), ref, nullptr);
    if (!out.valid[i]) continue;
    if (std::fabs(landX[i]) <= 0.5 * b.width && std::fabs(landY[i]) <= 0.5 * b.height)
      splat(landX[i], landY[i], out.shadowCounts, &w2);
  }
  out.shadow.resize(S);
  out.shadowSigma.resize(S);
  for (std::size_t k = 0; k < S; ++k) {
    out.shadow[k] = ref[k] > 0 ? out.shadowCounts[k] / ref[k] : NAN;
    out.shadowSigma[k] = ref[k] > 0 ? std::sqrt(w2[k]) / ref[k] : NAN;
  }
  return out;
}

}  // namespace grin::flow
