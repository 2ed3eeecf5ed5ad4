// orient — §5 analyses of one recording (see include/orient/report.hpp for what is computed and what
// "filtered" means for each sensor).
#include "orient/report.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <limits>
#include <nlohmann/json.hpp>
#include <ostream>
#include <sstream>
#include <stdexcept>

#include "orient/filter.hpp"

namespace orient {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr const char* kAxisNames[3] = {"x", "y", "z"};

using ojson = nlohmann::ordered_json;

void checkRecording(const Recording& rec) {
  const std::size_t n = rec.size();
  if (n == 0) throw std::invalid_argument("runEkf21Trace: empty recording");
  if (static_cast<std::size_t>(rec.gyr_body.rows()) != n ||
      static_cast<std::size_t>(rec.acc_body.rows()) != n ||
      (rec.has_mag && static_cast<std::size_t>(rec.mag_body.rows()) != n)) {
    throw std::invalid_argument("runEkf21Trace: the recording's time and sensor matrices differ in length");
  }
}

/// Run the Ekf21 family over `rec` (AnyFilter) — the compact model, or Paper21 with `p21` when
/// params.model is paper21 — calling `visit(i, filter)` after every sample with the concrete filter
/// (the traces read its covariance layout; visit takes either type).
template <typename Visit>
void runFilter(const Recording& rec, const Ekf21Params& params, const Paper21Params& p21,
               const std::optional<Quat<double>>& q0, double q0_sigma_rad, Visit&& visit) {
  checkRecording(rec);
  FilterConfig config;
  config.ekf = params;
  config.paper21 = p21;
  AnyFilter filter(config);
  if (q0) filter.setInitialOrientation(q0->normalized(), q0_sigma_rad);
  const FilterRows rows{rec.gyr_body.data(), rec.acc_body.data(), rec.has_mag ? rec.mag_body.data() : nullptr,
                        rec.t.data(),        rec.size(),          rec.fs_hz > 0 ? 1.0 / rec.fs_hz : 0.01};
  if (const Paper21d* paper = filter.paper21()) {
    filter.updateRows(rows, [&](std::size_t i) { visit(i, *paper); });
  } else {
    const Ekf21d& ekf = *filter.ekf21();
    filter.updateRows(rows, [&](std::size_t i) { visit(i, ekf); });
  }
}

/// Standard deviations of x_g, x_a, x_m from the filter's covariance.
std::array<Vec3<double>, 3> biasSigmas(const Ekf21d& f) {
  const auto& P = f.covariance();
  std::array<Vec3<double>, 3> s;
  for (int b = 0; b < 3; ++b)
    for (int k = 0; k < 3; ++k) s[b](k) = std::sqrt(std::max(0.0, P(3 + 3 * b + k, 3 + 3 * b + k)));
  return s;
}

std::array<Vec3<double>, 3> biasSigmas(const Paper21d& f) {
  const auto& P = f.covariance21();
  std::array<Vec3<double>, 3> s;
  const int first[3] = {Paper21d::kBiasGyr, Paper21d::kBiasAcc, Paper21d::kBiasMag};
  for (int b = 0; b < 3; ++b)
    for (int k = 0; k < 3; ++k) s[b](k) = std::sqrt(std::max(0.0, P(first[b] + k, first[b] + k)));
  return s;
}

std::vector<double> column(const MatX3RowMajor& m, int k) {
  std::vector<double> out;
  out.reserve(static_cast<std::size_t>(m.rows()));
  for (Eigen::Index i = 0; i < m.rows(); ++i) out.push_back(m(i, k));
  return out;
}

double meanSquare(std::span<const double> x, const std::vector<Segment>& segs) {
  double s = 0;
  std::size_t n = 0;
  for (const Segment& seg : segs) {
    for (std::size_t i = seg.begin; i < seg.end; ++i) {
      if (std::isfinite(x[i])) {
        s += x[i] * x[i];
        ++n;
      }
    }
  }
  return n > 0 ? s / static_cast<double>(n) : kNaN;
}

AnalysisScope analyzeScope(const Recording& rec, const FilterTrace& tr, std::vector<Segment> segs,
                           const AnalysisOptions& opt, const Band& band) {
  AnalysisScope scope;
  scope.segments = std::move(segs);
  for (const Segment& s : scope.segments) {
    scope.samples += s.size();
    const double tb = rec.t[s.begin] - rec.t.front();
    const double te =
        s.end < rec.size() ? rec.t[s.end] - rec.t.front() : rec.t.back() - rec.t.front() + 1.0 / rec.fs_hz;
    scope.segments_time_s.push_back({tb, te});
  }
  if (scope.segments.empty() || scope.samples < 2) return scope;
  const MatX3RowMajor* raw[3] = {&rec.gyr_body, &rec.acc_body, &rec.mag_body};
  const MatX3RowMajor* filt[3] = {&tr.rate_body, &tr.lin_acc_body, &tr.field_body};
  CompareOptions co = opt.compare;
  co.band = band;
  for (int s = 0; s < 3; ++s) {
    if (s == 2 && !rec.has_mag) continue;
    for (int k = 0; k < 3; ++k) {
      const std::vector<double> r = column(*raw[s], k);
      const std::vector<double> f = column(*filt[s], k);
      AxisAnalysis& ax = scope.sensors[static_cast<std::size_t>(s)][static_cast<std::size_t>(k)];
      ax.cmp = compareAxis(r, f, rec.fs_hz, co, scope.segments);
      ax.band_power_raw = bandPower(ax.cmp.psd_raw, band);
      ax.band_power_filtered = bandPower(ax.cmp.psd_filtered, band);
      const double msr = meanSquare(r, scope.segments);
      const double msf = meanSquare(f, scope.segments);
      ax.power_reduction_db =
          msf > 0 ? 10.0 * std::log10(msr / msf) : std::numeric_limits<double>::infinity();
    }
  }
  scope.valid = true;
  return scope;
}

ojson statsJson(const Stats& s) {
  return ojson{{"mean", s.mean},
               {"std", s.std},
               {"rms", s.rms},
               {"min", s.min},
               {"max", s.max},
               {"n", s.n},
               {"n_nonfinite", s.n_nonfinite}};
}

ojson axisJson(const AxisAnalysis& a, bool with_series) {
  ojson j;
  j["noise_reduction_db"] = a.cmp.noise_reduction_db;
  j["power_reduction_db"] = a.power_reduction_db;
  j["band_power_raw"] = a.band_power_raw;
  j["band_power_filtered"] = a.band_power_filtered;
  j["raw"] = statsJson(a.cmp.raw);
  j["filtered"] = statsJson(a.cmp.filtered);
  if (with_series) {
    j["psd"] = ojson{{"freq_hz", a.cmp.psd_raw.freq_hz},
                     {"raw_db", toDb(a.cmp.psd_raw.density)},
                     {"filtered_db", toDb(a.cmp.psd_filtered.density)},
                     {"nfft", a.cmp.psd_raw.nfft},
                     {"windows", a.cmp.psd_raw.n_windows}};
    j["histogram"] = ojson{{"raw_edges", a.cmp.hist_raw.edges},
                           {"raw_counts", a.cmp.hist_raw.counts},
                           {"filtered_edges", a.cmp.hist_filtered.edges},
                           {"filtered_counts", a.cmp.hist_filtered.counts}};
  }
  return j;
}

const char* windowName(Window w) {
  switch (w) {
    case Window::Rectangular:
      return "rectangular";
    case Window::Hann:
      return "hann";
    case Window::Hamming:
      return "hamming";
    case Window::Blackman:
      return "blackman";
  }
  return "?";
}

std::string fmtDouble(double v, int prec) {
  if (!std::isfinite(v)) return std::isnan(v) ? "nan" : (v > 0 ? "inf" : "-inf");
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", prec, v);
  return buf;
}

void checkStream(std::ostream& out, const char* what) {
  if (!out) throw IoError("<output>", std::string(what) + ": write failed");
}

}  // namespace

// ------------------------------------------------------------------------------------------------

double estimateSampleRate(std::span<const double> t) {
  if (t.size() < 2) throw DataError("<input>", "need at least 2 samples to find the sample rate");
  std::vector<double> d(t.size() - 1);
  for (std::size_t i = 0; i + 1 < t.size(); ++i) d[i] = t[i + 1] - t[i];
  auto mid = d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2);
  std::nth_element(d.begin(), mid, d.end());
  const double med = *mid;
  if (!(med > 0) || !std::isfinite(med)) {
    throw DataError("<input>",
                    "time stamps do not increase: median sample period " + fmtDouble(med, 6) + " s");
  }
  return 1.0 / med;
}

Recording makeRecording(std::span<const ImuSample> samples, const std::string& name) {
  if (samples.size() < 2)
    throw DataError(name, "need at least 2 samples, got " + std::to_string(samples.size()));
  Recording r;
  const auto n = static_cast<Eigen::Index>(samples.size());
  r.t.resize(samples.size());
  r.gyr_body.resize(n, 3);
  r.acc_body.resize(n, 3);
  r.mag_body.resize(n, 3);
  r.has_mag = std::all_of(samples.begin(), samples.end(), [](const ImuSample& s) { return s.has_mag; });
  for (Eigen::Index i = 0; i < n; ++i) {
    const ImuSample& s = samples[static_cast<std::size_t>(i)];
    r.t[static_cast<std::size_t>(i)] = s.t;
    r.gyr_body.row(i) = s.gyr_body.transpose();
    r.acc_body.row(i) = s.acc_body.transpose();
    if (r.has_mag) {
      r.mag_body.row(i) = s.mag_body.transpose();
    } else {
      r.mag_body.row(i).setConstant(kNaN);
    }
  }
  try {
    r.fs_hz = estimateSampleRate(r.t);
  } catch (const DataError& e) {
    throw DataError(name, e.message());
  }
  return r;
}

FilterTrace runEkf21Trace(const Recording& rec, const Ekf21Params& params,
                          const std::optional<Quat<double>>& q0, double q0_sigma_rad) {
  return runEkf21Trace(rec, params, Paper21Params{}, q0, q0_sigma_rad);
}

FilterTrace runEkf21Trace(const Recording& rec, const Ekf21Params& params, const Paper21Params& p21,
                          const std::optional<Quat<double>>& q0, double q0_sigma_rad) {
  FilterTrace tr;
  const auto n = static_cast<Eigen::Index>(rec.size());
  tr.quat.resize(n, 4);
  for (MatX3RowMajor* m : {&tr.euler_deg, &tr.rate_body, &tr.lin_acc_body, &tr.field_body, &tr.bias_gyr,
                           &tr.bias_acc, &tr.bias_mag, &tr.sigma_gyr, &tr.sigma_acc, &tr.sigma_mag}) {
    m->resize(n, 3);
  }
  tr.flags.resize(rec.size());
  runFilter(rec, params, p21, q0, q0_sigma_rad, [&](std::size_t iu, const auto& f) {
    const auto i = static_cast<Eigen::Index>(iu);
    tr.quat.row(i) = toWxyz(f.quaternion()).transpose();
    tr.euler_deg.row(i) = f.eulerRad().transpose() * rad2deg(1.0);
    tr.rate_body.row(i) = f.rate().transpose();
    tr.lin_acc_body.row(i) = f.linAcc().transpose();
    if (rec.has_mag) {
      tr.field_body.row(i) = f.field().transpose();
    } else {
      tr.field_body.row(i).setConstant(kNaN);
    }
    tr.bias_gyr.row(i) = f.gyrBias().transpose();
    tr.bias_acc.row(i) = f.accBias().transpose();
    tr.bias_mag.row(i) = f.magBias().transpose();
    const std::array<Vec3<double>, 3> sigma = biasSigmas(f);
    tr.sigma_gyr.row(i) = sigma[0].transpose();
    tr.sigma_acc.row(i) = sigma[1].transpose();
    tr.sigma_mag.row(i) = sigma[2].transpose();
    tr.flags[iu] = f.flags();
  });
  return tr;
}

// ------------------------------------------------------------------------------------------------

const char* sensorName(SensorKind s) noexcept {
  switch (s) {
    case SensorKind::Gyr:
      return "gyr";
    case SensorKind::Acc:
      return "acc";
    case SensorKind::Mag:
      return "mag";
  }
  return "?";
}

const char* sensorUnit(SensorKind s) noexcept {
  switch (s) {
    case SensorKind::Gyr:
      return "rad/s";
    case SensorKind::Acc:
      return "m/s^2";
    case SensorKind::Mag:
      return "uT";
  }
  return "?";
}

AnalysisResult analyzeRecording(const Recording& rec, const FilterTrace& trace,
                                const AnalysisOptions& options) {
  const std::size_t n = rec.size();
  if (trace.size() != n || static_cast<std::size_t>(trace.rate_body.rows()) != n) {
    throw std::invalid_argument("analyzeRecording: the trace has " + std::to_string(trace.size()) +
                                " samples, the recording " + std::to_string(n));
  }
  if (n < 4)
    throw std::invalid_argument("analyzeRecording: recording too short (" + std::to_string(n) + " samples)");
  if (!(options.skip_s >= 0)) throw std::invalid_argument("analyzeRecording: skip_s must be >= 0");
  AnalysisResult res;
  res.fs_hz = rec.fs_hz;
  res.samples = n;
  res.duration_s = rec.t.back() - rec.t.front();
  res.has_mag = rec.has_mag;
  res.options = options;
  res.band = options.compare.band;
  res.band.hi_hz = std::min(res.band.hi_hz, rec.fs_hz / 2.0);

  std::size_t k0 = 0;
  while (k0 < n && rec.t[k0] - rec.t.front() < options.skip_s) ++k0;
  if (n - k0 < 4) throw std::invalid_argument("analyzeRecording: skip_s leaves fewer than 4 samples");

  // Still stretches on the raw gyroscope / accelerometer, clipped to the analysed range.
  const Eigen::MatrixX3d gyr = rec.gyr_body;
  const Eigen::MatrixX3d acc = rec.acc_body;
  std::vector<Segment> still;
  const auto min_len = static_cast<std::size_t>(std::max(2.0, options.still.min_duration_s * rec.fs_hz));
  for (Segment s : findStillSegments(gyr, acc, rec.fs_hz, options.still)) {
    s.begin = std::max(s.begin, k0);
    if (s.end > s.begin && s.size() >= min_len) still.push_back(s);
  }
  res.still = analyzeScope(rec, trace, still, options, res.band);
  res.whole = analyzeScope(rec, trace, {Segment{k0, n}}, options, res.band);
  return res;
}

std::string analysisJson(const AnalysisResult& r, bool with_series, int indent) {
  ojson j;
  j["fs_hz"] = r.fs_hz;
  j["samples"] = r.samples;
  j["duration_s"] = r.duration_s;
  j["skip_s"] = r.options.skip_s;
  j["band_hz"] = ojson::array({r.band.lo_hz, r.band.hi_hz});
  j["welch"] = ojson{{"segment_length", r.options.compare.welch.segment_length},
                     {"overlap", r.options.compare.welch.overlap},
                     {"window", windowName(r.options.compare.welch.window)},
                     {"detrend_mean", r.options.compare.welch.detrend_mean}};
  ojson segs = ojson::array();
  for (const auto& s : r.still.segments_time_s) segs.push_back(ojson::array({s[0], s[1]}));
  j["still_segments_s"] = segs;
  j["still_samples"] = r.still.samples;
  j["definitions"] = ojson{
      {"gyr", "raw = gyroscope (rad/s); filtered = omega = gyr - x_g (eq. 21)"},
      {"acc",
       "raw = accelerometer (m/s^2); filtered = a = acc - x_a - R^T (0,0,g), linear acceleration (eq. 23)"},
      {"mag", "raw = magnetometer (uT); filtered = m = mag - x_m (eq. 25)"},
      {"noise_reduction_db",
       "10 log10(band power raw / band power filtered), Welch PSDs with per-window mean removed, over "
       "band_hz"},
      {"power_reduction_db", "10 log10(mean(raw^2) / mean(filtered^2)), DC (bias, gravity) included"}};
  for (int s = 0; s < 3; ++s) {
    const char* name = sensorName(static_cast<SensorKind>(s));
    if (s == 2 && !r.has_mag) {
      j[name] = nullptr;
      continue;
    }
    ojson js;
    for (int k = 0; k < 3; ++k) {
      const auto su = static_cast<std::size_t>(s);
      const auto ku = static_cast<std::size_t>(k);
      ojson ja;
      const bool use_still = r.still.valid;
      const AxisAnalysis& main = use_still ? r.still.sensors[su][ku] : r.whole.sensors[su][ku];
      ja["noise_reduction_db"] = main.cmp.noise_reduction_db;
      ja["power_reduction_db"] = main.power_reduction_db;
      ja["scope"] = use_still ? "still" : "whole";
      ja["still"] = r.still.valid ? axisJson(r.still.sensors[su][ku], with_series) : ojson(nullptr);
      ja["whole"] = r.whole.valid ? axisJson(r.whole.sensors[su][ku], with_series) : ojson(nullptr);
      js[kAxisNames[k]] = std::move(ja);
    }
    j[name] = std::move(js);
  }
  return j.dump(indent);
}

std::string formatAnalysisTable(const AnalysisResult& r) {
  std::string out;
  char line[256];
  std::snprintf(
      line, sizeof line,
      "fs %.3f Hz, %zu samples (%.1f s), band [%.3g, %.4g] Hz, still: %zu samples in %zu stretches\n",
      r.fs_hz, r.samples, r.duration_s, r.band.lo_hz, r.band.hi_hz, r.still.samples, r.still.segments.size());
  out.append(line);
  std::snprintf(line, sizeof line, "%-4s %-4s %14s %14s %14s %14s %12s %12s\n", "sens", "axis",
                "noise_still_dB", "noise_whole_dB", "power_still_dB", "power_whole_dB", "std_raw",
                "std_filt");
  out.append(line);
  for (int s = 0; s < 3; ++s) {
    if (s == 2 && !r.has_mag) continue;
    for (int k = 0; k < 3; ++k) {
      const auto su = static_cast<std::size_t>(s);
      const auto ku = static_cast<std::size_t>(k);
      const AxisAnalysis& st = r.still.sensors[su][ku];
      const AxisAnalysis& wh = r.whole.sensors[su][ku];
      const AxisAnalysis& main = r.still.valid ? st : wh;
      std::snprintf(line, sizeof line, "%-4s %-4s %14s %14s %14s %14s %12.4g %12.4g\n",
                    sensorName(static_cast<SensorKind>(s)), kAxisNames[k],
                    r.still.valid ? fmtDouble(st.cmp.noise_reduction_db, 2).c_str() : "-",
                    fmtDouble(wh.cmp.noise_reduction_db, 2).c_str(),
                    r.still.valid ? fmtDouble(st.power_reduction_db, 2).c_str() : "-",
                    fmtDouble(wh.power_reduction_db, 2).c_str(), main.cmp.raw.std, main.cmp.filtered.std);
      out.append(line);
    }
  }
  return out;
}

namespace {

/// The trace's inputs (writeTraceCsv): the recording, the filter trace, optional error series and
/// reference orientations.
struct TraceInputs {
  const Recording& rec;
  const FilterTrace& tr;
  const ErrorSeries* errors;
  std::span<const std::uint8_t> error_mask;
  std::span<const Quat<double>> reference;
};

/// Every series has the recording's length (`what` names the caller in the messages).
void checkTraceLengths(const std::string& w, const TraceInputs& in, std::size_t stride) {
  const std::size_t n = in.rec.size();
  if (stride == 0) throw std::invalid_argument(w + ": stride must be >= 1");
  if (in.tr.size() != n) throw std::invalid_argument(w + ": trace and recording differ in length");
  if (in.errors && in.errors->size() != n) throw std::invalid_argument(w + ": error series length differs");
  if (in.errors && !in.error_mask.empty() && in.error_mask.size() != n) {
    throw std::invalid_argument(w + ": error mask length differs");
  }
  if (!in.reference.empty() && in.reference.size() != n)
    throw std::invalid_argument(w + ": reference length differs");
}

constexpr const char* kTraceGroups[] = {"gyr",      "acc",       "mag",       "rate",
                                        "lin_acc",  "field",     "bias_gyr",  "bias_acc",
                                        "bias_mag", "sigma_gyr", "sigma_acc", "sigma_mag"};

/// The trace's column names.
std::vector<std::string> traceColumns(const TraceInputs& in) {
  std::vector<std::string> cols{"t"};
  const auto axes = [&](int g) {
    for (const char* a : kAxisNames) cols.push_back(std::string(kTraceGroups[g]).append("_").append(a));
  };
  for (int g = 0; g < 6; ++g) axes(g);
  for (const char* c : {"qw", "qx", "qy", "qz", "roll_deg", "pitch_deg", "yaw_deg"}) cols.emplace_back(c);
  for (int g = 6; g < 12; ++g) axes(g);
  cols.emplace_back("flags");
  if (in.errors) {
    for (const char* c : {"err_total_deg", "err_heading_deg", "err_inclination_deg", "err_mask"})
      cols.emplace_back(c);
  }
  if (!in.reference.empty()) {
    for (const char* c :
         {"ref_qw", "ref_qx", "ref_qy", "ref_qz", "ref_roll_deg", "ref_pitch_deg", "ref_yaw_deg"})
      cols.emplace_back(c);
  }
  return cols;
}

/// Row iu of the trace into `row` (traceColumns() order); returns the number of values written.
std::size_t traceRow(const TraceInputs& in, std::size_t iu, std::vector<double>& row) {
  const Recording& rec = in.rec;
  const FilterTrace& tr = in.tr;
  const MatX3RowMajor* m1[6] = {&rec.gyr_body, &rec.acc_body,    &rec.mag_body,
                                &tr.rate_body, &tr.lin_acc_body, &tr.field_body};
  const MatX3RowMajor* m2[6] = {&tr.bias_gyr,  &tr.bias_acc,  &tr.bias_mag,
                                &tr.sigma_gyr, &tr.sigma_acc, &tr.sigma_mag};
  const auto i = static_cast<Eigen::Index>(iu);
  std::size_t c = 0;
  row[c++] = rec.t[iu];
  for (const MatX3RowMajor* m : m1) {
    for (int k = 0; k < 3; ++k) row[c++] = (*m)(i, k);
  }
  for (int k = 0; k < 4; ++k) row[c++] = tr.quat(i, k);
  for (int k = 0; k < 3; ++k) row[c++] = tr.euler_deg(i, k);
  for (const MatX3RowMajor* m : m2) {
    for (int k = 0; k < 3; ++k) row[c++] = (*m)(i, k);
  }
  row[c++] = static_cast<double>(tr.flags[iu]);
  if (in.errors) {
    row[c++] = in.errors->total_deg[iu];
    row[c++] = in.errors->heading_deg[iu];
    row[c++] = in.errors->inclination_deg[iu];
    row[c++] = in.error_mask.empty() ? 1.0 : (in.error_mask[iu] ? 1.0 : 0.0);
  }
  if (!in.reference.empty()) {
    const Quat<double>& q = in.reference[iu];
    const Vec4<double> wxyz = toWxyz(q);
    for (int k = 0; k < 4; ++k) row[c++] = wxyz(k);
    const Vec3<double> e = wxyz.allFinite() && q.norm() > 1e-9 ? Vec3<double>(quatToEuler(q) * rad2deg(1.0))
                                                               : Vec3<double>::Constant(kNaN);
    for (int k = 0; k < 3; ++k) row[c++] = e(k);
  }
  return c;
}

/// The columns of the trace (writeTraceCsv) and, row by row, their values: `emit(row)` for every
/// stride-th sample. Checks the lengths first (`what` names the caller in the messages).
template <typename Emit>
std::vector<std::string> forEachTraceRow(const char* what, const Recording& rec, const FilterTrace& tr,
                                         const ErrorSeries* errors, std::span<const std::uint8_t> error_mask,
                                         std::size_t stride, std::span<const Quat<double>> reference,
                                         bool header_only, Emit&& emit) {
  const TraceInputs in{rec, tr, errors, error_mask, reference};
  checkTraceLengths(what, in, stride);
  std::vector<std::string> cols = traceColumns(in);
  if (header_only) return cols;
  std::vector<double> row(cols.size());
  for (std::size_t iu = 0; iu < rec.size(); iu += stride) {
    traceRow(in, iu, row);
    emit(std::span<const double>(row));
  }
  return cols;
}

}  // namespace

void writeTraceCsv(std::ostream& out, const Recording& rec, const FilterTrace& tr, const ErrorSeries* errors,
                   std::span<const std::uint8_t> error_mask, std::size_t stride,
                   std::span<const Quat<double>> reference) {
  const std::vector<std::string> cols = forEachTraceRow("writeTraceCsv", rec, tr, errors, error_mask, stride,
                                                        reference, true, [](std::span<const double>) {});
  CsvEstimateWriter w(out, cols, WriteOptions{}, "<trace csv>");
  (void)forEachTraceRow("writeTraceCsv", rec, tr, errors, error_mask, stride, reference, false,
                        [&](std::span<const double> row) { w.writeRow(row); });
  w.flush();
  checkStream(out, "writeTraceCsv");
}

std::vector<std::string> writeTraceNpy(std::ostream& out, const Recording& rec, const FilterTrace& tr,
                                       const ErrorSeries* errors, std::span<const std::uint8_t> error_mask,
                                       std::size_t stride, std::span<const Quat<double>> reference) {
  static_assert(std::endian::native == std::endian::little, "the .npy header says little-endian float64");
  const std::vector<std::string> cols = forEachTraceRow("writeTraceNpy", rec, tr, errors, error_mask, stride,
                                                        reference, true, [](std::span<const double>) {});
  const std::size_t rows = stride == 0 ? 0 : (rec.size() + stride - 1) / stride;
  // NPY format 1.0: magic, version, little-endian uint16 header length, then a Python dict literal
  // padded with spaces and ended by '\n' so that the data starts at a multiple of 64 bytes.
  std::string header = "{'descr': '<f8', 'fortran_order': False, 'shape': (" + std::to_string(rows) + ", " +
                       std::to_string(cols.size()) + "), }";
  const std::size_t prefix = 10;
  header.append((64 - (prefix + header.size() + 1) % 64) % 64, ' ').push_back('\n');
  const auto hlen = static_cast<std::uint16_t>(header.size());
  out.write("\x93NUMPY\x01\x00", 8);
  const char len[2] = {static_cast<char>(hlen & 0xff), static_cast<char>(hlen >> 8)};
  out.write(len, 2);
  out.write(header.data(), static_cast<std::streamsize>(header.size()));
  (void)forEachTraceRow("writeTraceNpy", rec, tr, errors, error_mask, stride, reference, false,
                        [&](std::span<const double> row) {
                          out.write(reinterpret_cast<const char*>(row.data()),
                                    static_cast<std::streamsize>(row.size() * sizeof(double)));
                        });
  out.flush();
  checkStream(out, "writeTraceNpy");
  return cols;
}

// ------------------------------------------------------------------------------------------------

Quat<double> paperWrongInitialQuat() { return Quat<double>(0.85, 0.03, 0.05, 0.02).normalized(); }
Quat<double> paperProperInitialQuat() { return Quat<double>(0.9998, 0.0108, 0.0184, 0.0).normalized(); }

std::vector<SensitivityStart> defaultSensitivityStarts() {
  const double c = std::sqrt(0.5);
  const Quat<double> perturb = (paperWrongInitialQuat() * paperProperInitialQuat().conjugate()).normalized();
  return {{paperWrongInitialQuat(), false, "paper q0 [0.85,0.03,0.05,0.02]"},
          {perturb, true, "paper perturbation (proper->wrong)"},
          {Quat<double>(c, c, 0, 0), true, "roll error 90 deg"},
          {Quat<double>(0, 0, 0, 1), true, "yaw error 180 deg"}};
}

SensitivityResult sensitivityStudy(const Recording& rec, const Ekf21Params& params,
                                   std::span<const SensitivityStart> starts,
                                   const SensitivityOptions& options) {
  if (starts.empty()) throw std::invalid_argument("sensitivityStudy: no initial orientation given");
  for (const SensitivityStart& st : starts) {
    if (!toWxyz(st.q).allFinite() || !(st.q.norm() > 1e-9)) {
      throw std::invalid_argument("sensitivityStudy: an initial quaternion is zero or not finite");
    }
  }
  for (double thr : options.thresholds_deg) {
    if (!(thr > 0)) throw std::invalid_argument("sensitivityStudy: thresholds must be > 0 degrees");
  }
  SensitivityResult res;
  const std::size_t n = rec.size();
  res.thresholds_deg = options.thresholds_deg;
  res.t.resize(n);
  for (std::size_t i = 0; i < n; ++i) res.t[i] = rec.t[i] - rec.t.front();
  res.correct_quat.resize(static_cast<Eigen::Index>(n), 4);
  std::vector<Quat<double>> correct(n);
  runFilter(rec, params, options.paper21, std::nullopt, 0.0, [&](std::size_t i, const auto& f) {
    correct[i] = f.quaternion();
    res.correct_quat.row(static_cast<Eigen::Index>(i)) = toWxyz(correct[i]).transpose();
  });
  for (const SensitivityStart& st : starts) {
    SensitivityRun run;
    run.start = st;
    run.start.q = st.q.normalized();
    run.q0 = st.relative ? (run.start.q * correct.front()).normalized() : run.start.q;
    run.diff_deg.resize(n);
    Quat<double> q_last = run.q0;
    runFilter(rec, params, options.paper21, run.q0, options.q0_sigma_rad, [&](std::size_t i, const auto& f) {
      q_last = f.quaternion();
      run.diff_deg[i] = rad2deg(angleBetween(q_last, correct[i]));
    });
    const std::array<Quat<double>, 1> est{q_last};
    const std::array<Quat<double>, 1> ref{correct.back()};
    const ErrorSeries split = computeErrors(est, ref);
    run.final_heading_diff_deg = split.heading_deg[0];
    run.final_inclination_diff_deg = split.inclination_deg[0];
    // q0 is given in params.frame, as is the correct run's output.
    run.initial_diff_deg = rad2deg(angleBetween(run.q0, correct.front()));
    run.final_diff_deg = run.diff_deg.back();
    run.max_diff_deg = *std::max_element(run.diff_deg.begin(), run.diff_deg.end());
    for (double thr : options.thresholds_deg) {
      // Settling time: first sample after the last one above the threshold.
      std::size_t last_above = n;  // n = none above
      for (std::size_t i = n; i-- > 0;) {
        if (!(run.diff_deg[i] <= thr)) {
          last_above = i;
          break;
        }
      }
      if (last_above == n) {
        run.settle_time_s.push_back(0.0);
      } else if (last_above + 1 >= n) {
        run.settle_time_s.push_back(kNaN);
      } else {
        run.settle_time_s.push_back(res.t[last_above + 1]);
      }
    }
    res.runs.push_back(std::move(run));
  }
  return res;
}

std::string formatSensitivityTable(const SensitivityResult& r) {
  std::string out;
  char buf[512];
  std::snprintf(buf, sizeof buf, "%-3s %-36s %-34s %10s", "run", "start", "q0 used [w x y z]", "init_deg");
  out.append(buf);
  for (double thr : r.thresholds_deg) {
    std::ostringstream head;
    head << "t<" << thr << "deg_s";
    std::snprintf(buf, sizeof buf, " %12s", head.str().c_str());
    out.append(buf);
  }
  std::snprintf(buf, sizeof buf, " %10s %10s %10s %10s\n", "final_deg", "head_deg", "incl_deg", "max_deg");
  out.append(buf);
  for (std::size_t i = 0; i < r.runs.size(); ++i) {
    const SensitivityRun& run = r.runs[i];
    std::string label = run.start.label;
    if (label.empty()) {
      char q[96];
      std::snprintf(q, sizeof q, "%s[%.4f %.4f %.4f %.4f]", run.start.relative ? "rel " : "", run.start.q.w(),
                    run.start.q.x(), run.start.q.y(), run.start.q.z());
      label = q;
    }
    std::snprintf(buf, sizeof buf, "%-3zu %-36s [%7.4f %7.4f %7.4f %7.4f] %10.3f", i, label.c_str(),
                  run.q0.w(), run.q0.x(), run.q0.y(), run.q0.z(), run.initial_diff_deg);
    out.append(buf);
    for (double ts : run.settle_time_s) {
      std::snprintf(buf, sizeof buf, " %12s", std::isnan(ts) ? "never" : fmtDouble(ts, 3).c_str());
      out.append(buf);
    }
    std::snprintf(buf, sizeof buf, " %10.4f %10.4f %10.4f %10.3f\n", run.final_diff_deg,
                  run.final_heading_diff_deg, run.final_inclination_diff_deg, run.max_diff_deg);
    out.append(buf);
  }
  return out;
}

std::string sensitivityJson(const SensitivityResult& r, int indent) {
  ojson j;
  j["thresholds_deg"] = r.thresholds_deg;
  j["duration_s"] = r.t.empty() ? 0.0 : r.t.back();
  j["samples"] = r.t.size();
  ojson runs = ojson::array();
  for (const SensitivityRun& run : r.runs) {
    ojson jr;
    jr["label"] = run.start.label;
    jr["relative"] = run.start.relative;
    jr["q"] = ojson::array({run.start.q.w(), run.start.q.x(), run.start.q.y(), run.start.q.z()});
    jr["q0"] = ojson::array({run.q0.w(), run.q0.x(), run.q0.y(), run.q0.z()});
    jr["initial_diff_deg"] = run.initial_diff_deg;
    ojson st;
    for (std::size_t k = 0; k < r.thresholds_deg.size(); ++k) {
      std::ostringstream key;
      key << r.thresholds_deg[k];
      st[key.str()] = std::isnan(run.settle_time_s[k]) ? ojson(nullptr) : ojson(run.settle_time_s[k]);
    }
    jr["settle_time_s"] = st;
    jr["final_diff_deg"] = run.final_diff_deg;
    jr["final_heading_diff_deg"] = run.final_heading_diff_deg;
    jr["final_inclination_diff_deg"] = run.final_inclination_diff_deg;
    jr["max_diff_deg"] = run.max_diff_deg;
    runs.push_back(std::move(jr));
  }
  j["runs"] = std::move(runs);
  return j.dump(indent);
}

void writeSensitivityCsv(const SensitivityResult& r, std::ostream& out) {
  std::vector<std::string> cols{"run", "relative", "qw", "qx", "qy", "qz", "initial_diff_deg"};
  for (double thr : r.thresholds_deg) {
    std::ostringstream c;
    c << "settle_" << thr << "deg_s";
    cols.push_back(c.str());
  }
  for (const char* c :
       {"final_diff_deg", "final_heading_diff_deg", "final_inclination_diff_deg", "max_diff_deg"}) {
    cols.emplace_back(c);
  }
  CsvEstimateWriter w(out, cols, WriteOptions{}, "<sensitivity csv>");
  std::vector<double> row;
  for (std::size_t i = 0; i < r.runs.size(); ++i) {
    const SensitivityRun& run = r.runs[i];
    row = {static_cast<double>(i),
           run.start.relative ? 1.0 : 0.0,
           run.q0.w(),
           run.q0.x(),
           run.q0.y(),
           run.q0.z(),
           run.initial_diff_deg};
    row.insert(row.end(), run.settle_time_s.begin(), run.settle_time_s.end());
    row.push_back(run.final_diff_deg);
    row.push_back(run.final_heading_diff_deg);
    row.push_back(run.final_inclination_diff_deg);
    row.push_back(run.max_diff_deg);
    w.writeRow(row);
  }
  w.flush();
  checkStream(out, "writeSensitivityCsv");
}

void writeSensitivitySeriesCsv(const SensitivityResult& r, std::ostream& out, std::size_t stride) {
  if (stride == 0) throw std::invalid_argument("writeSensitivitySeriesCsv: stride must be >= 1");
  std::vector<std::string> cols{"t"};
  for (std::size_t i = 0; i < r.runs.size(); ++i) cols.push_back("diff_" + std::to_string(i) + "_deg");
  CsvEstimateWriter w(out, cols, WriteOptions{}, "<sensitivity series csv>");
  std::vector<double> row(cols.size());
  for (std::size_t k = 0; k < r.t.size(); k += stride) {
    row[0] = r.t[k];
    for (std::size_t i = 0; i < r.runs.size(); ++i) row[i + 1] = r.runs[i].diff_deg[k];
    w.writeRow(row);
  }
  w.flush();
  checkStream(out, "writeSensitivitySeriesCsv");
}

}  // namespace orient
