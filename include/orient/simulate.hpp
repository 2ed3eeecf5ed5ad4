// orient — a 9-axis IMU simulator with known truth, for tests and for `orient simulate`.
//
// The motion is a smooth random rotation (angular rate = a sum of sinusoids with random phases,
// scaled to a peak rate) with rest phases, plus optional constant-rate turns about an earth axis and
// an optional sequence of still poses; between two samples the body rotates at the constant rate of
// the later sample (zero-order hold), so an ideal gyroscope integrated as in eq. (9) reproduces the
// truth exactly. Sensor models follow eq. (4)–(6) with biases in the sensor frame:
//   gyr = K_g ω + b_g + n_g + v_g,  acc = K_a (Rᵀ(a_n − g_n) + v_a) + b_a + n_a,
//   mag = S Rᵀ(m_n + d_n) + b_m + n_m
// (ENU, g_n = (0, 0, −g), m_n = B (0, cos δ, −sin δ)), white noises given as densities (per √Hz),
// biases constant plus a random walk. K_g holds the gyroscope's scale-factor errors and axis
// misalignment, K_a the accelerometer's, S the soft iron, b_m the hard iron; v_g, v_a are vibration.
// The linear acceleration a_n is the second derivative of a position trajectory (SimTranslation)
// and/or sinusoidal shaking (SimShaking). Everything added beyond the plain model draws its random
// numbers from a second generator, so a configuration that does not use it gives the same output as
// without it.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "orient/export.hpp"
#include "orient/rotation.hpp"

namespace orient {

/// A magnetic disturbance: `field_earth` (µT, ENU) added to the earth field between t_start and
/// t_end (s), ramped in and out over `ramp` s.
struct ORIENT_API SimMagDisturbance {
  double t_start = 0, t_end = 0, ramp = 0.5;
  Vec3<double> field_earth = Vec3<double>::Zero();
};

/// An external (linear) acceleration: shaking a_n(t) = amplitude · dir · sin(2π f t) between
/// t_start and t_end, with the direction `dir_earth` (normalised) in ENU.
struct ORIENT_API SimShaking {
  double t_start = 0, t_end = 0;
  double amplitude = 0;  ///< m/s²
  double frequency = 3;  ///< Hz
  Vec3<double> dir_earth = Vec3<double>(1, 0, 0);
};

/// A burst of translational motion: the position p(t) (ENU, m) is, on each axis, a sum of
/// sinusoids with log-uniform random frequencies in [f_min, f_max] and equal acceleration amplitudes,
/// multiplied by a window that rises from 0 to 1 over `taper` s at both ends (minimum-jerk profile,
/// so p, ṗ and p̈ are 0 at t_start and t_end). The acceleration p̈ is exact (analytic) and scaled so
/// that its peak norm over the segment's samples is `peak_acc`; velocity and position return to 0.
struct ORIENT_API SimTranslation {
  double t_start = 0, t_end = 0;  ///< s
  double peak_acc = 20;           ///< m/s², peak |p̈| (2 g ≈ 19.6, 10 g ≈ 98)
  double f_min = 1, f_max = 8;    ///< Hz, band of the trajectory
  double taper = 1.0;             ///< s, window ramps at both ends
  int components = 6;             ///< sinusoids per axis
};

/// Vibration between t_start and t_end: a linear acceleration in the sensor frame (a sum of
/// sinusoids with random frequencies in [f_min, f_max] and phases, `acc_rms` m/s² rms per axis; part of
/// the truth's linear acceleration) and a spurious gyroscope reading of the same kind (`gyr_rms` rad/s
/// rms per axis; a sensor error, not a rotation). Frequencies above half the sampling rate alias, as in
/// a sensor without an anti-aliasing filter.
struct ORIENT_API SimVibration {
  double t_start = 0, t_end = 0;
  double acc_rms = 0;              ///< m/s² rms per axis
  double gyr_rms = 0;              ///< rad/s rms per axis
  double f_min = 30, f_max = 150;  ///< Hz
  int components = 5;              ///< sinusoids per axis
};

/// A turn at a constant rate about a fixed earth axis (e.g. a slow pan about the vertical), ramped in
/// and out over `ramp` s (cosine), added to the random rotation.
struct ORIENT_API SimTurn {
  double t_start = 0, t_end = 0;
  double rate_dps = 1;  ///< °/s (signed)
  Vec3<double> axis_earth = Vec3<double>(0, 0, 1);
  double ramp = 1.0;  ///< s
};

struct ORIENT_API SimConfig {
  double rate_hz = 100;    ///< sampling rate, Hz
  double duration = 60;    ///< s
  std::uint64_t seed = 1;  ///< random seed (the output is a deterministic function of the config)
  // motion
  double max_rate_dps = 0;     ///< peak angular rate, °/s (0 = still)
  double still_start = 5;      ///< s of rest at the start
  double rest_every = 0;       ///< s between the starts of rest phases during the motion (0 = none)
  double rest_duration = 3;    ///< s, length of each rest phase
  bool random_initial = true;  ///< random initial orientation (else identity)
  /// Still poses: > 0 turns the sensor, after still_start, through this many attitudes whose "up"
  /// directions (sensor frame) are spread evenly over the sphere (Fibonacci lattice) with random
  /// headings: pose_move s turning (smooth rate profile about a fixed axis), then pose_hold s still,
  /// for each. Added to the random rotation (set max_rate_dps = 0 for still poses). For
  /// accelerometer calibration (`orient calibrate acc`).
  int poses = 0;
  double pose_hold = 3.0;  ///< s still in each pose
  double pose_move = 2.0;  ///< s turning from one pose to the next
  std::vector<SimTurn> turns;
  // gyroscope
  Vec3<double> gyr_bias = Vec3<double>::Zero();  ///< rad/s
  double gyr_bias_rw = 0;                        ///< rad/s/√s
  double gyr_noise = 0.002;                      ///< rad/s/√Hz
  /// Scale-factor errors per sensor axis (fractions: 0.01 = reads 1 % high); part of K_g.
  Vec3<double> gyr_scale_error = Vec3<double>::Zero();
  /// Axis misalignment: each sensitive axis tilted by this angle (°) in a random direction; part of
  /// K_g = diag(1 + scale error) · A, the rows of A being the tilted unit axes.
  double gyr_misalignment_deg = 0;
  double gyr_range_dps = 0;  ///< full-scale range, °/s: each axis clipped to ±range (0 = no limit)
  // accelerometer
  Vec3<double> acc_bias = Vec3<double>::Zero();  ///< m/s²
  double acc_bias_rw = 0;                        ///< m/s²/√s
  double acc_noise = 0.01;                       ///< m/s²/√Hz
  /// K_a: scale factors and misalignment of the accelerometer (identity = ideal).
  Mat3<double> acc_matrix = Mat3<double>::Identity();
  double gravity = 9.81;
  // magnetometer
  Vec3<double> mag_bias = Vec3<double>::Zero();           ///< µT (hard iron, sensor frame)
  double mag_bias_rw = 0;                                 ///< µT/√s
  double mag_noise = 0.05;                                ///< µT/√Hz
  Mat3<double> mag_soft_iron = Mat3<double>::Identity();  ///< S: soft iron (identity = none)
  double field_norm = 50;                                 ///< µT
  double dip_deg = 60;                                    ///< δ, degrees
  std::vector<SimMagDisturbance> mag_disturbances;
  std::vector<SimShaking> shaking;
  std::vector<SimTranslation> translations;
  std::vector<SimVibration> vibrations;
};

struct ORIENT_API SimSample {
  double t = 0;
  Vec3<double> gyr_body, acc_body, mag_body;
};

struct ORIENT_API SimTruth {
  double t = 0;
  Quat<double> q_earth_body;  ///< ENU
  Vec3<double> rate_body;     ///< rad/s
  Vec3<double> bias_gyr, bias_acc, bias_mag;
  Vec3<double> lin_acc_body;   ///< m/s², gravity removed
  Vec3<double> mag_dist_body;  ///< µT, the disturbance field in the sensor frame
  Vec3<double> pos_earth;      ///< m, ENU, position from the SimTranslation bursts (0 outside them)
  bool still = false;          ///< a rest phase (no rotation, linear acceleration or vibration)
};

struct ORIENT_API SimResult {
  SimConfig config;
  std::vector<SimSample> imu;
  std::vector<SimTruth> truth;
};

/// Runs the simulation. Throws std::invalid_argument for a non-positive rate or duration, or an
/// invalid translation / vibration / pose setting (reversed band, non-positive frequency).
ORIENT_API SimResult simulate(const SimConfig& config);

/// Named scenarios used by the tests and `orient simulate --scenario`:
/// "still", "brisk", "magdist", "shaking", "slow", and the stress recordings "bursts" (2–10 g
/// translation bursts at 1–8 Hz), "spin" (up to 2000 °/s with breaks), "vibration", "slowturn"
/// (minutes of 1–2 °/s pans), "hardiron" (15 µT hard iron and soft iron) and "poses" (still poses
/// for accelerometer calibration). Throws std::invalid_argument for an unknown name.
ORIENT_API SimConfig simScenario(const std::string& name);
/// The names simScenario() accepts.
ORIENT_API std::vector<std::string> simScenarioNames();

}  // namespace orient
