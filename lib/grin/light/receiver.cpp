#include "grin/light/receiver.h"

#include <cmath>
#include <set>
#include <stdexcept>

#include "grin/geometry/geometry.h"
#include "grin/io/field.h"
#include "grin/light/source.h"

namespace grin {

long ReceiverSpec::pixelOf(const Vec3& p) const {
  const Vec3 d = p - center;
  const double x = dot(d, u) / width + 0.5, y = dot(d, v) / height + 0.5;
  if (!(x >= 0 && x < 1 && y >= 0 && y < 1)) return -1;
  const long ix = std::min<long>(static_cast<long>(x * nx), nx - 1);
  const long iy = std::min<long>(static_cast<long>(y * ny), ny - 1);
  return iy * nx + ix;
}

Vec3 ReceiverSpec::origin() const {
  return center - u * (0.5 * width - 0.5 * pixelWidth()) - v * (0.5 * height - 0.5 * pixelHeight());
}

double ReceiverImage::norm2() const {
  double s = 0;
  for (double x : irradiance) s += x * x;
  return s;
}

ImageComparison compareImages(const std::vector<double>& a, const std::vector<double>& sa,
                              const std::vector<double>& b, const std::vector<double>& sb) {
  if (a.size() != b.size() || sa.size() != a.size() || sb.size() != b.size())
    throw std::invalid_argument("compareImages: images of different sizes");
  ImageComparison c;
  double na = 0, diff = 0, noise = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const double d = a[i] - b[i], var = sa[i] * sa[i] + sb[i] * sb[i];
    na += a[i] * a[i];
    diff += d * d;
    noise += var;
    if (var > 0) {
      c.chi2 += d * d / var;
      ++c.dof;
    }
  }
  if (na > 0) {
    c.relativeL2 = std::sqrt(diff / na);
    c.expectedNoiseL2 = std::sqrt(noise / na);
  }
  return c;
}

ImageComparison compareImages(const ReceiverImage& a, const ReceiverImage& b) {
  return compareImages(a.irradiance, a.sigma, b.irradiance, b.sigma);
}

// ---- Scene files (docs/scene-format.md, "receivers") ----

std::vector<ReceiverSpec> receiversFromJson(const Field& list, const Box& bounds, const Geometry* geometry) {
  std::vector<ReceiverSpec> receivers;
  std::set<int> used;
  for (std::size_t i = 0; i < list.array().size(); ++i) {
    const Field f = list.at(i);
    f.allowOnly({"name", "object", "center", "normal", "u", "size", "pixels"});
    ReceiverSpec r;
    const Field obj = f.at("object");
    r.object = objectIndex(obj, geometry);
    const SceneObject& o = geometry->objects()[r.object];
    if (o.kind != SurfaceKind::Receiver)
      obj.fail("object \"" + o.name + "\" has surface \"" + surfaceKindName(o.kind) +
               "\", not \"receiver\"");
    if (!used.insert(r.object).second) obj.fail("object \"" + o.name + "\" has a receiver already");
    r.name = f.has("name") ? f.at("name").string() : o.name;
    const bool flat = !o.isMesh && (o.shape.type == ShapeType::Plane || o.shape.type == ShapeType::Disk);
    if (!f.has("normal") && !flat) f.fail("needs \"normal\" (the object is not a plane or disk)");
    const Vec3 nrm = normalize(f.has("normal") ? f.at("normal").direction() : o.shape.axis);
    // The grid lies across the normal: a normal in the object's own plane stands the grid
    // edge-on to the surface the photons land on (every pixel's area then means nothing).
    if (flat && std::fabs(dot(nrm, normalize(o.shape.axis))) < 1e-6)
      f.at("normal").fail("lies in the plane of object \"" + o.name +
                          "\": the receiver's grid would stand edge-on to it; give the plane's normal "
                          "(or leave \"normal\" out)");
    if (!f.has("center") && o.isMesh) f.fail("needs \"center\" (the object is a mesh)");
    r.center = f.has("center") ? f.at("center").vec3() : o.shape.center;
    Vec3 u = f.has("u") ? f.at("u").direction() : anyPerpendicular(nrm);
    u = u - nrm * dot(u, nrm);
    if (norm(u) < 1e-9) f.at("u").fail("must not be parallel to the normal");
    r.u = normalize(u);
    r.v = cross(nrm, r.u);
    const Field size = f.at("size");
    if (!size.value().is_array() || size.value().size() != 2) size.fail("must be [width, height]");
    r.width = size.at(0).positive();
    r.height = size.at(1).positive();
    const double diag = norm(bounds.extent());
    for (int k = 0; k < 2; ++k)
      if (!((k ? r.height : r.width) >= 1e-9 * diag && (k ? r.height : r.width) <= 1e9 * diag))
        size.at(std::size_t(k)).fail("must be between 1e-9 and 1e9 times the diagonal of /bounds");
    if (f.has("pixels")) {
      const Field px = f.at("pixels");
      if (!px.value().is_array() || px.value().size() != 2) px.fail("must be [nx, ny]");
      r.nx = static_cast<int>(px.at(0).integer(1, 16384));
      r.ny = static_cast<int>(px.at(1).integer(1, 16384));
    }
    receivers.push_back(r);
  }
  return receivers;
}

}  // namespace grin
