// orient — one IMU sample (SI units, sensor frame) and the merge of separate per-sensor reading
// streams, each with its own time stamps, into one series of samples.
#pragma once

#include <span>
#include <string>
#include <vector>

#include "orient/export.hpp"
#include "orient/rotation.hpp"

namespace orient {

/// One IMU sample, SI units, sensor (body) frame.
struct ORIENT_API ImuSample {
  double t = 0.0;                                ///< time stamp [s]
  Vec3<double> gyr_body = Vec3<double>::Zero();  ///< angular rate [rad/s]
  Vec3<double> acc_body = Vec3<double>::Zero();  ///< specific force [m/s²] (≈ +9.81 z when level)
  Vec3<double> mag_body = Vec3<double>::Zero();  ///< magnetic field [µT]; meaningful iff has_mag
  bool has_mag = false;                          ///< true when the source has magnetometer data
};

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

}  // namespace orient
