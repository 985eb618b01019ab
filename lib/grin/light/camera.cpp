#include "grin/light/camera.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <set>

#include "grin/error.h"
#include "grin/geometry/geometry.h"
#include "grin/io/field.h"
#include "grin/light/source.h"
#include "grin/surface.h"

namespace grin {

// ---------------------------------------------------------------------------------------------
// Camera model

void Camera::validate() const {
  if (!(width >= 1 && width <= 16384 && height >= 1 && height <= 16384))
    throw Error("resolution: must be between 1 and 16384 pixels on each axis");
  if (!(samples >= 1)) throw Error("samples: must be at least 1");
  if (!(fovDeg > 0 && fovDeg < 180)) throw Error("fov: must be in (0, 180) degrees");
  const Vec3 f = lookAt - position;
  if (!(norm(f) > 0)) throw Error("look_at: must differ from the position");
  if (const std::string fault = upFault(); !fault.empty()) throw Error("up: " + fault);
  if (!(aperture >= 0)) throw Error("aperture: must be >= 0");
  if (!(focusDistance >= 0)) throw Error("focus_distance: must be >= 0");
  if (!(exposure >= 0)) throw Error("exposure: must be > 0 (or 0: automatic)");
}

std::string Camera::upFault() const {
  // The image's right vector is normalize(cross(f, up)): for unit vectors at an angle theta
  // the cross product carries a relative rounding error near 1e-16 / sin(theta), so below
  // sin(theta) = 1e-9 the frame would tilt by more than 1e-7. A zero `up` (or a view direction
  // that overflows) makes the sine NaN, and no frame either.
  if (!(norm(cross(normalize(lookAt - position), normalize(up))) >= 1e-9))
    return "\"up\" must not be parallel to the view direction";
  return {};
}

Seed Camera::ray(int px, int py, CounterRng& rng) const {
  const Vec3 f = normalize(lookAt - position);
  const Vec3 r = normalize(cross(f, up));
  const Vec3 u = cross(r, f);
  const double th = std::tan(0.5 * fovDeg * kPi / 180);
  const double aspect = double(width) / height;
  double jx = 0.5, jy = 0.5;
  if (jitter) {
    jx = rng.uniform();
    jy = rng.uniform();
  }
  const double sx = (2 * (px + jx) / width - 1) * th * aspect;
  const double sy = (1 - 2 * (py + jy) / height) * th;
  const Vec3 d = f + r * sx + u * sy;  // its component along f is 1
  Seed s;
  s.origin = position;
  s.direction = normalize(d);
  if (projection == Projection::ThinLens && aperture > 0) {
    const double fd = focusDistance > 0 ? focusDistance : norm(lookAt - position);
    const Vec3 focus = position + d * fd;  // on the plane in focus, perpendicular to f
    const double rr = aperture * std::sqrt(rng.uniform()), phi = 2 * kPi * rng.uniform();
    s.origin = position + r * (rr * std::cos(phi)) + u * (rr * std::sin(phi));
    s.direction = normalize(focus - s.origin);
  }
  return s;
}

// ---------------------------------------------------------------------------------------------
// Lights

LightSample PointLight::sample(const Vec3& x, CounterRng&) const {
  const Vec3 d = x - mP;
  const double dl = norm(d);
  const double c = dl > 0 ? std::clamp(dot(d, mAxis) / dl, -1.0, 1.0) : 1.0;
  return {mP, mI(std::acos(c))};
}

DiskLight::DiskLight(const Vec3& center, const Vec3& normal, double radius, double radiance)
    : DiskLight(center, normal, radius, AngularIntensity{}) {
  const double LA = radiance * kPi * radius * radius;
  mI = [LA](double theta) { return theta < 0.5 * kPi ? LA * std::cos(theta) : 0.0; };
}

DiskLight::DiskLight(const Vec3& center, const Vec3& normal, double radius, AngularIntensity intensity)
    : mC(center), mN(normalize(normal)), mR(radius), mI(std::move(intensity)) {
  mU = anyPerpendicular(mN);
  mV = cross(mN, mU);
}

LightSample DiskLight::sample(const Vec3& x, CounterRng& rng) const {
  const double rr = mR * std::sqrt(rng.uniform()), phi = 2 * kPi * rng.uniform();
  LightSample ls;
  ls.point = mC + mU * (rr * std::cos(phi)) + mV * (rr * std::sin(phi));
  const Vec3 d = x - ls.point;
  const double dl = norm(d);
  const double c = dl > 0 ? dot(mN, d) / dl : 0.0;
  // The element dA at y gives I(theta) dA / A toward x; over the density 1/A: I(theta).
  ls.intensity = c > 0 ? mI(std::acos(std::fmin(1.0, c))) : 0.0;
  return ls;
}

double DiskLight::pdf(const Vec3& x, const Vec3& y) const {
  const Vec3 d = x - y;
  const double d2 = norm2(d);
  const double c = dot(mN, d) / std::sqrt(d2);
  return c > 0 ? d2 / (c * kPi * mR * mR) : 0.0;  // (1 / A) d^2 / cos(theta_y)
}

bool DiskLight::seen(const Vec3& a, const Vec3& b, double& u, double& radiance) const {
  const Vec3 d = b - a;
  const double dn = dot(d, mN);
  if (!(dn < 0)) return false;  // only the emitting face, seen from the front
  const double t = dot(mC - a, mN) / dn;
  if (!(t > 0 && t <= 1)) return false;
  if (!(norm2(a + d * t - mC) <= mR * mR)) return false;
  const double c = -dn / norm(d);
  u = t;
  radiance = mI(std::acos(std::fmin(1.0, c))) / (kPi * mR * mR * c);
  return true;
}

// ---------------------------------------------------------------------------------------------
// Eye paths

const char* imagePartName(int part) {
  switch (part) {
    case DirectVision: return "direct_vision";
    case Caustic: return "caustic";
    case DirectLight: return "direct";
    case Secondary: return "secondary";
  }
  return "?";
}

std::vector<double> CameraImage::total() const {
  std::vector<double> t(parts[0].size(), 0.0);
  for (const auto& p : parts)
    for (std::size_t i = 0; i < p.size(); ++i) t[i] += p[i];
  return t;
}

namespace {

/// A diffuse surface point an eye path ended on, and what a unit of irradiance there is worth
/// at the camera: rho / pi * (Fresnel factors of the chain) * (n_obs / n_pt)^2.
struct EyeHit {
  Vec3 x, n;
  double weight = 0;
  double distance = 0;    ///< path length from the camera (for the pixel footprint)
  bool shadowed = false;  ///< direct light done by shadow rays (not from the direct map)
};

/// One sample's outcome: its surface points and the parts known without photon maps.
struct SampleResult {
  std::vector<EyeHit> hits;
  double directVision = 0, directShadow = 0;
  std::int64_t paths = 0, shadowRays = 0, dropped = 0;
};

/// The decision an eye path takes for a branch: the refracted direction normalised (light paths
/// take it as surfaceBranches gives it, unit to a few ulp). Either is within the tracer's
/// tolerance of a unit vector, but they differ in the last bit, and a last bit changes where a
/// path goes later (a reflection drawn for a refraction): the rendered images are those of the
/// normalised direction.
SurfaceDecision eyeBranch(const SurfaceDecision& b) {
  SurfaceDecision d = b;
  if (b.action == SurfaceAction::Transmit) d.direction = normalize(b.direction);
  return d;
}

class EyePathTracer {
 public:
  EyePathTracer(const Camera& cam, const RenderInputs& in, const RenderSettings& s)
      : mCam(cam), mIn(in), mS(s), mTracer(in.world, in.bounds, traceSettings(in)) {
    for (const auto& l : in.lights)
      if (l->visible()) mVisible.push_back(l.get());
    const Geometry* g = in.world.geometry.get();
    const int m = g ? g->mediumAt(cam.position, in.world.ambient) : in.world.ambient;
    mNobs = in.world.media[m]->index(cam.position);
    if (!(mNobs > 0)) throw Error("camera \"" + cam.name + "\": no valid refractive index at its position");
    for (const auto& med : in.world.media) mHomogeneous.push_back(isHomogeneous(*med));
    mScale = in.bounds.diagonal();
  }

  const Tracer& tracer() const { return mTracer; }

  void sample(std::uint64_t pixel, int px, int py, int s, SampleResult& out) const {
    CounterRng rng(mS.seed, pixel * static_cast<std::uint64_t>(mCam.samples) + s);
    struct Branch {
      Seed seed;
      double weight;
      int specular;
      double base;  // path length before the branch's origin
    };
    std::vector<Branch> stack{{mCam.ray(px, py, rng), 1.0, 0, 0.0}};
    int branches = 1;
    const Geometry* geometry = mIn.world.geometry.get();
    while (!stack.empty()) {
      const Branch b = stack.back();
      stack.pop_back();
      ++out.paths;
      double w = b.weight;
      int specular = b.specular;
      std::vector<double> weights{w};  // the path's weight after each surface event
      std::vector<std::pair<std::size_t, Branch>> pushed;  // (event ordinal, reflected branch)
      std::vector<std::pair<std::size_t, double>> emissions;  // (event ordinal, radiance at the camera)
      // Arc length and medium after each event, for Beer-Lambert along the path.
      std::vector<double> eventS{0.0};
      std::vector<int> eventMedium{geometry ? geometry->mediumAt(b.seed.origin, mIn.world.ambient) : mIn.world.ambient};
      bool diffuse = false, dropped = false;
      SurfaceInteraction dh;
      auto onSurface = [&](const SurfaceInteraction& h) {
        SurfaceDecision d;
        w *= transmission(h.mediumFrom, h.state.s - eventS.back());
        if (h.entering && h.objectIndex < static_cast<int>(mIn.objectRadiance.size()) &&
            mIn.objectRadiance[h.objectIndex] > 0) {
          const double f = mNobs / h.n1;  // an emitting face seen from outside
          emissions.push_back({weights.size(), w * mIn.objectRadiance[h.objectIndex] * f * f});
        }
        // The surface's physics (surfaceBranches); the rules here: a diffuse point ends the path
        // (its light comes from the photon maps), and a dielectric's two branches are split
        // (both followed, each with its weight) or one is drawn by weight.
        const SurfaceBranches surface = surfaceBranches(h);
        if (surface.specular() && ++specular > mS.maxSpecular) {
          dropped = true;
          d.event = SurfaceEvent::Absorbed;
          d.reason = Termination::HitAbsorber;
        } else if (surface.count() == 2 && mS.fresnel == FresnelMode::Split && branches < mS.maxBranches) {
          const SurfaceBranch first = surface.branch(0), t = surface.branch(1);
          if (first.weight > 0) {
            ++branches;
            const Vec3& rd = first.direction;
            Seed rs{h.point + rd * (1e-7 * mScale), rd, h.wavelength};
            pushed.push_back({weights.size(), Branch{rs, w * first.weight, specular, b.base + h.state.s}});
          }
          w *= t.weight;
          d = eyeBranch(t);
        } else {
          d = eyeBranch(surface.drawn(rng));
          if (d.event == SurfaceEvent::Diffuse) {
            diffuse = true;
            dh = h;
          }
        }
        weights.push_back(w);
        eventS.push_back(h.state.s);
        eventMedium.push_back(d.action == SurfaceAction::Transmit ? h.mediumTo : h.mediumFrom);
        return d;
      };
      const RayPath path = mTracer.trace(b.seed, onSurface);

      // Direct vision: the first emitter along the path (curved segments as recorded chords).
      std::size_t eventsBefore = weights.size();  // all events happened unless an emitter cut in
      if (!mVisible.empty()) {
        std::size_t events = 0;
        for (std::size_t i = 0; i + 1 < path.r.size(); ++i) {
          if (path.event[i] != 0) ++events;
          double best = INFINITY, Le = 0;
          for (const ShadowLight* l : mVisible) {
            double u, L;
            if (l->seen(path.r[i], path.r[i + 1], u, L) && u < best) {
              best = u;
              Le = L;
            }
          }
          if (std::isfinite(best)) {
            const double npt = path.n[i] + best * (path.n[i + 1] - path.n[i]);
            const double f = mNobs / npt;
            const std::size_t k = std::min(events, weights.size() - 1);
            const double s = path.s[i] + best * (path.s[i + 1] - path.s[i]);
            out.directVision += weights[k] * transmission(eventMedium[k], s - eventS[k]) * Le * f * f;
            eventsBefore = events;
            diffuse = false;  // the emitter hides what lies beyond
            break;
          }
        }
      }
      for (const auto& p : pushed)
        if (p.first <= eventsBefore) stack.push_back(p.second);
      for (const auto& e : emissions)
        if (e.first <= eventsBefore) out.directVision += e.second;
      if (dropped) ++out.dropped;
      if (!diffuse) continue;

      // The diffuse point: L = rho E / pi, seen through the chain with the n^2 law.
      EyeHit hit;
      hit.x = dh.point;
      hit.n = dh.normal;
      const double f = mNobs / dh.n1;
      hit.weight = weights.back() * dh.object->albedo / kPi * f * f;
      hit.distance = b.base + dh.state.s;
      if (mS.shadowRays && !mIn.lights.empty() && mHomogeneous[dh.mediumFrom]) {
        // Straight lines in one homogeneous medium: aim at the lights.
        hit.shadowed = true;
        double E = 0;
        auto unblocked = [&](const Vec3& y) {
          SurfaceHit sh;
          ++out.shadowRays;
          return !(geometry && geometry->intersect(hit.x, y, sh, StartSurface{dh.objectIndex, 1e-7 * mScale}) &&
                   sh.u < 1 - 1e-9);
        };
        for (const auto& l : mIn.lights) {
          const bool mis = mS.mis && l->visible();
          // Light sampling: E = I cos / d^2 (I over the density of the point).
          const LightSample ls = l->sample(hit.x, rng);
          const Vec3 d = ls.point - hit.x;
          const double dist = norm(d);
          const double c = dist > 0 ? dot(d, hit.n) / dist : 0.0;
          if (c > 0 && ls.intensity > 0 && unblocked(ls.point)) {
            double wl = 1;
            if (mis) {
              const double pl = l->pdf(hit.x, ls.point), pb = c / kPi;
              wl = pl * pl / (pl * pl + pb * pb);
            }
            E += wl * ls.intensity * c / (dist * dist) * transmission(dh.mediumFrom, dist);
          }
          if (!mis) continue;
          // BSDF sampling: a cosine-weighted direction; if it meets the light, E = pi L.
          const double u1 = rng.uniform(), u2 = rng.uniform();
          const double rr = std::sqrt(u1), phi = 2 * kPi * u2;
          const Vec3 t1 = anyPerpendicular(hit.n), t2 = cross(hit.n, t1);
          const Vec3 w = t1 * (rr * std::cos(phi)) + t2 * (rr * std::sin(phi)) + hit.n * std::sqrt(1 - u1);
          const Vec3 far = hit.x + w * mIn.bounds.exitDistance(hit.x, w);
          double u, Le;
          if (l->seen(hit.x, far, u, Le)) {
            const Vec3 y = hit.x + (far - hit.x) * u;
            if (unblocked(y)) {
              const double pb = dot(w, hit.n) / kPi, pl = l->pdf(hit.x, y);
              E += kPi * Le * pb * pb / (pb * pb + pl * pl) * transmission(dh.mediumFrom, norm(y - hit.x));
            }
          }
        }
        out.directShadow += hit.weight * E;
      }
      out.hits.push_back(hit);
    }
  }

 private:
  /// Beer-Lambert over arc length s in medium m.
  double transmission(int m, double s) const {
    if (m < 0 || m >= static_cast<int>(mIn.absorption.size()) || !(mIn.absorption[m] > 0)) return 1.0;
    return std::exp(-mIn.absorption[m] * std::fmax(0.0, s));
  }
  static TraceSettings traceSettings(const RenderInputs& in) {
    TraceSettings t = in.trace;
    t.record = false;
    for (const auto& l : in.lights)
      if (l->visible()) t.record = true;  // direct vision reads the path's points
    return t;
  }
  const Camera& mCam;
  const RenderInputs& mIn;
  const RenderSettings& mS;
  Tracer mTracer;
  std::vector<const ShadowLight*> mVisible;
  std::vector<bool> mHomogeneous;
  double mNobs = 1, mScale = 1;
};

/// Runs body(pixel) for every pixel on the settings' threads, with progress, `tracer` prepared
/// first on those threads (Tracer::prepare).
template <class Body>
void forPixels(std::size_t pixels, int threads, const RenderProgress& progress, const Tracer& tracer,
               const Body& body) {
  std::atomic<std::size_t> done{0};
  std::mutex mutex;
  const std::size_t every = std::max<std::size_t>(1, pixels / 100);
  tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tracer.prepare();
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, pixels), [&](const tbb::blocked_range<std::size_t>& r) {
      for (std::size_t i = r.begin(); i != r.end(); ++i) {
        body(i);
        const std::size_t d = ++done;
        if (progress && (d % every == 0 || d == pixels)) {
          std::lock_guard<std::mutex> lock(mutex);
          progress(d, pixels);
        }
      }
    });
  });
}

CameraImage emptyImage(const Camera& c) {
  CameraImage img;
  img.width = c.width;
  img.height = c.height;
  for (auto& p : img.parts) p.assign(std::size_t(c.width) * c.height, 0.0);
  return img;
}

/// Angle one pixel spans (radians, at the image centre): footprint = path length x this.
double pixelAngle(const Camera& c) { return 2 * std::tan(0.5 * c.fovDeg * kPi / 180) / c.height; }

/// Per pixel, the sums over its eye samples of one part's value and of its square.
struct SampleSpread {
  std::vector<double> s1, s2;
  explicit SampleSpread(std::size_t pixels) : s1(pixels, 0.0), s2(pixels, 0.0) {}
  void add(std::size_t p, double v) {
    s1[p] += v;
    s2[p] += v * v;
  }
  /// Variance of the pixel's mean over n samples (0 for one sample: unknown).
  double variance(std::size_t p, int n) const {
    if (n < 2) return 0;
    return std::fmax(0.0, s2[p] - s1[p] * s1[p] / n) / (double(n) * (n - 1));
  }
};

/// Radius figures of a part from (radius, footprint) of its points with photons.
void radiusFigures(PartConvergence& c, std::vector<std::pair<double, double>>& rf) {
  if (rf.empty()) return;
  std::vector<double> r(rf.size()), q(rf.size());
  std::size_t large = 0;
  for (std::size_t i = 0; i < rf.size(); ++i) {
    r[i] = rf[i].first;
    q[i] = rf[i].second > 0 ? rf[i].first / rf[i].second : INFINITY;
    if (q[i] > kLargeRadius) ++large;
  }
  const std::size_t mid = r.size() / 2;
  c.radiusMin = *std::min_element(r.begin(), r.end());
  c.radiusMax = *std::max_element(r.begin(), r.end());
  std::nth_element(r.begin(), r.begin() + mid, r.end());
  c.radiusMedian = r[mid];
  std::nth_element(q.begin(), q.begin() + mid, q.end());
  c.footprintRatio = q[mid];
  c.largeRadiusFraction = double(large) / rf.size();
}

/// Relative noise of an image part: (sum over pixels of sigma) / (sum of the values).
double relativeNoise(const std::vector<double>& value, const std::vector<double>& sigma2) {
  double v = 0, e = 0;
  for (std::size_t p = 0; p < value.size(); ++p) {
    v += value[p];
    e += std::sqrt(sigma2[p]);
  }
  return v > 0 ? e / v : 0.0;
}

double meanOf(const std::vector<double>& v) {
  double m = 0;
  for (double x : v) m += x;
  return v.empty() ? 0.0 : m / v.size();
}

// Pixels split over processes -------------------------------------------------------------------
// Fixed tiles of kCameraTile x kCameraTile pixels, numbered row by row; tile t belongs to process
// t mod ranks (neighbouring tiles cost alike: the round robin balances them). A process's pixels
// are its tiles' pixels in tile order, each tile row by row: the order in which its values
// travel. A pixel's values depend only on its index and the seed, so the split changes none.

class PixelSplit {
 public:
  PixelSplit(const Camera& c, const ProcessShare& share)
      : mW(c.width), mH(c.height), mAcross((c.width + kCameraTile - 1) / kCameraTile),
        mDown((c.height + kCameraTile - 1) / kCameraTile), mRank(share.split() ? share.rank : 0),
        mRanks(share.split() ? share.ranks : 1) {
    if (mRank < 0 || mRank >= mRanks) throw Error("camera: process " + std::to_string(mRank) + " of " + std::to_string(mRanks));
    mMine = pixelsOf(mRank);
  }
  int tiles() const { return mAcross * mDown; }
  int ranks() const { return mRanks; }
  int rank() const { return mRank; }
  int owner(int tile) const { return tile % mRanks; }
  /// Appends the pixels of tile t, row by row.
  void tilePixels(int t, std::vector<std::size_t>& out) const {
    const int x0 = (t % mAcross) * kCameraTile, y0 = (t / mAcross) * kCameraTile;
    for (int y = y0; y < std::min(mH, y0 + kCameraTile); ++y)
      for (int x = x0; x < std::min(mW, x0 + kCameraTile); ++x) out.push_back(std::size_t(y) * mW + x);
  }
  std::vector<std::size_t> pixelsOf(int r) const {
    std::vector<std::size_t> out;
    for (int t = r; t < tiles(); t += mRanks) tilePixels(t, out);
    return out;
  }
  const std::vector<std::size_t>& mine() const { return mMine; }

 private:
  int mW, mH, mAcross, mDown, mRank, mRanks;
  std::vector<std::size_t> mMine;
};

/// Sums over every pixel of the image, formed in a fixed order whatever the processes: per tile
/// (its pixels row by row) by the tile's owner, then over the tiles in tile order on every
/// process. `f(pixels of a tile, sums)` adds the tile's pixels into sums[0..k).
template <class F>
std::vector<double> tileTotals(const PixelSplit& split, const ProcessShare& share, int k, const F& f) {
  std::vector<double> perTile(std::size_t(split.tiles()) * k, 0.0);
  std::vector<std::size_t> px;
  std::string mine;
  for (int t = split.rank(); t < split.tiles(); t += split.ranks()) {
    px.clear();
    split.tilePixels(t, px);
    double* sums = perTile.data() + std::size_t(t) * k;
    f(px, sums);
    for (int j = 0; j < k; ++j) putBytes(mine, sums[j]);
  }
  if (split.ranks() > 1) {
    const std::vector<std::string> all = share.allgather(mine);
    if (all.size() != std::size_t(split.ranks())) throw Error("camera exchange: messages of " + std::to_string(all.size()) + " processes");
    for (int r = 0; r < split.ranks(); ++r) {
      if (r == split.rank()) continue;
      ByteReader in{all[r]};
      for (int t = r; t < split.tiles(); t += split.ranks())
        for (int j = 0; j < k; ++j) perTile[std::size_t(t) * k + j] = in.get<double>();
    }
  }
  std::vector<double> total(k, 0.0);
  for (int t = 0; t < split.tiles(); ++t)
    for (int j = 0; j < k; ++j) total[j] += perTile[std::size_t(t) * k + j];
  return total;
}

/// Counts summed over the processes (integers: the order does not matter), on every process.
std::vector<std::int64_t> sumCounts(const PixelSplit& split, const ProcessShare& share, std::vector<std::int64_t> c) {
  if (split.ranks() <= 1) return c;
  std::string mine;
  for (std::int64_t v : c) putBytes(mine, v);
  const std::vector<std::string> all = share.allgather(mine);
  if (all.size() != std::size_t(split.ranks())) throw Error("camera exchange: messages of " + std::to_string(all.size()) + " processes");
  std::fill(c.begin(), c.end(), 0);
  for (const std::string& m : all) {
    ByteReader in{m};
    for (std::int64_t& v : c) v += in.get<std::int64_t>();
  }
  return c;
}

/// The values of every process's pixels on rank 0: per pixel of this process (in its order) the
/// entry of each array, then each list whole (radii: the figures drawn from them do not depend
/// on their order). On rank 0 the other processes' pixels are filled in and their lists appended.
void gatherPixels(const PixelSplit& split, const ProcessShare& share, const std::vector<std::vector<double>*>& arrays,
                  const std::vector<std::vector<std::pair<double, double>>*>& lists) {
  if (split.ranks() <= 1) return;
  std::string mine;
  for (std::size_t p : split.mine())
    for (const auto* a : arrays) putBytes(mine, (*a)[p]);
  for (const auto* l : lists) {
    putBytes(mine, static_cast<std::uint64_t>(l->size()));
    for (const auto& v : *l) {
      putBytes(mine, v.first);
      putBytes(mine, v.second);
    }
  }
  const std::vector<std::string> all = share.toRoot(mine);
  if (all.empty()) return;  // not rank 0
  if (all.size() != std::size_t(split.ranks())) throw Error("camera exchange: messages of " + std::to_string(all.size()) + " processes");
  for (int r = 0; r < split.ranks(); ++r) {
    if (r == split.rank()) continue;
    ByteReader in{all[r]};
    for (std::size_t p : split.pixelsOf(r))
      for (auto* a : arrays) (*a)[p] = in.get<double>();
    for (auto* l : lists) {
      const auto n = in.get<std::uint64_t>();
      if (n > (all[r].size() - in.at) / (2 * sizeof(double))) throw Error("camera exchange: a truncated message");
      for (std::uint64_t j = 0; j < n; ++j) {
        const double a = in.get<double>();
        l->push_back({a, in.get<double>()});
      }
    }
  }
}

}  // namespace

bool needsDirectMap(const RenderInputs& in, const RenderSettings& s) {
  if (!s.shadowRays || in.lights.empty()) return true;
  for (const auto& m : in.world.media)
    if (!isHomogeneous(*m)) return true;
  return false;
}

CameraImage renderCamera(const Camera& camera, const RenderInputs& in, const RenderSettings& s,
                         const RenderProgress& progress) {
  camera.validate();
  const auto t0 = std::chrono::steady_clock::now();
  const EyePathTracer eye(camera, in, s);
  CameraImage img = emptyImage(camera);
  const std::size_t pixels = img.parts[0].size();
  const double pixAngle = pixelAngle(camera);
  std::vector<std::array<std::int64_t, 5>> counts(pixels, {0, 0, 0, 0, 0});
  std::vector<SampleSpread> spread(kImageParts, SampleSpread(pixels));
  // Photon noise per pixel (relative sd of a k-nearest estimate: 1/sqrt(k-2), or 1/sqrt(found)).
  std::array<std::vector<double>, kImageParts> photonSd;
  for (auto& v : photonSd) v.assign(pixels, 0.0);
  // (radius, footprint) of each lookup that found photons, per part, per pixel (merged after).
  std::vector<std::array<std::vector<std::pair<double, double>>, kImageParts>> radii(pixels);
  // This process's pixels (all of them in a run of one process).
  const PixelSplit split(camera, s.share);
  const std::vector<std::size_t>& mine = split.mine();
  forPixels(mine.size(), s.threads, progress, eye.tracer(), [&](std::size_t i) {
    const std::size_t p = mine[i];
    const int px = static_cast<int>(p % camera.width), py = static_cast<int>(p / camera.width);
    double sum[kImageParts] = {0, 0, 0, 0};
    auto& c = counts[p];
    SampleResult r;
    for (int k = 0; k < camera.samples; ++k) {
      r = SampleResult{};
      eye.sample(p, px, py, k, r);
      double v[kImageParts] = {r.directVision, 0, r.directShadow, 0};
      for (const EyeHit& h : r.hits) {
        if (!in.maps) continue;
        auto look = [&](const PhotonMap& m, const DensitySettings& d, int part) {
          const IrradianceEstimate e = m.irradiance(h.x, h.n, d);
          const double L = h.weight * e.irradiance;
          v[part] += L;
          if (e.photons > 0) {
            const int dof = e.photons == std::max(2, d.k) ? e.photons - 2 : e.photons;
            photonSd[part][p] += L / std::sqrt(std::max(1, dof));
            radii[p][part].push_back({e.radius, h.distance * pixAngle});
          }
        };
        look(in.maps->caustic, s.caustic, Caustic);
        look(in.maps->global, s.global, Secondary);
        c[3] += 2;
        if (!h.shadowed) {
          look(in.maps->direct, s.direct, DirectLight);
          ++c[3];
        }
      }
      for (int q = 0; q < kImageParts; ++q) {
        sum[q] += v[q];
        spread[q].add(p, v[q]);
      }
      c[0] += r.paths;
      c[1] += static_cast<std::int64_t>(r.hits.size());
      c[2] += r.shadowRays;
      c[4] += r.dropped;
    }
    for (int k = 0; k < kImageParts; ++k) {
      img.parts[k][p] = sum[k] / camera.samples;
      photonSd[k][p] /= camera.samples;  // the samples of a pixel share photons: not independent
    }
  });
  std::vector<std::int64_t> counted(5, 0);
  for (std::size_t p : mine)
    for (int k = 0; k < 5; ++k) counted[k] += counts[p][k];
  counted = sumCounts(split, s.share, counted);
  img.eyePaths = counted[0];
  img.diffuseHits = counted[1];
  img.shadowRays = counted[2];
  img.mapLookups = counted[3];
  img.droppedPaths = counted[4];
  // Per part and pixel: the spread of the eye samples and the photons' noise; with the radii,
  // gathered on rank 0, which forms the figures over the whole image.
  std::array<std::vector<double>, kImageParts> vs;
  std::array<std::vector<std::pair<double, double>>, kImageParts> rf;
  for (int q = 0; q < kImageParts; ++q) {
    vs[q].assign(pixels, 0.0);
    for (std::size_t p : mine) {
      vs[q][p] = spread[q].variance(p, camera.samples);
      rf[q].insert(rf[q].end(), radii[p][q].begin(), radii[p][q].end());
    }
  }
  std::vector<std::vector<double>*> arrays;
  std::vector<std::vector<std::pair<double, double>>*> lists;
  for (int q = 0; q < kImageParts; ++q) {
    arrays.push_back(&img.parts[q]);
    arrays.push_back(&vs[q]);
    arrays.push_back(&photonSd[q]);
    lists.push_back(&rf[q]);
  }
  gatherPixels(split, s.share, arrays, lists);
  for (int q = 0; q < kImageParts; ++q) {
    PartConvergence& cv = img.convergence[q];
    cv.photonMap = in.maps && q != DirectVision;
    cv.mean = meanOf(img.parts[q]);
    std::vector<double> vp(pixels);
    for (std::size_t p = 0; p < pixels; ++p) vp[p] = photonSd[q][p] * photonSd[q][p];
    cv.noiseSamples = relativeNoise(img.parts[q], vs[q]);
    cv.noisePhotons = relativeNoise(img.parts[q], vp);
    img.photonSigma[q] = photonSd[q];
    cv.points = static_cast<std::int64_t>(rf[q].size());
    radiusFigures(cv, rf[q]);
  }
  img.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return img;
}

CameraImage renderCameraProgressive(const Camera& camera, const RenderInputs& in,
                                    const RenderSettings& s, int passes, double alpha,
                                    double initialRadius,
                                    const std::function<PhotonList(int pass)>& passPhotons,
                                    const RenderProgress& progress) {
  if (passes < 1) throw Error("progressive: at least one pass");
  if (!(initialRadius > 0)) throw Error("progressive: the initial radius must be > 0");
  ProgressiveSettings p;
  p.passes = passes;
  p.alpha = alpha;
  p.radius = initialRadius;
  return renderCameraProgressive(camera, in, s, p, passPhotons, progress);
}

CameraImage renderCameraProgressive(const Camera& camera, const RenderInputs& in,
                                    const RenderSettings& s, const ProgressiveSettings& ps,
                                    const std::function<PhotonList(int pass)>& passPhotons,
                                    const RenderProgress& progress) {
  camera.validate();
  if (!(ps.alpha > 0 && ps.alpha < 1)) throw Error("progressive: alpha must be in (0, 1)");
  if (!(ps.radius >= 0)) throw Error("progressive: the initial radius must be > 0 (or 0: automatic)");
  if (ps.passes < 0) throw Error("progressive: passes must be >= 0");
  if (ps.passes == 0 && !(ps.quality > 0) && !(ps.seconds > 0))
    throw Error("progressive: a number of passes, a quality or a time budget is needed");
  if (ps.startK < 2) throw Error("progressive: start_k must be at least 2");
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  const EyePathTracer eye(camera, in, s);
  CameraImage img = emptyImage(camera);
  const std::size_t pixels = img.parts[0].size();
  const double pixAngle = pixelAngle(camera);
  const int maps3[3] = {Caustic, DirectLight, Secondary};  // the parts the three maps feed
  const DensitySettings* dens[3] = {&s.caustic, &s.direct, &s.global};

  // The eye pass: every sample's surface points, fixed for all photon passes.
  struct Point {
    EyeHit hit;
    int sample = 0;
    ProgressivePoint q[3];  // caustic, direct, global
  };
  std::vector<std::vector<Point>> points(pixels);
  std::vector<std::array<std::int64_t, 4>> counts(pixels, {0, 0, 0, 0});
  std::vector<SampleSpread> spread(kImageParts, SampleSpread(pixels));
  std::vector<std::vector<double>> shadowSample(pixels);  // shadow-ray direct light per sample
  // This process's pixels (all of them in a run of one process).
  const PixelSplit split(camera, s.share);
  const std::vector<std::size_t>& mine = split.mine();
  forPixels(mine.size(), s.threads, {}, eye.tracer(), [&](std::size_t i) {
    const std::size_t p = mine[i];
    const int px = static_cast<int>(p % camera.width), py = static_cast<int>(p / camera.width);
    double dv = 0, dl = 0;
    shadowSample[p].assign(camera.samples, 0.0);
    for (int k = 0; k < camera.samples; ++k) {
      SampleResult r;
      eye.sample(p, px, py, k, r);
      dv += r.directVision;
      dl += r.directShadow;
      spread[DirectVision].add(p, r.directVision);
      shadowSample[p][k] = r.directShadow;
      for (const EyeHit& h : r.hits) {
        Point pt;
        pt.hit = h;
        pt.sample = k;
        for (ProgressivePoint& q : pt.q) {
          q.x = h.x;
          q.n = h.n;
          q.radius = ps.radius;
        }
        points[p].push_back(pt);
      }
      counts[p][0] += r.paths;
      counts[p][1] += static_cast<std::int64_t>(r.hits.size());
      counts[p][2] += r.shadowRays;
      counts[p][3] += r.dropped;
    }
    img.parts[DirectVision][p] = dv / camera.samples;
    img.parts[DirectLight][p] = dl / camera.samples;
  });
  // Counts over every process, and whether any point reads the direct map.
  std::vector<std::int64_t> counted(5, 0);
  for (std::size_t p : mine) {
    for (int k = 0; k < 4; ++k) counted[k] += counts[p][k];
    for (const Point& pt : points[p]) counted[4] += !pt.hit.shadowed;
  }
  counted = sumCounts(split, s.share, counted);
  img.eyePaths = counted[0];
  img.diffuseHits = counted[1];
  img.shadowRays = counted[2];
  img.droppedPaths = counted[3];
  const bool readsDirect = counted[4] > 0;

  // Photon passes: each point's radius shrinks as its statistics grow. Per pixel and map, the
  // sums of the passes' own estimates and of their squares give the noise of their mean.
  std::array<std::vector<double>, 3> e1, e2;
  for (int m = 0; m < 3; ++m) {
    e1[m].assign(pixels, 0.0);
    e2[m].assign(pixels, 0.0);
  }
  const double fallback = 0.05 * in.bounds.diagonal();  // automatic radius without photons near
  // The quality test's sums over the pixels (tileTotals: the same on every process): the mean
  // of the parts known without photons, fixed after the eye pass (computed when first needed),
  // and per map after `passes`: the sum of the passes' estimates, of their means and of the
  // noise of their means (relative noise of the part: the last over the second).
  std::vector<double> exact;
  auto passSums = [&](int passes) {
    return tileTotals(split, s.share, 9, [&](const std::vector<std::size_t>& px, double* o) {
      for (int m = 0; m < 3; ++m)
        for (std::size_t p : px) {
          const double a = e1[m][p] / passes;
          o[3 * m] += e1[m][p];
          o[3 * m + 1] += a;
          o[3 * m + 2] += std::sqrt(std::fmax(0.0, e2[m][p] / passes - a * a) / (passes - 1));
        }
    });
  };
  const int limit = ps.passes > 0 ? ps.passes : ps.maxPasses;
  for (int i = 0;; ++i) {
    const double tPass = elapsed();
    const PhotonMaps maps = PhotonMaps::build(passPhotons(i), readsDirect);
    const PhotonMap* map[3] = {&maps.caustic, &maps.direct, &maps.global};
    for (int m = 0; m < 3; ++m) {
      img.passMapPhotons[m] = std::max(img.passMapPhotons[m], map[m]->size());
      img.passMapBytes[m] = std::max(img.passMapBytes[m], map[m]->memoryBytes());
    }
    forPixels(mine.size(), s.threads, {}, eye.tracer(), [&](std::size_t j) {
      const std::size_t p = mine[j];
      double e[3] = {0, 0, 0};
      for (Point& pt : points[p])
        for (int m = 0; m < 3; ++m) {
          if (m == 1 && pt.hit.shadowed) continue;
          ProgressivePoint& q = pt.q[m];
          if (i == 0 && ps.radius <= 0) {
            // Automatic start: the distance of the startK-th nearest photon of this pass.
            DensitySettings d = *dens[m];
            d.k = ps.startK;
            if (!std::isfinite(d.maxRadius)) d.maxRadius = fallback;
            const double r = map[m]->irradiance(q.x, q.n, d).radius;
            q.radius = r > 0 ? r : d.maxRadius;
          }
          e[m] += pt.hit.weight * progressiveUpdate(q, *map[m], ps.alpha, *dens[m]);
        }
      for (int m = 0; m < 3; ++m) {
        const double v = e[m] / camera.samples;
        e1[m][p] += v;
        e2[m][p] += v * v;
      }
    });
    img.mapLookups += 2 * img.diffuseHits;
    if (readsDirect) img.mapLookups += img.diffuseHits;
    const int done = i + 1;
    img.passes = done;
    if (progress) progress(std::size_t(done), std::size_t(limit));
    if (ps.passes > 0) {
      if (done >= ps.passes) {
        img.stopReason = "passes";
        break;
      }
      continue;
    }
    if (done >= ps.maxPasses) {
      img.stopReason = "max_passes";
      break;
    }
    const double now = elapsed();
    bool timeUp = ps.seconds > 0 && now + (now - tPass) > ps.seconds;
    if (ps.seconds > 0 && s.agree) timeUp = s.agree(timeUp);  // one verdict for every process
    if (timeUp) {
      img.stopReason = "time";
      break;
    }
    if (done >= std::max(2, ps.minPasses) && ps.quality > 0) {
      // Parts below 1% of the image's mean radiance are not held to the target.
      if (exact.empty())
        exact = tileTotals(split, s.share, 2, [&](const std::vector<std::size_t>& px, double* o) {
          for (std::size_t p : px) o[0] += img.parts[DirectVision][p];
          for (std::size_t p : px) o[1] += img.parts[DirectLight][p];
        });
      const std::vector<double> sums = passSums(done);
      double total = exact[0] / double(pixels) + exact[1] / double(pixels), part[3];
      for (int m = 0; m < 3; ++m) {
        part[m] = sums[3 * m] / (double(pixels) * done);
        total += part[m];
      }
      bool met = true;
      for (int m = 0; m < 3 && met; ++m) {
        const double v = sums[3 * m + 1], e = sums[3 * m + 2];
        if (part[m] > 0.01 * total && (v > 0 ? e / v : 0.0) > ps.quality) met = false;
      }
      if (met) {
        img.stopReason = "quality";
        break;
      }
    }
  }

  // The image, the spread of its eye samples, the photons' noise and the radii reached: per
  // pixel of this process, then gathered on rank 0, which forms the figures over the image.
  const int done = img.passes;
  std::array<std::vector<std::pair<double, double>>, 3> rf;
  std::array<std::vector<double>, kImageParts> vs, vp;
  for (int q = 0; q < kImageParts; ++q) {
    vs[q].assign(pixels, 0.0);
    vp[q].assign(pixels, 0.0);
  }
  for (std::size_t p : mine) {
    std::vector<std::array<double, 3>> perSample(camera.samples, {0, 0, 0});
    for (const Point& pt : points[p])
      for (int m = 0; m < 3; ++m) {
        if (m == 1 && pt.hit.shadowed) continue;
        perSample[pt.sample][m] += pt.hit.weight * pt.q[m].irradiance();
        if (pt.q[m].photons > 0) rf[m].push_back({pt.q[m].radius, pt.hit.distance * pixAngle});
      }
    for (int k = 0; k < camera.samples; ++k) {
      for (int m = 0; m < 3; ++m) {
        const double v = perSample[k][m] + (m == 1 ? shadowSample[p][k] : 0.0);
        if (m != 1) img.parts[maps3[m]][p] += perSample[k][m] / camera.samples;
        else img.parts[DirectLight][p] += perSample[k][m] / camera.samples;
        spread[maps3[m]].add(p, v);
      }
    }
    for (int q = 0; q < kImageParts; ++q) {
      const int m = q == Caustic ? 0 : q == DirectLight ? 1 : q == Secondary ? 2 : -1;
      vs[q][p] = spread[q].variance(p, camera.samples);
      if (m >= 0 && done > 1) {
        const double a = e1[m][p] / done;
        vp[q][p] = std::fmax(0.0, e2[m][p] / done - a * a) / (done - 1);
      }
    }
  }
  std::vector<std::vector<double>*> arrays;
  for (int q = 0; q < kImageParts; ++q) {
    arrays.push_back(&img.parts[q]);
    arrays.push_back(&vs[q]);
    arrays.push_back(&vp[q]);
  }
  gatherPixels(split, s.share, arrays, {&rf[0], &rf[1], &rf[2]});
  for (int q = 0; q < kImageParts; ++q) {
    PartConvergence& cv = img.convergence[q];
    const int m = q == Caustic ? 0 : q == DirectLight ? 1 : q == Secondary ? 2 : -1;
    cv.photonMap = m >= 0 && (m != 1 || readsDirect);
    cv.mean = meanOf(img.parts[q]);
    cv.noiseSamples = relativeNoise(img.parts[q], vs[q]);
    cv.noisePhotons = relativeNoise(img.parts[q], vp[q]);
    img.photonSigma[q].resize(pixels);
    for (std::size_t p = 0; p < pixels; ++p) img.photonSigma[q][p] = std::sqrt(vp[q][p]);
    if (m >= 0) {
      cv.points = static_cast<std::int64_t>(rf[m].size());
      radiusFigures(cv, rf[m]);
    }
  }
  img.seconds = elapsed();
  return img;
}

// ---------------------------------------------------------------------------------------------
// Scene files (docs/rendering.md): "cameras" and "camera_settings"

namespace {

Camera cameraFromJson(const Field& f, std::size_t i) {
  f.allowOnly({"name", "type", "position", "look_at", "up", "fov_deg", "resolution", "samples",
               "exposure", "aperture", "focus_distance", "jitter"});
  Camera c;
  c.name = f.has("name") ? f.at("name").string() : "camera" + std::to_string(i);
  if (c.name.empty() || c.name.find_first_of("/\\") != std::string::npos || c.name[0] == '.')
    f.at("name").fail("must be a plain file name (no '/', not starting with '.')");
  const std::string type = f.has("type") ? f.at("type").string() : std::string("pinhole");
  if (type == "pinhole") c.projection = Projection::Pinhole;
  else if (type == "thin_lens") c.projection = Projection::ThinLens;
  else f.at("type").fail("unknown camera type \"" + type + "\" (known: pinhole, thin_lens)");
  c.position = f.at("position").vec3();
  c.lookAt = f.at("look_at").vec3();
  if (!(norm(c.lookAt - c.position) > 0)) f.at("look_at").fail("must differ from /position");
  c.up = f.directionOr("up", {0, 1, 0});
  if (const std::string fault = c.upFault(); !fault.empty()) (f.has("up") ? f.at("up") : f).fail(fault);
  if (f.has("fov_deg")) {
    c.fovDeg = f.at("fov_deg").number();
    if (!(c.fovDeg > 0 && c.fovDeg < 180)) f.at("fov_deg").fail("must be in (0, 180)");
  }
  if (f.has("resolution")) {
    const Field r = f.at("resolution");
    if (!r.value().is_array() || r.value().size() != 2)
      r.fail("must be [width, height], got " + describe(r.value()));
    c.width = static_cast<int>(r.at(std::size_t(0)).integer(1, 16384));
    c.height = static_cast<int>(r.at(std::size_t(1)).integer(1, 16384));
  }
  if (f.has("samples")) c.samples = static_cast<int>(f.at("samples").integer(1, 1000000));
  if (f.has("exposure")) {
    const Field e = f.at("exposure");
    if (e.value().is_string()) {
      if (e.string() != "auto") e.fail("must be a number > 0 or \"auto\"");
      c.exposure = 0;
    } else {
      c.exposure = e.positive();
    }
  }
  if (f.has("aperture")) c.aperture = f.at("aperture").nonNegative();
  if (f.has("focus_distance")) c.focusDistance = f.at("focus_distance").positive();
  if (c.projection == Projection::ThinLens && !f.has("aperture"))
    f.fail("a thin_lens camera needs \"aperture\" (the lens radius)");
  if (c.projection == Projection::Pinhole && (f.has("aperture") || f.has("focus_distance")))
    f.fail("\"aperture\" and \"focus_distance\" belong to a thin_lens camera");
  if (f.has("jitter")) {
    if (!f.at("jitter").value().is_boolean()) f.at("jitter").fail("must be true or false");
    c.jitter = f.at("jitter").value().get<bool>();
  }
  return c;
}

}  // namespace

std::vector<Camera> camerasFromJson(const Field& list, const Box& bounds) {
  std::vector<Camera> out;
  std::set<std::string> names;
  for (std::size_t i = 0; i < list.array().size(); ++i) {
    Camera c = cameraFromJson(list.at(i), i);
    if (!names.insert(c.name).second) list.at(i).at("name").fail("another camera has this name");
    // Camera rays start at the lens: one that starts outside the box is lost at once.
    if (!bounds.contains(c.position))
      list.at(i).at("position").fail("lies outside /bounds: the camera's rays would start outside the box and see nothing");
    if (c.projection == Projection::ThinLens && c.aperture > 0) {
      const Vec3 w = normalize(c.lookAt - c.position);
      const Vec3 right = normalize(cross(w, normalize(c.up))), up = cross(right, w);
      for (int k = 0; k < 3; ++k) {
        const double reach = c.aperture * std::hypot(right[k], up[k]);
        if (!(c.position[k] - reach >= bounds.lo[k] && c.position[k] + reach <= bounds.hi[k]))
          list.at(i).at("aperture").fail("the lens reaches outside /bounds: the rays from that part of it "
                                          "would start outside the box and see nothing");
      }
    }
    out.push_back(std::move(c));
  }
  return out;
}

void cameraSettingsFromJson(const Field& f, RenderSettings& s, ProgressiveSettings& ps) {
  f.allowOnly({"k", "max_radius", "normal_cos", "plane_distance", "fresnel", "max_specular",
               "max_branches", "shadow_rays", "progressive", "estimator"});
  DensitySettings d;
  if (f.has("k")) d.k = static_cast<int>(f.at("k").integer(2, 100000));
  if (f.has("max_radius")) d.maxRadius = f.at("max_radius").positive();
  if (f.has("normal_cos")) {
    d.minNormalCos = f.at("normal_cos").number();
    if (!(d.minNormalCos >= -1 && d.minNormalCos <= 1)) f.at("normal_cos").fail("must be in [-1, 1]");
  }
  if (f.has("plane_distance")) d.maxPlaneDistance = f.at("plane_distance").positive();
  s.caustic = s.direct = s.global = d;
  if (f.has("fresnel")) {
    const std::string m = f.at("fresnel").string();
    if (m == "split") s.fresnel = FresnelMode::Split;
    else if (m == "random") s.fresnel = FresnelMode::Random;
    else f.at("fresnel").fail("unknown mode \"" + m + "\" (known: split, random)");
  }
  if (f.has("max_specular")) s.maxSpecular = static_cast<int>(f.at("max_specular").integer(0, 100000));
  if (f.has("max_branches")) s.maxBranches = static_cast<int>(f.at("max_branches").integer(1, 100000));
  if (f.has("shadow_rays")) {
    if (!f.at("shadow_rays").value().is_boolean()) f.at("shadow_rays").fail("must be true or false");
    s.shadowRays = f.at("shadow_rays").value().get<bool>();
  }
  if (f.has("estimator")) {
    const std::string e = f.at("estimator").string();
    if (e == "progressive") ps.enabled = true;
    else if (e == "k_nearest") ps.enabled = false;
    else f.at("estimator").fail("unknown estimator \"" + e + "\" (known: progressive, k_nearest)");
  }
  if (f.has("progressive")) {
    const Field p = f.at("progressive");
    p.allowOnly({"passes", "alpha", "radius", "quality", "max_passes", "seconds", "start_k"});
    if (!ps.enabled) p.fail("the k_nearest estimator takes no progressive settings");
    if (p.has("passes")) ps.passes = static_cast<int>(p.at("passes").integer(1, 100000));
    if (p.has("alpha")) {
      ps.alpha = p.at("alpha").number();
      if (!(ps.alpha > 0 && ps.alpha < 1)) p.at("alpha").fail("must be in (0, 1)");
    }
    if (p.has("radius")) ps.radius = p.at("radius").positive();
    if (p.has("quality")) ps.quality = p.at("quality").positive();
    if (p.has("max_passes")) ps.maxPasses = static_cast<int>(p.at("max_passes").integer(1, 1000000));
    if (p.has("seconds")) ps.seconds = p.at("seconds").positive();
    if (p.has("start_k")) ps.startK = static_cast<int>(p.at("start_k").integer(2, 100000));
  }
}

}  // namespace grin
