// The lane loop, a template on the xsimd architecture; included by lanes.cpp (SSE2) and by the
// files compiled for AVX2 and AVX-512. No grin header: see bare_native.cpp for why.
#pragma once

#include <xsimd/xsimd.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>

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

/// A dense float grid for the lanes' tricubic kernel: voxel (i, j, k) at v[(i * ny + j) * nz + k],
/// world point r at index (r - o) * invH (voxels at integer index coordinates, as OpenVDB's).
struct LaneGridView {
  const float* v;
  int nx, ny, nz;
  double ox, oy, oz, invH;
};

/// One double with the batch interface the kernels below use: the scalar route through the same
/// templates, so that it does the lanes' operations in their order.
struct Scalar1 {
  static constexpr std::size_t size = 1;
  double v = 0;
  Scalar1() = default;
  Scalar1(double x) : v(x) {}
  static Scalar1 load_aligned(const double* p) { return Scalar1(*p); }
  static Scalar1 load_unaligned(const double* p) { return Scalar1(*p); }
  void store_aligned(double* p) const { *p = v; }
  void store_unaligned(double* p) const { *p = v; }
};
inline Scalar1 operator+(Scalar1 a, Scalar1 b) { return a.v + b.v; }
inline Scalar1 operator-(Scalar1 a, Scalar1 b) { return a.v - b.v; }
inline Scalar1 operator*(Scalar1 a, Scalar1 b) { return a.v * b.v; }
inline Scalar1 laneFloor(Scalar1 a) { return std::floor(a.v); }
inline Scalar1 laneClip(Scalar1 a, Scalar1 lo, Scalar1 hi) { return std::min(std::max(a.v, lo.v), hi.v); }
template <class A>
inline xsimd::batch<double, A> laneFloor(const xsimd::batch<double, A>& a) { return xsimd::floor(a); }
template <class A>
inline xsimd::batch<double, A> laneClip(const xsimd::batch<double, A>& a, const xsimd::batch<double, A>& lo,
                                        const xsimd::batch<double, A>& hi) {
  return xsimd::min(xsimd::max(a, lo), hi);
}

/// Catmull-Rom weights of t in [0, 1) and their derivatives, in the order the lanes take them.
template <class B>
inline void catmullRom(const B& t, B (&w)[4], B (&d)[4]) {
  const B half(0.5), t2 = t * t, t3 = t2 * t;
  w[0] = half * ((B(2.0) * t2 - t3) - t);
  w[1] = half * ((B(3.0) * t3 - B(5.0) * t2) + B(2.0));
  w[2] = half * ((B(4.0) * t2 - B(3.0) * t3) + t);
  w[3] = half * (t3 - t2);
  d[0] = half * ((B(4.0) * t - B(3.0) * t2) - B(1.0));
  d[1] = half * (B(9.0) * t2 - B(10.0) * t);
  d[2] = half * ((B(8.0) * t - B(9.0) * t2) + B(1.0));
  d[3] = half * (B(3.0) * t2 - B(2.0) * t);
}

/// n and grad n of the tricubic Catmull-Rom kernel at W points (one a lane): the 64 voxel values
/// of each lane's stencil read lane by lane (a gather by hand), contracted along z, then y,
/// then x in double. Cells are clamped to the grid's interior (the prototype's rays stay in it).
template <class B>
inline void tricubicLanes(const LaneGridView& g, const B& px, const B& py, const B& pz, B& n, B& gx, B& gy,
                          B& gz) {
  constexpr int W = int(B::size);
  const B ix = (px - B(g.ox)) * B(g.invH), iy = (py - B(g.oy)) * B(g.invH), iz = (pz - B(g.oz)) * B(g.invH);
  const B fx = laneClip(laneFloor(ix), B(1.0), B(double(g.nx - 3)));
  const B fy = laneClip(laneFloor(iy), B(1.0), B(double(g.ny - 3)));
  const B fz = laneClip(laneFloor(iz), B(1.0), B(double(g.nz - 3)));
  B wx[4], dx[4], wy[4], dy[4], wz[4], dz[4];
  catmullRom(ix - fx, wx, dx);
  catmullRom(iy - fy, wy, dy);
  catmullRom(iz - fz, wz, dz);
  alignas(64) double cx[W], cy[W], cz[W];
  fx.store_aligned(cx);
  fy.store_aligned(cy);
  fz.store_aligned(cz);
  long base[W];
  for (int l = 0; l < W; ++l)
    base[l] = ((long(cx[l]) - 1) * g.ny + (long(cy[l]) - 1)) * g.nz + (long(cz[l]) - 1);
  B V[4], VY[4], VZ[4];
  for (int i = 0; i < 4; ++i) {
    B a(0.0), ay(0.0), az(0.0);
    for (int j = 0; j < 4; ++j) {
      alignas(64) double c[4][W];
      for (int l = 0; l < W; ++l) {
        const float* row = g.v + base[l] + (long(i) * g.ny + j) * g.nz;
        c[0][l] = row[0];
        c[1][l] = row[1];
        c[2][l] = row[2];
        c[3][l] = row[3];
      }
      const B c0 = B::load_aligned(c[0]), c1 = B::load_aligned(c[1]), c2 = B::load_aligned(c[2]),
              c3 = B::load_aligned(c[3]);
      const B vz = (wz[0] * c0 + wz[1] * c1) + (wz[2] * c2 + wz[3] * c3);
      const B vdz = (dz[0] * c0 + dz[1] * c1) + (dz[2] * c2 + dz[3] * c3);
      a = a + wy[j] * vz;
      ay = ay + dy[j] * vz;
      az = az + wy[j] * vdz;
    }
    V[i] = a;
    VY[i] = ay;
    VZ[i] = az;
  }
  n = (wx[0] * V[0] + wx[1] * V[1]) + (wx[2] * V[2] + wx[3] * V[3]);
  gx = ((dx[0] * V[0] + dx[1] * V[1]) + (dx[2] * V[2] + dx[3] * V[3])) * B(g.invH);
  gy = ((wx[0] * VY[0] + wx[1] * VY[1]) + (wx[2] * VY[2] + wx[3] * VY[3])) * B(g.invH);
  gz = ((wx[0] * VZ[0] + wx[1] * VZ[1]) + (wx[2] * VZ[2] + wx[3] * VZ[3])) * B(g.invH);
}

/// The constant-dt Sharma step (the tracer's: T = n dr/ds, D = grad(n^2)/2 = n grad n, dt fixed
/// at the seed) on the grid, W rays a batch: `nsteps` steps of dt from each seed.
template <class B>
void gridSharmaBatch(const LaneGridView& g, double dt, long nsteps, const double* x, const double* y,
                     const double* z, const double* tx, const double* ty, const double* tz, double* ex, double* ey,
                     double* ez, int count) {
  constexpr int W = int(B::size);
  const B h(dt), half(0.5), eighth(0.125), sixth(1.0 / 6.0), two(2.0), four(4.0);
  auto D = [&](const B& px, const B& py, const B& pz, B& Dx, B& Dy, B& Dz) {
    B n, a, b, c;
    tricubicLanes(g, px, py, pz, n, a, b, c);
    Dx = n * a;
    Dy = n * b;
    Dz = n * c;
  };
  for (int base = 0; base < count; base += W) {
    B rx = B::load_unaligned(x + base), ry = B::load_unaligned(y + base), rz = B::load_unaligned(z + base);
    B Tx = B::load_unaligned(tx + base), Ty = B::load_unaligned(ty + base), Tz = B::load_unaligned(tz + base);
    B Dx, Dy, Dz;
    D(rx, ry, rz, Dx, Dy, Dz);
    for (long i = 0; i < nsteps; ++i) {
      const B Ax = Dx * h, Ay = Dy * h, Az = Dz * h;
      B Bx, By, Bz;
      D(rx + Tx * (half * h) + Ax * (eighth * h), ry + Ty * (half * h) + Ay * (eighth * h),
        rz + Tz * (half * h) + Az * (eighth * h), Bx, By, Bz);
      Bx = Bx * h;
      By = By * h;
      Bz = Bz * h;
      B Cx, Cy, Cz;
      D(rx + Tx * h + Bx * (half * h), ry + Ty * h + By * (half * h), rz + Tz * h + Bz * (half * h), Cx, Cy, Cz);
      Cx = Cx * h;
      Cy = Cy * h;
      Cz = Cz * h;
      rx = rx + (Tx + (Ax + two * Bx) * sixth) * h;
      ry = ry + (Ty + (Ay + two * By) * sixth) * h;
      rz = rz + (Tz + (Az + two * Bz) * sixth) * h;
      Tx = Tx + (Ax + four * Bx + Cx) * sixth;
      Ty = Ty + (Ay + four * By + Cy) * sixth;
      Tz = Tz + (Az + four * Bz + Cz) * sixth;
      D(rx, ry, rz, Dx, Dy, Dz);
    }
    rx.store_unaligned(ex + base);
    ry.store_unaligned(ey + base);
    rz.store_unaligned(ez + base);
  }
}

}  // namespace grin::apps::lanes_detail
