// A downstream program built against the installed library, possibly with other compiler flags than
// the library's (CI builds it twice: default flags, and -march=native). It checks
//  1. the binary interface: the public classes have the same sizeof/alignof here as in liborient;
//  2. a level, still sensor reads roll = pitch = 0;
//  3. on a short simulated recording, the filters stepped from here, with their estimates read
//     through the inline getters compiled here, give the library's own results: Ekf21 (double,
//     float) against updateBatch(), Madgwick and Mahony against runFilter(), which loop inside
//     the library. The updates are the library's code either way, so the results agree to the
//     last bit; the tolerance only allows for the getters' copies.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <orient/abi.hpp>
#include <orient/ekf21.hpp>
#include <orient/evaluate.hpp>
#include <orient/madgwick.hpp>
#include <orient/mahony.hpp>
#include <orient/simulate.hpp>
#include <orient/version.hpp>
#include <vector>

namespace {

int failures = 0;

void check(bool ok, const char* what) {
  std::printf("%s: %s\n", ok ? "ok  " : "FAIL", what);
  if (!ok) ++failures;
}

void printLayout(const char* who, const orient::AbiLayout& l) {
  std::printf(
      "%s: Ekf21d %zu/%zu Ekf21f %zu/%zu state %zu/%zu %zu/%zu Madgwick %zu/%zu %zu/%zu Mahony %zu/%zu "
      "%zu/%zu Quatd %zu/%zu, Eigen static align %zu\n",
      who, l.size_ekf21d, l.align_ekf21d, l.size_ekf21f, l.align_ekf21f, l.size_state_d, l.align_state_d,
      l.size_state_f, l.align_state_f, l.size_madgwick_d, l.align_madgwick_d, l.size_madgwick_f,
      l.align_madgwick_f, l.size_mahony_d, l.align_mahony_d, l.size_mahony_f, l.align_mahony_f, l.size_quat_d,
      l.align_quat_d, l.eigen_static_align);
}

/// Largest |component| difference between two quaternion sequences (sign-aware: q and −q differ).
template <typename Q1, typename Q2>
double maxDiff(const std::vector<Q1>& a, const std::vector<Q2>& b) {
  if (a.size() != b.size()) return INFINITY;
  double m = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    m = std::max(m, (a[i].coeffs().template cast<double>() - b[i].coeffs().template cast<double>())
                        .cwiseAbs()
                        .maxCoeff());
    if (!std::isfinite(m)) return INFINITY;
  }
  return m;
}

}  // namespace

int main() {
  std::printf("orient %s\n", orient::kVersion);
  // 1. layouts
  const orient::AbiLayout here = orient::abiLayoutHere(), lib = orient::abiLayoutOfLibrary();
  printLayout("consumer", here);
  printLayout("library ", lib);
  check(here == lib, "the public classes have the library's sizeof and alignof");

  // 2. level and still
  {
    orient::Ekf21d ekf;
    const Eigen::Vector3d gyr(0, 0, 0), acc(0, 0, 9.81), mag(0, 20, -40);
    for (int i = 0; i < 500; ++i) ekf.update(gyr, acc, mag, i == 0 ? 0.0 : 0.01);
    const Eigen::Vector3d rpy = ekf.eulerRad();
    std::printf("level, still: roll %.6f pitch %.6f yaw %.6f rad\n", rpy(0), rpy(1), rpy(2));
    check(rpy.norm() < 1e-3, "a level, still sensor reads roll = pitch = yaw = 0");
  }

  // 3. a short simulated recording (20 s at 100 Hz of brisk motion), as a BROAD trial in memory
  orient::SimConfig cfg = orient::simScenario("brisk");
  cfg.duration = 20;
  const orient::SimResult sim = orient::simulate(cfg);
  const std::size_t n = sim.imu.size();
  const double dt = 1.0 / cfg.rate_hz;
  orient::BroadTrial trial;
  trial.imu_gyr.resize(static_cast<Eigen::Index>(n), 3);
  trial.imu_acc.resize(static_cast<Eigen::Index>(n), 3);
  trial.imu_mag.resize(static_cast<Eigen::Index>(n), 3);
  std::vector<float> gyr_f(3 * n), acc_f(3 * n), mag_f(3 * n);
  for (std::size_t i = 0; i < n; ++i) {
    const auto r = static_cast<Eigen::Index>(i);
    trial.imu_gyr.row(r) = sim.imu[i].gyr_body.transpose();
    trial.imu_acc.row(r) = sim.imu[i].acc_body.transpose();
    trial.imu_mag.row(r) = sim.imu[i].mag_body.transpose();
    for (int k = 0; k < 3; ++k) {
      gyr_f[3 * i + k] = float(sim.imu[i].gyr_body(k));
      acc_f[3 * i + k] = float(sim.imu[i].acc_body(k));
      mag_f[3 * i + k] = float(sim.imu[i].mag_body(k));
    }
  }
  trial.sampling_rate = cfg.rate_hz;

  // Ekf21d: per-sample from here (quaternion() and the inline gyrBias() getter) vs updateBatch.
  {
    orient::Ekf21d f;
    std::vector<orient::Quat<double>> q(n);
    double bias_diff = 0;
    std::vector<double> qb(4 * n), bg(3 * n);
    orient::Ekf21d g;
    orient::Ekf21BatchInput<double> in;
    in.gyr_body = std::span<const double>(trial.imu_gyr.data(), 3 * n);
    in.acc_body = std::span<const double>(trial.imu_acc.data(), 3 * n);
    in.mag_body = std::span<const double>(trial.imu_mag.data(), 3 * n);
    in.dt = dt;
    orient::Ekf21BatchOutput<double> out;
    out.quat = qb;
    out.bias_gyr = bg;
    g.updateBatch(in, out);
    std::vector<orient::Quat<double>> qlib(n);
    for (std::size_t i = 0; i < n; ++i) {
      f.update(sim.imu[i].gyr_body, sim.imu[i].acc_body, sim.imu[i].mag_body, dt);
      q[i] = f.quaternion();
      qlib[i] = orient::Quat<double>(qb[4 * i], qb[4 * i + 1], qb[4 * i + 2], qb[4 * i + 3]);
      for (int k = 0; k < 3; ++k) bias_diff = std::max(bias_diff, std::abs(f.gyrBias()(k) - bg[3 * i + k]));
    }
    const double d = maxDiff(q, qlib);
    std::printf("Ekf21d: %zu samples, max |q - q_library| = %.3g, max |gyr bias - library's| = %.3g rad/s\n",
                n, d, bias_diff);
    check(d <= 1e-12 && bias_diff <= 1e-12, "Ekf21d from here equals the library's updateBatch");
  }
  // Ekf21f likewise.
  {
    orient::Ekf21f f, g;
    std::vector<float> qb(4 * n);
    orient::Ekf21BatchInput<float> in;
    in.gyr_body = gyr_f;
    in.acc_body = acc_f;
    in.mag_body = mag_f;
    in.dt = float(dt);
    orient::Ekf21BatchOutput<float> out;
    out.quat = qb;
    g.updateBatch(in, out);
    std::vector<orient::Quat<float>> q(n), qlib(n);
    for (std::size_t i = 0; i < n; ++i) {
      f.update(Eigen::Map<const Eigen::Vector3f>(&gyr_f[3 * i]),
               Eigen::Map<const Eigen::Vector3f>(&acc_f[3 * i]),
               Eigen::Map<const Eigen::Vector3f>(&mag_f[3 * i]), float(dt));
      q[i] = f.quaternion();
      qlib[i] = orient::Quat<float>(qb[4 * i], qb[4 * i + 1], qb[4 * i + 2], qb[4 * i + 3]);
    }
    const double d = maxDiff(q, qlib);
    std::printf("Ekf21f: max |q - q_library| = %.3g\n", d);
    check(d <= 1e-6, "Ekf21f from here equals the library's updateBatch");
  }
  // Madgwick and Mahony (double): per-sample from here with the inline quaternion() vs runFilter.
  {
    orient::FilterConfig c;
    c.kind = orient::FilterKind::Madgwick;
    const std::vector<orient::Quat<double>> qlib = orient::runFilter(c, trial);
    orient::Madgwick<double> f(c.madgwick);
    std::vector<orient::Quat<double>> q(n);
    for (std::size_t i = 0; i < n; ++i) {
      f.update(sim.imu[i].gyr_body, sim.imu[i].acc_body, sim.imu[i].mag_body, dt);
      q[i] = f.quaternion();
    }
    const double d = maxDiff(q, qlib);
    std::printf("Madgwick<double>: max |q - q_library| = %.3g\n", d);
    check(d <= 1e-12, "Madgwick from here equals the library's runFilter");
    c.kind = orient::FilterKind::Mahony;
    const std::vector<orient::Quat<double>> qlib2 = orient::runFilter(c, trial);
    orient::Mahony<double> h(c.mahony);
    for (std::size_t i = 0; i < n; ++i) {
      h.update(sim.imu[i].gyr_body, sim.imu[i].acc_body, sim.imu[i].mag_body, dt);
      q[i] = h.quaternion();
    }
    const double d2 = maxDiff(q, qlib2);
    std::printf("Mahony<double>: max |q - q_library| = %.3g\n", d2);
    check(d2 <= 1e-12, "Mahony from here equals the library's runFilter");
  }
  std::printf("%s\n", failures == 0 ? "consumer: all checks passed" : "consumer: CHECKS FAILED");
  return failures == 0 ? 0 : 1;
}
