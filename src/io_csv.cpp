// orient — the column mapping and the streaming CSV IMU reader (see csv.hpp).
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
#include <system_error>

#include "orient/csv.hpp"
#include "text_detail.hpp"

namespace orient {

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
    const std::string_view item = detail::trim(spec.substr(pos, comma - pos));
    pos = comma + 1;
    if (item.empty()) continue;  // tolerate "a=b," and empty specs
    const std::size_t eq = item.find('=');
    if (eq == std::string_view::npos)
      throw UsageError("column mapping item '" + std::string(item) +
                       "' has no '=' (expected LOGICAL=HEADER, e.g. gyr_x=GyroX)");
    const std::string_view key = detail::trim(item.substr(0, eq));
    const std::string_view value = detail::trim(item.substr(eq + 1));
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

class FunctionSource final : public ByteSource {
 public:
  explicit FunctionSource(CsvImuReader::ReadFunction read) : read_(std::move(read)) {}
  std::size_t read(char* dst, std::size_t n) override { return read_(dst, n); }

 private:
  CsvImuReader::ReadFunction read_;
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

/// Header names such as mx, mag_x, magX, MagX_uT, m_x, magnetometer_x, mag_field_x, compass_x.
bool looksLikeMagAxis(std::string_view name) {
  const std::string n = detail::lower(name);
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

/// The position of the one character in which the three names differ; npos when they differ in
/// length or in more or fewer than one place.
std::size_t onlyDifference(const std::array<std::string, 3>& n) {
  if (n[0].size() != n[1].size() || n[0].size() != n[2].size()) return std::string::npos;
  std::size_t pos = std::string::npos, ndiff = 0;
  for (std::size_t i = 0; i < n[0].size(); ++i) {
    if (n[0][i] != n[1][i] || n[0][i] != n[2][i]) {
      ++ndiff;
      pos = i;
    }
  }
  return ndiff == 1 ? pos : std::string::npos;
}

/// The axes (0, 1, 2) the three names give by their one differing character (x/y/z, 1/2/3 or
/// 0/1/2); false when they are no permutation of the three axes.
bool axisOrder(const std::array<std::string, 3>& n, std::array<int, 3>& ax) {
  const std::size_t pos = onlyDifference(n);
  if (pos == std::string::npos) return false;
  const bool zero_based = n[0][pos] == '0' || n[1][pos] == '0' || n[2][pos] == '0';
  std::array<bool, 3> used{};
  for (std::size_t k = 0; k < 3; ++k) {
    const char ch = n[k][pos];
    int a = -1;
    if (ch >= 'x' && ch <= 'z') a = ch - 'x';
    if (ch >= '0' && ch <= '3') a = ch - (zero_based ? '0' : '1');
    if (a < 0 || a > 2 || used[static_cast<std::size_t>(a)]) return false;
    used[static_cast<std::size_t>(a)] = true;
    ax[k] = a;
  }
  return true;
}

/// True when the permutation `ax` of (0, 1, 2) is odd (a reflection).
bool oddPermutation(const std::array<int, 3>& ax) {
  int inversions = 0;
  for (std::size_t i = 0; i < 3; ++i)
    for (std::size_t j = i + 1; j < 3; ++j) inversions += ax[i] > ax[j] ? 1 : 0;
  return inversions % 2 != 0;
}

constexpr std::size_t kReadChunk = 256 * 1024;  // bytes asked of the source per read

}  // namespace

// ---- reader ---------------------------------------------------------------------------------------

struct CsvImuReader::Impl {
  std::string name;
  CsvReadOptions opts;
  std::unique_ptr<ByteSource> src;
  CsvTokenizer tok;
  std::vector<std::string_view> fields;  // the fields of the line last split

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

  static constexpr std::size_t npos = std::string_view::npos;

  void init() {
    tok = CsvTokenizer(name, '\0');
    fields.reserve(32);
    readHeader();
  }

  [[nodiscard]] std::size_t lineNo() const noexcept { return tok.lineNumber(); }

  /// Next line from the tokenizer, reading from the source as needed; false at end of input.
  bool getLine(CsvLine& line) {
    for (;;) {
      switch (tok.nextLine(line)) {
        case CsvTokenizer::Status::Line:
          return true;
        case CsvTokenizer::Status::End:
          return false;
        case CsvTokenizer::Status::NeedInput:
          break;
      }
      const std::span<char> room = tok.prepare(kReadChunk);
      const std::size_t got = src->read(room.data(), room.size());
      if (got == 0) {
        tok.finish();
      } else {
        tok.commit(got);
      }
    }
  }

  [[noreturn]] void binaryError(std::string_view line, std::size_t pos) const {
    const auto u = static_cast<unsigned char>(line[pos]);
    if (u == '\r')
      throw DataError(
          name, lineNo(), 0, {},
          "carriage return inside a line (old Mac line endings?); expected \\n or \\r\\n line ends");
    char tmp[8];
    std::snprintf(tmp, sizeof tmp, "0x%02x", u);
    throw DataError(name, lineNo(), 0, {},
                    std::string("binary data: non-text byte ") + tmp + " at character " +
                        std::to_string(pos + 1) + "; expected a delimited text (CSV) file");
  }

  // ---- header, in stages ----

  /// The first line that is neither blank nor a comment; every line up to it must be text.
  std::string_view findHeaderLine() {
    CsvLine line;
    for (;;) {
      if (!getLine(line)) {
        if (opts.no_header) throw DataError(name, "empty file: no data lines");
        throw DataError(name, "empty file: no header (expected a line of column names)");
      }
      if (const std::size_t c = findControl(line.text); c != npos) binaryError(line.text, c);
      if (!validUtf8(line.text))
        throw DataError(name, lineNo(), 0, {},
                        "binary data: header line is not text; expected a delimited text (CSV) file");
      if (!isBlankOrComment(line.text)) return line.text;
    }
  }

  /// The header names: as found (trimmed), or "1".."N" for headerless input, whose line is then
  /// read again as the first data line.
  void nameColumns(std::string_view line) {
    delim = opts.delimiter != '\0' ? opts.delimiter : detectDelimiter(line);
    tok.setDelimiter(delim);
    const std::size_t n = tok.split(line, fields);
    if (opts.no_header) {
      for (std::size_t i = 1; i <= n; ++i) header.push_back(std::to_string(i));
      tok.unread();
      return;
    }
    for (const std::string_view f : fields) header.emplace_back(trimField(f, delim));
  }

  /// Header column named `want` (exact, then case-insensitive if allowed); `count` how many match.
  std::size_t findColumn(const std::string& want, std::size_t& count) const {
    std::size_t found = npos;
    count = 0;
    for (std::size_t i = 0; i < header.size(); ++i) {
      if (header[i] == want && count++ == 0) found = i;
    }
    if (count > 0 || !opts.case_insensitive_fallback) return found;
    for (std::size_t i = 0; i < header.size(); ++i) {
      if (detail::iequals(header[i], want) && count++ == 0) found = i;
    }
    return found;
  }

  /// field_of for every logical column; a header name matching twice is an error.
  void resolveColumns() {
    field_of.fill(npos);
    std::string ambiguous;
    for (std::size_t c = use_time ? 0 : 1; c < kNumImuColumns; ++c) {
      std::size_t count = 0;
      field_of[c] = findColumn(opts.columns.names[c], count);
      if (count > 1) ambiguous += (ambiguous.empty() ? "'" : ", '") + opts.columns.names[c] + "'";
    }
    if (!ambiguous.empty())
      throw DataError(name, lineNo(), 0, {}, "header has more than one column named " + ambiguous);
  }

  [[nodiscard]] bool mapped(std::size_t c) const noexcept { return field_of[c] != npos; }
  [[nodiscard]] bool groupMapped(std::size_t c0) const noexcept {
    return mapped(c0) || mapped(c0 + 1) || mapped(c0 + 2);
  }
  [[nodiscard]] std::size_t magColumnsMapped() const noexcept {
    return (mapped(7) ? 1 : 0) + (mapped(8) ? 1 : 0) + (mapped(9) ? 1 : 0);
  }

  /// The required columns not found, described as "'name' (logical)", comma-separated.
  [[nodiscard]] std::string missingColumns() const {
    std::string missing;
    const auto add = [&](std::size_t c) {
      if (mapped(c)) return;
      missing += (missing.empty() ? "'" : ", '") + opts.columns.names[c] + "' (" +
                 std::string(kLogicalNames[c]) + ")";
    };
    const bool any_sensor = groupMapped(1) || groupMapped(4) || groupMapped(7);
    for (std::size_t c = use_time ? 0 : 1; c < 7; ++c) {
      // optional sensors: a sensor without any of its columns is absent, one with some of them is not
      if (opts.sensor_columns_optional && c > 0 && any_sensor && !groupMapped(c < 4 ? 1 : 4)) continue;
      add(c);
    }
    if (magColumnsMapped() > 0 || opts.require_mag) {
      for (std::size_t c = 7; c < 10; ++c) add(c);
    }
    return missing;
  }

  /// Throws the missing-column error when a required column is not in the header.
  void checkRequired() const {
    const std::string missing = missingColumns();
    if (missing.empty()) return;
    std::string msg;
    if (opts.no_header) {
      msg = "missing required column(s) " + missing + "; without a header the columns are numbered 1 to " +
            std::to_string(header.size()) + " (" + std::to_string(header.size()) +
            " fields on the first data line)";
    } else {
      std::string have;
      for (const auto& h : header) have += (have.empty() ? "'" : ", '") + h + "'";
      msg = "missing required column(s) " + missing + "; the header has " + have;
    }
    const std::size_t nmag = magColumnsMapped();
    if (nmag > 0 && nmag < 3) msg += " (magnetometer columns must be all present or all absent)";
    msg += " (delimiter '" + delimiterName(delim) + "'";
    if (use_time) msg += "; without a time column, give a sampling rate";
    msg += ")";
    throw DataError(name, lineNo(), 0, {}, msg);
  }

  /// target per field; one header column feeding two logical columns is read once and copied.
  void assignTargets() {
    // the columns of an absent sensor (sensor_columns_optional) read as NaN on every row
    for (std::size_t c = 1; c < kNumImuColumns; ++c)
      if (!mapped(c)) vals[c] = std::numeric_limits<double>::quiet_NaN();
    target.assign(header.size(), -1);
    for (std::size_t c = 0; c < kNumImuColumns; ++c) {
      if (!mapped(c)) continue;
      if (target[field_of[c]] < 0) {
        target[field_of[c]] = static_cast<int>(c);
        continue;
      }
      const auto first = static_cast<std::size_t>(target[field_of[c]]);
      copies.emplace_back(first, c);
      warnings.push_back({"duplicate-column",
                          "header column '" + header[field_of[c]] + "' is mapped to both " +
                              std::string(kLogicalNames[first]) + " and " + std::string(kLogicalNames[c]) +
                              "; map each logical column to its own header name with --columns"});
    }
  }

  void readHeader() {
    nameColumns(findHeaderLine());
    use_time = !opts.rate_hz.has_value();
    if (opts.rate_hz && !(*opts.rate_hz > 0.0 && std::isfinite(*opts.rate_hz)))
      throw UsageError("sampling rate must be a positive number of Hz, got " + std::to_string(*opts.rate_hz));
    resolveColumns();
    checkRequired();
    has_mag = magColumnsMapped() == 3;
    assignTargets();
    headerChecks();
    factor[0] = toSiFactor(opts.time_unit);
    for (std::size_t c = 1; c < 4; ++c) factor[c] = toSiFactor(opts.gyr_unit);
    for (std::size_t c = 4; c < 7; ++c) factor[c] = toSiFactor(opts.acc_unit);
    for (std::size_t c = 7; c < 10; ++c) factor[c] = toSiFactor(opts.mag_unit);
    sample_line = lineNo();
  }

  // ---- data lines ----

  [[noreturn]] void notANumber(std::string_view line, std::size_t field, std::string_view text) const {
    std::string msg;
    if (text.empty()) {
      msg = "empty field, expected a time stamp";
    } else if (!validUtf8(line)) {
      msg = "binary data: expected a number, found " + quoteField(text);
    } else {
      msg = "expected a number, found " + quoteField(text);
    }
    throw DataError(name, lineNo(), field + 1, header[field], msg);
  }

  /// A data line with `nfields` fields where the header has another number.
  [[noreturn]] void fieldCountError(std::size_t nfields, bool terminated) const {
    const std::size_t nh = header.size();
    const std::string counts =
        "expected " + std::to_string(nh) + " fields (as in the header), found " + std::to_string(nfields);
    if (nfields > nh) throw DataError(name, lineNo(), nh + 1, {}, "too many fields: " + counts);
    if (!terminated)
      throw DataError(name, lineNo(), nfields + 1, header[nfields],
                      "truncated last line (no trailing newline): " + counts);
    throw DataError(name, lineNo(), nfields + 1, header[nfields], "too few fields: " + counts);
  }

  /// Field `f` (logical column `tgt`) into vals (SI) and raw.
  void parseField(std::string_view line, std::size_t f, std::size_t tgt) {
    const std::string_view text = trimField(fields[f], delim);
    if (text.empty() && tgt > 0) {
      // an empty sensor field: no reading (NaN); all three empty = that sensor absent in this row
      vals[tgt] = std::numeric_limits<double>::quiet_NaN();
      raw[tgt] = std::numeric_limits<double>::quiet_NaN();
      return;
    }
    const char* const b = text.data() + text.size();
    const char* num = (!text.empty() && text.front() == '+') ? text.data() + 1 : text.data();
    double v = 0.0;
    const auto r = std::from_chars(num, b, v);
    if (text.empty() || r.ptr != b || (r.ec != std::errc() && r.ec != std::errc::result_out_of_range))
      notANumber(line, f, text);
    if (r.ec == std::errc::result_out_of_range)
      v = outOfRangeValue(std::string_view(num, static_cast<std::size_t>(b - num)));
    vals[tgt] = v * factor[tgt];
    raw[tgt] = v;
  }

  /// Parse one data line into vals (SI); throws DataError for a malformed line.
  void parseRow(const CsvLine& line) {
    if (const std::size_t c = findControl(line.text); c != npos) binaryError(line.text, c);
    const std::size_t nfields = tok.split(line.text, fields);
    if (nfields != header.size()) fieldCountError(nfields, line.terminated);
    for (std::size_t f = 0; f < nfields; ++f) {
      if (target[f] >= 0) parseField(line.text, f, static_cast<std::size_t>(target[f]));
    }
    for (const auto& [from, to] : copies) vals[to] = raw[from] * factor[to];
  }

  /// Count a malformed line left out (BadLinePolicy::Skip), or throw when the input starts with
  /// too many of them.
  void skipBadLine(const DataError& e) {
    ++bad_count;
    if (samples == 0 && opts.max_leading_bad_lines > 0 && bad_count >= opts.max_leading_bad_lines)
      throw DataError(name, e.line(), e.column(), e.column_name(),
                      e.message() + " (and the " + std::to_string(bad_count - 1) +
                          " data lines before it were malformed too: this is not stray noise; check "
                          "the delimiter, the header and the column mapping)");
    if (bad_lines.size() >= CsvImuReader::kMaxListedBadLines) return;
    std::string reason = e.message();
    if (e.column() > 0)
      reason = "column " + std::to_string(e.column()) +
               (e.column_name().empty() ? std::string() : " (" + e.column_name() + ")") + ": " + reason;
    bad_lines.push_back({e.line(), std::move(reason)});
  }

  /// The next data line parsed into vals; false at end of input.
  bool readRow() {
    CsvLine line;
    for (;;) {
      if (!getLine(line)) return false;
      if (isBlankOrComment(line.text)) continue;
      if (opts.on_bad_line == BadLinePolicy::Fail) {
        parseRow(line);
        return true;
      }
      try {
        parseRow(line);
        return true;
      } catch (const DataError& e) {
        skipBadLine(e);
      }
    }
  }

  bool next(ImuSample& out) {
    if (!readRow()) return false;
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
    sample_line = lineNo();
    return true;
  }

  // ---- findings about the header ----

  /// Magnetometer-like header names while no magnetometer column is mapped.
  void magColumnsCheck() {
    if (has_mag) return;
    std::string found;
    std::size_t n = 0;
    for (std::size_t i = 0; i < header.size(); ++i) {
      if (target[i] < 0 && looksLikeMagAxis(header[i])) {
        found += (found.empty() ? "'" : ", '") + header[i] + "'";
        ++n;
      }
    }
    if (n == 0) return;
    warnings.push_back({"mag-columns", "the header has " + found + ", which look" + (n == 1 ? "s" : "") +
                                           " like magnetometer axes, but no magnetometer column is mapped, "
                                           "so the data are read as 6D (no magnetometer): map them with "
                                           "--columns mag_x=...,mag_y=...,mag_z=... (or give --no-mag)"});
  }

  /// The lower-case header names of the three columns of the sensor starting at logical column c0;
  /// false when one is not mapped.
  bool sensorHeaders(std::size_t c0, std::array<std::string, 3>& n) const {
    for (std::size_t k = 0; k < 3; ++k) {
      if (!mapped(c0 + k)) return false;
      n[k] = detail::lower(header[field_of[c0 + k]]);
    }
    return true;
  }

  void reflectionCheck(std::size_t sidx) {
    static constexpr std::array<const char*, 3> kSensor{"gyroscope", "accelerometer", "magnetometer"};
    const std::size_t c0 = 1 + 3 * sidx;
    std::array<std::string, 3> n;
    if (!sensorHeaders(c0, n)) return;
    std::array<int, 3> ax{};
    if (!axisOrder(n, ax) || !oddPermutation(ax)) return;
    std::string map;
    for (std::size_t k = 0; k < 3; ++k)
      map += (k ? "," : "") + std::string(kLogicalNames[c0 + k]) + "=" + header[field_of[c0 + k]];
    warnings.push_back({"reflection", std::string("the ") + kSensor[sidx] + " mapping " + map +
                                          " swaps axes without a sign change: a reflection (determinant "
                                          "-1), which no mounting of a sensor gives; a mounting is a "
                                          "rotation (use --remap with signs, e.g. y,-x,z)"});
  }

  /// Findings about the header and mapping (headerWarnings()); called at the end of readHeader():
  /// magnetometer-like names not mapped, and a sensor's three headers differing only in an axis
  /// letter given in an odd order (a reflection).
  void headerChecks() {
    magColumnsCheck();
    for (std::size_t sidx = 0; sidx < 3; ++sidx) {
      if (sidx == 2 && !has_mag) break;
      reflectionCheck(sidx);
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

CsvImuReader::CsvImuReader(ReadFunction read, std::string display_name, CsvReadOptions opts)
    : impl_(std::make_unique<Impl>()) {
  impl_->name = std::move(display_name);
  impl_->opts = std::move(opts);
  impl_->src = std::make_unique<FunctionSource>(std::move(read));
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
