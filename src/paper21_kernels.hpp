// Covariance kernels of Paper21 (internal): AVX2+FMA versions of the three operations on the 21×21
// covariance that take most of a sample, chosen at run time like the compact model's kernels
// (src/ekf21_kernels.hpp: ekfSimdPath(), ORIENT_SIMD=generic forces the portable code in
// src/paper21.cpp). All matrices are column-major with leading dimension 21 (P 21×21, C 21×3,
// dx 21); A is a column-major 3×3. Call only when cpuHasAvx2Fma().
#pragma once

#include "ekf21_kernels.hpp"
#include "orient/export.hpp"

namespace orient::detail {

// gain21: C = P(:, bias_col .. bias_col+2) + Σ_t P(:, t.col) t.hᵀ (the cross-covariance P Hᵀ of a
// measurement whose H is the identity on a bias block plus the columns of `terms`).
ORIENT_API void gain21Avx2(const double* P, int bias_col, const GainTerm<double>* terms, int n_terms,
                           double* C);
ORIENT_API void gain21Avx2(const float* P, int bias_col, const GainTerm<float>* terms, int n_terms, float* C);
// correct21: M = C L⁻ᵀ with L = [1/l00, l10, 1/l11, l20, l21, 1/l22] (the lower Cholesky factor of S,
// its diagonal as reciprocals), dx = M z, P ← P − M Mᵀ. P stays symmetric to the last bit: (i, j)
// and (j, i) subtract the same exact products in the same order.
ORIENT_API void correct21Avx2(double* P, const double* C, const double* L, const double* z, double* dx);
ORIENT_API void correct21Avx2(float* P, const float* C, const float* L, const float* z, float* dx);
// rotate21: P ← F P Fᵀ with F = I + E_η A E_ωᵀ (the rotation step): Q = P(:, η) + P(:, ω) Aᵀ becomes
// the η columns and, transposed, the η rows, with the η,η block ½ (E + Eᵀ), E = Q(η, :) + A Q(ω, :).
ORIENT_API void rotate21Avx2(double* P, const double* A);
ORIENT_API void rotate21Avx2(float* P, const float* A);

}  // namespace orient::detail
