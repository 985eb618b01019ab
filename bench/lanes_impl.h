// The lane loop, a template on the xsimd architecture; included by lanes.cpp (SSE2) and by the
// files compiled for AVX2 and AVX-512. No grin header: see bare_native.cpp for why.
#pragma once

#include <xsimd/xsimd.hpp>

namespace grin::apps::lanes_detail {

template <class Arch>
void sharmaBatch(double n0, double g, double step, long nsteps, const double* x, const double* y,
                 const double* z, const double* dx, const double* dy, const double* dz, double* ex,
                 double* ey, double* ez, int count) {
  using B = xsimd::batch<double, Arch>;
  constexpr int W = int(B::size);
  const double k = n0 * n0 * g * g, n02 = n0 * n0;
  const B K(k), N02(n02), half(0.5), eighth(0.125), sixth(1.0 / 6.0), two(2.0), four(4.0), S(step);
  for (int base = 0; base < count; base += W) {
    B rx = B::load_unaligned(x + base), ry = B::load_unaligned(y + base), rz = B::load_unaligned(z + base);
    auto D = [&](const B& px, const B& py, B& n, B& Dx, B& Dy) {
      n = xsimd::sqrt(N02 - K * (px * px + py * py));
      Dx = -K * px;
      Dy = -K * py;
    };
    B n, Dx, Dy;
    D(rx, ry, n, Dx, Dy);
    const B ux = B::load_unaligned(dx + base), uy = B::load_unaligned(dy + base), uz = B::load_unaligned(dz + base);
    const B len = xsimd::sqrt(ux * ux + uy * uy + uz * uz);
    B Tx = ux / len * n, Ty = uy / len * n, Tz = uz / len * n;
    const B h = S / n;
    for (long i = 0; i < nsteps; ++i) {
      const B Ax = Dx * h, Ay = Dy * h;  // A_z = 0
      B n2, Bx, By;
      D(rx + Tx * (half * h) + Ax * (eighth * h), ry + Ty * (half * h) + Ay * (eighth * h), n2, Bx, By);
      Bx = Bx * h;
      By = By * h;
      B n3, Cx, Cy;
      D(rx + Tx * h + Bx * (half * h), ry + Ty * h + By * (half * h), n3, Cx, Cy);
      Cx = Cx * h;
      Cy = Cy * h;
      rx = rx + (Tx + (Ax + two * Bx) * sixth) * h;
      ry = ry + (Ty + (Ay + two * By) * sixth) * h;
      rz = rz + Tz * h;
      Tx = Tx + (Ax + four * Bx + Cx) * sixth;
      Ty = Ty + (Ay + four * By + Cy) * sixth;
      D(rx, ry, n, Dx, Dy);
    }
    rx.store_unaligned(ex + base);
    ry.store_unaligned(ey + base);
    rz.store_unaligned(ez + base);
  }
}

}  // namespace grin::apps::lanes_detail
