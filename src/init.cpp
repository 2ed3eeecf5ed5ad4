// orient — TRIAD orientation from one accelerometer + magnetometer sample (see init.hpp).
#include "orient/init.hpp"

#include "baseline_detail.hpp"

namespace orient {

using detail::usable;

template <typename T>
std::optional<Quat<T>> accMagQuat(const Vec3<T>& acc_body, const Vec3<T>& mag_body) {
  if (!usable(acc_body)) return std::nullopt;
  const Vec3<T> up = acc_body.normalized();
  if (usable(mag_body)) {
    const Vec3<T> east_raw = mag_body.cross(up);
    const T en = east_raw.norm();
    // Require the field to be at least ~0.06° away from the vertical; otherwise heading is undefined.
    if (en > T(1e-3) * mag_body.norm()) {
      const Vec3<T> east = east_raw / en;
      const Vec3<T> north = up.cross(east);
      Mat3<T> R;  // sensor-to-earth: rows are the earth axes expressed in the sensor frame
      R.row(0) = east.transpose();
      R.row(1) = north.transpose();
      R.row(2) = up.transpose();
      return Quat<T>(R).normalized();
    }
  }
  // Tilt only: the shortest rotation taking the measured "up" onto +z_earth,
  // q ∝ (1 + up·e_z, up × e_z); upside down (up ≈ −e_z) it is a half turn about x.
  const T c = T(1) + up.z();
  if (c < T(1e-6)) return Quat<T>(T(0), T(1), T(0), T(0));
  return Quat<T>(c, up.y(), -up.x(), T(0)).normalized();
}

template std::optional<Quat<float>> accMagQuat<float>(const Vec3<float>&, const Vec3<float>&);
template std::optional<Quat<double>> accMagQuat<double>(const Vec3<double>&, const Vec3<double>&);

}  // namespace orient
