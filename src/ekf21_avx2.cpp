// AVX2+FMA kernels of Ekf21 (src/ekf21_kernels.hpp). Every function here that uses AVX2 carries
// __attribute__((target("avx2,fma"))) and is only called after cpuHasAvx2Fma(); the file includes no
// Eigen and no other inline library code, so nothing compiled for AVX2 can be picked by the linker
// for a caller on a CPU without it.
#include <immintrin.h>

#include "ekf21_kernels.hpp"

#define ORIENT_AVX2 __attribute__((target("avx2,fma"), always_inline)) inline

namespace orient::detail {

namespace {

constexpr int kN = 14;

// A 14-row column in registers: double as 4 + 4 + 4 + 2 rows, float as 8 + 4 + 2.
template <typename T>
struct Col;

template <>
struct Col<double> {
  __m256d a, b, c;
  __m128d d;
  ORIENT_AVX2 static Col load(const double* p) {
    return {_mm256_loadu_pd(p), _mm256_loadu_pd(p + 4), _mm256_loadu_pd(p + 8), _mm_loadu_pd(p + 12)};
  }
  ORIENT_AVX2 void store(double* p) const {
    _mm256_storeu_pd(p, a);
    _mm256_storeu_pd(p + 4, b);
    _mm256_storeu_pd(p + 8, c);
    _mm_storeu_pd(p + 12, d);
  }
  ORIENT_AVX2 Col scaled(double s) const {
    const __m256d v = _mm256_set1_pd(s);
    return {_mm256_mul_pd(a, v), _mm256_mul_pd(b, v), _mm256_mul_pd(c, v),
            _mm_mul_pd(d, _mm256_castpd256_pd128(v))};
  }
  // this += x s
  ORIENT_AVX2 void fmadd(const Col& x, double s) {
    const __m256d v = _mm256_set1_pd(s);
    a = _mm256_fmadd_pd(x.a, v, a);
    b = _mm256_fmadd_pd(x.b, v, b);
    c = _mm256_fmadd_pd(x.c, v, c);
    d = _mm_fmadd_pd(x.d, _mm256_castpd256_pd128(v), d);
  }
  // this −= x s (not fmadd(x, −s): negating the scalar costs a load, an xor and a broadcast where
  // vbroadcastsd from memory is one instruction — measured +191 instructions per 9D sample)
  ORIENT_AVX2 void fnmadd(const Col& x, double s) {
    const __m256d v = _mm256_set1_pd(s);
    a = _mm256_fnmadd_pd(x.a, v, a);
    b = _mm256_fnmadd_pd(x.b, v, b);
    c = _mm256_fnmadd_pd(x.c, v, c);
    d = _mm_fnmadd_pd(x.d, _mm256_castpd256_pd128(v), d);
  }
  // The same on rows 0..11 only (d untouched).
  ORIENT_AVX2 static Col loadTop(const double* p) {
    return {_mm256_loadu_pd(p), _mm256_loadu_pd(p + 4), _mm256_loadu_pd(p + 8), _mm_setzero_pd()};
  }
  ORIENT_AVX2 void storeTop(double* p) const {
    _mm256_storeu_pd(p, a);
    _mm256_storeu_pd(p + 4, b);
    _mm256_storeu_pd(p + 8, c);
  }
  ORIENT_AVX2 void fnmaddTop(const Col& x, double s) {
    const __m256d v = _mm256_set1_pd(s);
    a = _mm256_fnmadd_pd(x.a, v, a);
    b = _mm256_fnmadd_pd(x.b, v, b);
    c = _mm256_fnmadd_pd(x.c, v, c);
  }
};

template <>
struct Col<float> {
  __m256 a;
  __m128 b, c;  // c: rows 12, 13 in the low half
  ORIENT_AVX2 static Col load(const float* p) {
    return {_mm256_loadu_ps(p), _mm_loadu_ps(p + 8),
            _mm_loadl_pi(_mm_setzero_ps(), reinterpret_cast<const __m64*>(p + 12))};
  }
  ORIENT_AVX2 void store(float* p) const {
    _mm256_storeu_ps(p, a);
    _mm_storeu_ps(p + 8, b);
    _mm_storel_pi(reinterpret_cast<__m64*>(p + 12), c);
  }
  ORIENT_AVX2 Col scaled(float s) const {
    const __m256 v = _mm256_set1_ps(s);
    const __m128 v4 = _mm256_castps256_ps128(v);
    return {_mm256_mul_ps(a, v), _mm_mul_ps(b, v4), _mm_mul_ps(c, v4)};
  }
  ORIENT_AVX2 void fmadd(const Col& x, float s) {
    const __m256 v = _mm256_set1_ps(s);
    const __m128 v4 = _mm256_castps256_ps128(v);
    a = _mm256_fmadd_ps(x.a, v, a);
    b = _mm_fmadd_ps(x.b, v4, b);
    c = _mm_fmadd_ps(x.c, v4, c);
  }
  ORIENT_AVX2 void fnmadd(const Col& x, float s) {
    const __m256 v = _mm256_set1_ps(s);
    const __m128 v4 = _mm256_castps256_ps128(v);
    a = _mm256_fnmadd_ps(x.a, v, a);
    b = _mm_fnmadd_ps(x.b, v4, b);
    c = _mm_fnmadd_ps(x.c, v4, c);
  }
  // The same on rows 0..11 only (c untouched).
  ORIENT_AVX2 static Col loadTop(const float* p) {
    return {_mm256_loadu_ps(p), _mm_loadu_ps(p + 8), _mm_setzero_ps()};
  }
  ORIENT_AVX2 void storeTop(float* p) const {
    _mm256_storeu_ps(p, a);
    _mm_storeu_ps(p + 8, b);
  }
  ORIENT_AVX2 void fnmaddTop(const Col& x, float s) {
    const __m256 v = _mm256_set1_ps(s);
    a = _mm256_fnmadd_ps(x.a, v, a);
    b = _mm_fnmadd_ps(x.b, _mm256_castps256_ps128(v), b);
  }
};

// Rows 12, 13 of columns 0..11 of P from rows 0..11 of columns 12, 13 (P(12, j) = P(j, 12)).
ORIENT_AVX2 void mirrorLastRows(double* P) {
  const double* c12 = P + 12 * kN;
  const double* c13 = P + 13 * kN;
  for (int j = 0; j < 12; j += 4) {
    const __m256d a = _mm256_loadu_pd(c12 + j), b = _mm256_loadu_pd(c13 + j);
    const __m256d lo = _mm256_unpacklo_pd(a, b), hi = _mm256_unpackhi_pd(a, b);  // rows j, j+2 | j+1, j+3
    _mm_storeu_pd(P + j * kN + 12, _mm256_castpd256_pd128(lo));
    _mm_storeu_pd(P + (j + 1) * kN + 12, _mm256_castpd256_pd128(hi));
    _mm_storeu_pd(P + (j + 2) * kN + 12, _mm256_extractf128_pd(lo, 1));
    _mm_storeu_pd(P + (j + 3) * kN + 12, _mm256_extractf128_pd(hi, 1));
  }
}

ORIENT_AVX2 void mirrorLastRows(float* P) {
  const float* c12 = P + 12 * kN;
  const float* c13 = P + 13 * kN;
  for (int j = 0; j < 12; j += 4) {
    const __m128 a = _mm_loadu_ps(c12 + j), b = _mm_loadu_ps(c13 + j);
    const __m128 lo = _mm_unpacklo_ps(a, b), hi = _mm_unpackhi_ps(a, b);  // rows j, j+1 | j+2, j+3
    _mm_storel_pi(reinterpret_cast<__m64*>(P + j * kN + 12), lo);
    _mm_storeh_pi(reinterpret_cast<__m64*>(P + (j + 1) * kN + 12), lo);
    _mm_storel_pi(reinterpret_cast<__m64*>(P + (j + 2) * kN + 12), hi);
    _mm_storeh_pi(reinterpret_cast<__m64*>(P + (j + 3) * kN + 12), hi);
  }
}

template <typename T>
ORIENT_AVX2 void gainColumns(const T* P, int bias_col, const GainTerm<T>* terms, int n_terms, T* C) {
  Col<T> c0 = Col<T>::load(P + kN * bias_col);
  Col<T> c1 = Col<T>::load(P + kN * (bias_col + 1));
  Col<T> c2 = Col<T>::load(P + kN * (bias_col + 2));
  for (int t = 0; t < n_terms; ++t) {
    const Col<T> p = Col<T>::load(P + kN * terms[t].col);
    c0.fmadd(p, terms[t].h[0]);
    c1.fmadd(p, terms[t].h[1]);
    c2.fmadd(p, terms[t].h[2]);
  }
  c0.store(C);
  c1.store(C + kN);
  c2.store(C + 2 * kN);
}

template <typename T>
ORIENT_AVX2 void correct(T* P, const T* C, const T* L, const T* z, T* dx) {
  // W Lᵀ = C, column by column (L's diagonal comes as reciprocals)
  const T i00 = L[0], i11 = L[2], i22 = L[5];
  const Col<T> w0 = Col<T>::load(C).scaled(i00);
  Col<T> w1 = Col<T>::load(C + kN);
  w1.fnmadd(w0, L[1]);
  w1 = w1.scaled(i11);
  Col<T> w2 = Col<T>::load(C + 2 * kN);
  w2.fnmadd(w0, L[3]);
  w2.fnmadd(w1, L[4]);
  w2 = w2.scaled(i22);
  Col<T> d = w0.scaled(z[0]);
  d.fmadd(w1, z[1]);
  d.fmadd(w2, z[2]);
  d.store(dx);
  // W in memory once, for the scalar W(j, k) of each column
  alignas(32) T W[3][16];
  w0.store(W[0]);
  w1.store(W[1]);
  w2.store(W[2]);
  // P ← P − W Wᵀ. Columns 12 and 13 whole; of columns 0..11 only rows 0..11 (the rows that fill
  // whole registers), their rows 12, 13 then copied from rows j of columns 12, 13: P is symmetric to
  // the last bit and P(i, j) − Σ W(i, k) W(j, k) is the same sequence of fused operations as for
  // P(j, i), so the copies are the values the full square would have computed, for a fifth fewer
  // operations.
  for (int j = 12; j < kN; ++j) {
    Col<T> col = Col<T>::load(P + kN * j);
    col.fnmadd(w0, W[0][j]);
    col.fnmadd(w1, W[1][j]);
    col.fnmadd(w2, W[2][j]);
    col.store(P + kN * j);
  }
  mirrorLastRows(P);
  for (int j = 0; j < 12; ++j) {
    Col<T> col = Col<T>::loadTop(P + kN * j);
    col.fnmaddTop(w0, W[0][j]);
    col.fnmaddTop(w1, W[1][j]);
    col.fnmaddTop(w2, W[2][j]);
    col.storeTop(P + kN * j);
  }
}

// Columns i..i+3 of P, rows 0..3, from the transpose of the rows r0..r3 (4×4).
ORIENT_AVX2 void transposeStore(double* P, __m256d r0, __m256d r1, __m256d r2, __m256d r3, int i) {
  const __m256d t0 = _mm256_unpacklo_pd(r0, r1), t1 = _mm256_unpackhi_pd(r0, r1);
  const __m256d t2 = _mm256_unpacklo_pd(r2, r3), t3 = _mm256_unpackhi_pd(r2, r3);
  _mm256_storeu_pd(P + i * kN, _mm256_permute2f128_pd(t0, t2, 0x20));
  _mm256_storeu_pd(P + (i + 1) * kN, _mm256_permute2f128_pd(t1, t3, 0x20));
  _mm256_storeu_pd(P + (i + 2) * kN, _mm256_permute2f128_pd(t0, t2, 0x31));
  _mm256_storeu_pd(P + (i + 3) * kN, _mm256_permute2f128_pd(t1, t3, 0x31));
}

// The η rows 3..13 of P from the new η columns m0, m1, m2 (P(c, i) = Mt(i, c) for i ≥ 3), written
// as rows 0..3 of columns i ≥ 4 with 4×4 transposes of [m0, m1, m2, P(:, 3)] (P(i, 3) = P(3, i),
// P symmetric) — one store per column instead of three scalar copies; column 3 (whose row 3 is
// the diagonal) entry by entry. The float version below does the same in 128-bit blocks.
ORIENT_AVX2 void mirrorEtaRows(double* P, const double (*Mt)[16], const Col<double>* m,
                               const Col<double>& g0) {
  for (int c = 0; c < 3; ++c) P[3 * kN + c] = Mt[c][3];
  transposeStore(P, m[0].b, m[1].b, m[2].b, g0.b, 4);
  transposeStore(P, m[0].c, m[1].c, m[2].c, g0.c, 8);
  const __m128d u0 = _mm_unpacklo_pd(m[0].d, m[1].d), u1 = _mm_unpackhi_pd(m[0].d, m[1].d);
  const __m128d v0 = _mm_unpacklo_pd(m[2].d, g0.d), v1 = _mm_unpackhi_pd(m[2].d, g0.d);
  _mm256_storeu_pd(P + 12 * kN, _mm256_insertf128_pd(_mm256_castpd128_pd256(u0), v0, 1));
  _mm256_storeu_pd(P + 13 * kN, _mm256_insertf128_pd(_mm256_castpd128_pd256(u1), v1, 1));
}

ORIENT_AVX2 void mirrorEtaRows(float* P, const float (*Mt)[16], const Col<float>* m, const Col<float>& g0) {
  for (int c = 0; c < 3; ++c) P[3 * kN + c] = Mt[c][3];
  // rows 4..7 (upper half of a), 8..11 (b), 12, 13 (low half of c) of [m0, m1, m2, P(:, 3)]
  __m128 r[3][4];
  for (int k = 0; k < 4; ++k) {
    const Col<float>& v = k < 3 ? m[k] : g0;
    r[0][k] = _mm256_extractf128_ps(v.a, 1);
    r[1][k] = v.b;
    r[2][k] = v.c;
  }
  for (int blk = 0; blk < 3; ++blk) {
    __m128 r0 = r[blk][0], r1 = r[blk][1], r2 = r[blk][2], r3 = r[blk][3];
    _MM_TRANSPOSE4_PS(r0, r1, r2, r3);
    const int i = 4 + 4 * blk;
    _mm_storeu_ps(P + i * kN, r0);
    _mm_storeu_ps(P + (i + 1) * kN, r1);
    if (blk < 2) {
      _mm_storeu_ps(P + (i + 2) * kN, r2);
      _mm_storeu_ps(P + (i + 3) * kN, r3);
    }
  }
}

template <typename T>
ORIENT_AVX2 void timeCovariance(T* P, const T* A, const T* q) {
  alignas(32) T Mt[3][16];
  const Col<T> g0 = Col<T>::load(P + 3 * kN), g1 = Col<T>::load(P + 4 * kN), g2 = Col<T>::load(P + 5 * kN);
  Col<T> m[3];
  for (int c = 0; c < 3; ++c) {
    m[c] = Col<T>::load(P + c * kN);
    m[c].fmadd(g0, A[c]);  // A(c, 0), column-major
    m[c].fmadd(g1, A[c + 3]);
    m[c].fmadd(g2, A[c + 6]);
    m[c].store(Mt[c]);
  }
  // rows 3..13 of the η columns are Mt (rows 0..2 are set below), and their mirror in the η rows
  for (int c = 0; c < 3; ++c) m[c].store(P + c * kN);
  mirrorEtaRows(P, Mt, m, g0);
  // E = Mt(0..2, :) + A Mt(3..5, :), symmetrised into the η,η block
  T E[3][3];
  for (int c = 0; c < 3; ++c) {
    for (int i = 0; i < 3; ++i) {
      E[c][i] = Mt[c][i] + A[i] * Mt[c][3] + A[i + 3] * Mt[c][4] + A[i + 6] * Mt[c][5];
    }
  }
  for (int c = 0; c < 3; ++c) {
    for (int i = 0; i < 3; ++i) P[c * kN + i] = T(0.5) * (E[c][i] + E[i][c]);
  }
  for (int i = 0; i < 3; ++i) P[i * (kN + 1)] += q[0];
  for (int i = 3; i < 12; ++i) P[i * (kN + 1)] += q[1 + (i - 3) / 3];
  P[12 * (kN + 1)] += q[4];
  P[13 * (kN + 1)] += q[4];
}

}  // namespace

bool cpuHasAvx2Fma() {
  // libgcc's feature test also requires the OS to save the YMM registers (XGETBV).
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
}

#define ORIENT_AVX2_FN __attribute__((target("avx2,fma")))

ORIENT_AVX2_FN void gainColumnsAvx2(const double* P, int b, const GainTerm<double>* t, int n, double* C) {
  gainColumns(P, b, t, n, C);
}
ORIENT_AVX2_FN void gainColumnsAvx2(const float* P, int b, const GainTerm<float>* t, int n, float* C) {
  gainColumns(P, b, t, n, C);
}
ORIENT_AVX2_FN void correctAvx2(double* P, const double* C, const double* L, const double* z, double* dx) {
  correct(P, C, L, z, dx);
}
ORIENT_AVX2_FN void correctAvx2(float* P, const float* C, const float* L, const float* z, float* dx) {
  correct(P, C, L, z, dx);
}
ORIENT_AVX2_FN void timeCovarianceAvx2(double* P, const double* A, const double* q) {
  timeCovariance(P, A, q);
}
ORIENT_AVX2_FN void timeCovarianceAvx2(float* P, const float* A, const float* q) { timeCovariance(P, A, q); }

}  // namespace orient::detail
