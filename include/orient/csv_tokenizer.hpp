// orient — the delimited-text tokenizer under every CSV reader of orient (IMU files, standard input,
// separate sensor files, long-format files, orientation files): input given in chunks of any size
// (feed(), or prepare() + commit() to read into it directly, then finish()), cut into lines and the
// lines into fields.
//
// Lines end at "\n" or "\r\n"; a last line without a newline is a line too (CsvLine::terminated
// false). Lines are numbered from 1; a UTF-8 byte-order mark at the start of line 1 is dropped.
// A line is blank or a comment when its first character other than space and tab is '#' or there is
// none (isBlankOrComment()). Fields are split at one delimiter byte, given or detected from the
// first data line (detectDelimiter()); there is no quoting beyond trimField()'s: a field may be
// enclosed in one pair of double quotes, but a delimiter inside quotes still splits.
// A line is handed out as soon as its newline has arrived, so a live stream's lines come out as
// they arrive; memory is bounded by the longest line (the input pending after the last newline).
#pragma once

#include <cstddef>
#include <iosfwd>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "orient/export.hpp"

namespace orient {

/// Delimiter of a header line: ';' when it occurs more often than ',' and at least as often as tab,
/// tab when it occurs more often than both others, else ','.
[[nodiscard]] ORIENT_API char detectDelimiter(std::string_view line) noexcept;

/// "tab" for '\t', else the delimiter itself (for messages).
[[nodiscard]] ORIENT_API std::string delimiterName(char delimiter);

/// True when `line` holds no data: only spaces and tabs, or '#' as first other character.
[[nodiscard]] inline bool isBlankOrComment(std::string_view line) noexcept {
  for (const char c : line) {
    if (c == ' ' || c == '\t') continue;
    return c == '#';
  }
  return true;
}

/// A field without surrounding spaces (and tabs, unless tab is the delimiter) and without one pair
/// of enclosing double quotes.
[[nodiscard]] inline std::string_view trimField(std::string_view f, char delimiter) noexcept {
  const auto space = [delimiter](char c) { return c == ' ' || (c == '\t' && delimiter != '\t'); };
  while (!f.empty() && space(f.front())) f.remove_prefix(1);
  while (!f.empty() && space(f.back())) f.remove_suffix(1);
  if (f.size() >= 2 && f.front() == '"' && f.back() == '"') f = f.substr(1, f.size() - 2);
  return f;
}

/// One line of input, as handed out by CsvTokenizer. `text` stays valid until the next feed(),
/// prepare() or finish().
struct ORIENT_API CsvLine {
  std::string_view text;   ///< the line without "\n" / "\r\n" (and without a BOM on line 1)
  std::size_t number = 0;  ///< 1-based line number in the input
  bool terminated = true;  ///< false for a last line without a newline
};

/// Incremental tokenizer of delimited text (see the file comment). Not thread-safe.
class ORIENT_API CsvTokenizer {
 public:
  /// Longest line accepted by default (a longer one without a newline is binary data).
  static constexpr std::size_t kDefaultMaxLine = 16 * 1024 * 1024;

  /// What nextLine() / nextRow() found.
  enum class Status {
    Line,       ///< a line (row) was returned
    NeedInput,  ///< no complete line in what was fed: feed() more, or finish()
    End,        ///< finish() was called and every line has been returned
  };

  /// @param name display name of the input in error messages. @param delimiter '\0' = detect it
  /// from the first line nextRow() returns. @param max_line longest line accepted [bytes].
  explicit CsvTokenizer(std::string name = "<stream>", char delimiter = '\0',
                        std::size_t max_line = kDefaultMaxLine);

  /// Append input bytes (any size, cut anywhere, even inside a "\r\n").
  void feed(std::string_view bytes);
  /// Room for at least `n` more input bytes at the end of the pending input: write into it, then
  /// commit() how many were written (zero-copy alternative to feed()).
  [[nodiscard]] std::span<char> prepare(std::size_t n);
  /// Count `n` bytes written into the span of the last prepare() as input.
  void commit(std::size_t n) noexcept;
  /// No more input: the bytes after the last newline become the last line.
  void finish() noexcept { eof_ = true; }
  [[nodiscard]] bool finished() const noexcept { return eof_; }

  /// The next line, blank and comment lines included. Throws DataError (file, line) when the input
  /// pending after the last newline exceeds the longest line accepted.
  [[nodiscard]] Status nextLine(CsvLine& line);
  /// The next line that is not blank or a comment, split into `fields` (not trimmed; see split()).
  /// Detects the delimiter from this line when none is set.
  [[nodiscard]] Status nextRow(CsvLine& line, std::vector<std::string_view>& fields);
  /// Hand the line last returned out again at the next nextLine() / nextRow() (a headerless file's
  /// first line is data); lineNumber() goes back by one. Only before the next feed() / prepare().
  void unread() noexcept;

  /// Read one chunk (up to `chunk` bytes) of `in` into the input, or finish() at its end. Throws
  /// IoError (naming the input) when the stream fails.
  void readFrom(std::istream& in, std::size_t chunk = 64 * 1024);
  /// nextLine(), reading chunks of `in` as needed: Line or End.
  [[nodiscard]] Status nextLine(std::istream& in, CsvLine& line);
  /// nextRow(), reading chunks of `in` as needed: Line or End.
  [[nodiscard]] Status nextRow(std::istream& in, CsvLine& line, std::vector<std::string_view>& fields);

  /// Split `text` at the delimiter into `fields` (cleared first; views into `text`); returns the
  /// number of fields (the number of delimiters + 1).
  std::size_t split(std::string_view text, std::vector<std::string_view>& fields) const;

  void setDelimiter(char delimiter) noexcept { delim_ = delimiter; }
  /// The delimiter in use; '\0' while it is still to be detected.
  [[nodiscard]] char delimiter() const noexcept { return delim_; }
  /// Number of the line last returned (0 before the first).
  [[nodiscard]] std::size_t lineNumber() const noexcept { return line_no_; }
  [[nodiscard]] const std::string& name() const noexcept { return name_; }

 private:
  void compact();

  std::string name_;
  std::vector<char> buf_;
  std::size_t begin_ = 0;       // first byte of the pending input
  std::size_t end_ = 0;         // end of the input fed
  std::size_t scan_ = 0;        // bytes before this one hold no newline (from begin_)
  std::size_t last_begin_ = 0;  // start of the line last returned (unread())
  std::size_t line_no_ = 0;
  std::size_t max_line_;
  char delim_;
  bool eof_ = false;
};

}  // namespace orient
