// Ekf21Smoother (Rauch–Tung–Striebel over Ekf21's error state) against the simulator: smoothed
// orientation and bias errors below the filtered ones, smoothed covariance no larger than the
// filtered one, the forward pass unchanged, segment cuts, the sample limit and the batch call.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <numbers>
#include <span>
#include <stdexcept>
#include <vector>

#include "orient/ekf21.hpp"
#include "orient/ekf21_smoother.hpp"
#include "orient/simulate.hpp"

using namespace orient;
using Vec3d = Vec3<double>;
using Quatd = Quat<double>;

namespace {

constexpr double kR2D = 180.0 / std::numbers::pi;

// A recording that starts in motion (no still initial window, so the gyroscope bias is unknown at
// first) with a constant gyroscope bias and a hard-iron offset.
SimResult movingStart(double duration = 60) {
  SimConfig c = simScenario("brisk");
  c.duration = duration;
  c.still_start = 0;
  c.rest_every = 20;
  c.gyr_bias = Vec3d(0.8, -0.6, 0.5) / kR2D;
  return simulate(c);
}

template <typename T>
void feed(Ekf21Smoother<T>* sm, const SimResult& sim, std::size_t from = 0) {
  const double dt = 1.0 / sim.config.rate_hz;
  for (std::size_t i = from; i < sim.imu.size(); ++i) {
    const auto& s = sim.imu[i];
    sm->update(s.gyr_body.cast<T>(), s.acc_body.cast<T>(), s.mag_body.cast<T>(), i == 0 ? T(0) : T(dt));
  }
}

double angleDeg(const Quatd& a, const Quatd& b) { return angleBetween(a, b) * kR2D; }

}  // namespace

TEST(Ekf21Smoother, SmoothedErrorBelowFilteredAfterFirstSeconds) {
  const SimResult sim = movingStart();
  Ekf21Smootherd sm;
  feed(&sm, sim);
  std::vector<Quatd> filtered(sm.size());
  for (std::size_t k = 0; k < sm.size(); ++k) filtered[k] = sm.quaternion(k);
  sm.smooth();
  double sf = 0, ss = 0;
  std::size_t n = 0;
  for (std::size_t k = 0; k < sm.size(); ++k) {
    if (sim.truth[k].t < 3.0) continue;
    const double ef = angleDeg(filtered[k], sim.truth[k].q_earth_body);
    const double es = angleDeg(sm.quaternion(k), sim.truth[k].q_earth_body);
    sf += ef * ef;
    ss += es * es;
    ++n;
  }
  const double rf = std::sqrt(sf / n), rs = std::sqrt(ss / n);
  std::printf("moving start, after 3 s: filtered RMSE %.3f deg, smoothed %.3f deg (%zu segment(s))\n", rf, rs,
              sm.segments());
  EXPECT_LT(rs, 0.75 * rf);
}

TEST(Ekf21Smoother, SmoothedBiasMatchesTruthFromFirstSample) {
  const SimResult sim = movingStart();
  Ekf21Smootherd sm;
  feed(&sm, sim);
  const std::size_t k1 = static_cast<std::size_t>(1.0 * sim.config.rate_hz);  // t = 1 s
  const double filtered_err = (sm.gyrBias(k1) - sim.truth[k1].bias_gyr).norm() * kR2D;
  sm.smooth();
  // The first sample after the filter's initialisation (sample 0 gives the provisional estimate).
  double worst = 0;
  for (std::size_t k = 1; k < sm.size(); ++k) {
    worst = std::max(worst, (sm.gyrBias(k) - sim.truth[k].bias_gyr).norm() * kR2D);
  }
  const double first = (sm.gyrBias(1) - sim.truth[1].bias_gyr).norm() * kR2D;
  std::printf(
      "gyro bias error: filtered at 1 s %.3f deg/s; smoothed at the first sample %.4f, worst %.4f deg/s\n",
      filtered_err, first, worst);
  EXPECT_GT(filtered_err, 0.3);
  EXPECT_LT(first, 0.1);
  EXPECT_LT(worst, 0.1);
}

TEST(Ekf21Smoother, SmoothedCovarianceNotAboveFiltered) {
  const SimResult sim = movingStart(30);
  Ekf21SmootherOptions o;
  o.covariance = true;
  Ekf21Smootherd sm(Ekf21Params(), o);
  feed(&sm, sim);
  std::vector<Ekf21Smootherd::MatP> filtered;
  const std::size_t step = 97;
  for (std::size_t k = 0; k < sm.size(); k += step) filtered.push_back(sm.covariance(k));
  sm.smooth();
  double worst = 1, eta_ratio_sum = 0;
  std::size_t n = 0;
  for (std::size_t k = 0, j = 0; k < sm.size(); k += step, ++j) {
    const Ekf21Smootherd::MatP Pf = filtered[j], Ps = sm.covariance(k);
    // P^s ≤ P⁺ ⇔ the eigenvalues of D⁻¹ (P⁺ − P^s) D⁻¹ are ≥ 0 (D = diag(√P⁺) scales the states alike).
    const Eigen::Matrix<double, 14, 1> d = Pf.diagonal().cwiseSqrt().cwiseInverse();
    const Ekf21Smootherd::MatP M = d.asDiagonal() * (Pf - Ps) * d.asDiagonal();
    const double lo = Eigen::SelfAdjointEigenSolver<Ekf21Smootherd::MatP>(M).eigenvalues().minCoeff();
    worst = std::min(worst, lo);
    EXPECT_TRUE(Ps.allFinite());
    eta_ratio_sum += Ps.topLeftCorner<3, 3>().trace() / Pf.topLeftCorner<3, 3>().trace();
    ++n;
  }
  std::printf("smallest eigenvalue of the scaled P+ - Ps: %.2e; mean trace ratio of the eta block %.3f\n",
              worst, eta_ratio_sum / n);
  EXPECT_GT(worst, -1e-4);
  EXPECT_LT(eta_ratio_sum / n, 0.9);  // smoothing does reduce the uncertainty
}

TEST(Ekf21Smoother, ForwardPassUnchanged) {
  const SimResult sim = movingStart(10);
  Ekf21Smootherd sm;
  Ekf21d plain;
  const double dt = 1.0 / sim.config.rate_hz;
  for (std::size_t i = 0; i < sim.imu.size(); ++i) {
    const auto& s = sim.imu[i];
    const std::uint32_t a = plain.update(s.gyr_body, s.acc_body, s.mag_body, i == 0 ? 0.0 : dt);
    const std::uint32_t b = sm.update(s.gyr_body, s.acc_body, s.mag_body, i == 0 ? 0.0 : dt);
    ASSERT_EQ(a, b);
    ASSERT_EQ(plain.quaternion().coeffs(), sm.filter().quaternion().coeffs());
    // the record holds the filter's posterior (to single precision)
    ASSERT_LT(angleDeg(sm.quaternion(i), plain.quaternion()), 1e-4);
  }
  EXPECT_EQ(plain.getState().P, sm.filter().getState().P);
}

TEST(Ekf21Smoother, LongGapCutsTheChain) {
  const SimResult sim = movingStart(20);
  Ekf21Smootherd sm;
  const double dt = 1.0 / sim.config.rate_hz;
  for (std::size_t i = 0; i < sim.imu.size(); ++i) {
    const auto& s = sim.imu[i];
    const double d = i == 0 ? 0.0 : (i == sim.imu.size() / 2 ? 2.0 : dt);  // a 2 s gap (> max_dt)
    sm.update(s.gyr_body, s.acc_body, s.mag_body, d);
  }
  EXPECT_EQ(sm.segments(), 2u);
  EXPECT_EQ(sm.record(sim.imu.size() / 2).link, Ekf21Smootherd::kLinkBreak);
  sm.smooth();
  for (std::size_t k = 0; k < sm.size(); ++k) ASSERT_TRUE(sm.quaternion(k).coeffs().allFinite());
}

TEST(Ekf21Smoother, RejectedSampleKeepsThePreviousEstimate) {
  const SimResult sim = movingStart(10);
  Ekf21Smootherd sm;
  const double dt = 1.0 / sim.config.rate_hz;
  const std::size_t bad = 500;
  for (std::size_t i = 0; i < sim.imu.size(); ++i) {
    const auto& s = sim.imu[i];
    const Vec3d g = i == bad ? Vec3d::Constant(std::numeric_limits<double>::quiet_NaN()) : s.gyr_body;
    sm.update(g, s.acc_body, s.mag_body, i == 0 ? 0.0 : dt);
  }
  EXPECT_EQ(sm.record(bad).link, Ekf21Smootherd::kLinkSame);
  sm.smooth();
  EXPECT_EQ(sm.quaternionEnuState(bad).coeffs(), sm.quaternionEnuState(bad - 1).coeffs());
  EXPECT_LT(angleDeg(sm.quaternion(bad + 1), sim.truth[bad + 1].q_earth_body), 2.0);
}

TEST(Ekf21Smoother, SampleLimitIsAClearError) {
  const SimResult sim = movingStart(2);
  Ekf21SmootherOptions o;
  o.max_samples = 100;
  Ekf21Smootherd sm(Ekf21Params(), o);
  try {
    feed(&sm, sim);
    FAIL() << "no error beyond max_samples";
  } catch (const std::length_error& e) {
    EXPECT_NE(std::string(e.what()).find("max_samples = 100"), std::string::npos) << e.what();
  }
  EXPECT_EQ(sm.size(), 100u);
  EXPECT_EQ(Ekf21Smootherd::kBytesPerSample, 508u);
  sm.smooth();
  EXPECT_THROW(sm.update(Vec3d::Zero(), Vec3d(0, 0, 9.81), 0.01), std::logic_error);
  sm.clear();
  EXPECT_EQ(sm.size(), 0u);
}

TEST(Ekf21Smoother, BatchCallMatchesTheClass) {
  const SimResult sim = movingStart(10);
  const std::size_t n = sim.imu.size();
  std::vector<double> gyr(3 * n), acc(3 * n), mag(3 * n);
  for (std::size_t i = 0; i < n; ++i) {
    for (int j = 0; j < 3; ++j) {
      gyr[3 * i + j] = sim.imu[i].gyr_body(j);
      acc[3 * i + j] = sim.imu[i].acc_body(j);
      mag[3 * i + j] = sim.imu[i].mag_body(j);
    }
  }
  std::vector<double> quat(4 * n), bias(3 * n);
  std::vector<std::uint32_t> flags(n);
  Ekf21BatchInput<double> in{gyr, acc, mag, {}, 1.0 / sim.config.rate_hz};
  Ekf21BatchOutput<double> out;
  out.quat = quat;
  out.bias_gyr = bias;
  out.flags = flags;
  ekf21SmoothBatch(Ekf21Params(), in, out);
  Ekf21Smootherd sm;
  feed(&sm, sim);
  sm.smooth();
  for (std::size_t k = 0; k < n; k += 50) {
    const Quatd q = sm.quaternion(k);
    ASSERT_EQ(q.w(), quat[4 * k]);
    ASSERT_EQ(q.z(), quat[4 * k + 3]);
    ASSERT_EQ(sm.gyrBias(k)(1), bias[3 * k + 1]);
    ASSERT_EQ(sm.flags(k), flags[k]);
  }
  std::vector<double> short_quat(4 * n - 4);
  out.quat = short_quat;
  EXPECT_THROW(ekf21SmoothBatch(Ekf21Params(), in, out), std::invalid_argument);
  in.acc_body = std::span<const double>(acc).first(3 * n - 3);
  out.quat = quat;
  EXPECT_THROW(ekf21SmoothBatch(Ekf21Params(), in, out), std::invalid_argument);
}

TEST(Ekf21Smoother, FloatFilterSmoothsToo) {
  const SimResult sim = movingStart(30);
  Ekf21Smootherf sm;
  feed(&sm, sim);
  sm.smooth();
  double s = 0;
  std::size_t n = 0;
  for (std::size_t k = 0; k < sm.size(); ++k) {
    if (sim.truth[k].t < 3.0) continue;
    const double e = angleDeg(sm.quaternion(k).cast<double>(), sim.truth[k].q_earth_body);
    s += e * e;
    ++n;
  }
  std::printf("float filter, smoothed RMSE after 3 s: %.3f deg\n", std::sqrt(s / n));
  EXPECT_LT(std::sqrt(s / n), 1.0);
}

namespace {

// 10,000 samples of the moving-start recording with a rejected sample, a long gap (which cuts the
// chain) and a sample on each side of segment boundaries of K = 257, fed as the smoother's inputs.
template <typename T>
std::vector<Ekf21SmootherInput<T>> checkpointInputs() {
  const SimResult sim = movingStart(10000.0 / simScenario("brisk").rate_hz + 1.0);
  const double dt = 1.0 / sim.config.rate_hz;
  std::vector<Ekf21SmootherInput<T>> v(10000);
  for (std::size_t i = 0; i < v.size(); ++i) {
    const auto& s = sim.imu.at(i);
    v[i].gyr = s.gyr_body.cast<T>();
    v[i].acc = s.acc_body.cast<T>();
    v[i].mag = s.mag_body.cast<T>();
    v[i].dt = i == 0 ? T(0) : T(i == 6000 ? 2.0 : dt);
  }
  v[257 * 4].gyr = Vec3<T>::Constant(std::numeric_limits<T>::quiet_NaN());  // first of a segment
  v[257 * 9 - 1].acc = Vec3<T>::Constant(std::numeric_limits<T>::quiet_NaN());
  for (std::size_t i = 8000; i < 8100; ++i) v[i].has_mag = false;  // 6D updates
  return v;
}

template <typename T>
class VectorSource final : public Ekf21SmootherSource<T> {
 public:
  explicit VectorSource(const std::vector<Ekf21SmootherInput<T>>& v) : v_(v) {}
  [[nodiscard]] std::size_t size() const override { return v_.size(); }
  void read(std::size_t first, std::span<Ekf21SmootherInput<T>> out) const override {
    ++reads;
    for (std::size_t j = 0; j < out.size(); ++j) out[j] = v_.at(first + j);
  }
  mutable std::size_t reads = 0;

 private:
  const std::vector<Ekf21SmootherInput<T>>& v_;
};

bool sameRecord(const Ekf21SmootherRecord& a, const Ekf21SmootherRecord& b) {
  return std::memcmp(&a, &b, sizeof(a)) == 0;
}

// The checkpointed scheme (through Ekf21Smoother with max_records and through
// ekf21SmoothCheckpointed with a source) against the all-in-memory smoother, byte for byte.
template <typename T>
void checkpointedIsBitIdentical(bool covariance) {
  const std::vector<Ekf21SmootherInput<T>> in = checkpointInputs<T>();
  const std::size_t n = in.size(), K = 257;
  Ekf21SmootherOptions o;
  o.covariance = covariance;
  Ekf21Smoother<T> full(Ekf21Params(), o);
  for (const auto& s : in) full.update(s);
  ASSERT_FALSE(full.checkpointed());
  full.smooth();
  ASSERT_GE(full.segments(), 2u);

  o.max_records = K;
  Ekf21Smoother<T> cp(Ekf21Params(), o);
  for (const auto& s : in) cp.update(s);
  ASSERT_TRUE(cp.checkpointed());
  EXPECT_EQ(cp.size(), n);
  EXPECT_EQ(cp.segments(), full.segments());
  EXPECT_EQ(cp.filter().getState().P, full.filter().getState().P);
  EXPECT_THROW(cp.smooth(), std::logic_error);
  EXPECT_THROW((void)cp.quaternion(0), std::out_of_range);
  std::vector<bool> seen(n, false);
  std::size_t calls = 0, prev_first = n, differ = 0;
  cp.smooth([&](std::size_t first, std::span<const Ekf21SmootherRecord> recs) {
    ++calls;
    EXPECT_LT(first, prev_first);  // the last segment first
    EXPECT_EQ(first % K, 0u);
    EXPECT_LE(recs.size(), K);
    prev_first = first;
    for (std::size_t j = 0; j < recs.size(); ++j) {
      seen.at(first + j) = true;
      differ += sameRecord(recs[j], full.record(first + j)) ? 0 : 1;
    }
  });
  EXPECT_EQ(calls, (n + K - 1) / K);
  EXPECT_EQ(differ, 0u);
  EXPECT_EQ(std::count(seen.begin(), seen.end(), false), 0);

  const VectorSource<T> src(in);
  Ekf21SmootherForward<T> fw;
  differ = 0;
  const std::size_t bytes = ekf21SmoothCheckpointed(fw, src, K, o, [&](std::size_t first, auto recs) {
    for (std::size_t j = 0; j < recs.size(); ++j)
      differ += sameRecord(recs[j], full.record(first + j)) ? 0 : 1;
  });
  EXPECT_EQ(differ, 0u);
  EXPECT_EQ(src.reads, 2 * ((n + K - 1) / K));  // each segment read twice
  EXPECT_EQ(fw.filter.getState().P, full.filter().getState().P);
  const std::size_t expect = ((n + K - 1) / K) * sizeof(Ekf21SmootherForward<T>) +
                             K * (sizeof(Ekf21SmootherRecord) + sizeof(Ekf21SmootherInput<T>));
  std::printf(
      "checkpointed, K = %zu over %zu samples: %zu bytes held (%zu per checkpoint); all in memory %zu\n", K,
      n, bytes, sizeof(Ekf21SmootherForward<T>), full.memoryBytes());
  EXPECT_EQ(bytes, expect);
  EXPECT_LT(bytes, full.memoryBytes() / 4);
}

}  // namespace

TEST(Ekf21SmootherCheckpointed, BitIdenticalDouble) { checkpointedIsBitIdentical<double>(false); }
TEST(Ekf21SmootherCheckpointed, BitIdenticalFloat) { checkpointedIsBitIdentical<float>(false); }
TEST(Ekf21SmootherCheckpointed, BitIdenticalWithCovariance) { checkpointedIsBitIdentical<double>(true); }

TEST(Ekf21SmootherCheckpointed, ShortRecordingStaysInMemory) {
  const std::vector<Ekf21SmootherInput<double>> in = checkpointInputs<double>();
  Ekf21SmootherOptions o;
  o.max_records = in.size();
  Ekf21Smootherd sm(Ekf21Params(), o);
  for (const auto& s : in) sm.update(s);
  EXPECT_FALSE(sm.checkpointed());
  std::size_t calls = 0;
  sm.smooth([&](std::size_t first, std::span<const Ekf21SmootherRecord> recs) {
    ++calls;
    EXPECT_EQ(first, 0u);
    EXPECT_EQ(recs.size(), in.size());
  });
  EXPECT_EQ(calls, 1u);
  EXPECT_TRUE(sm.quaternion(5000).coeffs().allFinite());  // the getters still work
  Ekf21SmootherForward<double> fw;
  EXPECT_THROW(ekf21SmoothCheckpointed(fw, VectorSource<double>(in), 0, o, [](std::size_t, auto) {}),
               std::invalid_argument);
}

TEST(Ekf21SmootherCheckpointed, BatchCallBitIdentical) {
  const std::vector<Ekf21SmootherInput<float>> v = checkpointInputs<float>();
  const std::size_t n = v.size();
  std::vector<float> gyr(3 * n), acc(3 * n), mag(3 * n);
  for (std::size_t i = 0; i < n; ++i) {
    for (int j = 0; j < 3; ++j) {
      gyr[3 * i + j] = v[i].gyr(j);
      acc[3 * i + j] = v[i].acc(j);
      mag[3 * i + j] = v[i].mag(j);
    }
  }
  const Ekf21BatchInput<float> in{gyr, acc, mag, {}, v[1].dt};
  auto runBatch = [&](std::size_t max_records, std::vector<float>* quat, std::vector<float>* lin) {
    quat->assign(4 * n, 0.f);
    lin->assign(3 * n, 0.f);
    Ekf21BatchOutput<float> out;
    out.quat = *quat;
    out.lin_acc_body = *lin;
    Ekf21SmootherOptions o;
    o.max_records = max_records;
    Ekf21f f;
    ekf21SmoothBatch(f, in, out, o);
    return f.getState().P;
  };
  std::vector<float> qa, la, qb, lb;
  const auto Pa = runBatch(0, &qa, &la), Pb = runBatch(257, &qb, &lb);
  EXPECT_EQ(Pa, Pb);
  EXPECT_EQ(std::memcmp(qa.data(), qb.data(), qa.size() * sizeof(float)), 0);
  EXPECT_EQ(std::memcmp(la.data(), lb.data(), la.size() * sizeof(float)), 0);
}
