// orient — orientation error metrics of the BROAD benchmark (D. Laidig, M. Caruso, A. Cereatti, T. Seel,
// "BROAD — A Benchmark for Robust Inertial Orientation Estimation", Data 6(7), 2021), and the per-group
// aggregation over its trials.
//
// Definitions: for an estimate q and a reference r (both sensor-to-earth, unit, Hamilton [w x y z]),
// the error in the earth frame is e = q ⊗ r*. Then
//   total error        = 2·acos(|e_w|)                (angle of e),
//   heading error      = 2·atan(|e_z / e_w|)          (rotation about the earth's vertical),
//   inclination error  = 2·acos(√(e_w² + e_z²))       (tilt of the earth's vertical),
// all in rad (functions) or degrees (series and RMSEs). acos arguments are clamped to [0, 1], and the
// heading error is evaluated as 2·atan2(|e_z|, |e_w|), which equals the formula and gives π at e_w = 0.
// q and −q (and r and −r) give identical errors.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <span>
#include <string>
#include <vector>

#include "orient/export.hpp"
#include "orient/rotation.hpp"

namespace orient {

/// Earth-frame error quaternion e = q ⊗ r* (normalised).
/// @param q_est estimated orientation q_earth_body.
/// @param q_ref reference orientation q_earth_body.
[[nodiscard]] ORIENT_API Quat<double> errorQuat(const Quat<double>& q_est, const Quat<double>& q_ref);

/// Total error angle 2·acos(|e_w|) [rad], in [0, π]. NaN if either input has a NaN.
[[nodiscard]] ORIENT_API double totalError(const Quat<double>& q_est, const Quat<double>& q_ref);
/// Heading error 2·atan(|e_z/e_w|) [rad], in [0, π]: rotation about the earth's vertical axis.
[[nodiscard]] ORIENT_API double headingError(const Quat<double>& q_est, const Quat<double>& q_ref);
/// Inclination error 2·acos(√(e_w² + e_z²)) [rad], in [0, π]: angle between the estimated and the
/// reference vertical.
[[nodiscard]] ORIENT_API double inclinationError(const Quat<double>& q_est, const Quat<double>& q_ref);

/// The three error angles of one sample [rad].
struct ORIENT_API ErrorAngles {
  double total = 0.0;        ///< total error [rad]
  double heading = 0.0;      ///< heading error [rad]
  double inclination = 0.0;  ///< inclination error [rad]
};
/// All three error angles of one sample [rad] (see totalError(), headingError(), inclinationError()).
[[nodiscard]] ORIENT_API ErrorAngles errorAngles(const Quat<double>& q_est, const Quat<double>& q_ref);

/// Per-sample errors of an estimated orientation time series against its reference, in degrees.
/// Samples whose reference (or estimate) contains NaN hold NaN in all three series.
struct ORIENT_API ErrorSeries {
  std::vector<double> total_deg;        ///< total error per sample [deg]
  std::vector<double> heading_deg;      ///< heading error per sample [deg]
  std::vector<double> inclination_deg;  ///< inclination error per sample [deg]
  /// Number of samples.
  [[nodiscard]] std::size_t size() const { return total_deg.size(); }
};

/// Per-sample errors of `q_est[k]` against `q_ref[k]`.
/// @throws std::invalid_argument if the two series differ in length.
[[nodiscard]] ORIENT_API ErrorSeries computeErrors(std::span<const Quat<double>> q_est,
                                                   std::span<const Quat<double>> q_ref);

/// Per-sample errors from N×4 matrices of quaternions, one [w x y z] row per sample (the layout of
/// BROAD's `opt_quat`).
/// @throws std::invalid_argument if a matrix does not have 4 columns or the row counts differ.
[[nodiscard]] ORIENT_API ErrorSeries computeErrors(const Eigen::Ref<const Eigen::MatrixXd>& q_est_wxyz,
                                                   const Eigen::Ref<const Eigen::MatrixXd>& q_ref_wxyz);

/// Root-mean-square errors over a set of samples.
struct ORIENT_API Rmse {
  double total_deg = 0.0;        ///< RMSE of the total error [deg]
  double heading_deg = 0.0;      ///< RMSE of the heading error [deg]
  double inclination_deg = 0.0;  ///< RMSE of the inclination error [deg]
  std::size_t n = 0;             ///< number of samples used (all three values are NaN when n == 0)
};

/// RMSE over the samples where mask[k] is true and the error is not NaN (i.e. the reference is valid).
/// @throws std::invalid_argument if mask.size() != series.size().
[[nodiscard]] ORIENT_API Rmse rmse(const ErrorSeries& series, const std::vector<bool>& mask);
/// Same, with a byte mask (non-zero = use the sample), e.g. BROAD's `movement` dataset read as uint8.
/// @throws std::invalid_argument if mask.size() != series.size().
[[nodiscard]] ORIENT_API Rmse rmse(const ErrorSeries& series, std::span<const std::uint8_t> mask);
/// RMSE over all samples whose error is not NaN.
[[nodiscard]] ORIENT_API Rmse rmse(const ErrorSeries& series);

/// The trial/group structure of the BROAD dataset, as listed in its `trials.json`.
struct ORIENT_API BroadTrials {
  std::vector<std::string> groups;                         ///< group names, in file order
  std::map<std::string, std::vector<std::string>> trials;  ///< trial name -> names of its groups
};

/// Read BROAD's `trials.json`: {"groups": [{"name": ...}, ...], "trials": {"<trial>": {"groups": [...]}}}.
/// @throws IoError (exit code 4) if the file cannot be opened; DataError (exit code 3) naming the file if
/// it is not JSON or does not have this layout.
[[nodiscard]] ORIENT_API BroadTrials loadBroadTrials(const std::filesystem::path& trials_json);

/// Mean of the per-trial RMSEs over the trials of one group.
struct ORIENT_API GroupMean {
  double total_deg = 0.0;        ///< mean over trials of the total-error RMSE [deg]
  double heading_deg = 0.0;      ///< mean over trials of the heading-error RMSE [deg]
  double inclination_deg = 0.0;  ///< mean over trials of the inclination-error RMSE [deg]
  std::size_t count = 0;         ///< number of trials averaged (>= 1)
};

/// Per-group mean of per-trial RMSEs (BROAD's aggregation). Only trials that were evaluated count:
/// a trial absent from `per_trial`, or present with n == 0 or a non-finite RMSE, is skipped. Trials in
/// `per_trial` that the dataset does not list are ignored. Groups with no evaluated trial are absent
/// from the result.
/// @param trials dataset structure (loadBroadTrials()).
/// @param per_trial trial name -> RMSE of that trial.
/// @return group name -> mean RMSEs and trial count.
[[nodiscard]] ORIENT_API std::map<std::string, GroupMean> groupMeans(
    const BroadTrials& trials, const std::map<std::string, Rmse>& per_trial);
/// Same, reading the structure from BROAD's `trials.json`.
/// @throws IoError / DataError as loadBroadTrials().
[[nodiscard]] ORIENT_API std::map<std::string, GroupMean> groupMeans(
    const std::filesystem::path& trials_json, const std::map<std::string, Rmse>& per_trial);

}  // namespace orient
