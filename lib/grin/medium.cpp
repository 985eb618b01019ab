#include "grin/medium.h"

#include "grin/media/analytic.h"

namespace grin {

std::vector<std::vector<std::size_t>> Medium::wavelengthGroups(
    const std::vector<double>& wavelengths) const {
  std::vector<std::vector<std::size_t>> groups(1);
  for (std::size_t i = 0; i < wavelengths.size(); ++i) groups[0].push_back(i);
  if (wavelengths.empty()) groups.clear();
  return groups;
}

TransferLimit LuneburgMedium::transferLimit(const RayState& s, const IndexSample& S,
                                            double) const {
  if (region(s.r) == 0) return {INFINITY, false};
  // Outside: straight up to where the line enters the sphere, a hair inside it.
  const Vec3 u = s.T / S.n;
  const Vec3 d = s.r - mC;
  const double b = dot(d, u), c = norm2(d) - mR * mR;
  const double disc = b * b - c;
  if (disc <= 0) return {INFINITY, true};
  double dist = -b - std::sqrt(disc);
  if (dist < 0) {
    // On the sphere to rounding (region() says outside, c says not): in at once if heading in.
    if (!(c <= 0 && b < 0)) return {INFINITY, true};  // the sphere lies behind the ray
    dist = 0;
  }
  const double eps = 1e-12 * mR;
  return {(dist + eps) / S.n, true};
}

}  // namespace grin
