// The ray loop both builds of ab.cpp run: `rays` rays of `steps` Sharma steps through the
// medium's transfer(), the last ray's end point returned. Compiled once against the old sources
// (where -Dgrin=grin_old renames the namespace) and once against this tree's.
#pragma once
#include "grin/integrators.h"

template <class M>
grin::Vec3 stepRays(const M& m, int rays, int steps, double dt, const grin::RayState& s0,
                    const grin::IndexSample& S0) {
  const grin::StepSpec spec;
  grin::Vec3 end;
  for (int k = 0; k < rays; ++k) {
    grin::RayState s = s0;
    grin::IndexSample S = S0;
    for (int i = 0; i < steps; ++i) {
      const grin::StepResult q = m.transfer(s, S, dt, spec);
      s = q.end;
      S = q.endSample;
    }
    end = s.r;
  }
  return end;
}
