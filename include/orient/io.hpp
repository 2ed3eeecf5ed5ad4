// orient — input/output layer: a streaming CSV IMU reader, a BROAD (HDF5) trial reader and fast
// CSV / JSON-lines row writers. The errors they throw (with their exit codes) are in errors.hpp.
//
// Units: everything returned by the readers is SI as used inside orient — time in s, angular rate in
// rad/s, specific force in m/s², magnetic field in µT — all vectors in the sensor (body) frame.
// Conversions from the units found in files are selected by CsvReadOptions and applied once per value.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <iosfwd>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "orient/errors.hpp"
#include "orient/export.hpp"
#include "orient/rotation.hpp"

namespace orient {

// ---- samples and units ------------------------------------------------------------------------------

/// One IMU sample, SI units, sensor (body) frame.
struct ORIENT_API ImuSample {
  double t = 0.0;                                ///< time stamp [s]
  Vec3<double> gyr_body = Vec3<double>::Zero();  ///< angular rate [rad/s]
  Vec3<double> acc_body = Vec3<double>::Zero();  ///< specific force [m/s²] (≈ +9.81 z when level)
  Vec3<double> mag_body = Vec3<double>::Zero();  ///< magnetic field [µT]; meaningful iff has_mag
  bool has_mag = false;                          ///< true when the source has magnetometer data
};

/// Angular-rate unit found in a file (MilliDegPerSec: millidegrees per second, "mdps").
enum class GyrUnit { RadPerSec, DegPerSec, MilliDegPerSec };
/// Specific-force unit found in a file; G means standard gravity, 1 g = 9.80665 m/s²; MilliG 1e-3 g.
enum class AccUnit { MetrePerSec2, G, MilliG };
/// Magnetic-field unit found in a file: 1 gauss = 100 µT, 1 mG = 0.1 µT, 1 nT = 0.001 µT.
enum class MagUnit { MicroTesla, NanoTesla, Gauss, MilliGauss };
/// Time-stamp unit found in a file.
enum class TimeUnit { Sec, MilliSec, MicroSec, NanoSec };

/// Parse "rad/s" | "deg/s" (also "dps") | "mdps" (also "mdeg/s"). Throws UsageError listing the
/// accepted names.
[[nodiscard]] ORIENT_API GyrUnit parseGyrUnit(std::string_view s);
/// Parse "m/s2" (also "m/s^2", "m/s²", "mps2") | "g" | "mg" (milli-g). Throws UsageError.
[[nodiscard]] ORIENT_API AccUnit parseAccUnit(std::string_view s);
/// Parse "uT" (also "µT") | "nT" | "gauss" (also "G", "Gs") | "mG" (also "mgauss"). Throws UsageError.
[[nodiscard]] ORIENT_API MagUnit parseMagUnit(std::string_view s);
/// Parse "s" | "ms" | "us" (also "µs") | "ns". Throws UsageError.
[[nodiscard]] ORIENT_API TimeUnit parseTimeUnit(std::string_view s);

/// Factor converting a value in the given unit to rad/s.
[[nodiscard]] ORIENT_API double toSiFactor(GyrUnit u) noexcept;
/// Factor converting a value in the given unit to m/s².
[[nodiscard]] ORIENT_API double toSiFactor(AccUnit u) noexcept;
/// Factor converting a value in the given unit to µT.
[[nodiscard]] ORIENT_API double toSiFactor(MagUnit u) noexcept;
/// Factor converting a value in the given unit to s.
[[nodiscard]] ORIENT_API double toSiFactor(TimeUnit u) noexcept;

// ---- CSV reader ---------------------------------------------------------------------------------------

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
/// by the longest line (not the file length).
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

// ---- separate sensor streams ------------------------------------------------------------------------

/// One reading of one sensor: its time stamp [s] and its three values (SI, sensor frame).
struct ORIENT_API SensorReading {
  double t = 0.0;
  Vec3<double> v = Vec3<double>::Zero();
};

/// Merge the readings of the three sensors, each with its own time stamps, into one time-ordered
/// series of samples: one per distinct time stamp of any sensor; a sensor without a reading at that
/// time is NaN in that sample (absent). has_mag is true when `mag` is not empty. Ekf21 uses the
/// accelerometer and magnetometer readings of a sample without a gyroscope reading at the next
/// sample that has one (sample-and-hold, no interpolation). Each stream must have finite, strictly
/// increasing time stamps; otherwise DataError naming `names[k]` (the stream: gyroscope,
/// accelerometer, magnetometer) and the 1-based reading. `names` may be empty.
[[nodiscard]] ORIENT_API std::vector<ImuSample> mergeSensorStreams(std::span<const SensorReading> gyr,
                                                                   std::span<const SensorReading> acc,
                                                                   std::span<const SensorReading> mag,
                                                                   std::span<const std::string> names = {});

// ---- BROAD (HDF5) ---------------------------------------------------------------------------------------

/// N×3 row-major matrix of doubles (one sample per row).
using MatX3RowMajor = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
/// N×4 row-major matrix of doubles (one quaternion [w x y z] per row).
using MatX4RowMajor = Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>;

/// One BROAD trial (Laidig et al., Data 6(7), 2021, CC BY 4.0). IMU data in the sensor frame.
struct ORIENT_API BroadTrial {
  MatX3RowMajor imu_gyr;  ///< angular rate [rad/s], N×3
  MatX3RowMajor imu_acc;  ///< specific force [m/s²], N×3
  MatX3RowMajor imu_mag;  ///< magnetic field [µT], N×3
  /// Reference orientation q_enu_body, unit quaternion [w x y z], N×4; rows are NaN where the
  /// optical system lost the markers.
  MatX4RowMajor opt_quat;
  MatX3RowMajor opt_pos;               ///< marker position [m], N×3, or 0×3 when absent (see has_opt_pos)
  bool has_opt_pos = false;            ///< whether the file has opt_pos
  std::vector<std::uint8_t> movement;  ///< N flags (0/1): samples that error metrics use
  double sampling_rate = 0.0;          ///< [Hz] (about 285.714)
  std::string info;                    ///< trial description (empty when the attribute is absent)
  /// Number of samples N.
  [[nodiscard]] std::size_t size() const noexcept { return static_cast<std::size_t>(imu_gyr.rows()); }
};

/// Read a whole BROAD trial file. Throws IoError when the file is missing / a directory /
/// unreadable, DataError (with the file name) when it is not HDF5, lacks a required dataset or
/// attribute (imu_gyr, imu_acc, imu_mag, opt_quat, movement, sampling_rate; named in the message), or
/// a dataset has the wrong shape (expected vs found). HDF5's own error printing is silenced.
///
/// On Linux the HDF5 library runs in a reader process forked at the first call and kept while it
/// is used (it exits after 5 s idle or with the caller): libhdf5 1.10 itself crashes (heap
/// over-read, segfault in H5Dopen2) on some corrupt files that fuzzing produced, and there the
/// crash becomes a DataError naming the file ("the HDF5 library crashed reading this file ...")
/// instead of taking the calling program down; the next call forks a new reader. The arrays come
/// back through an anonymous memory file (one copy; docs/performance.md). Calls from several
/// threads are served one at a time.
[[nodiscard]] ORIENT_API BroadTrial readBroad(const std::string& path);

/// readBroad() in the calling process, without the reader process: same results and errors, but a
/// file that crashes libhdf5 crashes the caller, and it is not thread-safe (the HDF5 library is
/// the serial build). For fuzzing (coverage must be seen in-process) and for callers that isolate
/// the read themselves.
[[nodiscard]] ORIENT_API BroadTrial readBroadInProcess(const std::string& path);

/// Read only imu_gyr / imu_acc / imu_mag and sampling_rate of a BROAD file as samples with
/// t = i / sampling_rate and has_mag = true. Same errors and the same child process as readBroad.
[[nodiscard]] ORIENT_API std::vector<ImuSample> readBroadImu(const std::string& path);

// ---- writers --------------------------------------------------------------------------------------------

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
  void appendNumber(double v, std::size_t column);

  std::ostream& out_;
  std::vector<std::string> columns_;
  WriteOptions opts_;
  std::string name_;
  std::string buf_;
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
