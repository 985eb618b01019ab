#include "grin/media/dispersive.h"

#include <sstream>

#include "grin/io/field.h"

namespace grin {

MediumPtr DispersiveMedium::fromJson(const Field& f, MediumPtr base, const Box& bounds) {
  auto m = std::make_shared<DispersiveMedium>(std::move(base), Dispersion::fromJson(f));
  const Dispersion& law = m->law();
  for (double wl : {380.0, 420.0, 480.0, 550.0, 620.0, 700.0, 780.0, law.referenceNm}) {
    const double off = law.offset(wl);
    for (int i = 0; i < 5; ++i)
      for (int j = 0; j < 5; ++j)
        for (int k = 0; k < 5; ++k) {
          const Vec3 r(bounds.lo.x + (bounds.hi.x - bounds.lo.x) * i / 4.0,
                       bounds.lo.y + (bounds.hi.y - bounds.lo.y) * j / 4.0,
                       bounds.lo.z + (bounds.hi.z - bounds.lo.z) * k / 4.0);
          IndexSample b;
          if (!m->base().sample(r, wl, b)) continue;
          if (!(b.n + off > 0)) {
            std::ostringstream msg;
            msg << "the law makes the index " << b.n + off << " <= 0 at " << wl << " nm (n = " << b.n
                << " at the reference " << law.referenceNm << " nm, at (" << r.x << ", " << r.y << ", "
                << r.z << ")): an index must stay positive";
            f.fail(msg.str());
          }
        }
  }
  return m;
}

}  // namespace grin
