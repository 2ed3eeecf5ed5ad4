// orient — magnetometer and accelerometer calibration: fitting, applying, saving and loading.
//
// Model (both sensors, sensor frame):   corrected = M · (raw − offset)
//   * magnetometer: offset = hard-iron bias (µT), M = symmetric positive-definite soft-iron
//     correction that maps the measured ellipsoid onto a sphere whose radius is the local field
//     strength (µT). M is scaled so that it preserves the mean field norm of the recording.
//   * accelerometer: offset = bias (m/s²), M = scale-factor and axis-misalignment correction such
//     that a still sensor reads |corrected| = g in every attitude.
// A norm-only fit (|M(raw − o)| = const) cannot see a rotation M → Q·M, so both fitters return the
// symmetric (polar) factor of M: the correction that rotates the sensor axes least.
// Identity matrix and zero offset mean "no correction".
//
// JSON layout (version 1), written by saveCalibration() and checked by loadCalibration():
//   {
//     "format": "orient-calibration",
//     "version": 1,
//     "mag": {"offset_uT": [ox, oy, oz], "matrix": [[..3..], [..3..], [..3..]],
//             "field_norm_uT": B, "residual_rms_uT": r, "coverage": c, "dip_deg": d | null,
//             "n_used": n, "n_rejected": k},
//     "acc": {"offset_ms2": [ox, oy, oz], "matrix": [[..3..], [..3..], [..3..]],
//             "residual_rms_ms2": r, "n_poses": n}
//   }
// Both sections are required; inside a section "offset_*" and "matrix" are required and the
// metadata keys are optional (missing = 0 / null). Rows of "matrix" are matrix rows. Loading checks
// the format tag, the version, array shapes, that every number is finite, that the mag matrix is
// symmetric positive definite and that the acc matrix is positive definite (xᵀMx > 0 for all x ≠ 0).
#pragma once

#include <cstddef>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "orient/errors.hpp"
#include "orient/export.hpp"
#include "orient/rotation.hpp"

namespace orient {

using Vec3d = Vec3<double>;
using Mat3d = Mat3<double>;

/// Standard gravity (m/s²) used by the accelerometer calibration as the target norm.
inline constexpr double kStandardGravity = 9.80665;

// CalibrationError (errors.hpp): a calibration cannot be computed or a calibration file is invalid.

// ---- calibration data -----------------------------------------------------------------------------

/// Magnetometer correction corrected_uT = matrix · (raw_uT − offset_uT), sensor frame, plus the
/// figures of the fit that produced it.
struct ORIENT_API MagCalibration {
  Vec3d offset_uT = Vec3d::Zero();   ///< hard-iron offset (µT, sensor frame)
  Mat3d matrix = Mat3d::Identity();  ///< soft-iron correction, symmetric positive definite
  double field_norm_uT = 0.0;        ///< field strength |corrected| of the fit (µT); 0 = not fitted
  double residual_rms_uT = 0.0;      ///< RMS of |corrected| − field_norm_uT over used samples (µT)
  /// Fraction (0..1) of the 24 equal-area direction cells hit by the field directions (the smaller
  /// count of the corrected directions and of the directions seen from a plain sphere fit's centre).
  double coverage = 0.0;
  std::optional<double> dip_deg;  ///< mean dip angle (deg, positive = field points down), if known
  std::size_t n_used = 0;         ///< samples used by the final fit (after subsampling/rejection)
  std::size_t n_rejected = 0;     ///< samples rejected as outliers

  /// Corrected field (µT) of one raw sample (µT). Allocation-free.
  [[nodiscard]] Vec3d apply(const Vec3d& raw_uT) const { return matrix * (raw_uT - offset_uT); }
};

/// Accelerometer correction corrected_ms2 = matrix · (raw_ms2 − offset_ms2), sensor frame.
struct ORIENT_API AccCalibration {
  Vec3d offset_ms2 = Vec3d::Zero();  ///< bias (m/s², sensor frame)
  Mat3d matrix = Mat3d::Identity();  ///< scale + misalignment correction (positive definite)
  double residual_rms_ms2 = 0.0;     ///< RMS of |corrected pose mean| − g over the poses (m/s²)
  std::size_t n_poses = 0;           ///< still poses used by the fit; 0 = not fitted

  /// Corrected specific force (m/s²) of one raw sample (m/s²). Allocation-free.
  [[nodiscard]] Vec3d apply(const Vec3d& raw_ms2) const { return matrix * (raw_ms2 - offset_ms2); }
};

/// Both sensor corrections. A default-constructed Calibration corrects nothing.
struct ORIENT_API Calibration {
  MagCalibration mag;
  AccCalibration acc;

  /// Corrected magnetic field (µT) of a raw sample (µT). Allocation-free.
  [[nodiscard]] Vec3d applyMag(const Vec3d& raw_uT) const { return mag.apply(raw_uT); }
  /// Corrected specific force (m/s²) of a raw sample (m/s²). Allocation-free.
  [[nodiscard]] Vec3d applyAcc(const Vec3d& raw_ms2) const { return acc.apply(raw_ms2); }
  /// Correct a batch of magnetometer samples (µT) in place.
  void applyMagInPlace(std::span<Vec3d> mag_uT) const {
    for (Vec3d& m : mag_uT) m = mag.apply(m);
  }
  /// Correct a batch of accelerometer samples (m/s²) in place.
  void applyAccInPlace(std::span<Vec3d> acc_ms2) const {
    for (Vec3d& a : acc_ms2) a = acc.apply(a);
  }
};

/// Serialise to the version-1 JSON text described at the top of this header.
[[nodiscard]] ORIENT_API std::string calibrationToJson(const Calibration& cal);
/// Parse and validate version-1 JSON text. `source` names the origin in error messages.
/// @throws CalibrationError naming `source` and the problem.
[[nodiscard]] ORIENT_API Calibration calibrationFromJson(const std::string& text,
                                                         const std::string& source = "<string>");
/// Write `cal` as JSON to `path`. @throws CalibrationError if the file cannot be written.
ORIENT_API void saveCalibration(const Calibration& cal, const std::string& path);
/// Read and validate a calibration file. @throws CalibrationError naming the file and the problem.
[[nodiscard]] ORIENT_API Calibration loadCalibration(const std::string& path);

// ---- magnetometer fit -----------------------------------------------------------------------------

/// Tuning of calibrateMag(). Defaults suit a hand-held recording of a few thousand samples.
struct ORIENT_API MagCalibrationOptions {
  std::size_t max_samples = 20000;  ///< larger inputs are subsampled evenly to this many
  std::size_t min_samples = 50;     ///< fewer samples (after subsampling) are refused
  /// Thin out field directions the recording dwells in (cells of a fine equal-area partition with
  /// more than twice the mean count), so that every orientation weighs about equally in the fit.
  bool balance_directions = true;
  double outlier_k = 3.5;                 ///< reject |residual| > k·σ, σ = 1.4826·MAD of the residuals
  double outlier_floor = 1e-3;            ///< lower bound of σ relative to the field strength
  int max_outlier_iterations = 6;         ///< refits with outlier rejection (stops early when stable)
  double min_coverage = 0.4;              ///< minimal fraction of the 24 direction cells hit
  double min_direction_spread = 0.02;     ///< minimal λmin/λmax of the direction covariance
  double max_axis_ratio = 3.0;            ///< largest/smallest ellipsoid semi-axis accepted
  double gravity_ms2 = kStandardGravity;  ///< for the dip: accelerometer samples with
  double dip_acc_tolerance = 0.05;        ///< | |acc| − g | ≤ tolerance·g count as "still"
  std::size_t min_dip_samples = 10;       ///< fewer still samples: dip not reported
};

/// Outcome of calibrateMag(): the calibration plus diagnostics.
struct ORIENT_API MagCalibrationResult {
  MagCalibration calibration;     ///< the correction and the metadata that is saved
  std::size_t n_input = 0;        ///< samples passed in
  std::size_t n_considered = 0;   ///< after subsampling and balancing (= n_used + n_rejected)
  int cells_hit = 0;              ///< direction cells hit by the corrected inlier directions
  int cells_total = 0;            ///< cells of the equal-area partition of the unit sphere (24)
  double direction_spread = 0.0;  ///< λmin/λmax of the direction covariance (smaller of both views)
  int iterations = 0;             ///< outlier-rejection refits performed
  std::size_t n_dip_samples = 0;  ///< samples the dip was averaged over (0 without acc)
};

/// Fit hard- and soft-iron correction to magnetometer samples recorded while the sensor is turned
/// through many orientations in a homogeneous field (general-quadric least-squares ellipsoid fit,
/// refined by Levenberg–Marquardt on the geometric residual |M(m − c)| − B, with iterative MAD-based
/// outlier rejection).
/// @param mag_uT raw magnetometer samples (µT, sensor frame)
/// @param acc_ms2 optional accelerometer samples (m/s², sensor frame) at the same time stamps; when
///        given, the dip angle is estimated from the samples with |acc| ≈ g.
/// @throws CalibrationError when there are too few samples, the orientations cover too little of
///         the sphere (e.g. rotation about one axis only) or the fit is not a valid ellipsoid; the
///         message says what is missing.
[[nodiscard]] ORIENT_API MagCalibrationResult calibrateMag(const std::vector<Vec3d>& mag_uT,
                                                           const std::vector<Vec3d>* acc_ms2 = nullptr,
                                                           const MagCalibrationOptions& options = {});

// ---- accelerometer fit ----------------------------------------------------------------------------

/// Tuning of calibrateAcc().
struct ORIENT_API AccCalibrationOptions {
  double gravity_ms2 = kStandardGravity;  ///< target norm of a still corrected reading (m/s²)
  double min_still_duration_s = 1.0;      ///< a pose needs at least this long without motion (s)
  double gyr_still_threshold_rads = 0.1;  ///< still: every |gyr| sample below this (rad/s)
  double acc_std_threshold_ms2 = 0.1;     ///< still: per-axis std of acc in the pose below this
  double edge_trim_s = 0.1;               ///< dropped at both ends of each still interval (s)
  std::size_t min_poses = 6;              ///< fewer distinct poses are refused
  std::size_t min_poses_full_model = 10;  ///< below this, only offset + per-axis scale are fitted
  double min_pose_separation_deg = 10.0;  ///< poses closer than this in direction are not distinct
  double min_direction_spread = 0.02;     ///< minimal λmin/λmax of the pose-direction covariance
  double max_scale_deviation = 0.25;      ///< singular values of M must lie in [1/(1+d), 1+d]
  int max_iterations = 100;               ///< Levenberg–Marquardt iterations
};

/// One still interval found in the recording.
struct ORIENT_API StillPose {
  std::size_t begin = 0;     ///< first sample index used (after trimming)
  std::size_t end = 0;       ///< one past the last sample index used
  Vec3d mean_acc_ms2;        ///< mean raw specific force over the interval (m/s², sensor frame)
  double std_acc_ms2 = 0.0;  ///< largest per-axis standard deviation over the interval (m/s²)
};

/// Outcome of calibrateAcc().
struct ORIENT_API AccCalibrationResult {
  AccCalibration calibration;     ///< the correction and the metadata that is saved
  std::vector<StillPose> poses;   ///< the still poses used
  std::size_t n_distinct = 0;     ///< poses whose directions differ by ≥ min_pose_separation_deg
  double direction_spread = 0.0;  ///< λmin/λmax of the covariance of the pose directions
  bool full_model = false;        ///< true: full matrix fitted; false: diagonal scale only
  int iterations = 0;             ///< Levenberg–Marquardt iterations used
};

/// Calibrate an accelerometer from a recording with several still poses in different attitudes
/// (still intervals found from the gyroscope and the accelerometer variance), by nonlinear least
/// squares |M(ā_k − o)| = g over the pose means ā_k (Levenberg–Marquardt, initialised from an
/// ellipsoid fit).
/// @param acc_ms2 raw accelerometer samples (m/s², sensor frame)
/// @param gyr_rads gyroscope samples at the same time stamps (rad/s, sensor frame)
/// @param rate_hz sampling rate (Hz)
/// @throws CalibrationError when the inputs disagree in length, fewer than min_poses distinct
///         poses are found, the poses are not spread in direction, or the fit is implausible.
[[nodiscard]] ORIENT_API AccCalibrationResult calibrateAcc(const std::vector<Vec3d>& acc_ms2,
                                                           const std::vector<Vec3d>& gyr_rads, double rate_hz,
                                                           const AccCalibrationOptions& options = {});

}  // namespace orient
