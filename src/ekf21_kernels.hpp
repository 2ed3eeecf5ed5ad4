// Covariance kernels of Ekf21 (internal), with a run-time choice of instruction set.
//
// The hot part of the filter is arithmetic on 14-row columns of its 14×14 covariance: the gain
// columns C = P Hᵀ, W = C L⁻ᵀ, the rank-3 update P ← P − W Wᵀ (docs/performance.md). With the
// x86-64 baseline (SSE2: two doubles per register, no fused multiply-add, two-operand instructions)
// a multiply-add down a column costs about three instructions per two rows; with AVX2 and FMA one
// instruction does four rows. The default build carries both: the portable code (Eigen, for
// whatever instruction set the build targets, in src/ekf21.cpp) and AVX2+FMA kernels written with
// intrinsics in functions marked __attribute__((target("avx2,fma"))) (src/ekf21_avx2.cpp), chosen
// once per process from CPUID. No Eigen code is compiled for AVX2, so no inline function exists
// twice with different instruction sets.
//
// ORIENT_SIMD=generic in the environment forces the portable path (the tests run the filter both
// ways; results agree to rounding: FMA rounds once where the portable code rounds twice).
#pragma once

#include "orient/export.hpp"

namespace orient::detail {

enum class SimdPath { kGeneric, kAvx2Fma };

/// The path Ekf21 takes in this process (decided once, on first use).
ORIENT_API SimdPath ekfSimdPath();
/// "generic" or "avx2+fma".
ORIENT_API const char* simdPathName(SimdPath path);
/// True if this CPU and OS can run the AVX2+FMA kernels.
ORIENT_API bool cpuHasAvx2Fma();

/// Column `col` of P entering C = P Hᵀ with coefficients h: C(:, c) += P(:, col) h[c].
template <typename T>
struct GainTerm {
  int col;
  T h[3];
};

// AVX2+FMA kernels. All matrices are column-major with leading dimension 14 (P 14×14, C and W
// 14×3, Mt 14×3, dx 14); call only when cpuHasAvx2Fma().
//
// gainColumns: C = P(:, bias_col .. bias_col+2) + Σ_t P(:, t.col) t.hᵀ.
ORIENT_API void gainColumnsAvx2(const double* P, int bias_col, const GainTerm<double>* terms, int n_terms,
                                double* C);
ORIENT_API void gainColumnsAvx2(const float* P, int bias_col, const GainTerm<float>* terms, int n_terms,
                                float* C);
// correct: W = C L⁻ᵀ (L = [1/l00, l10, 1/l11, l20, l21, 1/l22], the lower Cholesky factor of S with
// its diagonal as reciprocals), dx = W z,
// P ← P − W Wᵀ over the full square. P stays symmetric to the last bit: (i, j) and (j, i) subtract
// the same products in the same order.
ORIENT_API void correctAvx2(double* P, const double* C, const double* L, const double* z, double* dx);
ORIENT_API void correctAvx2(float* P, const float* C, const float* L, const float* z, float* dx);
// timeCovariance: P ← F P Fᵀ + G Q Gᵀ for random-walk biases (φ = 1), F = I except the block
// A = ∂η'/∂x_g (3×3): with Mt = P(:, 0..2) + P(:, 3..5) Aᵀ, the η columns become Mt (rows 3..13,
// mirrored into the η rows), the η,η block ½ (E + Eᵀ) with E = Mt(0..2, :) + A Mt(3..5, :), and
// q = [N_g² T, q_g, q_a, q_m, q_ref] is added to the diagonal blocks η, x_g, x_a, x_m, (m_N, m_U).
ORIENT_API void timeCovarianceAvx2(double* P, const double* A, const double* q);
ORIENT_API void timeCovarianceAvx2(float* P, const float* A, const float* q);

}  // namespace orient::detail
