// orient — the delimited-text tokenizer (see csv_tokenizer.hpp).
#include "orient/csv_tokenizer.hpp"

#include <algorithm>
#include <cstring>
#include <istream>

#include "orient/errors.hpp"

namespace orient {

namespace {
constexpr std::size_t kInitialBuffer = 256 * 1024;
constexpr std::string_view kBom = "\xEF\xBB\xBF";
}  // namespace

char detectDelimiter(std::string_view line) noexcept {
  const auto nc = std::count(line.begin(), line.end(), ',');
  const auto ns = std::count(line.begin(), line.end(), ';');
  const auto nt = std::count(line.begin(), line.end(), '\t');
  if (ns > nc && ns >= nt) return ';';
  if (nt > nc && nt > ns) return '\t';
  return ',';
}

std::string delimiterName(char delimiter) { return delimiter == '\t' ? "tab" : std::string(1, delimiter); }

CsvTokenizer::CsvTokenizer(std::string name, char delimiter, std::size_t max_line)
    : name_(std::move(name)), max_line_(max_line), delim_(delimiter) {}

void CsvTokenizer::compact() {
  if (begin_ == 0) return;
  std::memmove(buf_.data(), buf_.data() + begin_, end_ - begin_);
  end_ -= begin_;
  scan_ -= begin_;
  last_begin_ = 0;
  begin_ = 0;
}

std::span<char> CsvTokenizer::prepare(std::size_t n) {
  if (buf_.size() - end_ < n) {
    compact();
    if (buf_.size() - end_ < n) buf_.resize(std::max({kInitialBuffer, 2 * buf_.size(), end_ + n}));
  }
  return {buf_.data() + end_, buf_.size() - end_};
}

void CsvTokenizer::commit(std::size_t n) noexcept { end_ += std::min(n, buf_.size() - end_); }

void CsvTokenizer::feed(std::string_view bytes) {
  if (bytes.empty()) return;
  const std::span<char> room = prepare(bytes.size());
  std::memcpy(room.data(), bytes.data(), bytes.size());
  commit(bytes.size());
}

CsvTokenizer::Status CsvTokenizer::nextLine(CsvLine& line) {
  const void* nl = scan_ < end_ ? std::memchr(buf_.data() + scan_, '\n', end_ - scan_) : nullptr;
  const bool terminated = nl != nullptr;
  std::size_t stop = end_;  // end of the line's bytes
  if (terminated) {
    stop = static_cast<std::size_t>(static_cast<const char*>(nl) - buf_.data());
  } else {
    scan_ = end_;
  }
  if (stop - begin_ >= max_line_)  // the same limit whether the line came whole or in pieces
    throw DataError(
        name_, line_no_ + 1, 0, {},
        "line longer than " + std::to_string(max_line_) + " bytes without a newline (binary data?)");
  if (!terminated) {
    if (!eof_) return Status::NeedInput;
    if (begin_ == end_) return Status::End;
  }
  std::string_view text(buf_.data() + begin_, stop - begin_);
  last_begin_ = begin_;
  begin_ = scan_ = terminated ? stop + 1 : end_;
  ++line_no_;
  if (!text.empty() && text.back() == '\r') text.remove_suffix(1);
  if (line_no_ == 1 && text.substr(0, kBom.size()) == kBom) text.remove_prefix(kBom.size());
  line = CsvLine{text, line_no_, terminated};
  return Status::Line;
}

CsvTokenizer::Status CsvTokenizer::nextRow(CsvLine& line, std::vector<std::string_view>& fields) {
  for (;;) {
    const Status s = nextLine(line);
    if (s != Status::Line) return s;
    if (isBlankOrComment(line.text)) continue;
    if (delim_ == '\0') delim_ = detectDelimiter(line.text);
    split(line.text, fields);
    return Status::Line;
  }
}

void CsvTokenizer::readFrom(std::istream& in, std::size_t chunk) {
  const std::span<char> room = prepare(chunk);
  in.read(room.data(), static_cast<std::streamsize>(chunk));
  if (in.bad()) throw IoError(name_, "read error");
  const auto got = static_cast<std::size_t>(in.gcount());
  if (got == 0) {
    finish();
  } else {
    commit(got);
  }
}

CsvTokenizer::Status CsvTokenizer::nextLine(std::istream& in, CsvLine& line) {
  for (;;) {
    const Status s = nextLine(line);
    if (s != Status::NeedInput) return s;
    readFrom(in);
  }
}

CsvTokenizer::Status CsvTokenizer::nextRow(std::istream& in, CsvLine& line,
                                           std::vector<std::string_view>& fields) {
  for (;;) {
    const Status s = nextRow(line, fields);
    if (s != Status::NeedInput) return s;
    readFrom(in);
  }
}

void CsvTokenizer::unread() noexcept {
  if (line_no_ == 0) return;
  begin_ = scan_ = last_begin_;
  --line_no_;
}

std::size_t CsvTokenizer::split(std::string_view text, std::vector<std::string_view>& fields) const {
  fields.clear();
  if (text.empty()) {
    fields.emplace_back();
    return 1;
  }
  const char* p = text.data();
  const char* const e = p + text.size();
  const char d = delim_ == '\0' ? ',' : delim_;
  for (;;) {
    const auto* q = static_cast<const char*>(std::memchr(p, d, static_cast<std::size_t>(e - p)));
    if (q == nullptr) {
      fields.emplace_back(p, static_cast<std::size_t>(e - p));
      return fields.size();
    }
    fields.emplace_back(p, static_cast<std::size_t>(q - p));
    p = q + 1;
  }
}

}  // namespace orient
