// orient — rotation algebra (paper §3.4–3.5 and Appendix A) on top of Eigen.
//
// Conventions, stated once:
//  * Quaternions are Hamilton, stored and printed [w x y z]. Eigen::Quaternion stores (x, y, z, w)
//    internally; use toWxyz()/fromWxyz() at every boundary that exchanges 4-vectors.
//  * An orientation q_eb is sensor(body)-to-earth: v_earth = q_eb ⊗ v_body ⊗ q_eb* = R(q_eb) v_body.
//  * Orientation deviations are rotation vectors η in the EARTH frame, left-multiplied as in eq. (3):
//    q = exp_q(η/2) ⊗ q̃   (note: expQuat below takes the full rotation vector, i.e. expQuat(η)
//    equals the paper's exp_q(η/2)).
//  * Euler angles are intrinsic ZYX (yaw ψ, pitch θ, roll φ): R = Rz(ψ) Ry(θ) Rx(φ), eq. (A4)/(A7).
//    In ENU, yaw = 0 when the sensor's x axis points east and its y axis north (a level sensor whose
//    "forward" y axis faces north reads roll = pitch = yaw = 0), positive counter-clockwise seen from
//    above. In NED, yaw = 0 when x points north, positive clockwise from above.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "orient/export.hpp"

// Layouts of the public classes (orient/export.hpp): liborient's static alignment, or an error.
#if EIGEN_MAX_STATIC_ALIGN_BYTES != ORIENT_EIGEN_STATIC_ALIGN
#error \
    "EIGEN_MAX_STATIC_ALIGN_BYTES differs from liborient's (16): link orient::orient with CMake or compile with -DEIGEN_MAX_STATIC_ALIGN_BYTES=16"
#endif

namespace orient {

template <typename T>
using Vec3 = Eigen::Matrix<T, 3, 1>;
template <typename T>
using Vec4 = Eigen::Matrix<T, 4, 1>;
template <typename T>
using Mat3 = Eigen::Matrix<T, 3, 3>;
template <typename T>
using Mat4 = Eigen::Matrix<T, 4, 4>;
template <typename T>
using Quat = Eigen::Quaternion<T>;

/// Earth frame of the orientation output.
enum class Frame { ENU, NED };

template <typename T>
constexpr T deg2rad(T d) {
  return d * std::numbers::pi_v<T> / T(180);
}
template <typename T>
constexpr T rad2deg(T r) {
  return r * T(180) / std::numbers::pi_v<T>;
}

/// [w x y z] 4-vector of a quaternion.
template <typename T>
Vec4<T> toWxyz(const Quat<T>& q) {
  return Vec4<T>(q.w(), q.x(), q.y(), q.z());
}
/// Quaternion from a [w x y z] 4-vector (not normalised).
template <typename T>
Quat<T> fromWxyz(const Vec4<T>& v) {
  return Quat<T>(v(0), v(1), v(2), v(3));
}

/// Cross-product matrix, eq. (A3): skew(u) v = u × v.
template <typename T>
Mat3<T> skew(const Vec3<T>& u) {
  Mat3<T> m;
  m << T(0), -u(2), u(1), u(2), T(0), -u(0), -u(1), u(0), T(0);
  return m;
}

/// Left product matrix, eq. (A2): p ⊗ q = quatLeft(p) · q, on [w x y z] vectors.
template <typename T>
Mat4<T> quatLeft(const Quat<T>& p) {
  Mat4<T> m;
  const Vec3<T> v = p.vec();
  m(0, 0) = p.w();
  m.template block<1, 3>(0, 1) = -v.transpose();
  m.template block<3, 1>(1, 0) = v;
  m.template block<3, 3>(1, 1) = p.w() * Mat3<T>::Identity() + skew(v);
  return m;
}

/// Right product matrix, eq. (A2): p ⊗ q = quatRight(q) · p, on [w x y z] vectors.
template <typename T>
Mat4<T> quatRight(const Quat<T>& q) {
  Mat4<T> m;
  const Vec3<T> v = q.vec();
  m(0, 0) = q.w();
  m.template block<1, 3>(0, 1) = -v.transpose();
  m.template block<3, 1>(1, 0) = v;
  m.template block<3, 3>(1, 1) = q.w() * Mat3<T>::Identity() - skew(v);
  return m;
}

/// Unit quaternion of the rotation vector `rv` (angle |rv| about rv/|rv|), eq. (A6).
/// expQuat(rv) equals the paper's exp_q(rv/2). Taylor branch for small angles.
template <typename T>
Quat<T> expQuat(const Vec3<T>& rv) {
  const T th2 = rv.squaredNorm();
  T c, s;  // cos(th/2), sin(th/2)/th
  if (th2 < T(0.0025)) {
    // |rv| < 0.05 rad (a filter's per-sample rotations and corrections): Taylor to θ⁶, first
    // omitted terms θ⁸/10321920 and θ⁸/185794560 (< 4e-18 at 0.05 rad) — no sin/cos, no sqrt.
    // Horner form with the reciprocals folded at compile time (a division by 384 is a real
    // division: the compiler may not replace it by a product with an inexact reciprocal).
    c = T(1) + th2 * (T(-1.0 / 8) + th2 * (T(1.0 / 384) + th2 * T(-1.0 / 46080)));
    s = T(0.5) + th2 * (T(-1.0 / 48) + th2 * (T(1.0 / 3840) + th2 * T(-1.0 / 645120)));
  } else {
    const T th = std::sqrt(th2);
    c = std::cos(th / T(2));
    s = std::sin(th / T(2)) / th;
  }
  return Quat<T>(c, s * rv(0), s * rv(1), s * rv(2));
}

/// Rotation vector of a unit quaternion (inverse of expQuat), angle in [0, π].
/// q and −q give the same result. Exact branch near identity, stable near π.
template <typename T>
Vec3<T> logQuat(const Quat<T>& qin) {
  Quat<T> q = qin;
  if (q.w() < T(0)) q.coeffs() = -q.coeffs();
  const Vec3<T> v = q.vec();
  const T vn = v.norm();
  if (vn < T(1e-6) * std::max(T(1), q.w())) {
    // th = 2 atan2(vn, w) ≈ 2 vn / w (1 - vn²/(3w²)) ; factor = th / vn
    const T w = q.w();
    return v * (T(2) / w) * (T(1) - (vn * vn) / (T(3) * w * w));
  }
  const T th = T(2) * std::atan2(vn, q.w());
  return v * (th / vn);
}

/// Rotation matrix of a rotation vector: exp([rv×]), Rodrigues' formula eq. (A6).
template <typename T>
Mat3<T> expRot(const Vec3<T>& rv) {
  const T th2 = rv.squaredNorm();
  const T th = std::sqrt(th2);
  T a, b;  // sin(th)/th, (1-cos th)/th²
  if (th < T(1e-4)) {
    a = T(1) - th2 / T(6) + th2 * th2 / T(120);
    b = T(0.5) - th2 / T(24) + th2 * th2 / T(720);
  } else {
    a = std::sin(th) / th;
    b = (T(1) - std::cos(th)) / th2;
  }
  const Mat3<T> K = skew(rv);
  return Mat3<T>::Identity() + a * K + b * K * K;
}

/// I − a [φ×] + b [φ×]² for given coefficients (θ² = |φ|²), written out with [φ×]² = φ φᵀ − θ² I:
/// (1 − b θ²) I − a [φ×] + b φ φᵀ. rightJacobian() below, and callers that already have a and b.
template <typename T>
Mat3<T> rightJacobianFrom(const Vec3<T>& phi, T th2, T a, T b) {
  const T x = phi(0), y = phi(1), z = phi(2);
  const T d = T(1) - b * th2;
  Mat3<T> J;
  J << d + b * x * x, a * z + b * x * y, -a * y + b * x * z,  //
      -a * z + b * x * y, d + b * y * y, a * x + b * y * z,   //
      a * y + b * x * z, -a * x + b * y * z, d + b * z * z;
  return J;
}

/// Right Jacobian of SO(3): exp(φ + δ) ≈ exp(φ) exp(J_r(φ) δ) for small δ (rotation vectors),
/// J_r(φ) = I − (1 − cos θ)/θ² [φ×] + (θ − sin θ)/θ³ [φ×]², with a Taylor branch near zero.
template <typename T>
Mat3<T> rightJacobian(const Vec3<T>& phi) {
  const T th2 = phi.squaredNorm();
  T a, b;  // (1 - cos th)/th², (th - sin th)/th³
  if (th2 < T(0.0025)) {
    // |φ| < 0.05 rad (as in expQuat): Taylor to θ⁶, first omitted terms θ⁸/3628800 and
    // θ⁸/39916800 (< 1.1e-17 at 0.05 rad); no sin/cos, no sqrt, no cancellation in θ − sin θ.
    // Horner form, reciprocals folded at compile time (as in expQuat).
    a = T(0.5) + th2 * (T(-1.0 / 24) + th2 * (T(1.0 / 720) + th2 * T(-1.0 / 40320)));
    b = T(1.0 / 6) + th2 * (T(-1.0 / 120) + th2 * (T(1.0 / 5040) + th2 * T(-1.0 / 362880)));
  } else {
    const T th = std::sqrt(th2);
    a = (T(1) - std::cos(th)) / th2;
    b = (th - std::sin(th)) / (th2 * th);
  }
  return rightJacobianFrom(phi, th2, a, b);
}

/// Rotation vector of a rotation matrix (via the quaternion, eq. (A5) done stably by Eigen).
template <typename T>
Vec3<T> logRot(const Mat3<T>& R) {
  return logQuat(Quat<T>(R).normalized());
}

/// Roll, pitch, yaw (rad) of an orientation, intrinsic ZYX: R = Rz(yaw) Ry(pitch) Rx(roll), eq. (A7).
/// At gimbal lock (|pitch| = 90°), roll is set to 0 and the whole rotation about the vertical goes
/// into yaw, so that eulerToQuat(quatToEuler(q)) reproduces q.
template <typename T>
Vec3<T> quatToEuler(const Quat<T>& qin) {
  const Quat<T> q = qin.normalized();
  const T w = q.w(), x = q.x(), y = q.y(), z = q.z();
  // sin(pitch) = -R(2,0) = 2(wy - xz)
  T sp = T(2) * (w * y - x * z);
  sp = std::clamp(sp, T(-1), T(1));
  const T eps = std::is_same_v<T, float> ? T(1e-6) : T(1e-12);
  if (std::abs(sp) > T(1) - eps) {
    const T pitch = std::copysign(std::numbers::pi_v<T> / T(2), sp);
    // R = Rz(ψ)Ry(±90°)Rx(φ) depends only on ψ ∓ φ; with φ = 0, R(0,1) = -sin ψ and R(1,1) = cos ψ.
    const Mat3<T> R = q.toRotationMatrix();
    return Vec3<T>(T(0), pitch, std::atan2(-R(0, 1), R(1, 1)));
  }
  const T roll = std::atan2(T(2) * (w * x + y * z), T(1) - T(2) * (x * x + y * y));
  const T pitch = std::asin(sp);
  const T yaw = std::atan2(T(2) * (w * z + x * y), T(1) - T(2) * (y * y + z * z));
  return Vec3<T>(roll, pitch, yaw);
}

/// Orientation from roll, pitch, yaw (rad), intrinsic ZYX (eq. A4).
template <typename T>
Quat<T> eulerToQuat(T roll, T pitch, T yaw) {
  using AA = Eigen::AngleAxis<T>;
  return Quat<T>(AA(yaw, Vec3<T>::UnitZ()) * AA(pitch, Vec3<T>::UnitY()) * AA(roll, Vec3<T>::UnitX()));
}
template <typename T>
Quat<T> eulerToQuat(const Vec3<T>& rpy) {
  return eulerToQuat(rpy(0), rpy(1), rpy(2));
}

/// Rotation taking ENU coordinates to NED coordinates (x_ned = y_enu, y_ned = x_enu, z_ned = -z_enu).
/// It is its own inverse.
template <typename T>
Quat<T> quatNedFromEnu() {
  const T h = std::sqrt(T(0.5));
  return Quat<T>(T(0), h, h, T(0));
}

/// Re-express a sensor-to-ENU orientation as sensor-to-NED (and back: the map is an involution).
template <typename T>
Quat<T> enuToNed(const Quat<T>& q_enu_b) {
  return quatNedFromEnu<T>() * q_enu_b;
}
template <typename T>
Quat<T> nedToEnu(const Quat<T>& q_ned_b) {
  return quatNedFromEnu<T>() * q_ned_b;
}
/// Vector conversion ENU <-> NED (same involution).
template <typename T>
Vec3<T> enuToNed(const Vec3<T>& v) {
  return Vec3<T>(v(1), v(0), -v(2));
}

/// Quaternion with w >= 0 (the same rotation), for printing and comparison.
template <typename T>
Quat<T> canonical(const Quat<T>& q) {
  return q.w() < T(0) ? Quat<T>(-q.w(), -q.x(), -q.y(), -q.z()) : q;
}

/// Angle (rad, in [0, π]) of the rotation between two orientations.
template <typename T>
T angleBetween(const Quat<T>& a, const Quat<T>& b) {
  return T(2) * std::acos(std::min(T(1), std::abs(a.normalized().dot(b.normalized()))));
}

}  // namespace orient
