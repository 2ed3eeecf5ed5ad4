// orient — internal: the in-process BROAD readers behind readBroad() / readBroadImu().
#pragma once

#include <cstddef>
#include <memory>
#include <string>

#include "orient/broad.hpp"

namespace orient::detail {

/// imu_gyr, imu_acc, imu_mag and sampling_rate of a BROAD file in this process, opened (and checked
/// as readBroadInProcess() checks them) once and then read in blocks of rows: what the reader
/// process holds for a BroadImuStream. Not thread-safe (the serial HDF5 build).
class BroadImuBlocks {
 public:
  /// Throws what readBroadInProcess() throws for those datasets of the same file, except a failing
  /// read of the data itself, which read() reports.
  explicit BroadImuBlocks(const std::string& path);
  ~BroadImuBlocks();
  BroadImuBlocks(const BroadImuBlocks&) = delete;
  BroadImuBlocks& operator=(const BroadImuBlocks&) = delete;
  [[nodiscard]] std::size_t size() const noexcept;
  [[nodiscard]] double samplingRate() const noexcept;
  /// Rows [first, first + count) of each dataset, row-major (count × 3 doubles), into gyr, acc, mag.
  /// Throws DataError naming the file.
  void read(std::size_t first, std::size_t count, double* gyr, double* acc, double* mag) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// A reader run by readBroadInChild().
using BroadReader = BroadTrial (*)(const std::string& path);

/// Runs `read(path)` in the reader process (forked at first use; Linux; elsewhere in this process)
/// and returns its trial. Errors the reader throws come back as the same class with the same
/// message (a DataError's line and column are not carried: HDF5 errors have none); a reader that
/// dies by a signal or exits abnormally becomes a DataError naming `path`, and the next call forks
/// a new one. Thread-safe (one request at a time). Exposed for the tests, which pass readers that
/// crash on purpose.
[[nodiscard]] ORIENT_API BroadTrial readBroadInChild(const std::string& path, BroadReader read);

/// Process id of the live reader process, -1 when there is none (for the tests).
[[nodiscard]] ORIENT_API int broadReaderPid();
/// Starts the reader process now if none is alive: a caller that is about to start threads calls it
/// first, so that the fork happens while the process is single-threaded.
ORIENT_API void prepareBroadReader();

}  // namespace orient::detail
