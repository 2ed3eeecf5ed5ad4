// orient run — filter IMU recordings (CSV files, CSV on stdin or a FIFO, BROAD HDF5) and write one
// estimate row per input row (docs/cli.md): CSV, JSON lines or HDF5, chosen columns and precision.
//
// A file input is read and filtered in the calling thread while a second thread formats and writes
// the rows, handed over in batches (a fixed pool, so memory does not grow with the input). A live
// input (stdin, a FIFO) is written row by row and flushed. Several inputs run as -j parallel jobs,
// each streamed the same way, and end with one summary table.
#include <fmt/core.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cctype>
#include <charconv>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <csignal>
#include <deque>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>

#include "cli_common.hpp"

namespace orient::cli {

namespace {

namespace fs = std::filesystem;

std::string lower(std::string_view s) {
  std::string r(s);
  for (char& c : r) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return r;
}

/// An error that ends the process with a given exit status (the first failed input's, for many).
class ExitWith : public Error {
 public:
  ExitWith(int code, const std::string& what) : Error(what), code_(code) {}
  [[nodiscard]] int exit_code() const noexcept override { return code_; }

 private:
  int code_;
};

struct RunOptions {
  std::vector<std::string> inputs;
  std::array<std::string, 3> sensor_files;  ///< --gyr, --acc, --mag ("" = not given)
  InputOptions in;
  FilterOptions filter;
  OutputOptions out;
  bool format_given = false;  ///< --format on the command line (else -o NAME.h5 selects hdf5)
  std::string on_bad_sample = "skip";
  bool quiet = false;
  bool no_progress = false;
  std::string calibration;  ///< --calibration CAL.json ("" = none)
  bool legacy_columns = false;
  std::string precision = "exact";
  std::string output_columns = "all";
  unsigned jobs = 1;
  bool smooth = false;                 ///< --smooth: whole recording, forward filter then RTS backward
  std::size_t smooth_max_samples = 0;  ///< --smooth-max-samples: records held at once, 0 = no limit
};

// ---- output columns ---------------------------------------------------------------------------------

/// The quantities of an estimate row: a name for --output-columns and the HDF5 dataset, the columns
/// [first, first + count) of estimateColumns() (their names come from there), and the unit.
struct Quantity {
  const char* name;
  const char* alias;  ///< another accepted --output-columns name ("" = none)
  std::size_t first, count;
  const char* unit;
  bool integer;
};
constexpr std::array<Quantity, 10> kQuantities{{
    {"t", "time", 0, 1, "s", false},
    {"quat", "q", 1, 4, "1", false},
    {"euler_deg", "euler", 5, 3, "deg", false},
    {"rate", "", 8, 3, "rad/s", false},
    {"lin_acc", "", 11, 3, "m/s^2", false},
    {"field", "", 14, 3, "uT", false},
    {"bias_gyr", "", 17, 3, "rad/s", false},
    {"bias_acc", "", 20, 3, "m/s^2", false},
    {"bias_mag", "", 23, 3, "uT", false},
    {"flags", "", 26, 1, "1", true},
}};

/// The columns chosen by --output-columns: indices into the full row, and the HDF5 datasets.
struct Selection {
  std::vector<std::size_t> index;
  std::vector<std::string> names;
  std::vector<Hdf5Dataset> datasets;
  std::size_t time_at = SIZE_MAX;   ///< position of t in the selection
  std::size_t flags_at = SIZE_MAX;  ///< position of flags in the selection
};

std::string quantityList() {
  std::string s;
  for (const auto& q : kQuantities) s += fmt::format("{}{}", s.empty() ? "" : ", ", q.name);
  return s;
}

const Quantity* quantityOfColumn(std::size_t column) {
  for (const auto& q : kQuantities)
    if (column >= q.first && column < q.first + q.count) return &q;
  return nullptr;
}

/// "all" or a comma list of quantity names (kQuantities) and single column names (estimateColumns()).
Selection parseOutputColumns(const std::string& spec, bool legacy) {
  const auto& cols = estimateColumns(legacy);
  Selection sel;
  std::vector<bool> used(cols.size(), false);
  const auto add = [&](std::size_t column, const std::string& what) {
    if (used[column])
      throw UsageError(fmt::format("--output-columns: '{}' repeats column '{}'", what, cols[column]));
    used[column] = true;
    if (column == 0) sel.time_at = sel.index.size();
    if (column == kNumEstimateColumns - 1) sel.flags_at = sel.index.size();
    sel.index.push_back(column);
    sel.names.push_back(cols[column]);
  };
  std::vector<std::string> items;
  if (spec.empty() || spec == "all") {
    for (const auto& q : kQuantities) items.emplace_back(q.name);
  } else {
    std::size_t a = 0;
    while (a <= spec.size()) {
      std::size_t b = spec.find(',', a);
      if (b == std::string::npos) b = spec.size();
      std::string item = spec.substr(a, b - a);
      item.erase(0, item.find_first_not_of(" \t"));
      item.erase(item.find_last_not_of(" \t") + 1);
      if (item.empty()) throw UsageError(fmt::format("--output-columns '{}': an empty name", spec));
      items.push_back(item);
      a = b + 1;
    }
  }
  for (const auto& item : items) {
    const Quantity* q = nullptr;
    for (const auto& k : kQuantities)
      if (item == k.name || (*k.alias != '\0' && item == k.alias)) q = &k;
    if (q != nullptr) {
      Hdf5Dataset d{q->name, {}, q->unit, q->integer};
      for (std::size_t c = q->first; c < q->first + q->count; ++c) {
        add(c, item);
        d.columns.push_back(cols[c]);
      }
      sel.datasets.push_back(std::move(d));
      continue;
    }
    const auto it = std::find(cols.begin(), cols.end(), item);
    if (it == cols.end())
      throw UsageError(
          fmt::format("--output-columns: unknown name '{}' (quantities: all, {}; or single columns: "
                      "{})",
                      item, quantityList(), fmt::join(cols, ",")));
    const auto c = static_cast<std::size_t>(it - cols.begin());
    add(c, item);
    const Quantity* owner = quantityOfColumn(c);
    sel.datasets.push_back({cols[c], {cols[c]}, owner ? owner->unit : "1", owner ? owner->integer : false});
  }
  return sel;
}

/// "exact" (shortest form that reads back as the same double) or N significant digits (1..17).
int parsePrecision(const std::string& s) {
  if (s == "exact" || s == "full") return 0;
  int n = 0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), n);
  if (r.ec != std::errc() || r.ptr != s.data() + s.size() || n < 1 || n > 17)
    throw UsageError(
        fmt::format("--precision '{}': expected a number of significant digits 1..17 or 'exact'", s));
  return n;
}

// ---- sinks and the writer thread --------------------------------------------------------------------

/// Where the selected values of each row go.
class Sink {
 public:
  virtual ~Sink() = default;
  virtual void write(std::span<const double> values) = 0;
  /// Write what is left (throws on failure).
  virtual void finish() = 0;
};

class TextSink final : public Sink {
 public:
  explicit TextSink(std::unique_ptr<RowWriter> w) : w_(std::move(w)) {}
  void write(std::span<const double> values) override { w_->writeRow(values); }
  void finish() override {}

 private:
  std::unique_ptr<RowWriter> w_;
};

class Hdf5Sink final : public Sink {
 public:
  Hdf5Sink(const std::string& path, std::vector<Hdf5Dataset> sets,
           std::vector<std::pair<std::string, std::string>> attrs, const std::string& name)
      : w_(path, std::move(sets), std::move(attrs), name) {}
  void write(std::span<const double> values) override { w_.writeRow(values); }
  void finish() override { w_.close(); }

 private:
  Hdf5EstimateWriter w_;
};

/// Rows from the filtering thread to the sink. Threaded: rows are collected in batches of kRows and
/// written by a second thread; a pool of kBatches bounds the memory. Otherwise each row is written
/// at once (live input).
class RowPipe {
 public:
  RowPipe(Sink& sink, const Selection& sel, bool threaded)
      : sink_(sink), sel_(sel), width_(sel.index.size()) {
    one_.resize(width_);
    if (!threaded) return;
    pool_.resize(kBatches);
    for (auto& b : pool_) {
      b.values.resize(kRows * width_);
      free_.push_back(&b);
    }
    thread_ = std::thread([this] { drain(); });
  }
  ~RowPipe() {
    if (thread_.joinable()) {
      {
        const std::lock_guard<std::mutex> lock(m_);
        stop_ = true;
      }
      cv_.notify_all();
      thread_.join();
    }
  }
  RowPipe(const RowPipe&) = delete;
  RowPipe& operator=(const RowPipe&) = delete;

  void push(std::span<const double, kNumEstimateColumns> row) {
    if (!thread_.joinable()) {
      for (std::size_t i = 0; i < width_; ++i) one_[i] = row[sel_.index[i]];
      sink_.write(one_);
      return;
    }
    if (cur_ == nullptr) cur_ = take();
    double* out = cur_->values.data() + cur_->rows * width_;
    for (std::size_t i = 0; i < width_; ++i) out[i] = row[sel_.index[i]];
    if (++cur_->rows == kRows) hand(std::exchange(cur_, nullptr));
  }

  /// Everything written (joins the writer thread); rethrows a write error.
  void finish() {
    if (thread_.joinable()) {
      if (cur_ != nullptr && cur_->rows > 0) hand(std::exchange(cur_, nullptr));
      {
        const std::lock_guard<std::mutex> lock(m_);
        done_ = true;
      }
      cv_.notify_all();
      thread_.join();
      if (error_) std::rethrow_exception(error_);
    }
    sink_.finish();
  }

 private:
  static constexpr std::size_t kRows = 1024, kBatches = 4;
  struct Batch {
    std::vector<double> values;
    std::size_t rows = 0;
  };

  Batch* take() {
    std::unique_lock<std::mutex> lock(m_);
    cv_.wait(lock, [&] { return !free_.empty() || error_; });
    if (error_) std::rethrow_exception(error_);
    Batch* b = free_.front();
    free_.pop_front();
    b->rows = 0;
    return b;
  }
  void hand(Batch* b) {
    {
      const std::lock_guard<std::mutex> lock(m_);
      if (error_) std::rethrow_exception(error_);
      full_.push_back(b);
    }
    cv_.notify_all();
  }
  void drain() {
    for (;;) {
      Batch* b = nullptr;
      {
        std::unique_lock<std::mutex> lock(m_);
        cv_.wait(lock, [&] { return !full_.empty() || done_ || stop_; });
        if (stop_ || full_.empty()) return;
        b = full_.front();
        full_.pop_front();
      }
      try {
        for (std::size_t r = 0; r < b->rows; ++r)
          sink_.write(std::span<const double>(b->values.data() + r * width_, width_));
      } catch (...) {
        const std::lock_guard<std::mutex> lock(m_);
        error_ = std::current_exception();
        cv_.notify_all();
        return;
      }
      {
        const std::lock_guard<std::mutex> lock(m_);
        free_.push_back(b);
      }
      cv_.notify_all();
    }
  }

  Sink& sink_;
  const Selection& sel_;
  std::size_t width_;
  std::vector<double> one_;
  std::vector<Batch> pool_;
  std::deque<Batch*> free_, full_;
  Batch* cur_ = nullptr;
  std::mutex m_;
  std::condition_variable cv_;
  bool done_ = false, stop_ = false;
  std::exception_ptr error_;
  std::thread thread_;
};

/// Sample-rate and gap statistics over the accepted time stamps.
class TimeStats {
 public:
  explicit TimeStats(double nominal_dt) : nominal_(nominal_dt) {}

  void add(double dt, double t, std::size_t loc) {
    ++n_;
    sum_ += dt;
    min_ = std::min(min_, dt);
    max_ = std::max(max_, dt);
    if (nominal_ > 0) {
      check(dt, t, loc);
      return;
    }
    early_.push_back({dt, t, loc});
    if (early_.size() == kEarly) settle();
  }

  /// Fix the nominal period from the first dts (median) and check them for gaps.
  void settle() {
    if (nominal_ > 0 || early_.empty()) return;
    std::vector<double> d;
    d.reserve(early_.size());
    for (const auto& e : early_) d.push_back(e.dt);
    std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2), d.end());
    nominal_ = d[d.size() / 2];
    for (const auto& e : early_) check(e.dt, e.t, e.loc);
    early_.clear();
    early_.shrink_to_fit();
  }

  struct Gap {
    double dt, t;
    std::size_t loc;
  };
  std::size_t n_ = 0;
  double sum_ = 0, min_ = std::numeric_limits<double>::infinity(), max_ = 0;
  double nominal_ = 0;
  std::size_t gaps_ = 0;
  double largest_gap_ = 0;
  std::vector<Gap> first_gaps_;

 private:
  static constexpr std::size_t kEarly = 1000;
  void check(double dt, double t, std::size_t loc) {
    if (nominal_ > 0 && dt > 10.0 * nominal_) {
      ++gaps_;
      largest_gap_ = std::max(largest_gap_, dt);
      if (first_gaps_.size() < 5) first_gaps_.push_back({dt, t, loc});
    }
  }
  std::vector<Gap> early_;
};

std::string fmtDt(double s) {
  if (s < 1e-3) return fmt::format("{:.1f} µs", s * 1e6);
  if (s < 1.0) return fmt::format("{:.3g} ms", s * 1e3);
  return fmt::format("{:.3g} s", s);
}

/// A sensor absent in a row: all three values NaN (empty fields, "nan", or no reading at this time
/// stamp in merged sensor files).
bool absent(const Vec3<double>& v) { return std::isnan(v(0)) && std::isnan(v(1)) && std::isnan(v(2)); }

/// A sensor reading that is present but not usable: some values NaN or any Inf.
bool badReading(const Vec3<double>& v) { return !v.allFinite() && !absent(v); }

const char* nonFiniteSensor(const ImuSample& s) {
  if (badReading(s.gyr_body)) return "gyroscope";
  if (badReading(s.acc_body)) return "accelerometer";
  if (s.has_mag && badReading(s.mag_body)) return "magnetometer";
  return nullptr;
}

/// How many samples of one sensor the input had, and over which time span (its rate).
struct SensorCount {
  std::size_t n = 0;
  double t_first = 0, t_last = 0;
  void add(double t) {
    if (n++ == 0) t_first = t;
    t_last = t;
  }
  [[nodiscard]] std::string describe(const char* what) const {
    if (n == 0) return fmt::format("{} none", what);
    if (n < 2 || !(t_last > t_first)) return fmt::format("{} {}", what, n);
    return fmt::format("{} {} ({:.4g} Hz)", what, n, static_cast<double>(n - 1) / (t_last - t_first));
  }
};

/// A time stamp for the summary: epoch-sized values in fixed notation (not "1.7e+09").
std::string fmtTime(double t) {
  if (std::fabs(t) >= 1e5) return fmt::format("{:.3f} s", t);
  return fmt::format("{:.6g} s", t);
}

/// What one run did, for the summary and the multi-file table.
struct FileResult {
  std::string input, output;
  std::size_t samples = 0, written = 0, rejected_rows = 0, gaps = 0;
  bool nine_d = false, ok = false;
  double seconds = 0;
  int exit_code = 0;
  std::string error;
};

enum class OutKind { Text, Hdf5 };

/// --smooth: the kept rows (written at the end) take the smoothed estimates. smoothed_at[r] is the
/// smoother's sample of row r (increasing; SIZE_MAX: a row the filter never saw, left as it is), raw[r]
/// its accelerometer and magnetometer readings (lin_acc and field are recomputed from them). The
/// smoother hands out its records segment by segment from the last (checkpointed above
/// --smooth-max-samples) or all at once; rows are matched to them walking back from the last row.
void applySmoothed(Ekf21Smootherd& sm, const Ekf21Params& p,
                   std::vector<std::array<double, kNumEstimateColumns>>& rows,
                   const std::vector<std::array<double, 6>>& raw,
                   const std::vector<std::size_t>& smoothed_at) {
  const double g = p.gravity, gamma_scale = 1.0 - p.gamma * p.gamma;
  std::size_t r = rows.size();  // rows r and after are done
  sm.smooth([&](std::size_t first, std::span<const Ekf21SmootherRecord> recs) {
    for (; r > 0 && (smoothed_at[r - 1] == SIZE_MAX || smoothed_at[r - 1] >= first); --r) {
      if (smoothed_at[r - 1] == SIZE_MAX) continue;
      const Ekf21SmootherRecord& rec = recs[smoothed_at[r - 1] - first];
      auto& out = rows[r - 1];
      const Quat<double> q = Ekf21Smootherd::quaternionOf(rec, p);
      const Vec3<double> rpy = quatToEuler(q);
      out[1] = q.w();
      out[2] = q.x();
      out[3] = q.y();
      out[4] = q.z();
      for (int i = 0; i < 3; ++i) out[static_cast<std::size_t>(5 + i)] = rad2deg(rpy(i));
      const Vec3<double> up = Ekf21Smootherd::quaternionEnuStateOf(rec).toRotationMatrix().row(2).transpose();
      for (std::size_t i = 0; i < 3; ++i) {
        const double bg = rec.bias_gyr[i], ba = rec.bias_acc[i], bm = rec.bias_mag[i];
        out[8 + i] = static_cast<double>(rec.gyr[i]) - bg;
        if (!std::isnan(out[11 + i])) out[11 + i] = raw[r - 1][i] - ba - g * up(static_cast<Eigen::Index>(i));
        if (!std::isnan(out[14 + i])) out[14 + i] = (raw[r - 1][3 + i] - bm) / gamma_scale;
        out[17 + i] = bg;
        out[20 + i] = ba;
        if (!std::isnan(out[23 + i])) out[23 + i] = bm;
      }
    }
  });
}

OutKind outKind(const RunOptions& o, const std::string& out_path) {
  if (o.format_given) return lower(o.out.format) == "hdf5" ? OutKind::Hdf5 : OutKind::Text;
  const std::string ext = lower(fs::path(out_path).extension().string());
  return (ext == ".h5" || ext == ".hdf5" || ext == ".he5") ? OutKind::Hdf5 : OutKind::Text;
}

/// One run's output: the text or HDF5 sink of the selected columns.
std::unique_ptr<Sink> makeSink(const RunOptions& o, const FilterConfig& fc, const Selection& sel,
                               const SampleSource& src, OutputTarget& target, OutKind kind) {
  if (kind == OutKind::Hdf5) {
    std::vector<std::pair<std::string, std::string>> attrs = {
        {"source", src.name()},
        {"filter", std::string(filterName(fc.kind))},
        {"frame", std::string(fc.frame == Frame::NED ? "NED" : "ENU")},
        {"quaternion", "Hamilton [w x y z], sensor-to-earth"},
        {"flags_doc", "bit mask per row: the kFlag bits of include/orient/ekf21.hpp (docs/cli.md)"}};
    return std::make_unique<Hdf5Sink>(target.writePath(), sel.datasets, std::move(attrs), target.name());
  }
  const int precision = parsePrecision(o.precision);
  const bool time_in_seconds = o.in.rate_hz > 0 || parseTimeUnit(o.in.time_unit) == TimeUnit::Sec;
  WriteOptions w;
  w.flush_each_row = src.live();
  w.significant_digits.assign(sel.index.size(), precision);
  // t: with --precision N, or converted from ms/us/ns, 15 significant digits (123466 ms → 123.466,
  // where the exact double reads 123.46600000000001); flags: always the exact integer
  if (sel.time_at != SIZE_MAX)
    w.significant_digits[sel.time_at] = (precision > 0 || !time_in_seconds) ? std::max(15, precision) : 0;
  if (sel.flags_at != SIZE_MAX) w.significant_digits[sel.flags_at] = 0;
  return std::make_unique<TextSink>(
      makeRowWriter(parseOutputFormat(lower(o.out.format)), target.stream(), sel.names, w, target.name()));
}

/// What was read, accepted and flagged over one run's rows (for the summary).
struct RowStats {
  explicit RowStats(double nominal_dt) : ts(nominal_dt) {}

  TimeStats ts;  ///< intervals between gyroscope samples
  std::size_t n = 0, written = 0, out_rows = 0;
  std::size_t bad_time_nonfinite = 0, bad_time_order = 0, filter_rejected = 0;
  std::array<std::size_t, 3> nonfinite{0, 0, 0};  // gyr, acc, mag
  std::array<std::size_t, 12> flag_counts{};
  std::array<SensorCount, 3> sensor_counts{};       // gyr, acc, mag
  std::array<std::size_t, 3> absent_rows{0, 0, 0};  // rows without gyr, acc, mag
  double t_first = std::numeric_limits<double>::quiet_NaN(), t_last = t_first;
  double t_prev = 0, t_prev_gyr = 0;
  bool have_prev = false, have_prev_gyr = false;

  /// A usable time stamp: finite and after the previous accepted one.
  [[nodiscard]] bool timeOk(double t) const { return std::isfinite(t) && (!have_prev || t > t_prev); }
  [[nodiscard]] double dtTo(double t) const { return have_prev ? t - t_prev : 0.0; }
  void countBadTime(double t) { (std::isfinite(t) ? bad_time_order : bad_time_nonfinite) += 1; }

  /// A row with a usable time stamp, after the filter's update (flags) of it.
  void countAccepted(const ImuSample& s, std::uint32_t flags, bool bad_sensor, const SampleSource& src) {
    const bool has_gyr = !absent(s.gyr_body);
    if (has_gyr) {
      if (have_prev_gyr) ts.add(s.t - t_prev_gyr, s.t, src.location());
      t_prev_gyr = s.t;
      have_prev_gyr = true;
    }
    countSensors(s, has_gyr);
    if (!have_prev) t_first = s.t;
    t_last = s.t;
    t_prev = s.t;
    have_prev = true;
    if (bad_sensor) {
      if (!s.gyr_body.allFinite()) ++nonfinite[0];
      if (!s.acc_body.allFinite()) ++nonfinite[1];
      if (s.has_mag && !s.mag_body.allFinite()) ++nonfinite[2];
    } else if ((flags & kFlagRejected) != 0 && has_gyr) {
      ++filter_rejected;
    }
  }

  void countFlags(std::uint32_t flags) {
    for (std::size_t b = 0; b < flag_counts.size(); ++b) flag_counts[b] += (flags >> b) & 1u;
  }

  /// Rejected samples by cause (a sample may count for several sensors; fine for a summary).
  [[nodiscard]] std::size_t rejected() const {
    return bad_time_nonfinite + bad_time_order + nonfinite[0] + nonfinite[1] + nonfinite[2] + filter_rejected;
  }

 private:
  void countSensors(const ImuSample& s, bool has_gyr) {
    const std::array<bool, 3> here{has_gyr, !absent(s.acc_body), s.has_mag && !absent(s.mag_body)};
    for (std::size_t k = 0; k < 3; ++k) {
      if (here[k]) sensor_counts[k].add(s.t);
      if (!here[k] && (k < 2 || s.has_mag)) ++absent_rows[k];
    }
  }
};

/// --on-bad-sample fail: throw at the row that breaks it.
void checkSample(bool fail_on_bad, const SampleSource& src, const ImuSample& s, const RowStats& st,
                 bool time_ok, const char* bad_sensor) {
  if (fail_on_bad && (!time_ok || bad_sensor != nullptr)) {
    std::string why;
    if (!std::isfinite(s.t)) {
      why = fmt::format("non-finite time stamp ({})", s.t);
    } else if (!time_ok) {
      why = fmt::format("time stamp {} is not after the previous one ({})", s.t, st.t_prev);
    } else {
      why = fmt::format("non-finite {} value (NaN/Inf)", bad_sensor);
    }
    throw src.errorHere(why + " and --on-bad-sample fail was given");
  }
}

/// --smooth: the rows are kept (with the raw acc and mag their lin_acc and field columns are
/// recomputed from) until the backward pass has run; `smoothed_at` is the smoother's sample of
/// each kept row (SIZE_MAX: a row the filter never saw, its time stamp being bad).
struct SmoothedRows {
  std::vector<std::array<double, kNumEstimateColumns>> kept_rows;
  std::vector<std::array<double, 6>> kept_raw;
  std::vector<std::size_t> smoothed_at;

  void keep(const std::array<double, kNumEstimateColumns>& row, const ImuSample& s, std::size_t at) {
    kept_rows.push_back(row);
    kept_raw.push_back(
        {s.acc_body(0), s.acc_body(1), s.acc_body(2), s.mag_body(0), s.mag_body(1), s.mag_body(2)});
    smoothed_at.push_back(at);
  }

  /// Run the backward pass and write every kept row with the smoothed estimates.
  void write(Ekf21Smootherd& sm, const Ekf21Params& p, RowPipe& pipe) {
    applySmoothed(sm, p, kept_rows, kept_raw, smoothed_at);
    for (const auto& out : kept_rows) pipe.push(out);
  }
};

/// The filtering loop of one run: reads every row, filters it and hands the rows on.
class RunLoop {
 public:
  RunLoop(const RunOptions& o, const std::optional<Calibration>& cal, SampleSource& src, Estimator& est,
          RowPipe& pipe, Progress& progress, RowStats& st)
      : o(o),
        cal(cal),
        src(src),
        est(est),
        pipe(pipe),
        progress(progress),
        st(st),
        fail_on_bad(o.on_bad_sample == "fail"),
        merged(src.merged()) {}

  const RunOptions& o;
  const std::optional<Calibration>& cal;
  SampleSource& src;
  Estimator& est;
  RowPipe& pipe;
  Progress& progress;
  RowStats& st;
  SmoothedRows smoothed;
  std::array<double, kNumEstimateColumns> row{};
  const bool fail_on_bad;
  const bool merged;  // separate sensor files: a row per gyroscope sample

  void run() {
    ImuSample s;
    while (src.next(s)) {
      ++st.n;
      step(s);
      progress.update(src.progress(), st.n);
    }
  }

 private:
  void step(ImuSample& s) {
    const bool time_ok = st.timeOk(s.t);
    const char* bad_sensor = nonFiniteSensor(s);
    checkSample(fail_on_bad, src, s, st, time_ok, bad_sensor);
    const std::uint32_t flags = time_ok ? filter(s, bad_sensor != nullptr) : skip(s);
    // A row without a gyroscope reading (its accelerometer / magnetometer readings wait for the next
    // gyroscope sample) is not counted as rejected; merged sensor files write no row for it.
    const bool gyr_row = !time_ok || !absent(s.gyr_body);
    if (gyr_row) st.countFlags(flags);
    if (merged && !gyr_row) return;
    ++st.out_rows;
    if ((st.out_rows - 1) % o.out.every == 0) {
      emit(s, flags, time_ok);
      ++st.written;
    }
  }

  std::uint32_t skip(const ImuSample& s) {
    st.countBadTime(s.t);
    return est.skip(s.has_mag);
  }

  std::uint32_t filter(ImuSample& s, bool bad_sensor) {
    const double dt = st.dtTo(s.t);
    if (cal) {  // --calibration: corrected acc and mag go into the filter
      s.acc_body = cal->applyAcc(s.acc_body);
      if (s.has_mag) s.mag_body = cal->applyMag(s.mag_body);
    }
    const std::uint32_t flags = est.update(s, dt);
    st.countAccepted(s, flags, bad_sensor, src);
    return flags;
  }

  void emit(const ImuSample& s, std::uint32_t flags, bool time_ok) {
    row[0] = s.t;
    est.fillRow(row, flags);
    if (o.smooth) {
      smoothed.keep(row, s, time_ok ? est.smoother()->size() - 1 : SIZE_MAX);
    } else {
      pipe.push(row);
    }
  }
};

/// What the summary of one run reports.
struct RunSummary {
  const FilterConfig& fc;
  const SampleSource& src;
  const RowStats& st;
  const Estimator& est;
  std::string output;
  double secs = 0;
  int interrupted = 0;
};

void printSensorLines(const RunSummary& r) {
  const RowStats& st = r.st;
  fmt::print(stderr, "  samples read: {}{}, rows written: {}\n", st.n,
             r.src.merged() ? " (merged from the sensor files; a row per gyroscope sample)" : "", st.written);
  fmt::print(stderr, "  sensors: {}, {}{}\n", st.sensor_counts[0].describe("gyroscope"),
             st.sensor_counts[1].describe("accelerometer"),
             r.src.hasMag() ? ", " + st.sensor_counts[2].describe("magnetometer") : std::string());
  if (st.absent_rows[0] + st.absent_rows[1] + st.absent_rows[2] == 0) return;
  std::string what;
  const auto add = [&](std::size_t k, const char* name, const char* effect) {
    if (st.absent_rows[k] == 0) return;
    if (!what.empty()) what.append("; ");
    what.append(fmt::format("{} without {} ({})", st.absent_rows[k], name, effect));
  };
  add(0, "gyroscope", "no time update: their readings are used at the next gyroscope sample");
  add(1, "accelerometer", "accelerometer correction skipped, flag 512");
  add(2, "magnetometer", "magnetometer correction skipped, flag 256");
  fmt::print(stderr, "  rows with a sensor absent: {}\n", what);
}

void printRejectedLine(const RowStats& st) {
  const std::size_t rejected_rows = st.flag_counts[4];
  if (rejected_rows == 0 && st.rejected() == 0) {
    fmt::print(stderr, "  rejected: 0\n");
    return;
  }
  std::string why;
  const auto add = [&](std::size_t k, const char* what) {
    if (k == 0) return;
    if (!why.empty()) why.append(", ");
    why.append(fmt::format("{} {}", k, what));
  };
  add(st.nonfinite[0], "NaN/Inf gyroscope");
  add(st.nonfinite[1], "NaN/Inf accelerometer");
  add(st.nonfinite[2], "NaN/Inf magnetometer");
  add(st.bad_time_order, "non-increasing time stamp");
  add(st.bad_time_nonfinite, "NaN/Inf time stamp");
  add(st.filter_rejected, "rejected by the filter");
  fmt::print(stderr, "  rejected: {} ({}); their rows carry the previous estimate and flag 16\n",
             rejected_rows, why);
}

void printTimeLines(const RunSummary& r) {
  const TimeStats& ts = r.st.ts;
  if (ts.n_ == 0) return;
  const double span = r.st.t_last - r.st.t_first;
  fmt::print(stderr, "  time: {} to {} ({:.6g} s); rate: nominal {:.6g} Hz (median dt {}), mean {:.6g} Hz\n",
             fmtTime(r.st.t_first), fmtTime(r.st.t_last), span, 1.0 / ts.nominal_, fmtDt(ts.nominal_),
             static_cast<double>(ts.n_) / span);
  fmt::print(stderr, "  dt: min {}, mean {}, max {}\n", fmtDt(ts.min_),
             fmtDt(ts.sum_ / static_cast<double>(ts.n_)), fmtDt(ts.max_));
  if (ts.gaps_ == 0) {
    fmt::print(stderr, "  gaps (dt > 10 periods): none\n");
    return;
  }
  std::string list;
  for (const auto& g : ts.first_gaps_) {
    if (!list.empty()) list.append("; ");
    list.append(
        fmt::format("{} {} (t = {}, dt = {})", r.src.locationKind(), g.loc, fmtTime(g.t), fmtDt(g.dt)));
  }
  fmt::print(stderr, "  gaps (dt > 10 periods): {}, largest {}, propagated with the real dt: {}{}\n",
             ts.gaps_, fmtDt(ts.largest_gap_), list, ts.gaps_ > ts.first_gaps_.size() ? "; ..." : "");
}

void printRunTime(const RunSummary& r) {
  const double mb = static_cast<double>(r.src.sizeBytes()) / 1e6;
  const auto n = static_cast<double>(r.st.n);
  if (mb > 0) {
    fmt::print(stderr, "  run time: {:.3g} s ({:.3g} MB/s, {:.3g} samples/s)\n", r.secs, mb / r.secs,
               n / r.secs);
  } else {
    fmt::print(stderr, "  run time: {:.3g} s ({:.3g} samples/s)\n", r.secs, n / r.secs);
  }
}

/// The per-file summary on stderr.
void printSummary(const RunSummary& r) {
  fmt::print(stderr, "orient run: {} -> {} ({}, {})\n", r.src.name(), r.output, filterName(r.fc.kind),
             r.src.hasMag() ? "9D" : "6D");
  if (r.interrupted != 0)
    fmt::print(stderr, "  interrupted by signal {} ({}): the rows up to then are written\n", r.interrupted,
               r.interrupted == SIGINT    ? "SIGINT"
               : r.interrupted == SIGTERM ? "SIGTERM"
                                          : "SIGHUP");
  printSensorLines(r);
  if (r.src.badLineCount() > 0)
    fmt::print(stderr, "  malformed lines skipped (--on-bad-line skip; no output row): {}\n",
               r.src.badLineSummary());
  printRejectedLine(r.st);
  printTimeLines(r);
  if (r.fc.kind == FilterKind::Ekf21) {
    const auto& c = r.st.flag_counts;
    fmt::print(stderr,
               "  flags: initialising {}, still {}, mag disturbed {} (magnetometer update skipped: field "
               "norm or dip "
               "off the reference), acc disturbed {}, gap {}, reinitialised {}, acc skipped {}\n",
               c[0], c[1], c[2], c[3], c[7], c[5], c[9]);
  }
  printRunTime(r);
  if (r.st.n > 0) fmt::print(stderr, "{}", r.est.finalStateSummary());
}

/// One recording → one output. Prints the per-file summary unless `multi` or --quiet.
/// Serialises the creation and removal of output files among jobs (their signal clean-up list).
FileResult runOne(const RunOptions& o, const FilterConfig& fc, const Selection& sel,
                  const std::optional<Calibration>& cal, const std::string& input,
                  const std::string& out_path, bool multi, std::mutex& target_lock) {
  const auto t_start = std::chrono::steady_clock::now();
  FileResult res;
  res.input = input;
  auto src = input.empty() ? openSensorFiles(o.sensor_files, o.in) : openSource(input, o.in);
  src->setReportBadLinesAtEnd(o.quiet);  // else listed in the summary
  const bool live = src->live();
  const OutKind kind = outKind(o, out_path);
  if (kind == OutKind::Hdf5 && (out_path.empty() || out_path == "-"))
    throw UsageError("HDF5 output needs a file name: -o NAME.h5");
  std::unique_ptr<OutputTarget> target;
  {
    const std::lock_guard<std::mutex> lock(target_lock);
    // live text output goes to the named file itself, so that it can be followed while it grows
    target = std::make_unique<OutputTarget>(out_path, live && kind == OutKind::Text);
  }
  res.output = target->name();
  const std::unique_ptr<Sink> sink = makeSink(o, fc, sel, *src, *target, kind);
  RowPipe pipe(*sink, sel, !live);
  if (live) stopLiveInputOnSignal();
  Ekf21SmootherOptions smooth_options;
  smooth_options.max_records = o.smooth_max_samples;  // beyond: checkpointed (docs/ekf21.md)
  Estimator est(fc, o.smooth, smooth_options);
  Progress progress(!multi && !o.no_progress && !live);
  RowStats st(o.in.rate_hz > 0 ? 1.0 / o.in.rate_hz : 0.0);
  RunLoop loop(o, cal, *src, est, pipe, progress, st);
  loop.run();
  if (o.smooth) loop.smoothed.write(*est.smoother(), fc.ekf21, pipe);
  pipe.finish();
  progress.finish();
  if (st.n == 0) warn(fmt::format("{}: no data rows after the header", src->name()));
  {
    const std::lock_guard<std::mutex> lock(target_lock);
    target->commit();
    target.reset();
  }
  st.ts.settle();
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  res.samples = st.n;
  res.written = st.written;
  res.rejected_rows = st.flag_counts[4];
  res.gaps = st.ts.gaps_;
  res.nine_d = src->hasMag();
  res.seconds = secs;
  res.ok = true;
  const int interrupted = liveInputSignal();
  if (o.quiet || multi) return res;
  printSummary({fc, *src, st, est, res.output, secs, interrupted});
  return res;
}

// ---- several inputs -----------------------------------------------------------------------------------

bool isRecording(const fs::path& p) {
  const std::string ext = lower(p.extension().string());
  return ext == ".csv" || ext == ".txt" || ext == ".tsv" || ext == ".h5" || ext == ".hdf5" || ext == ".he5";
}

/// The inputs with every folder replaced by its recordings (*.csv, *.txt, *.tsv, *.h5, *.hdf5, *.he5;
/// not recursive; sorted by name).
std::vector<std::string> expandInputs(const std::vector<std::string>& inputs, bool& any_folder) {
  std::vector<std::string> files;
  any_folder = false;
  for (const auto& in : inputs) {
    std::error_code ec;
    if (in != "-" && fs::is_directory(in, ec)) {
      any_folder = true;
      std::vector<std::string> found;
      for (const auto& e : fs::directory_iterator(in, ec)) {
        const std::string name = e.path().filename().string();
        if (!name.empty() && name[0] != '.' && e.is_regular_file(ec) && isRecording(e.path()))
          found.push_back(e.path().string());
      }
      if (ec) throw IoError(in, "cannot list the folder: " + ec.message());
      if (found.empty())
        throw IoError(in, "is a directory without recordings (*.csv, *.txt, *.tsv, *.h5, *.hdf5, *.he5)");
      std::sort(found.begin(), found.end());
      files.insert(files.end(), found.begin(), found.end());
    } else {
      files.push_back(in);
    }
  }
  return files;
}

/// The output name of `input` among several: OUT_DIR/<input stem>.est.<csv|jsonl|h5> (OUT_DIR: the
/// -o folder, else the input's own folder).
std::string outputNameFor(const RunOptions& o, const std::string& input) {
  const fs::path in(input);
  const std::string f = lower(o.out.format);
  const char* ext = f == "hdf5" ? ".h5" : f == "jsonl" ? ".jsonl" : ".csv";
  const fs::path dir = o.out.path.empty() ? in.parent_path() : fs::path(o.out.path);
  return (dir / (in.stem().string() + ".est" + ext)).string();
}

/// -o with several inputs: a folder (created when missing); no input may be stdin.
void prepareOutputFolder(const RunOptions& o, const std::vector<std::string>& files) {
  for (const auto& f : files)
    if (f == "-") throw UsageError("'-' (stdin) can only be the only input of orient run");
  if (o.out.path.empty()) return;
  if (o.out.path == "-") throw UsageError("-o -: several inputs need an output folder (-o DIR), not stdout");
  std::error_code ec;
  if (fs::exists(o.out.path, ec) && !fs::is_directory(o.out.path, ec))
    throw UsageError(
        fmt::format("-o {}: with several inputs -o names a folder (one output per input)", o.out.path));
  fs::create_directories(o.out.path, ec);
  if (ec) throw IoError(o.out.path, "cannot create the output folder: " + ec.message());
}

/// The output of every input; UsageError when two would be the same file.
std::vector<std::string> outputNames(const RunOptions& o, const std::vector<std::string>& files) {
  std::vector<std::string> outs;
  std::map<std::string, std::string> seen;
  for (const auto& f : files) {
    outs.push_back(outputNameFor(o, f));
    const std::string key = fs::weakly_canonical(outs.back()).string();
    const auto [it, fresh] = seen.emplace(key, f);
    if (!fresh)
      throw UsageError(
          fmt::format("{} and {} would both be written to {}: give them different names or "
                      "run them separately",
                      it->second, f, outs.back()));
  }
  return outs;
}

/// Run every input on `jobs` threads; a failed input is recorded in its result.
std::vector<FileResult> runJobs(const RunOptions& o, const std::vector<std::string>& files,
                                const std::vector<std::string>& outs, unsigned jobs) {
  FilterConfig fc = resolveFilter(o.filter);
  if (o.smooth) checkSmoothable(fc);
  const Selection sel = parseOutputColumns(o.output_columns, o.legacy_columns);
  std::optional<Calibration> cal;
  if (!o.calibration.empty()) cal = loadCalibrationFile(o.calibration);
  std::vector<FileResult> results(files.size());
  std::atomic<std::size_t> next{0};
  std::mutex target_lock;
  const auto work = [&] {
    for (;;) {
      const std::size_t i = next.fetch_add(1);
      if (i >= files.size()) return;
      try {
        results[i] = runOne(o, fc, sel, cal, files[i], outs[i], true, target_lock);
      } catch (const std::exception& e) {
        results[i].input = files[i];
        results[i].output = outs[i];
        results[i].error = e.what();
        results[i].exit_code = exitCodeFor(e);
      }
    }
  };
  std::vector<std::thread> pool;
  for (unsigned j = 1; j < jobs; ++j) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  return results;
}

/// The table of a multi-input run on stderr: one line per input, then the totals.
void printRunTable(const std::vector<FileResult>& results, unsigned jobs, FilterKind kind, double secs) {
  std::size_t failed = 0, samples = 0, rows = 0, w = 4;
  for (const auto& r : results) {
    failed += r.ok ? 0 : 1;
    samples += r.samples;
    rows += r.written;
    w = std::max(w, r.input.size());
  }
  fmt::print(stderr, "orient run: {} inputs, {} jobs, {}\n", results.size(), jobs, filterName(kind));
  fmt::print(stderr, "  {:<{}}  {:>9}  {:>9}  {:>2}  {:>8}  {:>4}  {:>7}  {}\n", "input", w, "samples",
             "rows", "", "rejected", "gaps", "time_s", "output");
  for (const auto& r : results) {
    if (r.ok) {
      fmt::print(stderr, "  {:<{}}  {:>9}  {:>9}  {:>2}  {:>8}  {:>4}  {:>7.3f}  {}\n", r.input, w, r.samples,
                 r.written, r.nine_d ? "9D" : "6D", r.rejected_rows, r.gaps, r.seconds, r.output);
    } else {
      fmt::print(stderr, "  {:<{}}  error (exit {}): {}\n", r.input, w, r.exit_code, r.error);
    }
  }
  fmt::print(stderr, "  total: {} samples, {} rows in {:.3g} s ({:.3g} samples/s); {} of {} inputs failed\n",
             samples, rows, secs, static_cast<double>(samples) / secs, failed, results.size());
}

void runMany(const RunOptions& o, const std::vector<std::string>& files) {
  prepareOutputFolder(o, files);
  const std::vector<std::string> outs = outputNames(o, files);
  const unsigned jobs =
      std::max(1u, std::min<unsigned>(o.jobs == 0 ? std::thread::hardware_concurrency() : o.jobs,
                                      static_cast<unsigned>(files.size())));
  const auto t_start = std::chrono::steady_clock::now();
  const std::vector<FileResult> results = runJobs(o, files, outs, jobs);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  if (!o.quiet) printRunTable(results, jobs, parseFilterKind(o.filter.filter), secs);
  const auto first_failed =
      std::find_if(results.begin(), results.end(), [](const FileResult& r) { return !r.ok; });
  if (first_failed == results.end()) return;
  const auto failed = static_cast<std::size_t>(
      std::count_if(results.begin(), results.end(), [](const FileResult& r) { return !r.ok; }));
  throw ExitWith(first_failed->exit_code, fmt::format("{} of {} inputs failed (first: {})", failed,
                                                      files.size(), first_failed->error));
}

void runCommand(const RunOptions& o) {
  const bool sensor_files =
      !o.sensor_files[0].empty() || !o.sensor_files[1].empty() || !o.sensor_files[2].empty();
  if (sensor_files) {
    if (!o.inputs.empty())
      throw UsageError("orient run: give either input files or --gyr/--acc/--mag sensor files, not both");
    const FilterConfig fc = resolveFilter(o.filter);
    const Selection sel = parseOutputColumns(o.output_columns, o.legacy_columns);
    std::optional<Calibration> cal;
    if (!o.calibration.empty()) cal = loadCalibrationFile(o.calibration);
    std::mutex target_lock;
    runOne(o, fc, sel, cal, "", o.out.path, false, target_lock);
    return;
  }
  if (o.inputs.empty())
    throw UsageError("orient run: no input (a file, '-', or --gyr/--acc/--mag sensor files)");
  bool any_folder = false;
  const std::vector<std::string> files = expandInputs(o.inputs, any_folder);
  if (files.size() > 1 || any_folder) {
    runMany(o, files);
    return;
  }
  if (files.empty()) throw UsageError("orient run: no input");
  FilterConfig fc = resolveFilter(o.filter);
  if (o.smooth) checkSmoothable(fc);
  const Selection sel = parseOutputColumns(o.output_columns, o.legacy_columns);
  std::optional<Calibration> cal;
  if (!o.calibration.empty()) cal = loadCalibrationFile(o.calibration);
  std::mutex target_lock;
  runOne(o, fc, sel, cal, files.front(), o.out.path, false, target_lock);
  if (const int sig = liveInputSignal(); sig != 0) {
    std::fflush(stderr);
    std::exit(128 + sig);
  }
}

}  // namespace

void registerRun(CLI::App& app) {
  auto o = std::make_shared<RunOptions>();
  CLI::App* sub = app.add_subcommand("run", "Run a filter over IMU recordings; one output row per input row");
  sub->add_option(
      "input", o->inputs,
      "Input(s): a CSV file (header t,gx,gy,gz,ax,ay,az[,mx,my,mz]), '-' for CSV on stdin, a FIFO or "
      "<(command) (live: each row is written and flushed as soon as its sample arrives; Ctrl-C ends the "
      "run with the rows so far written and the summary printed), or a BROAD .hdf5 trial. Several files "
      "or folders (their *.csv, *.h5, *.hdf5): each gets its own output, -o names the output folder "
      "(default: next to the input), named <input stem>.est.csv (.jsonl, .h5 by --format), and one table "
      "sums them up");
  addInputOptions(*sub, o->in);
  const char* sensor_help =
      "Separate sensor files instead of an input: --gyr G.csv --acc A.csv [--mag M.csv], each a CSV "
      "with its own time column (t, or --columns t=NAME) and x,y,z (or the sensor's gx,gy,gz / "
      "ax,ay,az / mx,my,mz), at its own rate; merged in time order, one output row per gyroscope "
      "sample (docs/cli.md: an accelerometer or magnetometer reading is used at the next gyroscope "
      "sample, no interpolation)";
  sub->add_option("--gyr", o->sensor_files[0], sensor_help)->group("Input");
  sub->add_option("--acc", o->sensor_files[1], "Accelerometer file of separate sensor files (see --gyr)")
      ->group("Input");
  sub->add_option("--mag", o->sensor_files[2], "Magnetometer file of separate sensor files (see --gyr)")
      ->group("Input");
  addFilterOptions(*sub, o->filter);
  addOutputOptions(*sub, o->out);
  sub->add_option("--output-columns", o->output_columns,
                  fmt::format("Columns to write, a comma list of quantities ({}; 'all' = every column) "
                              "and/or single column names (qw, yaw_deg, ...). HDF5: one dataset per quantity "
                              "(or per single column), attributes 'unit' and 'columns'",
                              quantityList()))
      ->default_str("all")
      ->group("Output");
  sub->add_option("--precision", o->precision,
                  "Significant digits of the written values (1..17), or 'exact': the shortest decimal that "
                  "reads back as the same double (default). t is written with at least 15 significant digits "
                  "when not exact or when converted from --time-unit ms/us/ns (123466 ms -> 123.466); flags "
                  "are exact integers. HDF5 stores the doubles themselves")
      ->default_str("exact")
      ->group("Output");
  sub->add_option("-j,--jobs", o->jobs, "Several inputs: run this many at once (0 = one per core)")
      ->default_str("1")
      ->group("Output");
  sub->add_option(
         "--on-bad-sample", o->on_bad_sample,
         "A sample with NaN/Inf or a non-increasing time stamp: skip (row flagged, counted; default) or "
         "fail (exit 3 naming file and line)")
      ->default_str("skip")
      ->check(CLI::IsMember({"skip", "fail"}));
  sub->add_flag("--smooth", o->smooth,
                "Offline smoothing (ekf21 only): run the filter over the whole recording, then a "
                "Rauch-Tung-Striebel pass backwards; every row then uses the samples after it too. Rows are "
                "written at the end; memory about 0.8 kB per sample (docs/ekf21.md)");
  sub->add_option("--smooth-max-samples", o->smooth_max_samples,
                  "With --smooth: most samples whose records (0.5 kB each) are held at once; a longer "
                  "recording is smoothed by the checkpointed two-pass scheme (a filter snapshot every N "
                  "samples and 88 bytes of input per sample instead of the records; the same rows, one more "
                  "forward pass; docs/ekf21.md). 0 = no limit")
      ->default_str("0");
  sub->add_flag("-q,--quiet", o->quiet, "No summary on stderr");
  sub->add_flag("--no-progress", o->no_progress, "No progress bar (it is only shown on a terminal anyway)");
  sub->add_option("--calibration", o->calibration,
                  "Calibration JSON (orient calibrate): acc and mag are corrected before the filter "
                  "(after --remap; see docs/calibration.md)");
  sub->add_flag("--legacy-columns", o->legacy_columns,
                "Write the former output column names (wx.., lax.., fx.., bgx.., bax.., bmx..)")
      ->group("Output");
  sub->footer(estimateColumnsHelp());
  CLI::Option* format = sub->get_option("--format");
  sub->callback([o, format] {
    o->format_given = format->count() > 0;
    runCommand(*o);
  });
}

}  // namespace orient::cli
