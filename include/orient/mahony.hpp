// orient — Mahony's explicit complementary filter with gyroscope-bias estimation (R. Mahony, T. Hamel,
// J.-M. Pflimlin, "Nonlinear complementary filters on the special orthogonal group", IEEE TAC 53(5),
// 2008), written from the published equations as a classical baseline.
//
// Conventions (see rotation.hpp): state q_earth_body is sensor-to-earth in ENU (x east, y north, z up);
// the accelerometer's reference is +z_earth (a still sensor measures about (0, 0, +9.81) m/s² when level);
// gyroscope rad/s, accelerometer m/s², magnetometer µT (both vector measurements are normalised
// internally), time step s.
#pragma once

#include "orient/export.hpp"
#include "orient/init.hpp"  // accMagQuat: the TRIAD initialisation
#include "orient/rotation.hpp"

namespace orient {

/// Tuning of the Mahony filter.
///
/// The innovation ω_mes (see Mahony) is a sum of cross products of unit vectors, i.e. dimensionless
/// (the sine of the direction error), so kp is a rate per unit error [rad/s] and ki its integral gain
/// [rad/s² per unit error]. Per axis the loop behaves like s² + kp·s + ki, so a bias is learnt with a
/// time constant of roughly kp/ki (for ki ≪ kp²/4).
/// The BROAD benchmark paper (Laidig et al. 2021) reports kp = 0.74, ki = 0.0012 as tuned for its
/// recordings; the defaults here are kp = 0.5 and no bias estimation (ki = 0).
struct ORIENT_API MahonyParams {
  double kp = 0.5;  ///< proportional gain [rad/s per unit error]
  double ki = 0.0;  ///< integral (gyroscope-bias) gain [rad/s² per unit error]; 0 disables bias learning
};

/// Mahony explicit complementary filter (6D: gyro + acc, 9D: gyro + acc + mag).
///
/// Per sample, with R̂ = R(q) and unit measurements a (acc) and m (mag) in the sensor frame:
///   ω_mes = a × (R̂ᵀ e_z) + ω_mag,
///   b̂ ← b̂ − ki · ω_mes · dt,
///   q ← q ⊗ exp((ω − b̂ + kp · ω_mes) · dt)  (exact for the sample's constant corrected rate).
/// Magnetometer (9D): only the field's horizontal direction is used. With h = R̂ m the measured field
/// in the earth frame, the earth-frame innovation is the vertical component of ĥ_horiz × north, i.e.
/// ω_mag = (h_x / √(h_x² + h_y²)) · R̂ᵀ e_z. It is a rotation about the estimated vertical only, so a
/// disturbed or dipping field never tilts the estimate (this is the reference-from-measurement idea of
/// Madgwick's distortion compensation, with the remaining non-vertical part of m × R̂ᵀb removed).
///
/// The first sample initialises q by TRIAD (accMagQuat() in init.hpp) unless setQuaternion() was
/// called before. Zero or non-finite acc / mag samples contribute no innovation; a non-finite gyroscope
/// sample or dt, or dt <= 0, leaves the state unchanged. update() allocates nothing.
/// As published, the innovation is evaluated at the previous estimate with the new sample's
/// measurements, so on a rotating sensor the estimate can lead the truth by up to one sample (|ω|·dt).
/// @tparam T float or double (explicitly instantiated in the library).
template <typename T>
class ORIENT_API Mahony {
 public:
  /// Filter with the given tuning, q = identity, b̂ = 0, not yet initialised.
  explicit Mahony(const MahonyParams& params = MahonyParams{});

  /// 9D update.
  /// @param gyr_body angular rate of the sensor w.r.t. the earth, sensor frame [rad/s].
  /// @param acc_body specific force, sensor frame [m/s²].
  /// @param mag_body magnetic field, sensor frame [µT].
  /// @param dt time step [s].
  void update(const Vec3<T>& gyr_body, const Vec3<T>& acc_body, const Vec3<T>& mag_body, T dt);

  /// 6D update (heading is not observed and drifts; the bias about the vertical is not learnt).
  /// @param gyr_body angular rate, sensor frame [rad/s].
  /// @param acc_body specific force, sensor frame [m/s²].
  /// @param dt time step [s].
  void update(const Vec3<T>& gyr_body, const Vec3<T>& acc_body, T dt);

  /// Current orientation estimate q_earth_body (sensor-to-ENU, unit).
  [[nodiscard]] Quat<T> quaternion() const { return q_; }

  /// Estimated gyroscope bias b̂ [rad/s], sensor frame (the filter uses ω_measured − b̂). Stays zero
  /// when ki == 0.
  [[nodiscard]] Vec3<T> gyrBias() const { return bias_; }

  /// Overwrite the orientation (normalised) and mark the filter initialised (no TRIAD on the next
  /// sample). The bias estimate is kept.
  /// @param q_earth_body sensor-to-ENU orientation.
  void setQuaternion(const Quat<T>& q_earth_body);

  /// Back to q = identity, b̂ = 0, not initialised.
  void reset();

  /// Current tuning.
  [[nodiscard]] const MahonyParams& params() const { return params_; }
  /// Replace the tuning (takes effect at the next sample; the state is kept).
  void setParams(const MahonyParams& params) { params_ = params; }

 private:
  void step(const Vec3<T>& gyr_body, const Vec3<T>& acc_body, const Vec3<T>* mag_body, T dt);

  MahonyParams params_;
  Quat<T> q_ = Quat<T>::Identity();
  Vec3<T> bias_ = Vec3<T>::Zero();
  bool initialised_ = false;
};

extern template class Mahony<float>;
extern template class Mahony<double>;

}  // namespace orient
