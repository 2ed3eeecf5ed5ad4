// libFuzzer target: Ekf21::update fed arbitrary doubles (any bit pattern: NaN, Inf, denormals,
// huge values, any dt) must never crash, and must keep a unit quaternion and a finite covariance.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>

#include "orient/ekf21.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  constexpr std::size_t kRec = 10 * sizeof(double);
  orient::Ekf21d ekf;
  orient::Ekf21f ekf_f;
  for (std::size_t off = 0; off + kRec <= size; off += kRec) {
    double v[10];
    std::memcpy(v, data + off, kRec);
    const Eigen::Vector3d g(v[0], v[1], v[2]), a(v[3], v[4], v[5]), m(v[6], v[7], v[8]);
    const double dt = v[9];
    if ((off / kRec) % 3 == 2) {
      ekf.update(g, a, dt);
    } else {
      ekf.update(g, a, m, dt);
    }
    ekf_f.update(g.cast<float>(), a.cast<float>(), m.cast<float>(), static_cast<float>(dt));
    const auto q = ekf.quaternion();
    if (!q.coeffs().allFinite() || std::abs(q.norm() - 1.0) > 1e-9 || !ekf.covariance().allFinite())
      std::abort();
    if (!ekf_f.quaternion().coeffs().allFinite() || !ekf_f.covariance().allFinite()) std::abort();
  }
  return 0;
}
