// orient — orientation from a single accelerometer + magnetometer sample (TRIAD), the
// initialisation of the Madgwick and Mahony filters.
//
// Conventions (see rotation.hpp): q_earth_body is sensor-to-earth, Hamilton [w x y z], earth frame
// ENU (x east, y north, z up); a still, level accelerometer measures about (0, 0, +9.81) m/s².
#pragma once

#include <optional>

#include "orient/export.hpp"
#include "orient/rotation.hpp"

namespace orient {

/// Orientation from a single accelerometer + magnetometer sample (TRIAD), sensor-to-ENU.
///
/// up = acc_body/|acc_body|, east = normalize(mag_body × up), north = up × east; the rows of the
/// sensor-to-earth matrix R are east, north, up expressed in the sensor frame.
/// If the magnetometer sample is zero, non-finite or parallel to `acc_body`, the heading is not
/// observable and the shortest-arc rotation taking `up` to +z_earth is returned (tilt only).
/// @param acc_body specific force in the sensor frame [m/s²] (any positive scale).
/// @param mag_body magnetic field in the sensor frame [µT] (any positive scale).
/// @return q_earth_body, or std::nullopt if `acc_body` is zero or non-finite.
template <typename T>
[[nodiscard]] ORIENT_API std::optional<Quat<T>> accMagQuat(const Vec3<T>& acc_body, const Vec3<T>& mag_body);

extern template std::optional<Quat<float>> accMagQuat<float>(const Vec3<float>&, const Vec3<float>&);
extern template std::optional<Quat<double>> accMagQuat<double>(const Vec3<double>&, const Vec3<double>&);

}  // namespace orient
