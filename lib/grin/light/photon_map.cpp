#include "grin/light/photon_map.h"

#include <nanoflann.hpp>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <utility>

namespace grin {

/// nanoflann's view of the photon positions.
struct PhotonCloud {
  const std::vector<StoredPhoton>* photons = nullptr;
  std::size_t kdtree_get_point_count() const { return photons->size(); }
  double kdtree_get_pt(std::uint32_t i, std::size_t d) const { return (*photons)[i].r[d]; }
  template <class Box>
  bool kdtree_get_bbox(Box&) const { return false; }
};

using KdTree = nanoflann::KDTreeSingleIndexAdaptor<
    nanoflann::L2_Simple_Adaptor<double, PhotonCloud, double, std::uint32_t>, PhotonCloud, 3,
    std::uint32_t>;

struct PhotonMap::Tree {
  PhotonCloud cloud;
  KdTree index;
  explicit Tree(const std::vector<StoredPhoton>* p)
      : cloud{p}, index(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(16)) {}
};

namespace {

/// Whether photon p may count for the surface point (x, n): same surface, same side.
struct SurfaceFilter {
  const std::vector<StoredPhoton>& photons;
  Vec3 x, n;
  double minCos, maxPlane;
  bool operator()(std::uint32_t i) const {
    const StoredPhoton& p = photons[i];
    return std::fabs(dot(p.position() - x, n)) <= maxPlane && dot(octDecode(p.normal), n) >= minCos;
  }
};

/// A k-nearest result set (nanoflann's ResultSet concept) that skips photons the filter rejects
/// and never reaches beyond maxR2: a max-heap on (squared distance, index), sorted at the end
/// (ties resolved by index, whatever the tree's layout).
class FilteredKnn {
 public:
  FilteredKnn(std::size_t k, double maxR2, const SurfaceFilter& f) : mK(k), mMaxR2(maxR2), mFilter(f) {
    mItems.reserve(k);
  }
  bool addPoint(double d2, std::uint32_t i) {
    const std::pair<double, std::uint32_t> item{d2, i};
    if (full() ? !(item < mItems.front()) : !(d2 < mMaxR2)) return true;
    if (!mFilter(i)) return true;
    if (full()) {
      std::pop_heap(mItems.begin(), mItems.end());
      mItems.back() = item;
    } else {
      mItems.push_back(item);
    }
    std::push_heap(mItems.begin(), mItems.end());
    return true;
  }
  double worstDist() const { return full() ? mItems.front().first : mMaxR2; }
  bool full() const { return mItems.size() == mK; }
  std::size_t size() const { return mItems.size(); }
  /// Nearest first.
  const std::vector<std::pair<double, std::uint32_t>>& sorted() {
    std::sort_heap(mItems.begin(), mItems.end());
    return mItems;
  }

 private:
  std::size_t mK;
  double mMaxR2;
  const SurfaceFilter& mFilter;
  std::vector<std::pair<double, std::uint32_t>> mItems;
};

/// All filtered photons strictly within a radius: their power summed in index order.
class FilteredRadius {
 public:
  FilteredRadius(double r2, const SurfaceFilter& f) : mR2(r2), mFilter(f) {}
  bool addPoint(double d2, std::uint32_t i) {
    if (d2 < mR2 && mFilter(i)) mFound.push_back(i);
    return true;
  }
  double worstDist() const { return mR2; }
  bool full() const { return true; }
  std::size_t size() const { return mFound.size(); }
  std::vector<std::uint32_t>& found() { return mFound; }

 private:
  double mR2;
  const SurfaceFilter& mFilter;
  std::vector<std::uint32_t> mFound;
};

std::uint32_t snorm16(double v) {
  const long q = std::lround(std::clamp(v, -1.0, 1.0) * 32767.0);
  return static_cast<std::uint32_t>(static_cast<std::uint16_t>(static_cast<std::int16_t>(q)));
}
double unsnorm16(std::uint32_t b) { return static_cast<std::int16_t>(static_cast<std::uint16_t>(b)) / 32767.0; }
double signNotZero(double v) { return v >= 0 ? 1.0 : -1.0; }

}  // namespace

std::uint32_t octEncode(const Vec3& u) {
  const double l1 = std::fabs(u.x) + std::fabs(u.y) + std::fabs(u.z);
  if (!(l1 > 0)) return 0;
  double px = u.x / l1, py = u.y / l1;
  if (u.z < 0) {
    const double qx = (1 - std::fabs(py)) * signNotZero(px), qy = (1 - std::fabs(px)) * signNotZero(py);
    px = qx;
    py = qy;
  }
  return snorm16(px) | (snorm16(py) << 16);
}

Vec3 octDecode(std::uint32_t code) {
  const double px = unsnorm16(code & 0xffffu), py = unsnorm16(code >> 16);
  Vec3 v(px, py, 1 - std::fabs(px) - std::fabs(py));
  if (v.z < 0) {
    const double qx = (1 - std::fabs(py)) * signNotZero(px), qy = (1 - std::fabs(px)) * signNotZero(py);
    v.x = qx;
    v.y = qy;
  }
  return normalize(v);
}

PhotonMap::PhotonMap() = default;
PhotonMap::~PhotonMap() = default;
PhotonMap::PhotonMap(PhotonMap&& o) noexcept
    : mPhotons(std::move(o.mPhotons)), mTree(std::move(o.mTree)), mExtent(o.mExtent) {
  // The tree points at the photon vector; moving a vector keeps its buffer, not its address.
  if (mTree) mTree->cloud.photons = &mPhotons;
}
PhotonMap& PhotonMap::operator=(PhotonMap&& o) noexcept {
  mPhotons = std::move(o.mPhotons);
  mTree = std::move(o.mTree);
  mExtent = o.mExtent;
  if (mTree) mTree->cloud.photons = &mPhotons;
  return *this;
}

PhotonMap::PhotonMap(const PhotonList& photons) {
  if (photons.empty()) return;
  mPhotons.reserve(photons.size());
  Vec3 lo = photons[0].r, hi = lo;
  for (const Photon& p : photons) {
    StoredPhoton q;
    for (int i = 0; i < 3; ++i) {
      q.r[i] = static_cast<float>(p.r[i]);
      lo[i] = std::fmin(lo[i], p.r[i]);
      hi[i] = std::fmax(hi[i], p.r[i]);
    }
    q.dir = octEncode(p.dir);
    q.normal = octEncode(p.normal);
    q.power = static_cast<float>(p.power);
    mPhotons.push_back(q);
  }
  mExtent = norm(hi - lo);
  mTree = std::make_unique<Tree>(&mPhotons);
}

double PhotonMap::planeDistance(const DensitySettings& s) const {
  return s.maxPlaneDistance > 0 ? s.maxPlaneDistance : 1e-4 * std::fmax(mExtent, 1e-300);
}

IrradianceEstimate PhotonMap::irradiance(const Vec3& x, const Vec3& n, const DensitySettings& s) const {
  IrradianceEstimate e;
  if (!mTree) return e;
  const SurfaceFilter filter{mPhotons, x, n, s.minNormalCos, planeDistance(s)};
  const double maxR2 = std::isfinite(s.maxRadius) ? s.maxRadius * s.maxRadius : INFINITY;
  FilteredKnn knn(static_cast<std::size_t>(std::max(2, s.k)), maxR2, filter);
  const double q[3] = {x.x, x.y, x.z};
  mTree->index.findNeighbors(knn, q, nanoflann::SearchParams());
  const bool full = knn.full();
  const auto& items = knn.sorted();
  e.photons = static_cast<int>(items.size());
  double sum = 0;
  if (full) {
    // The k-th photon sets the radius; the k-1 inside it carry the estimate.
    for (std::size_t i = 0; i + 1 < items.size(); ++i) sum += mPhotons[items[i].second].power;
    e.radius = std::sqrt(items.back().first);
  } else {
    if (!std::isfinite(s.maxRadius)) return e;  // fewer photons in the whole map than k
    for (const auto& it : items) sum += mPhotons[it.second].power;
    e.radius = s.maxRadius;
  }
  if (e.radius > 0) e.irradiance = sum / (kPi * e.radius * e.radius);
  return e;
}

double PhotonMap::fluxWithin(const Vec3& x, const Vec3& n, double radius, const DensitySettings& s,
                             int* count) const {
  if (count) *count = 0;
  if (!mTree || !(radius > 0)) return 0;
  const SurfaceFilter filter{mPhotons, x, n, s.minNormalCos, planeDistance(s)};
  FilteredRadius res(radius * radius, filter);
  const double q[3] = {x.x, x.y, x.z};
  mTree->index.findNeighbors(res, q, nanoflann::SearchParams());
  auto& found = res.found();
  std::sort(found.begin(), found.end());  // summation order independent of the tree walk
  double sum = 0;
  for (std::uint32_t i : found) sum += mPhotons[i].power;
  if (count) *count = static_cast<int>(found.size());
  return sum;
}

std::size_t PhotonMap::memoryBytes() const {
  std::size_t b = mPhotons.capacity() * sizeof(StoredPhoton);
  if (mTree) b += mTree->index.usedMemory(mTree->index);
  return b;
}

PhotonMaps PhotonMaps::build(const PhotonList& photons, bool direct) {
  const auto t0 = std::chrono::steady_clock::now();
  PhotonList c, d, g;
  for (const Photon& p : photons) {
    if (p.global()) g.push_back(p);
    else if (p.caustic()) c.push_back(p);
    else if (direct) d.push_back(p);
  }
  PhotonMaps m;
  m.caustic = PhotonMap(c);
  PhotonList().swap(c);
  m.direct = PhotonMap(d);
  PhotonList().swap(d);
  m.global = PhotonMap(g);
  m.buildSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return m;
}

double progressiveUpdate(ProgressivePoint& p, const PhotonMap& pass, double alpha,
                         const DensitySettings& s) {
  int m = 0;
  const double phi = pass.fluxWithin(p.x, p.n, p.radius, s, &m);
  const double estimate = p.radius > 0 ? phi / (kPi * p.radius * p.radius) : 0.0;
  ++p.passes;
  if (m == 0) return estimate;
  const double nNew = p.photons + alpha * m;
  const double ratio = nNew / (p.photons + m);
  p.radius *= std::sqrt(ratio);
  p.flux = (p.flux + phi) * ratio;
  p.photons = nNew;
  return estimate;
}

}  // namespace grin
