// orient — Welch PSD, histograms, statistics, still-phase detection and noise-power reduction.
#include "orient/analysis.hpp"

#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <memory>
#include <mutex>
#include <numbers>
#include <stdexcept>
#include <string>

#include "orient/errors.hpp"

namespace orient {
namespace {

[[noreturn]] void fail(const char* fn, const std::string& what) {
  throw std::invalid_argument(std::string("orient::") + fn + ": " + what);
}

void checkFs(const char* fn, double fs_hz) {
  if (!(std::isfinite(fs_hz) && fs_hz > 0.0)) {
    fail(fn, "sample rate must be finite and > 0 Hz (got " + std::to_string(fs_hz) + ")");
  }
}

// ---- FFTW wrapper ------------------------------------------------------------------------------

// The FFTW planner (plan creation/destruction) is not thread-safe; fftw_execute on a plan is.
std::mutex& fftwPlannerMutex() {
  static std::mutex m;
  return m;
}

struct FftwFree {
  void operator()(void* p) const { fftw_free(p); }
};

/// Real-to-complex FFT of a fixed length n, with its own aligned buffers.
class RealFft {
 public:
  explicit RealFft(std::size_t n)
      : n_(n),
        in_(static_cast<double*>(fftw_malloc(sizeof(double) * n))),
        out_(static_cast<fftw_complex*>(fftw_malloc(sizeof(fftw_complex) * (n / 2 + 1)))) {
    if (!in_ || !out_) throw std::bad_alloc();
    std::lock_guard<std::mutex> lock(fftwPlannerMutex());
    plan_ = fftw_plan_dft_r2c_1d(static_cast<int>(n), in_.get(), out_.get(), FFTW_ESTIMATE);
    if (!plan_) throw Error("orient::welchPsd: FFTW could not create a plan");
  }
  ~RealFft() {
    std::lock_guard<std::mutex> lock(fftwPlannerMutex());
    fftw_destroy_plan(plan_);
  }
  RealFft(const RealFft&) = delete;
  RealFft& operator=(const RealFft&) = delete;

  double* input() { return in_.get(); }
  void execute() { fftw_execute(plan_); }
  /// |X_k|² for k = 0 .. n/2.
  double power(std::size_t k) const {
    const fftw_complex& c = out_.get()[k];
    return c[0] * c[0] + c[1] * c[1];
  }
  std::size_t size() const { return n_; }

 private:
  std::size_t n_;
  std::unique_ptr<double, FftwFree> in_;
  std::unique_ptr<fftw_complex, FftwFree> out_;
  fftw_plan plan_ = nullptr;
};

std::vector<double> makeWindow(Window type, std::size_t n) {
  std::vector<double> w(n, 1.0);
  const double two_pi_over_n = 2.0 * std::numbers::pi / static_cast<double>(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double a = two_pi_over_n * static_cast<double>(i);
    switch (type) {
      case Window::Rectangular:
        break;
      case Window::Hann:
        w[i] = 0.5 - 0.5 * std::cos(a);
        break;
      case Window::Hamming:
        w[i] = 0.54 - 0.46 * std::cos(a);
        break;
      case Window::Blackman:
        w[i] = 0.42 - 0.5 * std::cos(a) + 0.08 * std::cos(2.0 * a);
        break;
    }
  }
  return w;
}

void checkWelchOptions(const WelchOptions& o) {
  if (o.segment_length < 2) fail("welchPsd", "segment_length must be >= 2 samples");
  if (!(o.overlap >= 0.0 && o.overlap < 1.0)) {
    fail("welchPsd", "overlap must be in [0, 1) (got " + std::to_string(o.overlap) + ")");
  }
}

/// Accumulates periodograms of windows of length nfft, then turns the sum into a one-sided PSD.
class WelchAccumulator {
 public:
  WelchAccumulator(std::size_t nfft, double fs_hz, const WelchOptions& o)
      : o_(o), fs_(fs_hz), fft_(nfft), window_(makeWindow(o.window, nfft)), sum_(nfft / 2 + 1, 0.0) {
    for (double v : window_) win_energy_ += v * v;
    hop_ = std::max<std::size_t>(
        1, static_cast<std::size_t>(std::lround(static_cast<double>(nfft) * (1.0 - o.overlap))));
  }

  /// Adds every full window of `x` (trailing samples that do not fill a window are not used).
  void addSignal(std::span<const double> x) {
    const std::size_t n = fft_.size();
    for (std::size_t start = 0; start + n <= x.size(); start += hop_) addWindow(x.subspan(start, n));
  }

  Psd finish() && {
    const std::size_t nfft = fft_.size();
    if (n_windows_ == 0) {
      fail("welchPsd",
           "no window without non-finite samples (" + std::to_string(n_skipped_) + " windows skipped)");
    }
    if (!(win_energy_ > 0.0)) fail("welchPsd", "window has zero energy for this segment length");
    Psd psd;
    psd.fs_hz = fs_;
    psd.nfft = nfft;
    psd.n_windows = n_windows_;
    psd.n_windows_skipped = n_skipped_;
    psd.freq_hz.resize(sum_.size());
    psd.density.resize(sum_.size());
    // Density scaling: |X_k|² / (fs Σw²), averaged over windows, doubled except DC and Nyquist.
    const double scale = 1.0 / (fs_ * win_energy_ * static_cast<double>(n_windows_));
    for (std::size_t k = 0; k < sum_.size(); ++k) {
      const bool unpaired = (k == 0) || (nfft % 2 == 0 && k == nfft / 2);
      psd.freq_hz[k] = static_cast<double>(k) * fs_ / static_cast<double>(nfft);
      psd.density[k] = sum_[k] * scale * (unpaired ? 1.0 : 2.0);
    }
    return psd;
  }

 private:
  void addWindow(std::span<const double> seg) {
    const std::size_t n = seg.size();
    double mean = 0.0;
    for (double v : seg) {
      if (!std::isfinite(v)) {
        ++n_skipped_;
        return;
      }
      mean += v;
    }
    mean = o_.detrend_mean ? mean / static_cast<double>(n) : 0.0;
    double* in = fft_.input();
    for (std::size_t i = 0; i < n; ++i) in[i] = (seg[i] - mean) * window_[i];
    fft_.execute();
    for (std::size_t k = 0; k < sum_.size(); ++k) sum_[k] += fft_.power(k);
    ++n_windows_;
  }

  WelchOptions o_;
  double fs_;
  RealFft fft_;
  std::vector<double> window_;
  std::vector<double> sum_;
  double win_energy_ = 0.0;
  std::size_t hop_ = 1;
  std::size_t n_windows_ = 0;
  std::size_t n_skipped_ = 0;
};

std::vector<double> gather(std::span<const double> x, std::span<const Segment> segments) {
  std::vector<double> out;
  std::size_t total = 0;
  for (const Segment& s : segments) total += s.size();
  out.reserve(total);
  for (const Segment& s : segments) out.insert(out.end(), x.begin() + s.begin, x.begin() + s.end);
  return out;
}

void checkSegments(const char* fn, std::span<const Segment> segments, std::size_t n) {
  for (const Segment& s : segments) {
    if (s.end > n || s.begin >= s.end) {
      fail(fn, "segment [" + std::to_string(s.begin) + ", " + std::to_string(s.end) +
                   ") is empty or outside the signal of " + std::to_string(n) + " samples");
    }
  }
}

double reductionDb(const Psd& raw, const Psd& filtered, const Band& band) {
  const double p_raw = bandPower(raw, band);
  const double p_filt = bandPower(filtered, band);
  if (p_filt == 0.0)
    return p_raw == 0.0 ? std::numeric_limits<double>::quiet_NaN() : std::numeric_limits<double>::infinity();
  return 10.0 * std::log10(p_raw / p_filt);
}

}  // namespace

// ---- statistics -------------------------------------------------------------------------------

Stats computeStats(std::span<const double> x) {
  if (x.empty()) fail("computeStats", "input is empty");
  Stats s;
  // Two passes (mean, then centred sum of squares) for accuracy with large offsets such as gravity.
  double sum = 0.0;
  s.min = std::numeric_limits<double>::infinity();
  s.max = -std::numeric_limits<double>::infinity();
  for (double v : x) {
    if (!std::isfinite(v)) {
      ++s.n_nonfinite;
      continue;
    }
    ++s.n;
    sum += v;
    s.min = std::min(s.min, v);
    s.max = std::max(s.max, v);
  }
  if (s.n == 0) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    s.mean = s.std = s.rms = s.min = s.max = nan;
    return s;
  }
  const double n = static_cast<double>(s.n);
  s.mean = sum / n;
  double ss = 0.0;
  for (double v : x) {
    if (std::isfinite(v)) ss += (v - s.mean) * (v - s.mean);
  }
  s.std = std::sqrt(ss / n);
  s.rms = std::sqrt(s.mean * s.mean + ss / n);
  return s;
}

// ---- PSD ---------------------------------------------------------------------------------------

Psd welchPsd(std::span<const double> x, double fs_hz, const WelchOptions& options) {
  if (x.empty()) fail("welchPsd", "input is empty");
  if (x.size() < 2) fail("welchPsd", "need at least 2 samples");
  checkFs("welchPsd", fs_hz);
  checkWelchOptions(options);
  const std::size_t nfft = std::min(options.segment_length, x.size());
  WelchAccumulator acc(nfft, fs_hz, options);
  acc.addSignal(x);
  return std::move(acc).finish();
}

Psd welchPsd(std::span<const double> x, double fs_hz, std::span<const Segment> segments,
             const WelchOptions& options) {
  if (x.empty()) fail("welchPsd", "input is empty");
  if (segments.empty()) fail("welchPsd", "no segments given");
  checkFs("welchPsd", fs_hz);
  checkWelchOptions(options);
  checkSegments("welchPsd", segments, x.size());
  std::size_t shortest = x.size();
  for (const Segment& s : segments) shortest = std::min(shortest, s.size());
  if (shortest < 2) fail("welchPsd", "every segment needs at least 2 samples");
  const std::size_t nfft = std::min(options.segment_length, shortest);
  WelchAccumulator acc(nfft, fs_hz, options);
  for (const Segment& s : segments) acc.addSignal(x.subspan(s.begin, s.size()));
  return std::move(acc).finish();
}

double toDb(double p) { return 10.0 * std::log10(p); }

std::vector<double> toDb(std::span<const double> p) {
  std::vector<double> out(p.size());
  std::transform(p.begin(), p.end(), out.begin(), [](double v) { return toDb(v); });
  return out;
}

double bandPower(const Psd& psd, const Band& band) {
  if (psd.density.empty() || psd.density.size() != psd.freq_hz.size()) {
    fail("bandPower", "PSD is empty or inconsistent");
  }
  const double nyquist = psd.fs_hz / 2.0;
  const double lo = band.lo_hz;
  const double hi = std::min(band.hi_hz, nyquist);
  if (!(lo >= 0.0) || !(hi >= lo)) {
    fail("bandPower", "invalid band [" + std::to_string(band.lo_hz) + ", " + std::to_string(band.hi_hz) +
                          "] Hz for fs/2 = " + std::to_string(nyquist) + " Hz (need 0 <= lo <= hi)");
  }
  // A small tolerance so that band edges given exactly on a bin frequency include that bin.
  const double tol = 1e-9 * psd.resolutionHz();
  double sum = 0.0;
  std::size_t used = 0;
  for (std::size_t k = 0; k < psd.density.size(); ++k) {
    const double f = psd.freq_hz[k];
    if (f >= lo - tol && f <= hi + tol) {
      sum += psd.density[k];
      ++used;
    }
  }
  if (used == 0) {
    fail("bandPower", "no PSD bin within [" + std::to_string(lo) + ", " + std::to_string(hi) +
                          "] Hz (resolution " + std::to_string(psd.resolutionHz()) + " Hz)");
  }
  return sum * psd.resolutionHz();
}

double noisePowerReductionDb(std::span<const double> raw, std::span<const double> filtered, double fs_hz,
                             const Band& band, const WelchOptions& options) {
  if (raw.size() != filtered.size()) fail("noisePowerReductionDb", "raw and filtered lengths differ");
  return reductionDb(welchPsd(raw, fs_hz, options), welchPsd(filtered, fs_hz, options), band);
}

double noisePowerReductionDb(std::span<const double> raw, std::span<const double> filtered, double fs_hz,
                             std::span<const Segment> segments, const Band& band,
                             const WelchOptions& options) {
  if (raw.size() != filtered.size()) fail("noisePowerReductionDb", "raw and filtered lengths differ");
  return reductionDb(welchPsd(raw, fs_hz, segments, options), welchPsd(filtered, fs_hz, segments, options),
                     band);
}

// ---- histogram ----------------------------------------------------------------------------------

Histogram histogram(std::span<const double> x, std::size_t bins,
                    std::optional<std::pair<double, double>> range) {
  if (x.empty()) fail("histogram", "input is empty");
  if (bins == 0) fail("histogram", "bins must be > 0");
  Histogram h;
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  for (double v : x) {
    if (std::isfinite(v)) {
      ++h.n_finite;
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    } else {
      ++h.n_nonfinite;
    }
  }
  if (range) {
    lo = range->first;
    hi = range->second;
    if (!(std::isfinite(lo) && std::isfinite(hi) && lo < hi)) {
      fail("histogram", "range must be finite with lo < hi (got [" + std::to_string(lo) + ", " +
                            std::to_string(hi) + "])");
    }
  } else {
    if (h.n_finite == 0) fail("histogram", "no finite sample to derive a range from");
    if (lo == hi) {
      lo -= 0.5;
      hi += 0.5;
    }
  }
  const double width = (hi - lo) / static_cast<double>(bins);
  h.edges.resize(bins + 1);
  for (std::size_t i = 0; i <= bins; ++i) h.edges[i] = lo + width * static_cast<double>(i);
  h.edges.back() = hi;
  h.counts.assign(bins, 0);
  std::size_t binned = 0;
  for (double v : x) {
    if (!std::isfinite(v)) continue;
    if (v < lo) {
      ++h.n_below;
      continue;
    }
    if (v > hi) {
      ++h.n_above;
      continue;
    }
    auto idx = static_cast<std::size_t>((v - lo) / width);
    idx = std::min(idx, bins - 1);
    // Guard against rounding putting v on the wrong side of an edge.
    while (idx > 0 && v < h.edges[idx]) --idx;
    while (idx + 1 < bins && v >= h.edges[idx + 1]) ++idx;
    ++h.counts[idx];
    ++binned;
  }
  h.density.assign(bins, 0.0);
  if (binned > 0) {
    for (std::size_t i = 0; i < bins; ++i) {
      h.density[i] = static_cast<double>(h.counts[i]) / (static_cast<double>(binned) * width);
    }
  }
  return h;
}

// ---- still segments -----------------------------------------------------------------------------

namespace {

/// Centred moving mean and spread sqrt(mean‖v − mean(v)‖²) of an N×3 signal over [i−h, i+h] (clipped
/// to the signal), via prefix sums of the signal minus a reference (for numerical accuracy).
/// Also flags windows that contain a non-finite row.
struct LocalSpread {
  std::vector<Eigen::Vector3d> mean;
  std::vector<double> spread;
  std::vector<bool> invalid;
};

LocalSpread localSpread(const Eigen::Ref<const Eigen::MatrixX3d>& v, std::size_t h) {
  const auto n = static_cast<std::size_t>(v.rows());
  Eigen::Vector3d ref = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    if (v.row(static_cast<Eigen::Index>(i)).allFinite()) {
      ref = v.row(static_cast<Eigen::Index>(i)).transpose();
      break;
    }
  }
  std::vector<Eigen::Vector3d> s1(n + 1, Eigen::Vector3d::Zero());
  std::vector<double> s2(n + 1, 0.0);
  std::vector<std::size_t> bad(n + 1, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d row = v.row(static_cast<Eigen::Index>(i)).transpose();
    const bool ok = row.allFinite();
    const Eigen::Vector3d d = ok ? Eigen::Vector3d(row - ref) : Eigen::Vector3d::Zero();
    s1[i + 1] = s1[i] + d;
    s2[i + 1] = s2[i] + d.squaredNorm();
    bad[i + 1] = bad[i] + (ok ? 0 : 1);
  }
  LocalSpread out;
  out.mean.resize(n);
  out.spread.resize(n);
  out.invalid.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t a = i >= h ? i - h : 0;
    const std::size_t b = std::min(n, i + h + 1);
    const double cnt = static_cast<double>(b - a);
    const Eigen::Vector3d m = (s1[b] - s1[a]) / cnt;
    const double var = (s2[b] - s2[a]) / cnt - m.squaredNorm();
    out.mean[i] = m + ref;
    out.spread[i] = std::sqrt(std::max(0.0, var));
    out.invalid[i] = bad[b] != bad[a];
  }
  return out;
}

}  // namespace

std::vector<Segment> findStillSegments(const Eigen::Ref<const Eigen::MatrixX3d>& gyr_body,
                                       const Eigen::Ref<const Eigen::MatrixX3d>& acc_body, double fs_hz,
                                       const StillOptions& options) {
  const char* fn = "findStillSegments";
  if (gyr_body.rows() == 0 || acc_body.rows() == 0) fail(fn, "input is empty");
  if (gyr_body.rows() != acc_body.rows()) fail(fn, "gyroscope and accelerometer lengths differ");
  checkFs(fn, fs_hz);
  const auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(options.min_duration_s) || !positive(options.gyr_threshold) ||
      !positive(options.acc_threshold) || !positive(options.window_s) || !(options.gyr_bias_max > 0.0)) {
    fail(fn,
         "options min_duration_s, gyr_threshold, acc_threshold, window_s must be finite and > 0, "
         "gyr_bias_max > 0");
  }
  const auto n = static_cast<std::size_t>(gyr_body.rows());
  const auto h = static_cast<std::size_t>(std::max(1L, std::lround(options.window_s * fs_hz / 2.0)));
  const auto min_len = static_cast<std::size_t>(std::max(1L, std::lround(options.min_duration_s * fs_hz)));

  const LocalSpread g = localSpread(gyr_body, h);
  const LocalSpread a = localSpread(acc_body, h);

  std::vector<Segment> out;
  std::size_t run_start = 0;
  bool in_run = false;
  for (std::size_t i = 0; i <= n; ++i) {
    const bool still = i < n && !g.invalid[i] && !a.invalid[i] && g.spread[i] < options.gyr_threshold &&
                       g.mean[i].norm() < options.gyr_bias_max && a.spread[i] < options.acc_threshold;
    if (still && !in_run) {
      run_start = i;
      in_run = true;
    } else if (!still && in_run) {
      if (i - run_start >= min_len) out.push_back({run_start, i});
      in_run = false;
    }
  }
  return out;
}

// ---- comparison ---------------------------------------------------------------------------------

AxisComparison compareAxis(std::span<const double> raw, std::span<const double> filtered, double fs_hz,
                           const CompareOptions& options, std::span<const Segment> segments) {
  const char* fn = "compareAxis";
  if (raw.empty() || filtered.empty()) fail(fn, "input is empty");
  if (raw.size() != filtered.size()) fail(fn, "raw and filtered lengths differ");
  checkFs(fn, fs_hz);
  AxisComparison c;
  std::vector<double> raw_sel;
  std::vector<double> filt_sel;
  if (segments.empty()) {
    raw_sel.assign(raw.begin(), raw.end());
    filt_sel.assign(filtered.begin(), filtered.end());
    c.psd_raw = welchPsd(raw, fs_hz, options.welch);
    c.psd_filtered = welchPsd(filtered, fs_hz, options.welch);
  } else {
    checkSegments(fn, segments, raw.size());
    raw_sel = gather(raw, segments);
    filt_sel = gather(filtered, segments);
    c.psd_raw = welchPsd(raw, fs_hz, segments, options.welch);
    c.psd_filtered = welchPsd(filtered, fs_hz, segments, options.welch);
  }
  c.noise_reduction_db = reductionDb(c.psd_raw, c.psd_filtered, options.band);
  c.raw = computeStats(raw_sel);
  c.filtered = computeStats(filt_sel);
  std::optional<std::pair<double, double>> range;
  if (options.histogram_common_range) {
    const bool rf = c.raw.n > 0;
    const bool ff = c.filtered.n > 0;
    if (rf || ff) {
      double lo = std::min(rf ? c.raw.min : c.filtered.min, ff ? c.filtered.min : c.raw.min);
      double hi = std::max(rf ? c.raw.max : c.filtered.max, ff ? c.filtered.max : c.raw.max);
      if (lo == hi) {
        lo -= 0.5;
        hi += 0.5;
      }
      range = std::make_pair(lo, hi);
    }
  }
  c.hist_raw = histogram(raw_sel, options.histogram_bins, range);
  c.hist_filtered = histogram(filt_sel, options.histogram_bins, range);
  return c;
}

}  // namespace orient
