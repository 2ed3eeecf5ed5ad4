// Paper21 (the full 21-state model): consistency (NEES) on recordings simulated with exactly the
// filter's model, accuracy on the simulator's scenarios, the second step's effect, the API
// (batch, float, initialisation, bad input), that the per-sample update allocates nothing, and
// the AVX2+FMA covariance kernels (src/paper21_avx2.cpp) against the dense formulas they evaluate.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <numbers>
#include <random>
#include <vector>

#include "orient/paper21.hpp"
#include "orient/params_io.hpp"
#include "orient/simulate.hpp"
#include "paper21_kernels.hpp"

namespace {
std::atomic<long> g_allocations{0};
std::atomic<bool> g_counting{false};
void* countedAlloc(std::size_t n) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  void* p = std::malloc(n == 0 ? 1 : n);
  if (!p) throw std::bad_alloc();
  return p;
}
}  // namespace

void* operator new(std::size_t n) { return countedAlloc(n); }
void* operator new[](std::size_t n) { return countedAlloc(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

using namespace orient;
using Vec3d = Vec3<double>;
using Quatd = Quat<double>;

namespace {

constexpr double kD2R = std::numbers::pi / 180.0;

// ---- a recording simulated with the filter's own model ------------------------------------------
struct MatchedModel {
  double rate_hz = 100, duration = 20;
  double gyr_noise = 0.005, rate_noise = 0.3;  // rad/s/√Hz, rad/s²/√Hz
  double acc_noise = 0.05, lin_sigma = 0.5, lin_tau = 0.5;
  double mag_noise = 0.2, field_norm = 50, dip_deg = 60;
  double bg_sigma0 = 0.01, ba_sigma0 = 0.05, bm_sigma0 = 2.0;
  double bg_rw = 1e-4, ba_rw = 1e-4, bm_rw = 0.01;
  double q0_sigma = 0.05;  // rad
};

Ekf21Params matchedParams(const MatchedModel& m) {
  Ekf21Params p;
  p.gyr_bias_rw = m.bg_rw;
  p.gyr_bias_sigma0 = m.bg_sigma0;
  p.acc_bias_rw = m.ba_rw;
  p.acc_bias_sigma0 = m.ba_sigma0;
  p.mag_bias_rw = m.bm_rw;
  p.mag_bias_sigma0 = m.bm_sigma0;
  p.dip_deg = m.dip_deg;
  p.field_norm = m.field_norm;
  p.gyr_latency = 0;
  p.covariance_inflation = false;
  p.mag_heading_only = false;  // the full Jacobian: the model as simulated
  return p;
}

Paper21Params matchedParams21(const MatchedModel& m) {
  Paper21Params q;
  q.p21_gyr_noise = m.gyr_noise;
  q.p21_rate_noise = m.rate_noise;
  q.p21_acc_noise = m.acc_noise;
  q.p21_lin_acc_sigma = m.lin_sigma;
  q.p21_lin_acc_tau = m.lin_tau;
  q.p21_mag_noise = m.mag_noise;
  q.p21_field_rw = 1e-6;
  return q;
}

struct NeesRun {
  std::vector<double> nees_eta, nees_full;
  long acc_inflated = 0, mag_inflated = 0, updates = 0;
};

// One Monte-Carlo run: truth drawn from the model (initial errors from the filter's prior), the
// filter started at the perturbed orientation, NEES of η and of the whole 21-vector per sample.
NeesRun runMatched(const MatchedModel& m, std::uint64_t seed, bool inflation) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  auto randn3 = [&] { return Vec3d(n01(rng), n01(rng), n01(rng)); };
  const double dt = 1.0 / m.rate_hz;
  const double g = 9.81;
  Quatd q = expQuat(Vec3d(randn3() * 1.0));
  Vec3d w = Vec3d::Zero(), bg = randn3() * m.bg_sigma0, a = randn3() * m.lin_sigma,
        ba = randn3() * m.ba_sigma0, bm = randn3() * m.bm_sigma0;
  const double d = m.dip_deg * kD2R;
  // the filter's m starts at the given field with variance 1e-4 µT² (paper21.cpp): so does the truth
  const Vec3d mn = Vec3d(0, m.field_norm * std::cos(d), -m.field_norm * std::sin(d)) + randn3() * 0.01;
  Ekf21Params p = matchedParams(m);
  p.covariance_inflation = inflation;
  Paper21d f(p, matchedParams21(m));
  const Vec3d eta0 = randn3() * m.q0_sigma;
  f.setInitialOrientation(expQuat(eta0) * q, m.q0_sigma);
  const double phi_l = std::exp(-dt / m.lin_tau);
  NeesRun out;
  const long n = static_cast<long>(m.duration * m.rate_hz);
  for (long k = 0; k < n; ++k) {
    if (k > 0) {
      w += randn3() * (m.rate_noise * std::sqrt(dt));
      bg += randn3() * (m.bg_rw * std::sqrt(dt));
      a = phi_l * a + randn3() * (m.lin_sigma * std::sqrt(1 - phi_l * phi_l));
      ba += randn3() * (m.ba_rw * std::sqrt(dt));
      bm += randn3() * (m.bm_rw * std::sqrt(dt));
      q = (q * expQuat(Vec3d(w * dt))).normalized();
    }
    const Mat3<double> Rt = q.toRotationMatrix().transpose();
    const Vec3d yg = w + bg + randn3() * (m.gyr_noise / std::sqrt(dt));
    const Vec3d ya = Rt * (a + Vec3d(0, 0, g)) + ba + randn3() * (m.acc_noise / std::sqrt(dt));
    const Vec3d ym = Rt * mn + bm + randn3() * (m.mag_noise / std::sqrt(dt));
    const std::uint32_t fl = f.update(yg, ya, ym, k == 0 ? 0.0 : dt);
    if (k == 0) continue;
    out.updates += 1;
    if (fl & kFlagAccInflated) out.acc_inflated += 1;
    if (fl & kFlagMagInflated) out.mag_inflated += 1;
    Eigen::Matrix<double, 21, 1> e;
    e.segment<3>(0) = logQuat(q * f.quaternion().conjugate());  // q = exp(η/2) ⊗ q̃
    e.segment<3>(3) = w - f.rate();
    e.segment<3>(6) = bg - f.gyrBias();
    e.segment<3>(9) = a - f.linAccEarth();
    e.segment<3>(12) = ba - f.accBias();
    e.segment<3>(15) = mn - f.fieldEarth();
    e.segment<3>(18) = bm - f.magBias();
    const auto& P = f.covariance21();
    const Mat3<double> Pe = P.block<3, 3>(0, 0);
    out.nees_eta.push_back(e.segment<3>(0).dot(Pe.ldlt().solve(e.segment<3>(0))));
    out.nees_full.push_back(e.dot(P.ldlt().solve(e)));
  }
  return out;
}

// χ²(k) quantile by the Wilson–Hilferty approximation (relative error < 1e-3 for k ≥ 3 at these p).
double chi2Quantile(double k, double z) {
  const double c = 2.0 / (9.0 * k);
  const double t = 1.0 - c + z * std::sqrt(c);
  return k * t * t * t;
}

void errorAngles(const Quatd& q, const Quatd& r, double* total, double* heading, double* incl) {
  const Quatd e = q * r.conjugate();
  *total = 2 * std::acos(std::min(1.0, std::abs(e.w())));
  *heading = 2 * std::atan(std::abs(e.z() / e.w()));
  *incl = 2 * std::acos(std::min(1.0, std::sqrt(e.w() * e.w() + e.z() * e.z())));
}

struct Scores {
  double total = 0, heading = 0, incl = 0;  // RMSE, deg
};

template <typename Filter>
Scores score(Filter& f, const SimResult& sim, double t_from, double t_to = 1e300) {
  double st = 0, sh = 0, si = 0;
  long n = 0;
  const double dt = 1.0 / sim.config.rate_hz;
  for (std::size_t i = 0; i < sim.imu.size(); ++i) {
    const auto& s = sim.imu[i];
    f.update(s.gyr_body, s.acc_body, s.mag_body, i == 0 ? 0.0 : dt);
    if (s.t < t_from || s.t > t_to) continue;
    double t, h, in;
    errorAngles(f.quaternion(), sim.truth[i].q_earth_body, &t, &h, &in);
    st += t * t;
    sh += h * h;
    si += in * in;
    ++n;
  }
  return {std::sqrt(st / n) / kD2R, std::sqrt(sh / n) / kD2R, std::sqrt(si / n) / kD2R};
}

// The simulator's sensor noise (simulate.hpp: white noise densities, constant biases) as the
// filter's; the motion (sums of sinusoids) is covered by the rate random walk.
std::pair<Ekf21Params, Paper21Params> simParams(const SimConfig& c) {
  Ekf21Params p;
  p.gyr_latency = 0;
  p.mag_heading_only = false;
  Paper21Params q;
  q.p21_gyr_noise = c.gyr_noise;
  q.p21_acc_noise = c.acc_noise;
  q.p21_mag_noise = c.mag_noise;
  q.p21_rate_noise = 3.0;
  q.p21_lin_acc_sigma = 0.2;
  q.p21_lin_acc_tau = 0.2;
  return {p, q};
}

}  // namespace

// ---------------------------------------------------------------------------------------------

TEST(Paper21Consistency, NeesWithinChiSquareBounds) {
  const MatchedModel m;
  const int runs = 24;
  std::vector<NeesRun> rs;
  for (int r = 0; r < runs; ++r) rs.push_back(runMatched(m, 1000 + r, false));
  const std::size_t K = rs[0].nees_eta.size();
  // Monte-Carlo mean NEES per time step: runs·NEES is χ²(runs·dof) when the filter is consistent.
  const double lo3 = chi2Quantile(3.0 * runs, -1.95996) / runs,
               hi3 = chi2Quantile(3.0 * runs, 1.95996) / runs;
  const double lo21 = chi2Quantile(21.0 * runs, -1.95996) / runs,
               hi21 = chi2Quantile(21.0 * runs, 1.95996) / runs;
  long in3 = 0, in21 = 0;
  double mean3 = 0, mean21 = 0;
  for (std::size_t k = 0; k < K; ++k) {
    double a = 0, b = 0;
    for (const auto& r : rs) {
      a += r.nees_eta[k];
      b += r.nees_full[k];
    }
    a /= runs;
    b /= runs;
    mean3 += a;
    mean21 += b;
    in3 += (a >= lo3 && a <= hi3) ? 1 : 0;
    in21 += (b >= lo21 && b <= hi21) ? 1 : 0;
  }
  mean3 /= double(K);
  mean21 /= double(K);
  const double frac3 = double(in3) / double(K), frac21 = double(in21) / double(K);
  std::printf(
      "NEES (%d runs x %zu samples): orientation mean %.3f (dof 3), %.1f %% of steps in [%.2f, %.2f]; "
      "full state mean %.2f (dof 21), %.1f %% in [%.2f, %.2f]\n",
      runs, K, mean3, 100 * frac3, lo3, hi3, mean21, 100 * frac21, lo21, hi21);
  EXPECT_GT(mean3, lo3);
  EXPECT_LT(mean3, hi3);
  EXPECT_GT(mean21, lo21);
  EXPECT_LT(mean21, hi21);
  EXPECT_GE(frac3, 0.9);
  EXPECT_GE(frac21, 0.9);
}

TEST(Paper21Consistency, SecondStepRarelyFiresOnConsistentData) {
  // Gate = χ²(3) 99 % quantile: on data that follow the model, about 1 % of the updates inflate.
  const MatchedModel m;
  long upd = 0, acc = 0, mag = 0;
  for (int r = 0; r < 6; ++r) {
    const NeesRun x = runMatched(m, 2000 + r, true);
    upd += x.updates;
    acc += x.acc_inflated;
    mag += x.mag_inflated;
  }
  const double fa = double(acc) / upd, fm = double(mag) / upd;
  std::printf("second step on consistent data: acc %.2f %%, mag %.2f %% of updates\n", 100 * fa, 100 * fm);
  EXPECT_LT(fa, 0.025);
  EXPECT_LT(fm, 0.025);
  EXPECT_GT(fa + fm, 0.0);  // the gate is reachable
}

TEST(Paper21Scenario, BriskMotionWithBiases) {
  const SimResult sim = simulate(simScenario("brisk"));
  auto [p, q] = simParams(sim.config);
  Paper21d f(p, q);
  const Scores s = score(f, sim, 10.0);
  std::printf("brisk: total %.3f heading %.3f inclination %.3f deg\n", s.total, s.heading, s.incl);
  EXPECT_LT(s.total, 1.0);
  EXPECT_LT((f.magBias() - sim.truth.back().bias_mag).norm(), 1.0);
}

TEST(SecondStep, KeepsTiltThroughTranslationBursts) {
  // 2, 5 and 10 g bursts with paper21 (preset paper) told the sensor's true noise densities (the
  // paper's premise): a burst's innovations are far outside S, the second step scales R by d²/c and
  // the tilt stays; the one-step filter follows the bursts' specific force. Measured over seeds 1–5
  // (orient simulate --scenario bursts): two-step 1.1–1.9°, one-step 10–34° total RMSE.
  const SimResult sim = simulate(simScenario("bursts"));
  const SimConfig& c = sim.config;
  Ekf21Params p;
  Paper21Params q;
  applyPreset(p, q, "paper");
  q.p21_gyr_noise = c.gyr_noise;
  q.p21_acc_noise = c.acc_noise;
  q.p21_mag_noise = c.mag_noise;
  Paper21d two(p, q);
  const double s2 = score(two, sim, 1.0).total;
  p.covariance_inflation = false;
  Paper21d one(p, q);
  const double s1 = score(one, sim, 1.0).total;
  std::printf("bursts, preset paper: two-step %.2f, one-step %.2f deg total RMSE\n", s2, s1);
  EXPECT_LT(s2, 2.5);
  EXPECT_LT(s2, 0.25 * s1);
}

TEST(SecondStep, NeverFiresOnTheCompactDefaultsInBursts) {
  // The compact model's default noise allowances (acc_noise 0.5 m/s²/√Hz, the earth-frame low-pass)
  // keep even 10 g bursts inside the gate: one-step and two-step are the same filter there
  // (docs/paper21.md, "The second step").
  const SimResult sim = simulate(simScenario("bursts"));
  Ekf21Params p;
  Ekf21d two(p);
  p.covariance_inflation = false;
  Ekf21d one(p);
  const double dt = 1.0 / sim.config.rate_hz;
  for (std::size_t i = 0; i < sim.imu.size(); ++i) {
    const auto& s = sim.imu[i];
    two.update(s.gyr_body, s.acc_body, s.mag_body, i == 0 ? 0.0 : dt);
    one.update(s.gyr_body, s.acc_body, s.mag_body, i == 0 ? 0.0 : dt);
  }
  EXPECT_EQ(toWxyz(two.quaternion()), toWxyz(one.quaternion()));
}

TEST(Paper21Scenario, ShakingIsModelledAsLinearAcceleration) {
  // 4 m/s² shaking: the linear-acceleration state takes it up (its estimate follows the truth), so
  // the tilt stays.
  const SimResult sim = simulate(simScenario("shaking"));
  auto [p, q] = simParams(sim.config);
  q.p21_lin_acc_sigma = 3.0;
  q.p21_lin_acc_tau = 1.0;
  Paper21d f(p, q);
  double st = 0, se = 0;
  long n = 0;
  const double dt = 1.0 / sim.config.rate_hz;
  for (std::size_t i = 0; i < sim.imu.size(); ++i) {
    const auto& s = sim.imu[i];
    f.update(s.gyr_body, s.acc_body, s.mag_body, i == 0 ? 0.0 : dt);
    if (s.t < 35 || s.t > 60) continue;
    double t, h, in;
    errorAngles(f.quaternion(), sim.truth[i].q_earth_body, &t, &h, &in);
    st += in * in;
    se += (f.linAcc() - sim.truth[i].lin_acc_body).squaredNorm();
    ++n;
  }
  const double incl = std::sqrt(st / n) / kD2R, la = std::sqrt(se / n);
  std::printf("shaking: inclination RMSE %.3f deg, linear-acceleration RMSE %.3f m/s² (amplitude 4)\n", incl,
              la);
  EXPECT_LT(incl, 1.0);
  EXPECT_LT(la, 0.5);
}

TEST(Paper21Scenario, MagneticDisturbanceSecondStepHelps) {
  // 20 µT (40 % of the field) for 20 s: the magnetometer's R-inflation (second step) bounds the
  // pull of each disturbed sample, but a disturbance this long still drags the heading: the
  // two-step filter is better than the one-step one, not immune (the compact model rejects such a
  // field instead, an addition beyond the paper).
  const SimResult sim = simulate(simScenario("magdist"));
  auto [p, q] = simParams(sim.config);
  Paper21d two(p, q);
  p.covariance_inflation = false;
  Paper21d one(p, q);
  const Scores s2 = score(two, sim, 40.0, 70.0), s1 = score(one, sim, 40.0, 70.0);
  std::printf("magdist 40-70 s heading RMSE: two-step %.3f deg, one-step %.3f deg\n", s2.heading, s1.heading);
  EXPECT_LT(s2.heading, 0.95 * s1.heading);
}

TEST(Paper21Scenario, StillNoiseReductionOfTheStates) {
  // On a still recording the rate, linear-acceleration and field states are filtered estimates:
  // their sample-to-sample variance is far below that of the raw samples.
  SimConfig c = simScenario("still");
  c.duration = 30;
  const SimResult sim = simulate(c);
  auto [p, q] = simParams(c);
  q.p21_rate_noise = 0.01;
  q.p21_lin_acc_sigma = 0.02;
  Paper21d f(p, q);
  double vg = 0, vw = 0, va = 0, vl = 0;
  long n = 0;
  const double dt = 1.0 / c.rate_hz;
  for (std::size_t i = 0; i < sim.imu.size(); ++i) {
    const auto& s = sim.imu[i];
    f.update(s.gyr_body, s.acc_body, s.mag_body, i == 0 ? 0.0 : dt);
    if (s.t < 10) continue;
    vg += (s.gyr_body - sim.truth[i].bias_gyr).squaredNorm();
    vw += f.rate().squaredNorm();
    const Vec3d raw_lin = s.acc_body - sim.truth[i].bias_acc -
                          sim.truth[i].q_earth_body.toRotationMatrix().transpose() * Vec3d(0, 0, 9.81);
    va += raw_lin.squaredNorm();
    vl += f.linAcc().squaredNorm();
    ++n;
  }
  const double dg = 10 * std::log10(vg / vw), da = 10 * std::log10(va / vl);
  std::printf("still: power reduction rate %.1f dB, linear acceleration %.1f dB\n", dg, da);
  EXPECT_GT(dg, 10.0);
  EXPECT_GT(da, 10.0);
}

TEST(Paper21Api, InitialisesLevelNorthFacingToZero) {
  Ekf21Params p;
  p.gyr_latency = 0;
  Paper21d f(p);
  const double d = 60 * kD2R;
  const Vec3d acc(0, 0, 9.81), mag(0, 50 * std::cos(d), -50 * std::sin(d));
  for (int i = 0; i < 300; ++i) f.update(Vec3d::Zero(), acc, mag, i == 0 ? 0.0 : 0.01);
  const Vec3d e = f.eulerRad();
  EXPECT_EQ(f.flags() & kFlagInitialising, 0u);
  EXPECT_NEAR(e(0), 0, 1e-6);
  EXPECT_NEAR(e(1), 0, 1e-6);
  EXPECT_NEAR(e(2), 0, 1e-6);
  EXPECT_NEAR(f.field()(1), 50 * std::cos(d), 1e-6);
}

TEST(Paper21Api, BatchEqualsPerSampleAndFloatFollowsDouble) {
  const SimResult sim = simulate(simScenario("brisk"));
  const std::size_t n = sim.imu.size();
  std::vector<double> g(3 * n), a(3 * n), m(3 * n), quat(4 * n), rate(3 * n);
  std::vector<float> gf(3 * n), af(3 * n), mf(3 * n), quatf(4 * n);
  for (std::size_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      g[3 * i + k] = sim.imu[i].gyr_body(k);
      a[3 * i + k] = sim.imu[i].acc_body(k);
      m[3 * i + k] = sim.imu[i].mag_body(k);
      gf[3 * i + k] = float(g[3 * i + k]);
      af[3 * i + k] = float(a[3 * i + k]);
      mf[3 * i + k] = float(m[3 * i + k]);
    }
  }
  const double dt = 1.0 / sim.config.rate_hz;
  Paper21d batch, single;
  Ekf21BatchOutput<double> out;
  out.quat = quat;
  out.rate_body = rate;
  batch.updateBatch({g, a, m, {}, dt}, out);
  double max_diff = 0;
  for (std::size_t i = 0; i < n; ++i) {
    single.update(sim.imu[i].gyr_body, sim.imu[i].acc_body, sim.imu[i].mag_body, i == 0 ? 0.0 : dt);
    const Quatd q = single.quaternion();
    max_diff = std::max({max_diff, std::abs(q.w() - quat[4 * i]), std::abs(q.z() - quat[4 * i + 3]),
                         std::abs(single.rate()(0) - rate[3 * i])});
  }
  EXPECT_EQ(max_diff, 0.0);
  Paper21f ff;
  Ekf21BatchOutput<float> outf;
  outf.quat = quatf;
  ff.updateBatch({gf, af, mf, {}, float(dt)}, outf);
  double worst = 0;
  for (std::size_t i = n / 10; i < n; ++i) {
    const Quatd qd(quat[4 * i], quat[4 * i + 1], quat[4 * i + 2], quat[4 * i + 3]);
    const Quatd qf(quatf[4 * i], quatf[4 * i + 1], quatf[4 * i + 2], quatf[4 * i + 3]);
    worst = std::max(worst, angleBetween(qd, qf));
  }
  std::printf("float vs double: largest difference %.4f deg\n", worst / kD2R);
  EXPECT_LT(worst / kD2R, 0.5);
  std::vector<double> short_acc(3);
  EXPECT_THROW(batch.updateBatch({g, short_acc, m, {}, dt}, out), std::invalid_argument);
}

TEST(Paper21Api, RejectsNonFiniteAndBadDt) {
  Paper21d f;
  const Vec3d acc(0, 0, 9.81), mag(0, 25, -43);
  for (int i = 0; i < 200; ++i) f.update(Vec3d::Zero(), acc, mag, i == 0 ? 0.0 : 0.01);
  const Quatd before = f.quaternion();
  EXPECT_NE(f.update(Vec3d(NAN, 0, 0), acc, mag, 0.01) & kFlagRejected, 0u);
  EXPECT_NE(f.update(Vec3d::Zero(), acc, mag, -0.01) & kFlagRejected, 0u);
  EXPECT_NE(f.update(Vec3d::Zero(), acc, Vec3d(0, INFINITY, 0), 0.01) & kFlagRejected, 0u);
  EXPECT_EQ(angleBetween(before, f.quaternion()), 0.0);
  EXPECT_NE(f.update(Vec3d::Zero(), acc, mag, 5.0) & kFlagReinitialised, 0u);
  EXPECT_TRUE(f.covariance21().allFinite());
}

TEST(Paper21Api, UpdateAllocatesNothing) {
  const SimResult sim = simulate(simScenario("brisk"));
  Paper21d fd;
  Paper21f ff;
  const double dt = 1.0 / sim.config.rate_hz;
  g_allocations.store(0);
  g_counting.store(true);
  for (std::size_t i = 0; i < sim.imu.size(); ++i) {
    const auto& s = sim.imu[i];
    fd.update(s.gyr_body, s.acc_body, s.mag_body, i == 0 ? 0.0 : dt);
    fd.update(s.gyr_body, s.acc_body, dt);
    ff.update(s.gyr_body.cast<float>(), s.acc_body.cast<float>(), s.mag_body.cast<float>(), float(dt));
  }
  g_counting.store(false);
  EXPECT_EQ(g_allocations.load(), 0);
}

// ---- the AVX2+FMA kernels (run only where the CPU has them) --------------------------------------
namespace {

template <typename T>
constexpr double tol() {
  return sizeof(T) == 8 ? 1e-12 : 2e-4;
}

#define REQUIRE_AVX2()                                                                                     \
  do {                                                                                                     \
    if (!detail::cpuHasAvx2Fma()) GTEST_SKIP() << "this CPU has no AVX2+FMA: only the portable path runs"; \
  } while (0)

template <typename T>
Eigen::Matrix<T, 21, 21> randomCovariance21(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Matrix<double, 21, 21> A;
  for (int i = 0; i < A.size(); ++i) A(i) = n(rng);
  const Eigen::Matrix<T, 21, 21> Pd =
      (A * A.transpose() + Eigen::Matrix<double, 21, 21>::Identity()).cast<T>();
  return T(0.5) * (Pd + Pd.transpose());  // symmetric to the last bit
}

template <typename T>
void checkCorrect21() {
  // Paper21's 21×21 covariance through the same update (odd row count: the last row in a scalar lane).
  using Mat21 = Eigen::Matrix<T, 21, 21>;
  using Mat213 = Eigen::Matrix<T, 21, 3>;
  std::mt19937 rng(9);
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.5, 2.0), v(-1.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    Eigen::Matrix<double, 21, 21> A;
    for (int i = 0; i < A.size(); ++i) A(i) = n(rng);
    const Mat21 Pd = (A * A.transpose() + Eigen::Matrix<double, 21, 21>::Identity()).cast<T>();
    const Mat21 P0 = T(0.5) * (Pd + Pd.transpose());
    Mat213 C;
    for (int i = 0; i < C.size(); ++i) C(i) = T(n(rng));
    Eigen::Matrix<T, 3, 3> L;
    L << T(u(rng)), 0, 0, T(v(rng)), T(u(rng)), 0, T(v(rng)), T(v(rng)), T(u(rng));
    const Eigen::Matrix<T, 3, 1> z(T(v(rng)), T(v(rng)), T(v(rng)));
    const Mat213 M = (L.template triangularView<Eigen::Lower>().solve(C.transpose())).transpose();
    const Eigen::Matrix<T, 21, 1> dx_ref = M * z;
    const Mat21 P_ref = P0 - M * M.transpose();
    Mat21 P = P0;
    Eigen::Matrix<T, 21, 1> dx;
    const T l[6] = {T(1) / L(0, 0), L(1, 0), T(1) / L(1, 1), L(2, 0), L(2, 1), T(1) / L(2, 2)};
    detail::correct21Avx2(P.data(), C.data(), l, z.data(), dx.data());
    const double scale = double(P0.cwiseAbs().maxCoeff());
    EXPECT_LE(double((P - P_ref).cwiseAbs().maxCoeff()), tol<T>() * scale) << "trial " << trial;
    EXPECT_LE(double((dx - dx_ref).cwiseAbs().maxCoeff()),
              tol<T>() * (1.0 + double(dx_ref.cwiseAbs().maxCoeff())));
    EXPECT_TRUE((P.array() == P.transpose().array()).all()) << "trial " << trial;
  }
}

TEST(Paper21Kernels, Correct21MatchesTheDenseFormulaAndStaysExactlySymmetric) {
  REQUIRE_AVX2();
  checkCorrect21<double>();
  checkCorrect21<float>();
}

template <typename T>
void checkGain21() {
  std::mt19937 rng(13);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int trial = 0; trial < 24; ++trial) {
    const Eigen::Matrix<T, 21, 21> P = randomCovariance21<T>(rng);
    // H: the identity on a bias block and up to six more columns (η and a state block's)
    const int bias_col = 6 * (1 + trial % 3);
    const int cols[6] = {0, 1, 2, 9, 10, 11};
    const int n_terms = trial % 7;
    detail::GainTerm<T> terms[6];
    Eigen::Matrix<T, 3, 21> H = Eigen::Matrix<T, 3, 21>::Zero();
    H.template middleCols<3>(bias_col).setIdentity();
    for (int t = 0; t < n_terms; ++t) {
      terms[t].col = cols[t] + (trial % 2 == 0 ? 0 : 6);  // also the columns 15..17 next to the bias
      for (int c = 0; c < 3; ++c) {
        terms[t].h[c] = T(n(rng));
        H(c, terms[t].col) += terms[t].h[c];
      }
    }
    const Eigen::Matrix<T, 21, 3> C_ref = P * H.transpose();
    Eigen::Matrix<T, 21, 3> C;
    detail::gain21Avx2(P.data(), bias_col, terms, n_terms, C.data());
    EXPECT_LE(double((C - C_ref).cwiseAbs().maxCoeff()), tol<T>() * double(P.cwiseAbs().maxCoeff()))
        << "trial " << trial;
  }
}

TEST(Paper21Kernels, Gain21MatchesPTimesHTransposed) {
  REQUIRE_AVX2();
  checkGain21<double>();
  checkGain21<float>();
}

template <typename T>
void checkRotate21() {
  std::mt19937 rng(17);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Matrix<T, 21, 21> P0 = randomCovariance21<T>(rng);
    Eigen::Matrix<T, 3, 3> A;
    for (int i = 0; i < 9; ++i) A(i) = T(n(rng));
    Eigen::Matrix<T, 21, 21> F = Eigen::Matrix<T, 21, 21>::Identity();
    F.template block<3, 3>(0, 3) = A;
    const Eigen::Matrix<T, 21, 21> P_ref = F * P0 * F.transpose();
    Eigen::Matrix<T, 21, 21> P = P0;
    detail::rotate21Avx2(P.data(), A.data());
    EXPECT_LE(double((P - P_ref).cwiseAbs().maxCoeff()), 10 * tol<T>() * double(P_ref.cwiseAbs().maxCoeff()))
        << "trial " << trial;
    EXPECT_TRUE((P.array() == P.transpose().array()).all()) << "trial " << trial;
    // everything outside the η rows and columns is untouched
    EXPECT_TRUE(
        (P.template bottomRightCorner<18, 18>().array() == P0.template bottomRightCorner<18, 18>().array())
            .all());
  }
}

TEST(Paper21Kernels, Rotate21MatchesDenseFPFtAndStaysExactlySymmetric) {
  REQUIRE_AVX2();
  checkRotate21<double>();
  checkRotate21<float>();
}

}  // namespace
