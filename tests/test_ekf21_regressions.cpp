// Ekf21 on inputs that once made it go silently wrong: a hard iron larger than the gate, missing
// sensors inside a stream, long gaps, a constant rotation during the initial window, slow pans
// taken for rest, and accelerations of several g. Each test prints its figure.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include "orient/ekf21.hpp"
#include "orient/simulate.hpp"

using namespace orient;
using Vec3d = Vec3<double>;
using Quatd = Quat<double>;

namespace {

constexpr double kR2D = 180.0 / std::numbers::pi;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct Err {
  double total = 0, heading = 0, incl = 0;  // RMSE, degrees
  double heading_last = 0;                  // heading error at the last scored sample, degrees
  double heading_drift = 0;                 // |signed heading error, last − first scored sample|, degrees
  double heading_drift_last = 0;
};

void errorAngles(const Quatd& q, const Quatd& r, double* total, double* heading, double* incl) {
  const Quatd e = q * r.conjugate();
  const double w = std::abs(e.w());
  *total = 2 * std::acos(std::min(1.0, w));
  *heading = 2 * std::atan(std::abs(e.z() / e.w()));
  *incl = 2 * std::acos(std::min(1.0, std::sqrt(e.w() * e.w() + e.z() * e.z())));
}

// One recording: samples (possibly with NaN or missing rows) and the truth at each sample.
struct Rec {
  std::vector<double> t;
  std::vector<Vec3d> gyr, acc, mag;
  std::vector<Quatd> truth;
};

Rec fromSim(const SimResult& sim) {
  Rec r;
  for (std::size_t i = 0; i < sim.imu.size(); ++i) {
    r.t.push_back(sim.imu[i].t);
    r.gyr.push_back(sim.imu[i].gyr_body);
    r.acc.push_back(sim.imu[i].acc_body);
    r.mag.push_back(sim.imu[i].mag_body);
    r.truth.push_back(sim.truth[i].q_earth_body);
  }
  return r;
}

// Runs the filter over rec (9D unless use_mag is false) and scores the samples with t in
// [t_from, t_to]. dt is the difference of consecutive time stamps.
Err run(const Rec& rec, const Ekf21Params& p, double t_from, double t_to = 1e300, bool use_mag = true,
        Ekf21d* out = nullptr) {
  Ekf21d local(p);
  Ekf21d& f = out ? *out : local;
  double s_tot = 0, s_head = 0, s_incl = 0;
  std::size_t n = 0;
  Err e;
  for (std::size_t i = 0; i < rec.t.size(); ++i) {
    const double dt = i == 0 ? 0.0 : rec.t[i] - rec.t[i - 1];
    if (use_mag) {
      f.update(rec.gyr[i], rec.acc[i], rec.mag[i], dt);
    } else {
      f.update(rec.gyr[i], rec.acc[i], dt);
    }
    if (rec.t[i] < t_from || rec.t[i] > t_to) continue;
    double tot, head, incl;
    errorAngles(f.quaternion(), rec.truth[i], &tot, &head, &incl);
    const Quatd eq = f.quaternion() * rec.truth[i].conjugate();
    const double head_signed = 2 * std::atan(eq.z() / eq.w()) * kR2D;
    if (n == 0) e.heading_drift = head_signed;
    e.heading_drift_last = head_signed;
    s_tot += tot * tot;
    s_head += head * head;
    s_incl += incl * incl;
    e.heading_last = head * kR2D;
    ++n;
  }
  e.heading_drift = std::abs(e.heading_drift_last - e.heading_drift);
  e.total = std::sqrt(s_tot / double(n)) * kR2D;
  e.heading = std::sqrt(s_head / double(n)) * kR2D;
  e.incl = std::sqrt(s_incl / double(n)) * kR2D;
  return e;
}

// A sensor turning about the vertical at rate(t) (rad/s), level, with white noise of the given
// densities: gyr = ω + b, acc = Rᵀ (0, 0, g), mag = Rᵀ m_n, ENU, m_n with 60° dip and 50 µT.
template <typename RateFn>
Rec yawRecording(double rate_hz, double duration, RateFn rate, const Vec3d& gyr_bias, double gyr_noise,
                 double acc_noise, double mag_noise, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> N;
  const double dt = 1.0 / rate_hz;
  const double dip = 60.0 / kR2D;
  const Vec3d m_n(0, 50 * std::cos(dip), -50 * std::sin(dip));
  Rec r;
  double yaw = 0.3;
  for (std::size_t i = 0; double(i) * dt <= duration; ++i) {
    const double t = double(i) * dt;
    const double w = rate(t);
    if (i > 0) yaw += w * dt;  // zero-order hold of the sample's own rate (the filter's convention)
    const Quatd q(Eigen::AngleAxisd(yaw, Vec3d::UnitZ()));
    const Mat3<double> Rt = q.toRotationMatrix().transpose();
    const auto noise = [&](double density) {
      const double s = density / std::sqrt(dt);
      return Vec3d(s * N(rng), s * N(rng), s * N(rng));
    };
    r.t.push_back(t);
    r.gyr.push_back(Vec3d(0, 0, w) + gyr_bias + noise(gyr_noise));
    r.acc.push_back(Rt * Vec3d(0, 0, 9.81) + noise(acc_noise));
    r.mag.push_back(Rt * m_n + noise(mag_noise));
    r.truth.push_back(q);
  }
  return r;
}

}  // namespace

// The heading re-acquisition compares the heading with the field's after the hard iron is taken
// out; with the raw field, a hard iron above ≈ 6 µT turned the field by more than the 15° trigger
// and reset heading and x_m again and again (8 µT: 7.2–11.6° total RMSE).
TEST(Ekf21Regression, HardIronOfAnySize) {
  // (A 30 µT hard iron, 60 % of the field, is beyond what the initial window and the gate separate
  // without a calibration: `orient calibrate` first.)
  for (const double hi : {2.0, 8.0, 15.0}) {
    SimConfig c = simScenario("brisk");
    c.mag_bias = Vec3d(3, -3, 2.5).normalized() * hi;
    Ekf21Params p;
    // The prior must cover the hard iron (within 2σ): a sensor that far off is known to be
    // uncalibrated.
    p.mag_bias_sigma0 = std::max(2.0, hi / 2);
    Ekf21d f(p);
    const Err e = run(fromSim(simulate(c)), p, 30, 1e300, true, &f);
    const auto d = f.diagnostics();
    std::printf(
        "hard iron %4.0f µT: total %.2f°, heading %.2f°, inclination %.2f°; re-initialisations %llu, "
        "mag disturbed %llu of %llu, |x_m - b_m| %.2f µT\n",
        hi, e.total, e.heading, e.incl, static_cast<unsigned long long>(d.reinitialisations),
        static_cast<unsigned long long>(d.mag_disturbed_samples), static_cast<unsigned long long>(d.samples),
        (f.magBias() - c.mag_bias).norm());
    EXPECT_LT(e.total, 2.5) << hi << " µT";
  }
}

// A magnetometer at a quarter of the gyroscope rate, padded with NaN in a 100 Hz stream: only
// the magnetometer correction is skipped on the padded rows (it once rejected the whole sample, and
// the CLI's dt skipped the interval: 112° RMSE).
TEST(Ekf21Regression, NonFiniteSensorSkipsOnlyItsCorrection) {
  const SimResult sim = simulate(simScenario("brisk"));
  const Rec full = fromSim(sim);
  Rec padded = full;
  for (std::size_t i = 0; i < padded.t.size(); ++i) {
    if (i % 4 != 0) padded.mag[i] = Vec3d::Constant(kNaN);
  }
  const Err e_full = run(full, Ekf21Params(), 10);
  const Err e_pad = run(padded, Ekf21Params(), 10);
  std::printf("magnetometer on every 4th row: total %.2f° (every row %.2f°)\n", e_pad.total, e_full.total);
  EXPECT_LT(e_pad.total, 2.0);
  EXPECT_LT(e_pad.total, e_full.total + 1.0);
  // A NaN in the accelerometer skips the accelerometer correction only.
  Rec acc_nan = full;
  for (std::size_t i = 0; i < acc_nan.t.size(); i += 3) acc_nan.acc[i] = Vec3d::Constant(kNaN);
  const Err e_acc = run(acc_nan, Ekf21Params(), 10);
  std::printf("accelerometer NaN on every 3rd row: total %.2f°\n", e_acc.total);
  EXPECT_LT(e_acc.total, e_full.total + 1.0);
}

// A sample rejected whole (a non-finite gyroscope reading) carries its dt to the next one, so the
// rotation over the interval is integrated by the next sample instead of being lost.
TEST(Ekf21Regression, RejectedSampleCarriesItsInterval) {
  // 6D, a steady 0.5 rad/s yaw, the gyroscope NaN on every 5th row: the heading integrates anyway.
  const Rec base = yawRecording(
      100, 30, [](double t) { return t < 5 ? 0.0 : 0.5; }, Vec3d::Zero(), 2e-4, 0.01, 0.05, 3);
  Rec r = base;
  std::size_t rejected = 0;
  for (std::size_t i = 600; i < r.t.size(); i += 5, ++rejected) r.gyr[i] = Vec3d::Constant(kNaN);
  Ekf21d f, f_base;
  run(r, Ekf21Params(), 10, 1e300, false, &f);
  run(base, Ekf21Params(), 10, 1e300, false, &f_base);
  // 6D: the heading is relative to the initial one, so the run is compared with the complete one.
  const double diff = f.quaternion().angularDistance(f_base.quaternion()) * kR2D;
  std::printf("gyroscope NaN on %zu rows of a 0.5 rad/s turn (6D): %.3f° from the complete run\n", rejected,
              diff);
  EXPECT_EQ(f.diagnostics().rejected_samples, rejected);
  EXPECT_LT(diff, 0.5);
}

// A gap longer than max_dt keeps the learnt gyroscope bias and the field; only the orientation's
// uncertainty grows (it once started over: 6D heading error 30 s after a 1.2 s gap 13.6°).
TEST(Ekf21Regression, LongGapKeepsBiasesAndHeading) {
  SimConfig c = simScenario("slow");
  c.duration = 120;
  const SimResult sim = simulate(c);
  Rec full = fromSim(sim);
  // 1.2 s missing inside the first rest phase after 55 s
  double t_gap = 0;
  for (std::size_t i = 0; i < sim.truth.size(); ++i) {
    if (sim.truth[i].t > 55 && sim.truth[i].still) {
      t_gap = sim.truth[i].t + 0.5;
      break;
    }
  }
  ASSERT_GT(t_gap, 55.0);
  const double t_score = t_gap + 31.2;
  Rec gap;
  for (std::size_t i = 0; i < full.t.size(); ++i) {
    if (full.t[i] > t_gap && full.t[i] < t_gap + 1.2) continue;
    gap.t.push_back(full.t[i]);
    gap.gyr.push_back(full.gyr[i]);
    gap.acc.push_back(full.acc[i]);
    gap.mag.push_back(full.mag[i]);
    gap.truth.push_back(full.truth[i]);
  }
  for (const bool use_mag : {false, true}) {
    Ekf21d f_full, f_gap;
    run(full, Ekf21Params(), t_score, t_score + 0.1, use_mag, &f_full);
    run(gap, Ekf21Params(), t_score, t_score + 0.1, use_mag, &f_gap);
    // 6D heading is relative to the initial one: the run with the gap against the one without
    const double diff = f_gap.quaternion().angularDistance(f_full.quaternion()) * kR2D;
    std::printf(
        "%s: at the end, a minute after a 1.2 s gap, %.2f° from the run without it, gyro bias |Δ| %.2e "
        "rad/s\n",
        use_mag ? "9D" : "6D", diff, (f_gap.gyrBias() - f_full.gyrBias()).norm());
    EXPECT_LT(diff, 1.0);
    EXPECT_LT((f_gap.gyrBias() - f_full.gyrBias()).norm(), 2e-3);
    EXPECT_GE(f_gap.diagnostics().gap_samples, 1u);
    EXPECT_EQ(f_gap.diagnostics().reinitialisations, 0u);
  }
}

// A gap (dt > max_dt) inside a rest ends the stretch: the zero-rate update's block then in progress
// is dropped whole, so the next block's mean rate is that of the samples after the gap only. A
// noiseless still sensor with a constant gyroscope bias: every block's mean is the bias exactly.
TEST(Ekf21Regression, GapInsideARestDropsTheBlockInProgress) {
  const Vec3d bias(0.01, -0.02, 0.015), acc(0, 0, 9.81), mag(0, 20, -40);
  Ekf21d f;
  const double dt = 0.01;
  int blocks_checked = 0;
  for (int i = 0; i < 1200; ++i) {
    const double step = i == 0 ? 0.0 : (i == 730 ? 1.5 : dt);  // the gap falls inside a block
    f.update(bias, acc, mag, step);
    const Ekf21RestDetector<double>& r = f.getState().rest;
    const double t = r.pending_time[kRestBlocks - 1];
    if (i > 730 && t > 0) {
      EXPECT_LT((r.pending_angle[kRestBlocks - 1] / t - bias).norm(), 1e-12) << "sample " << i;
      ++blocks_checked;
    }
  }
  EXPECT_GT(blocks_checked, 0);
}

// A constant rotation of 0.05–0.15 rad/s during the first seconds is not a still window: its mean
// rate is no plausible bias (and, 9D, the field turns). It once became the gyroscope bias (6D: the
// heading error grew to 180°; 9D: x_g,z 0.06 rad/s wrong after 2 minutes).
TEST(Ekf21Regression, ConstantRotationIsNotStillness) {
  for (const double w : {0.05, 0.1, 0.15}) {
    const Rec r = yawRecording(
        100, 120, [w](double t) { return t < 8 ? w : 0.0; }, Vec3d::Zero(), 2e-4, 0.01, 0.05, 5);
    for (const bool use_mag : {false, true}) {
      Ekf21d f;
      const Err e = run(r, Ekf21Params(), 20, 1e300, use_mag, &f);
      // 6D heading is relative to the one at initialisation: its drift counts.
      std::printf("%.2f rad/s yaw at the start, %s: bias z %.4f rad/s, heading %s %.2f°\n", w,
                  use_mag ? "9D" : "6D", f.gyrBias()(2), use_mag ? "error at the end" : "drift over 100 s",
                  use_mag ? e.heading_last : e.heading_drift);
      EXPECT_LT(std::abs(f.gyrBias()(2)), 0.01) << w;
      EXPECT_LT(use_mag ? e.heading_last : e.heading_drift, 3.0) << w;
    }
  }
}

// A slow pan is no rest: the rest detector's thresholds follow from the sensor's noise measured in
// the initial still window (and, 9D, the field must stay put), so 0.57 °/s and 1.43 °/s pans are
// not erased by zero-rate updates (they once ended 168° (6D) and 96° (9D) off).
TEST(Ekf21Regression, SlowPanIsNotRest) {
  const double d2r = 1.0 / kR2D;
  struct Case {
    double rate_dps;
    bool use_mag;
  };
  for (const Case cs : {Case{0.57, false}, Case{1.43, true}, Case{0.57, true}}) {
    const double w = cs.rate_dps * d2r;
    // Gyroscope white noise 2e-4 rad/s/√Hz (a MEMS gyroscope's, twice BROAD's).
    const Rec r = yawRecording(
        100, 300, [w](double t) { return t < 5 ? 0.0 : w; }, Vec3d::Zero(), 2e-4, 0.01, 0.05, 9);
    Ekf21d f;
    const Err e = run(r, Ekf21Params(), 10, 1e300, cs.use_mag, &f);
    const double err = cs.use_mag ? e.heading_last : e.heading_drift;  // 6D: relative heading
    std::printf("%.2f °/s pan over 300 s, %s: heading %s %.2f°, still samples %llu\n", cs.rate_dps,
                cs.use_mag ? "9D" : "6D", cs.use_mag ? "error at the end" : "drift", err,
                static_cast<unsigned long long>(f.diagnostics().still_samples));
    EXPECT_LT(err, 5.0);
  }
}

// Accelerations of 2–10 g: every sample enters the earth-frame low-pass, whose mean over a motion
// that returns is gravity; the gate that left out samples above 5 g biased it (the BROAD stress
// trial: 18.4° total RMSE).
TEST(Ekf21Regression, AccelerationBurstsOfSeveralG) {
  for (const double g_peak : {2.0, 5.0, 10.0}) {
    SimConfig c = simScenario("shaking");
    c.shaking[0].amplitude = g_peak * 9.81;
    c.shaking[0].frequency = 4;
    const Err e = run(fromSim(simulate(c)), Ekf21Params(), c.shaking[0].t_start, c.shaking[0].t_end);
    std::printf("%4.0f g shaking at 4 Hz for 30 s: inclination %.2f°, total %.2f°\n", g_peak, e.incl,
                e.total);
    EXPECT_LT(e.incl, 2.0) << g_peak << " g";
  }
}

// A non-positive-definite innovation covariance (a covariance set from outside to zero, with zero
// gyroscope and accelerometer noise: S = 0) skips the update and says so.
TEST(Ekf21Regression, NonPositiveDefiniteUpdateIsFlagged) {
  Ekf21Params p;
  p.gyr_noise = 1e-300;  // squares underflow to 0
  p.acc_noise = 1e-300;
  p.gyr_bias_rw = 0;
  p.acc_bias_rw = 0;
  p.acc_lowpass_tau = 0;
  p.rest_detection = false;
  Ekf21d f(p);
  const Vec3d acc(0, 0, 9.81), mag(0, 25, -43);
  for (int i = 0; i < 50; ++i) f.update(Vec3d::Zero(), acc, mag, i ? 0.01 : 0.0);
  Ekf21State<double> s = f.getState();
  s.P.setZero();
  f.setState(s);
  const std::uint32_t fl = f.update(Vec3d::Zero(), acc, mag, 0.01);
  EXPECT_TRUE(fl & kFlagUpdateSkipped);
  EXPECT_FALSE(fl & kFlagReinitialised);
  EXPECT_EQ(f.diagnostics().skipped_updates, 1u);
}

// The still window is found at any sampling rate: the still tests compare the low-passed rate with
// the window's mean of the low-passed rate (a raw sample's noise grows as √rate and broke the test
// at 1000 Hz, where no still window was found and the gyroscope noise stayed unmeasured), and the
// noise density measured in it is the simulator's.
TEST(Ekf21Regression, StillWindowAtEveryRate) {
  for (const double rate : {50.0, 100.0, 200.0, 1000.0}) {
    SimConfig c = simScenario("slow");
    c.rate_hz = rate;
    const SimResult sim = simulate(c);
    Ekf21d f;
    double done_at = -1;
    for (std::size_t i = 0; i < sim.imu.size() && done_at < 0; ++i) {
      const auto& s = sim.imu[i];
      f.update(s.gyr_body, s.acc_body, s.mag_body, i == 0 ? 0.0 : 1.0 / rate);
      if (f.getState().init_done) done_at = s.t;
    }
    const auto& r = f.getState().rest;
    const double density = r.gyr_var >= 0 ? std::sqrt(r.gyr_var / rate) : -1;
    std::printf("%6.0f Hz: still window done at %.2f s, gyroscope noise %.5f rad/s/√Hz (simulated %.5f)\n",
                rate, done_at, density, c.gyr_noise);
    EXPECT_GT(done_at, 0) << rate;
    EXPECT_LT(done_at, 2.5) << rate;
    EXPECT_NEAR(density, c.gyr_noise, 0.2 * c.gyr_noise) << rate;
  }
}
