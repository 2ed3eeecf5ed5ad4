// orient — a 9-axis IMU simulator with known truth, for tests and for `orient simulate`.
//
// The motion is a smooth random rotation (angular rate = a sum of sinusoids with random phases,
// scaled to a peak rate) with rest phases; between two samples the body rotates at the constant
// rate of the later sample (zero-order hold), so an ideal gyroscope integrated as in eq. (9)
// reproduces the truth exactly. Sensor models follow eq. (4)–(6) with biases in the sensor frame:
//   gyr = ω + b_g + n_g,  acc = Rᵀ(a_n − g_n) + b_a + n_a,  mag = Rᵀ(m_n + d_n) + b_m + n_m
// (ENU, g_n = (0, 0, −g), m_n = B (0, cos δ, −sin δ)), white noises given as densities (per √Hz),
// biases constant plus a random walk.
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
  // gyroscope
  Vec3<double> gyr_bias = Vec3<double>::Zero();  ///< rad/s
  double gyr_bias_rw = 0;                        ///< rad/s/√s
  double gyr_noise = 0.002;                      ///< rad/s/√Hz
  // accelerometer
  Vec3<double> acc_bias = Vec3<double>::Zero();  ///< m/s²
  double acc_bias_rw = 0;                        ///< m/s²/√s
  double acc_noise = 0.01;                       ///< m/s²/√Hz
  double gravity = 9.81;
  // magnetometer
  Vec3<double> mag_bias = Vec3<double>::Zero();  ///< µT (hard iron, sensor frame)
  double mag_bias_rw = 0;                        ///< µT/√s
  double mag_noise = 0.05;                       ///< µT/√Hz
  double field_norm = 50;                        ///< µT
  double dip_deg = 60;                           ///< δ, degrees
  std::vector<SimMagDisturbance> mag_disturbances;
  std::vector<SimShaking> shaking;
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
  bool still = false;          ///< a rest phase
};

struct ORIENT_API SimResult {
  SimConfig config;
  std::vector<SimSample> imu;
  std::vector<SimTruth> truth;
};

/// Runs the simulation. Throws std::invalid_argument for a non-positive rate or duration.
ORIENT_API SimResult simulate(const SimConfig& config);

/// Named scenarios used by the tests and `orient simulate --scenario`:
/// "still", "brisk", "magdist", "shaking", "slow". Throws std::invalid_argument for an unknown name.
ORIENT_API SimConfig simScenario(const std::string& name);
/// The names simScenario() accepts.
ORIENT_API std::vector<std::string> simScenarioNames();

}  // namespace orient
