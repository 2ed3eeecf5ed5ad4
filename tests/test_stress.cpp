// Stress recordings of the simulator (translation bursts, fast rotation, gyroscope scale errors and
// misalignment, vibration, slow turns, sampling rates, hard and soft iron, still poses): first that
// the simulator produces what it claims, then Ekf21d with its defaults on each, with the figure it
// reaches today as a regression threshold. The figures the filter should reach but does not yet are
// in tests/test_stress_targets.cpp (CTest label "targets", not in the default run).
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include "orient/calibration.hpp"
#include "test_stress_common.hpp"

using namespace stress;

namespace {

SimConfig noiseless(SimConfig c) {
  c.gyr_noise = c.acc_noise = c.mag_noise = 0;
  c.gyr_bias_rw = c.acc_bias_rw = c.mag_bias_rw = 0;
  return c;
}

}  // namespace

// ---- the simulator ------------------------------------------------------------------------------

TEST(StressSim, TranslationBurstsReturnToTheirStart) {
  const SimConfig c = noiseless(scenario("bursts", 1000));
  const SimResult sim = orient::simulate(c);
  const double dt = 1.0 / c.rate_hz;
  ASSERT_EQ(c.translations.size(), 3u);
  for (const auto& tr : c.translations) {
    Vec3d v = Vec3d::Zero(), a_prev = Vec3d::Zero();
    double peak_a = 0, peak_v = 0;
    Vec3d pos_end = Vec3d::Zero();
    for (std::size_t i = 0; i < sim.truth.size(); ++i) {
      const auto& t = sim.truth[i];
      if (t.t < tr.t_start - 0.5 || t.t > tr.t_end + 0.5) continue;
      // the linear acceleration in the earth frame, from the truth (body frame) and the attitude
      const Vec3d a = t.q_earth_body.toRotationMatrix() * t.lin_acc_body;
      v += 0.5 * (a + a_prev) * dt;  // trapezoid
      a_prev = a;
      peak_a = std::max(peak_a, a.norm());
      peak_v = std::max(peak_v, v.norm());
      pos_end = t.pos_earth;
      // the accelerometer reads the specific force of this motion (no noise, ideal accelerometer)
      const Vec3d f = t.q_earth_body.toRotationMatrix().transpose() * (a + Vec3d(0, 0, c.gravity));
      ASSERT_LT((sim.imu[i].acc_body - f).norm(), 1e-9) << "t = " << t.t;
    }
    EXPECT_NEAR(peak_a, tr.peak_acc, 1e-6 * tr.peak_acc);
    EXPECT_GT(peak_v, 0.05);             // it moved
    EXPECT_LT(v.norm(), 2e-3 * peak_v);  // and the velocity came back to zero
    EXPECT_LT(pos_end.norm(), 1e-12);    // so did the position (exactly: the window is 0)
    std::printf("burst %.0f–%.0f s: peak |a| %.1f m/s², peak |v| %.3f m/s, |v| after %.2e m/s\n", tr.t_start,
                tr.t_end, peak_a, peak_v, v.norm());
  }
}

TEST(StressSim, GyroscopeScaleErrorAndMisalignment) {
  SimConfig c = noiseless(scenario("spin", 200));
  c.gyr_bias.setZero();
  c.gyr_range_dps = 0;
  c.duration = 20;
  const SimResult sim = orient::simulate(c);
  // Least-squares fit of K in gyr = K ω over the moving samples.
  Eigen::MatrixXd W(sim.imu.size(), 3), G(sim.imu.size(), 3);
  for (std::size_t i = 0; i < sim.imu.size(); ++i) {
    W.row(static_cast<Eigen::Index>(i)) = sim.truth[i].rate_body.transpose();
    G.row(static_cast<Eigen::Index>(i)) = sim.imu[i].gyr_body.transpose();
  }
  const Eigen::Matrix3d K = W.colPivHouseholderQr().solve(G).transpose();
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(K.row(a).norm(), 1.0 + c.gyr_scale_error(a), 1e-9);
    const double tilt = std::acos(K(a, a) / K.row(a).norm()) * kR2D;
    EXPECT_NEAR(tilt, 0.5, 1e-6) << "axis " << a;
  }
}

TEST(StressSim, NewFeaturesLeaveThePlainModelUntouched) {
  // Each optional feature has its own random generator: switching one on changes only what it models.
  const SimResult plain = orient::simulate(orient::simScenario("brisk"));
  SimConfig c = orient::simScenario("brisk");
  c.gyr_misalignment_deg = 0.5;
  c.gyr_scale_error = Vec3d(0.01, 0.01, 0.01);
  const SimResult mis = orient::simulate(c);
  ASSERT_EQ(plain.imu.size(), mis.imu.size());
  bool gyr_differs = false;
  for (std::size_t i = 0; i < plain.imu.size(); ++i) {
    ASSERT_EQ(plain.imu[i].acc_body, mis.imu[i].acc_body);
    ASSERT_EQ(plain.imu[i].mag_body, mis.imu[i].mag_body);
    ASSERT_EQ(plain.truth[i].q_earth_body.coeffs(), mis.truth[i].q_earth_body.coeffs());
    gyr_differs = gyr_differs || plain.imu[i].gyr_body != mis.imu[i].gyr_body;
  }
  EXPECT_TRUE(gyr_differs);
  // Vibration changes acc and gyr in its window only; the magnetometer stays.
  SimConfig v = orient::simScenario("brisk");
  v.vibrations.push_back(orient::SimVibration{20, 30, 3.0, 0.1, 30, 150, 5});
  const SimResult vib = orient::simulate(v);
  for (std::size_t i = 0; i < plain.imu.size(); ++i) {
    ASSERT_EQ(plain.imu[i].mag_body, vib.imu[i].mag_body);
    const bool in = plain.imu[i].t >= 20 && plain.imu[i].t < 30;
    EXPECT_EQ(plain.imu[i].acc_body != vib.imu[i].acc_body, in) << "t = " << plain.imu[i].t;
  }
}

TEST(StressSim, RatesAndPeakRotation) {
  for (double rate : {50.0, 100.0, 200.0, 1000.0}) {
    SimConfig c = noiseless(scenario("spin", rate));
    c.duration = 30;
    const SimResult sim = orient::simulate(c);
    EXPECT_EQ(sim.imu.size(), static_cast<std::size_t>(30 * rate));
    double peak = 0;
    for (const auto& t : sim.truth) peak = std::max(peak, t.rate_body.norm() * kR2D);
    EXPECT_LE(peak, 2000.0 + 1e-9);
    EXPECT_GT(peak, 1500.0) << rate << " Hz";
    // the ±2000 °/s range clips the gyroscope axes
    for (const auto& s : sim.imu) ASSERT_LE(s.gyr_body.cwiseAbs().maxCoeff() * kR2D, 2000.0 + 1e-9);
  }
}

TEST(StressSim, SlowTurnsTurnByTheirAngle) {
  const SimConfig c = noiseless(scenario("slowturn", 100));
  const SimResult sim = orient::simulate(c);
  std::vector<double> yt;
  double prev = yaw(sim.truth[0].q_earth_body), acc = prev;
  for (const auto& t : sim.truth) {
    const double y = yaw(t.q_earth_body);
    acc += std::remainder(y - prev, 2 * std::numbers::pi);
    prev = y;
    yt.push_back(acc);
  }
  for (const auto& tu : c.turns) {
    const auto a = static_cast<std::size_t>(tu.t_start * c.rate_hz);
    const auto b = static_cast<std::size_t>(tu.t_end * c.rate_hz);
    // cosine ramps: the envelope integrates to (t_end − t_start − ramp)
    const double expect = tu.rate_dps * (tu.t_end - tu.t_start - tu.ramp);
    EXPECT_NEAR((yt[b] - yt[a]) * kR2D, expect, 0.02) << "turn at " << tu.t_start << " s";
  }
  for (const auto& t : sim.truth) {
    if (t.t > 70.5 && t.t < 79.5) {
      ASSERT_TRUE(t.still);  // between the turns
    }
    if (t.t > 11 && t.t < 69) {
      ASSERT_FALSE(t.still);
    }
  }
}

TEST(StressSim, PosesCalibrateTheAccelerometer) {
  // `orient simulate --scenario poses` is what docs/calibration.md's `orient calibrate acc` needs.
  const SimConfig c = scenario("poses", 100);
  const SimResult sim = orient::simulate(c);
  std::vector<Vec3d> acc, gyr;
  for (const auto& s : sim.imu) {
    acc.push_back(s.acc_body);
    gyr.push_back(s.gyr_body);
  }
  const orient::AccCalibrationResult r = orient::calibrateAcc(acc, gyr, c.rate_hz);
  EXPECT_GE(r.calibration.n_poses, 13u);  // 14 poses plus the initial rest, minus near-duplicates
  EXPECT_LT((r.calibration.offset_ms2 - c.acc_bias).norm(), 0.02);
  // corrected = M (raw − o) = M K_a f: M K_a is a rotation times the gravity ratio.
  const Eigen::Matrix3d MK = r.calibration.matrix * c.acc_matrix;
  const double s = orient::kStandardGravity / c.gravity;
  EXPECT_LT((MK.transpose() * MK - s * s * Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 2e-3);
}

TEST(StressSim, HardAndSoftIronCalibrateTheMagnetometer) {
  const SimConfig c = scenario("hardiron", 100);
  const SimResult sim = orient::simulate(c);
  std::vector<Vec3d> mag;
  for (const auto& s : sim.imu) mag.push_back(s.mag_body);
  const orient::MagCalibrationResult r = orient::calibrateMag(mag);
  EXPECT_LT((r.calibration.offset_uT - c.mag_bias).norm(), 0.3);
  const Eigen::Matrix3d MS = r.calibration.matrix * c.mag_soft_iron;
  const double sc = (MS.transpose() * MS).trace() / 3;
  EXPECT_LT((MS.transpose() * MS / sc - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 5e-3);
}

TEST(StressSim, InvalidSettingsAreRefused) {
  SimConfig c = scenario("bursts");
  c.translations[0].f_min = 5;
  c.translations[0].f_max = 2;
  EXPECT_THROW((void)orient::simulate(c), std::invalid_argument);
  c = scenario("vibration");
  c.vibrations[0].f_min = 0;
  EXPECT_THROW((void)orient::simulate(c), std::invalid_argument);
  c = scenario("poses");
  c.pose_move = 0;
  EXPECT_THROW((void)orient::simulate(c), std::invalid_argument);
}

// ---- Ekf21d with its defaults on the stress recordings --------------------------------------------
// Thresholds are about 1.5–2× the figures measured with the defaults when the test was written
// (printed by each test); a filter change that loses accuracy here fails. Figures counted after 5 s
// (the initial rest) unless a window says otherwise.

TEST(StressEkf21, TranslationBurstsOf2And5g) {
  const SimConfig c = scenario("bursts", 100);
  const SimResult sim = orient::simulate(c);
  const auto w = burstWindows(c);
  const Figures b2 = run(sim, Ekf21Params(), true, {w[0]});  // 2 g, 1–3 Hz, 20 s
  const Figures b5 = run(sim, Ekf21Params(), true, {w[1]});  // 5 g, 2–5 Hz, 40 s
  print("bursts 2 g (100 Hz)", b2);
  print("bursts 5 g (100 Hz)", b5);
  EXPECT_LT(b2.incl_rmse_deg, 1.0);  // measured 0.58
  EXPECT_LT(b2.incl_max_deg, 2.0);   // 1.16
  EXPECT_LT(b5.incl_rmse_deg, 1.2);  // 0.59
  EXPECT_LT(b5.incl_max_deg, 2.0);   // 1.23
  EXPECT_EQ(b5.reinitialised, 0u);
  // 6D: the same inclination figures without the magnetometer
  const Figures b5n = run(sim, Ekf21Params(), false, {w[1]});
  print("bursts 5 g 6D (100 Hz)", b5n);
  EXPECT_LT(b5n.incl_rmse_deg, 1.2);
}

// Inclination on every translation burst (2, 5 and 10 g) within 2° RMSE, and no tilt excursion
// beyond 4°. Measured with the defaults: 0.58 / 0.59 / 0.69° RMSE, max 1.16 / 1.23 / 1.08° (100 Hz);
// 0.66 / 0.72 / 0.51°, max 1.28 / 1.45 / 0.81° (200 Hz).
TEST(StressEkf21, InclinationThroughTranslationBursts) {
  for (double rate : {100.0, 200.0}) {
    const SimConfig c = scenario("bursts", rate);
    const SimResult sim = orient::simulate(c);
    const auto w = burstWindows(c);
    for (std::size_t k = 0; k < w.size(); ++k) {
      const Figures f = run(sim, Ekf21Params(), true, {w[k]});
      print("bursts " + std::to_string(int(c.translations[k].peak_acc / 9.81 + 0.5)) + " g (" +
                std::to_string(int(rate)) + " Hz)",
            f);
      EXPECT_LT(f.incl_rmse_deg, 2.0) << "burst " << k << ", " << rate << " Hz";
      EXPECT_LT(f.incl_max_deg, 4.0) << "burst " << k << ", " << rate << " Hz";
    }
  }
}

TEST(StressEkf21, TranslationBurstsWholeRecording) {
  for (double rate : {100.0, 200.0}) {
    const Figures f = run(orient::simulate(scenario("bursts", rate)), Ekf21Params(), true, {{5, 1e300}});
    print("bursts whole (" + std::to_string(int(rate)) + " Hz)", f);
    EXPECT_LT(f.total_rmse_deg, 2.0) << rate;  // measured 0.83 (100 Hz), 1.07 (200 Hz)
    EXPECT_LT(f.incl_rmse_deg, 1.2) << rate;   // 0.59, 0.63
  }
}

TEST(StressEkf21, SpinTo2000DegPerSecondIdealGyroscope) {
  // The spin recording with an ideal gyroscope (no scale error, no misalignment): rate handling alone.
  for (double rate : {50.0, 100.0, 200.0, 1000.0}) {
    SimConfig c = scenario("spin", rate);
    c.gyr_scale_error.setZero();
    c.gyr_misalignment_deg = 0;
    const Figures f = run(orient::simulate(c), Ekf21Params(), true, {{5, 1e300}});
    print("spin, ideal gyro (" + std::to_string(int(rate)) + " Hz)", f);
    EXPECT_LT(f.incl_rmse_deg, 1.5) << rate;                      // measured 0.79–0.82
    EXPECT_LT(f.total_rmse_deg, rate < 500 ? 2.0 : 4.5) << rate;  // 0.98–1.11; 2.76 at 1000 Hz
  }
}

TEST(StressEkf21, BriskAtEverySamplingRate) {
  for (double rate : {50.0, 100.0, 200.0, 1000.0}) {
    const Figures f = run(orient::simulate(scenario("brisk", rate)), Ekf21Params(), true, {{10, 1e300}});
    print("brisk (" + std::to_string(int(rate)) + " Hz)", f);
    EXPECT_LT(f.incl_rmse_deg, 0.7) << rate;  // measured 0.25, 0.33, 0.38, 0.30
    // total: 0.63, 0.70, 1.38, 4.67 (the magnetometer is flagged on 14 % / 100 % of the samples at
    // 200 / 1000 Hz; the target is in test_stress_targets.cpp)
    const double limit = rate <= 100 ? 1.3 : (rate <= 200 ? 2.5 : 7.0);
    EXPECT_LT(f.total_rmse_deg, limit) << rate;
    EXPECT_LT(f.stillFalsePositive(), 0.02) << rate;  // 0.8–1.0 %
  }
}

TEST(StressEkf21, VibrationInclination) {
  for (double rate : {100.0, 1000.0}) {
    const SimConfig c = scenario("vibration", rate);
    const Figures f =
        run(orient::simulate(c), Ekf21Params(), true, {{c.vibrations[0].t_start, c.vibrations[0].t_end}});
    print("vibration, during (" + std::to_string(int(rate)) + " Hz)", f);
    EXPECT_LT(f.incl_rmse_deg, 1.0) << rate;  // measured 0.47, 0.55
    EXPECT_LT(f.incl_max_deg, 2.0) << rate;   // 1.15, 1.02
    if (rate == 100) {
      EXPECT_LT(f.total_rmse_deg, 1.5);  // 0.79 (2.65 at 1000 Hz: see the targets)
    }
  }
}

// Slow pans (1–2 °/s for 1–2 min) are not taken for rest: the mean rate of a still stretch is held
// against the bias as last measured at rest. 9D heading and the rest flags at every rate.
TEST(StressEkf21, SlowTurnsAreNotRests) {
  for (double rate : {50.0, 100.0, 200.0, 1000.0}) {
    const SimResult sim = orient::simulate(scenario("slowturn", rate));
    const Figures f9 = run(sim, Ekf21Params(), true, {{5, 1e300}});
    print("slowturn 9D (" + std::to_string(int(rate)) + " Hz)", f9);
    EXPECT_LT(f9.incl_rmse_deg, 0.5) << rate;          // measured 0.29–0.31
    EXPECT_LT(f9.stillFalsePositive(), 0.05) << rate;  // 1.3–1.4 % (32 % at 100 Hz with x_g as reference)
    if (rate == 100) {
      EXPECT_LT(f9.heading_rmse_deg, 1.0);  // 0.31 (4.39 with x_g as the reference)
    }
    const Figures f6 = run(sim, Ekf21Params(), false, {{5, 1e300}});
    print("slowturn 6D (" + std::to_string(int(rate)) + " Hz)", f6);
    EXPECT_LT(f6.stillFalsePositive(), 0.05) << rate;  // 1.3–1.4 % (54 % at 100 Hz)
  }
}

// Slow pans are not erased in 6D, where only the gyroscope sees a turn about the vertical: the onset
// of a pan passes the still tests for about rest_time, and the delayed zero-rate update drops the
// blocks that hold it. Six seeds, three turns each (+58, −238, +119°): each turn's angle within 10°
// and the RMS within 4° (measured: RMS 2.9°, largest 8.2°; 12.0° and 20.7° with per-sample
// zero-rate updates against the window's mean), the seed-1 recording's within 5° (−2.8, −4.5, −0.4°).
TEST(StressEkf21, SlowPansAreNotErasedIn6D) {
  double sq = 0;
  int n = 0;
  for (unsigned seed = 1; seed <= 6; ++seed) {
    SimConfig c = scenario("slowturn", 100);
    c.seed = seed;
    const SimResult sim = orient::simulate(c);
    std::vector<double> ye, yt;
    const Figures f = run(sim, Ekf21Params(), false, {{5, 1e300}}, &ye, &yt);
    const auto errs = turnAngleErrors(sim, ye, yt);
    ASSERT_EQ(errs.size(), 3u);
    std::printf("slowturn 6D seed %u: turn errors %.2f %.2f %.2f deg, still-FP %.1f %%\n", seed, errs[0],
                errs[1], errs[2], 100 * f.stillFalsePositive());
    for (double e : errs) {
      EXPECT_LT(std::abs(e), seed == 1 ? 5.0 : 10.0) << "seed " << seed;
      sq += e * e;
      ++n;
    }
  }
  EXPECT_LT(std::sqrt(sq / n), 4.0);
}

// The magnetometer gate tests a field low-passed to its noise (mag_gate_sigmas): at 1000 Hz, where one
// sample's noise (1.6 µT) approaches the norm tolerance, the raw sample tripped the gate on most
// samples and the heading drifted; at 100 Hz the noise is small enough that the raw sample is tested,
// bit for bit as with mag_gate_sigmas = 0.
TEST(StressEkf21, MagGateAtHighRates) {
  const SimResult fast = orient::simulate(scenario("brisk", 1000));
  Ekf21Params raw;
  raw.mag_gate_sigmas = 0;
  const Figures f = run(fast, Ekf21Params(), true, {{10, 1e300}});
  const Figures f0 = run(fast, raw, true, {{10, 1e300}});
  print("brisk 1000 Hz", f);
  print("brisk 1000 Hz, raw gate", f0);
  EXPECT_LT(f.heading_rmse_deg, 3.0);                            // measured 1.93
  EXPECT_GT(f0.heading_rmse_deg, 4.0);                           // 6.0: what the low-pass removes
  EXPECT_LT(f.magFalsePositive(), 0.9 * f0.magFalsePositive());  // 82 % against 98 %
  const SimResult slow = orient::simulate(scenario("brisk", 100));
  Ekf21d a{Ekf21Params()}, b{raw};
  for (std::size_t i = 0; i < slow.imu.size(); ++i) {
    const auto& s = slow.imu[i];
    const double dt = i == 0 ? 0.0 : 1.0 / slow.config.rate_hz;
    ASSERT_EQ(a.update(s.gyr_body, s.acc_body, s.mag_body, dt),
              b.update(s.gyr_body, s.acc_body, s.mag_body, dt))
        << i;
    ASSERT_EQ(a.quaternion().coeffs(), b.quaternion().coeffs()) << i;
  }
}

TEST(StressEkf21, SmallHardIron) {
  // 2 µT of hard iron, with and without the scenario's soft iron, after 60 s.
  for (bool soft : {true, false}) {
    SimConfig c = hardIron(2.0);
    if (!soft) c.mag_soft_iron.setIdentity();
    const Figures f = run(orient::simulate(c), Ekf21Params(), true, {{60, 1e300}});
    print(std::string("hard iron 2 uT") + (soft ? " + soft iron" : ""), f);
    EXPECT_LT(f.total_rmse_deg, soft ? 1.5 : 0.8);  // measured 0.83, 0.38
    EXPECT_LT(f.incl_rmse_deg, 0.5);                // 0.29, 0.28
  }
}

// ---- the sphere fit of the raw field (mag_fit_time) ---------------------------------------------

namespace {
struct FitRun {
  Figures fig;                  ///< after 60 s
  Vec3d x_m = Vec3d::Zero();    ///< at the end, µT
  Vec3d m_ref = Vec3d::Zero();  ///< m_n at the end, µT (ENU)
  std::size_t fit_updates = 0;  ///< samples flagged kFlagMagFit
};

FitRun runFit(const SimConfig& c, const Ekf21Params& p) {
  const SimResult sim = orient::simulate(c);
  FitRun r;
  r.fig = run(sim, p, true, {{60, 1e300}});
  Ekf21d f(p);
  const double dt = 1.0 / c.rate_hz;
  for (std::size_t i = 0; i < sim.imu.size(); ++i) {
    const auto& s = sim.imu[i];
    const std::uint32_t fl = f.update(s.gyr_body, s.acc_body, s.mag_body, i == 0 ? 0.0 : dt);
    r.fit_updates += (fl & orient::kFlagMagFit) ? 1 : 0;
  }
  r.x_m = f.magBias();
  r.m_ref = f.getState().mag_ref_earth;
  return r;
}
}  // namespace

// A hard iron of 15 and 30 µT (a third and two thirds of the field) with the defaults: the gate takes
// the offset field for a disturbance, so only the sphere fit can learn it. Measured (mag_fit_time
// 0 → default): 15 µT 34.1 → 1.04°, 30 µT 89.1 → 0.78° after 60 s; |x_m − b| 0.58 and 0.39 µT.
TEST(StressEkf21, SphereFitLearnsAHardIronTheGateRejects) {
  for (const double b : {15.0, 30.0}) {
    const SimConfig c = hardIron(b);
    const FitRun on = runFit(c, Ekf21Params());
    Ekf21Params off_p;
    off_p.mag_fit_time = 0;
    const FitRun off = runFit(c, off_p);
    print("hard iron " + std::to_string(int(b)) + " uT, sphere fit", on.fig);
    print("hard iron " + std::to_string(int(b)) + " uT, no fit", off.fig);
    std::printf("  |x_m - b| %.2f uT (no fit %.2f), fit updates %zu\n", (on.x_m - c.mag_bias).norm(),
                (off.x_m - c.mag_bias).norm(), on.fit_updates);
    EXPECT_LT(on.fig.total_rmse_deg, 2.0) << b;
    EXPECT_LT((on.x_m - c.mag_bias).norm(), 3.0) << b;
    EXPECT_GT(off.fig.total_rmse_deg, 10.0) << b;  // the failure it mends
    EXPECT_EQ(off.fit_updates, 0u);
  }
}

// A still sensor: every block fits a sphere of the noise's size around one sample, which is no
// earth field, so nothing is updated and x_m stays where it was.
TEST(StressEkf21, SphereFitAtRestMeasuresNothing) {
  SimConfig c = scenario("still", 100);
  c.duration = 60;
  const FitRun r = runFit(c, Ekf21Params());
  EXPECT_EQ(r.fit_updates, 0u);
  EXPECT_LT((r.x_m - c.mag_bias).norm(), 0.5);
}

// A field reference given in the parameters is not re-measured by the fit; the hard iron still is
// (measured: 6.2° total, |x_m − b| 1.2 µT; with the reference left to the filter, 1.04°).
TEST(StressEkf21, SphereFitKeepsAGivenReference) {
  const SimConfig c = hardIron(15.0);
  Ekf21Params p;
  const double norm = c.field_norm;
  p.field_norm = norm;
  p.dip_deg = c.dip_deg;
  const FitRun r = runFit(c, p);
  std::printf("given reference: total %.2f deg, |x_m - b| %.2f uT, |m_n| %.3f of %.3f uT\n",
              r.fig.total_rmse_deg, (r.x_m - c.mag_bias).norm(), r.m_ref.norm(), norm);
  EXPECT_GT(r.fit_updates, 0u);
  EXPECT_NEAR(r.m_ref.norm(), norm, 0.2);
  EXPECT_LT((r.x_m - c.mag_bias).norm(), 3.0);
}

// Hard iron of 2, 8, 15 and 30 µT (with the scenario's few-per-cent soft iron): total within 2°
// after 60 s. Measured: 0.84, 0.82, 1.04, 0.78° (without the sphere fit, mag_fit_time 0: 0.83,
// 8.02, 34.2, 89.0°).
TEST(StressEkf21, HardIronOfAnySize) {
  for (double b : {2.0, 8.0, 15.0, 30.0}) {
    const Figures f = run(orient::simulate(hardIron(b)), Ekf21Params(), true, {{60, 1e300}});
    print("hard iron " + std::to_string(int(b)) + " uT + soft iron", f);
    EXPECT_LT(f.total_rmse_deg, 2.0) << b << " uT";
  }
}
