// orient — the IMU CSV reader: column mapping (ColumnMap), read options (units, delimiter, header or
// positional columns, bad-line policy), the streaming reader CsvImuReader over the shared tokenizer
// (csv_tokenizer.hpp), and the plausibility checks of the first seconds it feeds.
//
// Everything the reader returns is SI as used inside orient (time s, angular rate rad/s, specific
// force m/s², magnetic field µT), vectors in the sensor (body) frame; the conversion from the units
// in the file is selected by CsvReadOptions and applied once per value.
#pragma once

#include <array>
#include <cstddef>
#include <functional>
#include <iosfwd>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "orient/csv_tokenizer.hpp"
#include "orient/errors.hpp"
#include "orient/export.hpp"
#include "orient/sample.hpp"
#include "orient/units.hpp"

namespace orient {

/// Logical columns of an IMU CSV file, in this fixed order.
enum class ImuColumn : int { T, GyrX, GyrY, GyrZ, AccX, AccY, AccZ, MagX, MagY, MagZ };
inline constexpr std::size_t kNumImuColumns = 10;
/// Logical names as used in column-mapping strings: t, gyr_x, gyr_y, gyr_z, acc_x, ..., mag_z.
[[nodiscard]] ORIENT_API std::string_view logicalColumnName(ImuColumn c) noexcept;

/// Header name expected for each logical column (indexed by ImuColumn).
struct ORIENT_API ColumnMap {
  /// Defaults: t, gx, gy, gz, ax, ay, az, mx, my, mz.
  std::array<std::string, kNumImuColumns> names{"t", "gx", "gy", "gz", "ax", "ay", "az", "mx", "my", "mz"};
  [[nodiscard]] const std::string& operator[](ImuColumn c) const { return names[static_cast<int>(c)]; }
  [[nodiscard]] std::string& operator[](ImuColumn c) { return names[static_cast<int>(c)]; }
};

/// Parse a mapping "gyr_x=GyroX,acc_x=AccX,..." on top of `base` (default names). Keys are logical
/// names (see logicalColumnName); values are header names (trimmed). An empty spec returns `base`.
/// Throws UsageError for an unknown logical name (listing the valid ones), a missing '=', an empty
/// header name or a key given twice.
[[nodiscard]] ORIENT_API ColumnMap parseColumnMap(std::string_view spec, const ColumnMap& base = {});

/// What CsvImuReader does with a malformed data line (CsvReadOptions::on_bad_line).
enum class BadLinePolicy { Fail, Skip };

/// Options of CsvImuReader.
struct ORIENT_API CsvReadOptions {
  ColumnMap columns;                         ///< header names of the logical columns
  GyrUnit gyr_unit = GyrUnit::RadPerSec;     ///< unit of the gyroscope columns
  AccUnit acc_unit = AccUnit::MetrePerSec2;  ///< unit of the accelerometer columns
  MagUnit mag_unit = MagUnit::MicroTesla;    ///< unit of the magnetometer columns
  TimeUnit time_unit = TimeUnit::Sec;        ///< unit of the time column
  /// If set (Hz, > 0): no time column is needed (any is ignored) and sample i (0-based) gets
  /// t = i / rate_hz.
  std::optional<double> rate_hz;
  /// Field delimiter; '\0' = detect from the header line (the most frequent of ',' ';' '\t';
  /// ',' if none occurs).
  char delimiter = '\0';
  /// Match header names case-insensitively when no exact (trimmed) match exists.
  bool case_insensitive_fallback = true;
  /// Require the three magnetometer columns (otherwise they are optional: absent -> 6D data).
  bool require_mag = false;
  /// The gyroscope and accelerometer columns are optional too (a file of one sensor): the time column
  /// and the three columns of at least one sensor are required; a sensor without columns reads as
  /// NaN (absent) on every row.
  bool sensor_columns_optional = false;
  /// The input has no header line: the first line that is not blank or a comment is data, and the
  /// columns are named by their 1-based position "1", "2", ... (so `columns` maps by number).
  /// positionalColumnMap() gives the default positional order.
  bool no_header = false;
  /// A malformed data line (wrong field count, a field that is not a number, non-text bytes, a
  /// truncated last line): Fail throws DataError; Skip leaves it out, counts it and keeps its line
  /// number and reason (CsvImuReader::badLines()). Header problems always throw. Skip still throws
  /// when the first max_leading_bad_lines data lines are all malformed (a wrong format, not noise).
  BadLinePolicy on_bad_line = BadLinePolicy::Fail;
  /// See on_bad_line; 0 = no limit.
  std::size_t max_leading_bad_lines = 20;
};

/// Default mapping for headerless input (CsvReadOptions::no_header): with a time column
/// t=1, gyr_x..gyr_z=2..4, acc_x..acc_z=5..7, mag_x..mag_z=8..10; without one (with_time false,
/// for a sampling rate) gyr=1..3, acc=4..6, mag=7..9.
[[nodiscard]] ORIENT_API ColumnMap positionalColumnMap(bool with_time = true);

/// A data line left out under BadLinePolicy::Skip.
struct ORIENT_API BadLine {
  std::size_t line = 0;  ///< 1-based line number in the input
  std::string reason;    ///< the message the line would have failed with ("column 3 (gy): ...")
};

/// A plausibility finding about an input: the data can be read but probably not as meant (a unit
/// or a column mapping). `check` is a short stable name ("acc-unit", "time-unit", "gyr-unit",
/// "mag-unit", "mag-columns", "duplicate-column", "reflection"); `message` says what was seen and
/// names the likely fix.
struct ORIENT_API InputWarning {
  std::string check;
  std::string message;
};

/// Plausibility checks over the first seconds of samples (SI, after the unit conversion of
/// `opts`): median |acc| against gravity (→ --acc-unit), median time step against IMU rates
/// (→ --time-unit; skipped when time comes from a rate), gyroscope magnitude while the
/// accelerometer is still, and its maximum, against rad/s (→ --gyr-unit), median |mag| against the
/// Earth's field (→ --mag-unit). Feed samples with add() until ready() (2000 samples, or 256
/// samples spanning 3 s), or up to the end of the input, then call findings() once.
class ORIENT_API InputPlausibility {
 public:
  explicit InputPlausibility(const CsvReadOptions& opts);
  void add(const ImuSample& s);
  [[nodiscard]] bool ready() const noexcept;
  [[nodiscard]] std::size_t size() const noexcept { return t_.size(); }
  /// The findings (empty when everything looks plausible or too few samples were seen).
  [[nodiscard]] std::vector<InputWarning> findings() const;

 private:
  CsvReadOptions opts_;
  std::vector<double> t_;
  std::vector<Vec3<double>> gyr_, acc_, mag_;
};

/// Streaming reader of IMU samples from delimited text: one sample per next() call, memory bounded
/// by the longest line (not the file length). Lines and fields come from CsvTokenizer.
///
/// Format: the first line that is neither blank nor a comment ('#' as first non-blank character) is
/// the header; header names are matched to ColumnMap names exactly after trimming whitespace (and
/// optional surrounding double quotes), then case-insensitively as fallback. Columns not mapped are
/// ignored. Magnetometer columns are optional unless require_mag (all three or none). Blank and
/// comment lines are skipped everywhere; "\r\n" line endings are accepted; a UTF-8 BOM is skipped.
/// Values are parsed with std::from_chars; "nan", "inf", "-inf" are accepted and passed through.
/// An empty sensor field reads as NaN: a row whose three fields of one sensor are empty (or nan) has
/// no sample of that sensor (a magnetometer on every 10th row); an empty time field is an error.
/// Any problem throws DataError (exit 3) with display name, 1-based line and column (a malformed
/// data line under BadLinePolicy::Skip is counted instead); I/O failures throw IoError (exit 4).
class ORIENT_API CsvImuReader {
 public:
  /// Read from an existing stream (not owned; must outlive the reader). Reads the header now.
  /// @param display_name name used in error messages (e.g. the file name or "<stdin>").
  explicit CsvImuReader(std::istream& in, std::string display_name = "<stream>", CsvReadOptions opts = {});
  /// Open `path` ("-" = standard input) and read the header. Throws IoError when the file is
  /// missing, a directory or unreadable. @param display_name defaults to path ("<stdin>" for "-").
  explicit CsvImuReader(const std::string& path, CsvReadOptions opts = {}, std::string display_name = {});
  /// Source of input bytes for the reader: fill up to `n` bytes at `dst`, return how many (0 = end
  /// of input). It may return fewer than asked (what a pipe has): the reader hands out every
  /// complete line before it asks again, so a live stream's samples come out as they arrive.
  using ReadFunction = std::function<std::size_t(char* dst, std::size_t n)>;
  /// Read from `read` (see ReadFunction). Reads the header now.
  CsvImuReader(ReadFunction read, std::string display_name, CsvReadOptions opts = {});
  ~CsvImuReader();
  CsvImuReader(CsvImuReader&&) noexcept;
  CsvImuReader& operator=(CsvImuReader&&) noexcept;
  CsvImuReader(const CsvImuReader&) = delete;
  CsvImuReader& operator=(const CsvImuReader&) = delete;

  /// Read the next sample into `out` (SI units). Returns false at end of input (out untouched).
  /// Throws DataError / IoError. Allocates nothing in the steady state.
  bool next(ImuSample& out);

  /// 1-based line number of the line last consumed: the header right after construction, then the
  /// line of the sample last returned by next().
  [[nodiscard]] std::size_t line() const noexcept;
  /// Number of samples returned so far.
  [[nodiscard]] std::size_t samplesRead() const noexcept;
  /// True when the magnetometer columns are present (then every sample has has_mag = true).
  [[nodiscard]] bool hasMag() const noexcept;
  /// Delimiter in use (detected or forced).
  [[nodiscard]] char delimiter() const noexcept;
  /// Header names as found (trimmed).
  [[nodiscard]] const std::vector<std::string>& header() const noexcept;
  /// Display name used in messages.
  [[nodiscard]] const std::string& name() const noexcept;
  /// Number of data lines skipped as malformed (BadLinePolicy::Skip).
  [[nodiscard]] std::size_t badLineCount() const noexcept;
  /// The first kMaxListedBadLines of them, in input order.
  [[nodiscard]] const std::vector<BadLine>& badLines() const noexcept;
  /// Findings about the header and the column mapping (see InputWarning): header names that look
  /// like magnetometer axes while no magnetometer column is mapped ("mag-columns"), one header
  /// column mapped to two logical columns ("duplicate-column"), and a sensor whose three mapped
  /// headers differ only in an axis letter (x/y/z, 1/2/3) given in an odd permutation — a
  /// reflection ("reflection").
  [[nodiscard]] std::vector<InputWarning> headerWarnings() const;

  static constexpr std::size_t kMaxListedBadLines = 20;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace orient
