// orient — the paper's §5 analyses of one recording: run Ekf21 over it keeping every per-sample output
// (FilterTrace), compare raw against filtered ("unbiased") signals per sensor and axis on the still
// stretches and on the whole recording (AnalysisResult, what `orient analyze` prints), the
// initial-orientation sensitivity study (SensitivityResult, `orient sensitivity`), and the JSON / CSV
// serialisations that `orient report` hands to the Python plotting code.
//
// What "filtered" means for each sensor (the filter's outputs of eq. (21), (23), (25)):
//  * gyr: ω = gyr − x_g (rad/s, body): the raw rate minus the estimated gyroscope bias;
//  * acc: a = acc − x_a − Rᵀ(0, 0, g) (m/s², body): the linear acceleration, i.e. the raw specific
//    force minus the estimated accelerometer bias and minus gravity as seen through the estimated
//    orientation;
//  * mag: m = (mag − x_m) / Γ-scale (µT, body): the raw field minus the estimated hard-iron bias x_m.
// None of these is a low-pass filter: sample-to-sample white noise of the raw signal passes into the
// filtered one unchanged. The noise-power reduction over a band above DC (noise_reduction_db) is
// therefore about 0 dB by construction, except where the filter removes a slow component inside the
// band (gravity rotating through the accelerometer axes during motion, bias drift). The paper's figures
// compare raw and filtered signals including their means (bias, gravity); that total mean-square
// reduction is reported separately as power_reduction_db.
//
// Frames: all signal vectors are in the sensor (body) frame; orientations q_earth_body [w x y z] are
// sensor-to-earth in the filter's Params::frame (ENU by default). Times in s, angles in degrees where
// the name says _deg.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <iosfwd>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "orient/analysis.hpp"
#include "orient/ekf21.hpp"
#include "orient/export.hpp"
#include "orient/io.hpp"
#include "orient/metrics.hpp"
#include "orient/paper21.hpp"

namespace orient {

// ------------------------------------------------------------------------------------------------
// Recording and filter trace
// ------------------------------------------------------------------------------------------------

/// A whole IMU recording held in memory, one row per sample (SI units, sensor frame).
struct ORIENT_API Recording {
  std::vector<double> t;   ///< time stamps (s), strictly increasing
  MatX3RowMajor gyr_body;  ///< angular rate (rad/s), N×3
  MatX3RowMajor acc_body;  ///< specific force (m/s²), N×3
  MatX3RowMajor mag_body;  ///< magnetic field (µT), N×3 (NaN rows when !has_mag)
  bool has_mag = false;    ///< whether the magnetometer columns exist
  double fs_hz = 0.0;      ///< sample rate (Hz): 1 / median of the time-stamp differences
  /// Number of samples N.
  [[nodiscard]] std::size_t size() const noexcept { return t.size(); }
};

/// Sample rate (Hz) from time stamps (s): 1 / median(t[i+1] − t[i]).
/// @throws DataError if fewer than 2 stamps, or the median difference is not positive and finite.
[[nodiscard]] ORIENT_API double estimateSampleRate(std::span<const double> t);

/// Gather samples into a Recording (fs_hz from estimateSampleRate()). The recording has a
/// magnetometer iff every sample has one. @param name display name for error messages.
/// @throws DataError if fewer than 2 samples or the time stamps give no valid sample rate.
[[nodiscard]] ORIENT_API Recording makeRecording(std::span<const ImuSample> samples,
                                                 const std::string& name = "<input>");

/// Every per-sample output of one Ekf21 run (one row per sample of the recording).
struct ORIENT_API FilterTrace {
  MatX4RowMajor quat;                ///< q_earth_body [w x y z] in Params::frame, N×4
  MatX3RowMajor euler_deg;           ///< roll, pitch, yaw (ZYX) in Params::frame (deg), N×3
  MatX3RowMajor rate_body;           ///< ω = gyr − x_g, eq. (21) (rad/s), N×3
  MatX3RowMajor lin_acc_body;        ///< a = acc − x_a − Rᵀ(0,0,g), eq. (23) (m/s²), N×3
  MatX3RowMajor field_body;          ///< m = mag − x_m (µT), eq. (25), N×3 (NaN without magnetometer)
  MatX3RowMajor bias_gyr;            ///< x_g (rad/s), N×3
  MatX3RowMajor bias_acc;            ///< x_a (m/s²), N×3
  MatX3RowMajor bias_mag;            ///< x_m (µT), N×3
  MatX3RowMajor sigma_gyr;           ///< standard deviation of x_g from the covariance (rad/s), N×3
  MatX3RowMajor sigma_acc;           ///< standard deviation of x_a (m/s²), N×3
  MatX3RowMajor sigma_mag;           ///< standard deviation of x_m (µT), N×3
  std::vector<std::uint32_t> flags;  ///< Ekf21 Flag bits per sample
  /// Number of samples N.
  [[nodiscard]] std::size_t size() const noexcept { return flags.size(); }
};

/// Run Ekf21 over the recording, sample by sample (dt = t[i] − t[i−1]; 1/fs for the first sample),
/// 9D when the recording has a magnetometer, else 6D.
/// @param q0 if given, Ekf21::setInitialOrientation(*q0, q0_sigma_rad) before the first sample
///           (sensor-to-earth in params.frame); otherwise the filter initialises itself (§3.8).
/// @throws std::invalid_argument if the recording is empty or its matrices differ in length.
[[nodiscard]] ORIENT_API FilterTrace runEkf21Trace(const Recording& rec, const Ekf21Params& params = {},
                                                   const std::optional<Quat<double>>& q0 = std::nullopt,
                                                   double q0_sigma_rad = 0.2);
/// The same for the Ekf21 family: when params.model is paper21, Paper21 with `p21` runs (its rate,
/// linear acceleration and field are its states ω, R̃ᵀa, R̃ᵀm — filtered, where the compact model's
/// are the sample minus the biases; the σ columns come from its 21×21 covariance).
[[nodiscard]] ORIENT_API FilterTrace runEkf21Trace(const Recording& rec, const Ekf21Params& params,
                                                   const Paper21Params& p21,
                                                   const std::optional<Quat<double>>& q0 = std::nullopt,
                                                   double q0_sigma_rad = 0.2);

// ------------------------------------------------------------------------------------------------
// Raw vs filtered analysis (orient analyze)
// ------------------------------------------------------------------------------------------------

/// The three sensors, in this order (index of AnalysisScope::sensors).
enum class SensorKind : int { Gyr = 0, Acc = 1, Mag = 2 };
/// "gyr", "acc", "mag".
[[nodiscard]] ORIENT_API const char* sensorName(SensorKind s) noexcept;
/// "rad/s", "m/s^2", "uT".
[[nodiscard]] ORIENT_API const char* sensorUnit(SensorKind s) noexcept;

/// Options of analyzeRecording.
struct ORIENT_API AnalysisOptions {
  /// PSD / band / histogram options. Default Welch window 256 samples (clamped to the shortest still
  /// stretch), Hann, 50 % overlap, per-window mean removed; band [1 Hz, fs/2]; 64 bins.
  /// Histograms span each signal's own range (raw and filtered differ by bias / gravity).
  CompareOptions compare = [] {
    CompareOptions c;
    c.welch.segment_length = 256;
    c.histogram_common_range = false;
    return c;
  }();
  /// Still-stretch detection. Default as StillOptions but with stretches of at least 2 s.
  StillOptions still = [] {
    StillOptions s;
    s.min_duration_s = 2.0;
    return s;
  }();
  /// Skip this much time (s) at the start of every analysis (the filter's initial transient, while it
  /// is still initialising and its biases converge). Default 0: everything is analysed.
  double skip_s = 0.0;
};

/// One axis of one sensor in one scope.
struct ORIENT_API AxisAnalysis {
  AxisComparison cmp;  ///< stats, PSDs, histograms and noise_reduction_db (over the band)
  /// Mean-square reduction including the DC / mean (bias, gravity):
  /// 10·log10(mean(raw²) / mean(filtered²)) over the analysed samples (dB).
  double power_reduction_db = 0.0;
  double band_power_raw = 0.0;       ///< raw power within the band (unit²)
  double band_power_filtered = 0.0;  ///< filtered power within the band (unit²)
};

/// The analysis over one set of samples: the still stretches, or the whole recording.
struct ORIENT_API AnalysisScope {
  bool valid = false;             ///< false if there is nothing to analyse (no still stretch found)
  std::size_t samples = 0;        ///< samples analysed
  std::vector<Segment> segments;  ///< sample ranges analysed
  /// The segments as [t_begin, t_end) relative to the first sample (s).
  std::vector<std::array<double, 2>> segments_time_s;
  /// [sensor][axis]; the Mag entries are meaningful only if AnalysisResult::has_mag.
  std::array<std::array<AxisAnalysis, 3>, 3> sensors;
};

/// What `orient analyze` computes.
struct ORIENT_API AnalysisResult {
  double fs_hz = 0.0;       ///< sample rate (Hz)
  std::size_t samples = 0;  ///< samples in the recording
  double duration_s = 0.0;  ///< t.back() − t.front() (s)
  bool has_mag = false;     ///< magnetometer analysed
  Band band;                ///< band of the noise-power reduction, hi_hz clamped to fs/2 (Hz)
  AnalysisOptions options;  ///< options used
  AnalysisScope still;      ///< over the still stretches (findStillSegments on the raw gyr/acc)
  AnalysisScope whole;      ///< over the whole recording (after skip_s)
};

/// Raw against filtered signals of every sensor and axis, on the still stretches and on the whole
/// recording. `trace` must come from the same recording (e.g. runEkf21Trace(rec, ...)).
/// @throws std::invalid_argument if the lengths differ or the recording is too short to analyse.
[[nodiscard]] ORIENT_API AnalysisResult analyzeRecording(const Recording& rec, const FilterTrace& trace,
                                                         const AnalysisOptions& options = {});

/// JSON document of an analysis; layout in docs/cli.md ("orient analyze"). At least
/// {"gyr"|"acc"|"mag": {"x"|"y"|"z": {"noise_reduction_db": ...}}} (the still value when still
/// stretches exist, else the whole-recording value). @param with_series also include the PSDs (dB)
/// and the histograms of every axis and scope. @param indent JSON indent (−1 = compact).
[[nodiscard]] ORIENT_API std::string analysisJson(const AnalysisResult& result, bool with_series = false,
                                                  int indent = 2);

/// Human-readable table of the noise-power reductions (dB) per sensor, axis and scope.
[[nodiscard]] ORIENT_API std::string formatAnalysisTable(const AnalysisResult& result);

/// Per-sample CSV of a recording and its trace, for plotting. Columns:
/// t, gyr_x..z, acc_x..z, mag_x..z, rate_x..z, lin_acc_x..z, field_x..z, qw, qx, qy, qz, roll_deg,
/// pitch_deg, yaw_deg, bias_gyr_x..z, bias_acc_x..z, bias_mag_x..z, sigma_gyr_x..z, sigma_acc_x..z,
/// sigma_mag_x..z, flags; then, if `errors` is given (one value per sample), err_total_deg,
/// err_heading_deg, err_inclination_deg, err_mask (1 = row scored); then, if `reference` is given (one
/// q_earth_body per sample, NaN where there is none), ref_qw, ref_qx, ref_qy, ref_qz, ref_roll_deg,
/// ref_pitch_deg, ref_yaw_deg (ZYX, as roll_deg..yaw_deg). NaN written as "nan".
/// @param stride write every stride-th row (≥ 1), to keep plots light.
/// @throws std::invalid_argument on length mismatch or stride 0; IoError if the stream fails.
ORIENT_API void writeTraceCsv(std::ostream& out, const Recording& rec, const FilterTrace& trace,
                              const ErrorSeries* errors = nullptr,
                              std::span<const std::uint8_t> error_mask = {}, std::size_t stride = 1,
                              std::span<const Quat<double>> reference = {});

/// The same table as writeTraceCsv (same columns, same rows) as a NumPy .npy file (format 1.0,
/// little-endian float64, C order, shape (rows, columns)): read in one call by numpy.load(), exact,
/// and about a tenth of the time to write and read. Returns the column names (the file holds none).
/// @throws as writeTraceCsv.
ORIENT_API std::vector<std::string> writeTraceNpy(std::ostream& out, const Recording& rec,
                                                  const FilterTrace& trace,
                                                  const ErrorSeries* errors = nullptr,
                                                  std::span<const std::uint8_t> error_mask = {},
                                                  std::size_t stride = 1,
                                                  std::span<const Quat<double>> reference = {});

// ------------------------------------------------------------------------------------------------
// Initial-orientation sensitivity (orient sensitivity)
// ------------------------------------------------------------------------------------------------

/// The paper's wrong initial quaternion [0.85, 0.03, 0.05, 0.02] (§5, Figure 19), normalised.
[[nodiscard]] ORIENT_API Quat<double> paperWrongInitialQuat();
/// The paper's proper initial quaternion [0.9998, 0.0108, 0.0184, 0] (§5), normalised.
[[nodiscard]] ORIENT_API Quat<double> paperProperInitialQuat();

/// One starting orientation of the sensitivity study.
struct ORIENT_API SensitivityStart {
  /// Absolute: the initial q_earth_body (params.frame). Relative: a rotation δ applied in the earth
  /// frame to the correct run's first estimate q_c, q0 = δ ⊗ q_c (so that a wrong start of a known size
  /// can be tried on any recording).
  Quat<double> q = Quat<double>::Identity();
  bool relative = false;  ///< see q
  std::string label;      ///< shown in tables and plots ("" = the quaternion)
};

/// Starts tried when none is given: the paper's wrong quaternion as given (absolute); the paper's
/// perturbation, proper → wrong (paperWrongInitialQuat() ⊗ paperProperInitialQuat()⁻¹, about 8°),
/// applied to the correct start; a 90° roll error and a 180° yaw error (both relative).
[[nodiscard]] ORIENT_API std::vector<SensitivityStart> defaultSensitivityStarts();

/// Options of sensitivityStudy.
struct ORIENT_API SensitivityOptions {
  std::vector<double> thresholds_deg{1.0, 5.0};  ///< convergence thresholds (deg), each > 0
  double q0_sigma_rad = 0.2;  ///< initial std of a given orientation, passed to setInitialOrientation (rad)
  Paper21Params paper21;      ///< the p21_* parameters, used when the Ekf21Params' model is paper21
};

/// One run from a given initial orientation.
struct ORIENT_API SensitivityRun {
  SensitivityStart start;       ///< the start as given (q normalised)
  Quat<double> q0;              ///< initial orientation used (normalised, sensor-to-earth, params.frame)
  double initial_diff_deg = 0;  ///< angle between q0 and the correct run's first estimate (deg)
  /// Per threshold (SensitivityOptions::thresholds_deg): time from the first sample (s) after which
  /// the difference to the correct run stays at or below the threshold until the end; NaN if it is
  /// above the threshold at the last sample.
  std::vector<double> settle_time_s;
  double final_diff_deg = 0;              ///< difference at the last sample (deg)
  double final_heading_diff_deg = 0;      ///< heading part of the final difference (deg, metrics.hpp)
  double final_inclination_diff_deg = 0;  ///< inclination (tilt) part of the final difference (deg)
  double max_diff_deg = 0;                ///< largest difference over the run (deg)
  std::vector<double> diff_deg;           ///< per-sample angle to the correct run (deg)
};

/// Result of sensitivityStudy.
struct ORIENT_API SensitivityResult {
  std::vector<double> t;               ///< time (s) relative to the first sample
  std::vector<double> thresholds_deg;  ///< thresholds used (deg)
  MatX4RowMajor correct_quat;          ///< the correct run's q_earth_body [w x y z], N×4
  std::vector<SensitivityRun> runs;    ///< one per given initial orientation, in order
};

/// Run Ekf21 from its own initialisation (the correct run) and from each start
/// (Ekf21::setInitialOrientation), and measure how fast each converges to the correct run.
/// @throws std::invalid_argument if `starts` is empty, a quaternion has zero norm or is not finite, or
///         a threshold is not positive.
[[nodiscard]] ORIENT_API SensitivityResult sensitivityStudy(const Recording& rec, const Ekf21Params& params,
                                                            std::span<const SensitivityStart> starts,
                                                            const SensitivityOptions& options = {});

/// Table with one row per run: q0, initial difference, settle time per threshold, final and max
/// difference, with its heading / inclination split (deg, s; "never" for NaN settle times).
[[nodiscard]] ORIENT_API std::string formatSensitivityTable(const SensitivityResult& result);
/// JSON {"thresholds_deg": [...], "duration_s": ..., "runs": [{"label", "relative", "q": [w,x,y,z] as
/// given, "q0": [w,x,y,z] used, "initial_diff_deg",
/// "settle_time_s": {"1": s|null, "5": ...}, "final_diff_deg", "final_heading_diff_deg",
/// "final_inclination_diff_deg", "max_diff_deg"}]}.
[[nodiscard]] ORIENT_API std::string sensitivityJson(const SensitivityResult& result, int indent = 2);
/// Summary CSV, header `run,relative,qw,qx,qy,qz,initial_diff_deg,settle_<thr>deg_s...,final_diff_deg, (q =
/// the q0 used) final_heading_diff_deg,final_inclination_diff_deg,max_diff_deg`.
ORIENT_API void writeSensitivityCsv(const SensitivityResult& result, std::ostream& out);
/// Per-sample CSV, header `t,diff_0_deg,diff_1_deg,...` (one column per run), every stride-th row.
ORIENT_API void writeSensitivitySeriesCsv(const SensitivityResult& result, std::ostream& out,
                                          std::size_t stride = 1);

}  // namespace orient
