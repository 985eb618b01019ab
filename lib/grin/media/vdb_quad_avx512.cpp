// The tricubic kernel of media/vdb.cpp (tricubicDirect) at four points at once: each four-lane
// float vector of the one-point kernel becomes one 128-bit quarter of a sixteen-lane AVX-512
// vector, point q in quarter q. As in vdb_pair_avx.cpp, every operation is a lane-wise IEEE
// operation or a shuffle within a 128-bit lane, in the one-point kernel's order and without
// fused multiply-adds (the build never contracts here), so each point's result is the
// one-point kernel's bit for bit. Compiled alone with -mavx512f (lib/CMakeLists.txt), with no
// grin header but vdb_pair.h and its helpers in an anonymous namespace, for the reason given in
// vdb_pair_avx.cpp; vdb.cpp calls it only where the running CPU has AVX-512F.
#include <immintrin.h>

#include "grin/media/vdb_pair.h"

namespace grin::vdb_detail {

namespace {

constexpr int kB = kPairRow;

inline __m512 rows(const float* const* s, int offset) {
  const __m512 lo = _mm512_castps128_ps512(_mm_loadu_ps(s[0] + offset));
  const __m512 a = _mm512_insertf32x4(lo, _mm_loadu_ps(s[1] + offset), 1);
  const __m512 b = _mm512_insertf32x4(a, _mm_loadu_ps(s[2] + offset), 2);
  return _mm512_insertf32x4(b, _mm_loadu_ps(s[3] + offset), 3);
}
inline __m512 quarters(float a, float b, float c, float d) {
  return _mm512_setr_ps(a, a, a, a, b, b, b, b, c, c, c, c, d, d, d, d);
}
inline __m512 lanes(float x0, float x1, float x2, float x3) {
  return _mm512_setr_ps(x0, x1, x2, x3, x0, x1, x2, x3, x0, x1, x2, x3, x0, x1, x2, x3);
}
inline __m512 add(__m512 x, __m512 y) { return _mm512_add_ps(x, y); }
inline __m512 sub(__m512 x, __m512 y) { return _mm512_sub_ps(x, y); }
inline __m512 mul(__m512 x, __m512 y) { return _mm512_mul_ps(x, y); }

struct Weights {
  __m512 w, u, e;
};
// axisWeights of vdb.cpp for the four points' fractions along one axis (t[0], t[3], t[6], t[9]).
inline Weights weights(const double* t) {
  const __m512 F = quarters(float(t[0]), float(t[3]), float(t[6]), float(t[9]));
  const __m512 w3 = lanes(-0.5f, 1.5f, -1.5f, 0.5f), w2 = lanes(1.0f, -2.5f, 2.0f, -0.5f),
               w1 = lanes(-0.5f, 0.0f, 0.5f, 0.0f), w0 = lanes(0.0f, 1.0f, 0.0f, 0.0f);
  const __m512 u3 = lanes(0.5f, -1.0f, 0.5f, 0.0f), u2 = lanes(-1.0f, 1.5f, -0.5f, 0.0f),
               u1 = lanes(0.5f, 0.5f, 0.0f, 0.0f);
  const __m512 e2 = lanes(1.5f, -3.0f, 1.5f, 0.0f), e1 = lanes(-2.0f, 3.0f, -1.0f, 0.0f),
               e0 = lanes(0.5f, 0.5f, 0.0f, 0.0f);
  Weights r;
  r.w = add(mul(add(mul(add(mul(w3, F), w2), F), w1), F), w0);
  r.u = mul(add(mul(add(mul(u3, F), u2), F), u1), F);
  r.e = add(mul(add(mul(e2, F), e1), F), e0);
  return r;
}

// Lane L of each quarter in all four of its lanes. (shuffle_ps of v with itself, not permute_ps:
// GCC 12's header of the latter warns of an uninitialized variable in the inline function.)
template <int L>
inline __m512 splat(__m512 v) {
  return _mm512_shuffle_ps(v, v, L * 0x55);
}

// The unpacks with every lane selected (GCC 12's header of the unmasked forms warns as above;
// so for the rounding and the conversion below).
inline __m512 unpacklo(__m512 x, __m512 y) { return _mm512_maskz_unpacklo_ps(0xffff, x, y); }
inline __m512 unpackhi(__m512 x, __m512 y) { return _mm512_maskz_unpackhi_ps(0xffff, x, y); }

// sums4 of vdb.cpp in each quarter: (sum p, sum q, sum r, sum s), each as (x0 + x2) + (x1 + x3).
inline __m512 sums4(__m512 p, __m512 q, __m512 r, __m512 s) {
  const __m512 pq = add(unpacklo(p, q), unpackhi(p, q));
  const __m512 rs = add(unpacklo(r, s), unpackhi(r, s));
  return add(_mm512_shuffle_ps(pq, rs, _MM_SHUFFLE(1, 0, 1, 0)), _mm512_shuffle_ps(pq, rs, _MM_SHUFFLE(3, 2, 3, 2)));
}

}  // namespace

void tricubicQuadAvx512(const float* const* s, const double* t, double reference, QuadResult& out) {
  const Weights x = weights(t), y = weights(t + 1), z = weights(t + 2);
  constexpr int c = (kB + 1) * kB + 1;
  const float v0[4] = {s[0][c], s[1][c], s[2][c], s[3][c]};
  const __m512 V0 = quarters(v0[0], v0[1], v0[2], v0[3]);
  const __m512 uy0 = splat<0>(y.u), uy1 = splat<1>(y.u), uy2 = splat<2>(y.u);
  const __m512 ey0 = splat<0>(y.e), ey1 = splat<1>(y.e), ey2 = splat<2>(y.e);
  __m512 A[4], AY[4];
  for (int i = 0; i < 4; ++i) {
    const int o = i * kB * kB;
    const __m512 r0 = rows(s, o), r1 = rows(s, o + kB), r2 = rows(s, o + 2 * kB), r3 = rows(s, o + 3 * kB);
    const __m512 d1 = sub(r1, r0), d2 = sub(r2, r1), d3 = sub(r3, r2);
    A[i] = add(sub(r1, V0), add(add(mul(uy0, d1), mul(uy1, d2)), mul(uy2, d3)));
    AY[i] = add(add(mul(ey0, d1), mul(ey1, d2)), mul(ey2, d3));
  }
  const __m512 D1 = sub(A[1], A[0]), D2 = sub(A[2], A[1]), D3 = sub(A[3], A[2]);
  const __m512 N = add(A[1], add(add(mul(splat<0>(x.u), D1), mul(splat<1>(x.u), D2)), mul(splat<2>(x.u), D3)));
  const __m512 GX = add(add(mul(splat<0>(x.e), D1), mul(splat<1>(x.e), D2)), mul(splat<2>(x.e), D3));
  const __m512 GY = add(add(mul(splat<0>(x.w), AY[0]), mul(splat<1>(x.w), AY[1])),
                        add(mul(splat<2>(x.w), AY[2]), mul(splat<3>(x.w), AY[3])));
  // N's lane differences (N1 - N0, N2 - N1, N3 - N2, 0) in each quarter.
  const __m512 zero = _mm512_setzero_ps();
  const __m512 dN = sub(_mm512_mask_blend_ps(0x8888, _mm512_shuffle_ps(N, N, _MM_SHUFFLE(3, 3, 2, 1)), zero),
                        _mm512_mask_blend_ps(0x8888, _mm512_shuffle_ps(N, N, _MM_SHUFFLE(2, 2, 1, 0)), zero));
  const __m512 S = sums4(mul(dN, z.u), mul(dN, z.e), mul(GX, z.w), mul(GY, z.w));
  alignas(64) float sv[16], nv[16];
  _mm512_store_ps(sv, S);
  _mm512_store_ps(nv, N);
  for (int q = 0; q < 4; ++q) {
    const float* sq = sv + 4 * q;
    out.n[q] = reference + (double(v0[q]) + (double(nv[4 * q + 1]) + double(sq[0])));
    out.g[q][0] = sq[2];
    out.g[q][1] = sq[3];
    out.g[q][2] = sq[1];
  }
}

namespace {

inline __m512d ld(const double* p) { return _mm512_load_pd(p); }
inline __m512d dadd(__m512d a, __m512d b) { return _mm512_add_pd(a, b); }
inline __m512d dmul(__m512d a, __m512d b) { return _mm512_mul_pd(a, b); }
inline __m512d dset(double v) { return _mm512_set1_pd(v); }

// VdbMedium::evalIn's steps up to its block: index coordinates, the range check, the floors
// (floorNear's value: the floor, signed zero kept), the cells and the fractions; points
// [at, at + 8).
inline void cells(LanePoints& p, int at, __m512d x, __m512d y, __m512d z, const GridFrame& g) {
  const __m512d px = dmul(_mm512_sub_pd(x, dset(g.ox)), dset(g.ix));
  const __m512d py = dmul(_mm512_sub_pd(y, dset(g.oy)), dset(g.iy));
  const __m512d pz = dmul(_mm512_sub_pd(z, dset(g.oz)), dset(g.iz));
  const __m512d far = dset(g.far);
  // |v| < far, false for NaN: as evalIn's test.
  const __mmask8 near = _mm512_cmp_pd_mask(_mm512_abs_pd(px), far, _CMP_LT_OQ) &
                        _mm512_cmp_pd_mask(_mm512_abs_pd(py), far, _CMP_LT_OQ) &
                        _mm512_cmp_pd_mask(_mm512_abs_pd(pz), far, _CMP_LT_OQ);
  const __m512d fx = _mm512_maskz_roundscale_pd(0xff, px, _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
  const __m512d fy = _mm512_maskz_roundscale_pd(0xff, py, _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
  const __m512d fz = _mm512_maskz_roundscale_pd(0xff, pz, _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
  _mm512_store_pd(p.x + at, x);
  _mm512_store_pd(p.y + at, y);
  _mm512_store_pd(p.z + at, z);
  _mm512_store_pd(p.fx + at, _mm512_sub_pd(px, fx));
  _mm512_store_pd(p.fy + at, _mm512_sub_pd(py, fy));
  _mm512_store_pd(p.fz + at, _mm512_sub_pd(pz, fz));
  // Far points' values are never read (their bit is clear); the conversion of a huge or NaN
  // value gives the integer indefinite, not a trap.
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(p.cx + at), _mm512_maskz_cvttpd_epi32(0xff, fx));
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(p.cy + at), _mm512_maskz_cvttpd_epi32(0xff, fy));
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(p.cz + at), _mm512_maskz_cvttpd_epi32(0xff, fz));
  p.near = (p.near & ~(0xffu << at)) | (unsigned(near) << at);
}

}  // namespace

void lanesMiddleAvx512(LaneSteps& s, LanePoints& p, const GridFrame& g) {
  const __m512d h = ld(s.h);
  const __m512d Ax = dmul(ld(s.D0x), h), Ay = dmul(ld(s.D0y), h), Az = dmul(ld(s.D0z), h);
  _mm512_store_pd(s.Ax, Ax);
  _mm512_store_pd(s.Ay, Ay);
  _mm512_store_pd(s.Az, Az);
  // s0.r + s0.T * (0.5 * h) + A * (0.125 * h)
  const __m512d hh = dmul(dset(0.5), h), he = dmul(dset(0.125), h);
  const __m512d x = dadd(dadd(ld(s.rx), dmul(ld(s.Tx), hh)), dmul(Ax, he));
  const __m512d y = dadd(dadd(ld(s.ry), dmul(ld(s.Ty), hh)), dmul(Ay, he));
  const __m512d z = dadd(dadd(ld(s.rz), dmul(ld(s.Tz), hh)), dmul(Az, he));
  cells(p, 0, x, y, z, g);
}

void lanesLastAvx512(LaneSteps& s, LanePoints& p, const GridFrame& g) {
  const __m512d h = ld(s.h);
  const __m512d Bx = dmul(ld(s.D2x), h), By = dmul(ld(s.D2y), h), Bz = dmul(ld(s.D2z), h);
  _mm512_store_pd(s.Bx, Bx);
  _mm512_store_pd(s.By, By);
  _mm512_store_pd(s.Bz, Bz);
  const __m512d rx = ld(s.rx), ry = ld(s.ry), rz = ld(s.rz), Tx = ld(s.Tx), Ty = ld(s.Ty), Tz = ld(s.Tz);
  // s0.r + s0.T * h + B * (0.5 * h)
  const __m512d hh = dmul(dset(0.5), h);
  cells(p, 0, dadd(dadd(rx, dmul(Tx, h)), dmul(Bx, hh)), dadd(dadd(ry, dmul(Ty, h)), dmul(By, hh)),
        dadd(dadd(rz, dmul(Tz, h)), dmul(Bz, hh)), g);
  // s0.r + (s0.T + (A + 2.0 * B) * (1.0 / 6.0)) * h
  const __m512d two = dset(2.0), sixth = dset(1.0 / 6.0);
  const __m512d ex = dadd(rx, dmul(dadd(Tx, dmul(dadd(ld(s.Ax), dmul(two, Bx)), sixth)), h));
  const __m512d ey = dadd(ry, dmul(dadd(Ty, dmul(dadd(ld(s.Ay), dmul(two, By)), sixth)), h));
  const __m512d ez = dadd(rz, dmul(dadd(Tz, dmul(dadd(ld(s.Az), dmul(two, Bz)), sixth)), h));
  cells(p, 8, ex, ey, ez, g);
}

void lanesFinishAvx512(LaneSteps& s) {
  const __m512d h = ld(s.h), four = dset(4.0), sixth = dset(1.0 / 6.0);
  // s0.T + (A + 4.0 * B + C) * (1.0 / 6.0), C = S3.D * h
  _mm512_store_pd(s.eTx, dadd(ld(s.Tx), dmul(dadd(dadd(ld(s.Ax), dmul(four, ld(s.Bx))), dmul(ld(s.D3x), h)), sixth)));
  _mm512_store_pd(s.eTy, dadd(ld(s.Ty), dmul(dadd(dadd(ld(s.Ay), dmul(four, ld(s.By))), dmul(ld(s.D3y), h)), sixth)));
  _mm512_store_pd(s.eTz, dadd(ld(s.Tz), dmul(dadd(dadd(ld(s.Az), dmul(four, ld(s.Bz))), dmul(ld(s.D3z), h)), sixth)));
  _mm512_store_pd(s.et, dadd(ld(s.t), h));
  // s0.L + h / 6.0 * (S0.n * S0.n + 4.0 * S2.n * S2.n + S3.n * S3.n), s likewise
  const __m512d h6 = _mm512_div_pd(h, dset(6.0));
  const __m512d n0 = ld(s.n0), n2 = ld(s.n2), n3 = ld(s.n3);
  _mm512_store_pd(s.eL, dadd(ld(s.L), dmul(h6, dadd(dadd(dmul(n0, n0), dmul(dmul(four, n2), n2)), dmul(n3, n3)))));
  _mm512_store_pd(s.es, dadd(ld(s.s), dmul(h6, dadd(dadd(n0, dmul(four, n2)), n3))));
}

}  // namespace grin::vdb_detail
