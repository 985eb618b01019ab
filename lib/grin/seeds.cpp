// The seed rays of a scene file (docs/scene-format.md, "seeds").
#include "grin/seeds.h"

#include <cmath>

#include "grin/io/field.h"
#include "grin/light/source.h"
#include "grin/random.h"

namespace grin {
namespace {

/// Rays of all seeds together at most (56 bytes each, before any path is traced).
constexpr std::int64_t kMaxSeeds = 20000000;

/// Rotates v about the unit axis k by angle (Rodrigues).
Vec3 rotate(const Vec3& v, const Vec3& k, double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  return v * c + cross(k, v) * s + k * (dot(k, v) * (1 - c));
}

}  // namespace

std::vector<Seed> seedsFromJson(const Field& list, std::uint64_t randomSeed) {
  std::vector<Seed> out;
  const nlohmann::json& arr = list.array();
  for (std::size_t i = 0; i < arr.size(); ++i) {
    const Field f = list.at(i);
    const std::string type = f.at("type").string();
    const double wl = f.has("wavelength") ? f.at("wavelength").positive() : 550.0;
    if (type == "rays") {
      f.allowOnly({"type", "rays", "wavelength"});
      const Field rays = f.at("rays");
      for (std::size_t k = 0; k < rays.array().size(); ++k) {
        const Field r = rays.at(k);
        r.allowOnly({"origin", "direction", "wavelength"});
        if (std::int64_t(out.size()) >= kMaxSeeds) r.fail("more than " + std::to_string(kMaxSeeds) + " rays in all the seeds");
        out.push_back({r.at("origin").vec3(), r.at("direction").direction(),
                       r.has("wavelength") ? r.at("wavelength").positive() : wl});
      }
    } else if (type == "fan") {
      f.allowOnly({"type", "origin", "direction", "normal", "half_angle_deg", "count", "wavelength"});
      const Vec3 o = f.at("origin").vec3();
      const Vec3 d = normalize(f.at("direction").direction());
      Vec3 k = f.has("normal") ? normalize(f.at("normal").direction()) : anyPerpendicular(d);
      if (norm(cross(k, d)) < 1e-9) f.at("normal").fail("must not be parallel to the direction");
      k = normalize(k - d * dot(k, d));
      const double half = f.at("half_angle_deg").number();
      if (!(half >= 0 && half < 180)) f.at("half_angle_deg").fail("must be in [0, 180)");
      const auto count = f.at("count").integer(1, kMaxSeeds - std::int64_t(out.size()));
      for (std::int64_t j = 0; j < count; ++j) {
        const double a = count == 1 ? 0.0 : (-half + 2.0 * half * j / double(count - 1)) * kPi / 180;
        out.push_back({o, rotate(d, k, a), wl});
      }
    } else if (type == "grid") {
      f.allowOnly({"type", "center", "direction", "u", "width", "height", "nx", "ny", "wavelength"});
      const Vec3 c = f.at("center").vec3();
      const Vec3 d = normalize(f.at("direction").direction());
      Vec3 u = f.has("u") ? f.at("u").direction() : anyPerpendicular(d);
      u = u - d * dot(u, d);
      if (norm(u) < 1e-9) f.at("u").fail("must not be parallel to the direction");
      u = normalize(u);
      const Vec3 v = cross(d, u);
      const double w = f.at("width").nonNegative();
      const double h = f.has("height") ? f.at("height").nonNegative() : 0.0;
      const auto nx = f.at("nx").integer(1, 100000);
      const auto ny = f.has("ny") ? f.at("ny").integer(1, 100000) : 1;
      if (nx * ny > kMaxSeeds - std::int64_t(out.size()))
        f.fail(std::to_string(nx) + " x " + std::to_string(ny) + " rays: more than " +
               std::to_string(kMaxSeeds) + " rays in all the seeds");
      for (std::int64_t b = 0; b < ny; ++b)
        for (std::int64_t a = 0; a < nx; ++a) {
          const double x = nx == 1 ? 0.0 : w * (double(a) / double(nx - 1) - 0.5);
          const double y = ny == 1 ? 0.0 : h * (double(b) / double(ny - 1) - 0.5);
          out.push_back({c + u * x + v * y, d, wl});
        }
    } else if (type == "random_cone") {
      f.allowOnly({"type", "origin", "direction", "half_angle_deg", "count", "wavelength"});
      const Vec3 o = f.at("origin").vec3();
      const Vec3 d = normalize(f.at("direction").direction());
      const double half = f.at("half_angle_deg").number();
      if (!(half >= 0 && half <= 180)) f.at("half_angle_deg").fail("must be in [0, 180]");
      const auto count = f.at("count").integer(1, kMaxSeeds - std::int64_t(out.size()));
      const Vec3 u = anyPerpendicular(d), v = cross(d, u);
      const double cmin = std::cos(half * kPi / 180);
      const std::uint64_t stream = out.size();
      for (std::int64_t j = 0; j < count; ++j) {
        // Uniform over the solid angle of the cone; draw j depends on (seed, j) only.
        CounterRng rng(randomSeed, stream + static_cast<std::uint64_t>(j));
        const double cz = 1.0 - rng.uniform() * (1.0 - cmin);
        const double phi = 2 * kPi * rng.uniform();
        const double sz = std::sqrt(std::fmax(0.0, 1 - cz * cz));
        out.push_back({o, d * cz + u * (sz * std::cos(phi)) + v * (sz * std::sin(phi)), wl});
      }
    } else {
      f.at("type").fail("unknown seed type \"" + type + "\" (known: rays, fan, grid, random_cone)");
    }
  }
  return out;
}

}  // namespace grin
