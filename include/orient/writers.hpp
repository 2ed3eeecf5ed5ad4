// orient — the estimate writers: rows of doubles under fixed column names written as CSV, JSON lines
// or HDF5 datasets, with exact (round-trip) or fixed-precision number formatting.
#pragma once

#include <cstddef>
#include <iosfwd>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "orient/errors.hpp"
#include "orient/export.hpp"

namespace orient {

/// Options of the row writers.
struct ORIENT_API WriteOptions {
  /// < 0: shortest representation that round-trips exactly (std::to_chars); >= 0: fixed notation with
  /// this many digits after the decimal point.
  int precision = -1;
  /// Per column (same index as the columns): a value > 0 writes that column with this many significant
  /// digits, in the shorter of fixed and scientific notation without trailing zeros (printf's %.Ng,
  /// through std::to_chars); 0, or a column beyond the vector's end, follows `precision`.
  std::vector<int> significant_digits;
  char delimiter = ',';         ///< CSV only
  bool write_header = true;     ///< CSV only: write the column-name line at construction
  bool flush_each_row = false;  ///< flush the stream after every row (live streaming)
};

/// Generic writer of rows of doubles under fixed column names (the caller chooses the columns).
/// Output errors (e.g. a closed pipe) throw IoError.
class ORIENT_API RowWriter {
 public:
  virtual ~RowWriter() = default;
  /// Write one row; values.size() must equal columns().size() (else UsageError).
  virtual void writeRow(std::span<const double> values) = 0;
  /// Flush the underlying stream.
  void flush();
  [[nodiscard]] const std::vector<std::string>& columns() const noexcept { return columns_; }
  /// Rows written so far.
  [[nodiscard]] std::size_t rows() const noexcept { return rows_; }

 protected:
  RowWriter(std::ostream& out, std::vector<std::string> columns, WriteOptions opts, std::string name);
  void checkRow(std::span<const double> values) const;
  void emit();  ///< write buf_ to the stream, count the row, flush if requested, check the stream
  void emit(const char* data, std::size_t size);  ///< the same for data[0..size)
  /// Room a number needs at putNumber()'s `p`.
  static constexpr std::size_t kNumberRoom = 512;
  /// Writes v as column `column` is written at p (room for kNumberRoom bytes; nothing before p is
  /// touched) and returns the end.
  char* putNumber(double v, std::size_t column, char* p) const;
  void appendNumber(double v, std::size_t column);  ///< putNumber() onto buf_

  std::ostream& out_;
  std::vector<std::string> columns_;
  WriteOptions opts_;
  std::string name_;
  std::string buf_;
  std::vector<char> row_;  ///< CSV: the row written in place
  std::size_t rows_ = 0;
};

/// CSV: header line of column names, then one line per row; NaN / ±inf are written "nan", "inf",
/// "-inf" (readable back by CsvImuReader).
class ORIENT_API CsvEstimateWriter : public RowWriter {
 public:
  /// @param name display name of the output for error messages.
  CsvEstimateWriter(std::ostream& out, std::vector<std::string> columns, WriteOptions opts = {},
                    std::string name = "<output>");
  void writeRow(std::span<const double> values) override;
};

/// JSON lines: one object per row, {"col":value,...}; non-finite values are written as null.
class ORIENT_API JsonLinesWriter : public RowWriter {
 public:
  JsonLinesWriter(std::ostream& out, std::vector<std::string> columns, WriteOptions opts = {},
                  std::string name = "<output>");
  void writeRow(std::span<const double> values) override;

 private:
  std::vector<std::string> keys_;  // pre-escaped "\"name\":" prefixes
};

/// One dataset of an Hdf5EstimateWriter: `columns.size()` consecutive values of each row.
struct ORIENT_API Hdf5Dataset {
  std::string name;                  ///< dataset name at the file's root (e.g. "quat")
  std::vector<std::string> columns;  ///< column names; stored as the attribute "columns" (comma-separated)
  std::string unit;                  ///< stored as the attribute "unit" (e.g. "rad/s", "1" for none)
  bool integer = false;              ///< stored as uint32 (values are rounded; e.g. flag bits)
};

/// HDF5 output: one dataset per quantity, N×width (width 1: a 1-D dataset of N), float64 (uint32 for
/// integer datasets), chunked and extended as rows arrive; string attributes "unit" and "columns" on
/// every dataset and `file_attributes` on the root group. Memory is bounded by one chunk per dataset.
/// The HDF5 library is used under one process-wide lock, so writers in several threads are safe.
/// Errors throw IoError naming the file.
class ORIENT_API Hdf5EstimateWriter {
 public:
  /// Create (truncate) `path`. @param name display name for messages (defaults to path).
  Hdf5EstimateWriter(const std::string& path, std::vector<Hdf5Dataset> datasets,
                     std::vector<std::pair<std::string, std::string>> file_attributes = {},
                     std::string name = {});
  /// Closes the file if close() was not called (errors are then ignored).
  ~Hdf5EstimateWriter();
  Hdf5EstimateWriter(const Hdf5EstimateWriter&) = delete;
  Hdf5EstimateWriter& operator=(const Hdf5EstimateWriter&) = delete;
  /// One row: the datasets' columns concatenated in order (else UsageError).
  void writeRow(std::span<const double> values);
  /// Write what is buffered and close the file. Throws IoError.
  void close();
  /// Rows written so far.
  [[nodiscard]] std::size_t rows() const noexcept;
  /// Total number of columns of a row.
  [[nodiscard]] std::size_t width() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Output formats of makeRowWriter.
enum class OutputFormat { Csv, JsonLines };
/// Parse "csv" | "jsonl" (also "json-lines", "ndjson"). Throws UsageError.
[[nodiscard]] ORIENT_API OutputFormat parseOutputFormat(std::string_view s);
/// Create the writer for a format.
[[nodiscard]] ORIENT_API std::unique_ptr<RowWriter> makeRowWriter(OutputFormat format, std::ostream& out,
                                                                  std::vector<std::string> columns,
                                                                  WriteOptions opts = {},
                                                                  std::string name = "<output>");

}  // namespace orient
