// Paper21: the full 21-state EKF of Farahan et al. 2022 (eq. 10, 19–26). docs/paper21.md gives the
// model as implemented and where it fills the paper's gaps.
#include "orient/paper21.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "ekf21_kernels.hpp"
#include "paper21_kernels.hpp"

namespace orient {

namespace {

template <typename T>
bool allFinite(const Vec3<T>& v) {
  return std::isfinite(v(0)) && std::isfinite(v(1)) && std::isfinite(v(2));
}

// Discrete first-order Gauss–Markov process x' = φ x + v (eq. (4)–(6), (22), (24), (26)) with
// random-walk density `rw2` (squared) and correlation factor λ: φ = exp(−λT), var v = rw²(1 − φ²)/(2λ)
// (→ rw² T for λ = 0).
template <typename T>
void gaussMarkov(T lambda, T rw2, T dt, T* phi, T* q) {
  if (lambda <= T(0)) {
    *phi = T(1);
    *q = rw2 * dt;
  } else {
    *phi = std::exp(-lambda * dt);
    *q = rw2 * (T(1) - (*phi) * (*phi)) / (T(2) * lambda);
  }
}

/// The AVX2+FMA kernels (src/paper21_kernels.hpp) in this process: the compact model's choice.
bool useAvx2() {
  static const bool avx2 = detail::ekfSimdPath() == detail::SimdPath::kAvx2Fma;
  return avx2;
}

/// Lower Cholesky factor of the symmetric positive definite 3×3 S (its lower triangle), in the
/// kernels' layout: l = [1/L00, L10, 1/L11, L20, L21, 1/L22]. The operations of Eigen's unblocked
/// LLT in its order (an Eigen::LLT object and its solve took five times the instructions at this
/// size). False when a pivot is not positive (l then unspecified).
template <typename T>
bool cholesky3(const Mat3<T>& S, T* l) {
  T x = S(0, 0);
  if (x <= T(0)) return false;
  const T d0 = std::sqrt(x);
  const T l10 = S(1, 0) / d0;
  const T l20 = S(2, 0) / d0;
  x = S(1, 1) - l10 * l10;
  if (x <= T(0)) return false;
  const T d1 = std::sqrt(x);
  const T l21 = (S(2, 1) - l20 * l10) / d1;
  x = S(2, 2) - (l20 * l20 + l21 * l21);
  if (x <= T(0)) return false;
  const T d2 = std::sqrt(x);
  l[0] = T(1) / d0;
  l[1] = l10;
  l[2] = T(1) / d1;
  l[3] = l20;
  l[4] = l21;
  l[5] = T(1) / d2;
  return true;
}

/// z = L⁻¹ ε (forward substitution) with l as cholesky3 gives it; εᵀ S⁻¹ ε = zᵀ z.
template <typename T>
Vec3<T> forwardSolve(const T* l, const Vec3<T>& eps) {
  Vec3<T> z;
  z(0) = eps(0) * l[0];
  z(1) = (eps(1) - l[1] * z(0)) * l[2];
  z(2) = (eps(2) - l[3] * z(0) - l[4] * z(1)) * l[5];
  return z;
}

}  // namespace

template <typename T>
Paper21<T>::Paper21(const Ekf21Params& params, const Paper21Params& p21) : p_(params), p21_(p21) {
  setup();
  reset();
}

template <typename T>
void Paper21<T>::setup() {
  c_.gyr_n2 = T(p21_.p21_gyr_noise * p21_.p21_gyr_noise);
  c_.gyr_sat_n2 = T(p_.gyr_saturated_noise * p_.gyr_saturated_noise);
  c_.rate_q = T(p21_.p21_rate_noise * p21_.p21_rate_noise);
  c_.acc_n2 = T(p21_.p21_acc_noise * p21_.p21_acc_noise);
  c_.lin_sigma2 = T(p21_.p21_lin_acc_sigma * p21_.p21_lin_acc_sigma);
  c_.lin_lambda = p21_.p21_lin_acc_tau > 0 ? T(1.0 / p21_.p21_lin_acc_tau) : T(0);
  c_.mag_n2 = T(p21_.p21_mag_noise * p21_.p21_mag_noise);
  c_.field_rw2 = T(p21_.p21_field_rw * p21_.p21_field_rw);
  c_.gyr_rw2 = T(p_.gyr_bias_rw * p_.gyr_bias_rw);
  c_.acc_rw2 = T(p_.acc_bias_rw * p_.acc_bias_rw);
  c_.mag_rw2 = T(p_.mag_bias_rw * p_.mag_bias_rw);
  c_.gravity = T(p_.gravity);
  c_.gamma_scale = T(1.0 - p_.gamma * p_.gamma);
  c_.gate = T(p_.inflation_gate);
}

template <typename T>
void Paper21<T>::reset() {
  s_ = Paper21State<T>();
  if (std::isfinite(p_.dip_deg) && std::isfinite(p_.field_norm)) {
    const T d = deg2rad(T(p_.dip_deg));
    s_.field_earth = Vec3T(T(0), T(p_.field_norm) * std::cos(d), -T(p_.field_norm) * std::sin(d));
    s_.field_fixed = true;
  }
}

template <typename T>
void Paper21<T>::setInitialOrientation(const QuatT& q, T sigma_rad) {
  QuatT q_enu = q.normalized();
  if (p_.frame == Frame::NED) q_enu = nedToEnu(q_enu);
  s_.q_earth_body = q_enu;
  s_.q0_given = true;
  s_.q0_sigma = sigma_rad;
}

// Initial state (§3.8, eq. (11)–(13)): the orientation by the TRIAD construction in ENU (up = f/|f|,
// east = m × up, north = up × east: the rows of R), which is eq. (11)–(13) without the atan2 branch
// cuts; |m| and the dip from the same means unless given; x_g the mean rate of a still window.
template <typename T>
void Paper21<T>::initialiseFrom(const Vec3T& gyr, const Vec3T& acc, const Vec3T& mag, bool has_mag,
                                bool still, T window_time) {
  const Vec3T up = acc.normalized();
  bool heading_known = false;
  if (!s_.q0_given) {
    Vec3T east = has_mag ? Vec3T(mag.cross(up)) : Vec3T::Zero();
    if (has_mag && east.norm() > T(1e-3) * mag.norm()) {
      east.normalize();
      const Vec3T north = up.cross(east);
      Mat3<T> R;
      R.row(0) = east.transpose();
      R.row(1) = north.transpose();
      R.row(2) = up.transpose();
      s_.q_earth_body = QuatT(R).normalized();
      heading_known = true;
    } else {
      const T roll = std::atan2(up(1), up(2));  // eq. (11)
      const T pitch = std::atan2(-up(0), std::sqrt(up(1) * up(1) + up(2) * up(2)));
      s_.q_earth_body = eulerToQuat(roll, pitch, T(0));
    }
  }
  if (has_mag && !s_.field_fixed && mag.norm() > T(0)) {
    const T mn = mag.norm();
    const T dip = std::asin(std::clamp(-up.dot(mag) / mn, T(-1), T(1)));
    const T b = mn / c_.gamma_scale;  // m is the undisturbed field: y_m = (1 − Γ²) Rᵀ m + x_m
    s_.field_earth = Vec3T(T(0), b * std::cos(dip), -b * std::sin(dip));
  }
  Mat21& P = s_.P;
  P.setZero();
  T tilt_sigma, heading_sigma;
  if (s_.q0_given) {
    tilt_sigma = heading_sigma = s_.q0_sigma;
  } else if (still) {
    tilt_sigma = deg2rad(T(1));
    heading_sigma = heading_known ? deg2rad(T(5)) : deg2rad(T(p_.init_heading_sigma_deg));
  } else {
    tilt_sigma = deg2rad(T(p_.init_tilt_sigma_deg));
    heading_sigma = deg2rad(T(p_.init_heading_sigma_deg));
  }
  P(0, 0) = P(1, 1) = tilt_sigma * tilt_sigma;
  P(2, 2) = heading_sigma * heading_sigma;
  T bg_sigma = T(p_.gyr_bias_sigma0);
  const T dt0 = s_.dt_mean > T(0) ? s_.dt_mean : T(0.01);
  if (still && window_time > T(0)) {
    s_.bias_gyr = gyr;  // the window's mean rate
    bg_sigma = std::min(bg_sigma, std::max(T(std::sqrt(c_.gyr_n2 / window_time)), T(2e-3)));
    s_.rate.setZero();
    for (int i = 0; i < 3; ++i) P(kRate + i, kRate + i) = c_.gyr_n2 / dt0;
  } else {
    // ω from the sample: ω = y_g − x_g − v_g, so δω = −δx_g − v_g.
    s_.bias_gyr.setZero();
    s_.rate = gyr;
    for (int i = 0; i < 3; ++i) {
      P(kRate + i, kRate + i) = bg_sigma * bg_sigma + c_.gyr_n2 / dt0;
      P(kRate + i, kBiasGyr + i) = P(kBiasGyr + i, kRate + i) = -bg_sigma * bg_sigma;
    }
  }
  for (int i = 0; i < 3; ++i) {
    P(kBiasGyr + i, kBiasGyr + i) = bg_sigma * bg_sigma;
    P(kLinAcc + i, kLinAcc + i) = c_.lin_sigma2;
    P(kBiasAcc + i, kBiasAcc + i) = T(p_.acc_bias_sigma0 * p_.acc_bias_sigma0);
    P(kBiasMag + i, kBiasMag + i) = T(p_.mag_bias_sigma0 * p_.mag_bias_sigma0);
  }
  // m: its east component defines north (only the heading relative to it is observable), so it
  // starts nearly exact; north and up are known when given, else as uncertain as x_m (the still
  // window cannot tell them apart).
  const T ref_var = s_.field_fixed ? T(1e-4) : T(p_.mag_bias_sigma0 * p_.mag_bias_sigma0);
  P(kField, kField) = T(1e-4);
  P(kField + 1, kField + 1) = P(kField + 2, kField + 2) = ref_var;
  s_.lin_acc_earth.setZero();
  s_.bias_acc.setZero();
  s_.bias_mag.setZero();
  s_.initialised = true;
}

// Still-window search of §3.8 (rate near the window's mean, specific force near its first value,
// |f| near g, on samples low-passed with rest_filter_tau); the window's means re-initialise the state.
template <typename T>
void Paper21<T>::accumulateInit(const Vec3T& gyr, const Vec3T& acc, const Vec3T& mag, bool has_mag, T dt) {
  s_.init_time += dt;
  const Vec3T& lg = s_.lp_gyr;
  const Vec3T& la = s_.lp_acc;
  const T rest_acc = T(p_.rest_acc_threshold);
  bool still = std::abs(la.norm() - c_.gravity) < T(2) * rest_acc && lg.norm() < T(0.2);
  if (still && s_.win_n > 0) {
    const Vec3T gmean = s_.win_gyr / T(s_.win_n);
    still = (lg - gmean).norm() < T(p_.rest_gyr_threshold) && (la - s_.win_acc_first).norm() < rest_acc;
  }
  if (!still) {
    s_.win_n = s_.win_mag_n = 0;
    s_.win_time = T(0);
    s_.win_gyr.setZero();
    s_.win_acc.setZero();
    s_.win_mag.setZero();
  } else {
    if (s_.win_n == 0) s_.win_acc_first = la;
    s_.win_gyr += gyr;
    s_.win_acc += acc;
    if (has_mag) {
      s_.win_mag += mag;
      s_.win_mag_n += 1;
    }
    s_.win_n += 1;
    s_.win_time += dt;
    if (s_.win_time >= T(p_.init_window)) {
      const T n = T(s_.win_n);
      const bool wm = s_.win_mag_n == s_.win_n;
      initialiseFrom(s_.win_gyr / n, s_.win_acc / n, wm ? Vec3T(s_.win_mag / n) : Vec3T::Zero(), wm, true,
                     s_.win_time);
      s_.field_fixed = s_.field_fixed || wm;
      s_.init_done = true;
      return;
    }
  }
  if (s_.init_time >= T(p_.init_max_wait)) s_.init_done = true;
}

// Time update of the non-rotational part, eq. (14), (21)–(26): ω random walk, x_g, x_a, x_m
// Gauss–Markov with their λ, a Gauss–Markov with λ = 1/p21_lin_acc_tau and stationary variance
// σ², m a random walk. F is diagonal here, so F P Fᵀ scales P(i, j) by f_i f_j.
template <typename T>
void Paper21<T>::propagate(T dt) {
  T phi_g, q_g, phi_a, q_a, phi_m, q_m, phi_l, q_l;
  gaussMarkov(T(p_.gyr_bias_lambda), c_.gyr_rw2, dt, &phi_g, &q_g);
  gaussMarkov(T(p_.acc_bias_lambda), c_.acc_rw2, dt, &phi_a, &q_a);
  gaussMarkov(T(p_.mag_bias_lambda), c_.mag_rw2, dt, &phi_m, &q_m);
  if (c_.lin_lambda > T(0)) {
    phi_l = std::exp(-c_.lin_lambda * dt);
    q_l = c_.lin_sigma2 * (T(1) - phi_l * phi_l);
  } else {
    phi_l = T(1);
    q_l = c_.lin_sigma2 * dt;  // p21_lin_acc_tau = 0: a random walk of density σ
  }
  s_.bias_gyr *= phi_g;
  s_.lin_acc_earth *= phi_l;
  s_.bias_acc *= phi_a;
  s_.bias_mag *= phi_m;
  // F P Fᵀ: the rows and the columns of each block with φ ≠ 1 scaled by φ.
  const auto scale = [this](int k, T phi) {
    if (phi == T(1)) return;
    s_.P.template middleRows<3>(k) *= phi;
    s_.P.template middleCols<3>(k) *= phi;
  };
  scale(kBiasGyr, phi_g);
  scale(kLinAcc, phi_l);
  scale(kBiasAcc, phi_a);
  scale(kBiasMag, phi_m);
  for (int i = 0; i < 3; ++i) {
    s_.P(kRate + i, kRate + i) += c_.rate_q * dt;
    s_.P(kBiasGyr + i, kBiasGyr + i) += q_g;
    s_.P(kLinAcc + i, kLinAcc + i) += q_l;
    s_.P(kBiasAcc + i, kBiasAcc + i) += q_a;
    s_.P(kField + i, kField + i) += c_.field_rw2 * dt;
    s_.P(kBiasMag + i, kBiasMag + i) += q_m;
  }
}

// Orientation step, eq. (9), (19): q̃' = q̃ ⊗ exp_q(T ω / 2) with the rate of this sample (the
// posterior of the gyroscope update: between two samples the body turns at the later sample's
// rate). Linearised, η' = η + A δω with A = T R̃' J_r(T ω), so P ← F P Fᵀ with F = I + E_η A E_ωᵀ:
// only the η rows and columns change.
template <typename T>
void Paper21<T>::rotate(T dt) {
  const Vec3T phi = s_.rate * dt;
  s_.q_earth_body = (s_.q_earth_body * expQuat(phi)).normalized();
  const Mat3<T> A = dt * (s_.q_earth_body.toRotationMatrix() * rightJacobian(phi));
  // P F ᵀ changes the η columns: Q = P(:, η) + P(:, ω) Aᵀ, column by column on the 21-vectors; F (P Fᵀ)
  // then the η rows, which by symmetry are Qᵀ except for the η,η block Q(η, :) + A Q(ω, :),
  // symmetrised.
  Mat21& P = s_.P;
  if (useAvx2()) {
    detail::rotate21Avx2(P.data(), A.data());
    return;
  }
  Mat213 Q = P.template middleCols<3>(kEta);
  for (int c = 0; c < 3; ++c)
    Q.col(c) += P.col(kRate) * A(c, 0) + P.col(kRate + 1) * A(c, 1) + P.col(kRate + 2) * A(c, 2);
  const Mat3<T> E = Q.template middleRows<3>(kEta) + A * Q.template middleRows<3>(kRate);
  Q.template middleRows<3>(kEta) = T(0.5) * (E + E.transpose());
  P.template middleCols<3>(kEta) = Q;
  P.template middleRows<3>(kEta) = Q.transpose();
}

// Kalman update with C = P Hᵀ, HPH = H P Hᵀ and R = r I (eq. (16)–(18)), and the second step (§4):
// d² = εᵀ S₁⁻¹ ε; above the gate c, R is inflated by λ = d²/c (S₂ = HPH + λR) and the gain
// recomputed. With K = C S₂⁻¹ optimal for S₂, the Joseph form reduces to P ← P − K Cᵀ, evaluated
// as P − M Mᵀ with S₂ = L Lᵀ and M = C L⁻ᵀ (symmetric by construction), and δx = M (L⁻¹ ε).
template <typename T>
T Paper21<T>::measurementUpdate(const Vec3T& eps, const Mat213& C, const Mat3<T>& HPH, T r_var,
                                bool allow_inflation, bool* inflated) {
  Mat3<T> S = HPH;
  S.diagonal().array() += r_var;
  T l[6];
  if (!cholesky3(S, l)) return T(0);
  Vec3T z = forwardSolve(l, eps);
  const T d2 = z.squaredNorm();
  *inflated = false;
  if (allow_inflation && d2 > c_.gate) {
    const T lambda = d2 / c_.gate;
    S.diagonal().array() += (lambda - T(1)) * r_var;
    if (!cholesky3(S, l)) return d2;  // not reached: S only grew
    z = forwardSolve(l, eps);
    *inflated = true;
  }
  // Forward substitution with the 3×3 factor, column by column on the 21-vectors (Eigen's general
  // triangular solve and matrix product are built for large operands and cost several times more
  // at this size); the downdate P − M Mᵀ column by column, as three scaled 21-vectors each.
  if (useAvx2()) {
    Vec21 dx;
    detail::correct21Avx2(s_.P.data(), C.data(), l, z.data(), dx.data());
    applyCorrection(dx);
    return d2;
  }
  Mat213 M;
  M.col(0) = C.col(0) * l[0];
  M.col(1) = (C.col(1) - l[1] * M.col(0)) * l[2];
  M.col(2) = (C.col(2) - l[3] * M.col(0) - l[4] * M.col(1)) * l[5];
  applyCorrection(M.lazyProduct(z));
  // rows 0..19 of the columns 0..19 (ten packets of two), column 20 whole, and row 20 copied from
  // it: (20, j) and (j, 20) subtract the same products, so P stays symmetric to the last bit
  for (int j = 0; j < 20; ++j) {
    s_.P.col(j).template head<20>() -=
        (M.col(0) * M(j, 0) + M.col(1) * M(j, 1) + M.col(2) * M(j, 2)).template head<20>();
  }
  s_.P.col(20) -= M.col(0) * M(20, 0) + M.col(1) * M(20, 1) + M.col(2) * M(20, 2);
  s_.P.row(20).template head<20>() = s_.P.col(20).template head<20>().transpose();
  return d2;
}

// eq. (20)/(27): the orientation part relinearises q̃, the rest is added.
template <typename T>
void Paper21<T>::applyCorrection(const Vec21& dx) {
  s_.q_earth_body = (expQuat(Vec3T(dx.template segment<3>(kEta))) * s_.q_earth_body).normalized();
  s_.rate += dx.template segment<3>(kRate);
  s_.bias_gyr += dx.template segment<3>(kBiasGyr);
  s_.lin_acc_earth += dx.template segment<3>(kLinAcc);
  s_.bias_acc += dx.template segment<3>(kBiasAcc);
  s_.field_earth += dx.template segment<3>(kField);
  s_.bias_mag += dx.template segment<3>(kBiasMag);
}

template <typename T>
std::uint32_t Paper21<T>::finish(std::uint32_t flags) {
  s_.flags = flags;
  return flags;
}

template <typename T>
void Paper21<T>::restartAfterGap() {
  const Paper21State<T> old = s_;
  reset();
  s_.q0_given = false;
  s_.gyr_inflated = old.gyr_inflated;
  s_.acc_inflated = old.acc_inflated;
  s_.mag_inflated = old.mag_inflated;
}

template <typename T>
std::uint32_t Paper21<T>::firstSample(const Vec3T& gyr, const Vec3T& acc, const Vec3T& m, bool acc_ok,
                                      bool mag_usable, std::uint32_t flags) {
  if (!acc_ok && !s_.q0_given) return finish(flags | kFlagAccSkipped | kFlagInitialising);
  initialiseFrom(gyr, acc_ok ? acc : Vec3T(T(0), T(0), c_.gravity), m, mag_usable, false, T(0));
  if (s_.q0_given) s_.init_done = true;  // an explicit start replaces the window search
  s_.lp_gyr = gyr;
  s_.lp_acc = acc;
  s_.lp_started = true;
  return finish(flags | (s_.init_done ? 0u : std::uint32_t(kFlagInitialising)));
}

template <typename T>
std::uint32_t Paper21<T>::trackSample(const Vec3T& gyr, const Vec3T& acc, T dt, bool* saturated) {
  std::uint32_t flags = 0;
  if (s_.dt_mean > T(0) && dt > T(10) * s_.dt_mean) {
    flags |= kFlagGap;
  } else {
    s_.dt_mean = s_.dt_mean > T(0) ? s_.dt_mean + T(0.01) * (dt - s_.dt_mean) : dt;
  }
  s_.last_dt = dt;
  *saturated = false;
  if (p_.gyr_range > 0) {
    *saturated = (gyr.array().abs() >= T(p_.gyr_range) * T(0.999)).any();
    if (*saturated) flags |= kFlagGyrSaturated;
  }
  const T k_lp = dt / (T(p_.rest_filter_tau) + dt);
  s_.lp_gyr += k_lp * (gyr - s_.lp_gyr);
  s_.lp_acc += k_lp * (acc - s_.lp_acc);
  return flags;
}

template <typename T>
void Paper21<T>::correctGyr(const Vec3T& gyr, T dt, bool saturated) {
  Mat21& P = s_.P;
  // Gyroscope: y_g = ω + x_g + v_g, H = [0, I, I, 0, 0, 0, 0].
  const T r = (saturated ? c_.gyr_sat_n2 : c_.gyr_n2) / dt;
  const Vec3T eps = gyr - s_.rate - s_.bias_gyr;
  Mat213 C = P.template middleCols<3>(kRate) + P.template middleCols<3>(kBiasGyr);
  Mat3<T> HPH = C.template middleRows<3>(kRate) + C.template middleRows<3>(kBiasGyr);
  Mat3<T> S = HPH;
  S.diagonal().array() += r;
  T l[6];
  const T d2 = cholesky3(S, l) ? forwardSolve(l, eps).squaredNorm() : T(0);
  s_.nis_gyr = d2;
  if (p_.covariance_inflation && p21_.p21_rate_inflation && d2 > c_.gate) {
    // Second step, state side: the rate changed faster than the random walk of ω allows (a
    // manoeuvre), so the prior of ω is what is wrong: its rows and columns are scaled by
    // √λ (λ = d²/c; P stays positive semi-definite), which raises the gain.
    const T s = std::sqrt(d2 / c_.gate);
    P.template middleRows<3>(kRate) *= s;
    P.template middleCols<3>(kRate) *= s;
    C = P.template middleCols<3>(kRate) + P.template middleCols<3>(kBiasGyr);
    HPH = C.template middleRows<3>(kRate) + C.template middleRows<3>(kBiasGyr);
    s_.gyr_inflated += 1;
  }
  bool unused = false;  // the gyroscope's second step is the state-side one above
  measurementUpdate(eps, C, HPH, r, false, &unused);
}

namespace {

/// C = P Hᵀ and H P Hᵀ for the accelerometer and magnetometer, whose H has the same three blocks:
/// He on η (columns 0..2), Hs on a state (`state_col`, the linear acceleration or the field) and the
/// identity on a bias (`bias_col`). Column by column on the 21-vectors: C(:, c) = P(:, bias_col + c)
/// + Σ_k P(:, k) He(c, k) + Σ_k P(:, state_col + k) Hs(c, k), leaving out the columns of H that are
/// zero (He's first two with Ekf21Params::mag_heading_only). Eigen's 21×3 by 3×3 products took
/// 1.3 k instructions per call, this 0.6 k with AVX2 and 0.9 k on the portable path.
template <typename T>
void crossCovariance(const Eigen::Matrix<T, 21, 21>& P, const Mat3<T>& He, int state_col, const Mat3<T>& Hs,
                     int bias_col, Eigen::Matrix<T, 21, 3>* C, Mat3<T>* HPH) {
  detail::GainTerm<T> terms[6];
  int n = 0;
  const auto add = [&](int col, const Mat3<T>& H, int k) {
    if (H(0, k) == T(0) && H(1, k) == T(0) && H(2, k) == T(0)) return;
    terms[n].col = col + k;
    terms[n].h[0] = H(0, k);
    terms[n].h[1] = H(1, k);
    terms[n].h[2] = H(2, k);
    ++n;
  };
  for (int k = 0; k < 3; ++k) add(0, He, k);
  for (int k = 0; k < 3; ++k) add(state_col, Hs, k);
  if (useAvx2()) {
    detail::gain21Avx2(P.data(), bias_col, terms, n, C->data());
  } else {
    for (int c = 0; c < 3; ++c) {
      Eigen::Matrix<T, 21, 1> acc = P.col(bias_col + c);
      for (int t = 0; t < n; ++t) acc += P.col(terms[t].col) * terms[t].h[c];
      C->col(c) = acc;
    }
  }
  // H P Hᵀ = H C, the 3×3 blocks of H on the rows of C
  *HPH = He.lazyProduct(C->template middleRows<3>(0)) + Hs.lazyProduct(C->template middleRows<3>(state_col)) +
         C->template middleRows<3>(bias_col);
}

}  // namespace

template <typename T>
std::uint32_t Paper21<T>::correctAcc(const Vec3T& acc, T dt) {
  const Mat21& P = s_.P;
  const Mat3<T> R = s_.q_earth_body.toRotationMatrix();
  // Accelerometer: y_a = R̃ᵀ (a + g e_z) + x_a + v_a; H = [R̃ᵀ[r×], 0, 0, R̃ᵀ, I, 0, 0], r = a + g e_z.
  const Vec3T r_earth = s_.lin_acc_earth + Vec3T(T(0), T(0), c_.gravity);
  const Mat3<T> Rt = R.transpose();
  const Mat3<T> He = Rt * skew(r_earth);
  const Vec3T eps = acc - (Rt * r_earth + s_.bias_acc);
  Mat213 C;
  Mat3<T> HPH;
  crossCovariance(P, He, kLinAcc, Rt, kBiasAcc, &C, &HPH);
  bool inflated = false;
  s_.nis_acc = measurementUpdate(eps, C, HPH, c_.acc_n2 / dt, p_.covariance_inflation, &inflated);
  if (!inflated) return 0;
  s_.acc_inflated += 1;
  return kFlagAccInflated | kFlagAccDisturbed;
}

template <typename T>
std::uint32_t Paper21<T>::correctMag(const Vec3T& m, T dt) {
  const Mat21& P = s_.P;
  // Magnetometer: y_m = (1 − Γ²) R̃ᵀ m + x_m + v_m; H = [γ R̃ᵀ[m×], 0, 0, 0, 0, γ R̃ᵀ, I], γ = 1 − Γ².
  const Mat3<T> Rq = s_.q_earth_body.toRotationMatrix();
  const Mat3<T> Rt = c_.gamma_scale * Rq.transpose();
  Mat3<T> He = Rt * skew(s_.field_earth);
  // Ekf21Params::mag_heading_only (an addition beyond the paper): η is in the earth frame, so
  // dropping its x, y columns keeps the field from tilting the estimate.
  if (p_.mag_heading_only) He.template leftCols<2>().setZero();
  const Vec3T eps = m - (Rt * s_.field_earth + s_.bias_mag);
  Mat213 C;
  Mat3<T> HPH;
  crossCovariance(P, He, kField, Rt, kBiasMag, &C, &HPH);
  bool inflated = false;
  s_.nis_mag = measurementUpdate(eps, C, HPH, c_.mag_n2 / dt, p_.covariance_inflation, &inflated);
  if (!inflated) return 0;
  s_.mag_inflated += 1;
  return kFlagMagInflated | kFlagMagDisturbed;
}

template <typename T>
bool Paper21<T>::diverged() const {
  // 0 ≤ d ≤ max is false for a negative, an infinite and a NaN diagonal element
  const T* p = s_.P.data();
  int ok = 1;
  for (int i = 0; i < 21; ++i) ok &= int(p[22 * i] >= T(0)) & int(p[22 * i] <= std::numeric_limits<T>::max());
  return !ok || !s_.q_earth_body.coeffs().allFinite() || !allFinite(s_.rate) || !allFinite(s_.bias_gyr);
}

template <typename T>
std::uint32_t Paper21<T>::step(const Vec3T& gyr, const Vec3T& acc, const Vec3T* mag, T dt) {
  s_.samples += 1;
  const bool has_mag = mag != nullptr;
  const Vec3T m = has_mag ? *mag : Vec3T::Zero();
  std::uint32_t flags = has_mag ? 0u : std::uint32_t(kFlagNoMag);
  const bool finite = allFinite(gyr) && allFinite(acc) && (!has_mag || allFinite(m)) && std::isfinite(dt);
  if (!finite || (s_.initialised && !(dt > T(0)))) {
    return finish(flags | kFlagRejected | (s_.init_done ? 0u : std::uint32_t(kFlagInitialising)));
  }
  const T an = acc.norm();
  const bool acc_ok = an > T(0.5) * c_.gravity && an < T(5) * c_.gravity;
  const bool mag_usable = has_mag && m.norm() > T(0) && m.norm() < T(1e4);
  if (s_.initialised && dt > T(p_.max_dt)) {
    restartAfterGap();
    flags |= kFlagReinitialised;
  }
  if (!s_.initialised) return firstSample(gyr, acc, m, acc_ok, mag_usable, flags);
  bool saturated = false;
  flags |= trackSample(gyr, acc, dt, &saturated);
  propagate(dt);
  correctGyr(gyr, dt, saturated);
  rotate(dt);
  if (!s_.init_done) {
    accumulateInit(gyr, acc, m, mag_usable, dt);
    if (!s_.init_done) flags |= kFlagInitialising;
  }
  flags |= acc_ok ? correctAcc(acc, dt) : std::uint32_t(kFlagAccSkipped);
  if (mag_usable && s_.field_earth.squaredNorm() > T(0)) flags |= correctMag(m, dt);
  // Divergence guard: a non-finite state or covariance diagonal starts over from this sample.
  if (diverged()) {
    reset();
    initialiseFrom(gyr, acc_ok ? acc : Vec3T(T(0), T(0), c_.gravity), m, mag_usable, false, T(0));
    flags |= kFlagReinitialised;
  }
  return finish(flags);
}

template <typename T>
std::uint32_t Paper21<T>::update(const Vec3T& gyr, const Vec3T& acc, const Vec3T& mag, T dt) {
  return step(gyr, acc, &mag, dt);
}

template <typename T>
std::uint32_t Paper21<T>::update(const Vec3T& gyr, const Vec3T& acc, T dt) {
  return step(gyr, acc, nullptr, dt);
}

template <typename T>
void Paper21<T>::updateBatch(const Ekf21BatchInput<T>& in, const Ekf21BatchOutput<T>& out) {
  if (in.gyr_body.size() % 3 != 0) throw std::invalid_argument("Paper21::updateBatch: gyr size not 3N");
  const std::size_t n = in.gyr_body.size() / 3;
  auto check = [n](std::size_t got, std::size_t per, const char* what, bool optional) {
    if ((optional && got == 0) || got == per * n) return;
    std::string msg = "Paper21::updateBatch: ";
    msg.append(what).append(" has ").append(std::to_string(got)).append(" values, expected ");
    msg.append(std::to_string(per * n));
    throw std::invalid_argument(msg);
  };
  check(in.acc_body.size(), 3, "acc_body", false);
  check(in.mag_body.size(), 3, "mag_body", true);
  check(in.t.size(), 1, "t", true);
  check(out.quat.size(), 4, "quat", true);
  check(out.euler_deg.size(), 3, "euler_deg", true);
  check(out.rate_body.size(), 3, "rate_body", true);
  check(out.lin_acc_body.size(), 3, "lin_acc_body", true);
  check(out.field_body.size(), 3, "field_body", true);
  check(out.bias_gyr.size(), 3, "bias_gyr", true);
  check(out.bias_acc.size(), 3, "bias_acc", true);
  check(out.bias_mag.size(), 3, "bias_mag", true);
  check(out.flags.size(), 1, "flags", true);
  if (in.t.empty() && !(in.dt > T(0))) throw std::invalid_argument("Paper21::updateBatch: need t or dt > 0");
  const bool has_mag = !in.mag_body.empty();
  auto put3 = [](std::span<T> dst, std::size_t i, const Vec3T& v) {
    if (!dst.empty()) {
      dst[3 * i] = v(0);
      dst[3 * i + 1] = v(1);
      dst[3 * i + 2] = v(2);
    }
  };
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3T g(in.gyr_body[3 * i], in.gyr_body[3 * i + 1], in.gyr_body[3 * i + 2]);
    const Vec3T a(in.acc_body[3 * i], in.acc_body[3 * i + 1], in.acc_body[3 * i + 2]);
    const T dt = in.t.empty() ? in.dt : (i == 0 ? T(0) : in.t[i] - in.t[i - 1]);
    std::uint32_t f;
    if (has_mag) {
      const Vec3T mg(in.mag_body[3 * i], in.mag_body[3 * i + 1], in.mag_body[3 * i + 2]);
      f = update(g, a, mg, dt);
    } else {
      f = update(g, a, dt);
    }
    if (!out.quat.empty()) {
      const QuatT q = quaternion();
      out.quat[4 * i] = q.w();
      out.quat[4 * i + 1] = q.x();
      out.quat[4 * i + 2] = q.y();
      out.quat[4 * i + 3] = q.z();
    }
    if (!out.euler_deg.empty())
      put3(out.euler_deg, i, Vec3T(eulerRad().unaryExpr([](T r) { return rad2deg(r); })));
    put3(out.rate_body, i, s_.rate);
    if (!out.lin_acc_body.empty()) put3(out.lin_acc_body, i, linAcc());
    if (!out.field_body.empty()) {
      put3(out.field_body, i, has_mag ? field() : Vec3T::Constant(std::numeric_limits<T>::quiet_NaN()));
    }
    put3(out.bias_gyr, i, s_.bias_gyr);
    put3(out.bias_acc, i, s_.bias_acc);
    put3(out.bias_mag, i, s_.bias_mag);
    if (!out.flags.empty()) out.flags[i] = f;
  }
}

template <typename T>
typename Paper21<T>::QuatT Paper21<T>::quaternion() const {
  // Output prediction along the rate (Ekf21Params::gyr_latency, an addition beyond the paper).
  QuatT q = s_.q_earth_body;
  if (p_.gyr_latency > 0.0) q = (q * expQuat<T>(s_.rate * T(p_.gyr_latency))).normalized();
  if (p_.frame == Frame::NED) q = enuToNed(q);
  return canonical(q);
}

template <typename T>
typename Paper21<T>::Vec3T Paper21<T>::eulerRad() const {
  return quatToEuler(quaternion());
}

template <typename T>
Mat3<T> Paper21<T>::rotationMatrix() const {
  return quaternion().toRotationMatrix();
}

template <typename T>
typename Paper21<T>::Vec3T Paper21<T>::linAcc() const {
  return s_.q_earth_body.toRotationMatrix().transpose() * s_.lin_acc_earth;
}

template <typename T>
typename Paper21<T>::Vec3T Paper21<T>::field() const {
  return s_.q_earth_body.toRotationMatrix().transpose() * s_.field_earth;
}

template <typename T>
typename Paper21<T>::Vec21 Paper21<T>::state21() const {
  Vec21 x;
  x.template segment<3>(kEta).setZero();
  x.template segment<3>(kRate) = s_.rate;
  x.template segment<3>(kBiasGyr) = s_.bias_gyr;
  x.template segment<3>(kLinAcc) = s_.lin_acc_earth;
  x.template segment<3>(kBiasAcc) = s_.bias_acc;
  x.template segment<3>(kField) = s_.field_earth;
  x.template segment<3>(kBiasMag) = s_.bias_mag;
  return x;
}

template <typename T>
typename Paper21<T>::Vec3T Paper21<T>::predictAcc(const QuatT& q, const Vec3T& a, const Vec3T& ba, T g) {
  return q.toRotationMatrix().transpose() * (a + Vec3T(T(0), T(0), g)) + ba;
}

template <typename T>
typename Paper21<T>::Vec3T Paper21<T>::predictMag(const QuatT& q, const Vec3T& m, const Vec3T& bm, T gs) {
  return gs * (q.toRotationMatrix().transpose() * m) + bm;
}

template class Paper21<double>;
template class Paper21<float>;

}  // namespace orient
