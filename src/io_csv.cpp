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
#include <limits>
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
  if (s == "deg/s" || s == "dps" || s == "degs" || s == "°/s") return GyrUnit::DegPerSec;
  if (s == "mdps" || s == "mdeg/s") return GyrUnit::MilliDegPerSec;
  badUnit("gyroscope", s, "rad/s, deg/s (dps), mdps");
}

AccUnit parseAccUnit(std::string_view s) {
  s = trimView(s);
  if (s == "m/s2" || s == "m/s^2" || s == "mps2" || s == "m/s²") return AccUnit::MetrePerSec2;
  if (s == "g" || s == "G") return AccUnit::G;
  if (s == "mg" || s == "mG") return AccUnit::MilliG;
  badUnit("accelerometer", s, "m/s2 (m/s^2), g, mg");
}

MagUnit parseMagUnit(std::string_view s) {
  s = trimView(s);
  if (s == "uT" || s == "ut" || s == "µT") return MagUnit::MicroTesla;
  if (s == "nT" || s == "nt") return MagUnit::NanoTesla;
  if (iequals(s, "gauss") || s == "Gs" || s == "G") return MagUnit::Gauss;
  if (s == "mG" || iequals(s, "mgauss") || iequals(s, "milligauss")) return MagUnit::MilliGauss;
  badUnit("magnetometer", s, "uT, nT, gauss (G), mG");
}

TimeUnit parseTimeUnit(std::string_view s) {
  s = trimView(s);
  if (s == "s") return TimeUnit::Sec;
  if (s == "ms") return TimeUnit::MilliSec;
  if (s == "us" || s == "µs") return TimeUnit::MicroSec;
  if (s == "ns") return TimeUnit::NanoSec;
  badUnit("time", s, "s, ms, us, ns");
}

double toSiFactor(GyrUnit u) noexcept {
  switch (u) {
    case GyrUnit::DegPerSec:
      return std::numbers::pi / 180.0;
    case GyrUnit::MilliDegPerSec:
      return std::numbers::pi / 180.0 * 1e-3;
    case GyrUnit::RadPerSec:
      break;
  }
  return 1.0;
}
double toSiFactor(AccUnit u) noexcept {
  switch (u) {
    case AccUnit::G:
      return 9.80665;
    case AccUnit::MilliG:
      return 9.80665e-3;
    case AccUnit::MetrePerSec2:
      break;
  }
  return 1.0;
}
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

ColumnMap positionalColumnMap(bool with_time) {
  ColumnMap m;
  const std::size_t first = with_time ? 1 : 0;  // 1-based field number of gyr_x is first + 1
  m.names[0] = "1";
  for (std::size_t c = 1; c < kNumImuColumns; ++c) m.names[c] = std::to_string(first + c);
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

std::string lowerCopy(std::string_view s) {
  std::string r(s);
  for (char& c : r) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return r;
}

/// Header names such as mx, mag_x, magX, MagX_uT, m_x, magnetometer_x, mag_field_x, compass_x.
bool looksLikeMagAxis(std::string_view name) {
  const std::string n = lowerCopy(name);
  const auto sep = [](char c) { return c == '_' || c == ' ' || c == '-' || c == '.'; };
  for (std::string_view prefix : {"magnetometer", "magnetic", "magnet", "magn", "mag", "compass", "m"}) {
    if (n.size() <= prefix.size() || n.compare(0, prefix.size(), prefix) != 0) continue;
    std::string_view rest = std::string_view(n).substr(prefix.size());
    if (!rest.empty() && sep(rest.front())) rest.remove_prefix(1);
    if (prefix != "m" && rest.size() > 5 && rest.substr(0, 5) == "field") {
      rest.remove_prefix(5);
      if (!rest.empty() && sep(rest.front())) rest.remove_prefix(1);
    }
    if (rest.empty() || rest.front() < 'x' || rest.front() > 'z') continue;
    if (rest.size() == 1 || !std::isalpha(static_cast<unsigned char>(rest[1]))) return true;
  }
  return false;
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
  std::array<double, kNumImuColumns> raw{};                 // file values (for copies)
  std::vector<std::pair<std::size_t, std::size_t>> copies;  // logical column from -> to (same field)
  std::vector<InputWarning> warnings;                       // headerWarnings()
  std::vector<BadLine> bad_lines;                           // the first kMaxListedBadLines skipped
  std::size_t bad_count = 0;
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
    std::size_t line_start = 0;
    for (;;) {
      if (!getLine(line)) {
        if (opts.no_header) throw DataError(name, "empty file: no data lines");
        throw DataError(name, "empty file: no header (expected a line of column names)");
      }
      line_start = static_cast<std::size_t>(line.data() - buf.data());
      if (line_no == 1 && line.size() >= 3 && line.substr(0, 3) == "\xEF\xBB\xBF") {
        line.remove_prefix(3);
        line_start += 3;
      }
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
    if (opts.no_header) {
      // Headerless: name the fields "1".."N" and read this line again as the first data line.
      const auto n = static_cast<std::size_t>(std::count(line.begin(), line.end(), delim)) + 1;
      for (std::size_t i = 1; i <= n; ++i) header.push_back(std::to_string(i));
      begin = scan = line_start;
      --line_no;
    } else {
      // split header
      std::size_t p = 0;
      for (;;) {
        std::size_t q = line.find(delim, p);
        if (q == std::string_view::npos) q = line.size();
        header.emplace_back(trimField(line.substr(p, q - p), delim));
        if (q == line.size()) break;
        p = q + 1;
      }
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
    const auto group_mapped = [&](std::size_t c0) {
      return field_of[c0] != std::string_view::npos || field_of[c0 + 1] != std::string_view::npos ||
             field_of[c0 + 2] != std::string_view::npos;
    };
    const bool any_sensor = group_mapped(1) || group_mapped(4) || group_mapped(7);
    for (std::size_t c = (use_time ? 0 : 1); c < 7; ++c) {
      // optional sensors: a sensor without any of its columns is absent, one with some of them is not
      if (opts.sensor_columns_optional && c > 0 && any_sensor && !group_mapped(c < 4 ? 1 : 4)) continue;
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
      if (opts.no_header)
        msg = "missing required column(s) " + missing + "; without a header the columns are numbered 1 to " +
              std::to_string(header.size()) + " (" + std::to_string(header.size()) +
              " fields on the first data line)";
      if (nmag > 0 && nmag < 3) msg += " (magnetometer columns must be all present or all absent)";
      std::string d = delim == '\t' ? "tab" : std::string(1, delim);
      msg += " (delimiter '" + d + "'";
      if (use_time) msg += "; without a time column, give a sampling rate";
      msg += ")";
      throw DataError(name, line_no, 0, {}, msg);
    }
    has_mag = nmag == 3;
    // the columns of an absent sensor (sensor_columns_optional) read as NaN on every row
    for (std::size_t c = 1; c < kNumImuColumns; ++c)
      if (field_of[c] == std::string_view::npos) vals[c] = std::numeric_limits<double>::quiet_NaN();
    target.assign(header.size(), -1);
    for (std::size_t c = 0; c < kNumImuColumns; ++c) {
      if (field_of[c] == std::string_view::npos) continue;
      if (target[field_of[c]] >= 0) {
        // one header column feeds two logical columns: read once, copied (and warned about)
        const auto first = static_cast<std::size_t>(target[field_of[c]]);
        copies.push_back({first, c});
        warnings.push_back({"duplicate-column",
                            "header column '" + header[field_of[c]] + "' is mapped to both " +
                                std::string(kLogicalNames[first]) + " and " + std::string(kLogicalNames[c]) +
                                "; map each logical column to its own header name with --columns"});
      } else {
        target[field_of[c]] = static_cast<int>(c);
      }
    }
    headerChecks();
    factor[0] = toSiFactor(opts.time_unit);
    for (std::size_t c = 1; c < 4; ++c) factor[c] = toSiFactor(opts.gyr_unit);
    for (std::size_t c = 4; c < 7; ++c) factor[c] = toSiFactor(opts.acc_unit);
    for (std::size_t c = 7; c < 10; ++c) factor[c] = toSiFactor(opts.mag_unit);
    sample_line = line_no;
  }

  [[noreturn]] void notANumber(std::string_view line, std::size_t field, std::string_view text) {
    std::string msg;
    if (text.empty()) {
      msg = "empty field, expected a time stamp";
    } else if (!validUtf8(line)) {
      msg = "binary data: expected a number, found " + quoteField(text);
    } else {
      msg = "expected a number, found " + quoteField(text);
    }
    throw DataError(name, line_no, field + 1, header[field], msg);
  }

  bool next(ImuSample& out) {
    for (;;) {
      std::string_view line;
      for (;;) {
        if (!getLine(line)) return false;
        if (skippable(line)) continue;
        break;
      }
      if (opts.on_bad_line == BadLinePolicy::Fail) {
        parseRow(line);
        break;
      }
      try {
        parseRow(line);
        break;
      } catch (const DataError& e) {
        ++bad_count;
        if (samples == 0 && opts.max_leading_bad_lines > 0 && bad_count >= opts.max_leading_bad_lines)
          throw DataError(name, e.line(), e.column(), e.column_name(),
                          e.message() + " (and the " + std::to_string(bad_count - 1) +
                              " data lines before it were malformed too: this is not stray noise; check "
                              "the delimiter, the header and the column mapping)");
        if (bad_lines.size() < CsvImuReader::kMaxListedBadLines) {
          std::string reason = e.message();
          if (e.column() > 0)
            reason = "column " + std::to_string(e.column()) +
                     (e.column_name().empty() ? std::string() : " (" + e.column_name() + ")") + ": " + reason;
          bad_lines.push_back({e.line(), std::move(reason)});
        }
      }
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

  /// Parse one data line into vals (SI); throws DataError for a malformed line.
  void parseRow(std::string_view line) {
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
        if (a == b && tgt > 0) {
          // an empty sensor field: no reading (NaN); all three empty = that sensor absent in this row
          vals[static_cast<std::size_t>(tgt)] = std::numeric_limits<double>::quiet_NaN();
          if (!copies.empty()) raw[static_cast<std::size_t>(tgt)] = std::numeric_limits<double>::quiet_NaN();
          p = q + 1;
          continue;
        }
        const char* num = (a < b && *a == '+') ? a + 1 : a;
        double v = 0.0;
        const auto r = std::from_chars(num, b, v);
        if (a == b || r.ptr != b || (r.ec != std::errc() && r.ec != std::errc::result_out_of_range))
          notANumber(line, f, std::string_view(a, static_cast<std::size_t>(b - a)));
        if (r.ec == std::errc::result_out_of_range)
          v = outOfRangeValue(std::string_view(num, static_cast<std::size_t>(b - num)));
        vals[static_cast<std::size_t>(tgt)] = v * factor[static_cast<std::size_t>(tgt)];
        if (!copies.empty()) raw[static_cast<std::size_t>(tgt)] = v;
      }
      p = q + 1;
    }
    for (const auto& [from, to] : copies) vals[to] = raw[from] * factor[to];
  }

  /// Findings about the header and mapping (headerWarnings()); called at the end of readHeader().
  void headerChecks() {
    // magnetometer-like header names while no magnetometer column is mapped
    if (!has_mag) {
      std::string found;
      std::size_t n = 0;
      for (std::size_t i = 0; i < header.size(); ++i) {
        if (target[i] < 0 && looksLikeMagAxis(header[i])) {
          found += (found.empty() ? "'" : ", '") + header[i] + "'";
          ++n;
        }
      }
      if (n > 0)
        warnings.push_back(
            {"mag-columns", "the header has " + found + ", which look" + (n == 1 ? "s" : "") +
                                " like magnetometer axes, but no magnetometer column is mapped, "
                                "so the data are read as 6D (no magnetometer): map them with "
                                "--columns mag_x=...,mag_y=...,mag_z=... (or give --no-mag)"});
    }
    // a sensor's three headers differing only in an axis letter, in an odd order: a reflection
    static constexpr std::array<const char*, 3> kSensor{"gyroscope", "accelerometer", "magnetometer"};
    for (std::size_t sidx = 0; sidx < 3; ++sidx) {
      const std::size_t c0 = 1 + 3 * sidx;
      if (sidx == 2 && !has_mag) break;
      std::array<std::string, 3> n;
      bool ok = true;
      for (std::size_t k = 0; k < 3; ++k) {
        if (field_of[c0 + k] == std::string_view::npos) ok = false;
        if (ok) n[k] = lowerCopy(header[field_of[c0 + k]]);
      }
      if (!ok || n[0].size() != n[1].size() || n[0].size() != n[2].size()) continue;
      std::size_t pos = std::string::npos, ndiff = 0;
      for (std::size_t i = 0; i < n[0].size(); ++i) {
        if (n[0][i] != n[1][i] || n[0][i] != n[2][i]) {
          ++ndiff;
          pos = i;
        }
      }
      if (ndiff != 1) continue;
      std::array<int, 3> ax{};
      std::array<bool, 3> used{};
      const bool zero_based = n[0][pos] == '0' || n[1][pos] == '0' || n[2][pos] == '0';
      for (std::size_t k = 0; k < 3 && ok; ++k) {
        const char ch = n[k][pos];
        int a = -1;
        if (ch >= 'x' && ch <= 'z') a = ch - 'x';
        if (ch >= '0' && ch <= '3') a = ch - (zero_based ? '0' : '1');
        if (a < 0 || a > 2 || used[static_cast<std::size_t>(a)]) {
          ok = false;
        } else {
          used[static_cast<std::size_t>(a)] = true;
          ax[k] = a;
        }
      }
      if (!ok) continue;
      int inversions = 0;
      for (std::size_t i = 0; i < 3; ++i)
        for (std::size_t j = i + 1; j < 3; ++j) inversions += ax[i] > ax[j] ? 1 : 0;
      if (inversions % 2 == 0) continue;
      std::string map;
      for (std::size_t k = 0; k < 3; ++k)
        map += (k ? "," : "") + std::string(kLogicalNames[c0 + k]) + "=" + header[field_of[c0 + k]];
      warnings.push_back({"reflection", std::string("the ") + kSensor[sidx] + " mapping " + map +
                                            " swaps axes without a sign change: a reflection (determinant "
                                            "-1), which no mounting of a sensor gives; a mounting is a "
                                            "rotation (use --remap with signs, e.g. y,-x,z)"});
    }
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
std::size_t CsvImuReader::badLineCount() const noexcept { return impl_->bad_count; }
const std::vector<BadLine>& CsvImuReader::badLines() const noexcept { return impl_->bad_lines; }
std::vector<InputWarning> CsvImuReader::headerWarnings() const { return impl_->warnings; }

}  // namespace orient

// ---- plausibility of the first seconds ---------------------------------------------------------

namespace orient {

namespace {

double medianOf(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

std::string num(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g", x);
  return b;
}

template <class Unit>
struct UnitChoice {
  Unit unit;
  const char* name;
};

constexpr std::array<UnitChoice<AccUnit>, 3> kAccUnits{
    {{AccUnit::MetrePerSec2, "m/s2"}, {AccUnit::G, "g"}, {AccUnit::MilliG, "mg"}}};
constexpr std::array<UnitChoice<GyrUnit>, 3> kGyrUnits{
    {{GyrUnit::RadPerSec, "rad/s"}, {GyrUnit::DegPerSec, "deg/s"}, {GyrUnit::MilliDegPerSec, "mdps"}}};
constexpr std::array<UnitChoice<MagUnit>, 4> kMagUnits{{{MagUnit::MicroTesla, "uT"},
                                                        {MagUnit::NanoTesla, "nT"},
                                                        {MagUnit::Gauss, "gauss"},
                                                        {MagUnit::MilliGauss, "mG"}}};
constexpr std::array<UnitChoice<TimeUnit>, 4> kTimeUnits{{{TimeUnit::Sec, "s"},
                                                          {TimeUnit::MilliSec, "ms"},
                                                          {TimeUnit::MicroSec, "us"},
                                                          {TimeUnit::NanoSec, "ns"}}};

template <class Unit, std::size_t N>
const char* unitName(const std::array<UnitChoice<Unit>, N>& units, Unit u) {
  for (const auto& c : units)
    if (c.unit == u) return c.name;
  return "?";
}

// Ranges a reading must fall in to be plausible (SI).
constexpr double kAccLo = 5.0, kAccHi = 15.0;       // median |acc| [m/s²]: gravity ± motion
constexpr double kRateLo = 2.0, kRateHi = 50000.0;  // sampling rate [Hz] of an IMU log
constexpr double kGyrMax = 40.0;                    // [rad/s] ≈ 2300 °/s, above MEMS ranges
constexpr double kGyrStill = 0.1;                   // [rad/s] ≈ 5.7 °/s: |rate| while at rest
constexpr double kMagLo = 10.0, kMagHi = 200.0;     // median |mag| [µT]: Earth 25–65 + offsets
constexpr double kStillAccRel = 0.03;               // per-axis acc std / |acc| in a still window

}  // namespace

InputPlausibility::InputPlausibility(const CsvReadOptions& opts) : opts_(opts) {
  t_.reserve(2000);
  gyr_.reserve(2000);
  acc_.reserve(2000);
}

void InputPlausibility::add(const ImuSample& s) {
  t_.push_back(s.t);
  gyr_.push_back(s.gyr_body);
  acc_.push_back(s.acc_body);
  if (s.has_mag) mag_.push_back(s.mag_body);
}

bool InputPlausibility::ready() const noexcept {
  if (t_.size() >= 2000) return true;
  return t_.size() >= 256 && std::isfinite(t_.back() - t_.front()) && t_.back() - t_.front() >= 3.0;
}

std::vector<InputWarning> InputPlausibility::findings() const {
  std::vector<InputWarning> out;
  const std::size_t n = t_.size();
  if (n < 20) return out;
  const std::string over = " over the first " + std::to_string(n) + " samples";

  // --- accelerometer: median |acc| is about g
  std::vector<double> amag;
  for (const auto& a : acc_)
    if (a.allFinite()) amag.push_back(a.norm());
  const double am = medianOf(amag);
  if (amag.size() >= 10 && !(am >= kAccLo && am <= kAccHi)) {
    const double raw = am / toSiFactor(opts_.acc_unit);
    std::string fix;
    for (const auto& c : kAccUnits) {
      const double si = raw * toSiFactor(c.unit);
      if (c.unit != opts_.acc_unit && si >= kAccLo && si <= kAccHi) fix = c.name;
    }
    std::string msg = "median |acc|" + over + " is " + num(am) + " m/s² read as " +
                      unitName(kAccUnits, opts_.acc_unit) + ", but gravity alone gives 9.81 m/s²";
    msg += fix.empty() ? "; the values fit none of m/s2, g, mg (raw sensor counts? scale them first)"
                       : ": the file looks like it is in " + fix + ": --acc-unit " + fix + "?";
    out.push_back({"acc-unit", msg});
  }

  // --- time: the median step gives an IMU sampling rate
  double dt_si = std::numeric_limits<double>::quiet_NaN();
  if (!opts_.rate_hz) {
    std::vector<double> dts;
    for (std::size_t i = 1; i < n; ++i) {
      const double d = t_[i] - t_[i - 1];
      if (std::isfinite(d) && d > 0) dts.push_back(d);
    }
    if (dts.size() >= 10) {
      const double d = medianOf(dts);
      const double rate = 1.0 / d;
      if (rate >= kRateLo && rate <= kRateHi) {
        dt_si = d;
      } else {
        const double raw = d / toSiFactor(opts_.time_unit);
        std::string fix;
        double fix_rate = 0, best = 1e300;
        for (const auto& c : kTimeUnits) {
          const double r = 1.0 / (raw * toSiFactor(c.unit));
          const double dist = std::abs(std::log(r / 200.0));
          if (c.unit != opts_.time_unit && r >= kRateLo && r <= kRateHi && dist < best) {
            best = dist;
            fix = c.name;
            fix_rate = r;
          }
        }
        std::string msg = "median time step" + over + " is " + num(raw) + " " +
                          unitName(kTimeUnits, opts_.time_unit) + ", a sampling rate of " + num(rate) +
                          " Hz, outside what IMUs log (" + num(kRateLo) + " Hz to " + num(kRateHi / 1000) +
                          " kHz)";
        msg += fix.empty()
                   ? "; check the time column"
                   : "; in " + fix + " it would be " + num(fix_rate) + " Hz: --time-unit " + fix + "?";
        out.push_back({"time-unit", msg});
      }
    }
  } else {
    dt_si = 1.0 / *opts_.rate_hz;
  }

  // --- gyroscope: its maximum within MEMS ranges, and near zero while the accelerometer is still
  double gmax = 0;
  for (const auto& g : gyr_)
    if (g.allFinite()) gmax = std::max(gmax, g.cwiseAbs().maxCoeff());
  std::vector<double> still_rate;
  std::size_t win = 50;
  if (std::isfinite(dt_si)) win = std::clamp<std::size_t>(static_cast<std::size_t>(0.5 / dt_si), 25, 500);
  if (amag.size() >= 10 && am > 0) {
    for (std::size_t b = 0; b + win <= n; b += win) {
      Vec3<double> s1 = Vec3<double>::Zero(), s2 = Vec3<double>::Zero(), g1 = Vec3<double>::Zero();
      bool finite = true;
      for (std::size_t i = b; i < b + win; ++i) {
        finite = finite && acc_[i].allFinite() && gyr_[i].allFinite();
        if (!finite) break;
        s1 += acc_[i];
        s2 += acc_[i].cwiseProduct(acc_[i]);
        g1 += gyr_[i];
      }
      if (!finite) continue;
      const double w = static_cast<double>(win);
      const Vec3<double> var = (s2 / w - (s1 / w).cwiseProduct(s1 / w)).cwiseMax(0.0);
      if (std::sqrt(var.maxCoeff()) < kStillAccRel * am) still_rate.push_back((g1 / w).norm());
    }
  }
  const double gstill =
      still_rate.size() >= 2 ? medianOf(still_rate) : std::numeric_limits<double>::quiet_NaN();
  const bool too_fast = gmax > kGyrMax;
  const bool still_moving = std::isfinite(gstill) && gstill > kGyrStill;
  if (too_fast || still_moving) {
    const double fg = toSiFactor(opts_.gyr_unit);
    std::string fix;
    for (const auto& c : kGyrUnits) {  // the largest unit that makes both readings plausible
      const double k = toSiFactor(c.unit) / fg;
      if (c.unit == opts_.gyr_unit || !fix.empty()) continue;
      if (gmax * k <= kGyrMax && (!std::isfinite(gstill) || gstill * k <= kGyrStill) &&
          toSiFactor(c.unit) < fg)
        fix = c.name;
    }
    const char* declared = unitName(kGyrUnits, opts_.gyr_unit);
    std::string msg;
    if (still_moving)
      msg = "while the accelerometer is still, the gyroscope reads " + num(gstill / fg) + " " + declared +
            " (" + num(gstill * 180 / std::numbers::pi) + " °/s), far above the bias of a sensor at rest";
    if (too_fast)
      msg += std::string(msg.empty() ? "" : "; ") + "the gyroscope reaches " + num(gmax / fg) + " " +
             declared + " (" + num(gmax * 180 / std::numbers::pi) +
             " °/s), beyond the range of MEMS gyroscopes";
    msg = "gyroscope read as " + std::string(declared) + over + ": " + msg;
    msg += fix.empty() ? "; check --gyr-unit" : ": --gyr-unit " + fix + "?";
    out.push_back({"gyr-unit", msg});
  }

  // --- magnetometer: median |mag| near the Earth's field
  if (mag_.size() >= 10) {
    std::vector<double> mm;
    for (const auto& m : mag_)
      if (m.allFinite()) mm.push_back(m.norm());
    const double med = medianOf(mm);
    if (mm.size() >= 10 && !(med >= kMagLo && med <= kMagHi)) {
      const double raw = med / toSiFactor(opts_.mag_unit);
      std::string fix;
      for (const auto& c : kMagUnits) {
        const double si = raw * toSiFactor(c.unit);
        if (c.unit != opts_.mag_unit && si >= kMagLo && si <= kMagHi) fix = c.name;
      }
      std::string msg = "median |mag|" + over + " is " + num(med) + " µT read as " +
                        unitName(kMagUnits, opts_.mag_unit) + ", but the Earth's field is 25-65 µT";
      msg += fix.empty() ? "; the values fit none of uT, nT, gauss, mG (raw counts? scale them first)"
                         : ": the file looks like it is in " + fix + ": --mag-unit " + fix + "?";
      out.push_back({"mag-unit", msg});
    }
  }
  return out;
}

}  // namespace orient
