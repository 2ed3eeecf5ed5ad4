// orient — Madgwick gradient-descent AHRS, written from the published equations (see madgwick.hpp).
#include "orient/madgwick.hpp"

#include <cmath>
#include <limits>

#include "baseline_detail.hpp"

namespace orient {

namespace {

/// Jacobian (3×4, w.r.t. [w x y z]) of h(q) = R(q)ᵀ d, the earth vector d seen in the sensor frame.
/// With q = (w, v): h = (w² − v·v) d + 2 (v·d) v − 2 w (v × d), hence
///   ∂h/∂w = 2 (w d + d × v),   ∂h/∂v = 2 ((v·d) I + v dᵀ − d vᵀ + w [d×]).
/// This is the general form of the Jacobians J_g / J_b of Madgwick's report;
/// it is homogeneous in q, so it also holds off the unit sphere.
template <typename T>
Eigen::Matrix<T, 3, 4> jacobianBodyVector(const Quat<T>& q, const Vec3<T>& d) {
  const T w = q.w();
  const Vec3<T> v = q.vec();
  Eigen::Matrix<T, 3, 4> J;
  J.col(0) = T(2) * (w * d + d.cross(v));
  J.template rightCols<3>() =
      T(2) * (v.dot(d) * Mat3<T>::Identity() + v * d.transpose() - d * v.transpose() + w * skew(d));
  return J;
}

}  // namespace

using detail::usable;

template <typename T>
Madgwick<T>::Madgwick(const MadgwickParams& params) : params_(params) {}

template <typename T>
void Madgwick<T>::setQuaternion(const Quat<T>& q_earth_body) {
  q_ = q_earth_body.normalized();
  initialised_ = true;
}

template <typename T>
void Madgwick<T>::reset() {
  q_ = Quat<T>::Identity();
  initialised_ = false;
}

template <typename T>
void Madgwick<T>::update(const Vec3<T>& gyr_body, const Vec3<T>& acc_body, const Vec3<T>& mag_body, T dt) {
  if (detail::initialiseByTriad(acc_body, mag_body, &q_, &initialised_)) return;
  step(gyr_body, acc_body, &mag_body, dt);
}

template <typename T>
void Madgwick<T>::update(const Vec3<T>& gyr_body, const Vec3<T>& acc_body, T dt) {
  if (detail::initialiseByTriad(acc_body, Vec3<T>::Zero().eval(), &q_, &initialised_)) return;
  step(gyr_body, acc_body, nullptr, dt);
}

template <typename T>
void Madgwick<T>::step(const Vec3<T>& gyr_body, const Vec3<T>& acc_body, const Vec3<T>* mag_body, T dt) {
  if (!gyr_body.allFinite() || !std::isfinite(dt) || !(dt > T(0))) return;
  const Quat<T> q = q_;
  const Vec4<T> qv = toWxyz(q);

  // Rate of change from the gyroscope: q̇_ω = ½ q ⊗ (0, ω_body).
  const Quat<T> omega(T(0), gyr_body.x(), gyr_body.y(), gyr_body.z());
  Vec4<T> qdot = T(0.5) * toWxyz(Quat<T>(q * omega));

  // Gradient of f = Σ ½ |R(q)ᵀ d − s|² (Madgwick's objective function).
  const Mat3<T> R = q.toRotationMatrix();
  Vec4<T> grad = Vec4<T>::Zero();
  if (usable(acc_body)) {
    // Specific force of a still sensor points up: reference +z_earth (ENU).
    const Vec3<T> d_acc = Vec3<T>::UnitZ();
    const Vec3<T> f = R.transpose() * d_acc - acc_body.normalized();
    grad += jacobianBodyVector(q, d_acc).transpose() * f;
  }
  if (mag_body != nullptr && usable(*mag_body)) {
    // Magnetic distortion compensation (Madgwick's report), adapted to ENU: rotate the measured
    // field into the earth frame, h = R(q) m, and use as reference the vector with the same vertical
    // component and the same horizontal magnitude but pointing north: d = (0, √(h_x² + h_y²), h_z).
    // Madgwick's b = (b_x, 0, b_z) has the horizontal part on x because his x axis is north; ours
    // is on y.
    //
    // Factor 2: the widely copied C implementation computes a variable named "_2bx" as
    // √(h_x² + h_y²) — which is b_x itself, not 2·b_x — and then uses it as if it were 2·b_x in the
    // objective function (likewise "_2bz" = h_z). Its predicted field thus has half the length of the
    // normalised measurement: the objective no longer vanishes at the true orientation, the
    // magnetometer's gradient on the unit sphere is halved (its weight relative to the accelerometer
    // drops to ½) and a spurious radial gradient component shrinks the normalised step. Here d keeps
    // its correct length (|d| = |m̂| = 1) and enters through the generic residual R(q)ᵀ d − m̂ (no
    // hand-expanded "2b" coefficients), so both sensors have weight 1 and f = 0 at the truth.
    const Vec3<T> m = mag_body->normalized();
    const Vec3<T> h = R * m;
    const Vec3<T> d_mag(T(0), std::hypot(h.x(), h.y()), h.z());
    const Vec3<T> f = R.transpose() * d_mag - m;
    grad += jacobianBodyVector(q, d_mag).transpose() * f;
  }
  // Only the component tangent to the unit sphere rotates q; the radial component (along q) would just
  // change its norm, which the normalisation below undoes, and it depends on how f is written (the
  // published component formulas and R(q)ᵀd agree on the sphere only). Removing it makes β the exact
  // size of the normalised corrective step.
  grad -= qv * qv.dot(grad);
  const T gn = grad.norm();
  if (gn > std::numeric_limits<T>::epsilon()) {
    qdot -= T(params_.beta) * grad / gn;
  }

  const Vec4<T> qn = qv + qdot * dt;
  const T n = qn.norm();
  if (std::isfinite(n) && n > T(0)) q_ = fromWxyz<T>(qn / n);
}

template class Madgwick<float>;
template class Madgwick<double>;

}  // namespace orient
