// Tests of AnyFilter (filter.hpp): every filter it holds gives exactly the estimates of the filter
// driven directly, the frame conversion of the baselines, the per-row rules of updateRow() and the
// batch loop updateRows().
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "orient/filter.hpp"
#include "orient/rotation.hpp"
#include "orient/simulate.hpp"

using namespace orient;

namespace {

const SimResult& sim() {
  static const SimResult r = [] {
    SimConfig c = simScenario("brisk");
    c.duration = 20;
    return simulate(c);
  }();
  return r;
}

double dtOf(std::size_t i) { return i == 0 ? 0.0 : sim().imu[i].t - sim().imu[i - 1].t; }

void expectSameQuat(const Quat<double>& a, const Quat<double>& b, std::size_t i) {
  ASSERT_EQ(a.w(), b.w()) << "sample " << i;
  ASSERT_EQ(a.x(), b.x()) << "sample " << i;
  ASSERT_EQ(a.y(), b.y()) << "sample " << i;
  ASSERT_EQ(a.z(), b.z()) << "sample " << i;
}

void expectSameVec(const Vec3<double>& a, const Vec3<double>& b, std::size_t i, const char* what) {
  for (int k = 0; k < 3; ++k) {
    if (std::isnan(a(k))) {
      ASSERT_TRUE(std::isnan(b(k))) << what << " sample " << i;
    } else {
      ASSERT_EQ(a(k), b(k)) << what << " sample " << i;
    }
  }
}

// The wrapper and the filter itself, fed the same samples, agree bit for bit (flags, quaternion,
// Euler angles, rate, linear acceleration, field and biases).
template <typename Filter>
void expectSameAsDirect(const FilterConfig& config, Filter direct) {
  AnyFilter any(config);
  for (std::size_t i = 0; i < sim().imu.size(); ++i) {
    const SimSample& s = sim().imu[i];
    const std::uint32_t fd = direct.update(s.gyr_body, s.acc_body, s.mag_body, dtOf(i));
    const std::uint32_t fa = any.update(s.gyr_body, s.acc_body, s.mag_body, dtOf(i));
    ASSERT_EQ(fd, fa) << "sample " << i;
    expectSameQuat(direct.quaternion(), any.quaternion(), i);
    expectSameVec(direct.eulerRad(), any.eulerRad(), i, "euler");
    const FilterEstimates e = any.estimates();
    expectSameVec(direct.rate(), e.rate, i, "rate");
    expectSameVec(direct.linAcc(), e.lin_acc, i, "lin_acc");
    expectSameVec(direct.field(), e.field, i, "field");
    expectSameVec(direct.gyrBias(), e.bias_gyr, i, "bias_gyr");
    expectSameVec(direct.accBias(), e.bias_acc, i, "bias_acc");
    expectSameVec(direct.magBias(), e.bias_mag, i, "bias_mag");
  }
  EXPECT_FALSE(any.initialising());
}

TEST(AnyFilter, Ekf21IsTheFilterItself) {
  FilterConfig c;
  expectSameAsDirect(c, Ekf21d(c.ekf));
  AnyFilter any(c);
  EXPECT_NE(any.ekf21(), nullptr);
  EXPECT_EQ(any.paper21(), nullptr);
  EXPECT_EQ(any.smoother(), nullptr);
  EXPECT_TRUE(any.initialising());
}

TEST(AnyFilter, ModelPaper21SelectsPaper21) {
  FilterConfig c;
  c.ekf.model = Ekf21Model::Paper21;
  expectSameAsDirect(c, Paper21<double>(c.ekf, c.paper21));
  EXPECT_NE(AnyFilter(c).paper21(), nullptr);
  EXPECT_EQ(AnyFilter(c).ekf21(), nullptr);
}

TEST(AnyFilter, Ekf21InNedIsTheFilterInNed) {
  FilterConfig c;
  c.ekf.frame = Frame::NED;
  EXPECT_EQ(AnyFilter(c).frame(), Frame::NED);
  expectSameAsDirect(c, Ekf21d(c.ekf));
}

// Madgwick and Mahony: the same quaternion as the filter itself (ENU), or its NED form.
template <typename Filter>
void expectBaseline(FilterKind kind, Frame frame) {
  FilterConfig c;
  c.kind = kind;
  c.ekf.frame = frame;
  AnyFilter any(c);
  Filter direct;
  for (std::size_t i = 0; i < sim().imu.size(); ++i) {
    const SimSample& s = sim().imu[i];
    direct.update(s.gyr_body, s.acc_body, s.mag_body, dtOf(i));
    EXPECT_EQ(any.update(s.gyr_body, s.acc_body, s.mag_body, dtOf(i)), 0u);
    const Quat<double> q = frame == Frame::NED ? enuToNed(direct.quaternion()) : direct.quaternion();
    expectSameQuat(q, any.quaternion(), i);
    expectSameVec(quatToEuler(canonical(q)), any.eulerRad(), i, "euler");
  }
}

TEST(AnyFilter, BaselinesAreTheFiltersThemselves) {
  expectBaseline<Madgwick<double>>(FilterKind::Madgwick, Frame::ENU);
  expectBaseline<Mahony<double>>(FilterKind::Mahony, Frame::ENU);
  expectBaseline<Madgwick<double>>(FilterKind::Madgwick, Frame::NED);
  expectBaseline<Mahony<double>>(FilterKind::Mahony, Frame::NED);
}

TEST(AnyFilter, BaselineEstimates) {
  FilterConfig c;
  c.kind = FilterKind::Mahony;
  c.mahony.ki = 0.05;
  AnyFilter mahony(c);
  c.kind = FilterKind::Madgwick;
  AnyFilter madgwick(c);
  const SimSample& s = sim().imu[0];
  for (int k = 0; k < 50; ++k) {
    mahony.update(s.gyr_body, s.acc_body, s.mag_body, 0.01);
    madgwick.update(s.gyr_body, s.acc_body, s.mag_body, 0.01);
  }
  const FilterEstimates e = mahony.estimates();
  const Vec3<double> bias = mahony.mahony()->gyrBias();
  expectSameVec(bias, e.bias_gyr, 0, "bias_gyr");
  expectSameVec(Vec3<double>(s.gyr_body - bias), e.rate, 0, "rate");
  EXPECT_TRUE(std::isnan(e.lin_acc(0)) && std::isnan(e.field(1)) && std::isnan(e.bias_acc(2)));
  const FilterEstimates m = madgwick.estimates();
  EXPECT_TRUE(std::isnan(m.rate(0)) && std::isnan(m.bias_gyr(1)) && std::isnan(m.bias_mag(2)));
  EXPECT_FALSE(madgwick.initialising());
}

TEST(AnyFilter, UpdateRowRulesOfTheBaselines) {
  FilterConfig c;
  c.kind = FilterKind::Madgwick;
  AnyFilter f(c);
  const SimSample& s = sim().imu[0];
  EXPECT_EQ(f.updateRow(s.gyr_body, s.acc_body, &s.mag_body, 0.01), 0u);
  const Quat<double> q = f.quaternion();
  const Vec3<double> nan3 = Vec3<double>::Constant(std::numeric_limits<double>::quiet_NaN());
  // a non-finite gyroscope reading: not passed to the filter
  EXPECT_EQ(f.updateRow(nan3, s.acc_body, &s.mag_body, 0.01), std::uint32_t(kFlagRejected));
  expectSameQuat(q, f.quaternion(), 1);
  // no (or a non-finite) magnetometer reading: a 6D update
  EXPECT_EQ(f.updateRow(s.gyr_body, s.acc_body, nullptr, 0.01), std::uint32_t(kFlagNoMag));
  EXPECT_EQ(f.updateRow(s.gyr_body, s.acc_body, &nan3, 0.01), std::uint32_t(kFlagNoMag));
  EXPECT_EQ(f.updateRow(nan3, s.acc_body, nullptr, 0.01), std::uint32_t(kFlagRejected | kFlagNoMag));
  EXPECT_EQ(f.skipFlags(true), std::uint32_t(kFlagRejected));
}

TEST(AnyFilter, UpdateRowOfEkf21IsItsOwnUpdate) {
  FilterConfig c;
  AnyFilter any(c);
  Ekf21d direct(c.ekf);
  for (std::size_t i = 0; i < 400; ++i) {
    const SimSample& s = sim().imu[i];
    const bool mag = i % 3 != 0;
    const std::uint32_t fd = mag ? direct.update(s.gyr_body, s.acc_body, s.mag_body, dtOf(i))
                                 : direct.update(s.gyr_body, s.acc_body, dtOf(i));
    ASSERT_EQ(any.updateRow(s.gyr_body, s.acc_body, mag ? &s.mag_body : nullptr, dtOf(i)), fd);
    expectSameQuat(direct.quaternion(), any.quaternion(), i);
  }
  // the field and its bias are unknown after a sample without a magnetometer reading
  const SimSample& s = sim().imu[400];
  any.updateRow(s.gyr_body, s.acc_body, nullptr, 0.01);
  EXPECT_TRUE(std::isnan(any.estimates().field(0)));
  EXPECT_TRUE(std::isnan(any.estimates().bias_mag(0)));
  EXPECT_FALSE(std::isnan(any.estimates().bias_gyr(0)));
  EXPECT_EQ(AnyFilter(c).skipFlags(false), std::uint32_t(kFlagRejected | kFlagNoMag | kFlagInitialising));
}

TEST(AnyFilter, UpdateRowsWithTimeStampsIsTheSampleLoop) {
  const std::size_t n = 600;
  std::vector<double> gyr, acc, mag, t;
  for (std::size_t i = 0; i < n; ++i) {
    const SimSample& s = sim().imu[i];
    for (int k = 0; k < 3; ++k) {
      gyr.push_back(s.gyr_body(k));
      acc.push_back(s.acc_body(k));
      mag.push_back(s.mag_body(k));
    }
    t.push_back(s.t);
  }
  for (const FilterKind kind : {FilterKind::Ekf21, FilterKind::Mahony}) {
    FilterConfig c;
    c.kind = kind;
    AnyFilter batch(c), loop(c);
    std::vector<Quat<double>> q;
    batch.updateRows({gyr.data(), acc.data(), mag.data(), t.data(), n, 0.02}, [&](std::size_t i) {
      EXPECT_EQ(i, q.size());
      q.push_back(batch.quaternion());
    });
    ASSERT_EQ(q.size(), n);
    for (std::size_t i = 0; i < n; ++i) {
      const SimSample& s = sim().imu[i];
      loop.update(s.gyr_body, s.acc_body, s.mag_body, i == 0 ? 0.02 : s.t - sim().imu[i - 1].t);
      expectSameQuat(loop.quaternion(), q[i], i);
    }
    // 6D rows with a fixed interval
    AnyFilter batch6(c), loop6(c);
    batch6.updateRows({gyr.data(), acc.data(), nullptr, nullptr, n, 0.01}, [](std::size_t) {});
    for (std::size_t i = 0; i < n; ++i) loop6.update(sim().imu[i].gyr_body, sim().imu[i].acc_body, 0.01);
    expectSameQuat(loop6.quaternion(), batch6.quaternion(), n);
  }
}

TEST(AnyFilter, InitialOrientationInTheOutputFrame) {
  const Quat<double> q0 = Quat<double>(0.9, 0.1, 0.2, 0.3).normalized();
  for (const FilterKind kind : {FilterKind::Ekf21, FilterKind::Madgwick, FilterKind::Mahony}) {
    for (const Frame frame : {Frame::ENU, Frame::NED}) {
      FilterConfig c;
      c.kind = kind;
      c.ekf.frame = frame;
      AnyFilter f(c);
      f.setInitialOrientation(q0);
      EXPECT_LT(angleBetween(f.quaternion(), q0), 1e-12) << filterName(kind);
    }
  }
}

TEST(AnyFilter, SmoothingIsForTheCompactEkf21Only) {
  FilterConfig c;
  c.smooth = true;
  AnyFilter f(c);
  ASSERT_NE(f.smoother(), nullptr);
  EXPECT_EQ(f.ekf21(), &f.smoother()->filter());
  c.ekf.model = Ekf21Model::Paper21;
  EXPECT_THROW(AnyFilter{c}, UsageError);
  c.ekf.model = Ekf21Model::Compact;
  c.kind = FilterKind::Mahony;
  EXPECT_THROW(AnyFilter{c}, UsageError);
}

}  // namespace
