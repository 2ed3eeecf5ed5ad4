// orient CLI — shared option handling (see cli_common.hpp).
#include "cli_common.hpp"

#include <fcntl.h>
#include <fmt/core.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <limits>
#include <sstream>

#include "orient/params_io.hpp"
#include "text_detail.hpp"

namespace fs = std::filesystem;

namespace orient::cli {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

using detail::lower;

}  // namespace

// ---- messages -----------------------------------------------------------------------------------------

void warn(const std::string& msg) { fmt::print(stderr, "orient: warning: {}\n", msg); }

bool stderrIsTty() { return ::isatty(STDERR_FILENO) == 1; }

// ---- parsing helpers -----------------------------------------------------------------------------------

std::vector<double> parseDoubleList(std::string_view text, std::size_t n, std::string_view what) {
  std::vector<double> v;
  std::size_t p = 0;
  for (;;) {
    std::size_t q = text.find(',', p);
    if (q == std::string_view::npos) q = text.size();
    std::string_view f = detail::trimBlanks(text.substr(p, q - p));
    if (!f.empty() && f.front() == '+') f.remove_prefix(1);
    double x = 0;
    const auto r = std::from_chars(f.data(), f.data() + f.size(), x);
    if (f.empty() || r.ec != std::errc() || r.ptr != f.data() + f.size() || !std::isfinite(x))
      throw UsageError(fmt::format("{}: '{}' is not a number (expected {} comma-separated numbers, got '{}')",
                                   what, f, n, text));
    v.push_back(x);
    if (q == text.size()) break;
    p = q + 1;
  }
  if (v.size() != n)
    throw UsageError(
        fmt::format("{}: expected {} comma-separated numbers, got {} in '{}'", what, n, v.size(), text));
  return v;
}

Quat<double> parseQuatWxyz(std::string_view text, std::string_view what) {
  const auto v = parseDoubleList(text, 4, what);
  Quat<double> q(v[0], v[1], v[2], v[3]);
  const double n = q.norm();
  if (!(n > 1e-6)) throw UsageError(fmt::format("{}: quaternion '{}' has zero norm", what, text));
  q.normalize();
  return q;
}

// ---- remap ---------------------------------------------------------------------------------------------

bool Remap::identity() const noexcept {
  return axis == std::array<int, 3>{0, 1, 2} && sign == std::array<double, 3>{1, 1, 1};
}

int Remap::determinant() const noexcept {
  // sign of the permutation times the product of the signs
  int inversions = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = i + 1; j < 3; ++j) inversions += axis[i] > axis[j] ? 1 : 0;
  const double s = sign[0] * sign[1] * sign[2] * ((inversions % 2) != 0 ? -1.0 : 1.0);
  return s > 0 ? 1 : -1;
}

Remap parseRemap(std::string_view spec) {
  Remap r;
  std::array<bool, 3> used{false, false, false};
  std::size_t p = 0;
  int i = 0;
  const auto bad = [&](const std::string& why) {
    return UsageError(
        fmt::format("--remap '{}': {}; expected three comma-separated signed axes using each of x, y, z "
                    "once, e.g. x,-z,y",
                    spec, why));
  };
  for (;;) {
    std::size_t q = spec.find(',', p);
    if (q == std::string_view::npos) q = spec.size();
    std::string_view f = detail::trimBlanks(spec.substr(p, q - p));
    if (i >= 3) throw bad("more than three axes");
    double s = 1;
    if (!f.empty() && (f.front() == '-' || f.front() == '+')) {
      s = f.front() == '-' ? -1 : 1;
      f.remove_prefix(1);
    }
    const std::string a = lower(f);
    int ax = -1;
    if (a == "x") ax = 0;
    if (a == "y") ax = 1;
    if (a == "z") ax = 2;
    if (ax < 0) throw bad(fmt::format("'{}' is not an axis", spec.substr(p, q - p)));
    if (used[static_cast<std::size_t>(ax)]) throw bad(fmt::format("axis {} given twice", a));
    used[static_cast<std::size_t>(ax)] = true;
    r.axis[static_cast<std::size_t>(i)] = ax;
    r.sign[static_cast<std::size_t>(i)] = s;
    ++i;
    if (q == spec.size()) break;
    p = q + 1;
  }
  if (i != 3) throw bad("fewer than three axes");
  return r;
}

// ---- filter ----------------------------------------------------------------------------------------------

FilterKind parseFilterKind(std::string_view s) {
  // Case-insensitive on the command line; the names and the error are the library's.
  return orient::parseFilterKind(lower(s));
}

void addFilterOptions(CLI::App& app, FilterOptions& o) {
  app.add_option("--filter", o.filter, "Filter: ekf21 (the paper's two-step EKF), madgwick or mahony")
      ->default_str("ekf21")
      ->check(CLI::IsMember({"ekf21", "madgwick", "mahony"}, CLI::ignore_case))
      ->group("Filter");
  addPresetOption(app, o);
  app.add_option("--params", o.params_file,
                 "Parameter file: a JSON object {\"name\": value, ...} (see `orient params --plain`)")
      ->group("Filter");
  app.add_option("--set", o.sets, "Set one parameter, name=value (repeatable; applied after --params)")
      ->allow_extra_args(false)
      ->group("Filter");
  app.add_option("--frame", o.frame, "Earth frame of the output orientation: enu (default) or ned")
      ->check(CLI::IsMember({"enu", "ned"}, CLI::ignore_case))
      ->group("Filter");
  app.add_option(
         "--q0", o.q0,
         "Initial orientation w,x,y,z (sensor-to-earth in --frame) instead of initialising from the data")
      ->group("Filter");
}

void addPresetOption(CLI::App& app, FilterOptions& o) {
  app.add_option("--preset", o.preset,
                 "Start the ekf21 parameters from a preset: default, or paper (the filter as published: "
                 "model paper21, every addition beyond the paper off; `orient params --preset paper`)")
      ->transform(CLI::IsMember(presetNames(), CLI::ignore_case))
      ->group("Filter");
}

FilterConfig resolveFilter(const FilterOptions& o) {
  FilterConfig c;
  c.kind = parseFilterKind(o.filter);
  const auto apply = [&](auto& params) {
    if (!o.params_file.empty()) applyParamsJson(params, o.params_file);
    for (const auto& s : o.sets) applyParamAssignment(params, s);
  };
  if (!o.preset.empty() && c.kind != FilterKind::Ekf21)
    throw UsageError("--preset applies to --filter ekf21 (madgwick and mahony have no presets)");
  switch (c.kind) {
    case FilterKind::Ekf21:
      if (!o.preset.empty()) applyPreset(c.ekf21, c.paper21, o.preset);
      if (!o.params_file.empty()) applyParamsJson(c.ekf21, c.paper21, o.params_file);
      for (const auto& s : o.sets) applyFilterAssignment(c.ekf21, c.paper21, s);
      break;
    case FilterKind::Madgwick:
      apply(c.madgwick);
      break;
    case FilterKind::Mahony:
      apply(c.mahony);
      break;
  }
  c.frame = c.ekf21.frame;
  if (!o.frame.empty()) c.frame = lower(o.frame) == "ned" ? Frame::NED : Frame::ENU;
  c.ekf21.frame = c.frame;
  if (!o.q0.empty()) c.q0 = parseQuatWxyz(o.q0, "--q0");
  return c;
}

void checkSmoothable(const FilterConfig& c) {
  if (c.kind != FilterKind::Ekf21 || c.ekf21.model != Ekf21Model::Compact)
    throw UsageError("--smooth needs --filter ekf21 with the compact model (not paper21, madgwick, mahony)");
}

const std::vector<std::string>& estimateColumns(bool legacy) {
  static const std::vector<std::string> cols = {"t",  // in s
                                                "qw",
                                                "qx",
                                                "qy",
                                                "qz",
                                                "roll_deg",
                                                "pitch_deg",
                                                "yaw_deg",  //
                                                "rate_x_rad_s",
                                                "rate_y_rad_s",
                                                "rate_z_rad_s",  //
                                                "lin_acc_x_m_s2",
                                                "lin_acc_y_m_s2",
                                                "lin_acc_z_m_s2",  //
                                                "field_x_uT",
                                                "field_y_uT",
                                                "field_z_uT",  //
                                                "bias_gyr_x_rad_s",
                                                "bias_gyr_y_rad_s",
                                                "bias_gyr_z_rad_s",  //
                                                "bias_acc_x_m_s2",
                                                "bias_acc_y_m_s2",
                                                "bias_acc_z_m_s2",  //
                                                "bias_mag_x_uT",
                                                "bias_mag_y_uT",
                                                "bias_mag_z_uT",
                                                "flags"};
  static const std::vector<std::string> old = {"t",       "qw",  "qx",  "qy",  "qz",  "roll_deg", "pitch_deg",
                                               "yaw_deg", "wx",  "wy",  "wz",  "lax", "lay",      "laz",
                                               "fx",      "fy",  "fz",  "bgx", "bgy", "bgz",      "bax",
                                               "bay",     "baz", "bmx", "bmy", "bmz", "flags"};
  return legacy ? old : cols;
}

std::string estimateColumnsHelp() {
  return "Output columns (CSV header / JSON keys; the name ends with the unit):\n"
         "  t                          time stamp of the input row [s]\n"
         "  qw,qx,qy,qz                orientation, sensor-to-earth (ENU, or NED with --frame ned), w >= 0\n"
         "  roll_deg,pitch_deg,yaw_deg ZYX Euler angles of that quaternion [deg]\n"
         "  rate_{x,y,z}_rad_s         angular rate minus the gyroscope bias, sensor frame [rad/s]\n"
         "  lin_acc_{x,y,z}_m_s2       linear acceleration (gravity and bias removed), sensor frame [m/s^2]\n"
         "  field_{x,y,z}_uT           magnetic field minus the magnetometer bias/disturbance [uT] (NaN in "
         "6D)\n"
         "  bias_gyr_{x,y,z}_rad_s     gyroscope bias estimate [rad/s]\n"
         "  bias_acc_{x,y,z}_m_s2      accelerometer bias estimate [m/s^2]\n"
         "  bias_mag_{x,y,z}_uT        magnetometer bias / disturbance estimate [uT] (NaN in 6D)\n"
         "  flags                      sum of: 1 initialising, 2 still, 4 mag disturbed (magnetometer "
         "update\n"
         "                             skipped: field norm or dip off the reference), 8 acc disturbed,\n"
         "                             16 rejected (NaN/Inf or non-increasing t: previous estimate),\n"
         "                             32 reinitialised, 64 gyr saturated, 128 gap, 256 no magnetometer,\n"
         "                             512 acc skipped, 1024 mag inflated, 2048 acc inflated\n"
         "--legacy-columns writes the former names wx..wz, lax..laz, fx..fz, bgx..bgz, bax..baz, bmx..bmz.\n"
         "NaN where the filter has no estimate (madgwick: everything after yaw_deg; mahony: all but rate "
         "and\n"
         "bias_gyr). See docs/cli.md.\n";
}

orient::FilterConfig toLibraryConfig(const FilterConfig& cfg) {
  orient::FilterConfig c;
  c.kind = cfg.kind;
  c.ekf = cfg.ekf21;
  c.paper21 = cfg.paper21;
  c.madgwick = cfg.madgwick;
  c.mahony = cfg.mahony;
  return c;
}

namespace {

orient::FilterConfig libraryConfig(const FilterConfig& cfg, bool smooth,
                                   const Ekf21SmootherOptions& smooth_options) {
  if (smooth) checkSmoothable(cfg);
  orient::FilterConfig c = toLibraryConfig(cfg);
  c.smooth = smooth;
  c.smooth_options = smooth_options;
  return c;
}

}  // namespace

Estimator::Estimator(const FilterConfig& cfg, bool smooth, const Ekf21SmootherOptions& smooth_options)
    : cfg_(cfg), filter_(libraryConfig(cfg, smooth, smooth_options)) {
  if (cfg_.q0) filter_.setInitialOrientation(*cfg_.q0);
}

std::uint32_t Estimator::update(const ImuSample& s, double dt) {
  return filter_.updateRow(s.gyr_body, s.acc_body, s.has_mag ? &s.mag_body : nullptr, dt);
}

std::uint32_t Estimator::skip(bool has_mag) { return filter_.skipFlags(has_mag); }

void Estimator::fillRow(std::span<double, kNumEstimateColumns> row, std::uint32_t flags) const {
  // Ekf21 and Paper21 report w >= 0 already; the baselines' sign is made canonical here
  const Quat<double> q = canonical(filter_.quaternion());
  const Vec3<double> rpy = filter_.eulerRad();
  row[1] = q.w();
  row[2] = q.x();
  row[3] = q.y();
  row[4] = q.z();
  for (int i = 0; i < 3; ++i) row[static_cast<std::size_t>(5 + i)] = rad2deg(rpy(i));
  const auto put = [&](std::size_t at, const Vec3<double>& v) {
    row[at] = v(0);
    row[at + 1] = v(1);
    row[at + 2] = v(2);
  };
  const FilterEstimates e = filter_.estimates();
  put(8, e.rate);
  put(11, e.lin_acc);
  put(14, e.field);
  put(17, e.bias_gyr);
  put(20, e.bias_acc);
  put(23, e.bias_mag);
  row[26] = static_cast<double>(flags);
}

std::string Estimator::finalStateSummary() const {
  std::array<double, kNumEstimateColumns> r{};
  fillRow(r, 0);
  // a slower magnetometer: the last row may have had no reading, the bias estimate is still there
  const Ekf21d* ekf = filter_.ekf21();
  if (ekf != nullptr && std::isnan(r[23]) && ekf->getState().mag_seen)
    for (int i = 0; i < 3; ++i) r[static_cast<std::size_t>(23 + i)] = ekf->magBias()(i);
  const char* frame = cfg_.frame == Frame::NED ? "NED" : "ENU";
  std::string s = fmt::format(
      "  final orientation (sensor-to-{}): q = [{:.4f} {:.4f} {:.4f} {:.4f}] (w x y z); roll {:.2f}°, pitch "
      "{:.2f}°, yaw {:.2f}°\n",
      frame, r[1], r[2], r[3], r[4], r[5], r[6], r[7]);
  const auto vec = [&](std::size_t at, double scale, int prec) {
    return fmt::format("[{:.{}f} {:.{}f} {:.{}f}]", r[at] * scale, prec, r[at + 1] * scale, prec,
                       r[at + 2] * scale, prec);
  };
  if (std::isnan(r[17])) {
    s += "  final biases: none estimated by this filter\n";
    return s;
  }
  constexpr double kDeg = 180.0 / 3.14159265358979323846;
  s += fmt::format("  final biases (sensor frame): gyroscope {} °/s", vec(17, kDeg, 3));
  if (!std::isnan(r[20])) s += fmt::format(", accelerometer {} m/s²", vec(20, 1.0, 3));
  if (!std::isnan(r[23])) s += fmt::format(", magnetometer {} µT", vec(23, 1.0, 2));
  s += "\n";
  return s;
}

// ---- input ------------------------------------------------------------------------------------------------

void addInputOptions(CLI::App& app, InputOptions& o) {
  const char* g = "Input";
  app.add_option(
         "--columns", o.columns,
         "Map logical columns to header names: gyr_x=GyroX,acc_x=AccX,... (logical names: t, gyr_x, gyr_y, "
         "gyr_z, acc_x, acc_y, acc_z, mag_x, mag_y, mag_z; defaults t,gx,gy,gz,ax,ay,az,mx,my,mz)")
      ->group(g);
  app.add_option("--gyr-unit", o.gyr_unit, "Gyroscope unit in the file: rad/s, deg/s (also dps) or mdps")
      ->default_str("rad/s")
      ->group(g);
  app.add_option("--acc-unit", o.acc_unit,
                 "Accelerometer unit in the file: m/s2 (also m/s^2), g (9.80665 m/s²) or mg (milli-g)")
      ->default_str("m/s2")
      ->group(g);
  app.add_option("--mag-unit", o.mag_unit,
                 "Magnetometer unit in the file: uT, nT, gauss (also G; 1 G = 100 µT) or mG (milligauss)")
      ->default_str("uT")
      ->group(g);
  app.add_option("--time-unit", o.time_unit, "Unit of the time column: s, ms, us or ns")
      ->default_str("s")
      ->group(g);
  app.add_flag("--no-header", o.no_header,
               "The CSV has no header line: columns by position, t,gx,gy,gz,ax,ay,az[,mx,my,mz] (without t "
               "with --rate); --columns then maps by 1-based column number, e.g. acc_x=2")
      ->group(g);
  app.add_option("--on-bad-line", o.on_bad_line,
                 "A malformed data line (wrong field count, not a number, a truncated last line, serial "
                 "noise): fail (exit 3 naming file, line, column) or skip (left out, counted and listed "
                 "by line number in the summary). Default: fail for a file, skip for stdin")
      ->check(CLI::IsMember({"skip", "fail"}))
      ->group(g);
  app.add_flag("--strict", o.strict,
               "Plausibility checks of the first seconds (units, mapping; see docs/cli.md) are errors "
               "(exit 3) instead of warnings")
      ->group(g);
  app.add_option("--rate", o.rate_hz, "Sampling rate in Hz: no time column needed (t = i / rate)")
      ->check(CLI::PositiveNumber)
      ->group(g);
  app.add_option("--delimiter", o.delimiter,
                 "Field delimiter: auto (detect from the header), ',', ';' or tab")
      ->default_str("auto")
      ->group(g);
  app.add_option(
         "--remap", o.remap,
         "Sensor axes remap applied to gyr, acc and mag before the filter: a signed permutation such as "
         "x,-z,y (new x = old x, new y = -old z, new z = old y)")
      ->group(g);
  app.add_flag("--no-mag", o.no_mag, "Ignore the magnetometer columns (6D: heading only propagated)")
      ->group(g);
}

CsvReadOptions toCsvOptions(const InputOptions& o) {
  CsvReadOptions c;
  c.no_header = o.no_header;
  c.columns = o.no_header ? parseColumnMap(o.columns, positionalColumnMap(!(o.rate_hz > 0)))
                          : parseColumnMap(o.columns);
  if (o.on_bad_line == "skip") c.on_bad_line = BadLinePolicy::Skip;
  c.gyr_unit = parseGyrUnit(o.gyr_unit);
  c.acc_unit = parseAccUnit(o.acc_unit);
  c.mag_unit = parseMagUnit(o.mag_unit);
  c.time_unit = parseTimeUnit(o.time_unit);
  if (o.rate_hz > 0) c.rate_hz = o.rate_hz;
  const std::string d = lower(o.delimiter);
  if (d == "auto" || d.empty()) {
    c.delimiter = '\0';
  } else if (d == "," || d == "comma") {
    c.delimiter = ',';
  } else if (d == ";" || d == "semicolon") {
    c.delimiter = ';';
  } else if (d == "tab" || d == "\\t" || d == "\t") {
    c.delimiter = '\t';
  } else {
    throw UsageError(fmt::format("--delimiter '{}': expected auto, ',', ';' or tab", o.delimiter));
  }
  return c;
}

bool SampleSource::next(ImuSample& s) {
  if (!nextRaw(s)) {
    if (!ended_) {
      ended_ = true;
      if (plausibility_) {
        const auto p = std::move(plausibility_);
        report(p->findings());
      }
      if (report_bad_lines_at_end_ && badLineCount() > 0)
        warn(fmt::format("{}: skipped malformed lines: {}", name_, badLineSummary()));
    }
    return false;
  }
  if (plausibility_) {
    plausibility_->add(s);
    if (plausibility_->ready()) {
      const auto p = std::move(plausibility_);
      report(p->findings());
    }
  }
  if (no_mag_) {
    s.has_mag = false;
    s.mag_body.setZero();
  }
  if (!remap_.identity()) {
    s.gyr_body = remap_.apply(s.gyr_body);
    s.acc_body = remap_.apply(s.acc_body);
    if (s.has_mag) s.mag_body = remap_.apply(s.mag_body);
  }
  return true;
}

std::string SampleSource::where() const {
  if (std::string_view(locationKind()) == "line") return fmt::format("{}:{}", name_, location());
  return fmt::format("{}: sample {}", name_, location());
}

void SampleSource::report(const std::vector<InputWarning>& findings) const {
  for (const auto& f : findings) {
    if (strict_) throw DataError(name_, fmt::format("check {} failed (--strict): {}", f.check, f.message));
    warn(fmt::format("{}: {} [check {}; --strict makes it an error]", name_, f.message, f.check));
  }
}

std::string SampleSource::badLineSummary(std::size_t max_listed) const {
  const std::size_t n = badLineCount();
  if (n == 0) return {};
  const auto lines = badLines();
  std::string list;
  std::size_t shown = 0;
  for (const auto& b : lines) {
    if (shown == max_listed) break;
    if (!list.empty()) list += "; ";
    list += fmt::format("line {}: {}", b.line, b.reason);
    ++shown;
  }
  if (n > shown) list += fmt::format("; and {} more", n - shown);
  return fmt::format("{} ({})", n, list);
}

DataError SampleSource::errorHere(const std::string& message) const {
  if (std::string_view(locationKind()) == "line") return DataError(name_, location(), 0, {}, message);
  return DataError(name_, fmt::format("sample {}: {}", location(), message));
}

namespace {

/// CSV file through CsvImuReader; progress estimated from the bytes per line of the first 64 KiB.
class CsvFileSource final : public SampleSource {
 public:
  CsvFileSource(const std::string& path, const CsvReadOptions& opts)
      : reader_(path, opts), fail_(opts.on_bad_line == BadLinePolicy::Fail) {
    name_ = path;
    std::error_code ec;
    size_ = fs::file_size(path, ec);
    if (ec) size_ = 0;
    if (size_ > 0) {
      std::ifstream f(path, std::ios::binary);
      std::string buf(65536, '\0');
      f.read(buf.data(), static_cast<std::streamsize>(buf.size()));
      const auto got = static_cast<std::size_t>(f.gcount());
      const auto lines = std::count(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(got), '\n');
      if (lines > 0) bytes_per_line_ = static_cast<double>(got) / static_cast<double>(lines);
    }
  }
  bool nextRaw(ImuSample& s) override {
    try {
      return reader_.next(s);
    } catch (const DataError& e) {
      if (e.line() == 0 || !fail_) throw;
      throw DataError(e.file(), e.line(), e.column(), e.column_name(),
                      e.message() + " (--on-bad-line skip leaves such lines out)");
    }
  }
  std::size_t location() const override { return reader_.line(); }
  bool hasMag() const override { return reader_.hasMag() && !no_mag_; }
  std::size_t badLineCount() const override { return reader_.badLineCount(); }
  std::vector<BadLine> badLines() const override { return reader_.badLines(); }
  std::vector<InputWarning> headerWarnings() const { return reader_.headerWarnings(); }
  double progress() const override {
    if (size_ == 0 || bytes_per_line_ <= 0) return -1;
    return std::min(1.0, static_cast<double>(reader_.line()) * bytes_per_line_ / static_cast<double>(size_));
  }
  std::uint64_t sizeBytes() const override { return size_; }

 private:
  CsvImuReader reader_;
  bool fail_ = true;
  std::uint64_t size_ = 0;
  double bytes_per_line_ = 0;
};

/// BROAD HDF5 trial, streamed in blocks of kBlock samples (BroadImuStream): memory does not grow
/// with the recording.
class Hdf5Source final : public SampleSource {
 public:
  explicit Hdf5Source(const std::string& path) : in_(path), block_(kBlock) {
    name_ = path;
    std::error_code ec;
    size_ = fs::file_size(path, ec);
    if (ec) size_ = 0;
  }
  bool nextRaw(ImuSample& s) override {
    if (at_ == got_) {
      got_ = in_.read(block_);
      at_ = 0;
      if (got_ == 0) return false;
    }
    s = block_[at_++];
    ++i_;
    return true;
  }
  std::size_t location() const override { return i_; }
  const char* locationKind() const override { return "sample"; }
  bool hasMag() const override { return !no_mag_; }
  double progress() const override {
    return in_.size() == 0 ? 1.0 : static_cast<double>(i_) / static_cast<double>(in_.size());
  }
  std::uint64_t sizeBytes() const override { return size_; }

 private:
  static constexpr std::size_t kBlock = 4096;
  BroadImuStream in_;
  std::vector<ImuSample> block_;
  std::size_t at_ = 0, got_ = 0, i_ = 0;
  std::uint64_t size_ = 0;
};

/// CSV on standard input (or a FIFO), for live streams: one CsvImuReader reading with read(2), which
/// returns whatever the pipe holds instead of waiting for a block to fill, so each sample is passed
/// on as soon as its line is complete. Memory is bounded by the longest line plus one read.
class StdinCsvSource final : public SampleSource {
 public:
  explicit StdinCsvSource(const CsvReadOptions& opts, int fd = STDIN_FILENO, std::string name = "<stdin>")
      : fd_(fd), reader_(readerOf(fd, name, opts)) {
    name_ = std::move(name);
  }
  ~StdinCsvSource() override {
    if (fd_ != STDIN_FILENO) ::close(fd_);
  }
  StdinCsvSource(const StdinCsvSource&) = delete;
  StdinCsvSource& operator=(const StdinCsvSource&) = delete;
  bool nextRaw(ImuSample& s) override { return reader_.next(s); }
  std::size_t location() const override { return reader_.line(); }
  bool hasMag() const override { return reader_.hasMag() && !no_mag_; }
  bool live() const override { return true; }
  std::size_t badLineCount() const override { return reader_.badLineCount(); }
  std::vector<BadLine> badLines() const override { return reader_.badLines(); }
  std::vector<InputWarning> headerWarnings() const { return reader_.headerWarnings(); }

 private:
  /// What is available on `fd`, up to n bytes; 0 at the end of input or once a signal asked the
  /// live input to end (stopLiveInputOnSignal()).
  static std::size_t readAvailable(int fd, const std::string& name, char* dst, std::size_t n) {
    for (;;) {
      if (liveInputSignal() != 0) return 0;
      const ssize_t got = ::read(fd, dst, n);
      if (got >= 0) return static_cast<std::size_t>(got);
      if (errno != EINTR) throw IoError(name, fmt::format("read error: {}", std::strerror(errno)));
    }
  }
  static CsvImuReader readerOf(int fd, const std::string& name, const CsvReadOptions& opts) {
    return CsvImuReader([fd, name](char* dst, std::size_t n) { return readAvailable(fd, name, dst, n); },
                        name, opts);
  }

  int fd_ = STDIN_FILENO;
  CsvImuReader reader_;
};

bool hdf5Extension(const std::string& path) {
  const std::string ext = lower(fs::path(path).extension().string());
  return ext == ".h5" || ext == ".hdf5" || ext == ".he5" || ext == ".hdf";
}

}  // namespace

/// A source of samples merged in memory (by mergeSensorStreams) from readings of each sensor.
class MergedSamplesSource : public SampleSource {
 public:
  bool nextRaw(ImuSample& s) override {
    if (i_ >= samples_.size()) return false;
    s = samples_[i_++];
    return true;
  }
  std::size_t location() const override { return i_; }
  const char* locationKind() const override { return "merged sample"; }
  bool hasMag() const override { return has_mag_ && !no_mag_; }
  double progress() const override {
    return samples_.empty() ? 1.0 : static_cast<double>(i_) / static_cast<double>(samples_.size());
  }
  std::uint64_t sizeBytes() const override { return size_; }
  bool merged() const override { return true; }

 protected:
  std::vector<ImuSample> samples_;
  std::size_t i_ = 0;
  std::uint64_t size_ = 0;
  bool has_mag_ = false;
};

/// Separate per-sensor CSV files (orient run --gyr G.csv --acc A.csv [--mag M.csv]): each read whole
/// (its own time column, its own rate), merged by mergeSensorStreams() into one sample per distinct
/// time stamp; a sensor without a reading at that time is NaN (absent) in it.
class MergedSensorSource final : public MergedSamplesSource {
 public:
  MergedSensorSource(const std::array<std::string, 3>& paths, const CsvReadOptions& base) {
    static constexpr std::array<const char*, 3> kWhat{"gyroscope", "accelerometer", "magnetometer"};
    std::array<std::vector<SensorReading>, 3> streams;
    std::vector<std::string> names;
    for (std::size_t k = 0; k < 3; ++k) {
      names.push_back(paths[k]);
      if (paths[k].empty()) continue;
      if (!name_.empty()) name_ += "+";
      name_ += paths[k];
      std::error_code ec;
      size_ += fs::file_size(paths[k], ec);
      streams[k] = readSensor(paths[k], k, base, kWhat[k]);
    }
    has_mag_ = !paths[2].empty();
    samples_ = mergeSensorStreams(streams[0], streams[1], streams[2], names);
  }

 private:
  /// The file of sensor k: the time column and x,y,z (or the sensor's own names, gx,gy,gz, ...).
  static std::vector<SensorReading> readSensor(const std::string& path, std::size_t k,
                                               const CsvReadOptions& base, const char* what) {
    const auto attempt = [&](bool xyz) {
      CsvReadOptions o = base;
      o.sensor_columns_optional = true;
      o.require_mag = false;
      for (std::size_t c = 1; c < kNumImuColumns; ++c) {
        const bool mine = c >= 1 + 3 * k && c < 4 + 3 * k;
        if (!mine) {
          o.columns.names[c] = "\x01unused";  // a control byte: never a header name
        } else if (xyz) {
          o.columns.names[c] = std::string(1, static_cast<char>('x' + (c - 1) % 3));
        }
      }
      return o;
    };
    std::optional<CsvImuReader> reader;
    try {
      reader.emplace(path, attempt(true));
    } catch (const DataError& e) {
      if (std::string_view(e.message()).find("missing required") == std::string_view::npos) throw;
      try {
        reader.emplace(path, attempt(false));
      } catch (const DataError&) {
        throw DataError(e.file(), e.line(), e.column(), e.column_name(),
                        fmt::format("{} (a {} file has a time column and x,y,z)", e.message(), what));
      }
    }
    std::vector<SensorReading> out;
    ImuSample s;
    while (reader->next(s)) {
      const Vec3<double>& v = k == 0 ? s.gyr_body : k == 1 ? s.acc_body : s.mag_body;
      out.push_back({s.t, v});
    }
    return out;
  }
};

/// Long-format CSV: a header with the time column (t, or --columns t=NAME), `sensor` and x,y,z, one
/// reading per line, `sensor` naming the sensor (gyr, gyro, gyroscope; acc, accel, accelerometer;
/// mag, magnetometer; case-insensitive). Read whole, split by sensor and merged like separate files.
/// Lines and fields come from CsvTokenizer; every field read must hold a number (no empty fields).
class LongFormatSource final : public MergedSamplesSource {
 public:
  LongFormatSource(const std::string& path, const CsvReadOptions& opts) {
    name_ = path;
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path, "cannot open for reading");
    std::error_code ec;
    size_ = fs::file_size(path, ec);
    const std::array<std::vector<SensorReading>, 3> streams = readStreams(in, path, opts);
    has_mag_ = !streams[2].empty();
    const std::vector<std::string> names{path + " (gyr)", path + " (acc)", path + " (mag)"};
    samples_ = mergeSensorStreams(streams[0], streams[1], streams[2], names);
  }

  /// True when the header line of `path` (within its first 100 lines) names a `sensor` column and
  /// x, y, z (long format).
  static bool detect(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    CsvTokenizer tok(path);
    CsvLine line;
    std::vector<std::string_view> fields;
    if (tok.nextRow(in, line, fields) != CsvTokenizer::Status::Line || line.number > 100) return false;
    const auto has = [&](std::string_view name) {
      return std::any_of(fields.begin(), fields.end(), [&](std::string_view f) {
        return detail::iequals(trimField(f, tok.delimiter()), name);
      });
    };
    return has("sensor") && has("x") && has("y") && has("z");
  }

 private:
  /// Where the columns are, from the header row.
  struct Layout {
    std::vector<std::string> header;
    std::size_t t = 0, sensor = 0;
    std::array<std::size_t, 3> xyz{};
  };

  /// Every reading of the file, per sensor (gyr, acc, mag), in SI units.
  static std::array<std::vector<SensorReading>, 3> readStreams(std::istream& in, const std::string& path,
                                                               const CsvReadOptions& opts) {
    CsvTokenizer tok(path, opts.delimiter);
    CsvLine line;
    std::vector<std::string_view> fields;
    if (tok.nextRow(in, line, fields) != CsvTokenizer::Status::Line)
      throw DataError(path, "empty file: no header");
    const Layout lay = layout(fields, tok.delimiter(), opts.columns.names[0], path, line.number);
    const double tf = toSiFactor(opts.time_unit);
    const std::array<double, 3> vf{toSiFactor(opts.gyr_unit), toSiFactor(opts.acc_unit),
                                   toSiFactor(opts.mag_unit)};
    std::array<std::vector<SensorReading>, 3> streams;
    while (tok.nextRow(in, line, fields) == CsvTokenizer::Status::Line) {
      for (auto& f : fields) f = trimField(f, tok.delimiter());
      const Row row{fields, lay, path, line.number};
      const std::size_t k = row.sensor();
      SensorReading r;
      r.t = row.number(lay.t) * tf;
      for (std::size_t a = 0; a < 3; ++a) r.v(static_cast<Eigen::Index>(a)) = row.number(lay.xyz[a]) * vf[k];
      streams[k].push_back(r);
    }
    if (streams[0].empty() || streams[1].empty())
      throw DataError(path,
                      "a long-format file needs gyroscope and accelerometer readings (sensor gyr and acc)");
    return streams;
  }

  static Layout layout(const std::vector<std::string_view>& fields, char delim, const std::string& time_name,
                       const std::string& path, std::size_t line) {
    Layout lay;
    for (const std::string_view f : fields) lay.header.emplace_back(trimField(f, delim));
    lay.t = find(lay.header, time_name, path, line);
    lay.sensor = find(lay.header, "sensor", path, line);
    lay.xyz = {find(lay.header, "x", path, line), find(lay.header, "y", path, line),
               find(lay.header, "z", path, line)};
    return lay;
  }

  static std::size_t find(const std::vector<std::string>& h, const std::string& name, const std::string& path,
                          std::size_t line) {
    for (std::size_t i = 0; i < h.size(); ++i)
      if (h[i] == name) return i;
    for (std::size_t i = 0; i < h.size(); ++i)
      if (detail::iequals(h[i], name)) return i;
    throw DataError(path, line, 0, {},
                    fmt::format("long-format header (t,sensor,x,y,z) has no column '{}'", name));
  }

  /// One data row (fields trimmed), with what its error messages name.
  struct Row {
    const std::vector<std::string_view>& f;
    const Layout& lay;
    const std::string& path;
    std::size_t line;

    /// The sensor of the row (0 gyr, 1 acc, 2 mag); checks the field count first.
    [[nodiscard]] std::size_t sensor() const {
      if (f.size() != lay.header.size())
        throw DataError(
            path, line, 0, {},
            fmt::format("expected {} fields (as in the header), found {}", lay.header.size(), f.size()));
      const int k = sensorIndex(detail::lower(f[lay.sensor]));
      if (k < 0)
        throw DataError(path, line, lay.sensor + 1, lay.header[lay.sensor],
                        fmt::format("unknown sensor '{}' (gyr, acc or mag)", f[lay.sensor]));
      return static_cast<std::size_t>(k);
    }
    /// The number in column `col`.
    [[nodiscard]] double number(std::size_t col) const {
      const std::string_view s = f[col];
      double v = 0;
      const char* b = s.data();
      if (!s.empty() && s.front() == '+') ++b;
      const auto r = std::from_chars(b, s.data() + s.size(), v);
      if (s.empty() || r.ec != std::errc() || r.ptr != s.data() + s.size())
        throw DataError(path, line, col + 1, lay.header[col],
                        fmt::format("expected a number, found '{}'", s));
      return v;
    }
  };

  static int sensorIndex(const std::string& s) {
    if (s == "gyr" || s == "gyro" || s == "gyroscope" || s == "g") return 0;
    if (s == "acc" || s == "accel" || s == "accelerometer" || s == "a") return 1;
    if (s == "mag" || s == "magnetometer" || s == "magn" || s == "m") return 2;
    return -1;
  }
};

bool hasHdf5Signature(const std::string& path) {
  static constexpr char kSig[8] = {'\x89', 'H', 'D', 'F', '\r', '\n', '\x1a', '\n'};
  std::ifstream f(path, std::ios::binary);
  char b[8] = {};
  f.read(b, 8);
  return f.gcount() == 8 && std::memcmp(b, kSig, 8) == 0;
}

namespace {

/// CSV on standard input; its header findings are added to `findings`.
std::unique_ptr<SampleSource> openStdin(const CsvReadOptions& csv, std::vector<InputWarning>& findings) {
  auto s = std::make_unique<StdinCsvSource>(csv);
  for (auto& w : s->headerWarnings()) findings.push_back(std::move(w));
  return s;
}

/// A named input: a FIFO or device read once as a live stream, a BROAD HDF5 file, a long-format
/// CSV or an IMU CSV (whose header findings are added to `findings`).
std::unique_ptr<SampleSource> openPath(const std::string& path, const CsvReadOptions& csv,
                                       const InputOptions& o, std::vector<InputWarning>& findings) {
  std::error_code ec;
  const auto st = fs::status(path, ec);
  if (!fs::exists(st)) throw IoError(path, "no such file");
  if (fs::is_directory(st)) throw IoError(path, "is a directory, expected a file");
  if (!fs::is_regular_file(st)) {  // FIFO, <(...), a device: read once, as a live stream
    if (hdf5Extension(path)) throw IoError(path, "HDF5 input must be a regular file (not a pipe)");
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) throw IoError(path, fmt::format("cannot open: {}", std::strerror(errno)));
    return std::make_unique<StdinCsvSource>(csv, fd, path);
  }
  if (hdf5Extension(path) || hasHdf5Signature(path)) {
    if (o.rate_hz > 0 || !o.columns.empty())
      warn("--rate / --columns / unit options do not apply to HDF5 input (BROAD layout, SI units)");
    return std::make_unique<Hdf5Source>(path);
  }
  if (LongFormatSource::detect(path)) return std::make_unique<LongFormatSource>(path, csv);
  auto s = std::make_unique<CsvFileSource>(path, csv);
  for (auto& w : s->headerWarnings()) findings.push_back(std::move(w));
  return s;
}

}  // namespace

std::unique_ptr<SampleSource> openSource(const std::string& path, const InputOptions& o) {
  CsvReadOptions csv = toCsvOptions(o);
  if (o.on_bad_line.empty() && path == "-") csv.on_bad_line = BadLinePolicy::Skip;
  const Remap remap = o.remap.empty() ? Remap{} : parseRemap(o.remap);
  std::vector<InputWarning> header_findings;
  if (remap.determinant() < 0)
    header_findings.push_back(
        {"reflection", fmt::format("--remap {} is a reflection (determinant -1): the remapped axes are "
                                   "left-handed, which no mounting gives; flip the sign of one axis",
                                   o.remap)});
  std::unique_ptr<SampleSource> src =
      path == "-" ? openStdin(csv, header_findings) : openPath(path, csv, o, header_findings);
  src->remap_ = remap;
  src->no_mag_ = o.no_mag;
  src->strict_ = o.strict;
  if (o.no_mag)  // the user chose 6D: unmapped magnetometer-like columns are expected
    std::erase_if(header_findings, [](const InputWarning& w) { return w.check == "mag-columns"; });
  src->report(header_findings);
  // HDF5 input is SI by definition: check it against the default units
  const bool hdf5 = dynamic_cast<Hdf5Source*>(src.get()) != nullptr;
  src->plausibility_ = std::make_unique<InputPlausibility>(hdf5 ? CsvReadOptions{} : csv);
  return src;
}

std::unique_ptr<SampleSource> openSensorFiles(const std::array<std::string, 3>& paths,
                                              const InputOptions& o) {
  if (paths[0].empty() || paths[1].empty())
    throw UsageError("separate sensor files need at least --gyr FILE and --acc FILE (and --mag FILE for 9D)");
  if (o.rate_hz > 0)
    throw UsageError("--rate does not apply to separate sensor files: each has its own time column");
  if (o.no_header) throw UsageError("--no-header does not apply to separate sensor files (header t,x,y,z)");
  for (const auto& p : paths) {
    if (p.empty()) continue;
    if (p == "-") throw UsageError("separate sensor files must be files, not '-'");
    std::error_code ec;
    const auto st = fs::status(p, ec);
    if (!fs::exists(st)) throw IoError(p, "no such file");
    if (!fs::is_regular_file(st)) throw IoError(p, "is not a regular file");
  }
  auto src = std::make_unique<MergedSensorSource>(paths, toCsvOptions(o));
  src->remap_ = o.remap.empty() ? Remap{} : parseRemap(o.remap);
  src->no_mag_ = o.no_mag;
  src->strict_ = o.strict;
  return src;
}

// ---- output
// -------------------------------------------------------------------------------------------------

void addOutputOptions(CLI::App& app, OutputOptions& o) {
  app.add_option("-o,--output", o.path, "Output file (default: standard output; '-' = standard output)")
      ->group("Output");
  app.add_option("--format", o.format,
                 "Output format: csv, jsonl (one JSON object per line; NaN as null) or hdf5 (one dataset per "
                 "quantity; the default for -o NAME.h5/.hdf5)")
      ->default_str("csv")
      ->check(CLI::IsMember({"csv", "jsonl", "hdf5"}, CLI::ignore_case))
      ->group("Output");
  app.add_option("--every", o.every, "Write every N-th row only (rows 1, N+1, 2N+1, ...)")
      ->default_str("1")
      ->check(CLI::PositiveNumber)
      ->group("Output");
}

namespace {
// Temporary output files to remove when a signal ends the process (async-signal-safe unlink).
constexpr int kMaxTemps = 8;
char g_temps[kMaxTemps][4096];
volatile std::sig_atomic_t g_temp_used[kMaxTemps] = {};

extern "C" void onTerminatingSignal(int sig) {
  for (int i = 0; i < kMaxTemps; ++i)
    if (g_temp_used[i] != 0) ::unlink(g_temps[i]);
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

int registerTemp(const std::string& path) {
  static bool installed = false;
  if (!installed) {
    std::signal(SIGINT, onTerminatingSignal);
    std::signal(SIGTERM, onTerminatingSignal);
    std::signal(SIGHUP, onTerminatingSignal);
    installed = true;
  }
  for (int i = 0; i < kMaxTemps; ++i) {
    if (g_temp_used[i] == 0 && path.size() < sizeof g_temps[i]) {
      std::memcpy(g_temps[i], path.c_str(), path.size() + 1);
      g_temp_used[i] = 1;
      return i;
    }
  }
  return -1;
}

void unregisterTemp(const std::string& path) {
  for (int i = 0; i < kMaxTemps; ++i)
    if (g_temp_used[i] != 0 && path == g_temps[i]) g_temp_used[i] = 0;
}
}  // namespace

namespace {
volatile std::sig_atomic_t g_live_signal = 0;
extern "C" void onLiveSignal(int sig) { g_live_signal = sig; }
}  // namespace

void stopLiveInputOnSignal() {
  struct sigaction sa {};
  sa.sa_handler = onLiveSignal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;  // no SA_RESTART: a blocked read(2) returns EINTR
  for (int sig : {SIGINT, SIGTERM, SIGHUP}) ::sigaction(sig, &sa, nullptr);
}

int liveInputSignal() { return g_live_signal; }

OutputTarget::OutputTarget(const std::string& path, bool direct) : path_(path) {
  if (path.empty() || path == "-") {
    to_stdout_ = true;
    name_ = "<stdout>";
    return;
  }
  name_ = path;
  const fs::path p(path);
  std::error_code ec;
  if (fs::is_directory(p, ec)) throw IoError(path, "is a directory, expected an output file name");
  const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
  if (!fs::is_directory(dir, ec))
    throw IoError(path, fmt::format("directory '{}' does not exist", dir.string()));
  tmp_ = direct ? path : (dir / fmt::format(".{}.tmp-{}", p.filename().string(), ::getpid())).string();
  constexpr std::size_t kBuf = 1 << 20;
  buf_ = std::make_unique<char[]>(kBuf);
  file_.rdbuf()->pubsetbuf(buf_.get(), kBuf);
  if (direct) {
    direct_ = true;
    file_.open(tmp_, std::ios::binary | std::ios::trunc);
    if (!file_) throw IoError(path, fmt::format("cannot open for writing: {}", std::strerror(errno)));
    return;
  }
  registerTemp(tmp_);
  file_.open(tmp_, std::ios::binary | std::ios::trunc);
  if (!file_) {
    unregisterTemp(tmp_);
    throw IoError(path, fmt::format("cannot open for writing: {}", std::strerror(errno)));
  }
}

OutputTarget::~OutputTarget() {
  if (direct_) return;  // what was written stays
  if (!to_stdout_ && !committed_) {
    file_.close();
    std::error_code ec;
    fs::remove(tmp_, ec);
    unregisterTemp(tmp_);
  }
}

std::ostream& OutputTarget::stream() { return to_stdout_ ? std::cout : file_; }

void OutputTarget::commit() {
  if (to_stdout_) {
    std::cout.flush();
    if (!std::cout) throw IoError(name_, "write failed");
    committed_ = true;
    return;
  }
  file_.flush();
  if (!file_) throw IoError(path_, "write failed (disk full?)");
  file_.close();
  if (file_.fail()) throw IoError(path_, "close failed");
  committed_ = direct_;
  if (direct_) return;
  std::error_code ec;
  fs::rename(tmp_, path_, ec);
  if (ec) throw IoError(path_, fmt::format("cannot rename the temporary output onto it: {}", ec.message()));
  unregisterTemp(tmp_);
  committed_ = true;
}

std::unique_ptr<RowWriter> makeWriter(const OutputOptions& o, OutputTarget& target,
                                      std::vector<std::string> columns, bool flush_each_row) {
  WriteOptions w;
  w.flush_each_row = flush_each_row;
  return makeRowWriter(parseOutputFormat(lower(o.format)), target.stream(), std::move(columns), w,
                       target.name());
}

// ---- progress
// -----------------------------------------------------------------------------------------------

Progress::Progress(bool enabled)
    : enabled_(enabled && stderrIsTty()), start_(std::chrono::steady_clock::now()), last_(start_) {}

Progress::~Progress() { finish(); }

void Progress::update(double fraction, std::uint64_t samples) {
  if (!enabled_) return;
  if ((++calls_ & 1023u) != 0) return;  // look at the clock every 1024 samples only
  const auto now = std::chrono::steady_clock::now();
  if (now - start_ < std::chrono::seconds(1) || now - last_ < std::chrono::milliseconds(200)) return;
  last_ = now;
  shown_ = true;
  const double secs = std::chrono::duration<double>(now - start_).count();
  if (fraction >= 0) {
    constexpr int kWidth = 30;
    const int filled = std::clamp(static_cast<int>(fraction * kWidth), 0, kWidth);
    const std::string bar = std::string(static_cast<std::size_t>(filled), '#') +
                            std::string(static_cast<std::size_t>(kWidth - filled), '-');
    fmt::print(stderr, "\r[{}] {:5.1f}%  {} samples  {:.1f} s", bar, 100.0 * fraction, samples, secs);
  } else {
    fmt::print(stderr, "\r{} samples  {:.1f} s", samples, secs);
  }
  std::fflush(stderr);
}

void Progress::finish() {
  if (shown_) {
    fmt::print(stderr, "\r\033[K");
    std::fflush(stderr);
    shown_ = false;
  }
}

}  // namespace orient::cli
