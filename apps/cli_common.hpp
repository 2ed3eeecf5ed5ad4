// orient CLI — shared option handling for the subcommands: filter selection and parameters, IMU input
// (CSV file, CSV on stdin, BROAD HDF5), the estimate output (CSV / JSON lines to a file written
// atomically, or to stdout), and messages.
//
// A subcommand lives in its own apps/cmd_xxx.cpp with a `void registerXxx(CLI::App& app)` that adds
// the subcommand and its callback; orient_main.cpp calls it. Callbacks report problems by throwing
// orient::Error subclasses (UsageError → exit 2, DataError → 3, IoError → 4); main() prints
// "orient: error: <what()>" and exits with Error::exit_code().
#pragma once

#include <CLI/CLI.hpp>
#include <array>
#include <chrono>
#include <cstdint>
#include <fstream>
#include <memory>
#include <optional>
#include <ostream>
#include <span>
#include <string>
#include <vector>

#include "orient/calibration.hpp"
#include "orient/ekf21.hpp"
#include "orient/ekf21_smoother.hpp"
#include "orient/evaluate.hpp"
#include "orient/filter.hpp"
#include "orient/io.hpp"
#include "orient/madgwick.hpp"
#include "orient/mahony.hpp"
#include "orient/rotation.hpp"

namespace orient::cli {

// ---- subcommand registration (one per apps/cmd_*.cpp) ---------------------------------------------
void registerRun(CLI::App& app);
void registerSimulate(CLI::App& app);
void registerParams(CLI::App& app);
void registerCalibrate(CLI::App& app);  // cmd_calibrate.cpp
/// Load a calibration JSON for --calibration (cmd_calibrate.cpp): IoError (exit 4) when the file is
/// missing, exit 3 with the library's message when it is not a valid calibration.
Calibration loadCalibrationFile(const std::string& path);

// ---- messages ---------------------------------------------------------------------------------------
/// "orient: warning: MSG" on stderr.
void warn(const std::string& msg);
/// True when stderr is a terminal.
bool stderrIsTty();

// ---- parsing helpers ----------------------------------------------------------------------------------
/// Parse "a,b,c,..." into exactly n finite doubles; throws UsageError naming `what` otherwise.
std::vector<double> parseDoubleList(std::string_view text, std::size_t n, std::string_view what);
/// Parse "w,x,y,z" (normalised; must have a norm within 1 % of 1... any non-zero norm is accepted and
/// normalised). Throws UsageError.
Quat<double> parseQuatWxyz(std::string_view text, std::string_view what);

// ---- remap -------------------------------------------------------------------------------------------
/// Signed axis permutation: v_new[i] = sign[i] · v_old[axis[i]], applied to gyr, acc and mag alike.
struct Remap {
  std::array<int, 3> axis{0, 1, 2};
  std::array<double, 3> sign{1, 1, 1};
  [[nodiscard]] bool identity() const noexcept;
  [[nodiscard]] int determinant() const noexcept;  ///< +1 rotation, -1 reflection
  [[nodiscard]] Vec3<double> apply(const Vec3<double>& v) const noexcept {
    return Vec3<double>(sign[0] * v(axis[0]), sign[1] * v(axis[1]), sign[2] * v(axis[2]));
  }
};
/// Parse "x,-z,y": each output axis is a signed input axis; every axis exactly once. UsageError.
Remap parseRemap(std::string_view spec);

// ---- filter selection -------------------------------------------------------------------------------
using orient::FilterKind;  // one filter-selection type, shared with the library (evaluate.hpp)

/// Options as given on the command line (filled by CLI11).
struct FilterOptions {
  std::string filter = "ekf21";
  std::string preset;  ///< "" = the defaults; else a name of presetNames() (ekf21 only)
  std::string params_file;
  std::vector<std::string> sets;
  std::string frame;  ///< "" = the params' frame (ENU by default)
  std::string q0;     ///< "" = initialise from the data
};
/// Adds --filter, --preset, --params, --set, --frame, --q0.
void addPresetOption(CLI::App& app, FilterOptions& o);
void addFilterOptions(CLI::App& app, FilterOptions& o);

/// Resolved filter configuration.
struct FilterConfig {
  FilterKind kind = FilterKind::Ekf21;
  Ekf21Params ekf21;
  Paper21Params paper21;  ///< the p21_* parameters (ekf21.model == Paper21)
  MadgwickParams madgwick;
  MahonyParams mahony;
  Frame frame = Frame::ENU;
  std::optional<Quat<double>> q0;  ///< sensor-to-earth in `frame`
};
/// Apply --preset, then --params (file), then every --set in order, then --frame. Throws UsageError /
/// IoError.
FilterConfig resolveFilter(const FilterOptions& o);
/// The library's configuration of the same filter (orient/filter.hpp; use_mag and smooth as default).
orient::FilterConfig toLibraryConfig(const FilterConfig& cfg);
/// --smooth: the compact ekf21 only (UsageError otherwise).
void checkSmoothable(const FilterConfig& c);
FilterKind parseFilterKind(std::string_view s);
using orient::filterName;

/// The output columns of `orient run`, in order: t, qw..qz, roll_deg..yaw_deg, rate_x_rad_s..,
/// lin_acc_x_m_s2.., field_x_uT.., bias_gyr_x_rad_s.., bias_acc_x_m_s2.., bias_mag_x_uT.., flags; each
/// name ends with its unit. legacy: the former short names (wx.., lax.., fx.., bgx.., bax.., bmx..).
const std::vector<std::string>& estimateColumns(bool legacy = false);
/// Text for `run --help`: every output column with its unit, and the flag bits.
std::string estimateColumnsHelp();
inline constexpr std::size_t kNumEstimateColumns = 27;

/// The configured filter (AnyFilter) producing the output rows of `orient run`.
class Estimator {
 public:
  /// smooth: the Ekf21 runs inside an Ekf21Smoother that records every sample (compact ekf21 only),
  /// with these options.
  explicit Estimator(const FilterConfig& cfg, bool smooth = false,
                     const Ekf21SmootherOptions& smooth_options = Ekf21SmootherOptions());
  /// The smoother (nullptr unless constructed with smooth).
  [[nodiscard]] Ekf21Smootherd* smoother() { return filter_.smoother(); }
  /// Feed one sample (SI, body frame); dt in s (0 for the first). Returns the row's flags.
  std::uint32_t update(const ImuSample& s, double dt);
  /// A sample skipped without calling the filter: flags = kFlagRejected plus the sticky bits.
  std::uint32_t skip(bool has_mag);
  /// Fill row[1..26] (everything but t) with the current estimate and `flags`.
  void fillRow(std::span<double, kNumEstimateColumns> row, std::uint32_t flags) const;
  /// Summary lines (each "  ...\n"): the final orientation (quaternion, Euler angles in degrees, frame)
  /// and the final bias estimates with their units.
  [[nodiscard]] std::string finalStateSummary() const;
  [[nodiscard]] FilterKind kind() const noexcept { return cfg_.kind; }

 private:
  FilterConfig cfg_;
  AnyFilter filter_;
};

// ---- input -------------------------------------------------------------------------------------------
/// Input options as given on the command line.
struct InputOptions {
  std::string columns;
  std::string gyr_unit = "rad/s", acc_unit = "m/s2", mag_unit = "uT", time_unit = "s";
  double rate_hz = 0;  ///< 0 = use the time column
  std::string delimiter = "auto";
  std::string remap;
  bool no_mag = false;
  bool no_header = false;   ///< --no-header: positional columns (positionalColumnMap)
  std::string on_bad_line;  ///< "skip" | "fail" | "" (= fail for a file, skip for stdin)
  bool strict = false;      ///< --strict: a plausibility warning is an error (exit 3)
};
/// Adds --columns, --gyr-unit, --acc-unit, --mag-unit, --time-unit, --rate, --delimiter, --remap, --no-mag,
/// --no-header, --on-bad-line, --strict.
void addInputOptions(CLI::App& app, InputOptions& o);
/// Convert to the reader's options (throws UsageError).
CsvReadOptions toCsvOptions(const InputOptions& o);

/// A stream of IMU samples (SI units, remapped) from a CSV file, CSV on stdin, or a BROAD HDF5 file.
class SampleSource {
 public:
  virtual ~SampleSource() = default;
  /// Next sample (remap and --no-mag applied); false at the end. Throws DataError / IoError.
  bool next(ImuSample& s);
  /// 1-based line (CSV) or sample number (HDF5) of the sample last returned.
  [[nodiscard]] virtual std::size_t location() const = 0;
  /// "line" or "sample": what location() counts.
  [[nodiscard]] virtual const char* locationKind() const { return "line"; }
  [[nodiscard]] virtual bool hasMag() const = 0;
  /// Fraction of the input consumed (estimate), or < 0 when unknown (stdin).
  [[nodiscard]] virtual double progress() const { return -1.0; }
  /// Input size in bytes (0 when unknown).
  [[nodiscard]] virtual std::uint64_t sizeBytes() const { return 0; }
  /// True for stdin: rows should be written (and flushed) as soon as they are computed.
  [[nodiscard]] virtual bool live() const { return false; }
  /// True for separate sensor files merged by time (openSensorFiles).
  [[nodiscard]] virtual bool merged() const { return false; }
  [[nodiscard]] const std::string& name() const { return name_; }
  /// "FILE:LINE" / "FILE: sample N" for messages about the last sample.
  [[nodiscard]] std::string where() const;
  /// A DataError at the last sample (exit 3).
  [[nodiscard]] DataError errorHere(const std::string& message) const;
  /// Malformed data lines skipped (--on-bad-line skip), and the first CsvImuReader::kMaxListedBadLines.
  [[nodiscard]] virtual std::size_t badLineCount() const { return 0; }
  [[nodiscard]] virtual std::vector<BadLine> badLines() const { return {}; }
  /// "" when no line was skipped, else "N (line L: reason; ...; and K more)", at most `max_listed` listed.
  [[nodiscard]] std::string badLineSummary(std::size_t max_listed = 10) const;
  /// By default the skipped lines are reported in a warning at the end of the input; a command that
  /// prints badLineSummary() in its own summary turns that off.
  void setReportBadLinesAtEnd(bool on) { report_bad_lines_at_end_ = on; }

 protected:
  virtual bool nextRaw(ImuSample& s) = 0;
  /// Print the plausibility findings as warnings, or throw the first as a DataError with --strict.
  void report(const std::vector<InputWarning>& findings) const;
  std::string name_;
  Remap remap_;
  bool no_mag_ = false;
  bool strict_ = false;
  bool report_bad_lines_at_end_ = true;
  bool ended_ = false;
  std::unique_ptr<InputPlausibility> plausibility_;  ///< null once its findings are reported

  friend std::unique_ptr<SampleSource> openSource(const std::string& path, const InputOptions& o);
  friend std::unique_ptr<SampleSource> openSensorFiles(const std::array<std::string, 3>& paths,
                                                       const InputOptions& o);
};
/// From now on SIGINT / SIGTERM / SIGHUP do not end the process: they set a flag that makes a live
/// source (stdin, a FIFO) report the end of its input, so that a live run ends normally.
void stopLiveInputOnSignal();
/// The signal number caught since stopLiveInputOnSignal() (0 = none).
int liveInputSignal();
/// Open `path` ("-" = CSV on stdin; any other file that is not a regular file, e.g. a FIFO or
/// /dev/fd/N, is read once as a live stream like stdin; HDF5 recognised by extension .h5/.hdf5/.he5 or its
/// signature).
std::unique_ptr<SampleSource> openSource(const std::string& path, const InputOptions& o);
/// Separate CSV files of the gyroscope, accelerometer and (optional, "" = none) magnetometer, each
/// with its own time column and x,y,z (or the sensor's --columns names), merged in time order
/// (mergeSensorStreams): one sample per distinct time stamp, NaN for the sensors without a reading
/// then. Units, --columns t=..., --remap, --no-mag apply; --rate and --no-header do not.
std::unique_ptr<SampleSource> openSensorFiles(const std::array<std::string, 3>& paths, const InputOptions& o);
/// True when the file starts with the HDF5 signature.
bool hasHdf5Signature(const std::string& path);

// ---- output ------------------------------------------------------------------------------------------
struct OutputOptions {
  std::string path;  ///< "" or "-" = stdout
  std::string format = "csv";
  std::size_t every = 1;
};
/// Adds -o/--output, --format, --every.
void addOutputOptions(CLI::App& app, OutputOptions& o);

/// An output file written under a temporary name in the same directory and renamed onto `path` by
/// commit(); destroyed without commit() (an error, a signal), the temporary is removed. "" / "-" is
/// standard output (no temporary).
class OutputTarget {
 public:
  /// @param direct write `path` itself as rows come (live input: `tail -f` sees them, and an
  /// interrupt leaves what was written) instead of a temporary renamed by commit().
  explicit OutputTarget(const std::string& path, bool direct = false);
  ~OutputTarget();
  OutputTarget(const OutputTarget&) = delete;
  OutputTarget& operator=(const OutputTarget&) = delete;
  std::ostream& stream();
  /// Flush, close, rename. Throws IoError.
  void commit();
  [[nodiscard]] const std::string& name() const { return name_; }
  [[nodiscard]] bool isStdout() const { return to_stdout_; }
  /// The file being written (the temporary until commit(); `path` when direct; "" for stdout).
  [[nodiscard]] const std::string& writePath() const { return tmp_; }

 private:
  std::string path_, tmp_, name_;
  bool to_stdout_ = false;
  bool committed_ = false, direct_ = false;
  std::unique_ptr<char[]> buf_;
  std::ofstream file_;
};

/// Writer of `columns` in the chosen format on `target`.
std::unique_ptr<RowWriter> makeWriter(const OutputOptions& o, OutputTarget& target,
                                      std::vector<std::string> columns, bool flush_each_row);

// ---- progress ---------------------------------------------------------------------------------------
/// A progress bar on stderr, shown only when stderr is a terminal, after the run has taken 1 s;
/// redrawn at most 5 times a second.
class Progress {
 public:
  explicit Progress(bool enabled);
  ~Progress();
  /// fraction < 0: unknown (shows the count only).
  void update(double fraction, std::uint64_t samples);
  /// Erase the bar.
  void finish();

 private:
  bool enabled_;
  bool shown_ = false;
  std::chrono::steady_clock::time_point start_, last_;
  std::uint64_t calls_ = 0;
};

}  // namespace orient::cli
