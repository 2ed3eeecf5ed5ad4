// orient — Mahony explicit complementary filter, written from the published equations (see mahony.hpp).
#include "orient/mahony.hpp"

#include <cmath>

#include "baseline_detail.hpp"

namespace orient {

using detail::usable;

template <typename T>
Mahony<T>::Mahony(const MahonyParams& params) : params_(params) {}

template <typename T>
void Mahony<T>::setQuaternion(const Quat<T>& q_earth_body) {
  q_ = q_earth_body.normalized();
  initialised_ = true;
}

template <typename T>
void Mahony<T>::reset() {
  q_ = Quat<T>::Identity();
  bias_.setZero();
  initialised_ = false;
}

template <typename T>
void Mahony<T>::update(const Vec3<T>& gyr_body, const Vec3<T>& acc_body, const Vec3<T>& mag_body, T dt) {
  if (detail::initialiseByTriad(acc_body, mag_body, &q_, &initialised_)) return;
  step(gyr_body, acc_body, &mag_body, dt);
}

template <typename T>
void Mahony<T>::update(const Vec3<T>& gyr_body, const Vec3<T>& acc_body, T dt) {
  if (detail::initialiseByTriad(acc_body, Vec3<T>::Zero().eval(), &q_, &initialised_)) return;
  step(gyr_body, acc_body, nullptr, dt);
}

template <typename T>
void Mahony<T>::step(const Vec3<T>& gyr_body, const Vec3<T>& acc_body, const Vec3<T>* mag_body, T dt) {
  if (!gyr_body.allFinite() || !std::isfinite(dt) || !(dt > T(0))) return;
  const Mat3<T> R = q_.toRotationMatrix();
  // Estimated earth "up" in the sensor frame: R̂ᵀ e_z, the third row of R̂.
  const Vec3<T> up_est = R.row(2).transpose();

  // Innovation ω_mes = Σ k_i v_i × v̂_i (Mahony et al. 2008, explicit complementary filter), with measured v_i
  // and predicted v̂_i = R̂ᵀ v0_i, weights k_i = 1.
  Vec3<T> w_mes = Vec3<T>::Zero();
  if (usable(acc_body)) {
    w_mes += acc_body.normalized().cross(up_est);
  }
  if (mag_body != nullptr && usable(*mag_body)) {
    // Horizontal direction of the field only: h = R̂ m̂ in the earth frame; the reference is north at
    // the same dip (as in Madgwick's compensation), and of the earth-frame cross product h × b only
    // the vertical component, ĥ_x (for unit horizontal parts), is kept, so the magnetometer acts on
    // the heading alone.
    const Vec3<T> h = R * mag_body->normalized();
    const T hn = std::hypot(h.x(), h.y());
    if (hn > T(1e-6)) {
      w_mes += (h.x() / hn) * up_est;
    }
  }

  if (params_.ki > 0.0) {
    bias_ -= T(params_.ki) * w_mes * dt;
  }
  const Vec3<T> omega = gyr_body - bias_ + T(params_.kp) * w_mes;
  const Quat<T> qn = q_ * expQuat<T>(omega * dt);
  if (qn.coeffs().allFinite()) q_ = qn.normalized();
}

template class Mahony<float>;
template class Mahony<double>;

}  // namespace orient
