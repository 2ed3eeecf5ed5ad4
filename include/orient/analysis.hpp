// orient — numerical core of the signal analyses of the paper (Farahan et al. 2022, §5): Welch noise
// power spectral densities, histograms and summary statistics of raw vs filtered signals, detection of
// still (rest) phases, and the noise-power reduction in dB.
//
// Conventions:
//  * Signals are 1-D spans of samples taken at a constant sample rate fs_hz (Hz). Units are those of the
//    signal (e.g. rad/s for a gyroscope axis); a PSD is then in (unit)²/Hz, e.g. (rad/s)²/Hz.
//  * A Segment is a half-open range [begin, end) of sample indices.
//  * Invalid arguments (empty input, non-positive sample rate, bad options, ...) throw
//    std::invalid_argument with a message naming the function and the problem. Nothing here prints.
//  * All functions are thread-safe (the FFTW planner is guarded by an internal mutex).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <limits>
#include <optional>
#include <span>
#include <utility>
#include <vector>

#include "orient/export.hpp"

namespace orient {

/// Half-open range [begin, end) of sample indices.
struct ORIENT_API Segment {
  std::size_t begin = 0;  ///< first sample index (inclusive)
  std::size_t end = 0;    ///< one past the last sample index
  /// Number of samples in the segment.
  [[nodiscard]] std::size_t size() const { return end > begin ? end - begin : 0; }
  friend bool operator==(const Segment&, const Segment&) = default;
};

// ------------------------------------------------------------------------------------------------
// Statistics
// ------------------------------------------------------------------------------------------------

/// Summary statistics of the finite samples of a signal (non-finite samples are counted apart).
struct ORIENT_API Stats {
  double mean = 0.0;            ///< arithmetic mean (signal units)
  double std = 0.0;             ///< population standard deviation, divides by n (signal units)
  double rms = 0.0;             ///< root mean square, sqrt(mean² + std²) (signal units)
  double min = 0.0;             ///< smallest finite sample (signal units)
  double max = 0.0;             ///< largest finite sample (signal units)
  std::size_t n = 0;            ///< number of finite samples used
  std::size_t n_nonfinite = 0;  ///< number of NaN / ±inf samples ignored
};

/// Statistics of the finite samples of `x`. If no sample is finite, n == 0 and the values are NaN.
/// @throws std::invalid_argument if `x` is empty.
[[nodiscard]] ORIENT_API Stats computeStats(std::span<const double> x);

// ------------------------------------------------------------------------------------------------
// Power spectral density (Welch)
// ------------------------------------------------------------------------------------------------

/// Taper applied to each Welch window (periodic / "DFT-even" definitions, as in scipy.signal).
enum class Window {
  Rectangular,  ///< w = 1
  Hann,         ///< w[n] = 0.5 − 0.5 cos(2πn/L)
  Hamming,      ///< w[n] = 0.54 − 0.46 cos(2πn/L)
  Blackman,     ///< w[n] = 0.42 − 0.5 cos(2πn/L) + 0.08 cos(4πn/L)
};

/// Options of Welch's averaged-periodogram PSD estimate.
struct ORIENT_API WelchOptions {
  /// Window (FFT) length L in samples. Clamped to the signal length (or, for the multi-segment variant,
  /// to the shortest segment). Any length ≥ 2 works; a power of two is not required.
  std::size_t segment_length = 1024;
  /// Fraction of overlap between consecutive windows, in [0, 1). The hop is max(1, round(L·(1−overlap))).
  double overlap = 0.5;
  /// Taper applied to each window.
  Window window = Window::Hann;
  /// Subtract each window's mean before tapering (removes the bias/DC and its leakage).
  bool detrend_mean = true;
};

/// One-sided power spectral density.
///
/// density[k] is the PSD at freq_hz[k] = k·fs/nfft, k = 0 .. nfft/2, in (signal unit)²/Hz. The estimate
/// is scaled for the window so that bandPower(psd, 0, fs/2) — i.e. Σ density[k]·df — equals the mean
/// (over windows) of the windowed-and-detrended signal power, which for white noise is its variance
/// (Parseval). Bins other than DC and (for even nfft) Nyquist carry the power of the negative
/// frequencies too.
struct ORIENT_API Psd {
  std::vector<double> freq_hz;        ///< bin frequencies k·fs/nfft (Hz)
  std::vector<double> density;        ///< one-sided PSD ((signal unit)²/Hz)
  double fs_hz = 0.0;                 ///< sample rate used (Hz)
  std::size_t nfft = 0;               ///< window / FFT length actually used (samples)
  std::size_t n_windows = 0;          ///< number of windows averaged
  std::size_t n_windows_skipped = 0;  ///< windows skipped because they contained non-finite samples
  /// Frequency resolution df = fs/nfft (Hz).
  [[nodiscard]] double resolutionHz() const { return nfft > 0 ? fs_hz / static_cast<double>(nfft) : 0.0; }
};

/// Welch PSD of the whole signal `x` sampled at `fs_hz` (Hz).
/// Windows containing a non-finite sample are skipped (counted in Psd::n_windows_skipped).
/// @throws std::invalid_argument on empty input, fewer than 2 samples, fs_hz ≤ 0 or non-finite,
///         segment_length < 2, overlap outside [0, 1), or if every window contains non-finite samples.
[[nodiscard]] ORIENT_API Psd welchPsd(std::span<const double> x, double fs_hz,
                                      const WelchOptions& options = {});

/// Welch PSD averaged across several segments of `x`: every segment contributes all its windows, and
/// all windows are averaged with equal weight. The window length is min(options.segment_length,
/// shortest segment length), so that every segment contributes at least one window.
/// @throws std::invalid_argument as welchPsd above, and if `segments` is empty, a segment is shorter
///         than 2 samples, or a segment extends past the end of `x`.
[[nodiscard]] ORIENT_API Psd welchPsd(std::span<const double> x, double fs_hz,
                                      std::span<const Segment> segments, const WelchOptions& options = {});

/// 10·log10(p): power to decibels (−inf for 0, NaN for negative p).
[[nodiscard]] ORIENT_API double toDb(double p);
/// Element-wise 10·log10 of a PSD or any power sequence.
[[nodiscard]] ORIENT_API std::vector<double> toDb(std::span<const double> p);

/// Frequency band [lo_hz, hi_hz] (Hz) for band-power integration.
///
/// The default, [1 Hz, fs/2], excludes the DC bin (mean / gyroscope bias) and the slowest motion, and
/// keeps everything up to Nyquist. hi_hz is clamped to fs/2 (the default +inf means "Nyquist").
struct ORIENT_API Band {
  double lo_hz = 1.0;                                      ///< lower edge (Hz), inclusive
  double hi_hz = std::numeric_limits<double>::infinity();  ///< upper edge (Hz), inclusive; clamped to fs/2
};

/// Integral of the PSD over `band` (signal unit²): Σ density[k]·df over the bins whose centre
/// frequency lies within [lo_hz, min(hi_hz, fs/2)] (rectangle rule; the full band gives the variance).
/// @throws std::invalid_argument if the PSD is empty, the band is invalid (lo > hi, lo < 0, NaN), or no
///         bin lies within it (band narrower than the resolution).
[[nodiscard]] ORIENT_API double bandPower(const Psd& psd, const Band& band = {});

/// Noise-power reduction (dB) of `filtered` relative to `raw` over the whole signals:
/// 10·log10(bandPower(PSD(raw)) / bandPower(PSD(filtered))). Positive means the filtered signal is
/// less noisy. Returns +inf if the filtered band power is zero.
/// @throws std::invalid_argument if the lengths differ, or as welchPsd / bandPower.
[[nodiscard]] ORIENT_API double noisePowerReductionDb(std::span<const double> raw,
                                                      std::span<const double> filtered, double fs_hz,
                                                      const Band& band = {},
                                                      const WelchOptions& options = {});

/// As above, with both PSDs Welch-averaged across `segments` (e.g. the still phases found by
/// findStillSegments), each segment contributing its windows.
[[nodiscard]] ORIENT_API double noisePowerReductionDb(std::span<const double> raw,
                                                      std::span<const double> filtered, double fs_hz,
                                                      std::span<const Segment> segments,
                                                      const Band& band = {},
                                                      const WelchOptions& options = {});

// ------------------------------------------------------------------------------------------------
// Histogram
// ------------------------------------------------------------------------------------------------

/// Histogram of the finite samples of a signal, with equal-width bins.
struct ORIENT_API Histogram {
  std::vector<double> edges;        ///< bins+1 increasing bin edges (signal units)
  std::vector<std::size_t> counts;  ///< samples per bin; bin i is [edges[i], edges[i+1]), last bin closed
  std::vector<double> density;      ///< counts[i] / (Σcounts · width): integrates to 1 (1/signal unit)
  std::size_t n_finite = 0;         ///< number of finite samples (in range or not)
  std::size_t n_nonfinite = 0;      ///< number of NaN / ±inf samples (not binned)
  std::size_t n_below = 0;          ///< finite samples below an explicit range (not binned)
  std::size_t n_above = 0;          ///< finite samples above an explicit range (not binned)
};

/// Histogram of the finite samples of `x` in `bins` equal bins over `range` = (lo, hi) (signal units).
/// Without a range, [min, max] of the finite samples is used (widened by ±0.5 if min == max), so the
/// counts sum to the number of finite samples. With a range, finite samples outside it are counted in
/// n_below / n_above. The density is all zero when no sample is binned.
/// @throws std::invalid_argument if `x` is empty, bins == 0, the range is not finite with lo < hi, or
///         no range is given and no sample is finite.
[[nodiscard]] ORIENT_API Histogram histogram(std::span<const double> x, std::size_t bins,
                                             std::optional<std::pair<double, double>> range = std::nullopt);

// ------------------------------------------------------------------------------------------------
// Still-phase detection
// ------------------------------------------------------------------------------------------------

/// Options of findStillSegments.
///
/// Criterion (all three must hold in a centred window of `window_s` around a sample, for it to be still):
///  1. gyroscope local spread: sqrt(mean_w ‖ω − mean_w(ω)‖²) < gyr_threshold — the RMS norm of the
///     deviation from the local mean, so it is insensitive to any constant gyroscope bias;
///  2. gyroscope local mean: ‖mean_w(ω)‖ < gyr_bias_max — rejects slow constant-rate rotations that
///     pass test 1, while accepting a bias of norm up to gyr_bias_max (default 5 °/s, i.e. more than a
///     bias of 2 °/s on each of the three axes, 3.5 °/s in norm); set to +inf to disable;
///  3. accelerometer local spread: sqrt(mean_w ‖a − mean_w(a)‖²) < acc_threshold — on the vector, which
///     is stronger than the spread of |a| (it also sees rotations, which leave |a| unchanged) and equally
///     insensitive to accelerometer bias.
/// Windows containing a non-finite sample are not still. Runs of still samples shorter than
/// min_duration_s are dropped. Segments are conservative: at an abrupt motion/rest transition they
/// start/end up to window_s/2 inside the rest phase, so that they contain (almost) no motion sample.
struct ORIENT_API StillOptions {
  double min_duration_s = 1.0;                ///< minimum duration of a reported segment (s)
  double gyr_threshold = 0.05;                ///< gyroscope local spread threshold (rad/s)
  double acc_threshold = 0.2;                 ///< accelerometer local spread threshold (m/s²)
  double gyr_bias_max = 0.08726646259971647;  ///< largest tolerated local mean gyro norm (rad/s), 5 °/s
  double window_s = 0.2;                      ///< length of the centred local window (s)
};

/// Still (rest) phases of an IMU recording.
/// @param gyr_body  N×3 angular rate in the sensor frame (rad/s)
/// @param acc_body  N×3 specific force in the sensor frame (m/s²)
/// @param fs_hz     sample rate (Hz)
/// @return the still phases as [begin, end) sample ranges, increasing and disjoint.
/// @throws std::invalid_argument if the inputs are empty or of different lengths, fs_hz ≤ 0, or an
///         option is not positive (gyr_bias_max may be +inf).
[[nodiscard]] ORIENT_API std::vector<Segment> findStillSegments(
    const Eigen::Ref<const Eigen::MatrixX3d>& gyr_body, const Eigen::Ref<const Eigen::MatrixX3d>& acc_body,
    double fs_hz, const StillOptions& options = {});

// ------------------------------------------------------------------------------------------------
// Raw vs filtered comparison of one axis
// ------------------------------------------------------------------------------------------------

/// Options of compareAxis.
struct ORIENT_API CompareOptions {
  WelchOptions welch;               ///< PSD options
  Band band;                        ///< band of the noise-power reduction
  std::size_t histogram_bins = 64;  ///< number of histogram bins
  /// Use one common range (min/max over the raw and filtered samples) for both histograms, so that
  /// they can be overlaid; otherwise each histogram spans its own samples.
  bool histogram_common_range = true;
};

/// Raw vs filtered comparison of one signal axis (what `orient analyze` reports per axis).
struct ORIENT_API AxisComparison {
  Stats raw;                        ///< statistics of the raw samples analysed
  Stats filtered;                   ///< statistics of the filtered samples analysed
  double noise_reduction_db = 0.0;  ///< noisePowerReductionDb over options.band (dB)
  Psd psd_raw;                      ///< Welch PSD of the raw signal
  Psd psd_filtered;                 ///< Welch PSD of the filtered signal
  Histogram hist_raw;               ///< histogram of the raw samples analysed
  Histogram hist_filtered;          ///< histogram of the filtered samples analysed
};

/// Compare `raw` and `filtered` (same length, same units, sample rate fs_hz) over `segments`, or over
/// the whole signals if `segments` is empty. Statistics and histograms use the samples of the segments
/// (concatenated); PSDs are Welch-averaged across the segments.
/// @throws std::invalid_argument if the lengths differ, or as welchPsd / bandPower / histogram.
[[nodiscard]] ORIENT_API AxisComparison compareAxis(std::span<const double> raw,
                                                    std::span<const double> filtered, double fs_hz,
                                                    const CompareOptions& options = {},
                                                    std::span<const Segment> segments = {});

}  // namespace orient
