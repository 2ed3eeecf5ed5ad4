// orient — the two-step extended Kalman filter of Farahan et al. (Sensors 2022), "Ekf21".
//
// The 21-element state of eq. (10), x = [η, ω, x_g, a, x_a, m, x_m], is kept as the paper names it,
// but (following eq. (21), (23), (25), which define ω, a and m from the current sample and the bias
// estimates) only η and the three biases carry an independent uncertainty. Two more error states
// hold the earth field of eq. (7), m_n = (0, m_N, m_U) (ENU), which the initial window cannot tell
// apart from x_m: the filter propagates a 14×14 covariance over [η, x_g, x_a, x_m, m_N, m_U] and
// derives the 21×21 covariance of the paper's state from it (covariance21()). docs/ekf21.md gives every
// equation as implemented, tied to the paper.
//
// Frames: the filter runs in ENU internally (x east, y north, z up; g_n = (0, 0, -g)); with
// Params::frame = Frame::NED the orientation getters return sensor-to-NED instead. All vectors
// named *_body are in the sensor frame.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <span>

#include "orient/export.hpp"
#include "orient/rotation.hpp"

namespace orient {

namespace detail {
template <typename T>
struct GainTerm;  // src/ekf21_kernels.hpp
}  // namespace detail

/// Per-sample diagnostic flags (bit mask), also written as the CLI's `flags` column.
enum Flag : std::uint32_t {
  kFlagInitialising = 1u << 0,  ///< no stationary initialisation yet (provisional estimate)
  kFlagStill = 1u << 1,         ///< rest detected: still for rest_time (feeds the zero-rate update)
  kFlagMagDisturbed = 1u << 2,  ///< magnetometer update skipped: field norm or dip off the reference
  kFlagAccDisturbed = 1u << 3,  ///< external acceleration detected (acc update inflated or skipped)
  kFlagRejected =
      1u
      << 4,  ///< sample rejected (gyroscope or dt NaN/Inf, dt <= 0): state untouched, dt carried to the next
  kFlagReinitialised = 1u << 5,   ///< filter re-initialised at this sample
  kFlagGyrSaturated = 1u << 6,    ///< a gyroscope axis at its range: gyroscope trusted less
  kFlagGap = 1u << 7,             ///< dt far above the nominal sample period (propagated with real dt)
  kFlagNoMag = 1u << 8,           ///< no usable magnetometer measurement in this sample (6D, NaN/Inf, zero)
  kFlagAccSkipped = 1u << 9,      ///< accelerometer update skipped (no usable sample: NaN/Inf or zero)
  kFlagMagInflated = 1u << 10,    ///< magnetometer innovation covariance inflated (second step)
  kFlagAccInflated = 1u << 11,    ///< accelerometer innovation covariance inflated (second step)
  kFlagUpdateSkipped = 1u << 12,  ///< an update skipped: its innovation covariance not positive definite
  kFlagRestUpdate = 1u << 13,     ///< zero-rate update applied: the mean rate of a confirmed still block
  kFlagMagFit = 1u << 14,         ///< sphere fit of the raw field applied to x_m and m_n (Ekf21MagFit)
};

/// The filter model Ekf21Params selects where a filter is created from them (evaluate.hpp, the CLI,
/// Python): the compact filter of this header, or the full 21-state Paper21 (orient/paper21.hpp).
enum class Ekf21Model { Compact, Paper21 };

/// Every tunable of Ekf21, in SI units (rad, s, m/s², µT). Densities are "per √Hz": a white noise
/// of density N sampled with period T has per-sample variance N²/T, so the filter behaves the same at
/// every sampling rate. Defaults: see docs/ekf21.md (and docs/accuracy.md for how they were chosen).
struct ORIENT_API Ekf21Params {
  // --- gyroscope, eq. (4), (21), (22) ---
  double gyr_noise =
      0.01;  ///< rad/s/√Hz: gyroscope white noise plus unmodelled scale errors (tuned, docs/accuracy.md)
  double gyr_bias_rw = 2e-5;         ///< rad/s/√s: random-walk density of the bias, v_xg in eq. (22)
  double gyr_bias_lambda = 0.0;      ///< 1/s: correlation factor λ_xg of eq. (4); 0 = pure random walk
  double gyr_bias_sigma0 = 0.01;     ///< rad/s: initial std of the gyroscope bias (no still window)
  double gyr_range = 0.0;            ///< rad/s: full-scale range; 0 = unknown (no saturation check)
  double gyr_saturated_noise = 0.1;  ///< rad/s/√Hz: gyroscope noise used while an axis is at its range
  /// s: how long the gyroscope's samples lag their timestamps (its internal filters' group delay
  /// plus any timing offset). The orientation *output* (quaternion(), eulerRad(), rotationMatrix(),
  /// the batch quaternions) is predicted this far ahead along the current unbiased rate; the state
  /// itself is not changed. 0 = no prediction (the paper). Tuned on BROAD (docs/accuracy.md).
  double gyr_latency = 0.001;
  // --- accelerometer, eq. (5), (23), (24) ---
  double acc_noise = 0.5;  ///< m/s²/√Hz: white noise plus linear acceleration allowance (tuned)
  double acc_bias_rw =
      1e-6;  ///< m/s²/√s: random-walk density of the bias, v_xa in eq. (24) (sigma0 = rw = 0 freezes x_a)
  double acc_bias_lambda = 0.0;  ///< 1/s: correlation factor λ_xa of eq. (5)
  double acc_bias_sigma0 =
      0.01;  ///< m/s²: initial std of the accelerometer bias (small: x_a nearly frozen, docs/accuracy.md)
  double gravity = 9.81;  ///< m/s²: local gravity |g_n|
  // --- magnetometer, eq. (6), (7), (25), (26) ---
  double mag_noise = 3.0;        ///< µT/√Hz: white noise plus indoor field inhomogeneity (tuned)
  double mag_bias_rw = 0.01;     ///< µT/√s: random-walk density of x_m, v_xm in eq. (26)
  double mag_bias_lambda = 0.0;  ///< 1/s: correlation factor λ_xm of eq. (6)
  double mag_bias_sigma0 = 2.0;  ///< µT: initial std of x_m (hard iron left after calibration)
  double gamma = 0.0;            ///< weakening factor Γ of eq. (6) (only Γ·|m_n| is observable)
  double dip_deg = std::numeric_limits<double>::quiet_NaN();     ///< δ of eq. (7); NaN: estimate
  double field_norm = std::numeric_limits<double>::quiet_NaN();  ///< µT, |m_n|; NaN: estimate
  // --- the two-step update, §4 ---
  bool covariance_inflation = true;  ///< second step on; false = one-step EKF (plain eq. (16)-(18))
  double inflation_gate = 11.34;     ///< NIS above which S is inflated (χ²(3) 99 % quantile)
  // --- additions beyond the paper (docs/ekf21.md says why) ---
  bool mag_heading_only = true;  ///< magnetometer corrects heading (and x_m) only, never tilt
  /// s: time constant of a first-order low-pass of the specific force in the earth frame (rotated with
  /// the current estimate) before the accelerometer update; linear acceleration, whose earth-frame
  /// mean is Δv/T, is averaged out. 0 = raw samples (the paper).
  double acc_lowpass_tau = 1.5;
  bool rest_detection = true;  ///< zero-rate updates while the sensor is still
  /// How many standard deviations the low-passed rate (and, 9D, field) may deviate while still: the
  /// sensor's own noise measured in the initial still window, low-passed, plus the bias's
  /// uncertainty (5: noise alone breaks a rest with a chance below 1e-4 per low-pass time constant).
  /// 0 = the fixed rest_gyr_threshold instead.
  double rest_sigmas = 5.0;
  double rest_gyr_threshold = 0.03;  ///< rad/s: |ω| below this counts as still, while the noise is unknown
  double rest_acc_threshold = 0.3;   ///< m/s²: |f - mean f| below this for a sample to count as still
  double rest_time = 1.0;            ///< s: still this long before the zero-rate update starts
  double rest_filter_tau = 0.1;      ///< s: time constant of the low-pass applied before the still tests
  bool mag_rejection = true;         ///< skip the mag update when the field's norm or dip is off
  double mag_norm_tolerance = 0.05;  ///< relative deviation of |m - x_m| from |m_n| accepted (or 2σ of x_m)
  double mag_dip_tolerance_deg = 5.0;  ///< deviation of the dip from δ still accepted, degrees
  double mag_ref_rw = 0.002;           ///< µT/√s: random walk of the earth field m_n (m_N, m_U states)
  double mag_accept_time = 120.0;      ///< s: a field off its reference this long becomes the new reference
  double mag_recovery_time = 0.3;      ///< s: after a disturbance, the field must be back this long
  /// The gate tests m − x_m low-passed until the norm tolerance is this many standard deviations of
  /// its noise (one sample's noise measured in the still window): a raw sample where the noise is
  /// small enough, the mean of a few where a high sampling rate makes each sample noisier. 0 = raw.
  double mag_gate_sigmas = 3.0;
  /// s: the raw field is fitted with a sphere over blocks of this length (the hard iron x_m is its
  /// centre, |m_n| its radius; Ekf21MagFit), and each block's fit updates x_m and m_n with the fit's
  /// own covariance. It learns a hard iron the gate would take for a disturbance. 0 = off.
  double mag_fit_time = 5.0;
  double heading_reset_deg = 15.0;  ///< deg: heading off the (undisturbed) field by more than this ...
  double heading_reset_time = 2.0;  ///< s: ... for this long is re-initialised from the field (0° = off)
  double tilt_reset_deg = 30.0;     ///< deg: tilt off the low-passed specific force by more than this ...
  double tilt_reset_time = 3.0;  ///< s: ... for this long is re-initialised from it, heading kept (0° = off)
  // --- initialisation, §3.8 ---
  double init_window = 1.0;              ///< s: length of the still window used for initialisation
  double init_max_wait = 10.0;           ///< s: give up waiting for a still window after this long
  double init_tilt_sigma_deg = 10.0;     ///< initial std of roll/pitch when starting in motion
  double init_heading_sigma_deg = 30.0;  ///< initial std of heading when starting in motion
  double gap_periods = 10.0;  ///< a dt above this many running-mean sample periods is flagged as a gap
  /// s: a gap longer than this is not measured by the gyroscope: the orientation's variance grows by
  /// (gap_rate_sigma · dt)², biases and field are kept, the low-passes start over.
  double max_dt = 1.0;
  double gap_rate_sigma = 0.5;  ///< rad/s: std of the unmeasured rate change over a gap longer than max_dt
  Frame frame = Frame::ENU;     ///< earth frame of the orientation output
  Ekf21Model model = Ekf21Model::Compact;  ///< "compact" (Ekf21) or "paper21" (Paper21); Ekf21 ignores it
};

/// The initial still-window search (§3.8): sums over the current candidate window.
template <typename T>
struct ORIENT_API Ekf21InitWindow {
  T time = T(0);      ///< s since the first sample
  T win_time = T(0);  ///< s, duration of the current still candidate window
  Vec3<T> gyr = Vec3<T>::Zero(), acc = Vec3<T>::Zero(), mag = Vec3<T>::Zero();  ///< sums
  Vec3<T> gyr_sq = Vec3<T>::Zero(), mag_sq = Vec3<T>::Zero();  ///< sums of squares (noise estimate)
  Vec3<T> lp_gyr = Vec3<T>::Zero();  ///< sum of the low-passed rate (the still tests compare like with like)
  Vec3<T> acc_first = Vec3<T>::Zero();  ///< low-passed specific force at the window's start
  Vec3<T> mag_first = Vec3<T>::Zero();  ///< low-passed field at the window's start
  long n = 0, acc_n = 0,
       mag_n = 0;  ///< samples in the window (gyroscope), with an accelerometer / magnetometer
  T ref_norm_sum = T(0), ref_dip_sum = T(0);  ///< running sums for m_n when starting in motion
  long ref_n = 0;
};

/// The magnetometer gate: how long the field has been off (or back on) its reference, and the
/// low-passed field used when a lasting change becomes the new reference.
template <typename T>
struct ORIENT_API Ekf21MagGate {
  T bad_time = T(0);             ///< s the field has been off its reference without interruption
  T ok_time = T(1e9);            ///< s since the field was last off its reference
  T lp_norm = T(0);              ///< low-passed |m - x_m| (1 s), for re-acceptance
  T lp_dip_sin = T(0);           ///< low-passed sin(dip) (1 s), for re-acceptance
  T heading_off_time = T(0);     ///< s the heading has been far off the field's (re-acquisition)
  Vec3<T> mc = Vec3<T>::Zero();  ///< µT, m - x_m as the gate tests it (low-passed to its noise)
  bool mc_started = false;
};

/// Sums of one block of raw magnetometer samples for a sphere fit, |m − c|² = r² (Ekf21::fitMag):
/// a body-fixed offset c (hard iron) is the same at every orientation, an earth-fixed disturbance is
/// not. Kept in double whatever T, about the block's first sample (the sums of fourth powers lose
/// their precision in float).
template <typename T>
struct ORIENT_API Ekf21MagFit {
  Vec3<double> origin = Vec3<double>::Zero();  ///< µT, the block's first raw sample; u = m − origin
  Vec3<double> s_u = Vec3<double>::Zero();     ///< Σ u
  Mat3<double> s_uu = Mat3<double>::Zero();    ///< Σ u uᵀ
  Vec3<double> s_yu = Vec3<double>::Zero();    ///< Σ |u|² u
  double s_y = 0, s_yy = 0;                    ///< Σ |u|², Σ |u|⁴
  Vec3<double> s_up = Vec3<double>::Zero();    ///< Σ up (the earth's vertical in the body frame)
  double s_up_m = 0;                           ///< Σ up · m (the field's vertical component)
  double n = 0;                                ///< samples in the block
  T time = T(0);                               ///< s in the block
  /// A block's fit that contradicted the state (x_m, m_N, m_U) and its 5×5 covariance (row-major),
  /// held until the next block confirms it (then the state's prior is widened) or not.
  double held_z[5] = {0, 0, 0, 0, 0};
  double held_r[25] = {};
  bool held = false;
  std::uint32_t widened = 0;  ///< times the prior was widened (a new hard iron: the smoother's break)
  /// The evidence of the blocks applied since the prior was last widened, against that prior:
  /// Σ R⁻¹ and Σ R⁻¹ z of the blocks (5×5 row-major, 5), and the state (x_m, m_N, m_U) and its 5×5
  /// covariance when the sums started.
  double ev_info[25] = {}, ev_sum[5] = {}, ev_prior_z[5] = {}, ev_prior_p[25] = {};
  int ev_blocks = 0;             ///< blocks in the sums (0: start anew at the next block)
  std::uint32_t ev_widened = 0;  ///< `widened` when the sums started
};

/// Blocks per rest_time in the rest detector's delayed zero-rate update (Ekf21::restUpdate).
inline constexpr int kRestBlocks = 2;

/// Rest detection and the low-passed samples its tests (and the initial window's) use.
template <typename T>
struct ORIENT_API Ekf21RestDetector {
  T time = T(0);                                                 ///< s still without interruption
  Vec3<T> acc_ref = Vec3<T>::Zero(), mag_ref = Vec3<T>::Zero();  ///< low-passed f, m at the rest's start
  Vec3<T> lp_gyr = Vec3<T>::Zero(), lp_acc = Vec3<T>::Zero(), lp_mag = Vec3<T>::Zero();  ///< rest_filter_tau
  bool lp_started = false;
  T gyr_var = T(-1);    ///< rad²/s², per-sample variance of the raw gyroscope (still window); < 0 unknown
  T mag_var = T(-1);    ///< µT², per-sample variance of the raw magnetometer (still window); < 0 unknown
  T bias_var0 = T(0);   ///< rad²/s², variance of the still window's mean rate (the initial bias)
  T since_init = T(0);  ///< s since the still window
  T dt_mean = T(0);     ///< s, running mean sample period (gap detection)
  Vec3<T> mean_gyr = Vec3<T>::Zero();    ///< rad/s, mean raw rate of the still stretch so far
  T mean_n = T(0);                       ///< samples in mean_gyr
  Vec3<T> recent_gyr = Vec3<T>::Zero();  ///< rad/s, mean raw rate of the stretch's last rest_time
  T recent_n = T(0);                     ///< samples in recent_gyr (at most rest_time's)
  Vec3<T> snap_gyr = Vec3<T>::Zero(), safe_gyr = Vec3<T>::Zero();  ///< rad/s, mean_gyr set aside
  T snap_n = T(0), safe_n = T(0);  ///< samples in snap_gyr (last rest_time mark), safe_gyr (the one before)
  T snap_time = T(0);              ///< s since the last mark
  Vec3<T> bias_ref = Vec3<T>::Zero();     ///< rad/s, the bias as last measured at rest (window or rest mean)
  T bias_ref_var = T(0);                  ///< rad²/s², variance of bias_ref per axis
  T bias_ref_age = T(0);                  ///< s since bias_ref was measured
  Vec3<T> block_angle = Vec3<T>::Zero();  ///< rad, ∫ raw rate dt over the block being collected
  T block_time = T(0);                    ///< s in block_angle
  /// The complete blocks awaiting confirmation (oldest first): rad, ∫ raw rate dt, and s; time 0 = none
  Vec3<T> pending_angle[kRestBlocks] = {Vec3<T>::Zero(), Vec3<T>::Zero()};
  T pending_time[kRestBlocks] = {T(0), T(0)};
};

/// Running mean squares of the innovations that steer the orientation, for the reported covariance
/// (Ekf21::reportedCovariance): each is averaged over its channel's correction time constant.
template <typename T>
struct ORIENT_API Ekf21NoiseMonitor {
  T acc_ms = T(-1);  ///< (m/s²)², horizontal earth-frame accelerometer innovation (low-passed); < 0 none yet
  T mag_ms = T(-1);  ///< µT², magnetometer innovation across the horizontal reference field; < 0 none yet
};

/// Everything that changes while filtering; getState()/setState() round-trip it exactly.
template <typename T>
struct ORIENT_API Ekf21State {
  using MatP = Eigen::Matrix<T, 14, 14>;
  // --- the estimate ---
  Quat<T> q_earth_body = Quat<T>::Identity();  ///< linearisation point q̃ (ENU), eq. (20)/(27)
  Vec3<T> bias_gyr = Vec3<T>::Zero();          ///< x_g, rad/s, body
  Vec3<T> bias_acc = Vec3<T>::Zero();          ///< x_a, m/s², body
  Vec3<T> bias_mag = Vec3<T>::Zero();          ///< x_m, µT, body
  MatP P = MatP::Identity();                   ///< covariance of [η, x_g, x_a, x_m, m_N, m_U]
  Vec3<T> mag_ref_earth = Vec3<T>::Zero();     ///< m_n (ENU), eq. (7)
  // --- derived outputs of the last sample ---
  Vec3<T> rate_body = Vec3<T>::Zero();     ///< ω, eq. (21)
  Vec3<T> lin_acc_body = Vec3<T>::Zero();  ///< a, eq. (23), gravity removed
  Vec3<T> field_body = Vec3<T>::Zero();    ///< m, eq. (25)
  T nis_acc = T(0), nis_mag = T(0);        ///< normalised innovation squared of the last updates
  // --- timing ---
  Vec3<T> last_gyr = Vec3<T>::Zero();       ///< the last admitted gyroscope sample (gap integration)
  T last_dt = T(0);                         ///< s, dt of the last admitted sample
  T pending_dt = T(0);                      ///< s of rejected samples, added to the next admitted one
  T acc_dt = T(0), mag_dt = T(0);           ///< s since the last present accelerometer / magnetometer sample
  T acc_period = T(0), mag_period = T(0);   ///< s, running-mean periods of the two sensors (0: none yet)
  bool acc_seen = false, mag_seen = false;  ///< a sample of the sensor has been present
  /// Accelerometer / magnetometer readings of samples rejected whole (no usable gyroscope reading),
  /// summed with their counts: the next admitted sample uses their mean together with its own.
  Vec3<T> held_acc = Vec3<T>::Zero(), held_mag = Vec3<T>::Zero();
  std::uint32_t held_acc_n = 0, held_mag_n = 0;
  // --- initialisation ---
  bool initialised = false;    ///< a first estimate exists
  bool init_done = false;      ///< initialisation finished (still window found or wait expired)
  bool mag_ref_fixed = false;  ///< m_n fixed (given, or estimated from the initial window)
  bool q0_given = false;       ///< orientation was set explicitly
  /// The heading has been taken from a magnetometer reading (or given): until then the first usable
  /// one sets it (a magnetometer that starts late or samples rarely).
  bool heading_from_field = false;
  T q0_sigma = T(0.2);  ///< rad, initial std of an explicitly given orientation
  Ekf21InitWindow<T> init;
  // --- detectors ---
  Ekf21MagGate<T> mag_gate;
  Ekf21MagFit<T> mag_fit;
  Ekf21RestDetector<T> rest;
  Ekf21NoiseMonitor<T> noise;
  Vec3<T> lp_acc_earth = Vec3<T>::Zero();  ///< low-passed specific force, ENU (acc_lowpass_tau); 0 = unset
  T tilt_off_time = T(0);                  ///< s the tilt has been far off the low-passed specific force
  Vec3<T> tilt_onset_bias_gyr = Vec3<T>::Zero();  ///< x_g when the tilt went off (restored on re-acquisition)
  // --- counters ---
  std::uint32_t flags = 0;    ///< flags of the last sample
  std::uint64_t samples = 0;  ///< samples processed (including rejected)
  /// Running counts of samples by what happened (Ekf21Diagnostics); kept across automatic
  /// re-initialisations, cleared by reset().
  struct Counts {
    std::uint64_t rejected = 0, reinitialised = 0, still = 0, mag_disturbed = 0, acc_disturbed = 0,
                  gyr_saturated = 0, gap = 0, not_positive_definite = 0;
  } counts;
};

/// What the filter detected and did at the last sample (the flags, decoded), its innovation
/// statistics, and running counts since the last reset() (Ekf21::diagnostics()).
template <typename T>
struct ORIENT_API Ekf21Diagnostics {
  std::uint32_t flags = 0;           ///< the bit mask (kFlag...), also the CLI's `flags` column
  bool initialising = false;         ///< no stationary initialisation yet (kFlagInitialising)
  bool still = false;                ///< rest detected, zero-rate update applied (kFlagStill)
  bool mag_disturbed = false;        ///< magnetic disturbance detected: update skipped or inflated
  bool acc_disturbed = false;        ///< external acceleration detected: update inflated or skipped
  bool rejected = false;             ///< sample rejected (NaN/Inf, dt <= 0), state untouched
  bool reinitialised = false;        ///< filter (or its heading / tilt) re-initialised at this sample
  bool gyr_saturated = false;        ///< a gyroscope axis at its range
  bool gap = false;                  ///< dt far above the nominal period
  T nis_acc = T(0), nis_mag = T(0);  ///< normalised innovation squared of the last acc / mag update
  std::uint64_t samples = 0;         ///< samples since reset(), rejected ones included
  std::uint64_t rejected_samples = 0, reinitialisations = 0, still_samples = 0, mag_disturbed_samples = 0,
                acc_disturbed_samples = 0, gyr_saturated_samples = 0, gap_samples = 0,
                skipped_updates = 0;  ///< counts
};

/// Input of the batch call: N samples as contiguous row-major (N×3) arrays.
template <typename T>
struct ORIENT_API Ekf21BatchInput {
  std::span<const T> gyr_body;  ///< 3N values, rad/s
  std::span<const T> acc_body;  ///< 3N values, m/s²
  std::span<const T> mag_body;  ///< 3N values, µT; empty = 6D
  std::span<const T> t;         ///< N timestamps, s; empty = constant dt
  T dt = T(0);                  ///< s, used when t is empty
  /// Per-sensor presence masks, N values each (non-zero: the row has a sample of that sensor);
  /// empty = present wherever the reading is finite. A row whose gyroscope is non-finite is a
  /// sample of the other sensors only: they are used at the next row with a gyroscope reading.
  std::span<const std::uint8_t> acc_present{};
  std::span<const std::uint8_t> mag_present{};
};

/// Output of the batch call; each span is either empty (not wanted) or sized for N rows.
template <typename T>
struct ORIENT_API Ekf21BatchOutput {
  std::span<T> quat;               ///< 4N, [w x y z] sensor-to-earth (Params::frame)
  std::span<T> euler_deg;          ///< 3N, roll, pitch, yaw in degrees
  std::span<T> rate_body;          ///< 3N, rad/s
  std::span<T> lin_acc_body;       ///< 3N, m/s²
  std::span<T> field_body;         ///< 3N, µT
  std::span<T> bias_gyr;           ///< 3N, rad/s
  std::span<T> bias_acc;           ///< 3N, m/s²
  std::span<T> bias_mag;           ///< 3N, µT
  std::span<std::uint32_t> flags;  ///< N
};

/// The paper's filter. T = double or float.
template <typename T>
class ORIENT_API Ekf21 {
 public:
  using Vec3T = Vec3<T>;
  using QuatT = Quat<T>;
  using MatP = Eigen::Matrix<T, 14, 14>;
  using Mat21 = Eigen::Matrix<T, 21, 21>;
  using Vec21 = Eigen::Matrix<T, 21, 1>;

  explicit Ekf21(const Ekf21Params& params = Ekf21Params());

  /// 9D update with one sample; dt (s) is the time since the previous sample. Allocates nothing.
  /// Returns the flags of this sample.
  std::uint32_t update(const Vec3T& gyr_body, const Vec3T& acc_body, const Vec3T& mag_body, T dt);
  /// 6D update (no magnetometer): heading is then only propagated.
  std::uint32_t update(const Vec3T& gyr_body, const Vec3T& acc_body, T dt);
  /// Multi-rate update: one gyroscope sample (the time update over dt, s since the previous one)
  /// with whatever accelerometer and magnetometer samples arrived with it; nullptr (or a non-finite
  /// reading) = none of that sensor in this interval, so its correction is skipped, and each
  /// correction's noise variance uses the time since that sensor's own previous sample. Same
  /// filter as the other overloads (which are this one with both present, or mag absent).
  /// Allocates nothing.
  std::uint32_t update(const Vec3T& gyr_body, const Vec3T* acc_body, const Vec3T* mag_body, T dt);
  /// Batch update over N samples (see Ekf21BatchInput). Throws std::invalid_argument on size mismatch.
  void updateBatch(const Ekf21BatchInput<T>& in, const Ekf21BatchOutput<T>& out);

  /// Start from this orientation (sensor-to-earth in Params::frame) instead of initialising it
  /// from the measurements. Call before the first update (or after reset()).
  void setInitialOrientation(const QuatT& q_earth_body, T sigma_rad = T(0.2));

  // --- estimates ---
  QuatT quaternion() const;                                ///< sensor-to-earth in Params::frame, w >= 0
  Vec3T eulerRad() const;                                  ///< roll, pitch, yaw (ZYX) in Params::frame, rad
  Mat3<T> rotationMatrix() const;                          ///< R such that v_earth = R v_body
  const Vec3T& rate() const { return s_.rate_body; }       ///< ω, rad/s, body
  const Vec3T& linAcc() const { return s_.lin_acc_body; }  ///< a, m/s², body, gravity removed
  const Vec3T& field() const { return s_.field_body; }     ///< m, µT, body
  const Vec3T& gyrBias() const { return s_.bias_gyr; }     ///< x_g, rad/s
  const Vec3T& accBias() const { return s_.bias_acc; }     ///< x_a, m/s²
  const Vec3T& magBias() const { return s_.bias_mag; }     ///< x_m, µT
  const Vec3T& magRefEarth() const { return s_.mag_ref_earth; }  ///< m_n, µT, ENU
  T dipDeg() const;                                              ///< δ in use, degrees
  /// The filter's own covariance of [η, x_g, x_a, x_m, m_N, m_U], under its noise model (the tuned
  /// densities also cover unmodelled motion and field distortion, so it is conservative: on simulated
  /// recordings its orientation σ is 5–10 times the actual error).
  const MatP& covariance() const { return s_.P; }
  /// covariance() with the orientation rows and columns (η) rescaled to the error the filter makes
  /// under the noise it actually sees: the gyroscope noise measured in the still window and the
  /// white-equivalent densities of the accelerometer (tilt) and magnetometer (heading) innovations
  /// (docs/ekf21.md, "The reported covariance"). The bias blocks are the filter's own.
  MatP reportedCovariance() const;
  /// The orientation block of reportedCovariance(): covariance of η (rad², earth frame; x, y tilt, z
  /// heading).
  Mat3<T> orientationCovariance() const { return reportedCovariance().template topLeftCorner<3, 3>(); }
  Vec21 state21() const;       ///< eq. (10): [η (=0 after relinearisation), ω, x_g, a, x_a, m, x_m]
  Mat21 covariance21() const;  ///< covariance of state21(), derived from reportedCovariance()
  std::uint32_t flags() const { return s_.flags; }
  T nisAcc() const { return s_.nis_acc; }
  T nisMag() const { return s_.nis_mag; }
  /// The last sample's flags decoded, the NIS of the last updates and the running counts.
  Ekf21Diagnostics<T> diagnostics() const;
  bool initialised() const { return s_.initialised; }

  const Ekf21State<T>& getState() const { return s_; }
  /// A state that is not healthy (non-finite, negative variance) re-initialises at the next sample.
  void setState(const Ekf21State<T>& s) {
    s_ = s;
    state_given_ = true;
  }
  void reset();
  const Ekf21Params& params() const { return p_; }
  /// Change parameters at run time (the state is kept).
  void setParams(const Ekf21Params& p);

  // --- model functions, public so that tests can check the Jacobians numerically ---
  /// h_a: predicted specific force (body) = R^T (0, 0, g) + x_a   (eq. (5) with a = 0)
  static Vec3T predictAcc(const QuatT& q_earth_body, const Vec3T& bias_acc, T gravity);
  /// h_m: predicted field (body) = R^T m_n + x_m   (eq. (6))
  static Vec3T predictMag(const QuatT& q_earth_body, const Vec3T& bias_mag, const Vec3T& mag_ref_earth);
  /// ∂h/∂η (3×3) of a reference vector r_earth seen in the body frame: R̃^T [r×]
  static Mat3<T> jacobianRefEta(const QuatT& q_earth_body, const Vec3T& r_earth);

 private:
  /// Physical limits that are no tuning: a field above 10 mT is no geomagnetic reading (the earth's
  /// is 25–65 µT; consumer magnetometers saturate below 5 mT).
  static constexpr double kMaxFieldNorm = 1e4;  ///< µT
  /// The radii a sphere fit of the raw field may have to be taken for the earth's field (µT): the
  /// earth's is 22–67 µT, with a margin for buildings and local anomalies.
  static constexpr double kMinFitField = 10.0, kMaxFitField = 150.0;
  /// A single sample used as the gravity direction for the provisional first estimate must lie
  /// within these multiples of g.
  static constexpr double kInitAccMinG = 0.5, kInitAccMaxG = 5.0;
  static constexpr double kDtMeanGain = 0.01;  ///< gain of the running mean of dt (≈ 100 samples)
  static constexpr double kGyrRangeFraction =
      0.999;                                     ///< a reading at this fraction of gyr_range is saturated
  static constexpr double kMagLowpassTau = 1.0;  ///< s, low-pass of the field for re-acceptance
  static constexpr double kChi2Quantile99Dof3 = 11.345;  ///< χ²₃ 99 % quantile
  static constexpr double kChi2Quantile99Dof5 = 15.086;  ///< χ²₅ 99 % quantile

  /// A sample as admitted by the first stage of step().
  struct SampleIn {
    Vec3T gyr, acc, mag;
    Vec3T gyr_integrated;                      ///< rate integrated over a long gap (mean of the two ends)
    T dt = T(0);                               ///< s, including the time of rejected samples before it
    T dt_acc = T(0), dt_mag = T(0);            ///< s the sensor's sample stands for (its period after a gap)
    T elapsed_acc = T(0), elapsed_mag = T(0);  ///< s since the sensor's previous present sample
    bool acc_present = false;                  ///< finite and non-zero
    bool mag_present = false;                  ///< finite, non-zero, below kMaxFieldNorm
    bool long_gap = false;                     ///< dt > max_dt
  };
  struct Coeffs {
    T gyr_n2, gyr_sat_n2, gyr_rw2, acc_n2, acc_rw2, mag_n2, mag_rw2, ref_rw2, rest_n2;
    T gravity, gamma_scale, inv_gamma_scale, gate, cos_heading_reset, cos_tilt_reset, mag_norm_tol, dip_tol,
        rest_gyr, rest_acc;
    T init_bias_bound;  ///< rad/s: the largest window-mean rate plausible as a bias (√χ²₃(99 %) σ₀)
    /// Averaging time constants of the noise monitor (reportedCovariance); 0 = monitor off.
    T acc_ms_tc;      ///< s: the tilt channel's 1/k = acc_noise / (g · gyr_noise)
    T mag_ms_tc_num;  ///< µT·s: mag_noise / gyr_noise (the heading channel's 1/k times |m_h|)
  };
  /// Coefficients that depend on dt only (low-pass gains, measurement variances): recomputed when
  /// dt changes, so that a log at a constant rate pays no division for them per sample. Two sets are
  /// kept (the last two dt seen): time stamps with a fixed number of decimals give intervals that
  /// alternate between neighbouring doubles (t_i − t_{i−1} rounds differently as t grows).
  struct DtCoeffs {
    T dt = T(-1);                                       ///< the dt they were computed for (-1: none yet)
    T k_rest = T(0), k_acc_lp = T(0), k_mag_lp = T(0);  ///< dt / (τ + dt) of the three low-passes
    T r_acc = T(0), r_mag = T(0);                       ///< N² / dt of the two measurement updates
    T k_acc_ms = T(0);       ///< dt / (acc_ms_tc + dt): gain of the accelerometer noise monitor
    T lp_var_factor = T(0);  ///< k / (2 − k), k = k_rest: variance of low-passed white noise over the raw one
    T rest_samples = T(1);  ///< rest_time / dt, at least 1: samples in the rest test's recent mean
  };
  const DtCoeffs& dtCoeffs(T dt);
  void setup();
  void initialiseFrom(const Vec3T& acc, const Vec3T& mag, bool has_mag, bool still, const Vec3T& gyr_mean,
                      T window_time);
  void headingFromField(const SampleIn& in, std::uint32_t* flags);
  void turnHeadingToField(const Vec3T& m_earth);  ///< heading from the field (m_earth), tilt kept
  void setMagRef(T norm, T dip_rad);
  Mat3<T> timeUpdate(const Vec3T& gyr, T dt, bool saturated);  ///< returns R of the propagated q
  /// Generic measurement update with H = I on a bias block (bias_block = 1, 2, 3: x_g, x_a, x_m)
  /// plus the n_terms non-zero columns terms[t].col of H with entries terms[t].h (η columns, and
  /// m_N, m_U for the magnetometer); all other columns are zero. Returns the NIS of the first step;
  /// sets *inflated when the second step acted.
  T measurementUpdate(const Vec3T& innovation, const detail::GainTerm<T>* terms, int n_terms, int bias_block,
                      T r_var, bool* inflated, std::uint32_t* flags);
  void applyCorrection(const Eigen::Matrix<T, 14, 1>& dx);
  void accumulateInit(const SampleIn& in);  ///< the still-window search before the first estimate
  void trackMagRef(const SampleIn& in);     ///< running |m_n| and δ until a still window fixes them
  [[nodiscard]] bool initWindowStill(const SampleIn& in) const;
  void addToInitWindow(const SampleIn& in);
  void initialiseFromWindow();
  void computeOutputs(const SampleIn& in);
  /// One sample through the stages below, in this order.
  std::uint32_t step(const Vec3T& gyr, const Vec3T* acc, const Vec3T* mag, T dt);
  bool admit(const Vec3T& gyr, const Vec3T* acc, const Vec3T* mag, T dt, SampleIn* in, std::uint32_t* flags);
  void handleGap(SampleIn* in, std::uint32_t* flags);
  T sensorInterval(T elapsed, T* period, bool present, bool* seen) const;
  bool initialiseFirst(const SampleIn& in, std::uint32_t* flags);
  void lowpassStillTests(const SampleIn& in, T k);
  void correctAcc(const SampleIn& in, const Mat3<T>& R, const DtCoeffs& dtc, std::uint32_t* flags);
  void correctMag(const SampleIn& in, const DtCoeffs& dtc, std::uint32_t* flags);
  /// Adds the sample to the sphere fit's block; at the block's end, fits and updates x_m, m_n.
  void fitMag(const SampleIn& in, const Mat3<T>& R, std::uint32_t* flags);
  void restUpdate(const SampleIn& in, const DtCoeffs& dtc, std::uint32_t* flags);
  bool restMeanHolds(const SampleIn& in, const DtCoeffs& dtc, T k2);
  void restStretchEnds();
  void monitorAcc(T east, T north, T gain);  ///< Ekf21NoiseMonitor::acc_ms (reportedCovariance)
  void monitorMag(T east, T north, T dt);    ///< Ekf21NoiseMonitor::mag_ms (reportedCovariance)
  bool healthy(bool full) const;  ///< covariance finite (full: all of it), variances ≥ 0, state finite
  bool headingReacquire(const Mat3<T>& R, const Vec3T& mag_corrected_body, T dt);
  bool tiltReacquire(T dt);
  void restart();  ///< reset() keeping the running counts (automatic re-initialisation)
  std::uint32_t finish(std::uint32_t flags);  ///< store and count the flags of this sample

  Ekf21Params p_;
  Coeffs c_{};
  DtCoeffs dtc_[2]{};
  int dtc_last_ = 0;  ///< the entry of dtc_ used last
  Ekf21State<T> s_;
  bool avx2_ = false;         ///< covariance kernels: AVX2+FMA (src/ekf21_kernels.hpp) or portable
  bool state_given_ = false;  ///< set by setState(): the next step checks the incoming state too
};

extern template class Ekf21<double>;
extern template class Ekf21<float>;
using Ekf21d = Ekf21<double>;
using Ekf21f = Ekf21<float>;

}  // namespace orient
