// orient — the full 21-state EKF of Farahan et al. (Sensors 2022) as the paper writes its state:
// x = [η, ω, x_g, a, x_a, m, x_m] (eq. 10), every block a state with its own dynamics (eq. 19–26)
// and its own uncertainty, and the three sensors as measurements:
//
//   y_g = ω + x_g + v_g                       (eq. 4)
//   y_a = Rᵀ (a − g_n) + x_a + v_a            (eq. 5; a and g_n in the earth frame, x_a in the sensor's)
//   y_m = (1 − Γ²) Rᵀ m + x_m + v_m           (eq. 6; m the undisturbed earth field, x_m in the sensor's)
//
// with ω a random walk (angular acceleration as white noise), the linear acceleration a a
// first-order Gauss–Markov process in the earth frame, x_g, x_a, x_m Gauss–Markov with the λ of
// eq. (4)–(6), and m a slow random walk. The 21×21 covariance is propagated as it is. The filter is
// selected with Ekf21Params::model = Ekf21Model::Paper21 (`--set model=paper21`); the compact
// filter (Ekf21) is the default. docs/paper21.md gives every equation as implemented.
//
// Frames: ENU inside (g_n = (0, 0, −g)); Params::frame = NED changes the orientation getters only.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <span>

#include "orient/ekf21.hpp"
#include "orient/export.hpp"
#include "orient/rotation.hpp"

namespace orient {

/// The parameters of Paper21 that the compact model has no counterpart for. All other parameters
/// (bias random walks, λ and initial σ, gravity, Γ, dip and field norm, the second step and its
/// gate, the initial window, the latency prediction, the frame) are read from Ekf21Params.
/// On the command line they are set like the others (`--set p21_acc_noise=0.05`): the p21_ prefix
/// routes them here. The defaults were tuned on the 14 BROAD trials (docs/paper21.md).
struct ORIENT_API Paper21Params {
  double p21_gyr_noise = 0.01;     ///< rad/s/√Hz: gyroscope white noise v_g (measurement noise of y_g)
  double p21_rate_noise = 30.0;    ///< rad/s²/√Hz: density of the angular acceleration driving ω
  double p21_acc_noise = 1.0;      ///< m/s²/√Hz: accelerometer white noise v_a
  double p21_lin_acc_sigma = 0.2;  ///< m/s²: stationary std of each earth-frame component of a
  double p21_lin_acc_tau = 0.05;   ///< s: correlation time 1/λ of a (Gauss–Markov)
  double p21_mag_noise = 6.0;      ///< µT/√Hz: magnetometer white noise v_m
  double p21_field_rw = 0.002;     ///< µT/√s: random walk of the earth field m (all three components)
  /// Second step on the gyroscope: a rate innovation above the gate inflates the prior covariance
  /// of ω (state side: the rate model, not the sensor, was wrong), the accelerometer and the
  /// magnetometer inflate their R (measurement side: a disturbance). See docs/paper21.md.
  bool p21_rate_inflation = true;
};

/// Everything that changes while filtering.
template <typename T>
struct ORIENT_API Paper21State {
  using Mat21 = Eigen::Matrix<T, 21, 21>;
  Quat<T> q_earth_body = Quat<T>::Identity();  ///< linearisation point q̃ (ENU), eq. (20)/(27)
  Vec3<T> rate = Vec3<T>::Zero();              ///< ω, rad/s, body
  Vec3<T> bias_gyr = Vec3<T>::Zero();          ///< x_g, rad/s, body
  Vec3<T> lin_acc_earth = Vec3<T>::Zero();     ///< a, m/s², ENU
  Vec3<T> bias_acc = Vec3<T>::Zero();          ///< x_a, m/s², body
  Vec3<T> field_earth = Vec3<T>::Zero();       ///< m, µT, ENU (undisturbed: Γ divided out)
  Vec3<T> bias_mag = Vec3<T>::Zero();          ///< x_m, µT, body
  Mat21 P = Mat21::Identity();                 ///< covariance of δx = [η, ω, x_g, a, x_a, m, x_m]
  T last_dt = T(0), dt_mean = T(0);
  T nis_gyr = T(0), nis_acc = T(0), nis_mag = T(0);  ///< NIS (first step) of the last updates
  bool initialised = false, init_done = false, field_fixed = false, q0_given = false;
  T q0_sigma = T(0.2);
  // still-window initialisation (§3.8)
  T init_time = T(0), win_time = T(0);
  Vec3<T> win_gyr = Vec3<T>::Zero(), win_acc = Vec3<T>::Zero(), win_mag = Vec3<T>::Zero();
  Vec3<T> win_acc_first = Vec3<T>::Zero();
  long win_n = 0, win_mag_n = 0;
  Vec3<T> lp_gyr = Vec3<T>::Zero(), lp_acc = Vec3<T>::Zero();
  bool lp_started = false;
  std::uint32_t flags = 0;
  std::uint64_t samples = 0;
  std::uint64_t gyr_inflated = 0, acc_inflated = 0, mag_inflated = 0;  ///< second-step counts
};

/// The full 21-state filter. T = double or float. Same interface as Ekf21 where meaningful.
template <typename T>
class ORIENT_API Paper21 {
 public:
  using Vec3T = Vec3<T>;
  using QuatT = Quat<T>;
  using Mat21 = Eigen::Matrix<T, 21, 21>;
  using Vec21 = Eigen::Matrix<T, 21, 1>;
  /// Offsets of the blocks of the error state.
  enum Block : int {
    kEta = 0,
    kRate = 3,
    kBiasGyr = 6,
    kLinAcc = 9,
    kBiasAcc = 12,
    kField = 15,
    kBiasMag = 18
  };

  explicit Paper21(const Ekf21Params& params = Ekf21Params(), const Paper21Params& p21 = Paper21Params());

  /// 9D update with one sample; dt (s) since the previous sample. Allocates nothing. Returns the flags.
  std::uint32_t update(const Vec3T& gyr_body, const Vec3T& acc_body, const Vec3T& mag_body, T dt);
  /// 6D update (no magnetometer).
  std::uint32_t update(const Vec3T& gyr_body, const Vec3T& acc_body, T dt);
  /// Batch update (same layout as Ekf21::updateBatch). Throws std::invalid_argument on size mismatch.
  void updateBatch(const Ekf21BatchInput<T>& in, const Ekf21BatchOutput<T>& out);
  /// Start from this orientation (sensor-to-earth in Params::frame) with std sigma_rad per axis.
  void setInitialOrientation(const QuatT& q_earth_body, T sigma_rad = T(0.2));

  QuatT quaternion() const;  ///< sensor-to-earth in Params::frame, w >= 0 (latency prediction applied)
  Vec3T eulerRad() const;    ///< roll, pitch, yaw (ZYX), rad
  Mat3<T> rotationMatrix() const;
  const Vec3T& rate() const { return s_.rate; }  ///< ω, rad/s, body (the filtered state)
  Vec3T linAcc() const;                          ///< a in the body frame, m/s², gravity removed
  const Vec3T& linAccEarth() const { return s_.lin_acc_earth; }  ///< a, m/s², ENU (the state)
  Vec3T field() const;                                           ///< m in the body frame, µT (R̃ᵀ m)
  const Vec3T& fieldEarth() const { return s_.field_earth; }     ///< m, µT, ENU (the state)
  const Vec3T& gyrBias() const { return s_.bias_gyr; }
  const Vec3T& accBias() const { return s_.bias_acc; }
  const Vec3T& magBias() const { return s_.bias_mag; }
  Vec21 state21() const;                              ///< [η = 0, ω, x_g, a (ENU), x_a, m (ENU), x_m]
  const Mat21& covariance21() const { return s_.P; }  ///< covariance of state21()'s error
  std::uint32_t flags() const { return s_.flags; }
  T nisGyr() const { return s_.nis_gyr; }
  T nisAcc() const { return s_.nis_acc; }
  T nisMag() const { return s_.nis_mag; }
  bool initialised() const { return s_.initialised; }
  const Paper21State<T>& getState() const { return s_; }
  void setState(const Paper21State<T>& s) { s_ = s; }
  void reset();
  const Ekf21Params& params() const { return p_; }
  const Paper21Params& params21() const { return p21_; }

  /// h_a(x): predicted specific force in the body frame, R̃ᵀ (a + (0, 0, g)) + x_a.
  static Vec3T predictAcc(const QuatT& q, const Vec3T& lin_acc_earth, const Vec3T& bias_acc, T gravity);
  /// h_m(x): predicted field in the body frame, (1 − Γ²) R̃ᵀ m + x_m.
  static Vec3T predictMag(const QuatT& q, const Vec3T& field_earth, const Vec3T& bias_mag, T gamma_scale);

 private:
  using Mat213 = Eigen::Matrix<T, 21, 3>;
  void setup();
  void initialiseFrom(const Vec3T& gyr, const Vec3T& acc, const Vec3T& mag, bool has_mag, bool still,
                      T window_time);
  void accumulateInit(const Vec3T& gyr, const Vec3T& acc, const Vec3T& mag, bool has_mag, T dt);
  void propagate(T dt);
  void rotate(T dt);
  /// Update with C = P Hᵀ and S₁ = H P Hᵀ + r I given; applies the second step by R inflation.
  /// Returns the NIS of the first step, sets *inflated.
  T measurementUpdate(const Vec3T& eps, const Mat213& C, const Mat3<T>& HPH, T r_var, bool allow_inflation,
                      bool* inflated);
  void applyCorrection(const Vec21& dx);
  std::uint32_t step(const Vec3T& gyr, const Vec3T& acc, const Vec3T* mag, T dt);
  // the stages of step():
  void restartAfterGap();  ///< reset after dt > max_dt, keeping the second-step counts
  std::uint32_t firstSample(const Vec3T& gyr, const Vec3T& acc, const Vec3T& m, bool acc_ok, bool mag_usable,
                            std::uint32_t flags);
  /// Sample period (gap flag), gyroscope saturation and the rest detector's low-pass; returns flags.
  std::uint32_t trackSample(const Vec3T& gyr, const Vec3T& acc, T dt, bool* saturated);
  void correctGyr(const Vec3T& gyr, T dt, bool saturated);
  std::uint32_t correctAcc(const Vec3T& acc, T dt);  ///< returns the second-step flags
  std::uint32_t correctMag(const Vec3T& m, T dt);    ///< returns the second-step flags
  [[nodiscard]] bool diverged() const;               ///< state or covariance diagonal not finite
  std::uint32_t finish(std::uint32_t flags);

  Ekf21Params p_;
  Paper21Params p21_;
  struct Coeffs {
    T gyr_n2, gyr_sat_n2, rate_q, acc_n2, lin_sigma2, lin_lambda, mag_n2, field_rw2;
    T gyr_rw2, acc_rw2, mag_rw2, gravity, gamma_scale, gate;
  } c_{};
  Paper21State<T> s_;
};

extern template class Paper21<double>;
extern template class Paper21<float>;
using Paper21d = Paper21<double>;
using Paper21f = Paper21<float>;

}  // namespace orient
