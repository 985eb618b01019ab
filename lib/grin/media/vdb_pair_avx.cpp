// The tricubic kernel of media/vdb.cpp (tricubicDirect) at two points at once: each four-lane
// float vector of the one-point kernel becomes one half of an eight-lane AVX vector, the first
// point in the low half, the second in the high. Every operation is a lane-wise IEEE operation
// or an in-lane shuffle of the one-point kernel, in its order and without fused multiply-adds
// (AVX has none; the build never contracts here), so each point's result is the one-point
// kernel's bit for bit. This file alone is compiled with -mavx (lib/CMakeLists.txt), includes
// no grin header but vdb_pair.h, and keeps its helpers in an anonymous namespace: an inline
// function of a shared header compiled here with AVX could otherwise be the copy the linker
// keeps for the whole program. vdb.cpp calls it only where the running CPU has AVX.
#include <immintrin.h>

#include "grin/media/vdb_pair.h"

namespace grin::vdb_detail {

namespace {

constexpr int kB = kPairRow;

inline __m256 rows(const float* a, const float* b) {
  return _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_loadu_ps(a)), _mm_loadu_ps(b), 1);
}
inline __m256 both(float a, float b) {
  return _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_set1_ps(a)), _mm_set1_ps(b), 1);
}
inline __m256 lanes(float x0, float x1, float x2, float x3) {
  const __m128 v = _mm_setr_ps(x0, x1, x2, x3);
  return _mm256_insertf128_ps(_mm256_castps128_ps256(v), v, 1);
}

struct Weights {
  __m256 w, u, e;
};
// axisWeights of vdb.cpp for the two points' fractions along one axis.
inline Weights weights(double ta, double tb) {
  const __m256 F = both(float(ta), float(tb));
  const __m256 w3 = lanes(-0.5f, 1.5f, -1.5f, 0.5f), w2 = lanes(1.0f, -2.5f, 2.0f, -0.5f),
               w1 = lanes(-0.5f, 0.0f, 0.5f, 0.0f), w0 = lanes(0.0f, 1.0f, 0.0f, 0.0f);
  const __m256 u3 = lanes(0.5f, -1.0f, 0.5f, 0.0f), u2 = lanes(-1.0f, 1.5f, -0.5f, 0.0f),
               u1 = lanes(0.5f, 0.5f, 0.0f, 0.0f);
  const __m256 e2 = lanes(1.5f, -3.0f, 1.5f, 0.0f), e1 = lanes(-2.0f, 3.0f, -1.0f, 0.0f),
               e0 = lanes(0.5f, 0.5f, 0.0f, 0.0f);
  Weights r;
  r.w = _mm256_add_ps(_mm256_mul_ps(_mm256_add_ps(_mm256_mul_ps(_mm256_add_ps(_mm256_mul_ps(w3, F), w2), F), w1), F), w0);
  r.u = _mm256_mul_ps(_mm256_add_ps(_mm256_mul_ps(_mm256_add_ps(_mm256_mul_ps(u3, F), u2), F), u1), F);
  r.e = _mm256_add_ps(_mm256_mul_ps(_mm256_add_ps(_mm256_mul_ps(e2, F), e1), F), e0);
  return r;
}

template <int L>
inline __m256 splat(__m256 v) {
  return _mm256_permute_ps(v, L * 0x55);
}
inline __m256 add(__m256 x, __m256 y) { return _mm256_add_ps(x, y); }
inline __m256 sub(__m256 x, __m256 y) { return _mm256_sub_ps(x, y); }
inline __m256 mul(__m256 x, __m256 y) { return _mm256_mul_ps(x, y); }

// sums4 of vdb.cpp in each half: (sum p, sum q, sum r, sum s), each as (x0 + x2) + (x1 + x3).
inline __m256 sums4(__m256 p, __m256 q, __m256 r, __m256 s) {
  const __m256 pq = add(_mm256_unpacklo_ps(p, q), _mm256_unpackhi_ps(p, q));
  const __m256 rs = add(_mm256_unpacklo_ps(r, s), _mm256_unpackhi_ps(r, s));
  return add(_mm256_shuffle_ps(pq, rs, _MM_SHUFFLE(1, 0, 1, 0)), _mm256_shuffle_ps(pq, rs, _MM_SHUFFLE(3, 2, 3, 2)));
}

}  // namespace

void tricubicPairAvx(const float* a, const float* b, const double* t, double reference, PairResult& out) {
  const Weights x = weights(t[0], t[3]), y = weights(t[1], t[4]), z = weights(t[2], t[5]);
  const float va = a[(kB + 1) * kB + 1], vb = b[(kB + 1) * kB + 1];
  const __m256 V0 = both(va, vb);
  const __m256 uy0 = splat<0>(y.u), uy1 = splat<1>(y.u), uy2 = splat<2>(y.u);
  const __m256 ey0 = splat<0>(y.e), ey1 = splat<1>(y.e), ey2 = splat<2>(y.e);
  __m256 A[4], AY[4];
  for (int i = 0; i < 4; ++i) {
    const float *ra = a + i * kB * kB, *rb = b + i * kB * kB;
    const __m256 r0 = rows(ra, rb), r1 = rows(ra + kB, rb + kB), r2 = rows(ra + 2 * kB, rb + 2 * kB),
                 r3 = rows(ra + 3 * kB, rb + 3 * kB);
    const __m256 d1 = sub(r1, r0), d2 = sub(r2, r1), d3 = sub(r3, r2);
    A[i] = add(sub(r1, V0), add(add(mul(uy0, d1), mul(uy1, d2)), mul(uy2, d3)));
    AY[i] = add(add(mul(ey0, d1), mul(ey1, d2)), mul(ey2, d3));
  }
  const __m256 D1 = sub(A[1], A[0]), D2 = sub(A[2], A[1]), D3 = sub(A[3], A[2]);
  const __m256 N = add(A[1], add(add(mul(splat<0>(x.u), D1), mul(splat<1>(x.u), D2)), mul(splat<2>(x.u), D3)));
  const __m256 GX = add(add(mul(splat<0>(x.e), D1), mul(splat<1>(x.e), D2)), mul(splat<2>(x.e), D3));
  const __m256 GY = add(add(mul(splat<0>(x.w), AY[0]), mul(splat<1>(x.w), AY[1])),
                        add(mul(splat<2>(x.w), AY[2]), mul(splat<3>(x.w), AY[3])));
  // N's lane differences (N1 - N0, N2 - N1, N3 - N2, 0) in each half.
  const __m256 zero = _mm256_setzero_ps();
  const __m256 dN = sub(_mm256_blend_ps(_mm256_permute_ps(N, _MM_SHUFFLE(3, 3, 2, 1)), zero, 0x88),
                        _mm256_blend_ps(_mm256_permute_ps(N, _MM_SHUFFLE(2, 2, 1, 0)), zero, 0x88));
  const __m256 S = sums4(mul(dN, z.u), mul(dN, z.e), mul(GX, z.w), mul(GY, z.w));
  alignas(32) float s[8], n[8];
  _mm256_store_ps(s, S);
  _mm256_store_ps(n, N);
  const float v0[2] = {va, vb};
  for (int q = 0; q < 2; ++q) {
    const float* sq = s + 4 * q;
    out.n[q] = reference + (double(v0[q]) + (double(n[4 * q + 1]) + double(sq[0])));
    out.g[q][0] = sq[2];
    out.g[q][1] = sq[3];
    out.g[q][2] = sq[1];
  }
}

}  // namespace grin::vdb_detail
