// Effect of the magnetometer calibration on the heading of Ekf21: a simulated recording whose
// magnetometer is distorted by a known soft-iron matrix and hard-iron offset is filtered once raw and
// once after calibrateMag() fitted on its first half (and applied to all of it). The heading RMSE over
// the second half (heading error as defined in orient/metrics.hpp) must drop to a small value.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "orient/calibration.hpp"
#include "orient/ekf21.hpp"
#include "orient/metrics.hpp"
#include "orient/simulate.hpp"

namespace {

using orient::Mat3d;
using orient::Vec3d;
using Quatd = orient::Quat<double>;

/// Soft-iron distortion (sensor frame) applied to the simulated field: raw = S · m + o.
Mat3d softIron() {
  Mat3d s;
  s << 1.15, 0.05, 0.05,  //
      0.05, 0.90, 0.05,   //
      0.05, 0.05, 1.05;
  return s;
}
const Vec3d kHardIron(15.0, -10.0, 25.0);  // µT

orient::SimResult recording() {
  orient::SimConfig c;
  c.rate_hz = 100.0;
  // 240 s: the first half (calibration) then sweeps about 90 % of the field directions with this
  // seed (the simulator is deterministic); shorter or rest-free runs cover less for some seeds.
  c.duration = 240.0;
  c.seed = 1;
  c.max_rate_dps = 90.0;  // many orientations
  c.rest_every = 20.0;
  c.rest_duration = 2.0;
  c.gyr_bias = Vec3d(0.2, -0.3, 0.25) * (M_PI / 180.0);
  return orient::simulate(c);
}

/// Runs Ekf21d over the recording with the given magnetometer samples; returns the heading RMSE
/// (degrees) over the samples with index ≥ from.
double headingRmse(const orient::SimResult& sim, const std::vector<Vec3d>& mag_uT, std::size_t from) {
  orient::Ekf21d ekf;
  const double dt = 1.0 / sim.config.rate_hz;
  std::vector<Quatd> q_est, q_ref;
  for (std::size_t k = 0; k < sim.imu.size(); ++k) {
    ekf.update(sim.imu[k].gyr_body, sim.imu[k].acc_body, mag_uT[k], dt);
    if (k >= from) {
      q_est.push_back(ekf.quaternion());
      q_ref.push_back(sim.truth[k].q_earth_body);
    }
  }
  const orient::Rmse r = orient::rmse(orient::computeErrors(q_est, q_ref));
  EXPECT_EQ(r.n, q_est.size());
  return r.heading_deg;
}

TEST(CalibrationEffect, HeadingErrorOfDistortedMagnetometer) {
  const orient::SimResult sim = recording();
  const std::size_t n = sim.imu.size();
  const std::size_t half = n / 2;

  std::vector<Vec3d> mag_raw(n);
  for (std::size_t k = 0; k < n; ++k) mag_raw[k] = softIron() * sim.imu[k].mag_body + kHardIron;

  // Calibrate on the first half only, apply to everything.
  const std::vector<Vec3d> first(mag_raw.begin(), mag_raw.begin() + static_cast<std::ptrdiff_t>(half));
  std::vector<Vec3d> acc_first(half);
  for (std::size_t k = 0; k < half; ++k) acc_first[k] = sim.imu[k].acc_body;
  const orient::MagCalibrationResult fit = orient::calibrateMag(first, &acc_first);
  orient::Calibration cal;
  cal.mag = fit.calibration;
  std::vector<Vec3d> mag_cal = mag_raw;
  cal.applyMagInPlace(mag_cal);

  EXPECT_GE(cal.mag.coverage, 0.8);
  // The fit itself: offset recovered, M·S a multiple of the identity.
  EXPECT_LT((cal.mag.offset_uT - kHardIron).norm(), 0.5);
  const Mat3d ms = cal.mag.matrix * softIron();
  const double scale = ms.trace() / 3.0;
  EXPECT_LT((ms / scale - Mat3d::Identity()).cwiseAbs().maxCoeff(), 0.01);
  ASSERT_TRUE(cal.mag.dip_deg.has_value());
  EXPECT_NEAR(*cal.mag.dip_deg, sim.config.dip_deg, 1.0);

  const double rmse_raw = headingRmse(sim, mag_raw, half);
  const double rmse_cal = headingRmse(sim, mag_cal, half);
  const double rmse_true = headingRmse(
      sim,
      [&] {
        std::vector<Vec3d> m(n);
        for (std::size_t k = 0; k < n; ++k) m[k] = sim.imu[k].mag_body;
        return m;
      }(),
      half);
  std::printf(
      "heading RMSE over the second half: distorted %.2f deg, calibrated %.2f deg, undistorted %.2f deg\n"
      "fit: offset error %.3f uT, coverage %.2f, residual %.3f uT, field %.2f uT, dip %.2f deg\n",
      rmse_raw, rmse_cal, rmse_true, (cal.mag.offset_uT - kHardIron).norm(), cal.mag.coverage,
      cal.mag.residual_rms_uT, cal.mag.field_norm_uT, *cal.mag.dip_deg);

  EXPECT_LT(rmse_cal, 2.0);
  EXPECT_LT(rmse_cal, 0.25 * rmse_raw);
  EXPECT_LT(rmse_cal, rmse_true + 1.0);  // calibrated is about as good as an undistorted sensor
}

}  // namespace
