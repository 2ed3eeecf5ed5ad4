// orient — helpers shared by the Madgwick and Mahony implementations and the TRIAD
// initialisation (internal: not installed).
#pragma once

#include "orient/init.hpp"
#include "orient/rotation.hpp"

namespace orient::detail {

/// A measurement vector that can be normalised: finite and not zero.
template <typename T>
[[nodiscard]] bool usable(const Vec3<T>& x) {
  return x.allFinite() && x.squaredNorm() > T(0);
}

/// First-sample initialisation of a baseline filter: while `*initialised` is false, a sample whose
/// accelerometer is usable sets `*q` by TRIAD (accMagQuat(); `mag_body` zero for 6D) and marks the
/// filter initialised. Returns true when this sample did so: it then defines the orientation at its
/// own time instant and takes no filter step.
template <typename T>
[[nodiscard]] bool initialiseByTriad(const Vec3<T>& acc_body, const Vec3<T>& mag_body, Quat<T>* q,
                                     bool* initialised) {
  if (*initialised) return false;
  const auto q0 = accMagQuat(acc_body, mag_body);
  if (!q0) return false;
  *q = *q0;
  *initialised = true;
  return true;
}

}  // namespace orient::detail
