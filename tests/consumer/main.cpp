// Runs the installed library's filter on a level, still sensor and checks it reads roll = pitch = 0
// (and that the generated version header is installed).
#include <cmath>
#include <cstdio>
#include <orient/ekf21.hpp>
#include <orient/version.hpp>

int main() {
  orient::Ekf21d ekf;
  const Eigen::Vector3d gyr(0, 0, 0), acc(0, 0, 9.81), mag(0, 20, -40);
  for (int i = 0; i < 500; ++i) ekf.update(gyr, acc, mag, i == 0 ? 0.0 : 0.01);
  const Eigen::Vector3d rpy = ekf.eulerRad();
  std::printf("orient %s: ", orient::kVersion);
  std::printf("roll %.6f pitch %.6f yaw %.6f rad\n", rpy(0), rpy(1), rpy(2));
  return rpy.norm() < 1e-3 ? 0 : 1;
}
