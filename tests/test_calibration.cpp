// Tests of orient/calibration.hpp: magnetometer ellipsoid fit, accelerometer multi-pose fit, JSON.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "orient/calibration.hpp"
#include "orient/io.hpp"
#include "support.hpp"

namespace {

using orient::Calibration;
using orient::CalibrationError;
using orient::Mat3d;
using orient::Vec3d;
using Quatd = orient::Quat<double>;

const Vec3d kFieldEnu(0.0, 20.0, -43.0);  // µT, dip atan(43/20) = 65.06°
const Vec3d kHardIron(12.0, -7.0, 30.0);  // µT
const double kG = orient::kStandardGravity;

Mat3d softIron() {
  Mat3d s;
  s << 1.10, 0.03, -0.02,  //
      0.03, 0.95, 0.03,    //
      -0.02, 0.03, 1.02;
  return s;
}

Quatd randomQuat(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return Quatd(n(rng), n(rng), n(rng), n(rng)).normalized();
}

Vec3d randomUnit(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return Vec3d(n(rng), n(rng), n(rng)).normalized();
}

struct MagRecording {
  std::vector<Vec3d> mag_uT;
  std::vector<Vec3d> acc_ms2;
};

/// raw = S · R_iᵀ m_n + o + noise for the orientations q_i (sensor-to-ENU); acc = R_iᵀ (0,0,g) + noise.
MagRecording simulateMag(const std::vector<Quatd>& q_earth_body, std::mt19937& rng, double noise_uT = 0.2) {
  std::normal_distribution<double> n(0.0, 1.0);
  MagRecording rec;
  const Mat3d s = softIron();
  for (const Quatd& q : q_earth_body) {
    const Mat3d rt = q.toRotationMatrix().transpose();
    rec.mag_uT.push_back(s * (rt * kFieldEnu) + kHardIron + noise_uT * Vec3d(n(rng), n(rng), n(rng)));
    rec.acc_ms2.push_back(rt * Vec3d(0.0, 0.0, kG) + 0.03 * Vec3d(n(rng), n(rng), n(rng)));
  }
  return rec;
}

std::vector<Quatd> randomOrientations(std::size_t count, std::mt19937& rng) {
  std::vector<Quatd> q;
  for (std::size_t i = 0; i < count; ++i) q.push_back(randomQuat(rng));
  return q;
}

/// M S should be a multiple of the identity: returns the multiple s and max |M S / s − I|.
std::pair<double, double> softIronError(const Mat3d& m) {
  const Mat3d ms = m * softIron();
  const double s = ms.trace() / 3.0;
  return {s, (ms / s - Mat3d::Identity()).cwiseAbs().maxCoeff()};
}

// ---- magnetometer ---------------------------------------------------------------------------------

TEST(CalibrateMag, RecoversHardAndSoftIron) {
  std::mt19937 rng(1);
  const MagRecording rec = simulateMag(randomOrientations(3000, rng), rng);
  const orient::MagCalibrationResult res = orient::calibrateMag(rec.mag_uT);
  const orient::MagCalibration& cal = res.calibration;
  EXPECT_LT((cal.offset_uT - kHardIron).norm(), 0.5);
  const auto [s, dev] = softIronError(cal.matrix);
  EXPECT_NEAR(s, 1.0, 0.05);
  EXPECT_LT(dev, 0.01);
  EXPECT_LT((cal.matrix - cal.matrix.transpose()).cwiseAbs().maxCoeff(), 1e-12);
  // B = mean |m − c| ≈ |m_n| · mean |S u| lies between the smallest and largest semi-axis.
  EXPECT_GT(cal.field_norm_uT, 0.9 * kFieldEnu.norm());
  EXPECT_LT(cal.field_norm_uT, 1.15 * kFieldEnu.norm());
  EXPECT_LT(cal.residual_rms_uT, 0.4);  // noise 0.2 µT per axis
  EXPECT_GT(cal.coverage, 0.95);
  EXPECT_GT(res.direction_spread, 0.8);
  EXPECT_EQ(cal.n_used + cal.n_rejected, res.n_considered);
  EXPECT_GT(res.n_considered, 2700u);  // direction balancing thins out only over-full cells
  EXPECT_LT(cal.n_rejected, 30u);      // 3.5 σ on clean Gaussian data
  EXPECT_FALSE(cal.dip_deg.has_value());
  // The corrected norm is the same in every orientation.
  for (std::size_t i = 0; i < 50; ++i) EXPECT_NEAR(cal.apply(rec.mag_uT[i]).norm(), cal.field_norm_uT, 1.5);
}

TEST(CalibrateMag, RobustToGrossOutliers) {
  std::mt19937 rng(2);
  MagRecording rec = simulateMag(randomOrientations(3000, rng), rng);
  std::uniform_real_distribution<double> mag(15.0, 60.0);
  std::size_t n_out = 0;
  for (std::size_t i = 7; i < rec.mag_uT.size(); i += 20, ++n_out)
    rec.mag_uT[i] += mag(rng) * randomUnit(rng);
  ASSERT_EQ(n_out, 150u);  // 5 %
  const orient::MagCalibration cal = orient::calibrateMag(rec.mag_uT).calibration;
  EXPECT_LT((cal.offset_uT - kHardIron).norm(), 0.5);
  const auto [s, dev] = softIronError(cal.matrix);
  EXPECT_NEAR(s, 1.0, 0.05);
  EXPECT_LT(dev, 0.01);
  EXPECT_GE(cal.n_rejected, 140u);
  EXPECT_LE(cal.n_rejected, 150u + 30u);
  EXPECT_LT(cal.residual_rms_uT, 0.4);
}

TEST(CalibrateMag, SubsamplesLargeInputs) {
  std::mt19937 rng(3);
  const MagRecording rec = simulateMag(randomOrientations(30000, rng), rng);
  orient::MagCalibrationOptions opt;
  opt.max_samples = 5000;
  opt.balance_directions = false;
  const orient::MagCalibrationResult res = orient::calibrateMag(rec.mag_uT, nullptr, opt);
  EXPECT_EQ(res.n_input, 30000u);
  EXPECT_EQ(res.n_considered, 5000u);
  EXPECT_EQ(res.calibration.n_used + res.calibration.n_rejected, 5000u);
  EXPECT_LT((res.calibration.offset_uT - kHardIron).norm(), 0.5);
}

TEST(CalibrateMag, DipFromAccelerometer) {
  std::mt19937 rng(4);
  MagRecording rec = simulateMag(randomOrientations(2000, rng), rng);
  // Some samples with linear acceleration: |acc| far from g, these must not enter the dip.
  for (std::size_t i = 0; i < rec.acc_ms2.size(); i += 10) rec.acc_ms2[i] += 4.0 * randomUnit(rng);
  const orient::MagCalibrationResult res = orient::calibrateMag(rec.mag_uT, &rec.acc_ms2);
  ASSERT_TRUE(res.calibration.dip_deg.has_value());
  const double dip_true = orient::rad2deg(std::atan2(43.0, 20.0));
  EXPECT_NEAR(*res.calibration.dip_deg, dip_true, 1.0);
  EXPECT_GT(res.n_dip_samples, 1500u);
  EXPECT_LT(res.n_dip_samples, 1950u);
}

TEST(CalibrateMag, RefusesSingleAxisRotation) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> ang(-std::numbers::pi, std::numbers::pi);
  for (const Vec3d& axis :
       std::vector<Vec3d>{Vec3d::UnitZ(), Vec3d::UnitX(), Vec3d(1.0, 1.0, 0.5).normalized()}) {
    std::vector<Quatd> q;
    for (int i = 0; i < 2000; ++i) q.emplace_back(Eigen::AngleAxisd(ang(rng), axis));
    const MagRecording rec = simulateMag(q, rng);
    try {
      (void)orient::calibrateMag(rec.mag_uT);
      ADD_FAILURE() << "single-axis rotation about " << axis.transpose() << " was accepted";
    } catch (const CalibrationError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find("covers only"), std::string::npos) << msg;
      EXPECT_NE(msg.find("turn the sensor through more orientations"), std::string::npos) << msg;
    }
  }
}

TEST(CalibrateMag, RefusesSmallCap) {
  // Tilts of at most 25° from level: too little of the sphere to determine an ellipsoid.
  std::mt19937 rng(6);
  std::uniform_real_distribution<double> tilt(-orient::deg2rad(25.0), orient::deg2rad(25.0));
  std::vector<Quatd> q;
  for (int i = 0; i < 2000; ++i) q.push_back(orient::eulerToQuat(tilt(rng), tilt(rng), tilt(rng)));
  const MagRecording rec = simulateMag(q, rng);
  EXPECT_THROW((void)orient::calibrateMag(rec.mag_uT), CalibrationError);
  // Also without the axis-ratio guard: the coverage check alone must refuse it.
  orient::MagCalibrationOptions opt;
  opt.max_axis_ratio = 100.0;
  try {
    (void)orient::calibrateMag(rec.mag_uT, nullptr, opt);
    ADD_FAILURE() << "a 25-degree cap was accepted";
  } catch (const CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("covers only"), std::string::npos) << e.what();
  }
}

TEST(CalibrateMag, RefusesTooFewSamples) {
  std::mt19937 rng(7);
  const MagRecording rec = simulateMag(randomOrientations(40, rng), rng);
  try {
    (void)orient::calibrateMag(rec.mag_uT);
    ADD_FAILURE() << "40 samples accepted";
  } catch (const CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("at least 50"), std::string::npos) << e.what();
  }
  // A CalibrationError is one of orient's errors: unfit input data, exit code 3.
  try {
    (void)orient::calibrateMag(rec.mag_uT);
    ADD_FAILURE() << "40 samples accepted";
  } catch (const orient::Error& e) {
    EXPECT_NE(dynamic_cast<const CalibrationError*>(&e), nullptr);
    EXPECT_EQ(e.exit_code(), orient::kExitData);
    EXPECT_EQ(orient::exitCodeFor(e), orient::kExitData);
  }
}

TEST(CalibrateMag, RejectsMismatchedAccelerometer) {
  std::mt19937 rng(8);
  MagRecording rec = simulateMag(randomOrientations(200, rng), rng);
  rec.acc_ms2.pop_back();
  EXPECT_THROW((void)orient::calibrateMag(rec.mag_uT, &rec.acc_ms2), CalibrationError);
}

// ---- accelerometer --------------------------------------------------------------------------------

struct AccRecording {
  std::vector<Vec3d> acc_ms2;
  std::vector<Vec3d> gyr_rads;
};

const Vec3d kAccOffset(0.15, -0.08, 0.22);  // m/s²

/// Raw = K · a_true + offset (K: scale and non-orthogonal axes).
Mat3d accDistortion() {
  Mat3d k;
  k << 1.02, 0.012, -0.008,  //
      0.0, 0.985, 0.015,     //
      0.0, 0.0, 1.01;
  return k;
}

/// Still poses of `still_s` at `rate` Hz with the "up" directions `ups` (sensor frame), joined by
/// 1 s turns at constant body rate; accelerometer noise 0.02 m/s², gyro noise 0.003 rad/s.
AccRecording simulateAcc(const std::vector<Vec3d>& ups, const Mat3d& k, double rate, double still_s,
                         std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> yaw(-std::numbers::pi, std::numbers::pi);
  std::vector<Quatd> poses;
  for (const Vec3d& up : ups) {
    // q_earth_body rotates the sensor-frame up direction onto the earth z axis, then a random yaw.
    poses.push_back(Quatd(Eigen::AngleAxisd(yaw(rng), Vec3d::UnitZ())) *
                    Quatd::FromTwoVectors(up.normalized(), Vec3d::UnitZ()));
  }
  AccRecording rec;
  const Vec3d gyr_bias(0.004, -0.003, 0.002);
  const auto emit = [&](const Quatd& q, const Vec3d& w_body) {
    const Vec3d a_true = q.toRotationMatrix().transpose() * Vec3d(0.0, 0.0, kG);
    rec.acc_ms2.push_back(k * a_true + kAccOffset + 0.02 * Vec3d(n(rng), n(rng), n(rng)));
    rec.gyr_rads.push_back(w_body + gyr_bias + 0.003 * Vec3d(n(rng), n(rng), n(rng)));
  };
  const auto n_still = static_cast<int>(still_s * rate);
  const auto n_turn = static_cast<int>(rate);
  for (std::size_t p = 0; p < poses.size(); ++p) {
    for (int i = 0; i < n_still; ++i) emit(poses[p], Vec3d::Zero());
    if (p + 1 == poses.size()) break;
    const Vec3d w_body = orient::logQuat(Quatd(poses[p].inverse() * poses[p + 1])) / (n_turn / rate);
    for (int i = 0; i < n_turn; ++i) emit(poses[p] * orient::expQuat(Vec3d(w_body * (i / rate))), w_body);
  }
  return rec;
}

/// The 12 vertices of an icosahedron: well-spread pose directions.
std::vector<Vec3d> icosahedron() {
  const double phi = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Vec3d> v;
  for (double a : {-1.0, 1.0})
    for (double b : {-phi, phi}) {
      v.emplace_back(0.0, a, b);
      v.emplace_back(a, b, 0.0);
      v.emplace_back(b, 0.0, a);
    }
  return v;
}

TEST(CalibrateAcc, RecoversOffsetScaleMisalignment) {
  std::mt19937 rng(11);
  const AccRecording rec = simulateAcc(icosahedron(), accDistortion(), 100.0, 2.0, rng);
  const orient::AccCalibrationResult res = orient::calibrateAcc(rec.acc_ms2, rec.gyr_rads, 100.0);
  const orient::AccCalibration& cal = res.calibration;
  EXPECT_EQ(cal.n_poses, 12u);
  EXPECT_EQ(res.n_distinct, 12u);
  EXPECT_TRUE(res.full_model);
  EXPECT_LT((cal.offset_ms2 - kAccOffset).cwiseAbs().maxCoeff(), 0.02);
  // M K must be orthogonal (a norm-only fit cannot see a rotation): (MK)ᵀ(MK) = I within 1 %.
  const Mat3d mk = cal.matrix * accDistortion();
  EXPECT_LT((mk.transpose() * mk - Mat3d::Identity()).cwiseAbs().maxCoeff(), 0.01);
  const Vec3d sv = Eigen::JacobiSVD<Mat3d>(mk).singularValues();
  EXPECT_NEAR(sv(0), 1.0, 0.005);
  EXPECT_NEAR(sv(2), 1.0, 0.005);
  EXPECT_LT(cal.residual_rms_ms2, 0.01);
  // Every still sample now has |a| = g.
  for (const orient::StillPose& p : res.poses) {
    EXPECT_GE(p.end - p.begin, 100u);
    EXPECT_NEAR(cal.apply(p.mean_acc_ms2).norm(), kG, 0.01);
  }
}

TEST(CalibrateAcc, SixPosesFitDiagonalModel) {
  std::mt19937 rng(12);
  const std::vector<Vec3d> ups = {Vec3d::UnitX(),  -Vec3d::UnitX(), Vec3d::UnitY(),
                                  -Vec3d::UnitY(), Vec3d::UnitZ(),  -Vec3d::UnitZ()};
  const Mat3d k = Vec3d(1.03, 0.98, 1.01).asDiagonal();
  const AccRecording rec = simulateAcc(ups, k, 100.0, 2.0, rng);
  const orient::AccCalibrationResult res = orient::calibrateAcc(rec.acc_ms2, rec.gyr_rads, 100.0);
  EXPECT_FALSE(res.full_model);
  EXPECT_EQ(res.calibration.n_poses, 6u);
  EXPECT_LT((res.calibration.offset_ms2 - kAccOffset).cwiseAbs().maxCoeff(), 0.02);
  EXPECT_LT((res.calibration.matrix * k - Mat3d::Identity()).cwiseAbs().maxCoeff(), 0.01);
}

TEST(CalibrateAcc, RefusesTooFewPoses) {
  std::mt19937 rng(13);
  std::vector<Vec3d> ups = icosahedron();
  ups.resize(5);
  const AccRecording rec = simulateAcc(ups, accDistortion(), 100.0, 2.0, rng);
  try {
    (void)orient::calibrateAcc(rec.acc_ms2, rec.gyr_rads, 100.0);
    ADD_FAILURE() << "5 poses accepted";
  } catch (const CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("found only 5 distinct still poses"), std::string::npos) << e.what();
  }
}

TEST(CalibrateAcc, RefusesShortPoses) {
  // Poses of 0.8 s are below the 1 s minimum: nothing counts as a pose.
  std::mt19937 rng(14);
  const AccRecording rec = simulateAcc(icosahedron(), accDistortion(), 100.0, 0.8, rng);
  EXPECT_THROW((void)orient::calibrateAcc(rec.acc_ms2, rec.gyr_rads, 100.0), CalibrationError);
}

TEST(CalibrateAcc, RefusesPosesInOnePlane) {
  // Eight attitudes all obtained by turning about the sensor x axis: up directions in the y-z plane.
  std::mt19937 rng(15);
  std::vector<Vec3d> ups;
  for (int i = 0; i < 8; ++i)
    ups.emplace_back(0.0, std::cos(i * std::numbers::pi / 4), std::sin(i * std::numbers::pi / 4));
  const AccRecording rec = simulateAcc(ups, accDistortion(), 100.0, 2.0, rng);
  try {
    (void)orient::calibrateAcc(rec.acc_ms2, rec.gyr_rads, 100.0);
    ADD_FAILURE() << "coplanar poses accepted";
  } catch (const CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("one plane"), std::string::npos) << e.what();
  }
}

TEST(CalibrateAcc, RejectsMismatchedInputs) {
  std::vector<Vec3d> acc(100, Vec3d(0, 0, kG));
  std::vector<Vec3d> gyr(99, Vec3d::Zero());
  EXPECT_THROW((void)orient::calibrateAcc(acc, gyr, 100.0), CalibrationError);
  gyr.resize(100);
  EXPECT_THROW((void)orient::calibrateAcc(acc, gyr, 0.0), CalibrationError);
}

// ---- JSON -----------------------------------------------------------------------------------------

using orient::test::TempDir;

Calibration sampleCalibration() {
  Calibration cal;
  cal.mag.offset_uT = Vec3d(12.25, -7.125, 30.0 / 7.0);
  cal.mag.matrix = softIron().inverse();
  cal.mag.matrix = 0.5 * (cal.mag.matrix + cal.mag.matrix.transpose()).eval();
  cal.mag.field_norm_uT = 47.4;
  cal.mag.residual_rms_uT = 0.31;
  cal.mag.coverage = 23.0 / 24.0;
  cal.mag.dip_deg = 65.06;
  cal.mag.n_used = 2950;
  cal.mag.n_rejected = 50;
  cal.acc.offset_ms2 = kAccOffset;
  cal.acc.matrix = accDistortion().inverse();
  cal.acc.residual_rms_ms2 = 0.004;
  cal.acc.n_poses = 12;
  return cal;
}

TEST(CalibrationJson, RoundTrip) {
  const TempDir dir;
  const Calibration cal = sampleCalibration();
  const std::string path = dir.file("cal.json");
  orient::saveCalibration(cal, path);
  const Calibration back = orient::loadCalibration(path);
  EXPECT_EQ(back.mag.offset_uT, cal.mag.offset_uT);  // shortest round-trip representation: exact
  EXPECT_EQ(back.mag.matrix, cal.mag.matrix);
  EXPECT_EQ(back.mag.field_norm_uT, cal.mag.field_norm_uT);
  EXPECT_EQ(back.mag.residual_rms_uT, cal.mag.residual_rms_uT);
  EXPECT_EQ(back.mag.coverage, cal.mag.coverage);
  ASSERT_TRUE(back.mag.dip_deg.has_value());
  EXPECT_EQ(*back.mag.dip_deg, *cal.mag.dip_deg);
  EXPECT_EQ(back.mag.n_used, cal.mag.n_used);
  EXPECT_EQ(back.mag.n_rejected, cal.mag.n_rejected);
  EXPECT_EQ(back.acc.offset_ms2, cal.acc.offset_ms2);
  EXPECT_EQ(back.acc.matrix, cal.acc.matrix);
  EXPECT_EQ(back.acc.residual_rms_ms2, cal.acc.residual_rms_ms2);
  EXPECT_EQ(back.acc.n_poses, cal.acc.n_poses);

  // Missing dip is written as null and read back as absent; a default calibration is the identity.
  Calibration none;
  orient::saveCalibration(none, path);
  const Calibration none_back = orient::loadCalibration(path);
  EXPECT_FALSE(none_back.mag.dip_deg.has_value());
  const Vec3d v(1.0, -2.0, 3.0);
  EXPECT_EQ(none_back.applyMag(v), v);
  EXPECT_EQ(none_back.applyAcc(v), v);
  EXPECT_NE(orient::calibrationToJson(none).find("\"dip_deg\": null"), std::string::npos);
}

TEST(CalibrationJson, ApplyMatchesModel) {
  const Calibration cal = sampleCalibration();
  std::vector<Vec3d> raw = {Vec3d(10.0, 20.0, -30.0), Vec3d(-5.0, 0.5, 44.0)};
  const std::vector<Vec3d> copy = raw;
  cal.applyMagInPlace(raw);
  for (std::size_t i = 0; i < raw.size(); ++i) {
    EXPECT_LT((raw[i] - cal.mag.matrix * (copy[i] - cal.mag.offset_uT)).norm(), 1e-12);
    EXPECT_LT((cal.applyAcc(copy[i]) - cal.acc.matrix * (copy[i] - cal.acc.offset_ms2)).norm(), 1e-12);
  }
}

/// Expects loadCalibration of `text` to throw a CalibrationError naming the file and `problem`.
void expectLoadError(const TempDir& dir, const std::string& text, const std::string& problem) {
  const std::string path = dir.file("bad.json");
  {
    std::ofstream out(path);
    out << text;
  }
  try {
    (void)orient::loadCalibration(path);
    ADD_FAILURE() << "accepted: " << text;
  } catch (const CalibrationError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    EXPECT_NE(msg.find(problem), std::string::npos) << "expected '" << problem << "' in: " << msg;
  }
}

std::string replaced(std::string s, const std::string& from, const std::string& to) {
  const auto pos = s.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  if (pos != std::string::npos) s.replace(pos, from.size(), to);
  return s;
}

TEST(CalibrationJson, LoadRejectsBadFiles) {
  const TempDir dir;
  Calibration cal;
  cal.mag.offset_uT = Vec3d(1.5, 2.5, 3.5);
  cal.acc.n_poses = 7;
  const std::string good = orient::calibrationToJson(cal);
  ASSERT_NE(good.find("\"version\": 1"), std::string::npos);
  ASSERT_NE(good.find("1.5,"), std::string::npos);

  expectLoadError(dir, replaced(good, "\"version\": 1", "\"version\": 2"), "unsupported version 2");
  expectLoadError(dir, replaced(good, "\"orient-calibration\"", "\"something-else\""), "format");
  expectLoadError(dir, replaced(good, "1.5,", "NaN,"), "not valid JSON");
  expectLoadError(dir, replaced(good, "1.5,", "null,"), "mag.offset_uT[0] is null, expected a finite number");
  expectLoadError(dir, replaced(good, "1.5,", "1e999,"), "not valid JSON");  // overflows a double
  expectLoadError(dir, replaced(good, "1.5,", "\"1.5\","), "mag.offset_uT[0]");
  expectLoadError(dir, replaced(good, "2.5,", ""), "mag.offset_uT must be an array of 3 numbers");
  expectLoadError(dir, replaced(good, "\"n_poses\": 7", "\"n_poses\": -7"), "acc.n_poses");
  expectLoadError(dir, "{\"format\": \"orient-calibration\", \"version\": 1}", "missing object \"mag\"");

  Calibration bad = cal;
  bad.mag.matrix(0, 0) = -1.0;  // symmetric, not positive definite
  expectLoadError(dir, orient::calibrationToJson(bad), "mag.matrix is not positive definite");
  bad = cal;
  bad.mag.matrix(0, 1) = 0.2;  // not symmetric
  expectLoadError(dir, orient::calibrationToJson(bad), "mag.matrix is not symmetric");
  bad = cal;
  bad.acc.matrix = Vec3d(1.0, -1.0, 1.0).asDiagonal();  // an axis flip
  expectLoadError(dir, orient::calibrationToJson(bad), "acc.matrix is not positive definite");
  // Shape: a 2x3 matrix.
  expectLoadError(dir,
                  replaced(orient::calibrationToJson(cal),
                           "],\n      [\n        0.0,\n        0.0,\n        1.0\n      ]", "]"),
                  "mag.matrix must be a 3x3");

  // Saving refuses what loading would refuse, and a missing file is reported by name.
  EXPECT_THROW(orient::saveCalibration(bad, dir.file("x.json")), CalibrationError);
  try {
    (void)orient::loadCalibration(dir.file("missing.json"));
    ADD_FAILURE();
  } catch (const CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("missing.json"), std::string::npos);
  }
}

// ---- real data ------------------------------------------------------------------------------------

TEST(CalibrateMag, BroadTrialIsNearIdentity) {
  const std::string path = std::string(ORIENT_SHARED_DIR) + "/data/broad/02_undisturbed_slow_rotation_B.hdf5";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "BROAD data not found at " << path;
  const orient::BroadTrial trial = orient::readBroad(path);
  std::vector<Vec3d> mag, acc;
  for (Eigen::Index i = 0; i < trial.imu_mag.rows(); ++i) {
    mag.emplace_back(trial.imu_mag.row(i).transpose());
    acc.emplace_back(trial.imu_acc.row(i).transpose());
  }
  const orient::MagCalibrationResult res = orient::calibrateMag(mag, &acc);
  const orient::MagCalibration& cal = res.calibration;
  // The BROAD magnetometers are calibrated already: the fit must be close to the identity.
  const double s = cal.matrix.trace() / 3.0;
  EXPECT_LT(cal.offset_uT.norm(), 2.0);
  EXPECT_LT((cal.matrix - s * Mat3d::Identity()).cwiseAbs().maxCoeff(), 0.03);
  EXPECT_NEAR(s, 1.0, 0.03);
  EXPECT_LT(cal.residual_rms_uT, 1.0);
  ASSERT_TRUE(cal.dip_deg.has_value());
  EXPECT_GT(*cal.dip_deg, 55.0);  // Berlin: about 67°
  EXPECT_LT(*cal.dip_deg, 75.0);
}

}  // namespace
