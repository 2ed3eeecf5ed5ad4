// Long-run test (CTest label `long`, not in the default run): ORIENT_LONG_SAMPLES samples
// (default 1e8, about 12 days at 100 Hz) of a streaming simulated recording through Ekf21, checking
// that the covariance stays bounded and finite, the quaternion unit, the error small and the
// memory flat. Run with: ctest --test-dir build -L long --output-on-failure
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>

#include "orient/ekf21.hpp"

using namespace orient;
using Vec3d = Vec3<double>;
using Quatd = Quat<double>;

namespace {

long residentKb() {
  std::ifstream f("/proc/self/statm");
  long pages = 0, resident = 0;
  f >> pages >> resident;
  return resident * 4;
}

}  // namespace

TEST(Ekf21Long, HundredMillionSamples) {
  const char* env = std::getenv("ORIENT_LONG_SAMPLES");
  const std::uint64_t n = env ? std::strtoull(env, nullptr, 10) : 100000000ull;
  const double dt = 0.01, g = 9.81;
  const Vec3d m_n(0, 20, -40);
  const Vec3d bias_true(0.004, -0.003, 0.005);
  std::mt19937_64 rng(42);
  std::normal_distribution<double> N;
  Ekf21d f;
  Quatd q = Quatd::Identity();
  double var_at_60 = 0, max_var = 0, max_err = 0, sum_err2 = 0, max_unit_dev = 0;
  std::uint64_t counted = 0;
  long rss_early = 0;
  for (std::uint64_t i = 0; i < n; ++i) {
    const double t = double(i) * dt;
    // Slow, endless motion: moving phases of 20 s separated by 10 s rests.
    const double phase = std::fmod(t, 30.0);
    Vec3d w = Vec3d::Zero();
    if (phase > 10.0) {
      w = 0.5 * Vec3d(std::sin(0.31 * t), std::cos(0.17 * t), 0.6 * std::sin(0.23 * t + 1.0));
    }
    if (i > 0) q = (q * expQuat<double>(w * dt)).normalized();
    const Mat3<double> R = q.toRotationMatrix();
    const Vec3d gyr = w + bias_true + 0.02 * Vec3d(N(rng), N(rng), N(rng));
    const Vec3d acc = R.transpose() * Vec3d(0, 0, g) + 0.1 * Vec3d(N(rng), N(rng), N(rng));
    const Vec3d mag = R.transpose() * m_n + 0.3 * Vec3d(N(rng), N(rng), N(rng));
    f.update(gyr, acc, mag, i == 0 ? 0.0 : dt);
    if ((i & 1023) == 0) {
      const auto& P = f.covariance();
      ASSERT_TRUE(P.allFinite()) << "sample " << i;
      if (t <= 60)
        var_at_60 = P.diagonal().maxCoeff();
      else
        max_var = std::max(max_var, P.diagonal().maxCoeff());
      max_unit_dev = std::max(max_unit_dev, std::abs(f.getState().q_earth_body.norm() - 1.0));
      if (t > 60) {
        const double e = angleBetween(f.quaternion(), q);
        max_err = std::max(max_err, e);
        sum_err2 += e * e;
        ++counted;
      }
    }
    if (i == n / 10) rss_early = residentKb();
  }
  const long rss_end = residentKb();
  const double rmse_deg = rad2deg(std::sqrt(sum_err2 / double(std::max<std::uint64_t>(counted, 1))));
  std::printf(
      "%llu samples: RMSE %.3f deg, max error %.3f deg, max P diagonal %.3g (%.3g at 60 s), max | |q|-1 | "
      "%.2e, "
      "RSS %ld kB at 10 %%, %ld kB at the end\n",
      static_cast<unsigned long long>(n), rmse_deg, rad2deg(max_err), max_var, var_at_60, max_unit_dev,
      rss_early, rss_end);
  EXPECT_LT(rmse_deg, 1.0);
  EXPECT_LT(rad2deg(max_err), 5.0);
  // no covariance blow-up: after the first minute no variance exceeds twice the largest at 60 s
  // (the variances breathe between rest and motion, they do not grow)
  EXPECT_LE(max_var, var_at_60 * 2.0);
  EXPECT_LT(max_unit_dev, 1e-12);
  EXPECT_LE(rss_end, rss_early + 1024);  // memory flat to within 1 MB
}
