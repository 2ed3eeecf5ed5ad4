// The AVX2+FMA covariance kernels of Ekf21 (src/ekf21_avx2.cpp) against the plain formulas they
// evaluate, written densely with Eigen here; and the choice of path (ORIENT_SIMD). The whole filter
// on each path is compared with the dense reference implementation in test_ekf21_reference.cpp
// (CTest runs that program twice: as discovered, and with ORIENT_SIMD=generic).
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <cstdlib>
#include <random>
#include <string_view>

#include "ekf21_kernels.hpp"

namespace {

using namespace orient::detail;

template <typename T>
using MatP = Eigen::Matrix<T, 14, 14>;
template <typename T>
using MatC = Eigen::Matrix<T, 14, 3>;

template <typename T>
MatP<T> randomCovariance(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Matrix<double, 14, 14> A;
  for (int i = 0; i < A.size(); ++i) A(i) = n(rng);
  const Eigen::Matrix<double, 14, 14> P = A * A.transpose() + Eigen::Matrix<double, 14, 14>::Identity();
  const MatP<T> Pt = P.cast<T>();
  return T(0.5) * (Pt + Pt.transpose());  // symmetric to the last bit (the product need not be)
}

template <typename T>
MatC<T> randomColumns(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  MatC<T> C;
  for (int i = 0; i < C.size(); ++i) C(i) = T(n(rng));
  return C;
}

template <typename T>
constexpr double tol() {
  return sizeof(T) == 8 ? 1e-12 : 2e-4;
}

#define REQUIRE_AVX2()                                                                             \
  do {                                                                                             \
    if (!cpuHasAvx2Fma()) GTEST_SKIP() << "this CPU has no AVX2+FMA: only the portable path runs"; \
  } while (0)

template <typename T>
void checkCorrect() {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 20; ++trial) {
    const MatP<T> P0 = randomCovariance<T>(rng);
    const MatC<T> C = randomColumns<T>(rng);
    // A lower triangular factor with a positive diagonal, and z.
    std::uniform_real_distribution<double> u(0.5, 2.0), v(-1.0, 1.0);
    const T l00 = T(u(rng)), l10 = T(v(rng)), l11 = T(u(rng)), l20 = T(v(rng)), l21 = T(v(rng)),
            l22 = T(u(rng));
    const Eigen::Matrix<T, 3, 1> z(T(v(rng)), T(v(rng)), T(v(rng)));
    Eigen::Matrix<T, 3, 3> L;
    L << l00, 0, 0, l10, l11, 0, l20, l21, l22;
    // Dense: W = C L⁻ᵀ, dx = W z, P − W Wᵀ.
    const MatC<T> W = (L.template triangularView<Eigen::Lower>().solve(C.transpose())).transpose();
    const Eigen::Matrix<T, 14, 1> dx_ref = W * z;
    const MatP<T> P_ref = P0 - W * W.transpose();

    MatP<T> P = P0;
    Eigen::Matrix<T, 14, 1> dx;
    const T l[6] = {T(1) / l00, l10, T(1) / l11, l20, l21, T(1) / l22};
    correctAvx2(P.data(), C.data(), l, z.data(), dx.data());
    const double scale = double(P0.cwiseAbs().maxCoeff());
    EXPECT_LE(double((P - P_ref).cwiseAbs().maxCoeff()), tol<T>() * scale) << "trial " << trial;
    EXPECT_LE(double((dx - dx_ref).cwiseAbs().maxCoeff()),
              tol<T>() * (1.0 + double(dx_ref.cwiseAbs().maxCoeff())));
    // symmetric to the last bit
    EXPECT_TRUE((P.array() == P.transpose().array()).all()) << "trial " << trial;
  }
}

TEST(Ekf21Kernels, CorrectMatchesTheDenseFormulaAndStaysExactlySymmetric) {
  REQUIRE_AVX2();
  checkCorrect<double>();
  checkCorrect<float>();
}

// The kernel computes rows 12, 13 of columns 0..11 as copies of their mirror entries; each entry must
// still be, to the last bit, the full square's sequence of fused operations
// P(i, j) − W(i, 0) W(j, 0) − W(i, 1) W(j, 1) − W(i, 2) W(j, 2), with W = C L⁻ᵀ as the kernel forms it.
template <typename T>
void checkCorrectBitExact() {
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> u(0.5, 2.0), v(-1.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const MatP<T> P0 = randomCovariance<T>(rng);
    const MatC<T> C = randomColumns<T>(rng);
    const T l[6] = {T(1) / T(u(rng)), T(v(rng)), T(1) / T(u(rng)), T(v(rng)), T(v(rng)), T(1) / T(u(rng))};
    const T z[3] = {T(v(rng)), T(v(rng)), T(v(rng))};
    MatC<T> W;
    Eigen::Matrix<T, 14, 1> dx_ref;
    for (int i = 0; i < 14; ++i) {
      W(i, 0) = C(i, 0) * l[0];
      W(i, 1) = std::fma(-W(i, 0), l[1], C(i, 1)) * l[2];
      W(i, 2) = std::fma(-W(i, 1), l[4], std::fma(-W(i, 0), l[3], C(i, 2))) * l[5];
      dx_ref(i) = std::fma(W(i, 2), z[2], std::fma(W(i, 1), z[1], W(i, 0) * z[0]));
    }
    MatP<T> P_ref;
    for (int j = 0; j < 14; ++j) {
      for (int i = 0; i < 14; ++i) {
        T p = P0(i, j);
        for (int k = 0; k < 3; ++k) p = std::fma(-W(i, k), W(j, k), p);
        P_ref(i, j) = p;
      }
    }
    MatP<T> P = P0;
    Eigen::Matrix<T, 14, 1> dx;
    correctAvx2(P.data(), C.data(), l, z, dx.data());
    EXPECT_TRUE((P.array() == P_ref.array()).all()) << "trial " << trial;
    EXPECT_TRUE((dx.array() == dx_ref.array()).all()) << "trial " << trial;
  }
}

TEST(Ekf21Kernels, CorrectIsTheFullSquaresFusedSequenceToTheLastBit) {
  REQUIRE_AVX2();
  checkCorrectBitExact<double>();
  checkCorrectBitExact<float>();
}

template <typename T>
void checkGain() {
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const MatP<T> P = randomCovariance<T>(rng);
    // H: identity on a bias block, and up to five more non-zero columns (η and m_N, m_U)
    const int bias_col = 3 * (1 + trial % 3);
    GainTerm<T> terms[5];
    const int cols[5] = {0, 1, 2, 12, 13};
    const int n_terms = trial % 6;
    Eigen::Matrix<T, 3, 14> H = Eigen::Matrix<T, 3, 14>::Zero();
    H.template middleCols<3>(bias_col).setIdentity();
    for (int t = 0; t < n_terms; ++t) {
      terms[t].col = cols[t];
      for (int c = 0; c < 3; ++c) {
        terms[t].h[c] = T(n(rng));
        H(c, cols[t]) = terms[t].h[c];
      }
    }
    const MatC<T> C_ref = P * H.transpose();
    MatC<T> C;
    gainColumnsAvx2(P.data(), bias_col, terms, n_terms, C.data());
    EXPECT_LE(double((C - C_ref).cwiseAbs().maxCoeff()), tol<T>() * double(P.cwiseAbs().maxCoeff()))
        << "trial " << trial;
  }
}

TEST(Ekf21Kernels, GainColumnsMatchPTimesHTransposed) {
  REQUIRE_AVX2();
  checkGain<double>();
  checkGain<float>();
}

template <typename T>
void checkTime() {
  std::mt19937 rng(13);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const MatP<T> P0 = randomCovariance<T>(rng);
    Eigen::Matrix<T, 3, 3> A;
    for (int i = 0; i < 9; ++i) A(i) = T(0.01 * n(rng));
    const T q[5] = {T(1e-4), T(1e-9), T(1e-10), T(1e-6), T(4e-8)};
    // Dense: F = I with the block A at (η, x_g); P ← F P Fᵀ + diag(q per block).
    MatP<T> F = MatP<T>::Identity();
    F.template block<3, 3>(0, 3) = A;
    MatP<T> P_ref = F * P0 * F.transpose();
    for (int i = 0; i < 14; ++i) P_ref(i, i) += q[i < 12 ? i / 3 : 4];
    MatP<T> P = P0;
    timeCovarianceAvx2(P.data(), A.data(), q);
    EXPECT_LE(double((P - P_ref).cwiseAbs().maxCoeff()), tol<T>() * double(P0.cwiseAbs().maxCoeff()))
        << "trial " << trial;
    EXPECT_TRUE((P.array() == P.transpose().array()).all()) << "trial " << trial;
  }
}

TEST(Ekf21Kernels, TimeCovarianceMatchesDenseFPFtPlusQ) {
  REQUIRE_AVX2();
  checkTime<double>();
  checkTime<float>();
}

TEST(Ekf21Kernels, PathFollowsCpuAndOrientSimd) {
  const char* env = std::getenv("ORIENT_SIMD");
  const bool forced_generic = env && std::string_view(env) == "generic";
  const SimdPath expected = (!forced_generic && cpuHasAvx2Fma()) ? SimdPath::kAvx2Fma : SimdPath::kGeneric;
  EXPECT_EQ(ekfSimdPath(), expected) << "ORIENT_SIMD=" << (env ? env : "(unset)");
  EXPECT_STREQ(simdPathName(ekfSimdPath()), expected == SimdPath::kAvx2Fma ? "avx2+fma" : "generic");
}

}  // namespace
