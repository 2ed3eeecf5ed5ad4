// orient CLI — shared pieces of `orient analyze`, `orient report` and `orient sensitivity`
// (defined in cmd_analyze.cpp): reading a whole recording with the run command's input options,
// resolving the Ekf21 parameters, and running the Python report renderer (python -m orient.report).
#pragma once

#include <CLI/CLI.hpp>
#include <string>

#include "cli_common.hpp"
#include "orient/report.hpp"

namespace orient::cli {

void registerAnalyze(CLI::App& app);      // cmd_analyze.cpp
void registerReport(CLI::App& app);       // cmd_report.cpp
void registerSensitivity(CLI::App& app);  // cmd_sensitivity.cpp

/// Input and filter options common to the three analysis commands.
struct RecordingOptions {
  std::string input;        ///< INPUT (CSV, '-' = stdin, or BROAD .hdf5)
  InputOptions in;          ///< --columns, --gyr-unit, ..., --no-mag
  FilterOptions filter;     ///< --params, --set, --frame (the filter is always ekf21)
  std::string calibration;  ///< --calibration CAL.json
};
/// Adds INPUT, the input options, --params, --set, --frame, --calibration. With `with_q0`, also the
/// run command's --q0 (a single start orientation for the analysed run).
void addRecordingOptions(CLI::App& sub, RecordingOptions& o, bool with_q0);
/// Read the whole input (calibration applied) into a Recording. Throws DataError / IoError.
Recording loadRecording(const RecordingOptions& o);
/// The Ekf21 configuration of the options (UsageError if --filter is not ekf21).
FilterConfig resolveEkf21(const RecordingOptions& o);
/// Analysis options from --skip, --band LO,HI, --nfft, --bins. Throws UsageError.
AnalysisOptions toAnalysisOptions(double skip_s, const std::string& band, std::size_t nfft, std::size_t bins);
/// Write `text` to `path` ('-' = stdout), atomically for files. Throws IoError.
void writeTextOutput(const std::string& path, const std::string& text);
/// Run `python3 -m orient.report DIR [extra]`, with PYTHONPATH pointing at the build's python package
/// (<exe_dir>/../python) when it exists, else at the installed package. The interpreter is
/// $ORIENT_PYTHON, else /usr/bin/python3. Throws orient::Error (exit 1) if it fails.
void runPythonReport(const std::string& dir, const std::vector<std::string>& extra = {});

}  // namespace orient::cli
