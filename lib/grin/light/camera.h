/// @file camera.h
/// @brief Camera images (docs/method.md section 5): eye rays from a pinhole or thin-lens camera,
/// traced on their curved paths through gradient media by grin::Tracer, split (or chosen at
/// random) by Fresnel at dielectrics, and the luminance they meet formed in four parts:
///   1. direct vision: emitters seen directly or through specular chains;
///   2. caustic illumination: the caustic photon map at the first diffuse surface;
///   3. direct illumination: shadow rays where the surface point lies in a homogeneous medium
///      (the straight line to the light is then the only direct path), else the map of direct
///      photons (a shadow ray cannot be aimed through a gradient medium);
///   4. secondary illumination: the global photon map (light after diffuse bounces).
/// A diffuse surface of albedo rho under irradiance E has radiance L = rho E / pi; the camera
/// in a medium of index n_obs sees L (n_obs / n_pt)^2 times the Fresnel factors of the chain,
/// n_pt the index where the luminance is formed (L / n^2 is conserved along a lossless ray).
///
/// Every random draw of sample s of pixel p comes from CounterRng(seed, p * samples + s): an
/// image is a function of the seed, never of the thread count or the processes.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "grin/light/photon_map.h"
#include "grin/process_share.h"
#include "grin/random.h"
#include "grin/tracer.h"

namespace grin {

enum class Projection { Pinhole, ThinLens };

struct Camera {
  std::string name = "camera";
  Projection projection = Projection::Pinhole;
  Vec3 position{0, 0, 1}, lookAt{0, 0, 0}, up{0, 1, 0};
  double fovDeg = 40;        ///< full vertical field of view
  int width = 64, height = 48;
  int samples = 4;           ///< eye rays per pixel
  bool jitter = true;        ///< false: every sample through the pixel's centre
  double aperture = 0;       ///< thin lens: radius of the lens
  double focusDistance = 0;  ///< thin lens: distance of the plane in focus (0: |lookAt - position|)
  double exposure = 0;       ///< displayed value = exposure * radiance (PNG only); 0: automatic

  /// Throws grin::Error naming the field at fault (bare names: "fov", "resolution", ...).
  void validate() const;
  /// Why `up` gives the image no frame (empty if it does): it must not be parallel to the view
  /// direction. The one check of it, for cameras from a scene file and from the API alike.
  std::string upFault() const;
  /// The eye ray of pixel (px, py), row 0 at the top, drawing the pixel and lens positions
  /// from `rng`.
  Seed ray(int px, int py, CounterRng& rng) const;
};

/// Where a light lies and how strongly it shines toward a point: for a shadow ray.
struct LightSample {
  Vec3 point;
  double intensity = 0;  ///< W/sr toward the point, divided by the density of the sample
};

/// A light that shadow rays can aim at, and that eye rays may see (direct vision).
/// Implementations must be thread-safe (const, no state).
class ShadowLight {
 public:
  virtual ~ShadowLight() = default;
  /// A point on the light for the surface point x, with its intensity toward x.
  virtual LightSample sample(const Vec3& x, CounterRng& rng) const = 0;
  /// Density (per steradian, seen from x) with which sample(x) picks the point y on the light;
  /// 0 for a point light (a delta: no BSDF sampling can find it).
  virtual double pdf(const Vec3& x, const Vec3& y) const {
    (void)x; (void)y;
    return 0;
  }
  /// Whether eye rays can see the light (an area): if so, seen() is asked along eye paths.
  virtual bool visible() const { return false; }
  /// The first point u in (0, 1] where segment a -> b meets the emitting face, and the
  /// radiance (W/m^2/sr, in the light's medium) seen there.
  virtual bool seen(const Vec3& a, const Vec3& b, double& u, double& radiance) const {
    (void)a; (void)b; (void)u; (void)radiance;
    return false;
  }
};

/// A point of radiant intensity I (W/sr), the same in every direction: power 4 pi I.
class IsotropicPointLight final : public ShadowLight {
 public:
  IsotropicPointLight(const Vec3& p, double intensity) : mP(p), mI(intensity) {}
  LightSample sample(const Vec3&, CounterRng&) const override { return {mP, mI}; }

 private:
  Vec3 mP;
  double mI;
};

/// Radiant intensity (W/sr) against the angle theta (radians) from a light's axis.
using AngularIntensity = std::function<double(double theta)>;

/// A point whose intensity depends on the angle from its axis.
class PointLight final : public ShadowLight {
 public:
  PointLight(const Vec3& p, const Vec3& axis, AngularIntensity intensity)
      : mP(p), mAxis(normalize(axis)), mI(std::move(intensity)) {}
  LightSample sample(const Vec3& x, CounterRng&) const override;

 private:
  Vec3 mP, mAxis;
  AngularIntensity mI;
};

/// A one-sided flat disk emitting toward +normal, uniform over its area. Lambertian of radiance
/// L (power pi L area), or with the disk's whole radiant intensity I(theta) given (its radiance
/// seen at theta is then I(theta) / (area cos theta)).
class DiskLight final : public ShadowLight {
 public:
  DiskLight(const Vec3& center, const Vec3& normal, double radius, double radiance);
  DiskLight(const Vec3& center, const Vec3& normal, double radius, AngularIntensity intensity);
  LightSample sample(const Vec3& x, CounterRng& rng) const override;
  double pdf(const Vec3& x, const Vec3& y) const override;
  bool visible() const override { return true; }
  bool seen(const Vec3& a, const Vec3& b, double& u, double& radiance) const override;

 private:
  Vec3 mC, mN, mU, mV;
  double mR;
  AngularIntensity mI;
};

enum class FresnelMode {
  Split,   ///< follow both branches, weighted R and 1 - R (up to maxBranches paths a sample)
  Random,  ///< follow one branch, reflection with probability R
};

struct RenderSettings {
  std::uint64_t seed = 0;
  int threads = 0;                     ///< 0: all cores
  DensitySettings caustic, direct, global;
  FresnelMode fresnel = FresnelMode::Split;
  int maxSpecular = 32;                ///< specular events on one eye path before it is dropped
  int maxBranches = 16;                ///< split: paths per sample; beyond, branches are chosen at random
  bool shadowRays = true;              ///< use the lights where the medium at the point is homogeneous
  /// Area lights: weight light samples with cosine-weighted (BSDF) samples of the hemisphere by
  /// the power heuristic (Veach's multiple importance sampling).
  bool mis = true;
  /// Progressive passes split over processes (apps/parallel.h): the stop on the time budget is
  /// the verdict of one of them (rank 0's, given to every process), so that all run the same
  /// passes. Empty: this process alone decides.
  std::function<bool(bool)> agree;
  /// The camera's pixels split over processes (docs/mpi.md): fixed tiles of kCameraTile pixels
  /// square, numbered row by row, tile t traced by process t mod ranks; rank 0 gathers the
  /// image. Every value is bitwise that of one process; the image and its figures are whole on
  /// rank 0 only (the other processes hold their own tiles). The photon passes are split by
  /// the caller (renderPhotons with the same share).
  ProcessShare share;
};

/// Side of the square tiles by which camera pixels are split over processes.
constexpr int kCameraTile = 16;

/// Progressive photon mapping (renderCameraProgressive), the default estimator of camera
/// images: consistent (bias and noise both vanish as passes are added), unlike the k-nearest
/// estimate of renderCamera whose disc never shrinks for a given photon count.
struct ProgressiveSettings {
  bool enabled = true;   ///< false: k-nearest estimates from one photon map (biased)
  int passes = 0;        ///< > 0: exactly this many passes; 0: until `quality` (or the budget)
  double alpha = 0.7;    ///< fraction of each pass's photons kept in the statistics
  double radius = 0;     ///< initial gather radius (scene units); 0: automatic (startK nearest)
  int startK = 16;       ///< automatic radius: the distance of the startK-th photon of pass 1
  /// Target: the estimated relative noise (rms over pixels / mean) of each photon-map part.
  double quality = 0.05;
  int minPasses = 4, maxPasses = 1000;
  double seconds = 0;    ///< time budget for the passes (0: none); stops before exceeding it
};

class Field;
/// A scene's "cameras" list (docs/rendering.md): every camera with its fields checked, names
/// unique, and the lens inside `bounds` (rays that start outside the box see nothing).
std::vector<Camera> camerasFromJson(const Field& list, const Box& bounds);
/// A scene's "camera_settings": density estimation, Fresnel branching, shadow rays and the
/// estimator, over the defaults already in `s` and `ps`.
void cameraSettingsFromJson(const Field& f, RenderSettings& s, ProgressiveSettings& ps);

enum ImagePart : int { DirectVision = 0, Caustic = 1, DirectLight = 2, Secondary = 3 };
constexpr int kImageParts = 4;
const char* imagePartName(int part);  ///< "direct_vision", "caustic", "direct", "secondary"

/// How far one luminance part of an image has converged (docs/rendering.md, "Convergence").
struct PartConvergence {
  bool photonMap = false;     ///< read from photon maps (else exact per sample: shadow rays, emitters)
  double mean = 0;            ///< mean radiance over the pixels
  /// Relative noise: sqrt(mean over pixels of sigma^2) / mean, for the photons' noise (the
  /// spread of the progressive passes, or 1/sqrt(k-2) of a k-nearest estimate) and for the
  /// spread of the eye samples within a pixel.
  double noisePhotons = 0, noiseSamples = 0;
  std::int64_t points = 0;    ///< surface points estimated from photons
  /// Final gather radius (scene units) over the points with photons found: min, median, max,
  /// and the median against the pixel footprint there (path length x angular pixel size).
  double radiusMin = 0, radiusMedian = 0, radiusMax = 0, footprintRatio = 0;
  /// Fraction of the points with photons whose radius is over kLargeRadius pixel footprints.
  double largeRadiusFraction = 0;
};
constexpr double kLargeRadius = 4;  ///< radius / footprint beyond which a point is reported

struct CameraImage {
  int width = 0, height = 0;
  /// Radiance (W/m^2/sr at the photons' wavelength) per pixel, row 0 at the top.
  std::array<std::vector<double>, kImageParts> parts;
  std::vector<double> total() const;  ///< the sum of the four parts
  // Figures of the run
  std::int64_t eyePaths = 0;       ///< traced (split branches included)
  std::int64_t diffuseHits = 0;
  std::int64_t shadowRays = 0;
  std::int64_t mapLookups = 0;     ///< k-nearest queries
  std::int64_t droppedPaths = 0;   ///< cut at maxSpecular
  double seconds = 0;
  std::array<PartConvergence, 4> convergence;
  /// Per part and pixel, the estimated standard deviation of the photons' noise (0 for parts
  /// formed without photons).
  std::array<std::vector<double>, 4> photonSigma;
  int passes = 0;                  ///< progressive photon passes run
  /// Progressive: photons and bytes of the largest pass's caustic, direct and global maps.
  std::array<std::size_t, 3> passMapPhotons{}, passMapBytes{};
  std::string stopReason;          ///< progressive: "passes", "quality", "max_passes", "time"
};

/// What eye rays travel through and what they read.
struct RenderInputs {
  World world;
  Box bounds;
  TraceSettings trace;                          ///< `record` is set as the camera needs
  const PhotonMaps* maps = nullptr;             ///< null: no photon-map parts
  /// Lights for shadow rays. They must stand for every source: a point that uses shadow rays
  /// reads nothing from the direct map.
  std::vector<std::shared_ptr<const ShadowLight>> lights;
  /// Per medium (as world.media): Beer-Lambert absorption per scene unit along eye paths and
  /// shadow rays (empty: none).
  std::vector<double> absorption;
  /// Per object (as the geometry's objects): Lambertian radiance of its outward face, seen by
  /// eye rays as direct vision (area emitters; empty or 0: none).
  std::vector<double> objectRadiance;
};

using RenderProgress = std::function<void(std::size_t done, std::size_t total)>;

/// Renders the four parts with k-nearest density estimates from `in.maps`.
CameraImage renderCamera(const Camera& camera, const RenderInputs& in, const RenderSettings& s,
                         const RenderProgress& progress = {});

/// Progressive photon mapping (Hachisuka & Jensen): the eye pass fixes the surface points of
/// every sample; `passPhotons(i)` gives pass i's photons (each pass emitting the full power),
/// sorted into caustic, direct and global as in PhotonMaps (the direct ones only if a point reads
/// them); every point's radius starts at `p.radius` (or its automatic value) and shrinks with
/// `p.alpha` in (0, 1). Passes run until `p.passes`, or until every photon-map part's estimated
/// noise is within `p.quality` (at least minPasses, at most maxPasses, within the time budget).
/// Direct vision and shadow rays are as in renderCamera.
CameraImage renderCameraProgressive(const Camera& camera, const RenderInputs& in,
                                    const RenderSettings& s, const ProgressiveSettings& p,
                                    const std::function<PhotonList(int pass)>& passPhotons,
                                    const RenderProgress& progress = {});

/// The same with a fixed number of passes and a given start radius.
CameraImage renderCameraProgressive(const Camera& camera, const RenderInputs& in,
                                    const RenderSettings& s, int passes, double alpha,
                                    double initialRadius,
                                    const std::function<PhotonList(int pass)>& passPhotons,
                                    const RenderProgress& progress = {});

/// Whether any point of a camera can read the direct map: shadow rays serve every point when
/// there are lights for them and every medium is homogeneous (or when no point of a gradient
/// medium is diffuse: not known before the eye pass, so this is the conservative answer).
bool needsDirectMap(const RenderInputs& in, const RenderSettings& s);

}  // namespace grin
