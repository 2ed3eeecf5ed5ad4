// Ekf21: the two-step EKF of Farahan et al. 2022. Equation numbers refer to the paper; the
// formulation as implemented (and where it deviates from the paper, and why) is docs/ekf21.md.
#include "orient/ekf21.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <stdexcept>
#include <string>
#include <string_view>

#include "ekf21_kernels.hpp"

namespace orient {

namespace {

template <typename T>
bool allFinite(const Vec3<T>& v) {
  return std::isfinite(v(0)) && std::isfinite(v(1)) && std::isfinite(v(2));
}

// Discrete first-order Gauss–Markov process, eq. (4)/(22): x' = φ x + v, with continuous
// random-walk density `rw` and correlation factor λ. Returns φ and the variance of v.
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

// Column k of R̃ᵀ [r×], the Jacobian ∂(R̃ᵀ r)/∂η (the η column k of H for a reference vector r),
// as a gain term, in closed form from the rows of R̃: with [r×] = [[0, −z, y], [z, 0, −x],
// [−y, x, 0]], column k is R̃ᵀ times column k of [r×]. refJacobian (behind jacobianRefEta, which
// the numerical Jacobian tests check) assembles the matrix from the same columns.
template <typename T>
detail::GainTerm<T> refJacobianTerm(const Mat3<T>& R, const Vec3<T>& r, int k) {
  const T x = r(0), y = r(1), z = r(2);
  detail::GainTerm<T> t{k, {}};
  for (int i = 0; i < 3; ++i) {
    t.h[i] = k == 0   ? z * R(1, i) - y * R(2, i)
             : k == 1 ? x * R(2, i) - z * R(0, i)
                      : y * R(0, i) - x * R(1, i);
  }
  return t;
}

template <typename T>
Mat3<T> refJacobian(const Mat3<T>& R, const Vec3<T>& r) {
  Mat3<T> H;
  for (int k = 0; k < 3; ++k) {
    const detail::GainTerm<T> t = refJacobianTerm(R, r, k);
    H.col(k) = Vec3<T>(t.h[0], t.h[1], t.h[2]);
  }
  return H;
}

// The rest detector's blocks not yet used by the zero-rate update are dropped (the stretch ended).
template <typename T>
void dropRestBlocks(Ekf21RestDetector<T>& r) {
  r.block_angle.setZero();
  r.block_time = T(0);
  for (T& t : r.pending_time) t = T(0);
}

// |α − β| > tol for two dip angles α, β ∈ [−π/2, π/2] given by their sines, without asin:
// α − β ∈ [−π, π], so |α − β| > tol ⇔ cos(α − β) < cos(tol) (tol ∈ [0, π]), and
// cos(α − β) = cos α cos β + sin α sin β with both cosines ≥ 0. cos(tol) below 0.5 rad (any
// sensible tolerance: 5° plus 2σ of x_m over |m_n|) by its Taylor series to t¹⁰ (error < 1e-12).
template <typename T>
bool dipDiffers(T sin_a, T sin_b, T tol) {
  if (!(tol < T(std::numbers::pi))) return false;
  T cos_tol;
  if (tol < T(0.5)) {
    const T t2 = tol * tol;
    cos_tol =
        T(1) +
        t2 * (T(-1.0 / 2) +
              t2 * (T(1.0 / 24) + t2 * (T(-1.0 / 720) + t2 * (T(1.0 / 40320) + t2 * T(-1.0 / 3628800)))));
  } else {
    cos_tol = std::cos(tol);
  }
  const T cos_diff =
      std::sqrt((T(1) - sin_a) * (T(1) + sin_a)) * std::sqrt((T(1) - sin_b) * (T(1) + sin_b)) + sin_a * sin_b;
  return cos_diff < cos_tol;
}

// q/|q| for a q that is unit up to rounding (the product of two unit quaternions): with
// |q|² = 1 + δ, one Newton step for 1/√(1 + δ), s = (3 − |q|²)/2, leaves |s q|² = 1 − ¾δ² + O(δ³),
// i.e. unit to rounding for |δ| < 1e-6, without the sqrt and the division (both on the chain of
// dependent operations from one sample to the next). Anything further from unit is normalised.
template <typename T>
Quat<T> renormalized(const Quat<T>& q) {
  const T n = q.squaredNorm();
  if (!(std::abs(n - T(1)) < T(1e-6))) return q.normalized();
  return Quat<T>(q.coeffs() * ((T(3) - n) * T(0.5)));
}

}  // namespace

template <typename T>
Ekf21<T>::Ekf21(const Ekf21Params& params)
    : p_(params), avx2_(detail::ekfSimdPath() == detail::SimdPath::kAvx2Fma) {
  setup();
  reset();
}

template <typename T>
void Ekf21<T>::setParams(const Ekf21Params& p) {
  p_ = p;
  setup();
  if (s_.initialised && !s_.mag_ref_fixed && std::isfinite(p_.dip_deg) && std::isfinite(p_.field_norm)) {
    setMagRef(T(p_.field_norm), deg2rad(T(p_.dip_deg)));
  }
}

// Coefficients derived once from the parameters (squares, unit conversions).
template <typename T>
void Ekf21<T>::setup() {
  c_.gyr_n2 = T(p_.gyr_noise * p_.gyr_noise);
  c_.gyr_sat_n2 = T(p_.gyr_saturated_noise * p_.gyr_saturated_noise);
  c_.gyr_rw2 = T(p_.gyr_bias_rw * p_.gyr_bias_rw);
  c_.acc_n2 = T(p_.acc_noise * p_.acc_noise);
  c_.acc_rw2 = T(p_.acc_bias_rw * p_.acc_bias_rw);
  c_.mag_n2 = T(p_.mag_noise * p_.mag_noise);
  c_.mag_rw2 = T(p_.mag_bias_rw * p_.mag_bias_rw);
  c_.ref_rw2 = T(p_.mag_ref_rw * p_.mag_ref_rw);
  c_.gravity = T(p_.gravity);
  c_.gamma_scale = T(1.0 - p_.gamma * p_.gamma);
  c_.inv_gamma_scale = T(1) / c_.gamma_scale;
  c_.gate = T(p_.inflation_gate);
  c_.mag_norm_tol = T(p_.mag_norm_tolerance);
  c_.dip_tol = deg2rad(T(p_.mag_dip_tolerance_deg));
  c_.rest_gyr = T(p_.rest_gyr_threshold);
  c_.rest_acc = T(p_.rest_acc_threshold);
  c_.rest_n2 = c_.gyr_n2;
  c_.cos_heading_reset = std::cos(deg2rad(T(std::clamp(p_.heading_reset_deg, 0.0, 180.0))));
  c_.cos_tilt_reset = std::cos(deg2rad(T(std::clamp(p_.tilt_reset_deg, 0.0, 180.0))));
  c_.init_bias_bound = T(std::sqrt(kChi2Quantile99Dof3) * p_.gyr_bias_sigma0);
  const bool monitor = p_.gyr_noise > 0;
  c_.acc_ms_tc = monitor && p_.acc_noise > 0 ? T(p_.acc_noise / p_.gyr_noise / p_.gravity) : T(0);
  c_.mag_ms_tc_num = monitor && p_.mag_noise > 0 ? T(p_.mag_noise / p_.gyr_noise) : T(0);
  dtc_[0] = dtc_[1] = DtCoeffs{};  // the parameters behind them may have changed
}

template <typename T>
const typename Ekf21<T>::DtCoeffs& Ekf21<T>::dtCoeffs(T dt) {
  if (dt == dtc_[dtc_last_].dt) return dtc_[dtc_last_];
  dtc_last_ ^= 1;
  DtCoeffs& c = dtc_[dtc_last_];
  if (dt != c.dt) {
    c.dt = dt;
    c.k_rest = dt / (T(p_.rest_filter_tau) + dt);
    c.k_acc_lp = dt / (T(p_.acc_lowpass_tau) + dt);
    c.k_mag_lp = dt / (T(kMagLowpassTau) + dt);
    c.k_acc_ms = dt / (c_.acc_ms_tc + dt);
    c.lp_var_factor = c.k_rest / (T(2) - c.k_rest);
    c.rest_samples = std::max(T(1), T(p_.rest_time) / dt);
    c.r_acc = c_.acc_n2 / dt;
    c.r_mag = c_.mag_n2 / dt;
  }
  return c;
}

template <typename T>
void Ekf21<T>::reset() {
  s_ = Ekf21State<T>();
  if (std::isfinite(p_.dip_deg) && std::isfinite(p_.field_norm)) {
    setMagRef(T(p_.field_norm) * c_.gamma_scale, deg2rad(T(p_.dip_deg)));
    s_.mag_ref_fixed = true;
  }
}

template <typename T>
void Ekf21<T>::setInitialOrientation(const QuatT& q, T sigma_rad) {
  QuatT q_enu = q.normalized();
  if (p_.frame == Frame::NED) q_enu = nedToEnu(q_enu);
  s_.q_earth_body = q_enu;
  s_.q0_given = true;
  s_.q0_sigma = sigma_rad;
}

// Earth field of eq. (7) in ENU: m_n = B (0, cos δ, −sin δ) (north on y, z up, field pointing down
// for a positive dip).
template <typename T>
void Ekf21<T>::setMagRef(T norm, T dip) {
  if (s_.mag_gate.lp_norm == T(0)) {
    s_.mag_gate.lp_norm = norm;
    s_.mag_gate.lp_dip_sin = std::sin(dip);
  }
  s_.mag_ref_earth = Vec3T(T(0), norm * std::cos(dip), -norm * std::sin(dip));
}

template <typename T>
T Ekf21<T>::dipDeg() const {
  const Vec3T& m = s_.mag_ref_earth;
  return rad2deg(std::atan2(-m(2), m(1)));
}

// Initial orientation (§3.8, eq. (11)–(13)). Eq. (11)–(13) read in a z-down frame; in ENU, with
// the mean specific force f (pointing up) and the mean field m, the same roll/pitch/yaw follow from
// the TRIAD construction below: up = f/|f|, east = m × up, north = up × east, and the rows of the
// sensor-to-earth matrix are east, north, up expressed in the sensor frame. Without a
// magnetometer, roll and pitch come from eq. (11) and yaw is set to 0.
template <typename T>
void Ekf21<T>::initialiseFrom(const Vec3T& acc, const Vec3T& mag, bool has_mag, bool still,
                              const Vec3T& gyr_mean, T window_time) {
  const Vec3T up = acc.normalized();
  bool heading_known = false;
  // A heading taken from the field before (a window without magnetometer samples) is kept.
  const bool keep_heading = s_.heading_from_field && !s_.q0_given;
  const T kept_heading_var = s_.P(2, 2);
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
      const T yaw = keep_heading ? quatToEuler(s_.q_earth_body)(2) : T(0);
      s_.q_earth_body = eulerToQuat(roll, pitch, yaw);
    }
  }
  s_.heading_from_field = heading_known || keep_heading;
  // Earth field magnitude and dip (eq. (7)) from the same samples, unless given.
  if (has_mag && !s_.mag_ref_fixed) {
    const T mn = mag.norm();
    if (mn > T(0)) {
      const T dip = std::asin(std::clamp(-up.dot(mag) / mn, T(-1), T(1)));
      setMagRef(mn, dip);
    }
  }
  s_.P.setZero();
  T tilt_sigma, heading_sigma;
  if (s_.q0_given) {
    tilt_sigma = heading_sigma = s_.q0_sigma;
  } else if (still) {
    // A still window's mean: tilt known to within the bias allowance, heading to the field's.
    tilt_sigma = deg2rad(T(1));
    heading_sigma = heading_known ? deg2rad(T(5)) : deg2rad(T(p_.init_heading_sigma_deg));
  } else {
    tilt_sigma = deg2rad(T(p_.init_tilt_sigma_deg));
    heading_sigma = deg2rad(T(p_.init_heading_sigma_deg));
  }
  s_.P(0, 0) = s_.P(1, 1) = tilt_sigma * tilt_sigma;
  s_.P(2, 2) = heading_sigma * heading_sigma;
  if (keep_heading && !heading_known && kept_heading_var > T(0))
    s_.P(2, 2) = std::min(s_.P(2, 2), kept_heading_var);
  T bg_sigma = T(p_.gyr_bias_sigma0);
  if (still && window_time > T(0)) {
    // eq. (13) ff.: the gyroscope bias is the mean rate of the still window.
    s_.bias_gyr = gyr_mean;
    const T mean_sigma = std::sqrt(c_.gyr_n2 / window_time);
    bg_sigma = std::min(bg_sigma, std::max(mean_sigma, T(2e-3)));
  } else {
    s_.bias_gyr.setZero();
  }
  s_.P.template block<3, 3>(3, 3).diagonal().setConstant(bg_sigma * bg_sigma);
  s_.P.template block<3, 3>(6, 6).diagonal().setConstant(T(p_.acc_bias_sigma0 * p_.acc_bias_sigma0));
  s_.P.template block<3, 3>(9, 9).diagonal().setConstant(T(p_.mag_bias_sigma0 * p_.mag_bias_sigma0));
  // m_n: known if given; else estimated from the same samples as the heading, uncertain by x_m's σ.
  const T ref_var = s_.mag_ref_fixed ? T(1e-4) : T(p_.mag_bias_sigma0 * p_.mag_bias_sigma0);
  s_.P(12, 12) = s_.P(13, 13) = ref_var;
  s_.bias_acc.setZero();
  s_.bias_mag.setZero();
  s_.initialised = true;
}

// Time update, eq. (14), (19)–(26). The orientation is propagated on the linearisation point
// (eq. (9)), η stays 0; its error dynamics are η' = η − T R̃' J_r(ωT) (δx_g + v_g) (eq. (19)
// linearised; R̃' the new linearisation point, J_r the right Jacobian of SO(3)), so
// F = [[I, A, 0, 0], [0, φ_g I, 0, 0], [0, 0, φ_a I, 0], [0, 0, 0, φ_m I]] and
// G Q Gᵀ = diag(N_g² T I, q_g I, q_a I, q_m I) (R̃ R̃ᵀ = I, J_r J_rᵀ = I + O(|ωT|²)). P ← F P Fᵀ + G Q Gᵀ is
// evaluated over the non-zero blocks only.
template <typename T>
Mat3<T> Ekf21<T>::timeUpdate(const Vec3T& gyr, T dt, bool saturated) {
  const Vec3T omega = gyr - s_.bias_gyr;  // eq. (21)
  const Vec3T phi = omega * dt;
  // exp_q and the right Jacobian J_r = I − a[φ×] + b[φ×]² of the same rotation vector: below
  // 0.05 rad per sample (any MEMS gyroscope at ≥ 100 Hz) both are polynomials in θ², otherwise one
  // sin/cos of θ/2 serves both (a = 2 sin²(θ/2)/θ², b = (θ − sin θ)/θ³).
  const T th2 = phi.squaredNorm();
  QuatT dq;
  Mat3<T> Jr;
  if (th2 < T(0.0025)) {
    dq = expQuat<T>(phi);  // Taylor branches
    Jr = rightJacobian(phi);
  } else {
    const T th = std::sqrt(th2);
    const T sh = std::sin(th / T(2)), ch = std::cos(th / T(2));
    dq = QuatT(ch, sh / th * phi(0), sh / th * phi(1), sh / th * phi(2));
    const T a = T(2) * sh * sh / th2, bcoef = (th - T(2) * sh * ch) / (th2 * th);
    Jr = rightJacobianFrom(phi, th2, a, bcoef);
  }
  s_.q_earth_body = renormalized(QuatT(s_.q_earth_body * dq));  // eq. (9)
  const Mat3<T> R = s_.q_earth_body.toRotationMatrix();
  const Mat3<T> A = (-dt) * R.lazyProduct(Jr);  // ∂η'/∂x_g of eq. (19), exact

  T phi_g, q_g, phi_a, q_a, phi_m, q_m;
  gaussMarkov(T(p_.gyr_bias_lambda), c_.gyr_rw2, dt, &phi_g, &q_g);  // eq. (22)
  gaussMarkov(T(p_.acc_bias_lambda), c_.acc_rw2, dt, &phi_a, &q_a);  // eq. (24)
  gaussMarkov(T(p_.mag_bias_lambda), c_.mag_rw2, dt, &phi_m, &q_m);  // eq. (26)

  MatP& P = s_.P;
  // F P Fᵀ by blocks (docs/performance.md), in column form so that every product runs down
  // contiguous columns. With D = diag(φ_g I, φ_a I, φ_m I, I₂) on the 11 states after η and
  // Mt = (the η rows of F P)ᵀ = P_:,η + P_:,g Aᵀ (14×3):
  //   η,η block  = (Mt_η + A Mt_g)ᵀ (symmetrised),   rest,η block = D Mt_rest (mirrored above η),
  //   rest,rest  = D P_rest,rest D.
  // Products are lazy (coefficient-based, unrolled): for these sizes Eigen would otherwise go
  // through its general GEMM kernel (packing, blocking), which costs more than the arithmetic.
  const T qeta = (saturated ? c_.gyr_sat_n2 : c_.gyr_n2) * dt;
  const T q_ref = c_.ref_rw2 * dt;
  if (avx2_ && phi_g == T(1) && phi_a == T(1) && phi_m == T(1)) {
    // Random-walk biases (the default): the same blocks in one AVX2 pass (src/ekf21_avx2.cpp).
    const T q[5] = {qeta, q_g, q_a, q_m, q_ref};
    detail::timeCovarianceAvx2(P.data(), A.data(), q);
    return R;
  }
  Eigen::Matrix<T, 14, 3> Mt = P.template leftCols<3>();
  Mt.noalias() += P.template middleCols<3>(3).lazyProduct(A.transpose());
  Mat3<T> Pee = Mt.template topRows<3>();
  Pee.noalias() += A.lazyProduct(Mt.template middleRows<3>(3));
  const T phis[3] = {phi_g, phi_a, phi_m};
  for (int b = 0; b < 3; ++b) {
    if (phis[b] == T(1)) continue;
    const int o = 3 + 3 * b;
    P.template block<3, 11>(o, 3) *= phis[b];
    P.template block<11, 3>(3, o) *= phis[b];
    Mt.template middleRows<3>(o) *= phis[b];
  }
  P.template topLeftCorner<3, 3>() = T(0.5) * (Pee + Pee.transpose());
  P.template bottomLeftCorner<11, 3>() = Mt.template bottomRows<11>();
  P.template topRightCorner<3, 11>() = Mt.template bottomRows<11>().transpose();
  // + G Q Gᵀ
  for (int i = 0; i < 3; ++i) {
    P(i, i) += qeta;
    P(3 + i, 3 + i) += q_g;
    P(6 + i, 6 + i) += q_a;
    P(9 + i, 9 + i) += q_m;
  }
  P(12, 12) += q_ref;
  P(13, 13) += q_ref;
  return R;
}

namespace {

// Cholesky factor L (lower) of a symmetric 3×3 matrix S = L Lᵀ, reading the lower triangle only.
// Returns false (L undefined) unless S is positive definite with finite entries. The diagonal is
// kept as reciprocals (i00 = 1/l00, ...): every later use multiplies.
// Evaluated through S = U D Uᵀ (U unit lower triangular, D = diag(d0, d1, d2)): the pivots and
// their reciprocals e_k = 1/d_k need no square root, and the three square roots i_kk = √e_k come
// last and independent of each other, so that the chain of dependent operations is three
// divisions and one square root instead of three of each (this factor is on the path from one
// sample to the next twice per sample).
template <typename T>
struct Chol3 {
  T i00, l10, i11, l20, l21, i22;
};

template <typename T>
bool cholesky3(const Mat3<T>& S, Chol3<T>* L) {
  const T d0 = S(0, 0);
  if (!(d0 > T(0)) || !std::isfinite(d0)) return false;
  const T e0 = T(1) / d0;
  const T u10 = S(1, 0) * e0;
  const T d1 = S(1, 1) - u10 * S(1, 0);
  if (!(d1 > T(0)) || !std::isfinite(d1)) return false;
  const T e1 = T(1) / d1;
  const T g = S(2, 1) - u10 * S(2, 0);  // d1 u21
  const T d2 = S(2, 2) - S(2, 0) * S(2, 0) * e0 - g * g * e1;
  if (!(d2 > T(0)) || !std::isfinite(d2)) return false;
  const T i00 = std::sqrt(e0), i11 = std::sqrt(e1);
  *L = Chol3<T>{i00, S(1, 0) * i00, i11, S(2, 0) * i00, g * i11, std::sqrt(T(1) / d2)};
  return true;
}

// z = L⁻¹ e (forward substitution)
template <typename T>
Vec3<T> solveLower(const Chol3<T>& L, const Vec3<T>& e) {
  const T z0 = e(0) * L.i00;
  const T z1 = (e(1) - L.l10 * z0) * L.i11;
  const T z2 = (e(2) - L.l20 * z0 - L.l21 * z1) * L.i22;
  return Vec3<T>(z0, z1, z2);
}

// P ← P − W Wᵀ (P symmetric 14×14, W 14×3), portable path (src/ekf21_avx2.cpp has the AVX2 one).
// Only the lower triangle is computed, in fixed-size, vectorisable column pairs (rows j..13 of
// columns j, j+1: 112 of the 196 entries, 2×2 diagonal tiles included); mirrorLowerTiles() then
// copies the strictly upper 2×2 tiles from their transposes, unrolled (a loop over single entries,
// strided, cost more than the arithmetic it saved; the full square costs 75 % more flops).
template <typename T, int J = 0>
void subtractSymmetricOuter(Eigen::Matrix<T, 14, 14>* P, const Eigen::Matrix<T, 14, 3>& W) {
  if constexpr (J < 14) {
    constexpr int n = 14 - J;
    for (int c = 0; c < 2; ++c) {
      auto col = P->col(J + c).template tail<n>();
      col.noalias() -= W.col(0).template tail<n>() * W(J + c, 0) + W.col(1).template tail<n>() * W(J + c, 1) +
                       W.col(2).template tail<n>() * W(J + c, 2);
    }
    subtractSymmetricOuter<T, J + 2>(P, W);
  }
}

// Upper 2×2 tiles (J, I), I > J, from the lower tiles (I, J).
template <typename T, int J = 0, int I = 2>
void mirrorLowerTiles(Eigen::Matrix<T, 14, 14>* P) {
  if constexpr (J < 12) {
    if constexpr (I < 14) {
      Eigen::Matrix<T, 14, 14>& M = *P;
      const T a = M(I, J), b = M(I + 1, J), c = M(I, J + 1), d = M(I + 1, J + 1);
      M(J, I) = a;
      M(J, I + 1) = b;
      M(J + 1, I) = c;
      M(J + 1, I + 1) = d;
      mirrorLowerTiles<T, J, I + 2>(P);
    } else {
      mirrorLowerTiles<T, J + 2, J + 4>(P);
    }
  }
}

}  // namespace

namespace detail {

SimdPath ekfSimdPath() {
  static const SimdPath path = [] {
    const char* env = std::getenv("ORIENT_SIMD");
    const std::string_view want = env ? env : "";
    if (want == "generic") return SimdPath::kGeneric;
    if (!want.empty() && want != "auto" && want != "avx2") {
      std::fprintf(stderr, "orient: ORIENT_SIMD=%s not understood (generic, avx2, auto); using auto\n", env);
    }
    return cpuHasAvx2Fma() ? SimdPath::kAvx2Fma : SimdPath::kGeneric;
  }();
  return path;
}

const char* simdPathName(SimdPath path) { return path == SimdPath::kAvx2Fma ? "avx2+fma" : "generic"; }

}  // namespace detail

// Measurement update, eq. (16)–(18), with the second step of §4. H has two non-zero blocks:
// H_eta (3×3) on η and the identity on one bias block. First step: ε, S₁ = H P Hᵀ + R and the
// normalised innovation squared d² = εᵀ S₁⁻¹ ε. Second step (covariance inflation): when d²
// exceeds the gate c, the measurement is inconsistent with the model (external acceleration, a
// magnet nearby), and S₂ = H P Hᵀ + λ R with λ = d²/c (so the recomputed d² under S₂ is about c):
// the gain is recomputed from S₂. The covariance is updated in Joseph form,
// P ← (I − K H) P (I − K H)ᵀ + K (λR) Kᵀ = P − K Cᵀ − C Kᵀ + K S₂ Kᵀ with C = P Hᵀ.
// Evaluation (docs/performance.md): K = C S₂⁻¹ is the optimal gain for S₂, so K S₂ Kᵀ = K Cᵀ = C Kᵀ
// and the Joseph form equals P − C S₂⁻¹ Cᵀ exactly (in exact arithmetic; the dense reference test
// checks the two to 1e-9). With S₂ = L Lᵀ (Cholesky) and W = C L⁻ᵀ (14×3): P ← P − W Wᵀ; z = L⁻¹ ε
// gives d² = zᵀ z and δx = K ε = W z. C and S use only the non-zero blocks and columns of H.
template <typename T>
T Ekf21<T>::measurementUpdate(const Vec3T& eps, const detail::GainTerm<T>* terms, int n, int b, T r_var,
                              bool* inflated, std::uint32_t* flags) {
  using MatNx3 = Eigen::Matrix<T, 14, 3>;
  MatP& P = s_.P;
  const int bo = 3 * b;
  // C = P Hᵀ and S = H C + R over the non-zero blocks of H, as column axpys down contiguous,
  // fixed-size columns of P (C.col(c) += P.col(k) H(c, k)): Eigen's lazy products over these
  // transposed operands measured slower (docs/performance.md). Column t.col of P enters with
  // t.h = H(:, t.col).
  MatNx3 C;
  if (avx2_) {
    detail::gainColumnsAvx2(P.data(), bo, terms, n, C.data());
  } else {
    C = P.template middleCols<3>(bo);
    for (int t = 0; t < n; ++t) {
      for (int c = 0; c < 3; ++c) C.col(c).noalias() += P.col(terms[t].col) * terms[t].h[c];
    }
  }
  // S = H C + R: the bias rows of C plus one 3×3 outer product per term
  Mat3<T> S = C.template middleRows<3>(bo);
  for (int t = 0; t < n; ++t) {
    S.noalias() += Eigen::Map<const Vec3T>(terms[t].h).lazyProduct(C.row(terms[t].col));
  }
  for (int k = 0; k < 3; ++k) S(k, k) += r_var;
  *inflated = false;
  Chol3<T> L;
  if (!cholesky3(S, &L)) {
    // Not positive definite (cannot happen for a valid P and r_var > 0): skip the update, flag it.
    *flags |= kFlagUpdateSkipped;
    return std::numeric_limits<T>::quiet_NaN();
  }
  Vec3T z = solveLower(L, eps);  // d² = |L⁻¹ ε|²
  const T nis = z.squaredNorm();
  if (p_.covariance_inflation && nis > c_.gate) {
    const T lambda = nis / c_.gate;
    Mat3<T> S2 = S;  // S₂ = H P Hᵀ + λ R
    for (int k = 0; k < 3; ++k) S2(k, k) += (lambda - T(1)) * r_var;
    if (!cholesky3(S2, &L)) {
      *flags |= kFlagUpdateSkipped;
      return nis;
    }
    z = solveLower(L, eps);
    *inflated = true;
  }
  Eigen::Matrix<T, 14, 1> dx;
  if (avx2_) {
    const T l[6] = {L.i00, L.l10, L.i11, L.l20, L.l21, L.i22};
    detail::correctAvx2(P.data(), C.data(), l, z.data(), dx.data());  // the same three steps as below
  } else {
    // W = C L⁻ᵀ, column by column (W Lᵀ = C)
    MatNx3 W;
    W.col(0) = C.col(0) * L.i00;
    W.col(1) = (C.col(1) - L.l10 * W.col(0)) * L.i11;
    W.col(2) = (C.col(2) - L.l20 * W.col(0) - L.l21 * W.col(1)) * L.i22;
    dx = W.col(0) * z(0) + W.col(1) * z(1) + W.col(2) * z(2);  // eq. (16), K ε = W z
    subtractSymmetricOuter(&P, W);                             // eq. (18), Joseph form = P − W Wᵀ
    mirrorLowerTiles(&P);
  }
  applyCorrection(dx);
  return nis;
}

// Relinearisation, eq. (20)/(27): q̃ ← exp_q(η̂/2) ⊗ q̃, η̂ ← 0; the biases take their corrections.
// The product of two unit quaternions is unit to rounding (≈1e-16); the time update of every
// sample normalises q̃, so the correction does not (a sqrt and a division per update saved).
template <typename T>
void Ekf21<T>::applyCorrection(const Eigen::Matrix<T, 14, 1>& dx) {
  s_.q_earth_body = expQuat<T>(dx.template head<3>()) * s_.q_earth_body;
  s_.bias_gyr += dx.template segment<3>(3);
  s_.bias_acc += dx.template segment<3>(6);
  s_.bias_mag += dx.template segment<3>(9);
  s_.mag_ref_earth(1) += dx(12);
  s_.mag_ref_earth(2) += dx(13);
}

template <typename T>
typename Ekf21<T>::Vec3T Ekf21<T>::predictAcc(const QuatT& q, const Vec3T& bias_acc, T gravity) {
  return q.toRotationMatrix().transpose() * Vec3T(T(0), T(0), gravity) + bias_acc;
}

template <typename T>
typename Ekf21<T>::Vec3T Ekf21<T>::predictMag(const QuatT& q, const Vec3T& bias_mag, const Vec3T& m_n) {
  return q.toRotationMatrix().transpose() * m_n + bias_mag;
}

// With R = exp([η×]) R̃:  Rᵀ r ≈ R̃ᵀ (I − [η×]) r = R̃ᵀ r + R̃ᵀ [r×] η.
template <typename T>
Mat3<T> Ekf21<T>::jacobianRefEta(const QuatT& q, const Vec3T& r) {
  return refJacobian(q.toRotationMatrix(), r);
}

// Running estimate of |m_n| and δ while no still window has fixed them.
// Without an accelerometer sample in the same interval, the current estimate gives the vertical.
template <typename T>
void Ekf21<T>::trackMagRef(const SampleIn& in) {
  const Vec3T& acc = in.acc;
  const Vec3T& mag = in.mag;
  Ekf21InitWindow<T>& w = s_.init;
  const T an = acc.norm();
  T sin_dip;
  if (in.acc_present && an > T(0)) {
    sin_dip = -acc.dot(mag) / (an * mag.norm());
  } else {
    const QuatT& q = s_.q_earth_body;
    const Vec3T up_body(T(2) * (q.x() * q.z() - q.w() * q.y()), T(2) * (q.y() * q.z() + q.w() * q.x()),
                        T(1) - T(2) * (q.x() * q.x() + q.y() * q.y()));
    sin_dip = -up_body.dot(mag) / mag.norm();
  }
  w.ref_norm_sum += mag.norm();
  w.ref_dip_sum += std::asin(std::clamp(sin_dip, T(-1), T(1)));
  w.ref_n += 1;
  if (!s_.mag_ref_fixed) setMagRef(w.ref_norm_sum / T(w.ref_n), w.ref_dip_sum / T(w.ref_n));
}

// Still-window search (§3.8), on the low-passed samples (rest_filter_tau) so that sensor noise
// does not break the tests: the specific force stays near its first value with |f| near g, the
// rate near the window's mean, the field (9D) near its first value to the specific force's
// relative tolerance (a constant rotation turns the field, a bias does not), and the mean rate
// must be plausible as a bias: inside the √χ²₃(99 %) ellipsoid of gyr_bias_sigma0.
template <typename T>
bool Ekf21<T>::initWindowStill(const SampleIn& in) const {
  const Ekf21InitWindow<T>& w = s_.init;
  const Vec3T& lg = s_.rest.lp_gyr;
  const Vec3T& la = s_.rest.lp_acc;
  const T rel_tol = c_.rest_acc / c_.gravity;
  // A sample without an accelerometer reading is tested on the low-passed specific force so far
  // (the accelerometer's last samples), so that a slower accelerometer does not break the window.
  const bool acc_known = in.acc_present || la.squaredNorm() > T(0);
  bool still =
      acc_known && std::abs(la.norm() - c_.gravity) < T(2) * c_.rest_acc && lg.norm() < c_.init_bias_bound;
  if (still && w.n > 0) {
    // The window's mean of the low-passed rate, not of the raw one: a raw sample's noise grows as
    // √rate (at 1000 Hz a typical MEMS gyroscope's is ≈ 0.06 rad/s per axis) and the mean of the
    // first few raw samples would fail the test for that alone.
    const Vec3T lmean = w.lp_gyr / T(w.n);
    still = (lg - lmean).norm() < c_.rest_gyr && (la - w.acc_first).norm() < c_.rest_acc &&
            lmean.norm() < c_.init_bias_bound;
    if (still && in.mag_present && w.mag_n > 0) {
      still = (s_.rest.lp_mag - w.mag_first).norm() < rel_tol * w.mag_first.norm();
    }
  }
  return still;
}

// A still sample into the window's sums.
template <typename T>
void Ekf21<T>::addToInitWindow(const SampleIn& in) {
  Ekf21InitWindow<T>& w = s_.init;
  const Vec3T& gyr = in.gyr;
  if (w.n == 0) w.acc_first = s_.rest.lp_acc;
  if (in.mag_present && w.mag_n == 0) w.mag_first = s_.rest.lp_mag;
  w.gyr += gyr;
  w.gyr_sq += gyr.cwiseProduct(gyr);
  w.lp_gyr += s_.rest.lp_gyr;
  if (in.acc_present) {
    w.acc += in.acc;
    w.acc_n += 1;
  }
  if (in.mag_present) {
    w.mag += in.mag;
    w.mag_sq += in.mag.cwiseProduct(in.mag);
    w.mag_n += 1;
  }
  w.n += 1;
  w.win_time += in.dt;
}

// Initialise from a complete still window: its means and the sensor's own noise.
template <typename T>
void Ekf21<T>::initialiseFromWindow() {
  const Ekf21InitWindow<T>& w = s_.init;
  const T n = T(w.n);
  const bool wm = w.mag_n > 0;  // a slower magnetometer is present on part of the samples
  const Vec3T gmean = w.gyr / n;
  const Vec3T mmean = wm ? Vec3T(w.mag / T(w.mag_n)) : Vec3T::Zero();
  initialiseFrom(w.acc / T(w.acc_n), mmean, wm, true, gmean, w.win_time);
  // The sensor's own noise, from the still window: per-sample variance averaged over the axes
  // (the rest detector's thresholds follow from it).
  if (w.n > 1) {
    s_.rest.gyr_var = std::max(T(0), (w.gyr_sq / n - gmean.cwiseProduct(gmean)).sum() / T(3));
    s_.rest.bias_var0 = s_.rest.gyr_var / n;
    s_.rest.since_init = T(0);
    s_.rest.bias_ref = gmean;
    s_.rest.bias_ref_var = s_.rest.bias_var0;
    s_.rest.bias_ref_age = T(0);
    if (w.mag_n > 1) {
      s_.rest.mag_var = std::max(T(0), (w.mag_sq / T(w.mag_n) - mmean.cwiseProduct(mmean)).sum() / T(3));
    }
  }
  s_.mag_ref_fixed = s_.mag_ref_fixed || wm;
  s_.init_done = true;
}

template <typename T>
void Ekf21<T>::accumulateInit(const SampleIn& in) {
  Ekf21InitWindow<T>& w = s_.init;
  w.time += in.dt;
  if (in.mag_present) trackMagRef(in);
  if (!initWindowStill(in)) {
    // start the window again; the running field reference and the waiting time are kept
    const T keep_time = w.time;
    const T ref_norm_sum = w.ref_norm_sum, ref_dip_sum = w.ref_dip_sum;
    const long ref_n = w.ref_n;
    w = Ekf21InitWindow<T>();
    w.time = keep_time;
    w.ref_norm_sum = ref_norm_sum;
    w.ref_dip_sum = ref_dip_sum;
    w.ref_n = ref_n;
  } else {
    addToInitWindow(in);
    if (w.win_time >= T(p_.init_window) && w.acc_n > 0) {
      initialiseFromWindow();
      return;
    }
  }
  if (w.time >= T(p_.init_max_wait)) {
    s_.init_done = true;
    s_.mag_ref_fixed = s_.mag_ref_fixed || w.ref_n > 0;
  }
}

template <typename T>
void Ekf21<T>::computeOutputs(const SampleIn& in) {
  s_.rate_body = in.gyr - s_.bias_gyr;  // eq. (21)
  // eq. (23): a = f − x_a − Rᵀ (0, 0, g); Rᵀ e_z is the third row of R, taken from q directly.
  const QuatT& q = s_.q_earth_body;
  const Vec3T up_body(T(2) * (q.x() * q.z() - q.w() * q.y()), T(2) * (q.y() * q.z() + q.w() * q.x()),
                      T(1) - T(2) * (q.x() * q.x() + q.y() * q.y()));
  if (in.acc_present) {
    s_.lin_acc_body = in.acc - s_.bias_acc - c_.gravity * up_body;
  } else {
    s_.lin_acc_body.setConstant(std::numeric_limits<T>::quiet_NaN());
  }
  if (in.mag_present) {
    s_.field_body = (in.mag - s_.bias_mag) * c_.inv_gamma_scale;  // eq. (25)
  } else {
    s_.field_body.setConstant(std::numeric_limits<T>::quiet_NaN());
  }
}

// Stage 1: what of this sample can be used. The time update needs a finite gyroscope reading and a
// finite dt (> 0 once initialised); without them the sample is rejected whole, the estimate is not
// touched, its dt is carried forward so that the next sample integrates the whole interval, and its
// accelerometer and magnetometer readings are held for that sample. A missing (nullptr), non-finite
// or all-zero accelerometer or magnetometer reading only skips that sensor's correction.
template <typename T>
bool Ekf21<T>::admit(const Vec3T& gyr, const Vec3T* acc, const Vec3T* mag, T dt, SampleIn* in,
                     std::uint32_t* flags) {
  const bool acc_ok = acc != nullptr && allFinite(*acc) && acc->squaredNorm() > T(0);
  const T mn2 = mag != nullptr && allFinite(*mag) ? mag->squaredNorm() : T(0);
  const bool mag_ok = mn2 > T(0) && mn2 < T(kMaxFieldNorm * kMaxFieldNorm);
  const bool dt_ok = std::isfinite(dt) && (dt > T(0) || !s_.initialised);
  if (!allFinite(gyr) || !dt_ok) {
    if (s_.initialised && std::isfinite(dt) && dt > T(0)) s_.pending_dt += dt;
    // A row of the other sensors only (no gyroscope reading, a valid dt): their readings wait for
    // the next admitted sample, where they are used together with its own. A sample rejected for
    // its dt (a repeated or reversed time stamp) holds nothing.
    if (acc_ok && dt_ok) {
      s_.held_acc += *acc;
      s_.held_acc_n += 1;
    }
    if (mag_ok && dt_ok) {
      s_.held_mag += *mag;
      s_.held_mag_n += 1;
    }
    *flags |= kFlagRejected | (mag == nullptr ? std::uint32_t(kFlagNoMag) : 0u) |
              (s_.init_done ? 0u : std::uint32_t(kFlagInitialising));
    return false;
  }
  in->gyr = gyr;
  in->dt = dt + s_.pending_dt;
  s_.pending_dt = T(0);
  in->acc_present = acc_ok;
  in->acc = acc_ok ? *acc : Vec3T::Zero();
  in->mag_present = mag_ok;
  in->mag = mag_ok ? *mag : Vec3T::Zero();
  if (s_.held_acc_n > 0) {
    in->acc = (in->acc + s_.held_acc) / T(s_.held_acc_n + (acc_ok ? 1 : 0));
    in->acc_present = true;
    s_.held_acc.setZero();
    s_.held_acc_n = 0;
  }
  if (s_.held_mag_n > 0) {
    in->mag = (in->mag + s_.held_mag) / T(s_.held_mag_n + (mag_ok ? 1 : 0));
    in->mag_present = true;
    s_.held_mag.setZero();
    s_.held_mag_n = 0;
  }
  if (!in->mag_present) *flags |= kFlagNoMag;
  if (!in->acc_present) *flags |= kFlagAccSkipped;
  // Each sensor's own interval: the time since its last present sample (a magnetometer at a tenth
  // of the gyroscope's rate has ten times the gyroscope's dt, and its per-sample noise variance
  // N²/dt accordingly).
  // The noise variance uses the sensor's running-mean period once the elapsed time is a gap (a
  // sample after a dropout is one sample, not the average of the dropout).
  s_.acc_dt += in->dt;
  s_.mag_dt += in->dt;
  in->elapsed_acc = s_.acc_dt;
  in->elapsed_mag = s_.mag_dt;
  in->dt_acc = sensorInterval(s_.acc_dt, &s_.acc_period, in->acc_present, &s_.acc_seen);
  in->dt_mag = sensorInterval(s_.mag_dt, &s_.mag_period, in->mag_present, &s_.mag_seen);
  if (in->acc_present) s_.acc_dt = T(0);
  if (in->mag_present) s_.mag_dt = T(0);
  return true;
}

// The interval a present sample of a sensor stands for: the time since its previous one, or its
// running-mean period when that time is a gap (gap_periods of the period). Updates the mean.
template <typename T>
T Ekf21<T>::sensorInterval(T elapsed, T* period, bool present, bool* seen) const {
  if (!present) return elapsed;
  // The first sample of a sensor has no previous one: the time since the start is no period (a
  // magnetometer first seen on the second row would otherwise start its mean at the gyroscope's
  // period, and every later interval would look like a gap).
  const bool first = !*seen;
  *seen = true;
  if (first || !(elapsed > T(0))) return elapsed;
  if (*period > T(0) && elapsed > T(p_.gap_periods) * *period) return *period;
  *period = *period > T(0) ? *period + T(kDtMeanGain) * (elapsed - *period) : elapsed;
  return elapsed;
}

// Stage 2: gaps. dt far above the running mean period (gap_periods of it) is propagated with the
// real dt and flagged. Beyond max_dt the rotation during the gap is not measured: it is integrated
// with the mean of the rates on either side, the orientation's covariance grows by
// (gap_rate_sigma · dt)² (capped at the variance of a uniform angle), the biases, x_m and the
// earth field are kept, and the low-passes and timers whose history is stale start over.
template <typename T>
void Ekf21<T>::handleGap(SampleIn* in, std::uint32_t* flags) {
  const T dt = in->dt;
  Ekf21RestDetector<T>& r = s_.rest;
  if (r.dt_mean > T(0) && dt > T(p_.gap_periods) * r.dt_mean) {
    *flags |= kFlagGap;
  } else {
    r.dt_mean = r.dt_mean > T(0) ? r.dt_mean + T(kDtMeanGain) * (dt - r.dt_mean) : dt;
  }
  if (!(dt > T(p_.max_dt))) return;
  *flags |= kFlagGap;
  in->long_gap = true;
  if (allFinite(s_.last_gyr)) in->gyr_integrated = T(0.5) * (in->gyr + s_.last_gyr);
  const T unknown = T(p_.gap_rate_sigma) * dt;
  const T cap = T(std::numbers::pi * std::numbers::pi / 3.0);
  for (int i = 0; i < 3; ++i) s_.P(i, i) = std::min(cap, s_.P(i, i) + unknown * unknown);
  r.lp_started = false;
  r.time = T(0);
  dropRestBlocks(r);
  s_.lp_acc_earth.setZero();
  s_.mag_gate.heading_off_time = T(0);
  s_.tilt_off_time = T(0);
}

// Stage 3: the first usable sample gives a provisional estimate (the still-window search of
// accumulateInit refines it). A specific force far from g (beyond kInitAccMinG–kInitAccMaxG) gives
// no gravity direction: the filter waits for another sample unless the orientation was given.
template <typename T>
bool Ekf21<T>::initialiseFirst(const SampleIn& in, std::uint32_t* flags) {
  const T an = in.acc.norm();
  const bool acc_gravity =
      in.acc_present && an > T(kInitAccMinG) * c_.gravity && an < T(kInitAccMaxG) * c_.gravity;
  if (!acc_gravity && !s_.q0_given) {
    *flags |= kFlagAccSkipped | kFlagInitialising;
    return false;
  }
  initialiseFrom(acc_gravity ? in.acc : Vec3T(T(0), T(0), c_.gravity), in.mag, in.mag_present, false,
                 Vec3T::Zero(), T(0));
  s_.rest.dt_mean = T(0);
  computeOutputs(in);
  s_.last_gyr = in.gyr;
  *flags |= kFlagInitialising;
  return true;
}

// Low-pass of the raw samples for the still tests (initial window, rest detection).
template <typename T>
void Ekf21<T>::lowpassStillTests(const SampleIn& in, T k) {
  Ekf21RestDetector<T>& r = s_.rest;
  if (!r.lp_started) {
    r.lp_gyr = in.gyr;
    r.lp_acc = in.acc;
    r.lp_mag = in.mag;
    r.lp_started = true;
    return;
  }
  r.lp_gyr += k * (in.gyr - r.lp_gyr);
  // A slower accelerometer or magnetometer: the gain for the time since its own previous sample;
  // the first sample of a sensor that was absent at the start sets its low-pass.
  const T tau = T(p_.rest_filter_tau);
  if (in.acc_present) {
    const T ka = in.elapsed_acc == in.dt ? k : in.elapsed_acc / (tau + in.elapsed_acc);
    r.lp_acc += r.lp_acc.squaredNorm() > T(0) ? Vec3T(ka * (in.acc - r.lp_acc)) : in.acc;
  }
  if (in.mag_present) {
    const T km = in.elapsed_mag == in.dt ? k : in.elapsed_mag / (tau + in.elapsed_mag);
    r.lp_mag += r.lp_mag.squaredNorm() > T(0) ? Vec3T(km * (in.mag - r.lp_mag)) : in.mag;
  }
}

// Stage 5: accelerometer, y_a = Rᵀ(−g_n) + x_a + v_a, eq. (5), with the linear acceleration as
// noise. Every present sample enters the earth-frame low-pass, however large: over a motion whose
// velocity returns, the earth-frame specific force averages to gravity only if no sample is left out
// (leaving out the large ones biases the average towards the direction of the small ones). A single
// sample's weight in the update is bounded by the second step (an inconsistent innovation inflates
// its covariance).
template <typename T>
void Ekf21<T>::correctAcc(const SampleIn& in, const Mat3<T>& R, const DtCoeffs& dtc, std::uint32_t* flags) {
  if (!in.acc_present) return;
  // ε = y − (Rᵀ g_up + x_a), g_up = (0, 0, g); Rᵀ e_z is the third row of R.
  Vec3T eps;
  if (p_.acc_lowpass_tau > 0) {
    // Addition beyond the paper: the specific force low-passed in the earth frame
    // (acc_lowpass_tau); y = Rᵀ f_lp + x_a, so ε = Rᵀ (f_lp − g_up).
    const Vec3T f_earth = R * (in.acc - s_.bias_acc);
    if (s_.lp_acc_earth.squaredNorm() == T(0)) s_.lp_acc_earth = f_earth;
    const T k_lp = in.dt_acc == in.dt ? dtc.k_acc_lp : in.dt_acc / (T(p_.acc_lowpass_tau) + in.dt_acc);
    s_.lp_acc_earth += k_lp * (f_earth - s_.lp_acc_earth);
    eps = R.transpose() * Vec3T(s_.lp_acc_earth(0), s_.lp_acc_earth(1), s_.lp_acc_earth(2) - c_.gravity);
  } else {
    eps = in.acc - s_.bias_acc - c_.gravity * R.row(2).transpose();
  }
  // Rᵀ [g_up×]: its third column is zero (g_up × e_z = 0), so only η columns 0, 1 enter:
  // column 0 is g R̃ᵀ e_y (row 1 of R̃), column 1 is −g R̃ᵀ e_x (row 0) — refJacobianTerm with
  // r = (0, 0, g) without the products with its zero components.
  const T g = c_.gravity;
  const detail::GainTerm<T> terms[2] = {{0, {g * R(1, 0), g * R(1, 1), g * R(1, 2)}},
                                        {1, {-g * R(0, 0), -g * R(0, 1), -g * R(0, 2)}}};
  // horizontal earth-frame innovation: R ε (= f_lp − g_up with the low-pass)
  if (c_.acc_ms_tc > T(0)) {
    const T k_ms = in.dt_acc == in.dt ? dtc.k_acc_ms : in.dt_acc / (c_.acc_ms_tc + in.dt_acc);
    monitorAcc(R.row(0).dot(eps), R.row(1).dot(eps), k_ms);
  }
  bool inflated = false;
  const T r_acc = in.dt_acc == in.dt ? dtc.r_acc : c_.acc_n2 / in.dt_acc;
  s_.nis_acc = measurementUpdate(eps, terms, 2, 2, r_acc, &inflated, flags);
  if (inflated) *flags |= kFlagAccInflated | kFlagAccDisturbed;
  if (tiltReacquire(in.dt_acc)) *flags |= kFlagReinitialised;
}

// Stage 6: magnetometer, y_m = Rᵀ m_n + x_m + v_m, eq. (6) (x_m in the sensor frame, see docs). The
// gate (the field's norm and dip against the reference, tolerances widened by the uncertainty of
// x_m) decides between: a new reference (off it for mag_accept_time), a disturbance (skip),
// heading re-acquisition, or the update.
template <typename T>
void Ekf21<T>::correctMag(const SampleIn& in, const DtCoeffs& dtc, std::uint32_t* flags) {
  if (!in.mag_present) return;
  if (!s_.heading_from_field && !s_.q0_given) {
    headingFromField(in, flags);
    return;
  }
  if (!(s_.mag_ref_earth.squaredNorm() > T(0))) return;
  const T dt = in.dt_mag;
  Ekf21MagGate<T>& gate = s_.mag_gate;
  const Mat3<T> Rm = s_.q_earth_body.toRotationMatrix();
  const T ref_norm = s_.mag_ref_earth.norm();
  // The gate tests m - x_m low-passed just enough that the norm tolerance is mag_gate_sigmas
  // standard deviations of its noise (one sample's, measured in the still window): the variance of
  // a first-order low-pass of gain k is k/(2 - k) of the raw one, so k = 2q/(σ² + q) with
  // q = (tolerance / mag_gate_sigmas)², or 1 (the raw sample) where the noise is small enough.
  T k_gate = T(1);
  if (p_.mag_gate_sigmas > 0 && s_.rest.mag_var > T(0)) {
    const T tol = c_.mag_norm_tol * ref_norm / T(p_.mag_gate_sigmas);
    k_gate = std::min(T(1), T(2) * tol * tol / (s_.rest.mag_var + tol * tol));
  }
  if (!gate.mc_started || k_gate >= T(1)) {
    gate.mc = in.mag - s_.bias_mag;
    gate.mc_started = true;
  } else {
    gate.mc += k_gate * (in.mag - s_.bias_mag - gate.mc);
  }
  const Vec3T mc = gate.mc;
  const T mc_norm = mc.norm();
  const Vec3T up_body = Rm.row(2).transpose();
  // sines of the measured and the reference dip (no asin per sample: see dipDiffers)
  const T sin_dip_meas = std::clamp(-up_body.dot(mc) / mc_norm, T(-1), T(1));
  const T sin_dip_ref = std::clamp(-s_.mag_ref_earth(2) / ref_norm, T(-1), T(1));
  // Tolerances widen with the uncertainty of x_m (2σ), so that an unlearnt hard-iron offset is not
  // mistaken for a disturbance (it would then never be learnt).
  const T sigma_m = std::sqrt(s_.P.template block<3, 3>(9, 9).trace() * T(1.0 / 3) +
                              s_.P.template block<2, 2>(12, 12).trace() * T(0.5));
  const T norm_tol = std::max(c_.mag_norm_tol * ref_norm, T(2) * sigma_m);
  const T dip_tol = c_.dip_tol + T(2) * sigma_m / ref_norm;
  const bool disturbed =
      std::abs(mc_norm - ref_norm) > norm_tol || dipDiffers(sin_dip_meas, sin_dip_ref, dip_tol);
  gate.ok_time = disturbed ? T(0) : gate.ok_time + dt;
  gate.bad_time = disturbed ? gate.bad_time + dt : T(0);
  const T klp = dt == in.dt ? dtc.k_mag_lp : dt / (T(kMagLowpassTau) + dt);
  gate.lp_norm += klp * (mc_norm - gate.lp_norm);
  gate.lp_dip_sin += klp * (sin_dip_meas - gate.lp_dip_sin);
  if (p_.mag_rejection && gate.bad_time > T(p_.mag_accept_time)) {
    // Off the reference for so long that the reference is what is wrong (a new place, a magnet
    // fixed to the sensor): take the present field as the new m_n.
    setMagRef(gate.lp_norm, std::asin(std::clamp(gate.lp_dip_sin, T(-1), T(1))));
    s_.P.template bottomRows<2>().setZero();
    s_.P.template rightCols<2>().setZero();
    s_.P(12, 12) = s_.P(13, 13) = T(p_.mag_bias_sigma0 * p_.mag_bias_sigma0);
    gate.bad_time = T(0);
    gate.ok_time = T(1e9);
    return;
  }
  if (p_.mag_rejection && s_.init_done && (disturbed || gate.ok_time < T(p_.mag_recovery_time))) {
    *flags |= kFlagMagDisturbed;
    return;
  }
  if (headingReacquire(Rm, mc, dt)) {
    // Heading far off the field's for heading_reset_time (a wrong initial orientation, a lost
    // heading): the linearised update cannot pull it back (its gain is inflated away and x_m
    // absorbs the rest), so the heading is re-initialised from the field, tilt kept.
    *flags |= kFlagReinitialised;
    return;
  }
  const Vec3T eps = in.mag - (Rm.transpose() * s_.mag_ref_earth + s_.bias_mag);
  // Heading only: η is in the earth frame, so its z component is the rotation about the vertical;
  // dropping the x, y columns keeps the field from tilting the estimate.
  // ∂h/∂(m_N, m_U) = R̃ᵀ [e_north, e_up] (rows 1 and 2 of R̃) on the reference states.
  detail::GainTerm<T> terms[5];
  int n = 0;
  const Vec3T& mr = s_.mag_ref_earth;
  if (p_.mag_heading_only) {
    terms[n++] = refJacobianTerm(Rm, mr, 2);
  } else {
    for (int k = 0; k < 3; ++k) terms[n++] = refJacobianTerm(Rm, mr, k);
  }
  terms[n++] = {12, {Rm(1, 0), Rm(1, 1), Rm(1, 2)}};
  terms[n++] = {13, {Rm(2, 0), Rm(2, 1), Rm(2, 2)}};
  if (c_.mag_ms_tc_num > T(0)) monitorMag(Rm.row(0).dot(eps), Rm.row(1).dot(eps), dt);
  bool inflated = false;
  const T r_mag = dt == in.dt ? dtc.r_mag : c_.mag_n2 / dt;
  s_.nis_mag = measurementUpdate(eps, terms, n, 3, r_mag, &inflated, flags);
  if (inflated) *flags |= kFlagMagInflated;
}

// Stage 6b: the sphere fit. Over a block of mag_fit_time, the raw samples m are fitted with
// |m − c|² = r², linear in θ = (c, k = r² − |c|²): |u|² = 2 c·u + k + e, u = m − origin. With the
// block's means ū, ȳ of u and y = |u|², C = E[(u − ū)(u − ū)ᵀ] and d = E[(y − ȳ)(u − ū)], the
// least-squares centre is c = ½ C⁻¹ d. A body-fixed offset (hard iron) is the same at every
// orientation, an earth-fixed disturbance is not, so the fit tells the two apart where the gate
// cannot. The fit measures z = (x_m = c, m_N = √(r² − m_U²), m_U = mean of up · (m − c)).
// Its covariance treats the block as one measurement (its errors, soft iron and field gradients, are
// correlated over the block, not white): cov θ = (4 |m_n|² δ² + s²) M⁻¹, with M = E[φ φᵀ],
// φ = (2u, 1), δ = mag_norm_tolerance · |m_n| the accuracy of the sphere model (the gate's own) and
// s² the block's residual variance, carried to z by its Jacobian, plus δ² on each component. A block
// without rotation has a small C in some direction and measures nothing in it; a block at rest fits
// a sphere of the noise's size, which is no earth field (kMinFitField).
namespace {
// The blocks one by one may each stay within χ² of the state while together they contradict it: a
// hard iron a few σ of mag_bias_sigma0 away, seen by blocks each uncertain by more than that, is
// approached by a fraction of each block while the prior shrinks. So the blocks applied since the
// prior was last widened are also combined (inverse-variance) and tested against the prior as it
// was when they started. Returns d² of that test (0 until two blocks are in); the caller widens the
// prior beyond χ²₅'s 99 % quantile. `state` is (x_m, m_N, m_U), `z = nu + state` the block's fit.
template <typename T>
double fitEvidence(Ekf21MagFit<T>* f, const Eigen::Matrix<double, 5, 1>& state,
                   const Eigen::Matrix<double, 5, 1>& nu, const Eigen::Matrix<double, 5, 5>& Rz,
                   const Eigen::Matrix<double, 5, 5>& p_block) {
  using Vec5 = Eigen::Matrix<double, 5, 1>;
  using Mat5 = Eigen::Matrix<double, 5, 5>;
  Eigen::Map<Mat5> info(f->ev_info), prior_p(f->ev_prior_p);
  Eigen::Map<Vec5> sum(f->ev_sum), prior_z(f->ev_prior_z);
  if (f->ev_blocks == 0 || f->widened != f->ev_widened) {
    info.setZero();
    sum.setZero();
    prior_z = state;
    prior_p = p_block;
    f->ev_blocks = 0;
    f->ev_widened = f->widened;
  }
  const Mat5 w = Rz.inverse();
  info += w;
  sum += w * (nu + state);
  f->ev_blocks += 1;
  if (f->ev_blocks < 2) return 0.0;
  const Mat5 r_all = info.inverse();
  const Vec5 e = r_all * sum - prior_z;
  const Eigen::LLT<Mat5> la(prior_p + r_all);
  return la.info() == Eigen::Success ? e.dot(la.solve(e)) : 0.0;
}
}  // namespace

template <typename T>
void Ekf21<T>::fitMag(const SampleIn& in, const Mat3<T>& R, std::uint32_t* flags) {
  Ekf21MagFit<T>& f = s_.mag_fit;
  const Vec3<double> m = in.mag.template cast<double>();
  if (f.n == 0) f.origin = m;
  const Vec3<double> u = m - f.origin;
  const double y = u.squaredNorm();
  const Vec3<double> up = R.row(2).transpose().template cast<double>();
  f.s_u += u;
  f.s_uu.noalias() += u * u.transpose();
  f.s_yu += y * u;
  f.s_y += y;
  f.s_yy += y * y;
  f.s_up += up;
  f.s_up_m += up.dot(m);
  f.n += 1;
  f.time += in.dt_mag;
  if (f.time < T(p_.mag_fit_time)) return;
  const Ekf21MagFit<T> blk = f;
  f.s_u.setZero();
  f.s_uu.setZero();
  f.s_yu.setZero();
  f.s_y = f.s_yy = f.s_up_m = f.n = 0;
  f.s_up.setZero();
  f.time = T(0);
  const double n = blk.n;
  if (n < 10) return;
  const Vec3<double> ub = blk.s_u / n;
  const double yb = blk.s_y / n;
  const Mat3<double> C = blk.s_uu / n - ub * ub.transpose();
  const Vec3<double> d = blk.s_yu / n - yb * ub;
  const Eigen::LLT<Mat3<double>> llt(C);
  if (llt.info() != Eigen::Success) return;
  const Vec3<double> c = 0.5 * llt.solve(d);
  const double s2 = (blk.s_yy / n - yb * yb) - 2 * c.dot(d);
  const double r2 = yb - 2 * c.dot(ub) + c.squaredNorm();
  if (!(s2 > 0) || !(r2 > 0) || !std::isfinite(s2)) return;
  const double r = std::sqrt(r2);
  // A sphere whose radius is no geomagnetic field (a block at rest fits a sphere of the noise's
  // size around one sample) measures nothing.
  if (r < kMinFitField || r > kMaxFitField) return;
  const Vec3<double> centre = blk.origin + c;
  const double m_up = (blk.s_up_m - blk.s_up.dot(centre)) / n;
  if (!(m_up * m_up < r2)) return;
  // Covariance of θ = (c, k): the residual variance over M = E[φ φᵀ], φ = (2u, 1), with the block
  // one independent measurement of a sphere known to δ = mag_norm_tolerance · |m_n| (|u|² off by
  // 2 |m_n| δ; the expected radius, not the fitted one: a short arc fits a smaller sphere better).
  const double r_ref = s_.mag_ref_earth.template cast<double>().norm();
  const double delta = p_.mag_norm_tolerance * r_ref;
  Eigen::Matrix4d M;
  M.template topLeftCorner<3, 3>() = 4.0 / n * blk.s_uu;
  M.template topRightCorner<3, 1>() = 2.0 / n * blk.s_u;
  M.template bottomLeftCorner<1, 3>() = 2.0 / n * blk.s_u.transpose();
  M(3, 3) = 1;
  const Eigen::LLT<Eigen::Matrix4d> lm(M);
  if (lm.info() != Eigen::Success) return;
  const Eigen::Matrix4d cov_theta =
      (4 * r_ref * r_ref * delta * delta + s2) * lm.solve(Eigen::Matrix4d::Identity());
  // z = (centre, m_N, m_U) as functions of θ: r = √(k + |c|²), m_U = mean(up) · (origin + c) off the
  // mean of up · m, m_N = √(r² − m_U²).
  const double m_n = std::sqrt(r2 - m_up * m_up);
  const Vec3<double> up_mean = blk.s_up / n;
  Eigen::Matrix<double, 5, 4> J = Eigen::Matrix<double, 5, 4>::Zero();
  J.template topLeftCorner<3, 3>().setIdentity();
  Eigen::RowVector4d j_r, j_u;
  j_r << c.transpose() / r, 0.5 / r;
  j_u << -up_mean.transpose(), 0.0;
  J.row(4) = j_u;
  J.row(3) = (r * j_r - m_up * j_u) / m_n;
  // (five functions of four parameters: each also known to δ on its own, the mean field of the block
  // being no exact sphere either)
  Eigen::Matrix<double, 5, 5> Rz = J * cov_theta * J.transpose();
  for (int k = 0; k < 5; ++k) Rz(k, k) += delta * delta;
  Eigen::Matrix<double, 5, 1> nu;
  nu.template head<3>() = centre - s_.bias_mag.template cast<double>();
  // A reference given in the parameters (dip_deg, field_norm) is not measured.
  const bool ref_given = std::isfinite(p_.dip_deg) && std::isfinite(p_.field_norm);
  nu(3) = ref_given ? 0.0 : m_n - double(s_.mag_ref_earth(1));
  nu(4) = ref_given ? 0.0 : m_up - double(s_.mag_ref_earth(2));
  if (ref_given) {
    Rz.template bottomRows<2>().setZero();
    Rz.template rightCols<2>().setZero();
    Rz(3, 3) = Rz(4, 4) = 1e12;
  }
  Eigen::Matrix<double, 14, 14> P = s_.P.template cast<double>();
  Eigen::Matrix<double, 5, 5> S = P.template block<5, 5>(9, 9) + Rz;
  Eigen::LLT<Eigen::Matrix<double, 5, 5>> ls(S);
  if (ls.info() != Eigen::Success) return;
  const double d2 = nu.dot(ls.solve(nu));
  // A block that contradicts the state (d² beyond χ²₅'s 99 % quantile) is held: either the block
  // is no sphere (a disturbance, a change of the hard iron inside it) or the state is wrong. The
  // next block decides: if it contradicts the state too and agrees with the held one, the two are
  // combined and the state's prior (x_m, m_n and their correlations) is widened until their
  // distance is the expected one (d² = 5); otherwise the held block is dropped.
  using Vec5 = Eigen::Matrix<double, 5, 1>;
  using Mat5 = Eigen::Matrix<double, 5, 5>;
  const Vec5 state = (Vec5() << s_.bias_mag.template cast<double>(), double(s_.mag_ref_earth(1)),
                      double(s_.mag_ref_earth(2)))
                         .finished();
  // The prior's rows and columns scaled until the distance d2_to becomes its expectation, 5.
  const auto widen = [&](double d2_to) {
    const double g = std::sqrt(d2_to / 5.0);
    const int nw = ref_given ? 3 : 5;
    P.middleRows(9, nw) *= g;
    P.middleCols(9, nw) *= g;
    S = P.template block<5, 5>(9, 9) + Rz;
    ls.compute(S);
    f.widened += 1;
    return ls.info() == Eigen::Success;
  };
  const bool was_held = f.held;
  f.held = false;
  if (d2 > kChi2Quantile99Dof5) {
    const Vec5 z = nu + state;
    const Eigen::Map<const Vec5> z_held(f.held_z);
    const Eigen::Map<const Mat5> r_held(f.held_r);
    const Eigen::LLT<Mat5> lb(Rz + r_held);
    if (!was_held || lb.info() != Eigen::Success ||
        (z - z_held).dot(lb.solve(z - z_held)) > kChi2Quantile99Dof5) {
      Eigen::Map<Vec5>(f.held_z) = z;
      Eigen::Map<Mat5>(f.held_r) = Rz;
      f.held = true;
      return;
    }
    // the inverse-variance combination of the two blocks
    const Mat5 w1 = Rz.inverse(), w2 = r_held.inverse();
    const Mat5 rc = (w1 + w2).inverse();
    nu += rc * (w2 * (z_held - z));
    Rz = 0.5 * (rc + rc.transpose());
    if (ref_given) {
      nu(3) = nu(4) = 0;
    }
    S = P.template block<5, 5>(9, 9) + Rz;
    ls.compute(S);
    if (ls.info() != Eigen::Success) return;
    const double d2c = nu.dot(ls.solve(nu));
    if (d2c > 5.0 && !widen(d2c)) return;
  }
  const double d2_all = fitEvidence(&f, state, nu, Rz, Mat5(P.template block<5, 5>(9, 9)));
  if (d2_all > kChi2Quantile99Dof5) {
    f.ev_blocks = 0;
    if (!widen(d2_all)) return;
  }
  const Eigen::Matrix<double, 14, 5> PH = P.template middleCols<5>(9);
  const Eigen::Matrix<double, 14, 5> K = ls.solve(PH.transpose()).transpose();
  const Eigen::Matrix<double, 14, 1> dx = K * nu;
  P.noalias() -= K * PH.transpose();
  s_.P = (0.5 * (P + P.transpose())).template cast<T>();
  applyCorrection(dx.template cast<T>());
  s_.mag_gate.mc_started = false;
  *flags |= kFlagMagFit;
}

// The heading set from a field seen in the earth frame (tilt kept): rotating the earth frame by α,
// the angle of the field's horizontal part from north, about the vertical brings the field to north,
// q̃ ← Rz(α) ⊗ q̃; the heading's variance starts over at init_heading_sigma_deg, uncorrelated.
template <typename T>
void Ekf21<T>::turnHeadingToField(const Vec3T& m_earth) {
  const T alpha = std::atan2(m_earth(0), m_earth(1));
  s_.q_earth_body = (QuatT(Eigen::AngleAxis<T>(alpha, Vec3T::UnitZ())) * s_.q_earth_body).normalized();
  const T hs = deg2rad(T(p_.init_heading_sigma_deg));
  s_.P.row(2).setZero();
  s_.P.col(2).setZero();
  s_.P(2, 2) = hs * hs;
}

// The first usable magnetometer sample of a filter initialised without one (the magnetometer
// starts late, or samples more rarely than the first samples and the still window caught): the
// heading so far is arbitrary (0), so it is set from this field, tilt kept, as eq. (12)–(13) would
// have; the earth field's norm and dip come from it too unless known. The heading's variance starts
// over at init_heading_sigma_deg (one sample, a tilt that may be provisional).
template <typename T>
void Ekf21<T>::headingFromField(const SampleIn& in, std::uint32_t* flags) {
  const Mat3<T> R = s_.q_earth_body.toRotationMatrix();
  const Vec3T m_earth = R * (in.mag - s_.bias_mag);
  const T norm = m_earth.norm();
  const T horiz = std::sqrt(m_earth(0) * m_earth(0) + m_earth(1) * m_earth(1));
  if (!(horiz > T(1e-3) * norm)) return;  // a vertical field gives no heading: wait for another
  if (!s_.mag_ref_fixed || !(s_.mag_ref_earth.squaredNorm() > T(0))) {
    setMagRef(norm, std::atan2(-m_earth(2), horiz));
    s_.P.template bottomRows<2>().setZero();
    s_.P.template rightCols<2>().setZero();
    s_.P(12, 12) = s_.P(13, 13) = T(p_.mag_bias_sigma0 * p_.mag_bias_sigma0);
  }
  turnHeadingToField(m_earth);
  s_.heading_from_field = true;
  s_.mag_gate.heading_off_time = T(0);
  *flags |= kFlagReinitialised;
}

// The still stretch's mean rate against the bias as last measured at rest (the initial window, or
// an earlier rest), which may have moved since by its random walk: both the mean of the whole
// stretch (its noise shrinks as 1/n) and that of its last rest_time (it follows the start of a
// turn). A steady slow turn, inside the low-pass's allowance, is thus not taken for a new bias.
// The filter's x_g is no reference here: the zero-rate update would pull it along with the turn.
// A norm of three axes against rest_sigmas standard deviations of one.
template <typename T>
bool Ekf21<T>::restMeanHolds(const SampleIn& in, const DtCoeffs& dtc, T k2) {
  Ekf21RestDetector<T>& r = s_.rest;
  r.bias_ref_age += in.dt;
  r.mean_n += T(1);
  r.mean_gyr += (in.gyr - r.mean_gyr) / r.mean_n;
  r.recent_n = std::min(r.recent_n + T(1), dtc.rest_samples);
  r.recent_gyr += (in.gyr - r.recent_gyr) / r.recent_n;
  // Every rest_time the stretch's mean so far is set aside; the one set aside before that leaves
  // out at least the stretch's last rest_time, where a motion may have begun unnoticed.
  r.snap_time += in.dt;
  if (r.snap_time >= T(p_.rest_time)) {
    r.safe_gyr = r.snap_gyr;
    r.safe_n = r.snap_n;
    r.snap_gyr = r.mean_gyr;
    r.snap_n = r.mean_n;
    r.snap_time = T(0);
  }
  const T ref_var = r.bias_ref_var + c_.gyr_rw2 * r.bias_ref_age;
  // The recent mean is tested against the earlier rest combined with this stretch's mean up to a
  // mark at least rest_time back (independent measurements of the bias, weighted by their
  // variances): after a short initial window the stretch soon measures the bias better than the
  // window did, and the start of a motion stands out against it. The whole stretch's mean is tested
  // against the earlier rest alone, so that a stretch that is all slow turn cannot pass as its own
  // reference.
  Vec3T recent_ref = r.bias_ref;
  T recent_ref_var = ref_var;
  if (r.safe_n > T(0) && ref_var + r.gyr_var > T(0)) {
    const T safe_var = r.gyr_var / r.safe_n;
    const T w = ref_var / (ref_var + safe_var);
    recent_ref += w * (r.safe_gyr - r.bias_ref);
    recent_ref_var = ref_var * safe_var / (ref_var + safe_var);
  }
  return (r.mean_gyr - r.bias_ref).squaredNorm() <= k2 * (r.gyr_var / r.mean_n + ref_var) &&
         (r.recent_gyr - recent_ref).squaredNorm() <= k2 * (r.gyr_var / r.recent_n + recent_ref_var);
}

// A still stretch ends. If it was a rest, its mean rate up to a rest_time before its end (where a
// motion, or a turn mistaken for rest, may have begun) is the bias as measured now.
template <typename T>
void Ekf21<T>::restStretchEnds() {
  Ekf21RestDetector<T>& r = s_.rest;
  if (r.time >= T(p_.rest_time) && r.safe_n > T(0)) {
    r.bias_ref = r.safe_gyr;
    r.bias_ref_var = r.gyr_var / r.safe_n;
    r.bias_ref_age = T(0);
  }
  r.time = T(0);
  r.acc_ref = r.lp_acc;
  r.mag_ref = r.lp_mag;
  r.mean_n = r.recent_n = r.snap_n = r.safe_n = r.snap_time = T(0);
  dropRestBlocks(r);
}

// Stage 7: rest detection (beyond the paper): still for rest_time → zero-rate update
// y_g = x_g + v_g. Still means: the low-passed rate within rest_sigmas standard deviations of the
// bias (the low-passed noise of the sensor, measured in the initial still window, plus the bias's
// own uncertainty) and the stretch's mean rate within them of the bias measured at rest
// (restMeanHolds), the low-passed specific force within rest_acc_threshold of its value at the
// start of the rest, and (9D) the low-passed field within rest_sigmas standard deviations of its
// value at the start (a slow turn moves the field in the sensor frame, a rest does not). Without a
// noise estimate (no still initial window, or rest_sigmas = 0) the rate must stay below
// rest_gyr_threshold instead and neither the mean nor the field is tested.
template <typename T>
void Ekf21<T>::restUpdate(const SampleIn& in, const DtCoeffs& dtc, std::uint32_t* flags) {
  if (!p_.rest_detection) return;
  Ekf21RestDetector<T>& r = s_.rest;
  const Vec3T dw = r.lp_gyr - s_.bias_gyr;
  // Between the samples of a slower accelerometer its low-passed value so far is tested.
  bool still_now =
      (in.acc_present || r.lp_acc.squaredNorm() > T(0)) && (r.lp_acc - r.acc_ref).norm() < c_.rest_acc;
  const bool noise_known = p_.rest_sigmas > 0 && r.gyr_var >= T(0);
  if (noise_known) {
    const T k2 = T(p_.rest_sigmas * p_.rest_sigmas);
    const T lp_factor = dtc.lp_var_factor;  // variance of the low-passed white noise / raw variance
    // The bias may have moved from the window's mean by its random walk since (a model of the
    // sensor, not the filter's covariance, whose noise densities are allowances for motion).
    r.since_init += in.dt;
    const T gyr_allow = T(3) * (r.gyr_var * lp_factor + r.bias_var0 + c_.gyr_rw2 * r.since_init);
    still_now = still_now && dw.squaredNorm() <= k2 * gyr_allow;
    still_now = restMeanHolds(in, dtc, k2) && still_now;
    if (in.mag_present && r.mag_var >= T(0)) {
      // two low-passed values, three axes; the low-pass gain of a slower magnetometer is its own
      T mag_factor = lp_factor;
      if (in.elapsed_mag != in.dt) {
        const T km = in.elapsed_mag / (T(p_.rest_filter_tau) + in.elapsed_mag);
        mag_factor = km / (T(2) - km);
      }
      const T mag_allow = T(6) * r.mag_var * mag_factor;
      still_now = still_now && (r.lp_mag - r.mag_ref).squaredNorm() <= k2 * mag_allow;
    }
  } else {
    still_now = still_now && dw.norm() < c_.rest_gyr;
  }
  if (!still_now) {
    restStretchEnds();
    return;
  }
  r.time += in.dt;
  if (r.time >= T(p_.rest_time)) *flags |= kFlagStill;
  // The stretch is collected in blocks of rest_time / kRestBlocks; a block is used once the stretch
  // has stayed still for another rest_time after it, so that the start of a slow motion, which the
  // tests above see only after about rest_time, is dropped with the stretch instead of being taken
  // for the bias. Updates thus begin after 1 + 1 / kRestBlocks rest_times of stillness.
  r.block_angle += in.gyr * in.dt;
  r.block_time += in.dt;
  if (r.block_time < T(p_.rest_time) / T(kRestBlocks)) return;
  if (r.pending_time[0] > T(0)) {
    // the block's mean rate, y_g = x_g + v_g, with the variance of white noise averaged over it
    bool inflated = false;
    measurementUpdate(r.pending_angle[0] / r.pending_time[0] - s_.bias_gyr, nullptr, 0, 1,
                      c_.rest_n2 / r.pending_time[0], &inflated, flags);
    *flags |= kFlagRestUpdate;
  }
  for (int b = 0; b + 1 < kRestBlocks; ++b) {
    r.pending_angle[b] = r.pending_angle[b + 1];
    r.pending_time[b] = r.pending_time[b + 1];
  }
  r.pending_angle[kRestBlocks - 1] = r.block_angle;
  r.pending_time[kRestBlocks - 1] = r.block_time;
  r.block_angle.setZero();
  r.block_time = T(0);
}

template <typename T>
std::uint32_t Ekf21<T>::step(const Vec3T& gyr, const Vec3T* acc, const Vec3T* mag, T dt) {
  s_.samples += 1;
  std::uint32_t flags = 0;
  SampleIn in;
  if (!admit(gyr, acc, mag, dt, &in, &flags)) return finish(flags);
  if (!s_.initialised) {
    initialiseFirst(in, &flags);
    return finish(flags);
  }
  handleGap(&in, &flags);
  s_.last_dt = in.dt;
  bool saturated = false;
  if (p_.gyr_range > 0) {
    const T lim = T(p_.gyr_range) * T(kGyrRangeFraction);
    saturated = (in.gyr.array().abs() >= lim).any();
    if (saturated) flags |= kFlagGyrSaturated;
  }
  const DtCoeffs& dtc = dtCoeffs(in.dt);
  // A state from setState() is checked before use; otherwise it is the one this step left healthy.
  const bool incoming_healthy = !state_given_ || healthy(true);
  state_given_ = false;
  lowpassStillTests(in, dtc.k_rest);
  // Stage 4: time update (and, until initialisation has finished, the still-window search).
  Mat3<T> R = timeUpdate(in.long_gap ? in.gyr_integrated : in.gyr, in.dt, saturated);
  if (!s_.init_done) {
    accumulateInit(in);
    if (!s_.init_done) flags |= kFlagInitialising;
    R = s_.q_earth_body.toRotationMatrix();  // the window may have just initialised it
  }
  correctAcc(in, R, dtc, &flags);
  correctMag(in, dtc, &flags);
  if (in.mag_present && s_.init_done && p_.mag_fit_time > 0) fitMag(in, R, &flags);
  restUpdate(in, dtc, &flags);
  // Stage 8: divergence guard. A covariance that is no longer finite or has a negative variance,
  // or a non-finite state, cannot be repaired by further updates: start over from this sample.
  if (!healthy(s_.samples % 16 == 0) || !incoming_healthy) {
    restart();
    initialiseFrom(in.acc_present ? in.acc : Vec3T(T(0), T(0), c_.gravity), in.mag, in.mag_present, false,
                   Vec3T::Zero(), T(0));
    flags |= kFlagReinitialised | kFlagInitialising;
  }
  computeOutputs(in);
  s_.last_gyr = in.gyr;
  return finish(flags);
}

template <typename T>
bool Ekf21<T>::headingReacquire(const Mat3<T>& R, const Vec3T& mag_corrected_body, T dt) {
  if (!(p_.heading_reset_deg > 0) || !s_.init_done) return false;
  Ekf21MagGate<T>& gate = s_.mag_gate;
  // Horizontal direction of the hard-iron-corrected field in the earth frame, against north (0 =
  // north, positive towards east).
  const Vec3T m_earth = R * mag_corrected_body;
  const T horiz = std::sqrt(m_earth(0) * m_earth(0) + m_earth(1) * m_earth(1));
  if (!(horiz > T(0.2) * std::abs(s_.mag_ref_earth(1)))) return false;
  // |α| > heading_reset_deg, with α the angle of the field's horizontal part from north, is
  // cos α < cos(heading_reset_deg): no atan2 unless the heading is reset.
  const bool off = m_earth(1) < c_.cos_heading_reset * horiz;
  gate.heading_off_time = off ? gate.heading_off_time + dt : T(0);
  if (gate.heading_off_time < T(p_.heading_reset_time)) return false;
  turnHeadingToField(m_earth);
  // x_m has absorbed part of the heading error while it lasted: start it over too.
  s_.bias_mag.setZero();
  s_.P.template middleRows<3>(9).setZero();
  s_.P.template middleCols<3>(9).setZero();
  s_.P.template block<3, 3>(9, 9).diagonal().setConstant(T(p_.mag_bias_sigma0 * p_.mag_bias_sigma0));
  gate.heading_off_time = T(0);
  return true;
}

// Tilt re-acquisition (beyond the paper; the accelerometer's counterpart of headingReacquire):
// the low-passed earth-frame specific force is vertical up to Δv/τ for any bounded motion, so a
// tilt that stays far off it for tilt_reset_time (a wrong initial orientation, a state set from
// outside, a long saturation) is an error the gated update corrects only slowly (its gain is
// inflated away). The estimate is then rotated, about the horizontal axis, by the angle between
// the two; heading is kept, x_g goes back to its value from before, the tilt variances start over.
template <typename T>
bool Ekf21<T>::tiltReacquire(T dt) {
  if (!(p_.tilt_reset_deg > 0) || !(p_.acc_lowpass_tau > 0) || !s_.init_done) return false;
  const Vec3T& f = s_.lp_acc_earth;
  const T fn = f.norm();
  if (!(fn > T(0.5) * c_.gravity)) return false;
  const bool off = f(2) < c_.cos_tilt_reset * fn;
  if (off && s_.tilt_off_time == T(0)) s_.tilt_onset_bias_gyr = s_.bias_gyr;
  s_.tilt_off_time = off ? s_.tilt_off_time + dt : T(0);
  if (s_.tilt_off_time < T(p_.tilt_reset_time)) return false;
  // The new tilt comes from the latest specific force (low-passed with rest_filter_tau only: the
  // earth-frame low-pass lags the error it detected), rotated into the earth frame with the
  // current estimate; the rotation taking it to e_z is applied in the earth frame, q̃ ← q_c ⊗ q̃,
  // and the earth-frame low-pass restarts from it.
  const Vec3T up_earth = s_.q_earth_body * (s_.rest.lp_acc - s_.bias_acc);
  if (!(up_earth.norm() > T(0.5) * c_.gravity)) return false;
  const QuatT qc = QuatT::FromTwoVectors(up_earth, Vec3T::UnitZ());
  s_.q_earth_body = (qc * s_.q_earth_body).normalized();
  s_.lp_acc_earth = qc * up_earth;  // the low-pass starts over from this sample (its history lags)
  const T ts = deg2rad(T(p_.init_tilt_sigma_deg));
  s_.P.template topRows<2>().setZero();
  s_.P.template leftCols<2>().setZero();
  s_.P(0, 0) = s_.P(1, 1) = ts * ts;
  // While the tilt was wrong the updates pushed part of the error into x_g: back to its value
  // from before (its covariance is kept).
  s_.bias_gyr = s_.tilt_onset_bias_gyr;
  s_.tilt_off_time = T(0);
  return true;
}

template <typename T>
void Ekf21<T>::restart() {
  const std::uint64_t samples = s_.samples;
  const typename Ekf21State<T>::Counts counts = s_.counts;
  reset();
  s_.samples = samples;
  s_.counts = counts;
}

template <typename T>
std::uint32_t Ekf21<T>::finish(std::uint32_t flags) {
  s_.flags = flags;
  auto& c = s_.counts;
  c.rejected += (flags & kFlagRejected) ? 1 : 0;
  c.reinitialised += (flags & kFlagReinitialised) ? 1 : 0;
  c.still += (flags & kFlagStill) ? 1 : 0;
  c.mag_disturbed += (flags & (kFlagMagDisturbed | kFlagMagInflated)) ? 1 : 0;
  c.acc_disturbed += (flags & kFlagAccDisturbed) ? 1 : 0;
  c.gyr_saturated += (flags & kFlagGyrSaturated) ? 1 : 0;
  c.gap += (flags & kFlagGap) ? 1 : 0;
  c.not_positive_definite += (flags & kFlagUpdateSkipped) ? 1 : 0;
  return flags;
}

template <typename T>
Ekf21Diagnostics<T> Ekf21<T>::diagnostics() const {
  Ekf21Diagnostics<T> d;
  const std::uint32_t f = s_.flags;
  d.flags = f;
  d.initialising = (f & kFlagInitialising) != 0;
  d.still = (f & kFlagStill) != 0;
  d.mag_disturbed = (f & (kFlagMagDisturbed | kFlagMagInflated)) != 0;
  d.acc_disturbed = (f & kFlagAccDisturbed) != 0;
  d.rejected = (f & kFlagRejected) != 0;
  d.reinitialised = (f & kFlagReinitialised) != 0;
  d.gyr_saturated = (f & kFlagGyrSaturated) != 0;
  d.gap = (f & kFlagGap) != 0;
  d.nis_acc = s_.nis_acc;
  d.nis_mag = s_.nis_mag;
  d.samples = s_.samples;
  d.rejected_samples = s_.counts.rejected;
  d.reinitialisations = s_.counts.reinitialised;
  d.still_samples = s_.counts.still;
  d.mag_disturbed_samples = s_.counts.mag_disturbed;
  d.acc_disturbed_samples = s_.counts.acc_disturbed;
  d.gyr_saturated_samples = s_.counts.gyr_saturated;
  d.gap_samples = s_.counts.gap;
  d.skipped_updates = s_.counts.not_positive_definite;
  return d;
}

template <typename T>
bool Ekf21<T>::healthy(bool full) const {
  // One vectorised sum: it is non-finite iff any term is (an overflow of finite terms to Inf
  // would also be a diverged state). Every sample checks the state and the variances; the whole
  // covariance every 16th sample (and for a state given by setState()): a non-finite covariance
  // entry reaches the diagonal within two samples anyway (the time update mixes the x_g rows into
  // η, and every measurement update adds W(i,:)² to each variance), so the bound on detection is
  // 16 samples, and the cost is a 14-term instead of a 196-term sum per sample.
  T sum = s_.q_earth_body.coeffs().sum() + s_.bias_gyr.sum() + s_.bias_acc.sum() + s_.bias_mag.sum() +
          s_.mag_ref_earth.sum();
  T var_min = s_.P(0, 0);
  for (int i = 0; i < 14; ++i) {
    sum += s_.P(i, i);
    var_min = std::min(var_min, s_.P(i, i));
  }
  if (full) sum += s_.P.sum();
  return std::isfinite(sum) && var_min >= T(0);  // a NaN variance makes the sum NaN
}

template <typename T>
std::uint32_t Ekf21<T>::update(const Vec3T& gyr, const Vec3T& acc, const Vec3T& mag, T dt) {
  return step(gyr, &acc, &mag, dt);
}

template <typename T>
std::uint32_t Ekf21<T>::update(const Vec3T& gyr, const Vec3T& acc, T dt) {
  return step(gyr, &acc, nullptr, dt);
}

template <typename T>
std::uint32_t Ekf21<T>::update(const Vec3T& gyr, const Vec3T* acc, const Vec3T* mag, T dt) {
  return step(gyr, acc, mag, dt);
}

template <typename T>
void Ekf21<T>::updateBatch(const Ekf21BatchInput<T>& in, const Ekf21BatchOutput<T>& out) {
  if (in.gyr_body.size() % 3 != 0) throw std::invalid_argument("Ekf21::updateBatch: gyr size not 3N");
  const std::size_t n = in.gyr_body.size() / 3;
  auto check = [n](std::size_t got, std::size_t per, const char* what, bool optional) {
    if ((optional && got == 0) || got == per * n) return;
    std::string msg = "Ekf21::updateBatch: ";
    msg.append(what).append(" has ").append(std::to_string(got)).append(" values, expected ");
    msg.append(std::to_string(per * n));
    throw std::invalid_argument(msg);
  };
  check(in.acc_body.size(), 3, "acc_body", false);
  check(in.mag_body.size(), 3, "mag_body", true);
  check(in.t.size(), 1, "t", true);
  check(in.acc_present.size(), 1, "acc_present", true);
  check(in.mag_present.size(), 1, "mag_present", true);
  check(out.quat.size(), 4, "quat", true);
  check(out.euler_deg.size(), 3, "euler_deg", true);
  check(out.rate_body.size(), 3, "rate_body", true);
  check(out.lin_acc_body.size(), 3, "lin_acc_body", true);
  check(out.field_body.size(), 3, "field_body", true);
  check(out.bias_gyr.size(), 3, "bias_gyr", true);
  check(out.bias_acc.size(), 3, "bias_acc", true);
  check(out.bias_mag.size(), 3, "bias_mag", true);
  check(out.flags.size(), 1, "flags", true);
  if (in.t.empty() && !(in.dt > T(0))) throw std::invalid_argument("Ekf21::updateBatch: need t or dt > 0");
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
    const bool acc_here = in.acc_present.empty() || in.acc_present[i] != 0;
    std::uint32_t f;
    if (has_mag) {
      const Vec3T m(in.mag_body[3 * i], in.mag_body[3 * i + 1], in.mag_body[3 * i + 2]);
      const bool mag_here = in.mag_present.empty() || in.mag_present[i] != 0;
      f = step(g, acc_here ? &a : nullptr, mag_here ? &m : nullptr, dt);
    } else {
      f = step(g, acc_here ? &a : nullptr, nullptr, dt);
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
    put3(out.rate_body, i, s_.rate_body);
    put3(out.lin_acc_body, i, s_.lin_acc_body);
    put3(out.field_body, i, s_.field_body);
    put3(out.bias_gyr, i, s_.bias_gyr);
    put3(out.bias_acc, i, s_.bias_acc);
    put3(out.bias_mag, i, s_.bias_mag);
    if (!out.flags.empty()) out.flags[i] = f;
  }
}

template <typename T>
typename Ekf21<T>::QuatT Ekf21<T>::quaternion() const {
  // Latency compensation (Params::gyr_latency, docs/ekf21.md): a gyroscope whose samples lag by τ
  // leaves the integrated orientation behind by about exp(ω τ) (∫ω(t − τ) dt = ∫ω dt − τ Δω); the
  // output is predicted that far ahead along the current unbiased rate. The state is not touched.
  QuatT q = s_.q_earth_body;
  if (p_.gyr_latency > 0.0) q = (q * expQuat<T>(s_.rate_body * T(p_.gyr_latency))).normalized();
  if (p_.frame == Frame::NED) q = enuToNed(q);
  return canonical(q);
}

template <typename T>
typename Ekf21<T>::Vec3T Ekf21<T>::eulerRad() const {
  return quatToEuler(quaternion());
}

template <typename T>
Mat3<T> Ekf21<T>::rotationMatrix() const {
  return quaternion().toRotationMatrix();
}

template <typename T>
typename Ekf21<T>::Vec21 Ekf21<T>::state21() const {
  Vec21 x;
  x.template segment<3>(0).setZero();  // η after relinearisation, eq. (27)
  x.template segment<3>(3) = s_.rate_body;
  x.template segment<3>(6) = s_.bias_gyr;
  x.template segment<3>(9) = s_.lin_acc_body;
  x.template segment<3>(12) = s_.bias_acc;
  x.template segment<3>(15) = s_.field_body;
  x.template segment<3>(18) = s_.bias_mag;
  return x;
}

// The reported covariance. The filter's noise densities are tuned well above the sensor's own (they
// stand in for linear acceleration and field distortion), so P describes a worse sensor than the one
// at hand. For one orientation channel observed by one sensor (a random walk of process density q,
// observed with white noise of density r), the Kalman-Bucy gain is k = √(q_f / r_f) for the assumed
// densities q_f, r_f, the filter's variance √(q_f r_f), and the variance of its actual error under
// the true densities q_t, r_t is (q_t + k² r_t) / (2k) = √(q_f r_f) · (q_t/q_f + r_t/r_f) / 2.
// The rows and columns of η are scaled by that ratio per channel: tilt (accelerometer) and heading
// (magnetometer; the gyroscope alone in 6D). q_t is the gyroscope's noise measured in the still
// window; r_t is the white-equivalent density of the innovation, from its running mean square over
// the channel's correction time constant 1/k (the accelerometer innovation is low-passed with time
// constant τ; its density at low frequencies is its variance times 2τ + dt).
template <typename T>
void Ekf21<T>::monitorAcc(T east, T north, T gain) {
  const T e2 = T(0.5) * (east * east + north * north);
  T& ms = s_.noise.acc_ms;
  ms = ms < T(0) ? e2 : ms + gain * (e2 - ms);
}

template <typename T>
void Ekf21<T>::monitorMag(T east, T north, T dt) {
  const Vec3T& mr = s_.mag_ref_earth;
  const T mh2 = mr(0) * mr(0) + mr(1) * mr(1);
  if (!(dt > T(0)) || !(mh2 > T(0))) return;
  const T across = east * mr(1) - north * mr(0);  // along east of the reference, times |m_h|
  const T a2 = across * across / mh2;
  const T dt_mh = dt * std::sqrt(mh2);  // gain dt / (1/k + dt), 1/k = mag_ms_tc_num / |m_h|
  T& ms = s_.noise.mag_ms;
  ms = ms < T(0) ? a2 : ms + dt_mh / (c_.mag_ms_tc_num + dt_mh) * (a2 - ms);
}

template <typename T>
typename Ekf21<T>::MatP Ekf21<T>::reportedCovariance() const {
  MatP P = s_.P;
  if (!s_.initialised || !(p_.gyr_noise > 0)) return P;
  const T period = s_.rest.dt_mean > T(0) ? s_.rest.dt_mean : s_.last_dt;
  const T a = s_.rest.gyr_var >= T(0) && period > T(0) ? s_.rest.gyr_var * period / c_.gyr_n2 : T(1);
  const T acc_period = s_.acc_period > T(0) ? s_.acc_period : period;
  const T tau = p_.acc_lowpass_tau > 0 ? T(p_.acc_lowpass_tau) : T(0);
  const T b_acc = s_.noise.acc_ms >= T(0) && c_.acc_n2 > T(0)
                      ? s_.noise.acc_ms * (T(2) * tau + acc_period) / c_.acc_n2
                      : T(1);
  const T mag_period = s_.mag_period > T(0) ? s_.mag_period : period;
  const T s_tilt = T(0.5) * (a + b_acc);
  const T s_heading = s_.noise.mag_ms >= T(0) && c_.mag_n2 > T(0)
                          ? T(0.5) * (a + s_.noise.mag_ms * mag_period / c_.mag_n2)
                          : a;  // heading unobserved: the gyroscope's random walk alone
  const Vec3T d(std::sqrt(s_tilt), std::sqrt(s_tilt), std::sqrt(s_heading));
  for (int i = 0; i < 3; ++i) {
    P.row(i) *= d(i);
    P.col(i) *= d(i);
  }
  return P;
}

// ω, a, m are functions of the sample and of [η, x_g, x_a, x_m] (eq. (21), (23), (25)):
// Σ₂₁ = J P Jᵀ + D, with D the sample's own noise on the ω, a, m rows.
template <typename T>
typename Ekf21<T>::Mat21 Ekf21<T>::covariance21() const {
  Eigen::Matrix<T, 21, 14> J = Eigen::Matrix<T, 21, 14>::Zero();
  const Mat3<T> I = Mat3<T>::Identity();
  const Mat3<T> R = s_.q_earth_body.toRotationMatrix();
  J.template block<3, 3>(0, 0) = I;
  J.template block<3, 3>(3, 3) = -I;
  J.template block<3, 3>(6, 3) = I;
  J.template block<3, 3>(9, 0) = -R.transpose() * skew(Vec3T(T(0), T(0), c_.gravity));
  J.template block<3, 3>(9, 6) = -I;
  J.template block<3, 3>(12, 6) = I;
  J.template block<3, 3>(15, 9) = -I / c_.gamma_scale;
  J.template block<3, 3>(18, 9) = I;
  Mat21 S = J * reportedCovariance() * J.transpose();
  if (s_.last_dt > T(0)) {
    for (int i = 0; i < 3; ++i) {
      S(3 + i, 3 + i) += c_.gyr_n2 / s_.last_dt;
      S(9 + i, 9 + i) += c_.acc_n2 / s_.last_dt;
      S(15 + i, 15 + i) += c_.mag_n2 / s_.last_dt / (c_.gamma_scale * c_.gamma_scale);
    }
  }
  return S;
}

template class Ekf21<double>;
template class Ekf21<float>;

}  // namespace orient
