// Property tests of the rotation algebra (paper Appendix A).
#include <gtest/gtest.h>

#include <random>

#include "orient/rotation.hpp"

using namespace orient;
using Vec3d = Vec3<double>;
using Quatd = Quat<double>;

namespace {

Quatd randomQuat(std::mt19937_64& rng) {
  std::normal_distribution<double> N;
  return Quatd(N(rng), N(rng), N(rng), N(rng)).normalized();
}

Vec3d randomUnit(std::mt19937_64& rng) {
  std::normal_distribution<double> N;
  return Vec3d(N(rng), N(rng), N(rng)).normalized();
}

double quatDist(const Quatd& a, const Quatd& b) {
  return std::min((a.coeffs() - b.coeffs()).norm(), (a.coeffs() + b.coeffs()).norm());
}

}  // namespace

TEST(Rotation, SkewIsCrossProduct) {
  std::mt19937_64 rng(1);
  for (int i = 0; i < 50; ++i) {
    const Vec3d u = randomUnit(rng) * 3.0, v = randomUnit(rng);
    EXPECT_LT((skew(u) * v - u.cross(v)).norm(), 1e-14);
    EXPECT_LT((skew(u) * v + skew(v) * u).norm(), 1e-14);  // eq. (A3): u×v = −[v×]u
  }
}

TEST(Rotation, ProductMatricesA2) {
  std::mt19937_64 rng(2);
  for (int i = 0; i < 50; ++i) {
    const Quatd p = randomQuat(rng), q = randomQuat(rng);
    const Vec4<double> pq = toWxyz(Quatd(p * q));
    EXPECT_LT((quatLeft(p) * toWxyz(q) - pq).norm(), 1e-14);
    EXPECT_LT((quatRight(q) * toWxyz(p) - pq).norm(), 1e-14);
  }
}

TEST(Rotation, ExpLogRoundTripRandom) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> U(0.0, 3.1);
  for (int i = 0; i < 200; ++i) {
    const Vec3d rv = randomUnit(rng) * U(rng);
    EXPECT_LT((logQuat(expQuat(rv)) - rv).norm(), 1e-12);
    EXPECT_LT((logRot(expRot(rv)) - rv).norm(), 1e-10);
    // expQuat and expRot agree, and agree with Eigen's AngleAxis.
    EXPECT_LT((expQuat(rv).toRotationMatrix() - expRot(rv)).norm(), 1e-13);
    const Quatd aa(Eigen::AngleAxisd(rv.norm(), rv.normalized()));
    EXPECT_LT(quatDist(aa, expQuat(rv)), 1e-14);
    const Quatd q = randomQuat(rng);
    EXPECT_LT(quatDist(expQuat(logQuat(q)), q), 1e-12);
  }
}

TEST(Rotation, ExpLogNearIdentity) {
  std::mt19937_64 rng(4);
  for (double mag : {1e-9, 1e-7, 1e-5, 9.9e-5, 1.01e-4, 1e-3}) {
    const Vec3d rv = randomUnit(rng) * mag;
    const Vec3d back = logQuat(expQuat(rv));
    EXPECT_LT((back - rv).norm(), 1e-15 + 1e-12 * mag) << "angle " << mag;
    EXPECT_NEAR(expQuat(rv).norm(), 1.0, 1e-15);
    // first order: exp(rv) ≈ I + [rv×]
    EXPECT_LT((expRot(rv) - (Mat3<double>::Identity() + skew(rv))).norm(), mag * mag);
  }
  EXPECT_EQ(logQuat(Quatd::Identity()).norm(), 0.0);
}

TEST(Rotation, ExpLogNearPi) {
  std::mt19937_64 rng(5);
  for (double d : {1e-9, 1e-6, 1e-3}) {
    const Vec3d axis = randomUnit(rng);
    const Vec3d rv = axis * (std::numbers::pi - d);
    EXPECT_LT((logQuat(expQuat(rv)) - rv).norm(), 1e-9);
    // q and −q: the log takes the short way (angle ≤ π)
    Quatd q = expQuat(rv);
    q.coeffs() *= -1;
    EXPECT_LE(logQuat(q).norm(), std::numbers::pi + 1e-12);
    EXPECT_LT(angleBetween(expQuat(logQuat(q)), q), 1e-7);
  }
}

TEST(Rotation, EulerRoundTrip) {
  std::mt19937_64 rng(6);
  std::uniform_real_distribution<double> U(-1, 1);
  for (int i = 0; i < 200; ++i) {
    const double roll = U(rng) * 3.1, pitch = U(rng) * 1.5, yaw = U(rng) * 3.1;
    const Vec3d rpy = quatToEuler(eulerToQuat(roll, pitch, yaw));
    EXPECT_NEAR(rpy(0), roll, 1e-12);
    EXPECT_NEAR(rpy(1), pitch, 1e-12);
    EXPECT_NEAR(rpy(2), yaw, 1e-12);
  }
}

TEST(Rotation, EulerMatchesA4) {
  // eq. (A4)/(A7): R = Rz(ψ) Ry(θ) Rx(φ); R(2,0) = −sin θ, R(2,1) = sin φ cos θ, R(1,0) = cos θ sin ψ.
  const double r = 0.3, p = -0.4, y = 1.1;
  const Mat3<double> R = eulerToQuat(r, p, y).toRotationMatrix();
  EXPECT_NEAR(R(2, 0), -std::sin(p), 1e-15);
  EXPECT_NEAR(R(2, 1), std::sin(r) * std::cos(p), 1e-15);
  EXPECT_NEAR(R(1, 0), std::cos(p) * std::sin(y), 1e-15);
  EXPECT_NEAR(R(0, 0), std::cos(p) * std::cos(y), 1e-15);
}

TEST(Rotation, EulerGimbalLock) {
  for (double pitch : {std::numbers::pi / 2, -std::numbers::pi / 2, std::numbers::pi / 2 - 1e-13}) {
    for (double yaw : {-2.0, 0.0, 0.7}) {
      const Quatd q = eulerToQuat(0.4, pitch, yaw);
      const Vec3d rpy = quatToEuler(q);
      EXPECT_TRUE(rpy.allFinite());
      EXPECT_NEAR(std::abs(rpy(1)), std::numbers::pi / 2, 1e-6);
      // whatever split between roll and yaw, the rotation is reproduced
      EXPECT_LT(angleBetween(eulerToQuat(rpy), q), 1e-6) << pitch << " " << yaw;
    }
  }
}

TEST(Rotation, LevelNorthFacingIsZero) {
  // ENU: sensor x east, y north, z up → identity, roll = pitch = yaw = 0.
  const Vec3d rpy = quatToEuler(Quatd::Identity());
  EXPECT_EQ(rpy.norm(), 0.0);
  // Rotated 90° counter-clockwise (seen from above): x points north, yaw = +90°.
  const Quatd q = eulerToQuat(0.0, 0.0, std::numbers::pi / 2);
  EXPECT_LT((q * Vec3d::UnitX() - Vec3d::UnitY()).norm(), 1e-15);
  EXPECT_NEAR(quatToEuler(q)(2), std::numbers::pi / 2, 1e-15);
}

TEST(Rotation, EnuNed) {
  std::mt19937_64 rng(7);
  const Quatd q_enu = randomQuat(rng);
  const Quatd q_ned = enuToNed(q_enu);
  const Vec3d v_body = randomUnit(rng);
  // The same physical vector, expressed in ENU and in NED.
  EXPECT_LT((enuToNed(Vec3d(q_enu * v_body)) - q_ned * v_body).norm(), 1e-14);
  EXPECT_LT(quatDist(nedToEnu(q_ned), q_enu), 1e-14);
  // A sensor whose x axis points north, y east, z down is the identity in NED.
  Mat3<double> R_enu;  // columns: body axes in ENU
  R_enu.col(0) = Vec3d(0, 1, 0);
  R_enu.col(1) = Vec3d(1, 0, 0);
  R_enu.col(2) = Vec3d(0, 0, -1);
  EXPECT_LT(angleBetween(enuToNed(Quatd(R_enu)), Quatd::Identity()), 1e-12);
}

TEST(Rotation, FloatWorks) {
  const Vec3<float> rv(0.1f, -0.2f, 0.3f);
  EXPECT_LT((logQuat(expQuat(rv)) - rv).norm(), 1e-6f);
  const Vec3<float> small(1e-8f, 0, 0);
  EXPECT_LT((logQuat(expQuat(small)) - small).norm(), 1e-12f);
  const Vec3<float> rpy = quatToEuler(eulerToQuat(0.1f, 0.2f, 0.3f));
  EXPECT_NEAR(rpy(2), 0.3f, 1e-6f);
}

TEST(Rotation, RightJacobianMatchesFiniteDifferences) {
  std::mt19937_64 rng(8);
  for (double mag : {1e-6, 1e-3, 0.5, 2.5}) {
    const Vec3d phi = randomUnit(rng) * mag;
    const Mat3<double> J = rightJacobian(phi);
    Mat3<double> Jn;
    const double h = 1e-6;
    for (int k = 0; k < 3; ++k) {
      Vec3d d = Vec3d::Zero();
      d(k) = h;
      // exp(φ + δ) = exp(φ) exp(J δ)  →  J δ = log(exp(φ)* exp(φ + δ))
      Jn.col(k) = (logQuat(Quatd(expQuat(phi).conjugate() * expQuat(Vec3d(phi + d)))) -
                   logQuat(Quatd(expQuat(phi).conjugate() * expQuat(Vec3d(phi - d))))) /
                  (2 * h);
    }
    EXPECT_LT((J - Jn).norm(), 1e-8) << mag;
  }
}
