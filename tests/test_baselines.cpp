// Tests of the classical baselines: Madgwick (gradient descent) and Mahony (explicit complementary
// filter), float and double. Sensor readings are generated analytically from a known orientation
// trajectory: acc = Rᵀ (0, 0, 9.81), mag = Rᵀ m_n with m_n = (0, 20, -40) µT (ENU), gyr = body rate.
#include <gtest/gtest.h>

#include <cmath>
#include <type_traits>

#include "orient/madgwick.hpp"
#include "orient/mahony.hpp"
#include "orient/metrics.hpp"
#include "orient/rotation.hpp"

namespace {

using orient::Madgwick;
using orient::Mahony;
using Quatd = orient::Quat<double>;
using Vec3d = orient::Vec3<double>;

const Vec3d kGravityUp(0.0, 0.0, 9.81);
const Vec3d kFieldEnu(0.0, 20.0, -40.0);
constexpr double kDt = 0.01;  // 100 Hz

Vec3d accOf(const Quatd& q_eb) { return q_eb.conjugate() * kGravityUp; }
Vec3d magOf(const Quatd& q_eb, const Vec3d& field_enu = kFieldEnu) { return q_eb.conjugate() * field_enu; }
double deg(double rad) { return orient::rad2deg(rad); }

template <typename F>
using ScalarOf = typename std::remove_cvref_t<decltype(std::declval<const F&>().quaternion())>::Scalar;

template <typename F>
Quatd quatOf(const F& f) {
  return f.quaternion().template cast<double>();
}

template <typename F>
void update9(F& f, const Vec3d& gyr, const Vec3d& acc, const Vec3d& mag, double dt = kDt) {
  using T = ScalarOf<F>;
  f.update(gyr.cast<T>().eval(), acc.cast<T>().eval(), mag.cast<T>().eval(), static_cast<T>(dt));
}
template <typename F>
void update6(F& f, const Vec3d& gyr, const Vec3d& acc, double dt = kDt) {
  using T = ScalarOf<F>;
  f.update(gyr.cast<T>().eval(), acc.cast<T>().eval(), static_cast<T>(dt));
}

/// Feed `n` samples of a still sensor at orientation `truth` with gyroscope reading `gyr`.
template <typename F>
void runStill(F& f, const Quatd& truth, int n, bool nine_d = true, const Vec3d& gyr = Vec3d::Zero(),
              const Vec3d& field_enu = kFieldEnu) {
  const Vec3d acc = accOf(truth), mag = magOf(truth, field_enu);
  for (int k = 0; k < n; ++k) {
    if (nine_d) {
      update9(f, gyr, acc, mag);
    } else {
      update6(f, gyr, acc);
    }
  }
}

template <typename F>
class BaselineTest : public ::testing::Test {};
using Filters = ::testing::Types<Madgwick<float>, Madgwick<double>, Mahony<float>, Mahony<double>>;
TYPED_TEST_SUITE(BaselineTest, Filters);

TYPED_TEST(BaselineTest, FirstSampleInitialisesByTriad) {
  // Level, y axis facing magnetic north: the very first sample gives the identity.
  TypeParam f;
  update9(f, Vec3d::Zero(), Vec3d(0, 0, 9.81), Vec3d(0, 20, -40));
  EXPECT_LT(deg(orient::angleBetween(quatOf(f), Quatd::Identity())), 1e-3);

  // A rotated sensor: the first sample gives the rotation that generated the readings.
  const Quatd truth = orient::eulerToQuat(0.3, -0.5, 2.0);
  TypeParam g;
  update9(g, Vec3d::Zero(), accOf(truth), magOf(truth));
  EXPECT_LT(deg(orient::angleBetween(quatOf(g), truth)), 1e-2);

  // 6D: only the tilt is initialised.
  TypeParam h;
  update6(h, Vec3d::Zero(), accOf(truth));
  EXPECT_LT(deg(orient::inclinationError(quatOf(h), truth)), 1e-2);
}

TYPED_TEST(BaselineTest, LevelNorthConvergesToIdentityFromWrongStart) {
  TypeParam f;
  f.setQuaternion(orient::eulerToQuat(0.4f, -0.3f, 1.2f).template cast<ScalarOf<TypeParam>>());
  ASSERT_GT(deg(orient::angleBetween(quatOf(f), Quatd::Identity())), 60.0);
  runStill(f, Quatd::Identity(), 3000);  // 30 s at 100 Hz
  EXPECT_LT(deg(orient::angleBetween(quatOf(f), Quatd::Identity())), 0.5);
}

TYPED_TEST(BaselineTest, RotatedStillSensorConvergesToTruth) {
  const Quatd truth =
      orient::eulerToQuat(orient::deg2rad(25.0), orient::deg2rad(-40.0), orient::deg2rad(130.0));
  const Quatd wrong = orient::expQuat(Vec3d(0.9, -0.6, 1.5)) * truth;  // ~106° off
  TypeParam f;
  f.setQuaternion(wrong.cast<ScalarOf<TypeParam>>());
  runStill(f, truth, 300);  // 3 s: still far off (the correction is rate-limited)
  const double err3 = deg(orient::angleBetween(quatOf(f), truth));
  runStill(f, truth, 2700);  // 30 s in total
  const double err30 = deg(orient::angleBetween(quatOf(f), truth));
  EXPECT_GT(err3, 1.0);
  EXPECT_LT(err30, 0.5);
}

TYPED_TEST(BaselineTest, TracksConstantRateRotation) {
  // Exact trajectory q_k = q0 ⊗ exp(ω k dt) of a constant body rate.
  const Quatd q0 = orient::eulerToQuat(0.2, 0.1, -0.5);
  const Vec3d w(0.4, -0.3, 0.5);  // rad/s, |ω| ≈ 0.71
  TypeParam f9, f6;
  double max9 = 0.0, max6_incl = 0.0, max6_total = 0.0;
  for (int k = 0; k <= 2000; ++k) {  // 20 s: several full turns
    const Quatd qk = q0 * orient::expQuat<double>(w * (k * kDt));
    update9(f9, w, accOf(qk), magOf(qk));
    update6(f6, w, accOf(qk));
    max9 = std::max(max9, deg(orient::angleBetween(quatOf(f9), qk)));
    max6_incl = std::max(max6_incl, deg(orient::inclinationError(quatOf(f6), qk)));
    max6_total = std::max(max6_total, deg(orient::angleBetween(quatOf(f6), qk)));
  }
  // One sample of lag (|ω|·dt = 0.4°) is inherent in correcting against the newest measurement.
  EXPECT_LT(max9, 1.0);
  EXPECT_LT(max6_incl, 1.0);
  // The 6D filter was initialised with an arbitrary heading (tilt only), which it never corrects.
  EXPECT_GT(max6_total, 5.0);
}

TYPED_TEST(BaselineTest, SixDHeadingDriftsButTiltStaysCorrect) {
  // Level sensor with a gyroscope bias about the (vertical) z axis: 0.01 rad/s for 30 s.
  const Vec3d bias(0.0, 0.0, 0.01);
  TypeParam f6, f9;
  runStill(f6, Quatd::Identity(), 3000, false, bias);
  runStill(f9, Quatd::Identity(), 3000, true, bias);
  const double drift = deg(orient::headingError(quatOf(f6), Quatd::Identity()));
  EXPECT_NEAR(drift, deg(0.01 * 30.0), 1.5);  // the heading integrates the bias: ≈ 17.2°
  EXPECT_LT(deg(orient::inclinationError(quatOf(f6), Quatd::Identity())), 0.5);
  // The magnetometer holds the heading.
  EXPECT_LT(deg(orient::headingError(quatOf(f9), Quatd::Identity())), 2.0);
  EXPECT_LT(deg(orient::inclinationError(quatOf(f9), Quatd::Identity())), 0.5);
}

TYPED_TEST(BaselineTest, DisturbedFieldMovesHeadingOnlyAndDipDoesNotMatter) {
  const Quatd truth =
      orient::eulerToQuat(orient::deg2rad(-15.0), orient::deg2rad(30.0), orient::deg2rad(-70.0));
  // A field with an east component: the filter takes its horizontal part as north, so the heading is
  // off by atan(8/20) = 21.8°, but the tilt must stay exact.
  TypeParam f;
  f.setQuaternion(orient::Quat<ScalarOf<TypeParam>>::Identity());
  runStill(f, truth, 4000, true, Vec3d::Zero(), Vec3d(8.0, 20.0, -40.0));
  EXPECT_LT(deg(orient::inclinationError(quatOf(f), truth)), 0.5);
  EXPECT_NEAR(deg(orient::headingError(quatOf(f), truth)), deg(std::atan2(8.0, 20.0)), 0.5);

  // Any dip angle: a nearly horizontal and a steep field both give the truth.
  for (const Vec3d& field : {Vec3d(0.0, 45.0, -5.0), Vec3d(0.0, 8.0, 55.0)}) {
    TypeParam g;
    g.setQuaternion(orient::Quat<ScalarOf<TypeParam>>::Identity());
    runStill(g, truth, 4000, true, Vec3d::Zero(), field);
    EXPECT_LT(deg(orient::angleBetween(quatOf(g), truth)), 0.5) << field.transpose();
  }
}

TYPED_TEST(BaselineTest, BadInputsDoNotProduceNaN) {
  using T = ScalarOf<TypeParam>;
  const Vec3d gyr(0.1, -0.2, 0.3);
  TypeParam f;
  // Zero acc and mag from the very first sample (cannot initialise): gyro-only integration.
  for (int k = 0; k < 100; ++k) update9(f, gyr, Vec3d::Zero(), Vec3d::Zero());
  for (int k = 0; k < 100; ++k) update6(f, gyr, Vec3d::Zero());
  // Zero acc with a valid magnetometer.
  for (int k = 0; k < 100; ++k) update9(f, gyr, Vec3d::Zero(), Vec3d(0, 20, -40));
  // Field parallel to gravity.
  for (int k = 0; k < 100; ++k) update9(f, gyr, Vec3d(0, 0, 9.81), Vec3d(0, 0, 30));
  Quatd q = quatOf(f);
  ASSERT_TRUE(q.coeffs().allFinite());
  EXPECT_NEAR(q.norm(), 1.0, 1e-5);
  // gyro-only integration over 2 s at a constant rate: exactly exp(2ω) (first 200 samples, no correction)
  TypeParam g;
  for (int k = 0; k < 200; ++k) update9(g, gyr, Vec3d::Zero(), Vec3d::Zero());
  EXPECT_LT(deg(orient::angleBetween(quatOf(g), orient::expQuat<double>(gyr * 2.0))), 0.05);

  // Non-finite samples and dt <= 0 leave the state unchanged.
  const double nan = std::nan("");
  update9(f, Vec3d(nan, 0, 0), Vec3d(0, 0, 9.81), Vec3d(0, 20, -40));
  update9(f, gyr, Vec3d(0, 0, 9.81), Vec3d(0, 20, -40), 0.0);
  update9(f, gyr, Vec3d(0, 0, 9.81), Vec3d(0, 20, -40), nan);
  update6(f, gyr, Vec3d(0, 0, 9.81), -0.01);
  EXPECT_TRUE(quatOf(f).coeffs() == q.coeffs());
  // NaN acc / mag only drop that measurement.
  update9(f, gyr, Vec3d(nan, 0, 0), Vec3d(0, nan, 0));
  q = quatOf(f);
  EXPECT_TRUE(q.coeffs().allFinite());
  static_assert(std::is_same_v<decltype(f.quaternion()), orient::Quat<T>>);
}

TYPED_TEST(BaselineTest, ResetAndSetQuaternion) {
  const Quatd truth = orient::eulerToQuat(0.5, 0.2, -1.0);
  TypeParam f;
  f.setQuaternion(orient::Quat<ScalarOf<TypeParam>>(2, 0, 0, 0));  // normalised on set
  EXPECT_NEAR(quatOf(f).w(), 1.0, 1e-6);
  update9(f, Vec3d::Zero(), accOf(truth), magOf(truth));  // explicitly set: no TRIAD jump
  EXPECT_GT(deg(orient::angleBetween(quatOf(f), truth)), 30.0);
  f.reset();
  EXPECT_NEAR(quatOf(f).w(), 1.0, 1e-12);
  update9(f, Vec3d::Zero(), accOf(truth), magOf(truth));  // after reset: TRIAD again
  EXPECT_LT(deg(orient::angleBetween(quatOf(f), truth)), 1e-2);
}

TEST(Madgwick, ParamsAndBetaControlsConvergenceSpeed) {
  orient::Madgwick<double> slow(orient::MadgwickParams{0.02}), fast;
  EXPECT_DOUBLE_EQ(slow.params().beta, 0.02);
  EXPECT_DOUBLE_EQ(fast.params().beta, 0.1);
  const Quatd wrong = orient::eulerToQuat(0.0, 0.0, 1.0);
  slow.setQuaternion(wrong);
  fast.setQuaternion(wrong);
  runStill(slow, Quatd::Identity(), 300);
  runStill(fast, Quatd::Identity(), 300);
  const double e_slow = orient::angleBetween(slow.quaternion(), Quatd::Identity());
  const double e_fast = orient::angleBetween(fast.quaternion(), Quatd::Identity());
  EXPECT_LT(e_fast, e_slow);
  // The corrective rate is at most 2β (the normalised step has length β in quaternion space), and
  // less for a heading error under a dipping field (the steepest-descent axis is not vertical).
  EXPECT_LT(e_slow, 1.0 - 0.02);
  EXPECT_GT(e_slow, 1.0 - 2 * 0.02 * 3.0 - 1e-3);
  slow.setParams(orient::MadgwickParams{0.5});
  EXPECT_DOUBLE_EQ(slow.params().beta, 0.5);
}

TEST(Mahony, ParamsDefaults) {
  orient::Mahony<float> f;
  EXPECT_DOUBLE_EQ(f.params().kp, 0.5);
  EXPECT_DOUBLE_EQ(f.params().ki, 0.0);
  f.setParams(orient::MahonyParams{0.74, 0.0012});
  EXPECT_DOUBLE_EQ(f.params().kp, 0.74);
  EXPECT_DOUBLE_EQ(f.params().ki, 0.0012);
}

template <typename T>
class MahonyBiasTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(MahonyBiasTest, Scalars);

TYPED_TEST(MahonyBiasTest, IntegratorRecoversConstantGyroBias) {
  const Quatd truth =
      orient::eulerToQuat(orient::deg2rad(20.0), orient::deg2rad(-35.0), orient::deg2rad(60.0));
  const Vec3d bias(0.01, -0.01, 0.01);  // rad/s
  orient::Mahony<TypeParam> f(orient::MahonyParams{0.5, 0.05});
  runStill(f, truth, 12000, true, bias);  // 120 s at 100 Hz
  const Vec3d b_est = f.gyrBias().template cast<double>();
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(b_est(i), bias(i), 0.2 * std::abs(bias(i))) << "axis " << i;
  EXPECT_LT(deg(orient::angleBetween(quatOf(f), truth)), 0.5);

  // Without the integrator the bias is not learnt and leaves a steady-state error ≈ |b|/kp.
  orient::Mahony<TypeParam> g;
  runStill(g, truth, 12000, true, bias);
  EXPECT_EQ(g.gyrBias().norm(), TypeParam(0));
  EXPECT_GT(deg(orient::angleBetween(quatOf(g), truth)), 0.5);

  f.reset();
  EXPECT_EQ(f.gyrBias().norm(), TypeParam(0));
}

TEST(AccMagQuat, TriadAndFallbacks) {
  const auto id = orient::accMagQuat<double>(Vec3d(0, 0, 9.81), Vec3d(0, 20, -40));
  ASSERT_TRUE(id.has_value());
  EXPECT_LT(orient::angleBetween(*id, Quatd::Identity()), 1e-12);
  // East-facing y axis (yaw −90°: x points south): the mag reads the field rotated accordingly.
  const Quatd truth = orient::eulerToQuat(0.0, 0.0, -orient::deg2rad(90.0));
  const auto q = orient::accMagQuat<double>(accOf(truth), magOf(truth));
  ASSERT_TRUE(q.has_value());
  EXPECT_LT(orient::angleBetween(*q, truth), 1e-12);
  EXPECT_NEAR((*q * Vec3d::UnitY()).x(), 1.0, 1e-12);  // sensor y axis points east
  // No usable field: tilt only.
  const Quatd tilted = orient::eulerToQuat(0.4, -0.2, 1.0);
  const auto t = orient::accMagQuat<double>(accOf(tilted), Vec3d::Zero());
  ASSERT_TRUE(t.has_value());
  EXPECT_LT(orient::inclinationError(*t, tilted), 1e-7);
  const auto p = orient::accMagQuat<double>(accOf(tilted), accOf(tilted) * 3.0);
  ASSERT_TRUE(p.has_value());
  EXPECT_LT(orient::inclinationError(*p, tilted), 1e-7);
  const auto u = orient::accMagQuat<double>(Vec3d(0, 0, -9.81), Vec3d::Zero());  // upside down
  ASSERT_TRUE(u.has_value());
  EXPECT_NEAR((*u * Vec3d(0, 0, -1)).z(), 1.0, 1e-12);
  EXPECT_FALSE(orient::accMagQuat<double>(Vec3d::Zero(), Vec3d(0, 20, -40)).has_value());
  EXPECT_FALSE(
      orient::accMagQuat<float>(orient::Vec3<float>(std::nanf(""), 0, 1), orient::Vec3<float>(0, 1, 0))
          .has_value());
}

}  // namespace
