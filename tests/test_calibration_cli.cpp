// Tests of `orient calibrate mag|acc` and `orient run --calibration`: run the built binary
// (ORIENT_CLI_PATH) on recordings simulated and written by the test.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "orient/calibration.hpp"
#include "orient/metrics.hpp"
#include "orient/simulate.hpp"
#include "support.hpp"

namespace {

namespace fs = std::filesystem;
using orient::Mat3d;
using orient::Vec3d;
using Quatd = orient::Quat<double>;

Mat3d softIron() {
  Mat3d s;
  s << 1.15, 0.05, 0.05,  //
      0.05, 0.90, 0.05,   //
      0.05, 0.05, 1.05;
  return s;
}
const Vec3d kHardIron(15.0, -10.0, 25.0);  // µT

using Result = orient::test::ProcessResult;

/// Runs `orient ARGS`, capturing both output streams (scratch files in `dir`).
Result runCli(const std::string& args, const fs::path& dir) {
  return orient::test::runProgram(ORIENT_CLI_PATH, args, dir);
}

class CalibrateCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(ORIENT_BINARY_DIR) / "test_calibration_cli" /
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  [[nodiscard]] std::string path(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

/// Writes samples as an `orient run` input CSV (t, gyr rad/s, acc m/s², mag µT).
void writeCsv(const std::string& file, const std::vector<double>& t, const std::vector<Vec3d>& gyr,
              const std::vector<Vec3d>& acc, const std::vector<Vec3d>& mag) {
  std::FILE* f = std::fopen(file.c_str(), "w");
  ASSERT_NE(f, nullptr) << file;
  std::fprintf(f, "t,gx,gy,gz,ax,ay,az,mx,my,mz\n");
  for (std::size_t k = 0; k < t.size(); ++k) {
    std::fprintf(f, "%.6f,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g\n", t[k], gyr[k](0), gyr[k](1),
                 gyr[k](2), acc[k](0), acc[k](1), acc[k](2), mag[k](0), mag[k](1), mag[k](2));
  }
  std::fclose(f);
}

/// A simulated recording turned through many orientations, magnetometer distorted (S·m + o).
orient::SimResult distortedRecording(const std::string& file) {
  orient::SimConfig c;
  c.duration = 120.0;
  c.max_rate_dps = 150.0;
  c.rest_every = 15.0;
  c.seed = 1;
  const orient::SimResult sim = orient::simulate(c);
  std::vector<double> t;
  std::vector<Vec3d> gyr, acc, mag;
  for (const orient::SimSample& s : sim.imu) {
    t.push_back(s.t);
    gyr.push_back(s.gyr_body);
    acc.push_back(s.acc_body);
    mag.push_back(softIron() * s.mag_body + kHardIron);
  }
  writeCsv(file, t, gyr, acc, mag);
  return sim;
}

/// Quaternion columns of an `orient run` output CSV (qw,qx,qy,qz = columns 2..5).
std::vector<Quatd> readEstimates(const std::string& file) {
  std::ifstream in(file);
  std::string line;
  std::getline(in, line);  // header
  EXPECT_EQ(line.rfind("t,qw,qx,qy,qz", 0), 0u) << line;
  std::vector<Quatd> q;
  while (std::getline(in, line)) {
    double v[5];
    const char* p = line.c_str();
    for (double& x : v) {
      char* end = nullptr;
      x = std::strtod(p, &end);
      p = *end == ',' ? end + 1 : end;
    }
    q.emplace_back(v[1], v[2], v[3], v[4]);
  }
  return q;
}

/// Heading RMSE (deg) of the estimates against the truth over the second half.
double headingRmseSecondHalf(const std::vector<Quatd>& est, const orient::SimResult& sim) {
  EXPECT_EQ(est.size(), sim.truth.size());
  std::vector<Quatd> e, r;
  for (std::size_t k = est.size() / 2; k < est.size() && k < sim.truth.size(); ++k) {
    e.push_back(est[k]);
    r.push_back(sim.truth[k].q_earth_body);
  }
  return orient::rmse(orient::computeErrors(e, r)).heading_deg;
}

TEST_F(CalibrateCli, MagFitWrittenAndLoadable) {
  distortedRecording(path("rec.csv"));
  const Result r = runCli("calibrate mag " + path("rec.csv") + " -o " + path("cal.json"), dir_);
  ASSERT_EQ(r.code, 0) << r.output();
  EXPECT_NE(r.output().find("hard-iron offset"), std::string::npos) << r.output();
  EXPECT_NE(r.output().find("coverage"), std::string::npos) << r.output();
  EXPECT_NE(r.output().find("dip:"), std::string::npos) << r.output();

  const orient::Calibration cal = orient::loadCalibration(path("cal.json"));
  EXPECT_LT((cal.mag.offset_uT - kHardIron).norm(), 0.5);
  const Mat3d ms = cal.mag.matrix * softIron();
  EXPECT_LT((ms / (ms.trace() / 3.0) - Mat3d::Identity()).cwiseAbs().maxCoeff(), 0.01);
  ASSERT_TRUE(cal.mag.dip_deg.has_value());
  EXPECT_NEAR(*cal.mag.dip_deg, 60.0, 1.0);
  EXPECT_EQ(cal.acc.n_poses, 0u);  // acc section untouched (identity)
  EXPECT_TRUE(cal.acc.matrix.isIdentity());

  // Without -o the JSON goes to stdout.
  const Result s = runCli("calibrate mag -q " + path("rec.csv"), dir_);
  ASSERT_EQ(s.code, 0) << s.output();
  EXPECT_NO_THROW((void)orient::calibrationFromJson(s.out, "stdout"));
}

TEST_F(CalibrateCli, OnePlaneRecordingRefusedWithExitCode3) {
  // Level sensor turning about the vertical only: the field directions lie on a cone, one plane.
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  const Vec3d field_enu(0.0, 25.0, -43.3);
  std::vector<double> t;
  std::vector<Vec3d> gyr, acc, mag;
  const double rate = 100.0, yaw_rate = 0.8;  // rad/s
  for (int k = 0; k < 3000; ++k) {
    const double tk = k / rate;
    const Mat3d r = Eigen::AngleAxisd(yaw_rate * tk, Vec3d::UnitZ()).toRotationMatrix();
    t.push_back(tk);
    gyr.push_back(Vec3d(0, 0, yaw_rate) + 0.01 * Vec3d(n(rng), n(rng), n(rng)));
    acc.push_back(Vec3d(0, 0, 9.81) + 0.05 * Vec3d(n(rng), n(rng), n(rng)));
    mag.push_back(softIron() * (r.transpose() * field_enu) + kHardIron + 0.3 * Vec3d(n(rng), n(rng), n(rng)));
  }
  writeCsv(path("plane.csv"), t, gyr, acc, mag);
  const Result r = runCli("calibrate mag " + path("plane.csv") + " -o " + path("cal.json"), dir_);
  EXPECT_EQ(r.code, 3) << r.output();
  EXPECT_NE(r.output().find("plane.csv"), std::string::npos) << r.output();
  EXPECT_NE(r.output().find("orientations"), std::string::npos) << r.output();
  EXPECT_FALSE(fs::exists(path("cal.json")));

  // The accelerometer of this recording has no still pose at all: refused as well.
  const Result a = runCli("calibrate acc " + path("plane.csv") + " -o " + path("cal.json"), dir_);
  EXPECT_EQ(a.code, 3) << a.output();
  EXPECT_NE(a.output().find("still poses"), std::string::npos) << a.output();
  EXPECT_FALSE(fs::exists(path("cal.json")));
}

TEST_F(CalibrateCli, AccAndMagCalibratedIntoOneFile) {
  // Still poses in 14 attitudes (2.5 s each, 1 s turns in between) with a known bias and scale.
  const Vec3d bias(0.15, -0.1, 0.2);
  const Vec3d scale(1.02, 0.98, 1.01);
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0.0, 1.0);
  const double rate = 100.0;
  std::vector<double> t;
  std::vector<Vec3d> gyr, acc, mag;
  Quatd q = Quatd::Identity();
  const Vec3d field_enu(0.0, 25.0, -43.3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int pose = 0; pose < 14; ++pose) {
    const Vec3d w = 2.0 * Vec3d(u(rng), u(rng), u(rng)).normalized();  // rad/s during the turn
    for (int k = 0; k < 350; ++k) {
      const bool turning = pose > 0 && k < 100;
      const Vec3d w_k = turning ? w : Vec3d::Zero();
      if (turning) q = (q * Quatd(Eigen::AngleAxisd(w.norm() / rate, w.normalized()))).normalized();
      const Mat3d rt = q.toRotationMatrix().transpose();
      t.push_back(static_cast<double>(t.size()) / rate);
      gyr.push_back(w_k + 0.005 * Vec3d(n(rng), n(rng), n(rng)));
      acc.push_back(scale.asDiagonal() * (rt * Vec3d(0, 0, 9.81)) + bias +
                    0.02 * Vec3d(n(rng), n(rng), n(rng)));
      mag.push_back(rt * field_enu + 0.2 * Vec3d(n(rng), n(rng), n(rng)));
    }
  }
  writeCsv(path("poses.csv"), t, gyr, acc, mag);
  distortedRecording(path("rec.csv"));

  const Result m = runCli("calibrate mag " + path("rec.csv") + " -o " + path("cal.json"), dir_);
  ASSERT_EQ(m.code, 0) << m.output();
  const Result a = runCli("calibrate acc " + path("poses.csv") + " -o " + path("cal.json"), dir_);
  ASSERT_EQ(a.code, 0) << a.output();
  EXPECT_NE(a.output().find("mag section kept"), std::string::npos) << a.output();

  const orient::Calibration cal = orient::loadCalibration(path("cal.json"));
  EXPECT_LT((cal.mag.offset_uT - kHardIron).norm(), 0.5);  // mag section kept
  EXPECT_GT(cal.mag.field_norm_uT, 0.0);
  EXPECT_GE(cal.acc.n_poses, 10u);
  // corrected = M (raw − o) with raw = D·a + b: M·D ≈ I (up to g / 9.81) and o ≈ b.
  EXPECT_LT((cal.acc.offset_ms2 - bias).norm(), 0.03);
  const Mat3d md = cal.acc.matrix * Mat3d(scale.asDiagonal());
  EXPECT_LT((md - (orient::kStandardGravity / 9.81) * Mat3d::Identity()).cwiseAbs().maxCoeff(), 0.005);

  // Re-running mag into the file keeps the acc section.
  const Result m2 = runCli("calibrate mag -q " + path("rec.csv") + " -o " + path("cal.json"), dir_);
  ASSERT_EQ(m2.code, 0) << m2.output();
  const orient::Calibration cal2 = orient::loadCalibration(path("cal.json"));
  EXPECT_EQ(cal2.acc.n_poses, cal.acc.n_poses);
  EXPECT_TRUE(cal2.acc.offset_ms2.isApprox(cal.acc.offset_ms2));
}

TEST_F(CalibrateCli, RunWithCalibrationCorrectsHeading) {
  const orient::SimResult sim = distortedRecording(path("rec.csv"));
  ASSERT_EQ(runCli("calibrate mag -q " + path("rec.csv") + " -o " + path("cal.json"), dir_).code, 0);

  const Result raw = runCli("run -q " + path("rec.csv") + " -o " + path("raw.csv"), dir_);
  ASSERT_EQ(raw.code, 0) << raw.output();
  const Result cal = runCli(
      "run -q " + path("rec.csv") + " --calibration " + path("cal.json") + " -o " + path("cal.csv"), dir_);
  ASSERT_EQ(cal.code, 0) << cal.output();
  const double rmse_raw = headingRmseSecondHalf(readEstimates(path("raw.csv")), sim);
  const double rmse_cal = headingRmseSecondHalf(readEstimates(path("cal.csv")), sim);
  std::printf("orient run heading RMSE (second half): without calibration %.2f deg, with %.2f deg\n",
              rmse_raw, rmse_cal);
  EXPECT_LT(rmse_cal, 2.0);
  EXPECT_LT(rmse_cal, 0.25 * rmse_raw);

  // A missing calibration file is an I/O error (4), an invalid one bad data (3), named in the message.
  const Result missing = runCli(
      "run -q " + path("rec.csv") + " --calibration " + path("none.json") + " -o " + path("x.csv"), dir_);
  EXPECT_EQ(missing.code, 4) << missing.output();
  EXPECT_NE(missing.output().find("none.json"), std::string::npos) << missing.output();
  {
    std::ofstream bad(path("bad.json"));
    bad << R"({"format": "orient-calibration", "version": 99, "mag": {}, "acc": {}})";
  }
  const Result invalid = runCli(
      "run -q " + path("rec.csv") + " --calibration " + path("bad.json") + " -o " + path("x.csv"), dir_);
  EXPECT_EQ(invalid.code, 3) << invalid.output();
  EXPECT_NE(invalid.output().find("bad.json"), std::string::npos) << invalid.output();
  EXPECT_FALSE(fs::exists(path("x.csv")));
}

}  // namespace
