// orient CLI — shared option handling (see cli_common.hpp).
#include "cli_common.hpp"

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

namespace fs = std::filesystem;

namespace orient::cli {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

std::string lower(std::string_view s) {
  std::string r(s);
  for (char& c : r) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return r;
}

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
    std::string_view f = trim(text.substr(p, q - p));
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
    std::string_view f = trim(spec.substr(p, q - p));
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

FilterConfig resolveFilter(const FilterOptions& o) {
  FilterConfig c;
  c.kind = parseFilterKind(o.filter);
  const auto apply = [&](auto& params) {
    if (!o.params_file.empty()) applyParamsJson(params, o.params_file);
    for (const auto& s : o.sets) applyParamAssignment(params, s);
  };
  switch (c.kind) {
    case FilterKind::Ekf21:
      if (!o.params_file.empty()) applyParamsJson(c.ekf21, o.params_file);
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

const std::vector<std::string>& estimateColumns() {
  static const std::vector<std::string> cols = {
      "t",   "qw",  "qx",  "qy",  "qz",  "roll_deg", "pitch_deg", "yaw_deg", "wx",
      "wy",  "wz",  "lax", "lay", "laz", "fx",       "fy",        "fz",      "bgx",
      "bgy", "bgz", "bax", "bay", "baz", "bmx",      "bmy",       "bmz",     "flags"};
  return cols;
}

Estimator::Estimator(const FilterConfig& cfg) : cfg_(cfg) {
  switch (cfg_.kind) {
    case FilterKind::Ekf21:
      if (cfg_.ekf21.model == Ekf21Model::Paper21) {
        paper21_ = std::make_unique<Paper21d>(cfg_.ekf21, cfg_.paper21);
        if (cfg_.q0) paper21_->setInitialOrientation(*cfg_.q0);
      } else {
        ekf_ = std::make_unique<Ekf21d>(cfg_.ekf21);
        if (cfg_.q0) ekf_->setInitialOrientation(*cfg_.q0);
      }
      break;
    case FilterKind::Madgwick:
      madgwick_ = std::make_unique<Madgwick<double>>(cfg_.madgwick);
      if (cfg_.q0) madgwick_->setQuaternion(cfg_.frame == Frame::NED ? nedToEnu(*cfg_.q0) : *cfg_.q0);
      break;
    case FilterKind::Mahony:
      mahony_ = std::make_unique<Mahony<double>>(cfg_.mahony);
      if (cfg_.q0) mahony_->setQuaternion(cfg_.frame == Frame::NED ? nedToEnu(*cfg_.q0) : *cfg_.q0);
      break;
  }
}

std::uint32_t Estimator::update(const ImuSample& s, double dt) {
  std::uint32_t flags = 0;
  if (ekf_) {
    flags = s.has_mag ? ekf_->update(s.gyr_body, s.acc_body, s.mag_body, dt)
                      : ekf_->update(s.gyr_body, s.acc_body, dt);
  } else if (paper21_) {
    flags = s.has_mag ? paper21_->update(s.gyr_body, s.acc_body, s.mag_body, dt)
                      : paper21_->update(s.gyr_body, s.acc_body, dt);
  } else {
    const bool finite =
        s.gyr_body.allFinite() && s.acc_body.allFinite() && (!s.has_mag || s.mag_body.allFinite());
    if (!finite) {
      flags = kFlagRejected;
    } else if (madgwick_) {
      if (s.has_mag) {
        madgwick_->update(s.gyr_body, s.acc_body, s.mag_body, dt);
      } else {
        madgwick_->update(s.gyr_body, s.acc_body, dt);
      }
    } else {
      if (s.has_mag) {
        mahony_->update(s.gyr_body, s.acc_body, s.mag_body, dt);
      } else {
        mahony_->update(s.gyr_body, s.acc_body, dt);
      }
    }
    if (finite) last_gyr_ = s.gyr_body;
    if (!s.has_mag) flags |= kFlagNoMag;
  }
  last_flags_ = flags;
  return flags;
}

std::uint32_t Estimator::skip(bool has_mag) {
  std::uint32_t f = kFlagRejected | (has_mag ? 0u : std::uint32_t(kFlagNoMag));
  if (ekf_ && !ekf_->getState().init_done) f |= kFlagInitialising;
  if (paper21_ && !paper21_->getState().init_done) f |= kFlagInitialising;
  last_flags_ = f;
  return f;
}

void Estimator::fillRow(std::span<double, kNumEstimateColumns> row, std::uint32_t flags) const {
  Quat<double> q;
  Vec3<double> rpy;
  if (ekf_) {
    q = ekf_->quaternion();
    rpy = ekf_->eulerRad();
  } else if (paper21_) {
    q = paper21_->quaternion();
    rpy = paper21_->eulerRad();
  } else {
    const Quat<double> q_enu = madgwick_ ? madgwick_->quaternion() : mahony_->quaternion();
    q = canonical(cfg_.frame == Frame::NED ? enuToNed(q_enu) : q_enu);
    rpy = quatToEuler(q);
  }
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
  const Vec3<double> nan3 = Vec3<double>::Constant(kNaN);
  if (ekf_) {
    const bool no_mag = (ekf_->flags() & kFlagNoMag) != 0;
    put(8, ekf_->rate());
    put(11, ekf_->linAcc());
    put(14, no_mag ? nan3 : ekf_->field());
    put(17, ekf_->gyrBias());
    put(20, ekf_->accBias());
    put(23, no_mag ? nan3 : ekf_->magBias());
  } else if (paper21_) {
    const bool no_mag = (paper21_->flags() & kFlagNoMag) != 0;
    put(8, paper21_->rate());
    put(11, paper21_->linAcc());
    put(14, no_mag ? nan3 : paper21_->field());
    put(17, paper21_->gyrBias());
    put(20, paper21_->accBias());
    put(23, no_mag ? nan3 : paper21_->magBias());
  } else if (mahony_) {
    put(8, last_gyr_ - mahony_->gyrBias());
    put(11, nan3);
    put(14, nan3);
    put(17, mahony_->gyrBias());
    put(20, nan3);
    put(23, nan3);
  } else {
    for (std::size_t i = 8; i < 26; ++i) row[i] = kNaN;
  }
  row[26] = static_cast<double>(flags);
}

// ---- input ------------------------------------------------------------------------------------------------

void addInputOptions(CLI::App& app, InputOptions& o) {
  const char* g = "Input";
  app.add_option(
         "--columns", o.columns,
         "Map logical columns to header names: gyr_x=GyroX,acc_x=AccX,... (logical names: t, gyr_x, gyr_y, "
         "gyr_z, acc_x, acc_y, acc_z, mag_x, mag_y, mag_z; defaults t,gx,gy,gz,ax,ay,az,mx,my,mz)")
      ->group(g);
  app.add_option("--gyr-unit", o.gyr_unit, "Gyroscope unit in the file: rad/s or deg/s")
      ->default_str("rad/s")
      ->group(g);
  app.add_option("--acc-unit", o.acc_unit, "Accelerometer unit in the file: m/s2 or g (9.80665 m/s²)")
      ->default_str("m/s2")
      ->group(g);
  app.add_option("--mag-unit", o.mag_unit, "Magnetometer unit in the file: uT, nT, gauss or mG")
      ->default_str("uT")
      ->group(g);
  app.add_option("--time-unit", o.time_unit, "Unit of the time column: s, ms, us or ns")
      ->default_str("s")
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
  c.columns = parseColumnMap(o.columns);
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
  if (!nextRaw(s)) return false;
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

DataError SampleSource::errorHere(const std::string& message) const {
  if (std::string_view(locationKind()) == "line") return DataError(name_, location(), 0, {}, message);
  return DataError(name_, fmt::format("sample {}: {}", location(), message));
}

namespace {

/// CSV file through CsvImuReader; progress estimated from the bytes per line of the first 64 KiB.
class CsvFileSource final : public SampleSource {
 public:
  CsvFileSource(const std::string& path, const CsvReadOptions& opts) : reader_(path, opts) {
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
  bool nextRaw(ImuSample& s) override { return reader_.next(s); }
  std::size_t location() const override { return reader_.line(); }
  bool hasMag() const override { return reader_.hasMag() && !no_mag_; }
  double progress() const override {
    if (size_ == 0 || bytes_per_line_ <= 0) return -1;
    return std::min(1.0, static_cast<double>(reader_.line()) * bytes_per_line_ / static_cast<double>(size_));
  }
  std::uint64_t sizeBytes() const override { return size_; }

 private:
  CsvImuReader reader_;
  std::uint64_t size_ = 0;
  double bytes_per_line_ = 0;
};

/// BROAD HDF5 trial (read whole: BROAD trials are a few MB).
class Hdf5Source final : public SampleSource {
 public:
  explicit Hdf5Source(const std::string& path) : samples_(readBroadImu(path)) {
    name_ = path;
    std::error_code ec;
    size_ = fs::file_size(path, ec);
    if (ec) size_ = 0;
  }
  bool nextRaw(ImuSample& s) override {
    if (i_ >= samples_.size()) return false;
    s = samples_[i_++];
    return true;
  }
  std::size_t location() const override { return i_; }
  const char* locationKind() const override { return "sample"; }
  bool hasMag() const override { return !no_mag_; }
  double progress() const override {
    return samples_.empty() ? 1.0 : static_cast<double>(i_) / static_cast<double>(samples_.size());
  }
  std::uint64_t sizeBytes() const override { return size_; }

 private:
  std::vector<ImuSample> samples_;
  std::size_t i_ = 0;
  std::uint64_t size_ = 0;
};

/// CSV on standard input, for live streams. CsvImuReader reads its input in large blocks, which on a
/// pipe would wait for a block to fill; so this source reads whatever is available (read(2)), and
/// parses each batch of complete lines with a CsvImuReader over "header + batch" (line numbers and
/// sample times mapped back to the whole stream). Memory is bounded by the largest batch (64 KiB) plus
/// the longest line.
class StdinCsvSource final : public SampleSource {
 public:
  explicit StdinCsvSource(const CsvReadOptions& opts) : opts_(opts) {
    name_ = "<stdin>";
    batch_opts_ = opts_;
    readHeader();
  }
  bool nextRaw(ImuSample& s) override {
    for (;;) {
      if (reader_) {
        bool got = false;
        try {
          got = reader_->next(s);
        } catch (const DataError& e) {
          throw remapError(e);
        }
        if (got) {
          location_ = mapLine(reader_->line());
          if (opts_.rate_hz) s.t = static_cast<double>(samples_) / *opts_.rate_hz;
          ++samples_;
          return true;
        }
        reader_.reset();
        stream_.reset();
        base_line_ += batch_lines_;
      }
      if (!nextBatch()) return false;
    }
  }
  std::size_t location() const override { return location_; }
  bool hasMag() const override { return has_mag_ && !no_mag_; }
  bool live() const override { return true; }

 private:
  static constexpr std::size_t kMaxPending = 16 * 1024 * 1024;

  /// Read more bytes into pending_; false at end of input.
  bool fill() {
    if (eof_) return false;
    char buf[65536];
    for (;;) {
      const ssize_t n = ::read(STDIN_FILENO, buf, sizeof buf);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) throw IoError(name_, fmt::format("read error: {}", std::strerror(errno)));
      if (n == 0) {
        eof_ = true;
        return false;
      }
      pending_.append(buf, static_cast<std::size_t>(n));
      return true;
    }
  }

  static bool skippable(std::string_view line) {
    for (char c : line) {
      if (c == ' ' || c == '\t' || c == '\r') continue;
      return c == '#';
    }
    return true;
  }

  void readHeader() {
    // The header is the first line that is neither blank nor a comment.
    for (;;) {
      const auto nl = pending_.find('\n');
      if (nl == std::string::npos) {
        if (pending_.size() > kMaxPending)
          throw DataError(name_, base_line_ + 1, 0, {}, "header line too long");
        if (!fill()) {
          // no newline at all: let the reader judge what there is (empty file, a lone header, garbage)
          header_ = pending_;
          pending_.clear();
          break;
        }
        continue;
      }
      std::string line = pending_.substr(0, nl);
      pending_.erase(0, nl + 1);
      ++base_line_;
      if (skippable(line)) continue;
      header_ = std::move(line);
      header_line_ = base_line_;
      break;
    }
    if (header_line_ == 0) header_line_ = base_line_ + 1;
    // Validate the header (throws the reader's DataError for a bad or missing header).
    std::istringstream in(header_.empty() ? std::string() : header_ + "\n");
    try {
      CsvImuReader r(in, name_, batch_opts_);
      has_mag_ = r.hasMag();
      batch_opts_.delimiter = r.delimiter();
    } catch (const DataError& e) {
      throw remapError(e);
    }
    if (header_.empty()) throw DataError(name_, "empty input: no header (expected a line of column names)");
  }

  /// Prepare a reader over the next batch of complete lines; false at end of input.
  bool nextBatch() {
    for (;;) {
      const auto nl = pending_.rfind('\n');
      if (nl != std::string::npos) {
        startBatch(pending_.substr(0, nl + 1));
        pending_.erase(0, nl + 1);
        return true;
      }
      if (pending_.size() > kMaxPending)
        throw DataError(name_, base_line_ + 1, 0, {},
                        "line longer than 16 MiB without a newline (binary data?)");
      if (!fill()) {
        if (pending_.empty()) return false;
        std::string last;
        last.swap(pending_);
        startBatch(std::move(last));  // truncated last line: the reader reports it
        return true;
      }
    }
  }

  void startBatch(std::string lines) {
    batch_lines_ = static_cast<std::size_t>(std::count(lines.begin(), lines.end(), '\n'));
    if (lines.empty() || lines.back() != '\n') ++batch_lines_;
    std::string text;
    text.reserve(header_.size() + 1 + lines.size());
    text.append(header_).append("\n").append(lines);
    stream_ = std::make_unique<std::istringstream>(std::move(text));
    reader_ = std::make_unique<CsvImuReader>(*stream_, name_, batch_opts_);
  }

  /// Line in the batch text (1 = the copied header) → line of the whole input.
  std::size_t mapLine(std::size_t batch_line) const {
    if (batch_line <= 1) return header_line_;
    return base_line_ + (batch_line - 1);
  }

  DataError remapError(const DataError& e) const {
    const std::size_t line = e.line() == 0 ? 0 : (reader_ ? mapLine(e.line()) : header_line_);
    return DataError(name_, line, e.column(), e.column_name(), e.message());
  }

  CsvReadOptions opts_, batch_opts_;
  std::string pending_, header_;
  bool eof_ = false, has_mag_ = false;
  std::size_t base_line_ = 0, header_line_ = 0, batch_lines_ = 0, location_ = 0;
  std::uint64_t samples_ = 0;
  std::unique_ptr<std::istringstream> stream_;
  std::unique_ptr<CsvImuReader> reader_;
};

bool hdf5Extension(const std::string& path) {
  const std::string ext = lower(fs::path(path).extension().string());
  return ext == ".h5" || ext == ".hdf5" || ext == ".he5" || ext == ".hdf";
}

}  // namespace

bool hasHdf5Signature(const std::string& path) {
  static constexpr char kSig[8] = {'\x89', 'H', 'D', 'F', '\r', '\n', '\x1a', '\n'};
  std::ifstream f(path, std::ios::binary);
  char b[8] = {};
  f.read(b, 8);
  return f.gcount() == 8 && std::memcmp(b, kSig, 8) == 0;
}

std::unique_ptr<SampleSource> openSource(const std::string& path, const InputOptions& o) {
  const CsvReadOptions csv = toCsvOptions(o);
  const Remap remap = o.remap.empty() ? Remap{} : parseRemap(o.remap);
  if (remap.determinant() < 0)
    warn(fmt::format("--remap {} is a reflection (determinant -1): the remapped axes are left-handed",
                     o.remap));
  std::unique_ptr<SampleSource> src;
  if (path == "-") {
    src = std::make_unique<StdinCsvSource>(csv);
  } else {
    std::error_code ec;
    const auto st = fs::status(path, ec);
    if (!fs::exists(st)) throw IoError(path, "no such file");
    if (fs::is_directory(st)) throw IoError(path, "is a directory, expected a file");
    if (hdf5Extension(path) || hasHdf5Signature(path)) {
      if (o.rate_hz > 0 || !o.columns.empty())
        warn("--rate / --columns / unit options do not apply to HDF5 input (BROAD layout, SI units)");
      src = std::make_unique<Hdf5Source>(path);
    } else {
      src = std::make_unique<CsvFileSource>(path, csv);
    }
  }
  src->remap_ = remap;
  src->no_mag_ = o.no_mag;
  return src;
}

// ---- output
// -------------------------------------------------------------------------------------------------

void addOutputOptions(CLI::App& app, OutputOptions& o) {
  app.add_option("-o,--output", o.path, "Output file (default: standard output; '-' = standard output)")
      ->group("Output");
  app.add_option("--format", o.format, "Output format: csv or jsonl (one JSON object per line; NaN as null)")
      ->default_str("csv")
      ->check(CLI::IsMember({"csv", "jsonl"}, CLI::ignore_case))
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

OutputTarget::OutputTarget(const std::string& path) : path_(path) {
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
  tmp_ = (dir / fmt::format(".{}.tmp-{}", p.filename().string(), ::getpid())).string();
  constexpr std::size_t kBuf = 1 << 20;
  buf_ = std::make_unique<char[]>(kBuf);
  file_.rdbuf()->pubsetbuf(buf_.get(), kBuf);
  registerTemp(tmp_);
  file_.open(tmp_, std::ios::binary | std::ios::trunc);
  if (!file_) {
    unregisterTemp(tmp_);
    throw IoError(path, fmt::format("cannot open for writing: {}", std::strerror(errno)));
  }
}

OutputTarget::~OutputTarget() {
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
