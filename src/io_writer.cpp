// orient — CSV and JSON-lines row writers (std::to_chars, one stream write per row).
#include <algorithm>
#include <charconv>
#include <cmath>
#include <ostream>

#include "orient/io.hpp"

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

void RowWriter::appendNumber(double v, std::size_t column) {
  char tmp[512];  // fixed notation of 1e308 with a large precision still fits
  std::to_chars_result r{};
  const int sig = column < opts_.significant_digits.size() ? opts_.significant_digits[column] : 0;
  if (sig > 0 && std::isfinite(v)) {
    r = std::to_chars(tmp, tmp + sizeof tmp, v, std::chars_format::general, std::min(sig, 17));
  } else if (opts_.precision < 0 || !std::isfinite(v)) {
    r = std::to_chars(tmp, tmp + sizeof tmp, v);
  } else {
    r = std::to_chars(tmp, tmp + sizeof tmp, v, std::chars_format::fixed, std::min(opts_.precision, 150));
  }
  if (r.ec != std::errc()) r = std::to_chars(tmp, tmp + sizeof tmp, v);  // cannot really happen
  buf_.append(tmp, r.ptr);
}

void RowWriter::emit() {
  out_.write(buf_.data(), static_cast<std::streamsize>(buf_.size()));
  if (opts_.flush_each_row) out_.flush();
  if (!out_) throw IoError(name_, "write failed");
  ++rows_;
}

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
  buf_.clear();
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (i > 0) buf_ += opts_.delimiter;
    appendNumber(values[i], i);
  }
  buf_ += '\n';
  emit();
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
