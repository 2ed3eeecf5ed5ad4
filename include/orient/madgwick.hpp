// orient — Madgwick's gradient-descent AHRS (S. O. H. Madgwick, A. J. L. Harrison, R. Vaidyanathan,
// "Estimation of IMU and MARG orientation using a gradient descent algorithm", ICORR 2011; and
// Madgwick's 2010 report), written from the published equations as a classical baseline.
//
// Conventions (see rotation.hpp):
//  * The state q_earth_body is sensor-to-earth (v_earth = R(q) v_body), Hamilton, in the ENU earth frame
//    (x east, y north, z up). A still accelerometer measures the specific force, about (0, 0, +9.81) m/s²
//    when level, so the gravity reference of the filter is +z_earth.
//  * The magnetic reference is (0, b_north, b_up): Madgwick's derivation uses (b_x, 0, b_z) in a frame
//    whose x axis is north; here x is east, so the horizontal component goes on y. The reference is
//    recomputed at every step from the earth-frame measured field (the "magnetic distortion
//    compensation" of the paper), so only the field's horizontal direction sets the heading and no
//    field inclination (dip) has to be known.
//  * Units: gyroscope rad/s (sensor frame), accelerometer m/s², magnetometer any unit (normalised
//    internally; µT by project convention), time step s.
#pragma once

#include "orient/export.hpp"
#include "orient/init.hpp"  // accMagQuat: the TRIAD initialisation
#include "orient/rotation.hpp"

namespace orient {

/// Tuning of the Madgwick filter.
struct ORIENT_API MadgwickParams {
  /// Gradient-descent gain β [rad/s]: magnitude of the normalised correction step applied to the
  /// quaternion derivative (the corrective angular rate is about 2β). Madgwick's β = √(3/4)·ω_err links
  /// it to the gyroscope error ω_err; 0.1 is the common default.
  double beta = 0.1;
};

/// Madgwick gradient-descent orientation filter (6D: gyro + acc, 9D: gyro + acc + mag).
///
/// Per sample: q̇ = ½ q ⊗ (0, ω) − β ∇f/|∇f|, q ← normalize(q + q̇·dt), where
/// f = Σ_i ½|R(q)ᵀ d_i − s_i|² over the normalised measurements s_i (acc, mag) and their earth-frame
/// references d_i ((0,0,1) for the accelerometer, (0, b_north, b_up) for the magnetometer).
///
/// The first sample initialises q from the accelerometer (and magnetometer) by TRIAD, see
/// accMagQuat() in init.hpp, unless setQuaternion() was called before. An accelerometer sample that is zero
/// or non-finite contributes no correction; likewise the magnetometer (the 9D step then reduces to 6D). A
/// sample whose gyroscope reading or dt is non-finite, or whose dt <= 0, leaves q unchanged. As published,
/// the correction is evaluated at the previous estimate with the new sample's measurements, so on a rotating
/// sensor the estimate can lead the truth by up to one sample (|ω|·dt). update() allocates nothing.
/// @tparam T float or double (explicitly instantiated in the library).
template <typename T>
class ORIENT_API Madgwick {
 public:
  /// Filter with the given tuning, q = identity, not yet initialised.
  explicit Madgwick(const MadgwickParams& params = MadgwickParams{});

  /// 9D update.
  /// @param gyr_body angular rate of the sensor w.r.t. the earth, sensor frame [rad/s].
  /// @param acc_body specific force, sensor frame [m/s²].
  /// @param mag_body magnetic field, sensor frame [µT].
  /// @param dt time step [s].
  void update(const Vec3<T>& gyr_body, const Vec3<T>& acc_body, const Vec3<T>& mag_body, T dt);

  /// 6D update (no magnetometer: the heading is not observed and drifts with the gyroscope error).
  /// @param gyr_body angular rate, sensor frame [rad/s].
  /// @param acc_body specific force, sensor frame [m/s²].
  /// @param dt time step [s].
  void update(const Vec3<T>& gyr_body, const Vec3<T>& acc_body, T dt);

  /// Current orientation estimate q_earth_body (sensor-to-ENU, unit).
  [[nodiscard]] Quat<T> quaternion() const { return q_; }

  /// Overwrite the orientation (normalised) and mark the filter initialised (no TRIAD on the next
  /// sample).
  /// @param q_earth_body sensor-to-ENU orientation.
  void setQuaternion(const Quat<T>& q_earth_body);

  /// Back to q = identity and not initialised (the next sample initialises by TRIAD again).
  void reset();

  /// Current tuning.
  [[nodiscard]] const MadgwickParams& params() const { return params_; }
  /// Replace the tuning (takes effect at the next sample; the state is kept).
  void setParams(const MadgwickParams& params) { params_ = params; }

 private:
  void step(const Vec3<T>& gyr_body, const Vec3<T>& acc_body, const Vec3<T>* mag_body, T dt);

  MadgwickParams params_;
  Quat<T> q_ = Quat<T>::Identity();
  bool initialised_ = false;
};

extern template class Madgwick<float>;
extern template class Madgwick<double>;

}  // namespace orient
