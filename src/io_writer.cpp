// orient — CSV and JSON-lines row writers (std::to_chars, one stream write per row).
#include <fmt/format.h>

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <ostream>

#include "orient/writers.hpp"

namespace orient {

namespace {

std::string csvQuote(const std::string& s, char delim) {
  if (s.find_first_of(std::string("\"\r\n") + delim) == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) {
    if (c == '"') q += '"';
    q += c;
  }
  q += '"';
  return q;
}

std::string jsonString(const std::string& s) {
  std::string q = "\"";
  for (char c : s) {
    const auto u = static_cast<unsigned char>(c);
    switch (c) {
      case '"':
        q += "\\\"";
        break;
      case '\\':
        q += "\\\\";
        break;
      case '\n':
        q += "\\n";
        break;
      case '\r':
        q += "\\r";
        break;
      case '\t':
        q += "\\t";
        break;
      default:
        if (u < 0x20) {
          static constexpr char kHex[] = "0123456789abcdef";
          q += "\\u00";
          q += kHex[u >> 4];
          q += kHex[u & 0xf];
        } else {
          q += c;
        }
    }
  }
  q += '"';
  return q;
}

constexpr double kPow10[] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
                             1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

/// The `n` significant decimal digits of |v| (n <= 12) into d[0..n) and its decimal exponent `e`
/// (|v| ≈ d.ddd… · 10^e), from one correctly rounded scaling; false when that cannot decide (see
/// fastGeneral()).
bool significantDigits(double v, int n, char* d, int& e) {
  if (n < 1 || n > 12 || !std::isfinite(v) || v == 0.0) return false;
  const double a = std::fabs(v);
  // decimal exponent from the binary one: floor(e2 · log10 2) is e or e - 1 for a in [10^e, 10^(e+1))
  const int e2 = static_cast<int>((std::bit_cast<std::uint64_t>(a) >> 52) & 0x7ff) - 1023;
  e = (e2 * 78913) >> 18;
  const auto scaled = [&](int ee) {
    const int k = n - 1 - ee;
    if (k > 22 || k < -22) return -1.0;
    return k >= 0 ? a * kPow10[k] : a / kPow10[-k];  // one correctly rounded operation
  };
  double s = scaled(e);
  if (s >= kPow10[n]) s = scaled(++e);
  if (s < kPow10[n - 1] || s >= kPow10[n]) return false;  // out of the table's range
  const double fl = std::floor(s);
  const double frac = s - fl;
  if (std::fabs(frac - 0.5) < 1e-3) return false;
  auto m = static_cast<std::uint64_t>(fl) + (frac > 0.5 ? 1u : 0u);
  if (m == static_cast<std::uint64_t>(kPow10[n])) {  // 9.99… rounded up to 10.0…
    m /= 10;
    ++e;
  }
  for (int i = n - 1; i >= 0; --i) {
    d[i] = static_cast<char>('0' + m % 10);
    m /= 10;
  }
  return true;
}

/// d[0..n) with decimal exponent e (-4 <= e < n) in fixed notation, trailing zeros removed.
char* writeFixed(const char* d, int n, int e, char* p) {
  int last = n - 1;  // last digit kept
  if (e >= 0) {
    const int int_digits = e + 1;
    while (last >= int_digits && d[last] == '0') --last;
    for (int i = 0; i < int_digits; ++i) *p++ = d[i];
    if (last >= int_digits) {
      *p++ = '.';
      for (int i = int_digits; i <= last; ++i) *p++ = d[i];
    }
    return p;
  }
  while (last > 0 && d[last] == '0') --last;
  *p++ = '0';
  *p++ = '.';
  for (int i = 0; i < -e - 1; ++i) *p++ = '0';
  for (int i = 0; i <= last; ++i) *p++ = d[i];
  return p;
}

/// d[0..n) with decimal exponent e in scientific notation (d.ddde±XX), trailing zeros removed.
char* writeScientific(const char* d, int n, int e, char* p) {
  int last = n - 1;
  while (last > 0 && d[last] == '0') --last;
  *p++ = d[0];
  if (last > 0) {
    *p++ = '.';
    for (int i = 1; i <= last; ++i) *p++ = d[i];
  }
  *p++ = 'e';
  *p++ = e < 0 ? '-' : '+';
  const int x = e < 0 ? -e : e;
  if (x >= 100) *p++ = static_cast<char>('0' + x / 100);
  *p++ = static_cast<char>('0' + (x / 10) % 10);
  *p++ = static_cast<char>('0' + x % 10);
  return p;
}

/// `v` with `n` significant digits exactly as std::to_chars(chars_format::general, n) writes it (printf
/// %.ng: fixed or scientific by the exponent, trailing zeros removed), for n <= 12, from one correctly
/// rounded scaling and an integer print — several times faster than the general algorithm. Returns
/// nullptr when it cannot decide (zero, very large or small magnitudes, non-finite, and a scaled value
/// within 1e-3 of a rounding tie, where the scaling's error of at most 1.1e-4 could flip the last
/// digit); the caller then uses std::to_chars.
char* fastGeneral(double v, int n, char* out) {
  char d[16];
  int e = 0;
  if (!significantDigits(v, n, d, e)) return nullptr;
  char* p = out;
  if (v < 0) *p++ = '-';
  return e >= -4 && e < n ? writeFixed(d, n, e, p) : writeScientific(d, n, e, p);
}

/// The two-digit strings "00".."99".
constexpr char kDigitPairs[] =
    "00010203040506070809101112131415161718192021222324252627282930313233343536373839404142434445464748495"
    "05152535455565758596061626364656667686970717273747576777879808182838485868788899091929394959697989"
    "9";

constexpr std::uint64_t kPow10U[] = {1ULL,
                                     10ULL,
                                     100ULL,
                                     1000ULL,
                                     10000ULL,
                                     100000ULL,
                                     1000000ULL,
                                     10000000ULL,
                                     100000000ULL,
                                     1000000000ULL,
                                     10000000000ULL,
                                     100000000000ULL,
                                     1000000000000ULL,
                                     10000000000000ULL,
                                     100000000000000ULL,
                                     1000000000000000ULL,
                                     10000000000000000ULL,
                                     100000000000000000ULL,
                                     1000000000000000000ULL,
                                     10000000000000000000ULL};

/// The 8 decimal digits of v < 10^8 (leading zeros included), in order, as the bytes of a
/// little-endian word: the two halves, their two-digit halves and their digits split lane by lane
/// with multiplications by reciprocals (exact for these ranges), then '0' added to every byte.
std::uint64_t eightDigits(std::uint32_t v) {
  const std::uint64_t x = (v / 10000) | (static_cast<std::uint64_t>(v % 10000) << 32);
  const std::uint64_t hundreds = ((x * 5243) >> 19) & 0x0000007F0000007FULL;  // n / 100 for n < 43699
  const std::uint64_t y = hundreds | ((x - hundreds * 100) << 16);
  const std::uint64_t tens = ((y * 103) >> 10) & 0x000F000F000F000FULL;  // n / 10 for n < 179
  return (tens | ((y - tens * 10) << 8)) | 0x3030303030303030ULL;
}

/// The n decimal digits of m (0 < m < 10^17, n its number of digits) at d[0..n), with 8-byte
/// stores: the bytes d[n..16) are overwritten too, nothing before d.
void putDigits(std::uint64_t m, int n, char* d) {
  // the last k digits of an 8-digit word (its leading zeros shifted out), stored at `at`
  const auto store = [](char* at, std::uint64_t word, int k) {
    word >>= 8 * (8 - k);
    std::memcpy(at, &word, 8);
  };
  if (m < 100000000) {
    store(d, eightDigits(static_cast<std::uint32_t>(m)), n);
    return;
  }
  const std::uint64_t hi = m / 100000000;  // n - 8 digits
  if (hi >= 100000000) {                   // n = 17
    *d++ = static_cast<char>('0' + hi / 100000000);
    --n;
  }
  store(d, eightDigits(static_cast<std::uint32_t>(hi % 100000000)), n - 8);
  store(d + n - 8, eightDigits(static_cast<std::uint32_t>(m % 100000000)), 8);
}

/// `v` (finite, not zero) exactly as std::to_chars(first, last, v) writes it: the shortest decimal that
/// reads back as v, in fixed or scientific notation, whichever is shorter (fixed on a tie). The digits
/// come from fmt's Dragonbox (the same shortest, nearest digits as the standard library's Ryu, at
/// less than half the cost); tests/test_io.cpp checks the characters against std::to_chars. `p`
/// needs room for 32 bytes (past the returned end they are scratch); nothing before it is touched.
/// Little-endian hosts only.
/// Returns nullptr for an integer of 2^53 or more written in fixed notation, where std::to_chars
/// writes the double's exact integer digits rather than the shortest digits and zeros.
char* shortestRoundTrip(double v, char* p) {
  const bool negative = std::signbit(v);
  char* s = p + (negative ? 1 : 0);
  const auto dec = fmt::detail::dragonbox::to_decimal(std::fabs(v));
  const std::uint64_t m = dec.significand;
  int n = (std::bit_width(m) * 1233) >> 12;  // floor(log10 2^bits) digits, or one more
  n += m >= kPow10U[n] ? 1 : 0;
  const int e = dec.exponent;   // v = m × 10^e
  const int sci_e = e + n - 1;  // v = d.ddd × 10^sci_e
  const int abs_e = sci_e < 0 ? -sci_e : sci_e;
  const int sci_len = n + (n > 1 ? 1 : 0) + 2 + (abs_e >= 100 ? 3 : 2);
  const int fixed_len = e >= 0 ? n + e : (sci_e >= 0 ? n + 1 : n + 1 - sci_e);
  char* end = nullptr;
  if (fixed_len <= sci_len) {  // (then e <= 5 and sci_e >= -4)
    if (e >= 0) {              // an integer: the digits and e zeros
      if (e > 0 && std::fabs(v) >= 9007199254740992.0) return nullptr;
      putDigits(m, n, s);
      std::memset(s + n, '0', static_cast<std::size_t>(e));
      end = s + n + e;
    } else if (sci_e >= 0) {  // ddd.ddd: the integer digits moved one to the left
      putDigits(m, n, s + 1);
      for (int i = 0; i <= sci_e; ++i) s[i] = s[i + 1];
      s[sci_e + 1] = '.';
      end = s + n + 1;
    } else {  // 0.000ddd
      const int zeros = -sci_e - 1;
      putDigits(m, n, s + 2 + zeros);
      s[0] = '0';
      s[1] = '.';
      for (int i = 0; i < zeros; ++i) s[2 + i] = '0';
      end = s + 2 + zeros + n;
    }
  } else {  // d.ddde±XX
    putDigits(m, n, s + 1);
    s[0] = s[1];
    s[1] = '.';
    end = n > 1 ? s + n + 1 : s + 1;
    *end++ = 'e';
    *end++ = sci_e < 0 ? '-' : '+';
    if (abs_e >= 100) *end++ = static_cast<char>('0' + abs_e / 100);
    std::memcpy(end, kDigitPairs + 2 * (abs_e % 100), 2);
    end += 2;
  }
  if (negative) p[0] = '-';
  return end;
}

}  // namespace

RowWriter::RowWriter(std::ostream& out, std::vector<std::string> columns, WriteOptions opts, std::string name)
    : out_(out), columns_(std::move(columns)), opts_(opts), name_(std::move(name)) {
  if (columns_.empty()) throw UsageError("row writer needs at least one column");
  buf_.reserve(64 + 32 * columns_.size());
}

void RowWriter::flush() {
  out_.flush();
  if (!out_) throw IoError(name_, "write failed");
}

void RowWriter::checkRow(std::span<const double> values) const {
  if (values.size() != columns_.size())
    throw UsageError("row has " + std::to_string(values.size()) + " values but the writer has " +
                     std::to_string(columns_.size()) + " columns");
}

char* RowWriter::putNumber(double v, std::size_t column, char* p) const {
  char* const last = p + kNumberRoom;  // fixed notation of 1e308 with a large precision still fits
  std::to_chars_result r{};
  const int sig = column < opts_.significant_digits.size() ? opts_.significant_digits[column] : 0;
  if (sig > 0 && std::isfinite(v)) {
    if (char* end = fastGeneral(v, sig, p); end != nullptr) return end;
    r = std::to_chars(p, last, v, std::chars_format::general, std::min(sig, 17));
  } else if (std::endian::native == std::endian::little && opts_.precision < 0 && std::isfinite(v) &&
             v != 0.0) {
    if (char* end = shortestRoundTrip(v, p); end != nullptr) return end;
    r = std::to_chars(p, last, v);
  } else if (opts_.precision < 0 || !std::isfinite(v)) {
    r = std::to_chars(p, last, v);
  } else {
    r = std::to_chars(p, last, v, std::chars_format::fixed, std::min(opts_.precision, 150));
  }
  if (r.ec != std::errc()) r = std::to_chars(p, last, v);  // cannot really happen
  return r.ptr;
}

void RowWriter::appendNumber(double v, std::size_t column) {
  char tmp[kNumberRoom];
  buf_.append(tmp, putNumber(v, column, tmp));
}

void RowWriter::emit(const char* data, std::size_t size) {
  out_.write(data, static_cast<std::streamsize>(size));
  if (opts_.flush_each_row) out_.flush();
  if (!out_) throw IoError(name_, "write failed");
  ++rows_;
}

void RowWriter::emit() { emit(buf_.data(), buf_.size()); }

CsvEstimateWriter::CsvEstimateWriter(std::ostream& out, std::vector<std::string> columns, WriteOptions opts,
                                     std::string name)
    : RowWriter(out, std::move(columns), opts, std::move(name)) {
  if (opts_.write_header) {
    std::string h;
    for (std::size_t i = 0; i < columns_.size(); ++i) {
      if (i > 0) h += opts_.delimiter;
      h += csvQuote(columns_[i], opts_.delimiter);
    }
    h += '\n';
    out_.write(h.data(), static_cast<std::streamsize>(h.size()));
    if (opts_.flush_each_row) out_.flush();
    if (!out_) throw IoError(name_, "write failed");
  }
}

void CsvEstimateWriter::writeRow(std::span<const double> values) {
  checkRow(values);
  // written in place: each number has kNumberRoom bytes ahead of it (the buffer is sized once)
  if (row_.size() < values.size() * (kNumberRoom + 1) + 1) row_.resize(values.size() * (kNumberRoom + 1) + 1);
  char* const start = row_.data();
  char* p = start;
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (i > 0) *p++ = opts_.delimiter;
    p = putNumber(values[i], i, p);
  }
  *p++ = '\n';
  emit(start, static_cast<std::size_t>(p - start));
}

JsonLinesWriter::JsonLinesWriter(std::ostream& out, std::vector<std::string> columns, WriteOptions opts,
                                 std::string name)
    : RowWriter(out, std::move(columns), opts, std::move(name)) {
  keys_.reserve(columns_.size());
  for (std::size_t i = 0; i < columns_.size(); ++i) {
    std::string key(i == 0 ? "{" : ",");
    key.append(jsonString(columns_[i])).append(":");
    keys_.push_back(std::move(key));
  }
}

void JsonLinesWriter::writeRow(std::span<const double> values) {
  checkRow(values);
  buf_.clear();
  for (std::size_t i = 0; i < values.size(); ++i) {
    buf_ += keys_[i];
    if (std::isfinite(values[i])) {
      appendNumber(values[i], i);
    } else {
      buf_ += "null";
    }
  }
  buf_ += "}\n";
  emit();
}

OutputFormat parseOutputFormat(std::string_view s) {
  if (s == "csv") return OutputFormat::Csv;
  if (s == "jsonl" || s == "json-lines" || s == "jsonlines" || s == "ndjson") return OutputFormat::JsonLines;
  throw UsageError("unknown output format '" + std::string(s) + "' (accepted: csv, jsonl)");
}

std::unique_ptr<RowWriter> makeRowWriter(OutputFormat format, std::ostream& out,
                                         std::vector<std::string> columns, WriteOptions opts,
                                         std::string name) {
  if (format == OutputFormat::JsonLines)
    return std::make_unique<JsonLinesWriter>(out, std::move(columns), opts, std::move(name));
  return std::make_unique<CsvEstimateWriter>(out, std::move(columns), opts, std::move(name));
}

}  // namespace orient
