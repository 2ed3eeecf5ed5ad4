// AVX2+FMA kernels of Paper21 (src/paper21_kernels.hpp). As in src/ekf21_avx2.cpp, every function
// here that uses AVX2 carries __attribute__((target("avx2,fma"))) and is only called after
// cpuHasAvx2Fma(); the file includes no Eigen and no other inline library code.
//
// A 21-row column is split into full vectors (double: rows 0..19 as five of 4; float: rows 0..15
// as two of 8), for float a 4-row piece (rows 16..19), and row 20 on its own. The kernels work on
// memory operands (a column of P is loaded, updated and stored once) and keep the few broadcast
// scalars in registers: written with values of a struct of vectors, g++ spilled the structs
// through the stack and the set-up of the update cost as much as the update itself.
#include <immintrin.h>

#include "paper21_kernels.hpp"

#define ORIENT_AVX2 __attribute__((target("avx2,fma"), always_inline)) inline

namespace orient::detail {

namespace {

constexpr int kN = 21;

template <typename T>
struct Lanes;

template <>
struct Lanes<double> {
  using V = __m256d;
  static constexpr int kW = 4;     // rows per full vector
  static constexpr int kFull = 5;  // full vectors: rows 0..19
  static constexpr bool kQuad = false;
  ORIENT_AVX2 static V load(const double* p) { return _mm256_loadu_pd(p); }
  ORIENT_AVX2 static void store(double* p, V v) { _mm256_storeu_pd(p, v); }
  ORIENT_AVX2 static V set1(double s) { return _mm256_set1_pd(s); }
  ORIENT_AVX2 static V mul(V a, V b) { return _mm256_mul_pd(a, b); }
  ORIENT_AVX2 static V fmadd(V a, V b, V c) { return _mm256_fmadd_pd(a, b, c); }    // a b + c
  ORIENT_AVX2 static V fnmadd(V a, V b, V c) { return _mm256_fnmadd_pd(a, b, c); }  // c − a b
  // no 4-row piece for double; these are never called
  using Q = __m128d;
  ORIENT_AVX2 static Q loadq(const double*) { return _mm_setzero_pd(); }
  ORIENT_AVX2 static void storeq(double*, Q) {}
  ORIENT_AVX2 static Q setq(double) { return _mm_setzero_pd(); }
  ORIENT_AVX2 static Q mulq(Q a, Q) { return a; }
  ORIENT_AVX2 static Q fmaddq(Q, Q, Q c) { return c; }
  ORIENT_AVX2 static Q fnmaddq(Q, Q, Q c) { return c; }
};

template <>
struct Lanes<float> {
  using V = __m256;
  static constexpr int kW = 8;
  static constexpr int kFull = 2;      // rows 0..15
  static constexpr bool kQuad = true;  // rows 16..19
  ORIENT_AVX2 static V load(const float* p) { return _mm256_loadu_ps(p); }
  ORIENT_AVX2 static void store(float* p, V v) { _mm256_storeu_ps(p, v); }
  ORIENT_AVX2 static V set1(float s) { return _mm256_set1_ps(s); }
  ORIENT_AVX2 static V mul(V a, V b) { return _mm256_mul_ps(a, b); }
  ORIENT_AVX2 static V fmadd(V a, V b, V c) { return _mm256_fmadd_ps(a, b, c); }
  ORIENT_AVX2 static V fnmadd(V a, V b, V c) { return _mm256_fnmadd_ps(a, b, c); }
  using Q = __m128;
  ORIENT_AVX2 static Q loadq(const float* p) { return _mm_loadu_ps(p); }
  ORIENT_AVX2 static void storeq(float* p, Q v) { _mm_storeu_ps(p, v); }
  ORIENT_AVX2 static Q setq(float s) { return _mm_set1_ps(s); }
  ORIENT_AVX2 static Q mulq(Q a, Q b) { return _mm_mul_ps(a, b); }
  ORIENT_AVX2 static Q fmaddq(Q a, Q b, Q c) { return _mm_fmadd_ps(a, b, c); }
  ORIENT_AVX2 static Q fnmaddq(Q a, Q b, Q c) { return _mm_fnmadd_ps(a, b, c); }
};

// First row after the full vectors and the 4-row piece: the rows done one at a time.
template <typename T>
constexpr int kQuadRow = Lanes<T>::kFull* Lanes<T>::kW;
template <typename T>
constexpr int kScalarRow = kQuadRow<T> + (Lanes<T>::kQuad ? 4 : 0);

// a b + c and c − a b with one rounding, as the vector fmadd and fnmadd (builtins: no library code).
ORIENT_AVX2 double fmaScalar(double a, double b, double c) { return __builtin_fma(a, b, c); }
ORIENT_AVX2 float fmaScalar(float a, float b, float c) { return __builtin_fmaf(a, b, c); }
template <typename T>
ORIENT_AVX2 T fnmaddScalar(T a, T b, T c) {
  return fmaScalar(-a, b, c);
}

template <typename T>
ORIENT_AVX2 void gain21(const T* P, int bias_col, const GainTerm<T>* terms, int n_terms, T* C) {
  using L = Lanes<T>;
  using V = typename L::V;
  for (int c = 0; c < 3; ++c) {
    const T* b = P + kN * (bias_col + c);
    V acc[L::kFull];
    for (int k = 0; k < L::kFull; ++k) acc[k] = L::load(b + L::kW * k);
    typename L::Q accq = L::loadq(b + kQuadRow<T>);
    T acc1[kN - kScalarRow<T>];
    for (int i = kScalarRow<T>; i < kN; ++i) acc1[i - kScalarRow<T>] = b[i];
    for (int t = 0; t < n_terms; ++t) {
      const T* p = P + kN * terms[t].col;
      const T h = terms[t].h[c];
      const V hv = L::set1(h);
      for (int k = 0; k < L::kFull; ++k) acc[k] = L::fmadd(L::load(p + L::kW * k), hv, acc[k]);
      if constexpr (L::kQuad) accq = L::fmaddq(L::loadq(p + kQuadRow<T>), L::setq(h), accq);
      for (int i = kScalarRow<T>; i < kN; ++i)
        acc1[i - kScalarRow<T>] = fmaScalar(p[i], h, acc1[i - kScalarRow<T>]);
    }
    T* out = C + kN * c;
    for (int k = 0; k < L::kFull; ++k) L::store(out + L::kW * k, acc[k]);
    if constexpr (L::kQuad) L::storeq(out + kQuadRow<T>, accq);
    for (int i = kScalarRow<T>; i < kN; ++i) out[i] = acc1[i - kScalarRow<T>];
  }
}

template <typename T>
ORIENT_AVX2 void correct21(T* P, const T* C, const T* l, const T* z, T* dx) {
  using L = Lanes<T>;
  using V = typename L::V;
  using Q = typename L::Q;
  // M = C L⁻ᵀ (forward substitution on the rows) and dx = M z, stored for the downdate
  alignas(32) T M[3][24];
  {
    const V l0 = L::set1(l[0]), l1 = L::set1(l[1]), l2 = L::set1(l[2]), l3 = L::set1(l[3]),
            l4 = L::set1(l[4]), l5 = L::set1(l[5]), z0 = L::set1(z[0]), z1 = L::set1(z[1]),
            z2 = L::set1(z[2]);
    for (int k = 0; k < L::kFull; ++k) {
      const int r = L::kW * k;
      const V m0 = L::mul(L::load(C + r), l0);
      const V m1 = L::mul(L::fnmadd(m0, l1, L::load(C + kN + r)), l2);
      const V m2 = L::mul(L::fnmadd(m1, l4, L::fnmadd(m0, l3, L::load(C + 2 * kN + r))), l5);
      L::store(M[0] + r, m0);
      L::store(M[1] + r, m1);
      L::store(M[2] + r, m2);
      L::store(dx + r, L::fmadd(m2, z2, L::fmadd(m1, z1, L::mul(m0, z0))));
    }
  }
  if constexpr (L::kQuad) {
    const int r = kQuadRow<T>;
    const Q m0 = L::mulq(L::loadq(C + r), L::setq(l[0]));
    const Q m1 = L::mulq(L::fnmaddq(m0, L::setq(l[1]), L::loadq(C + kN + r)), L::setq(l[2]));
    const Q m2 =
        L::mulq(L::fnmaddq(m1, L::setq(l[4]), L::fnmaddq(m0, L::setq(l[3]), L::loadq(C + 2 * kN + r))),
                L::setq(l[5]));
    L::storeq(M[0] + r, m0);
    L::storeq(M[1] + r, m1);
    L::storeq(M[2] + r, m2);
    L::storeq(dx + r, L::fmaddq(m2, L::setq(z[2]), L::fmaddq(m1, L::setq(z[1]), L::mulq(m0, L::setq(z[0])))));
  }
  for (int i = kScalarRow<T>; i < kN; ++i) {
    const T m0 = C[i] * l[0];
    const T m1 = fnmaddScalar(m0, l[1], C[kN + i]) * l[2];
    const T m2 = fnmaddScalar(m1, l[4], fnmaddScalar(m0, l[3], C[2 * kN + i])) * l[5];
    M[0][i] = m0;
    M[1][i] = m1;
    M[2][i] = m2;
    dx[i] = fmaScalar(m2, z[2], fmaScalar(m1, z[1], m0 * z[0]));
  }
  // P ← P − M Mᵀ, column by column: P(:, j) −= M(:, 0) M(j, 0) + M(:, 1) M(j, 1) + M(:, 2) M(j, 2).
  // The rows after the full vectors (double: row 20; float: rows 16..20) are computed only in the
  // columns from kQuadRow on and copied into the columns before it: P(i, j) = P(j, i), the value
  // the vector pass of column i gives (the same products in the same order), so P stays symmetric
  // to the last bit and row 20 costs a copy instead of three scalar updates per column.
  for (int j = 0; j < kN; ++j) {
    T* p = P + kN * j;
    const T s0 = M[0][j], s1 = M[1][j], s2 = M[2][j];
    const V b0 = L::set1(s0), b1 = L::set1(s1), b2 = L::set1(s2);
    for (int k = 0; k < L::kFull; ++k) {
      const int r = L::kW * k;
      V v = L::load(p + r);
      v = L::fnmadd(L::load(M[0] + r), b0, v);
      v = L::fnmadd(L::load(M[1] + r), b1, v);
      v = L::fnmadd(L::load(M[2] + r), b2, v);
      L::store(p + r, v);
    }
    if (j < kQuadRow<T>) continue;
    if constexpr (L::kQuad) {
      const int r = kQuadRow<T>;
      Q v = L::loadq(p + r);
      v = L::fnmaddq(L::loadq(M[0] + r), L::setq(s0), v);
      v = L::fnmaddq(L::loadq(M[1] + r), L::setq(s1), v);
      v = L::fnmaddq(L::loadq(M[2] + r), L::setq(s2), v);
      L::storeq(p + r, v);
    }
    for (int i = kScalarRow<T>; i < kN; ++i) {
      p[i] = fnmaddScalar(M[2][i], s2, fnmaddScalar(M[1][i], s1, fnmaddScalar(M[0][i], s0, p[i])));
    }
  }
  for (int j = 0; j < kQuadRow<T>; ++j) {
    for (int i = kQuadRow<T>; i < kN; ++i) P[kN * j + i] = P[kN * i + j];
  }
}

template <typename T>
ORIENT_AVX2 void rotate21(T* P, const T* A) {
  using L = Lanes<T>;
  using V = typename L::V;
  // Q(:, c) = P(:, c) + P(:, 3) A(c, 0) + P(:, 4) A(c, 1) + P(:, 5) A(c, 2)
  alignas(32) T Qm[3][24];
  const T* w0 = P + 3 * kN;
  const T* w1 = P + 4 * kN;
  const T* w2 = P + 5 * kN;
  for (int c = 0; c < 3; ++c) {
    const T a0 = A[c], a1 = A[c + 3], a2 = A[c + 6];
    const V v0 = L::set1(a0), v1 = L::set1(a1), v2 = L::set1(a2);
    const T* e = P + kN * c;
    for (int k = 0; k < L::kFull; ++k) {
      const int r = L::kW * k;
      L::store(Qm[c] + r,
               L::fmadd(L::load(w2 + r), v2,
                        L::fmadd(L::load(w1 + r), v1, L::fmadd(L::load(w0 + r), v0, L::load(e + r)))));
    }
    if constexpr (L::kQuad) {
      const int r = kQuadRow<T>;
      L::storeq(Qm[c] + r, L::fmaddq(L::loadq(w2 + r), L::setq(a2),
                                     L::fmaddq(L::loadq(w1 + r), L::setq(a1),
                                               L::fmaddq(L::loadq(w0 + r), L::setq(a0), L::loadq(e + r)))));
    }
    for (int i = kScalarRow<T>; i < kN; ++i)
      Qm[c][i] = fmaScalar(w2[i], a2, fmaScalar(w1[i], a1, fmaScalar(w0[i], a0, e[i])));
  }
  // the η,η block: ½ (E + Eᵀ), E(i, c) = Q(i, c) + Σ_k A(i, k) Q(3 + k, c)
  T E[3][3];
  for (int c = 0; c < 3; ++c) {
    for (int i = 0; i < 3; ++i) {
      E[c][i] =
          fmaScalar(A[i + 6], Qm[c][5], fmaScalar(A[i + 3], Qm[c][4], fmaScalar(A[i], Qm[c][3], Qm[c][i])));
    }
  }
  for (int c = 0; c < 3; ++c) {
    for (int i = 0; i < 3; ++i) Qm[c][i] = T(0.5) * (E[c][i] + E[i][c]);
  }
  // the η columns, and their transpose into the η rows
  for (int c = 0; c < 3; ++c) {
    T* e = P + kN * c;
    for (int k = 0; k < L::kFull; ++k) L::store(e + L::kW * k, L::load(Qm[c] + L::kW * k));
    if constexpr (L::kQuad) L::storeq(e + kQuadRow<T>, L::loadq(Qm[c] + kQuadRow<T>));
    for (int i = kScalarRow<T>; i < kN; ++i) e[i] = Qm[c][i];
  }
  for (int j = 3; j < kN; ++j) {
    T* col = P + kN * j;
    col[0] = Qm[0][j];
    col[1] = Qm[1][j];
    col[2] = Qm[2][j];
  }
}

}  // namespace

#define ORIENT_AVX2_FN __attribute__((target("avx2,fma")))

ORIENT_AVX2_FN void gain21Avx2(const double* P, int b, const GainTerm<double>* t, int n, double* C) {
  gain21(P, b, t, n, C);
}
ORIENT_AVX2_FN void gain21Avx2(const float* P, int b, const GainTerm<float>* t, int n, float* C) {
  gain21(P, b, t, n, C);
}
ORIENT_AVX2_FN void correct21Avx2(double* P, const double* C, const double* L, const double* z, double* dx) {
  correct21(P, C, L, z, dx);
}
ORIENT_AVX2_FN void correct21Avx2(float* P, const float* C, const float* L, const float* z, float* dx) {
  correct21(P, C, L, z, dx);
}
ORIENT_AVX2_FN void rotate21Avx2(double* P, const double* A) { rotate21(P, A); }
ORIENT_AVX2_FN void rotate21Avx2(float* P, const float* A) { rotate21(P, A); }

}  // namespace orient::detail
