// orient — evaluation of orientation filters against a reference: run a chosen filter (filter.hpp)
// on a BROAD trial, score it with the BROAD metrics (metrics.hpp), evaluate a
// whole BROAD-layout folder per trial and per group of its trials.json, and compare an orientation
// series against a reference (both read by orientation_io.hpp).
//
// Frames: every quaternion here is sensor-to-earth in ENU, Hamilton [w x y z] at the boundaries.
// Error series and RMSEs are in degrees, time in s.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <iosfwd>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "orient/broad.hpp"
#include "orient/errors.hpp"
#include "orient/export.hpp"
#include "orient/filter.hpp"
#include "orient/metrics.hpp"
#include "orient/orientation_io.hpp"

namespace orient {

/// Run the filter over the trial's IMU samples (dt = 1 / sampling_rate).
/// @return one estimate q_enu_body per sample (N quaternions).
/// @throws DataError if the trial's sampling rate is not positive; UsageError if config.smooth is
/// set for a filter other than the compact Ekf21.
[[nodiscard]] ORIENT_API std::vector<Quat<double>> runFilter(const FilterConfig& config,
                                                             const BroadTrial& trial);

/// Result of scoring one trial.
struct ORIENT_API TrialEvaluation {
  std::string name;                    ///< trial name (file name without ".hdf5")
  Rmse rmse;                           ///< RMSEs over the movement phase [deg]
  double sampling_rate = 0.0;          ///< [Hz]
  double seconds = 0.0;                ///< wall time of the filter run [s]
  ErrorSeries errors;                  ///< per-sample errors [deg]; empty unless EvalOptions::keep_series
  std::vector<std::uint8_t> movement;  ///< the trial's movement mask; empty unless keep_series
};

/// Score the filter on one trial (BROAD metrics over `movement`, NaN reference rows skipped).
[[nodiscard]] ORIENT_API TrialEvaluation evaluateTrial(const FilterConfig& config, const BroadTrial& trial,
                                                       std::string name, bool keep_series = false);

/// One trial read into memory.
struct ORIENT_API LoadedTrial {
  std::string name;  ///< trial name as in trials.json
  BroadTrial data;   ///< its contents
};

/// A BROAD-layout folder read into memory: DIR/trials.json and DIR/<trial>.hdf5 for the trials present.
struct ORIENT_API BroadDataset {
  std::filesystem::path dir;         ///< the folder
  BroadTrials structure;             ///< trials.json
  std::vector<LoadedTrial> trials;   ///< trials whose file exists, in trials.json order (sorted by name)
  std::vector<std::string> missing;  ///< trials listed in trials.json without a file
};

/// Read trials.json and every listed trial whose file exists (serially: the HDF5 reader is not
/// thread-safe). @param only when not empty, read only trials whose name starts with one of these
/// prefixes (e.g. "29" or "29_disturbed").
/// @throws IoError if DIR/trials.json is missing or unreadable; DataError if it is not the BROAD
/// layout; DataError/IoError from readBroad().
[[nodiscard]] ORIENT_API BroadDataset loadBroadDataset(const std::filesystem::path& dir,
                                                       std::span<const std::string> only = {});

/// Options of evaluateDataset().
struct ORIENT_API EvalOptions {
  unsigned threads = 0;      ///< worker threads over trials; 0 = std::thread::hardware_concurrency()
  bool keep_series = false;  ///< keep the per-sample error series of every trial
};

/// Scores of a whole dataset.
struct ORIENT_API DatasetEvaluation {
  std::vector<TrialEvaluation> trials;      ///< per trial, in dataset order
  std::map<std::string, GroupMean> groups;  ///< per group (groupMeans()); groups without trials absent
  std::vector<std::string> group_order;     ///< group names in trials.json order (present ones only)
  std::vector<std::string> missing;         ///< trials listed but not found
  double seconds = 0.0;                     ///< wall time of the filtering [s]
};

/// Run the filter on every trial of the dataset (in parallel over trials) and aggregate.
/// The result does not depend on the number of threads.
[[nodiscard]] ORIENT_API DatasetEvaluation evaluateDataset(const BroadDataset& dataset,
                                                           const FilterConfig& config,
                                                           const EvalOptions& options = {});

/// Read and score the BROAD-layout folder DIR (trials selected as for loadBroadDataset()) with
/// reading and filtering overlapped: one thread reads the trials in order (HDF5 stays on it),
/// options.threads workers score each as soon as it is read, and each trial's data is freed once
/// scored. Same result as evaluateDataset(loadBroadDataset(dir, only), ...); trials empty when
/// DIR has none of the listed trials. @throws as loadBroadDataset() and evaluateTrial().
[[nodiscard]] ORIENT_API DatasetEvaluation evaluateDatasetDir(const std::filesystem::path& dir,
                                                              std::span<const std::string> only,
                                                              const FilterConfig& config,
                                                              const EvalOptions& options = {});

/// Human-readable table: one row per group, then one per trial (total/heading/inclination RMSE, deg).
[[nodiscard]] ORIENT_API std::string formatEvaluationTable(const DatasetEvaluation& eval);
/// JSON document {"filter": ..., "trials": {name: {total_deg, heading_deg, inclination_deg, n}},
/// "groups": {name: {total_deg, heading_deg, inclination_deg, count}}, "missing": [...]}.
[[nodiscard]] ORIENT_API std::string evaluationJson(const DatasetEvaluation& eval,
                                                    std::string_view filter_name);
/// CSV with header `kind,name,total_deg,heading_deg,inclination_deg,count` (kind = group | trial).
ORIENT_API void writeEvaluationCsv(const DatasetEvaluation& eval, std::ostream& out);
/// Error series CSV of one trial, header `t,total_deg,heading_deg,inclination_deg,movement`
/// (t = i / sampling_rate). Needs keep_series. Throws UsageError when the series is empty.
ORIENT_API void writeErrorSeriesCsv(const TrialEvaluation& trial, std::ostream& out);

// ---- comparing orientation files ---------------------------------------------------------------

/// Errors of `estimate` against `reference`, paired by row when both have the same length,
/// otherwise by nearest time stamp (both need `t`; estimate rows outside the reference's time span
/// are NaN). The reference's mask (if any) selects the rows scored by rmse(); the returned mask has
/// one entry per estimate row.
/// @throws DataError when the rows cannot be paired.
[[nodiscard]] ORIENT_API ErrorSeries compareSeries(const OrientationSeries& estimate,
                                                   const OrientationSeries& reference,
                                                   std::vector<std::uint8_t>* mask_out);

}  // namespace orient
