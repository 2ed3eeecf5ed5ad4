// orient — the layouts of the public classes as the library was compiled, and as the including
// translation unit sees them, so that a consumer can check at run time that both agree (they do
// whenever orient/export.hpp's rule holds: EIGEN_MAX_STATIC_ALIGN_BYTES=16 on both sides, which
// the CMake target orient::orient sets for its consumers).
#pragma once

#include <cstddef>

#include "orient/ekf21.hpp"
#include "orient/export.hpp"
#include "orient/madgwick.hpp"
#include "orient/mahony.hpp"

namespace orient {

/// sizeof and alignof of the public classes whose members are fixed-size Eigen objects.
struct ORIENT_API AbiLayout {
  std::size_t size_ekf21d = 0, align_ekf21d = 0;
  std::size_t size_ekf21f = 0, align_ekf21f = 0;
  std::size_t size_state_d = 0, align_state_d = 0;  ///< Ekf21State<double>
  std::size_t size_state_f = 0, align_state_f = 0;  ///< Ekf21State<float>
  std::size_t size_madgwick_d = 0, align_madgwick_d = 0;
  std::size_t size_madgwick_f = 0, align_madgwick_f = 0;
  std::size_t size_mahony_d = 0, align_mahony_d = 0;
  std::size_t size_mahony_f = 0, align_mahony_f = 0;
  std::size_t size_quat_d = 0, align_quat_d = 0;  ///< Quat<double>
  std::size_t eigen_static_align = 0;             ///< EIGEN_MAX_STATIC_ALIGN_BYTES

  friend bool operator==(const AbiLayout&, const AbiLayout&) = default;
};

/// The layouts as seen by whoever compiles this inline function (the caller's flags).
inline AbiLayout abiLayoutHere() noexcept {
  AbiLayout l;
  l.size_ekf21d = sizeof(Ekf21<double>), l.align_ekf21d = alignof(Ekf21<double>);
  l.size_ekf21f = sizeof(Ekf21<float>), l.align_ekf21f = alignof(Ekf21<float>);
  l.size_state_d = sizeof(Ekf21State<double>), l.align_state_d = alignof(Ekf21State<double>);
  l.size_state_f = sizeof(Ekf21State<float>), l.align_state_f = alignof(Ekf21State<float>);
  l.size_madgwick_d = sizeof(Madgwick<double>), l.align_madgwick_d = alignof(Madgwick<double>);
  l.size_madgwick_f = sizeof(Madgwick<float>), l.align_madgwick_f = alignof(Madgwick<float>);
  l.size_mahony_d = sizeof(Mahony<double>), l.align_mahony_d = alignof(Mahony<double>);
  l.size_mahony_f = sizeof(Mahony<float>), l.align_mahony_f = alignof(Mahony<float>);
  l.size_quat_d = sizeof(Quat<double>), l.align_quat_d = alignof(Quat<double>);
  l.eigen_static_align = EIGEN_MAX_STATIC_ALIGN_BYTES;
  return l;
}

/// The layouts liborient was compiled with.
[[nodiscard]] ORIENT_API AbiLayout abiLayoutOfLibrary() noexcept;

}  // namespace orient
