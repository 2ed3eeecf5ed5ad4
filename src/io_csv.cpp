// orient — errors, units, column mapping and the streaming CSV IMU reader.
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <istream>
#include <numbers>
#include <system_error>

#include "orient/io.hpp"

namespace orient {

// ---- errors ---------------------------------------------------------------------------------------

namespace {

std::string formatDataError(const std::string& file, std::size_t line, std::size_t column,
                            const std::string& column_name, const std::string& message) {
  std::string s = file;
  if (line > 0) s.append(":").append(std::to_string(line));
  s.append(": ");
  if (column > 0) {
    s.append("column ").append(std::to_string(column));
    if (!column_name.empty()) s.append(" (").append(column_name).append(")");
    s.append(": ");
  }
  s += message;
  return s;
}

}  // namespace

DataError::DataError(std::string file, std::size_t line, std::size_t column, std::string column_name,
                     std::string message)
    : Error(formatDataError(file, line, column, column_name, message)),
      file_(std::move(file)),
      line_(line),
      column_(column),
      column_name_(std::move(column_name)),
      message_(std::move(message)) {}

DataError::DataError(std::string file, std::string message)
    : DataError(std::move(file), 0, 0, {}, std::move(message)) {}

IoError::IoError(std::string file, std::string message)
    : Error(file + ": " + message), file_(std::move(file)) {}

int exitCodeFor(const std::exception& e) noexcept {
  if (const auto* oe = dynamic_cast<const Error*>(&e)) return oe->exit_code();
  return kExitFailure;
}

// ---- units ----------------------------------------------------------------------------------------

namespace {

[[noreturn]] void badUnit(std::string_view what, std::string_view s, std::string_view accepted) {
  throw UsageError("unknown " + std::string(what) + " unit '" + std::string(s) +
                   "' (accepted: " + std::string(accepted) + ")");
}

std::string_view trimView(std::string_view s) {
  const auto sp = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; };
  while (!s.empty() && sp(s.front())) s.remove_prefix(1);
  while (!s.empty() && sp(s.back())) s.remove_suffix(1);
  return s;
}

bool iequals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(a[i])) != std::tolower(static_cast<unsigned char>(b[i])))
      return false;
  }
  return true;
}

}  // namespace

GyrUnit parseGyrUnit(std::string_view s) {
  s = trimView(s);
  if (s == "rad/s" || s == "rads") return GyrUnit::RadPerSec;
  if (s == "deg/s" || s == "dps" || s == "degs") return GyrUnit::DegPerSec;
  badUnit("gyroscope", s, "rad/s, deg/s");
}

AccUnit parseAccUnit(std::string_view s) {
  s = trimView(s);
  if (s == "m/s2" || s == "m/s^2" || s == "mps2" || s == "m/s²") return AccUnit::MetrePerSec2;
  if (s == "g" || s == "G") return AccUnit::G;
  badUnit("accelerometer", s, "m/s2, g");
}

MagUnit parseMagUnit(std::string_view s) {
  s = trimView(s);
  if (s == "uT" || s == "ut" || s == "µT") return MagUnit::MicroTesla;
  if (s == "nT" || s == "nt") return MagUnit::NanoTesla;
  if (iequals(s, "gauss") || s == "Gs") return MagUnit::Gauss;
  if (s == "mG" || iequals(s, "mgauss") || iequals(s, "milligauss")) return MagUnit::MilliGauss;
  badUnit("magnetometer", s, "uT, nT, gauss, mG");
}

TimeUnit parseTimeUnit(std::string_view s) {
  s = trimView(s);
  if (s == "s") return TimeUnit::Sec;
  if (s == "ms") return TimeUnit::MilliSec;
  if (s == "us" || s == "µs") return TimeUnit::MicroSec;
  if (s == "ns") return TimeUnit::NanoSec;
  badUnit("time", s, "s, ms, us, ns");
}

double toSiFactor(GyrUnit u) noexcept { return u == GyrUnit::DegPerSec ? std::numbers::pi / 180.0 : 1.0; }
double toSiFactor(AccUnit u) noexcept { return u == AccUnit::G ? 9.80665 : 1.0; }
double toSiFactor(MagUnit u) noexcept {
  switch (u) {
    case MagUnit::NanoTesla:
      return 1e-3;
    case MagUnit::Gauss:
      return 100.0;
    case MagUnit::MilliGauss:
      return 0.1;
    case MagUnit::MicroTesla:
      break;
  }
  return 1.0;
}
double toSiFactor(TimeUnit u) noexcept {
  switch (u) {
    case TimeUnit::MilliSec:
      return 1e-3;
    case TimeUnit::MicroSec:
      return 1e-6;
    case TimeUnit::NanoSec:
      return 1e-9;
    case TimeUnit::Sec:
      break;
  }
  return 1.0;
}

// ---- column mapping -------------------------------------------------------------------------------

namespace {
constexpr std::array<std::string_view, kNumImuColumns> kLogicalNames{
    "t", "gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z", "mag_x", "mag_y", "mag_z"};

std::string validLogicalNames() {
  std::string s;
  for (auto n : kLogicalNames) {
    if (!s.empty()) s += ", ";
    s += n;
  }
  return s;
}
}  // namespace

std::string_view logicalColumnName(ImuColumn c) noexcept { return kLogicalNames[static_cast<int>(c)]; }

ColumnMap parseColumnMap(std::string_view spec, const ColumnMap& base) {
  ColumnMap m = base;
  std::array<bool, kNumImuColumns> seen{};
  std::size_t pos = 0;
  while (pos <= spec.size()) {
    std::size_t comma = spec.find(',', pos);
    if (comma == std::string_view::npos) comma = spec.size();
    const std::string_view item = trimView(spec.substr(pos, comma - pos));
    pos = comma + 1;
    if (item.empty()) continue;  // tolerate "a=b," and empty specs
    const std::size_t eq = item.find('=');
    if (eq == std::string_view::npos)
      throw UsageError("column mapping item '" + std::string(item) +
                       "' has no '=' (expected LOGICAL=HEADER, e.g. gyr_x=GyroX)");
    const std::string_view key = trimView(item.substr(0, eq));
    const std::string_view value = trimView(item.substr(eq + 1));
    const auto it = std::find(kLogicalNames.begin(), kLogicalNames.end(), key);
    if (it == kLogicalNames.end())
      throw UsageError("unknown logical column '" + std::string(key) +
                       "' in column mapping (valid: " + validLogicalNames() + ")");
    const auto idx = static_cast<std::size_t>(it - kLogicalNames.begin());
    if (value.empty())
      throw UsageError("column mapping '" + std::string(key) + "=' has an empty header name");
    if (seen[idx]) throw UsageError("column mapping gives '" + std::string(key) + "' twice");
    seen[idx] = true;
    m.names[idx] = std::string(value);
  }
  return m;
}

// ---- byte sources ---------------------------------------------------------------------------------

namespace {

class ByteSource {
 public:
  virtual ~ByteSource() = default;
  /// Read up to n bytes; 0 = end of input. Throws IoError.
  virtual std::size_t read(char* dst, std::size_t n) = 0;
};

class StreamSource final : public ByteSource {
 public:
  StreamSource(std::istream& in, const std::string& name) : in_(in), name_(name) {}
  std::size_t read(char* dst, std::size_t n) override {
    if (!in_.good()) {
      if (in_.bad()) throw IoError(name_, "read error");
      return 0;
    }
    in_.read(dst, static_cast<std::streamsize>(n));
    const auto got = static_cast<std::size_t>(in_.gcount());
    if (in_.bad()) throw IoError(name_, "read error");
    return got;
  }

 private:
  std::istream& in_;
  const std::string& name_;
};

class FileSource final : public ByteSource {
 public:
  FileSource(std::FILE* f, bool owned, const std::string& name) : f_(f), owned_(owned), name_(name) {}
  ~FileSource() override {
    if (owned_ && f_ != nullptr) std::fclose(f_);
  }
  FileSource(const FileSource&) = delete;
  FileSource& operator=(const FileSource&) = delete;
  std::size_t read(char* dst, std::size_t n) override {
    const std::size_t got = std::fread(dst, 1, n, f_);
    if (got < n && std::ferror(f_) != 0) {
      const int err = errno;
      throw IoError(name_, std::string("read error: ") + std::strerror(err));
    }
    return got;
  }

 private:
  std::FILE* f_;
  bool owned_;
  const std::string& name_;
};

std::FILE* openForReading(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (!fs::exists(st)) throw IoError(path, "no such file");
  if (fs::is_directory(st)) throw IoError(path, "is a directory, expected a file");
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) {
    const int err = errno;
    throw IoError(path, std::string("cannot open for reading: ") + std::strerror(err));
  }
  return f;
}

/// Quote a field for an error message: non-printable bytes escaped, truncated to ~40 chars.
std::string quoteField(std::string_view f) {
  constexpr std::size_t kMax = 40;
  std::string s = "\"";
  std::size_t shown = 0;
  for (char c : f) {
    if (shown >= kMax) {
      s += "...";
      break;
    }
    const auto u = static_cast<unsigned char>(c);
    if (u < 0x20 || u >= 0x7f || c == '"' || c == '\\') {
      char tmp[8];
      std::snprintf(tmp, sizeof tmp, "\\x%02x", u);
      s += tmp;
    } else {
      s += c;
    }
    ++shown;
  }
  s += "\"";
  return s;
}

/// True when s is valid UTF-8 (header check: non-text bytes mean a binary file).
bool validUtf8(std::string_view s) {
  std::size_t i = 0;
  while (i < s.size()) {
    const auto c = static_cast<unsigned char>(s[i]);
    std::size_t extra = 0;
    if (c < 0x80) {
      ++i;
      continue;
    } else if ((c & 0xe0) == 0xc0 && c >= 0xc2) {
      extra = 1;
    } else if ((c & 0xf0) == 0xe0) {
      extra = 2;
    } else if ((c & 0xf8) == 0xf0 && c <= 0xf4) {
      extra = 3;
    } else {
      return false;
    }
    if (i + extra >= s.size()) return false;
    for (std::size_t k = 1; k <= extra; ++k) {
      if ((static_cast<unsigned char>(s[i + k]) & 0xc0) != 0x80) return false;
    }
    i += extra + 1;
  }
  return true;
}

/// Index of the first control byte other than tab, or npos.
std::size_t findControl(std::string_view s) {
  for (std::size_t i = 0; i < s.size(); ++i) {
    const auto u = static_cast<unsigned char>(s[i]);
    if ((u < 0x20 && u != '\t') || u == 0x7f) return i;
  }
  return std::string_view::npos;
}

std::string_view trimField(std::string_view f, char delim) {
  const auto sp = [delim](char c) { return c == ' ' || (c == '\t' && delim != '\t'); };
  while (!f.empty() && sp(f.front())) f.remove_prefix(1);
  while (!f.empty() && sp(f.back())) f.remove_suffix(1);
  if (f.size() >= 2 && f.front() == '"' && f.back() == '"') f = f.substr(1, f.size() - 2);
  return f;
}

/// Value of a syntactically valid number that from_chars reports out of range: ±inf on overflow,
/// ±0 on underflow (as strtod would give).
double outOfRangeValue(std::string_view num) {
  const bool neg = !num.empty() && num.front() == '-';
  if (neg) num.remove_prefix(1);
  bool tiny = false;
  if (const std::size_t e = num.find_first_of("eE"); e != std::string_view::npos) {
    tiny = e + 1 < num.size() && num[e + 1] == '-';
  } else {
    tiny = num.empty() || num.front() == '0' || num.front() == '.';
  }
  const double v = tiny ? 0.0 : HUGE_VAL;
  return neg ? -v : v;
}

constexpr std::size_t kInitialBuffer = 256 * 1024;
constexpr std::size_t kMaxLine = 16 * 1024 * 1024;

}  // namespace

// ---- reader ---------------------------------------------------------------------------------------

struct CsvImuReader::Impl {
  std::string name;
  CsvReadOptions opts;
  std::unique_ptr<ByteSource> src;

  // line buffer
  std::vector<char> buf;
  std::size_t begin = 0, end = 0, scan = 0;
  bool eof = false;
  std::size_t line_no = 0;  // line of the last line returned by getLine
  bool last_had_newline = true;

  // layout
  char delim = ',';
  std::vector<std::string> header;
  std::vector<int> target;  // per field: logical column index or -1
  std::array<double, kNumImuColumns> factor{};
  std::array<double, kNumImuColumns> vals{};
  std::array<std::size_t, kNumImuColumns> field_of{};  // 0-based field index, or npos
  bool has_mag = false;
  bool use_time = true;
  std::size_t samples = 0;
  std::size_t sample_line = 0;

  void init() {
    buf.resize(kInitialBuffer);
    readHeader();
  }

  /// Next raw line (without "\n" and a trailing "\r"); false at end of input.
  bool getLine(std::string_view& line) {
    for (;;) {
      if (scan < end) {
        const void* nl = std::memchr(buf.data() + scan, '\n', end - scan);
        if (nl != nullptr) {
          const auto pos = static_cast<std::size_t>(static_cast<const char*>(nl) - buf.data());
          line = std::string_view(buf.data() + begin, pos - begin);
          begin = scan = pos + 1;
          last_had_newline = true;
          ++line_no;
          if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
          return true;
        }
        scan = end;
      }
      if (eof) {
        if (begin < end) {
          line = std::string_view(buf.data() + begin, end - begin);
          begin = scan = end;
          last_had_newline = false;
          ++line_no;
          if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
          return true;
        }
        return false;
      }
      // need more bytes: compact, grow if the pending line fills the buffer
      if (begin > 0) {
        std::memmove(buf.data(), buf.data() + begin, end - begin);
        end -= begin;
        scan -= begin;
        begin = 0;
      }
      if (end == buf.size()) {
        if (buf.size() >= kMaxLine)
          throw DataError(
              name, line_no + 1, 0, {},
              "line longer than " + std::to_string(kMaxLine) + " bytes without a newline (binary data?)");
        buf.resize(buf.size() * 2);
      }
      const std::size_t got = src->read(buf.data() + end, buf.size() - end);
      if (got == 0) eof = true;
      end += got;
    }
  }

  static bool skippable(std::string_view line) {
    for (char c : line) {
      if (c == ' ' || c == '\t') continue;
      return c == '#';
    }
    return true;  // blank
  }

  [[noreturn]] void binaryError(std::string_view line, std::size_t pos) {
    const auto u = static_cast<unsigned char>(line[pos]);
    if (u == '\r')
      throw DataError(
          name, line_no, 0, {},
          "carriage return inside a line (old Mac line endings?); expected \\n or \\r\\n line ends");
    char tmp[8];
    std::snprintf(tmp, sizeof tmp, "0x%02x", u);
    throw DataError(name, line_no, 0, {},
                    std::string("binary data: non-text byte ") + tmp + " at character " +
                        std::to_string(pos + 1) + "; expected a delimited text (CSV) file");
  }

  void readHeader() {
    std::string_view line;
    for (;;) {
      if (!getLine(line)) throw DataError(name, "empty file: no header (expected a line of column names)");
      if (line_no == 1 && line.size() >= 3 && line.substr(0, 3) == "\xEF\xBB\xBF") line.remove_prefix(3);
      if (const std::size_t c = findControl(line); c != std::string_view::npos) binaryError(line, c);
      if (!validUtf8(line))
        throw DataError(name, line_no, 0, {},
                        "binary data: header line is not text; expected a delimited text (CSV) file");
      if (!skippable(line)) break;
    }
    // delimiter
    if (opts.delimiter != '\0') {
      delim = opts.delimiter;
    } else {
      const auto nc = std::count(line.begin(), line.end(), ',');
      const auto ns = std::count(line.begin(), line.end(), ';');
      const auto nt = std::count(line.begin(), line.end(), '\t');
      delim = ',';
      if (ns > nc && ns >= nt) delim = ';';
      if (nt > nc && nt > ns) delim = '\t';
    }
    // split header
    std::size_t p = 0;
    for (;;) {
      std::size_t q = line.find(delim, p);
      if (q == std::string_view::npos) q = line.size();
      header.emplace_back(trimField(line.substr(p, q - p), delim));
      if (q == line.size()) break;
      p = q + 1;
    }
    // resolve columns
    use_time = !opts.rate_hz.has_value();
    if (opts.rate_hz && !(*opts.rate_hz > 0.0 && std::isfinite(*opts.rate_hz)))
      throw UsageError("sampling rate must be a positive number of Hz, got " + std::to_string(*opts.rate_hz));
    field_of.fill(std::string_view::npos);
    std::string ambiguous;
    for (std::size_t c = 0; c < kNumImuColumns; ++c) {
      if (c == 0 && !use_time) continue;
      const std::string& want = opts.columns.names[c];
      std::size_t found = std::string_view::npos;
      std::size_t count = 0;
      for (std::size_t i = 0; i < header.size(); ++i) {
        if (header[i] == want) {
          if (count++ == 0) found = i;
        }
      }
      if (count == 0 && opts.case_insensitive_fallback) {
        for (std::size_t i = 0; i < header.size(); ++i) {
          if (iequals(header[i], want)) {
            if (count++ == 0) found = i;
          }
        }
      }
      if (count > 1) ambiguous += (ambiguous.empty() ? "'" : ", '") + want + "'";
      field_of[c] = found;
    }
    if (!ambiguous.empty())
      throw DataError(name, line_no, 0, {}, "header has more than one column named " + ambiguous);

    const auto describe = [&](std::size_t c) {
      return "'" + opts.columns.names[c] + "' (" + std::string(kLogicalNames[c]) + ")";
    };
    std::string missing;
    for (std::size_t c = (use_time ? 0 : 1); c < 7; ++c) {
      if (field_of[c] == std::string_view::npos) missing += (missing.empty() ? "" : ", ") + describe(c);
    }
    std::size_t nmag = 0;
    for (std::size_t c = 7; c < 10; ++c) nmag += field_of[c] != std::string_view::npos ? 1 : 0;
    if (nmag > 0 || opts.require_mag) {
      for (std::size_t c = 7; c < 10; ++c) {
        if (field_of[c] == std::string_view::npos) missing += (missing.empty() ? "" : ", ") + describe(c);
      }
    }
    if (!missing.empty()) {
      std::string have;
      for (const auto& h : header) have += (have.empty() ? "'" : ", '") + h + "'";
      std::string msg = "missing required column(s) " + missing + "; the header has " + have;
      if (nmag > 0 && nmag < 3) msg += " (magnetometer columns must be all present or all absent)";
      std::string d = delim == '\t' ? "tab" : std::string(1, delim);
      msg += " (delimiter '" + d + "'";
      if (use_time) msg += "; without a time column, give a sampling rate";
      msg += ")";
      throw DataError(name, line_no, 0, {}, msg);
    }
    has_mag = nmag == 3;
    target.assign(header.size(), -1);
    for (std::size_t c = 0; c < kNumImuColumns; ++c) {
      if (field_of[c] != std::string_view::npos) target[field_of[c]] = static_cast<int>(c);
    }
    factor[0] = toSiFactor(opts.time_unit);
    for (std::size_t c = 1; c < 4; ++c) factor[c] = toSiFactor(opts.gyr_unit);
    for (std::size_t c = 4; c < 7; ++c) factor[c] = toSiFactor(opts.acc_unit);
    for (std::size_t c = 7; c < 10; ++c) factor[c] = toSiFactor(opts.mag_unit);
    sample_line = line_no;
  }

  [[noreturn]] void notANumber(std::string_view line, std::size_t field, std::string_view text) {
    std::string msg;
    if (text.empty()) {
      msg = "empty field, expected a number (write nan for a missing value)";
    } else if (!validUtf8(line)) {
      msg = "binary data: expected a number, found " + quoteField(text);
    } else {
      msg = "expected a number, found " + quoteField(text);
    }
    throw DataError(name, line_no, field + 1, header[field], msg);
  }

  bool next(ImuSample& out) {
    std::string_view line;
    for (;;) {
      if (!getLine(line)) return false;
      if (skippable(line)) continue;
      break;
    }
    if (const std::size_t c = findControl(line); c != std::string_view::npos) binaryError(line, c);
    const std::size_t nfields = static_cast<std::size_t>(std::count(line.begin(), line.end(), delim)) + 1;
    const std::size_t nh = header.size();
    if (nfields != nh) {
      const std::string counts =
          "expected " + std::to_string(nh) + " fields (as in the header), found " + std::to_string(nfields);
      if (nfields < nh) {
        if (!last_had_newline)
          throw DataError(name, line_no, nfields + 1, header[nfields],
                          "truncated last line (no trailing newline): " + counts);
        throw DataError(name, line_no, nfields + 1, header[nfields], "too few fields: " + counts);
      }
      throw DataError(name, line_no, nh + 1, {}, "too many fields: " + counts);
    }
    const char* p = line.data();
    const char* const e = p + line.size();
    for (std::size_t f = 0; f < nh; ++f) {
      const char* q = static_cast<const char*>(std::memchr(p, delim, static_cast<std::size_t>(e - p)));
      if (q == nullptr) q = e;
      const int tgt = target[f];
      if (tgt >= 0) {
        const char* a = p;
        const char* b = q;
        while (a < b && (*a == ' ' || (*a == '\t' && delim != '\t'))) ++a;
        while (b > a && (b[-1] == ' ' || (b[-1] == '\t' && delim != '\t'))) --b;
        if (b - a >= 2 && *a == '"' && b[-1] == '"') {
          ++a;
          --b;
        }
        const char* num = (a < b && *a == '+') ? a + 1 : a;
        double v = 0.0;
        const auto r = std::from_chars(num, b, v);
        if (a == b || r.ptr != b || (r.ec != std::errc() && r.ec != std::errc::result_out_of_range))
          notANumber(line, f, std::string_view(a, static_cast<std::size_t>(b - a)));
        if (r.ec == std::errc::result_out_of_range)
          v = outOfRangeValue(std::string_view(num, static_cast<std::size_t>(b - num)));
        vals[static_cast<std::size_t>(tgt)] = v * factor[static_cast<std::size_t>(tgt)];
      }
      p = q + 1;
    }
    out.t = use_time ? vals[0] : static_cast<double>(samples) / *opts.rate_hz;
    out.gyr_body = Vec3<double>(vals[1], vals[2], vals[3]);
    out.acc_body = Vec3<double>(vals[4], vals[5], vals[6]);
    if (has_mag) {
      out.mag_body = Vec3<double>(vals[7], vals[8], vals[9]);
    } else {
      out.mag_body.setZero();
    }
    out.has_mag = has_mag;
    ++samples;
    sample_line = line_no;
    return true;
  }
};

CsvImuReader::CsvImuReader(std::istream& in, std::string display_name, CsvReadOptions opts)
    : impl_(std::make_unique<Impl>()) {
  impl_->name = std::move(display_name);
  impl_->opts = std::move(opts);
  impl_->src = std::make_unique<StreamSource>(in, impl_->name);
  impl_->init();
}

CsvImuReader::CsvImuReader(const std::string& path, CsvReadOptions opts, std::string display_name)
    : impl_(std::make_unique<Impl>()) {
  const bool is_stdin = path == "-";
  impl_->name = !display_name.empty() ? std::move(display_name) : (is_stdin ? std::string("<stdin>") : path);
  impl_->opts = std::move(opts);
  if (is_stdin) {
    impl_->src = std::make_unique<FileSource>(stdin, false, impl_->name);
  } else {
    std::FILE* f = nullptr;
    try {
      f = openForReading(path);
    } catch (const IoError& e) {
      if (impl_->name == path) throw;
      throw IoError(impl_->name, e.what());
    }
    impl_->src = std::make_unique<FileSource>(f, true, impl_->name);
  }
  impl_->init();
}

CsvImuReader::~CsvImuReader() = default;
CsvImuReader::CsvImuReader(CsvImuReader&&) noexcept = default;
CsvImuReader& CsvImuReader::operator=(CsvImuReader&&) noexcept = default;

bool CsvImuReader::next(ImuSample& out) { return impl_->next(out); }
std::size_t CsvImuReader::line() const noexcept { return impl_->sample_line; }
std::size_t CsvImuReader::samplesRead() const noexcept { return impl_->samples; }
bool CsvImuReader::hasMag() const noexcept { return impl_->has_mag; }
char CsvImuReader::delimiter() const noexcept { return impl_->delim; }
const std::vector<std::string>& CsvImuReader::header() const noexcept { return impl_->header; }
const std::string& CsvImuReader::name() const noexcept { return impl_->name; }

}  // namespace orient
