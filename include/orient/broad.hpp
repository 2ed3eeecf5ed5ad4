// orient — the BROAD trial reader: one trial of the BROAD dataset (HDF5 layout imu_gyr, imu_acc,
// imu_mag, opt_quat, movement, sampling_rate) read into memory, in SI units and the sensor frame.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "orient/errors.hpp"
#include "orient/export.hpp"
#include "orient/rotation.hpp"
#include "orient/sample.hpp"

namespace orient {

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
/// t = i / sampling_rate and has_mag = true. Same errors and the same child process as readBroad;
/// read block by block through a BroadImuStream (no whole copy of the arrays besides the samples).
[[nodiscard]] ORIENT_API std::vector<ImuSample> readBroadImu(const std::string& path);

/// imu_gyr / imu_acc / imu_mag of a BROAD file read block by block, as readBroadImu() returns them
/// (t = i / sampling_rate, has_mag = true), in memory bounded by one block whatever the recording's
/// length. The HDF5 library runs in the same reader process as for readBroad() (a crash there is a
/// DataError naming the file); each read() is one request to it, so streams in several threads
/// take turns block by block.
class ORIENT_API BroadImuStream {
 public:
  /// Opens and checks the file: the same errors as readBroadImu() (IoError, DataError naming the
  /// file and the dataset), except that a failing read of the data comes from read().
  explicit BroadImuStream(const std::string& path);
  ~BroadImuStream();
  BroadImuStream(const BroadImuStream&) = delete;
  BroadImuStream& operator=(const BroadImuStream&) = delete;
  /// Number of samples N of the file.
  [[nodiscard]] std::size_t size() const noexcept;
  /// [Hz]
  [[nodiscard]] double samplingRate() const noexcept;
  /// Samples returned so far.
  [[nodiscard]] std::size_t position() const noexcept;
  /// The next samples, at most out.size() (and at most 65,536 per call); returns how many, 0 at the
  /// end. Throws DataError naming the file (a corrupt block, the reader process crashing).
  std::size_t read(std::span<ImuSample> out);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace orient
