// Ekf21 against the simulator: the scenario figures of the core issue, Jacobians checked
// numerically, consistency (NEES), determinism, state round trip, float vs double.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "orient/ekf21.hpp"
#include "orient/simulate.hpp"

using namespace orient;
using Vec3d = Vec3<double>;
using Quatd = Quat<double>;

namespace {

struct Errors {
  double total_rmse_deg = 0, heading_rmse_deg = 0, incl_rmse_deg = 0;
  double heading_max_deg = 0;
  Vec3d final_bias_err = Vec3d::Zero();
};

// BROAD-style errors of estimate q against truth r: e = q ⊗ r*.
void errorAngles(const Quatd& q, const Quatd& r, double* total, double* heading, double* incl) {
  const Quatd e = q * r.conjugate();
  const double w = std::abs(e.w());
  *total = 2 * std::acos(std::min(1.0, w));
  *heading = 2 * std::atan(std::abs(e.z() / e.w()));
  *incl = 2 * std::acos(std::min(1.0, std::sqrt(e.w() * e.w() + e.z() * e.z())));
}

template <typename T>
Errors runScenario(const SimResult& sim, const Ekf21Params& p, double t_from, double t_to = 1e300,
                   bool use_mag = true) {
  Ekf21<T> f(p);
  double s_tot = 0, s_head = 0, s_incl = 0, hmax = 0;
  std::size_t n = 0;
  const double dt = 1.0 / sim.config.rate_hz;
  for (std::size_t i = 0; i < sim.imu.size(); ++i) {
    const auto& s = sim.imu[i];
    const T dti = i == 0 ? T(0) : T(dt);
    if (use_mag) {
      f.update(s.gyr_body.cast<T>(), s.acc_body.cast<T>(), s.mag_body.cast<T>(), dti);
    } else {
      f.update(s.gyr_body.cast<T>(), s.acc_body.cast<T>(), dti);
    }
    if (s.t < t_from || s.t > t_to) continue;
    double tot, head, incl;
    errorAngles(f.quaternion().template cast<double>(), sim.truth[i].q_earth_body, &tot, &head, &incl);
    s_tot += tot * tot;
    s_head += head * head;
    s_incl += incl * incl;
    hmax = std::max(hmax, head);
    ++n;
  }
  Errors e;
  const double r2d = 180.0 / std::numbers::pi;
  e.total_rmse_deg = std::sqrt(s_tot / n) * r2d;
  e.heading_rmse_deg = std::sqrt(s_head / n) * r2d;
  e.incl_rmse_deg = std::sqrt(s_incl / n) * r2d;
  e.heading_max_deg = hmax * r2d;
  e.final_bias_err = f.gyrBias().template cast<double>() - sim.truth.back().bias_gyr;
  return e;
}

constexpr double kD2R = std::numbers::pi / 180.0;

}  // namespace

// ---------------------------------------------------------------------------------------------
// Scenario figures (core issue): counted after the first 10 s.

TEST(Ekf21Scenario, StillWithGyroBias) {
  const SimResult sim = simulate(simScenario("still"));
  const Errors e = runScenario<double>(sim, Ekf21Params(), 10.0);
  std::printf("still: total RMSE %.3f deg, final gyro bias error %.4f deg/s\n", e.total_rmse_deg,
              e.final_bias_err.norm() / kD2R);
  EXPECT_LT(e.total_rmse_deg, 1.0);
  EXPECT_LT(e.final_bias_err.norm() / kD2R, 0.05);
}

TEST(Ekf21Scenario, BriskMotionWithBiases) {
  const SimResult sim = simulate(simScenario("brisk"));
  const Errors e = runScenario<double>(sim, Ekf21Params(), 10.0);
  std::printf("brisk: total RMSE %.3f deg (heading %.3f, incl %.3f), final gyro bias error %.4f deg/s\n",
              e.total_rmse_deg, e.heading_rmse_deg, e.incl_rmse_deg, e.final_bias_err.norm() / kD2R);
  EXPECT_LT(e.total_rmse_deg, 2.0);
  EXPECT_LT(e.final_bias_err.norm() / kD2R, 0.1);
}

TEST(Ekf21Scenario, MagneticDisturbance) {
  const SimConfig c = simScenario("magdist");
  const SimResult sim = simulate(c);
  const auto& d = c.mag_disturbances.at(0);
  const Errors e = runScenario<double>(sim, Ekf21Params(), d.t_start, d.t_end);
  std::printf("magdist: heading error during the disturbance: RMSE %.3f deg, max %.3f deg\n",
              e.heading_rmse_deg, e.heading_max_deg);
  EXPECT_LT(e.heading_max_deg, 3.0);
  // Without rejection or inflation the disturbance pulls the heading far off: the test can fail.
  Ekf21Params naive;
  naive.mag_rejection = false;
  naive.covariance_inflation = false;
  const Errors en = runScenario<double>(sim, naive, d.t_start, d.t_end);
  std::printf("magdist, no rejection/inflation: heading max %.3f deg\n", en.heading_max_deg);
  EXPECT_GT(en.heading_max_deg, 3.0);
}

TEST(Ekf21Scenario, Shaking) {
  const SimConfig c = simScenario("shaking");
  const SimResult sim = simulate(c);
  const auto& s = c.shaking.at(0);
  const Errors e = runScenario<double>(sim, Ekf21Params(), 10.0);
  const Errors during = runScenario<double>(sim, Ekf21Params(), s.t_start, s.t_end);
  std::printf("shaking: inclination RMSE %.3f deg overall, %.3f deg during the shaking\n", e.incl_rmse_deg,
              during.incl_rmse_deg);
  EXPECT_LT(e.incl_rmse_deg, 2.5);
  EXPECT_LT(during.incl_rmse_deg, 2.5);
}

TEST(Ekf21Scenario, SixDimensionalKeepsTilt) {
  const SimResult sim = simulate(simScenario("slow"));
  const Errors e = runScenario<double>(sim, Ekf21Params(), 10.0, 1e300, /*use_mag=*/false);
  std::printf("slow 6D: inclination RMSE %.3f deg\n", e.incl_rmse_deg);
  EXPECT_LT(e.incl_rmse_deg, 1.0);
}

TEST(Ekf21Scenario, FloatMatchesDouble) {
  const SimResult sim = simulate(simScenario("brisk"));
  const Errors ed = runScenario<double>(sim, Ekf21Params(), 10.0);
  const Errors ef = runScenario<float>(sim, Ekf21Params(), 10.0);
  std::printf("brisk float: total RMSE %.3f deg (double %.3f)\n", ef.total_rmse_deg, ed.total_rmse_deg);
  EXPECT_LT(ef.total_rmse_deg, 2.0);
  EXPECT_NEAR(ef.total_rmse_deg, ed.total_rmse_deg, 0.2);
}

// ---------------------------------------------------------------------------------------------
// Consistency: NEES of the orientation inside the 95 % χ²(3) band on ≥ 90 % of the samples, with
// the filter's noise model matched to the simulator's and the heuristics that break the
// Gaussian model (heading-only magnetometer, rest updates, gating) switched off.

TEST(Ekf21Consistency, OrientationNees) {
  SimConfig c = simScenario("slow");
  c.gyr_noise = 0.003;
  c.acc_noise = 0.02;
  c.mag_noise = 0.1;
  c.gyr_bias_rw = 0;
  const SimResult sim = simulate(c);
  Ekf21Params p;
  p.gyr_noise = c.gyr_noise;
  p.acc_noise = c.acc_noise;
  p.mag_noise = c.mag_noise;
  p.gyr_bias_rw = 1e-6;
  p.acc_bias_rw = 1e-7;
  p.mag_bias_rw = 1e-5;
  p.acc_bias_sigma0 = 0.01;
  p.mag_bias_sigma0 = 0.1;
  p.mag_heading_only = false;
  p.rest_detection = false;
  p.mag_rejection = false;
  p.covariance_inflation = false;
  p.dip_deg = c.dip_deg;
  p.field_norm = c.field_norm;
  Ekf21d f(p);
  std::size_t in_band = 0, n = 0;
  const double lo = 0.2158, hi = 9.348;  // χ²(3) 2.5 % and 97.5 % quantiles
  for (std::size_t i = 0; i < sim.imu.size(); ++i) {
    const auto& s = sim.imu[i];
    f.update(s.gyr_body, s.acc_body, s.mag_body, i == 0 ? 0.0 : 1.0 / c.rate_hz);
    if (s.t < 10) continue;
    // η: q_true = exp(η/2) ⊗ q̃ → η = log(q_true ⊗ q̃*) (earth frame)
    const Vec3d eta = logQuat(Quatd(sim.truth[i].q_earth_body * f.getState().q_earth_body.conjugate()));
    const Mat3<double> P = f.covariance().block<3, 3>(0, 0);
    const double nees = eta.dot(P.ldlt().solve(eta));
    in_band += (nees > lo && nees < hi);
    ++n;
  }
  const double frac = double(in_band) / double(n);
  std::printf("NEES inside the 95%% band on %.1f %% of %zu samples\n", 100 * frac, n);
  EXPECT_GE(frac, 0.90);
}

// With the default parameters (noise densities tuned far above the simulator's sensor noise), the
// filter's own covariance is conservative; the reported one (reportedCovariance) must be consistent:
// mean NEES of the orientation near 3 and ≥ 80 % of the samples inside the 95 % χ²(3) band, on
// recordings with rest, slow and brisk motion, shaking, a magnetic disturbance, 2–5 g translation
// bursts and vibration.
TEST(Ekf21Consistency, ReportedOrientationCovarianceWithDefaults) {
  for (const char* name : {"still", "slow", "brisk", "shaking", "magdist", "bursts", "vibration"}) {
    const SimConfig c = simScenario(name);
    const SimResult sim = simulate(c);
    Ekf21d f;
    double nees_sum = 0, own_sum = 0;
    std::size_t in_band = 0, n = 0;
    const double lo = 0.2158, hi = 9.348;  // χ²(3) 2.5 % and 97.5 % quantiles
    for (std::size_t i = 0; i < sim.imu.size(); ++i) {
      const auto& s = sim.imu[i];
      f.update(s.gyr_body, s.acc_body, s.mag_body, i == 0 ? 0.0 : 1.0 / c.rate_hz);
      if (s.t < 10) continue;
      const Vec3d eta = logQuat(Quatd(sim.truth[i].q_earth_body * f.getState().q_earth_body.conjugate()));
      const Mat3<double> P = f.orientationCovariance();
      const double nees = eta.dot(P.ldlt().solve(eta));
      nees_sum += nees;
      own_sum += eta.dot(f.covariance().block<3, 3>(0, 0).ldlt().solve(eta));
      in_band += (nees > lo && nees < hi);
      ++n;
    }
    const double mean = nees_sum / double(n), frac = double(in_band) / double(n);
    std::printf("%-9s reported: mean NEES %.2f, %.1f %% in the band; the filter's own P: mean NEES %.3f\n",
                name, mean, 100 * frac, own_sum / double(n));
    EXPECT_GT(mean, 0.5) << name;
    EXPECT_LT(mean, 6.0) << name;
    EXPECT_GE(frac, 0.80) << name;
    const Ekf21d::MatP reported = f.reportedCovariance();
    using Mat11 = Eigen::Matrix<double, 11, 11>;
    const Mat11 own_bias = f.covariance().bottomRightCorner(11, 11);
    const Mat11 reported_bias = reported.bottomRightCorner(11, 11);
    EXPECT_EQ(reported_bias, own_bias) << name;  // the bias blocks are the filter's own
  }
}

// ---------------------------------------------------------------------------------------------
// Jacobians against central finite differences.

TEST(Ekf21Jacobian, MeasurementJacobiansMatchFiniteDifferences) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> N;
  for (int trial = 0; trial < 20; ++trial) {
    const Quatd q = Quatd(N(rng), N(rng), N(rng), N(rng)).normalized();
    const Vec3d m_n(0, 20, -40), g(0, 0, 9.81), b(N(rng), N(rng), N(rng));
    for (const Vec3d& ref : {g, m_n}) {
      const Mat3<double> H = Ekf21d::jacobianRefEta(q, ref);
      Mat3<double> Hn;
      const double h = 1e-6;
      for (int k = 0; k < 3; ++k) {
        Vec3d d = Vec3d::Zero();
        d(k) = h;
        // q = exp(η/2) ⊗ q̃ (earth-frame perturbation, eq. (3))
        const Vec3d fp = Ekf21d::predictMag(Quatd(expQuat(d) * q), b, ref);
        const Vec3d fm = Ekf21d::predictMag(Quatd(expQuat(Vec3d(-d)) * q), b, ref);
        Hn.col(k) = (fp - fm) / (2 * h);
      }
      EXPECT_LT((H - Hn).norm(), 1e-7 * ref.norm());
    }
    // predictAcc is predictMag with the up vector (0, 0, g)
    EXPECT_LT((Ekf21d::predictAcc(q, b, 9.81) - Ekf21d::predictMag(q, b, g)).norm(), 1e-12);
  }
}

TEST(Ekf21Jacobian, TimeUpdateJacobianMatchesFiniteDifferences) {
  // η' = 2 log(exp(η/2) ⊗ q̃ ⊗ exp(T (y_g − x_g)/2) ⊗ q̃'*) (eq. (19));
  // ∂η'/∂x_g = −T R̃' J_r(ωT) (what the filter uses), ∂η'/∂η = I.
  std::mt19937_64 rng(12);
  std::normal_distribution<double> N;
  for (int trial = 0; trial < 20; ++trial) {
    const Quatd q = Quatd(N(rng), N(rng), N(rng), N(rng)).normalized();
    const Vec3d w(N(rng), N(rng), N(rng));
    const double T = 0.01;
    const Quatd q1 = q * expQuat(Vec3d(w * T));
    auto f = [&](const Vec3d& eta, const Vec3d& dbg) {
      return logQuat(Quatd(expQuat(eta) * q * expQuat(Vec3d((w - dbg) * T)) * q1.conjugate()));
    };
    Mat3<double> Fe, Fg;
    const double h = 1e-6;
    for (int k = 0; k < 3; ++k) {
      Vec3d d = Vec3d::Zero();
      d(k) = h;
      Fe.col(k) = (f(d, Vec3d::Zero()) - f(-d, Vec3d::Zero())) / (2 * h);
      Fg.col(k) = (f(Vec3d::Zero(), d) - f(Vec3d::Zero(), -d)) / (2 * h);
    }
    EXPECT_LT((Fe - Mat3<double>::Identity()).norm(), 1e-8);
    EXPECT_LT((Fg - (-T * q1.toRotationMatrix() * rightJacobian(Vec3d(w * T)))).norm(), 1e-9);
    // the first-order −T R̃' alone is off by O(T |ωT|): the test is sharp enough to see it
    EXPECT_GT((Fg - (-T * q1.toRotationMatrix())).norm(), 1e-6);
  }
}

// ---------------------------------------------------------------------------------------------
// API behaviour.

TEST(Ekf21Api, InitialisesLevelNorthFacingToZero) {
  // Level sensor, y axis to magnetic north: acc = (0,0,g), mag = (0, B cos δ, −B sin δ).
  Ekf21d f;
  const Vec3d acc(0, 0, 9.81), mag(0, 25, -43), gyr(0.001, -0.002, 0.003);
  for (int i = 0; i < 300; ++i) f.update(gyr, acc, mag, i == 0 ? 0.0 : 0.01);
  const Vec3d rpy = f.eulerRad();
  EXPECT_LT(rpy.norm(), 1e-3);
  EXPECT_FALSE(f.flags() & kFlagInitialising);
  EXPECT_LT((f.gyrBias() - gyr).norm(), 1e-3);
  EXPECT_NEAR(f.dipDeg(), std::atan2(43.0, 25.0) / kD2R, 0.1);
}

TEST(Ekf21Api, NedFrame) {
  Ekf21Params p;
  p.frame = Frame::NED;
  Ekf21d f(p);
  // Level, x axis north: in ENU acc = (0,0,g), field along +x north and down (−z).
  const Vec3d acc(0, 0, 9.81), mag(25, 0, -43);
  for (int i = 0; i < 200; ++i) f.update(Vec3d::Zero(), acc, mag, i == 0 ? 0.0 : 0.01);
  // x north, y west, z up in body → relative to NED (x north, y east, z down): roll 180°.
  const Quatd expected = enuToNed(Quatd(Eigen::AngleAxisd(std::numbers::pi / 2, Vec3d::UnitZ())));
  EXPECT_LT(angleBetween(f.quaternion(), expected), 1e-3);
}

TEST(Ekf21Api, Deterministic) {
  const SimResult sim = simulate(simScenario("brisk"));
  Ekf21d a, b;
  for (std::size_t i = 0; i < 3000; ++i) {
    const auto& s = sim.imu[i];
    a.update(s.gyr_body, s.acc_body, s.mag_body, i ? 0.01 : 0.0);
    b.update(s.gyr_body, s.acc_body, s.mag_body, i ? 0.01 : 0.0);
    ASSERT_EQ(a.quaternion().coeffs(), b.quaternion().coeffs());
  }
}

TEST(Ekf21Api, StateRoundTripSplitsARunExactly) {
  const SimResult sim = simulate(simScenario("brisk"));
  Ekf21d whole, first;
  const std::size_t half = 2500, n = 5000;
  for (std::size_t i = 0; i < n; ++i) {
    const auto& s = sim.imu[i];
    whole.update(s.gyr_body, s.acc_body, s.mag_body, i ? 0.01 : 0.0);
    if (i < half) first.update(s.gyr_body, s.acc_body, s.mag_body, i ? 0.01 : 0.0);
  }
  Ekf21d second;
  second.setState(first.getState());
  for (std::size_t i = half; i < n; ++i) {
    const auto& s = sim.imu[i];
    second.update(s.gyr_body, s.acc_body, s.mag_body, 0.01);
  }
  EXPECT_EQ(whole.quaternion().coeffs(), second.quaternion().coeffs());
  EXPECT_EQ(whole.covariance(), second.covariance());
}

// Time stamps with a fixed number of decimals give intervals that differ in their last bits; the
// coefficients cached per dt must follow them, and setParams() must drop every cached set: a filter
// whose parameters change mid-run equals, to the last bit, a fresh filter with the new parameters
// continuing from its state.
TEST(Ekf21Api, JitteredDtAndSetParamsMatchAFreshFilterExactly) {
  const SimResult sim = simulate(simScenario("brisk"));
  const double jitter[3] = {0.01, std::nextafter(0.01, 1.0), std::nextafter(0.01, 0.0)};
  auto dtAt = [&](std::size_t i) { return i == 0 ? 0.0 : jitter[(i * 7) % 11 % 3]; };
  Ekf21Params changed;
  changed.acc_lowpass_tau = 0.5;
  changed.rest_filter_tau = 0.2;
  changed.mag_noise = 4.0;
  changed.acc_noise = 0.7;
  const std::size_t half = 2500, n = 5000;
  Ekf21d whole;
  Ekf21State<double> at_half;
  for (std::size_t i = 0; i < half; ++i) {
    const auto& s = sim.imu[i];
    whole.update(s.gyr_body, s.acc_body, s.mag_body, dtAt(i));
  }
  at_half = whole.getState();
  whole.setParams(changed);
  Ekf21d fresh(changed);
  fresh.setState(at_half);
  for (std::size_t i = half; i < n; ++i) {
    const auto& s = sim.imu[i];
    whole.update(s.gyr_body, s.acc_body, s.mag_body, dtAt(i));
    fresh.update(s.gyr_body, s.acc_body, s.mag_body, dtAt(i));
    ASSERT_EQ(whole.quaternion().coeffs(), fresh.quaternion().coeffs()) << "sample " << i;
  }
  EXPECT_EQ(whole.covariance(), fresh.covariance());
  EXPECT_GT(whole.diagnostics().still_samples, 0u);  // the rest update (r_rest, lp_var_factor) took part
}

TEST(Ekf21Api, BatchEqualsPerSample) {
  const SimResult sim = simulate(simScenario("brisk"));
  const std::size_t n = 2000;
  std::vector<double> gyr, acc, mag, t;
  for (std::size_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      gyr.push_back(sim.imu[i].gyr_body(k));
      acc.push_back(sim.imu[i].acc_body(k));
      mag.push_back(sim.imu[i].mag_body(k));
    }
    t.push_back(sim.imu[i].t);
  }
  std::vector<double> quat(4 * n), bias(3 * n);
  std::vector<std::uint32_t> flags(n);
  Ekf21d fb;
  Ekf21BatchInput<double> in{gyr, acc, mag, t, 0.0};
  Ekf21BatchOutput<double> out;
  out.quat = quat;
  out.bias_gyr = bias;
  out.flags = flags;
  fb.updateBatch(in, out);
  Ekf21d fs;
  for (std::size_t i = 0; i < n; ++i) {
    fs.update(sim.imu[i].gyr_body, sim.imu[i].acc_body, sim.imu[i].mag_body, i ? t[i] - t[i - 1] : 0.0);
    const Quatd q = fs.quaternion();
    ASSERT_EQ(quat[4 * i], q.w());
    ASSERT_EQ(quat[4 * i + 3], q.z());
    ASSERT_EQ(bias[3 * i + 1], fs.gyrBias()(1));
    ASSERT_EQ(flags[i], fs.flags());
  }
  // size mismatch is an error, not a crash
  std::vector<double> short_acc(3 * n - 3);
  Ekf21BatchInput<double> bad{gyr, short_acc, mag, t, 0.0};
  EXPECT_THROW(fb.updateBatch(bad, out), std::invalid_argument);
}

TEST(Ekf21Api, RejectsNonFiniteAndBadDt) {
  Ekf21d f;
  const Vec3d acc(0, 0, 9.81), mag(0, 25, -43);
  for (int i = 0; i < 200; ++i) f.update(Vec3d::Zero(), acc, mag, i ? 0.01 : 0.0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(f.update(Vec3d(nan, 0, 0), acc, mag, 0.01) & kFlagRejected);
  // the rejected sample's acc and mag readings are used by the next one (held)
  EXPECT_FALSE(f.update(Vec3d::Zero(), nullptr, nullptr, 0.01) & (kFlagNoMag | kFlagAccSkipped));
  // a non-finite magnetometer only skips the magnetometer correction
  const auto fm = f.update(Vec3d::Zero(), acc, Vec3d(0, std::numeric_limits<double>::infinity(), 0), 0.01);
  EXPECT_FALSE(fm & kFlagRejected);
  EXPECT_TRUE(fm & kFlagNoMag);
  const auto before = f.getState();
  EXPECT_TRUE(f.update(Vec3d::Zero(), acc, mag, 0.0) & kFlagRejected);
  EXPECT_TRUE(f.update(Vec3d::Zero(), acc, mag, -0.01) & kFlagRejected);
  EXPECT_EQ(f.getState().q_earth_body.coeffs(), before.q_earth_body.coeffs());
  EXPECT_EQ(f.covariance(), before.P);
  // zero acceleration: the acc update is skipped, the time update still runs
  const auto fl = f.update(Vec3d(0.1, 0, 0), Vec3d::Zero(), mag, 0.01);
  EXPECT_TRUE(fl & kFlagAccSkipped);
  EXPECT_FALSE(fl & kFlagRejected);
  EXPECT_TRUE(f.quaternion().coeffs().allFinite());
}

TEST(Ekf21Api, Covariance21IsSymmetricPositive) {
  const SimResult sim = simulate(simScenario("brisk"));
  Ekf21d f;
  for (std::size_t i = 0; i < 3000; ++i) {
    const auto& s = sim.imu[i];
    f.update(s.gyr_body, s.acc_body, s.mag_body, i ? 0.01 : 0.0);
  }
  const auto S = f.covariance21();
  EXPECT_LT((S - S.transpose()).norm(), 1e-12 * S.norm());
  Eigen::SelfAdjointEigenSolver<Ekf21d::Mat21> es(S);
  EXPECT_GT(es.eigenvalues().minCoeff(), 0.0);
  const auto x = f.state21();
  EXPECT_EQ(x.segment<3>(6), f.gyrBias());
  EXPECT_EQ(x.segment<3>(3), f.rate());
}

TEST(Ekf21Api, ExplicitInitialOrientationIsUsed) {
  Ekf21d f;
  const Quatd q0 = Quatd(0.85, 0.03, 0.05, 0.02).normalized();
  f.setInitialOrientation(q0);
  const Vec3d acc(0, 0, 9.81), mag(0, 25, -43);
  f.update(Vec3d::Zero(), acc, mag, 0.0);
  EXPECT_LT(angleBetween(f.quaternion(), q0), 1e-12);
  // and converges towards the measured (identity) orientation afterwards
  for (int i = 0; i < 6000; ++i) f.update(Vec3d::Zero(), acc, mag, 0.01);
  EXPECT_LT(angleBetween(f.quaternion(), Quatd::Identity()), 2.0 * kD2R);
}

// ---------------------------------------------------------------------------------------------
// Robustness of single samples and of the state.

TEST(Ekf21Robust, DivergenceGuardReinitialises) {
  Ekf21d f;
  const Vec3d acc(0, 0, 9.81), mag(0, 25, -43);
  for (int i = 0; i < 300; ++i) f.update(Vec3d::Zero(), acc, mag, i ? 0.01 : 0.0);
  auto s = f.getState();
  s.P(4, 4) = std::numeric_limits<double>::quiet_NaN();
  f.setState(s);
  const auto fl = f.update(Vec3d::Zero(), acc, mag, 0.01);
  EXPECT_TRUE(fl & kFlagReinitialised);
  EXPECT_TRUE(f.covariance().allFinite());
  EXPECT_LT(f.eulerRad().norm(), 1e-3);
  s = f.getState();
  s.P(0, 0) = -1.0;  // negative variance
  f.setState(s);
  EXPECT_TRUE(f.update(Vec3d::Zero(), acc, mag, 0.01) & kFlagReinitialised);
}

TEST(Ekf21Robust, QuaternionStaysUnit) {
  const SimResult sim = simulate(simScenario("brisk"));
  Ekf21d f;
  double worst = 0;
  for (std::size_t i = 0; i < sim.imu.size(); ++i) {
    const auto& s = sim.imu[i];
    f.update(s.gyr_body, s.acc_body, s.mag_body, i ? 0.01 : 0.0);
    worst = std::max(worst, std::abs(f.getState().q_earth_body.norm() - 1.0));
  }
  EXPECT_LT(worst, 1e-12);
}

// The diagnostics struct decodes the last sample's flags and counts what happened; the counts
// survive an automatic re-initialisation and are cleared by reset().
TEST(Ekf21Robust, DiagnosticsDecodeAndCount) {
  Ekf21Params p;
  p.gyr_range = 2.0;
  Ekf21d f(p);
  const Vec3d acc(0, 0, 9.81), mag(0, 25, -43);
  for (int i = 0; i < 300; ++i) f.update(Vec3d::Zero(), acc, mag, i ? 0.01 : 0.0);
  auto d = f.diagnostics();
  EXPECT_TRUE(d.still);  // 3 s still: rest detected
  EXPECT_FALSE(d.initialising);
  EXPECT_EQ(d.samples, 300u);
  EXPECT_GT(d.still_samples, 100u);
  EXPECT_EQ(d.rejected_samples, 0u);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  f.update(Vec3d(nan, 0, 0), acc, mag, 0.01);
  d = f.diagnostics();
  EXPECT_TRUE(d.rejected);
  EXPECT_EQ(d.flags & kFlagRejected, std::uint32_t(kFlagRejected));
  EXPECT_EQ(d.rejected_samples, 1u);
  f.update(Vec3d(2.5, 0, 0), acc, mag, 0.01);
  EXPECT_TRUE(f.diagnostics().gyr_saturated);
  f.update(Vec3d::Zero(), acc, mag, 0.5);
  EXPECT_TRUE(f.diagnostics().gap);
  f.update(Vec3d::Zero(), acc, Vec3d(0, 60, -80), 0.01);  // field far off its reference
  d = f.diagnostics();
  EXPECT_TRUE(d.mag_disturbed);
  EXPECT_GE(d.nis_acc, 0.0);
  f.update(Vec3d::Zero(), acc, mag, 5.0);  // beyond max_dt: a gap, propagated
  d = f.diagnostics();
  EXPECT_TRUE(d.gap);
  EXPECT_FALSE(d.reinitialised);
  auto broken = f.getState();  // a diverged state: automatic re-initialisation at the next sample
  broken.P(0, 0) = std::numeric_limits<double>::quiet_NaN();
  f.setState(broken);
  f.update(Vec3d::Zero(), acc, mag, 0.01);
  d = f.diagnostics();
  EXPECT_TRUE(d.reinitialised);
  EXPECT_EQ(d.reinitialisations, 1u);
  EXPECT_EQ(d.rejected_samples, 1u);  // kept across the re-initialisation
  EXPECT_EQ(d.gyr_saturated_samples, 1u);
  EXPECT_EQ(d.gap_samples, 2u);
  EXPECT_EQ(d.samples, 306u);
  f.reset();
  d = f.diagnostics();
  EXPECT_EQ(d.samples, 0u);
  EXPECT_EQ(d.rejected_samples + d.reinitialisations + d.still_samples, 0u);
}

// A tilt far off the accelerometer for tilt_reset_time is re-initialised from it (heading kept);
// without the re-acquisition the gated update takes much longer to remove it.
TEST(Ekf21Robust, SustainedTiltInconsistencyReinitialisesTilt) {
  const Vec3d acc(0, 0, 9.81), mag(0, 25, -43);  // level, facing north
  auto run = [&](double reset_deg, int* reinit_at) {
    Ekf21Params p;
    p.tilt_reset_deg = reset_deg;
    Ekf21d f(p);
    for (int i = 0; i < 300; ++i) f.update(Vec3d::Zero(), acc, mag, i ? 0.01 : 0.0);
    // Corrupt the state: 60° of roll (as a glitch or a wrong setState would).
    auto s = f.getState();
    s.q_earth_body = Quatd(Eigen::AngleAxisd(60.0 * kD2R, Vec3d::UnitY())) * s.q_earth_body;
    f.setState(s);
    *reinit_at = -1;
    for (int i = 0; i < 800; ++i) {  // 8 s, still
      const auto fl = f.update(Vec3d::Zero(), acc, mag, 0.01);
      if ((fl & kFlagReinitialised) && *reinit_at < 0) *reinit_at = i;
    }
    // inclination error: the angle between the estimated and the true vertical (body frame)
    const Vec3d up_est = f.quaternion().conjugate() * Vec3d::UnitZ();
    std::printf("  tilt reset %.0f deg: total error %.2f deg, inclination %.2f deg\n", reset_deg,
                angleBetween(f.quaternion(), Quatd::Identity()) / kD2R,
                std::acos(std::clamp(up_est.z(), -1.0, 1.0)) / kD2R);
    return std::acos(std::clamp(up_est.z(), -1.0, 1.0));
  };
  int at_on = 0, at_off = 0;
  const double err_on = run(30.0, &at_on), err_off = run(0.0, &at_off);
  std::printf(
      "60 deg tilt error, inclination after 8 s: %.2f deg with re-acquisition (at sample %d), %.2f deg "
      "without\n",
      err_on / kD2R, at_on, err_off / kD2R);
  EXPECT_GE(at_on, 300);  // after tilt_reset_time (3 s) and the earth-frame low-pass lag, not before
  EXPECT_LE(at_on, 450);
  EXPECT_LT(err_on, 1.0 * kD2R);
  EXPECT_EQ(at_off, -1);
  EXPECT_GT(err_off, 2.0 * err_on);
}

TEST(Ekf21Robust, GyroSaturationGapsAndLongGaps) {
  Ekf21Params p;
  p.gyr_range = 2.0;
  Ekf21d f(p);
  const Vec3d acc(0, 0, 9.81), mag(0, 25, -43);
  for (int i = 0; i < 300; ++i) f.update(Vec3d::Zero(), acc, mag, i ? 0.01 : 0.0);
  EXPECT_TRUE(f.update(Vec3d(2.0, 0, 0), acc, mag, 0.01) & kFlagGyrSaturated);
  EXPECT_FALSE(f.update(Vec3d(1.0, 0, 0), acc, mag, 0.01) & kFlagGyrSaturated);
  const auto gap = f.update(Vec3d::Zero(), acc, mag, 0.5);  // 50 periods: propagated, flagged
  EXPECT_TRUE(gap & kFlagGap);
  EXPECT_FALSE(gap & kFlagReinitialised);
  const Vec3d bias = f.gyrBias();
  const auto big = f.update(Vec3d::Zero(), acc, mag, 5.0);  // beyond max_dt: variance grows, biases kept
  EXPECT_TRUE(big & kFlagGap);
  EXPECT_FALSE(big & kFlagReinitialised);
  EXPECT_LT((f.gyrBias() - bias).norm(), 1e-4);
  EXPECT_TRUE(f.quaternion().coeffs().allFinite());
}

// gyr_latency predicts the output along the unbiased rate and leaves the state alone.
TEST(Ekf21Latency, OutputIsPredictedStateIsNot) {
  const SimResult sim = simulate(simScenario("brisk"));
  Ekf21Params p0, p1;
  p0.gyr_latency = 0.0;
  p1.gyr_latency = 0.004;
  Ekf21d f0(p0), f1(p1);
  for (std::size_t i = 0; i < 1500; ++i) {
    const auto& s = sim.imu[i];
    const double dt = i == 0 ? 0.0 : 1.0 / sim.config.rate_hz;
    f0.update(s.gyr_body, s.acc_body, s.mag_body, dt);
    f1.update(s.gyr_body, s.acc_body, s.mag_body, dt);
  }
  // same state (the prediction is output-only) ...
  EXPECT_EQ(f0.getState().q_earth_body.coeffs(), f1.getState().q_earth_body.coeffs());
  EXPECT_EQ(f0.getState().P, f1.getState().P);
  // ... latency 0 outputs the state; 4 ms outputs it rotated by exp(ω · 4 ms)
  const Quatd q = f0.getState().q_earth_body;
  EXPECT_LT(f0.quaternion().angularDistance(q), 1e-12);
  const Vec3d w = f1.rate();
  ASSERT_GT(w.norm(), 0.3);
  const Quatd predicted = (q * expQuat<double>(w * 0.004)).normalized();
  EXPECT_LT(f1.quaternion().angularDistance(predicted), 1e-12);
  EXPECT_NEAR(f1.quaternion().angularDistance(q), w.norm() * 0.004, 1e-9);
  // the NED output is the same prediction in the other frame
  Ekf21Params pn = p1;
  pn.frame = Frame::NED;
  Ekf21d fn(pn);
  fn.setState(f1.getState());
  EXPECT_LT(fn.quaternion().angularDistance(enuToNed(f1.quaternion())), 1e-12);
}

// A gyroscope that lags by τ leaves the integrated orientation behind by about |ω| τ; predicting
// the output by the lag takes most of that back (the physics behind the BROAD default).
TEST(Ekf21Latency, CompensatesADelayedGyroscope) {
  SimResult sim = simulate(simScenario("brisk"));
  const std::size_t d = 2;  // samples of lag: 20 ms at 100 Hz
  for (std::size_t i = sim.imu.size() - 1; i >= d; --i) sim.imu[i].gyr_body = sim.imu[i - d].gyr_body;
  Ekf21Params p;
  p.gyr_latency = 0.0;
  const Errors e0 = runScenario<double>(sim, p, 10.0);
  p.gyr_latency = 0.02;
  const Errors e1 = runScenario<double>(sim, p, 10.0);
  EXPECT_LT(e1.total_rmse_deg, 0.6 * e0.total_rmse_deg) << e0.total_rmse_deg << " -> " << e1.total_rmse_deg;
  EXPECT_LT(e1.incl_rmse_deg, e0.incl_rmse_deg);
  std::printf("delayed gyroscope (20 ms): total %.3f deg -> %.3f deg with gyr_latency 20 ms\n",
              e0.total_rmse_deg, e1.total_rmse_deg);
}
