// Tests of the BROAD error metrics and the per-group aggregation.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <vector>

#include "orient/errors.hpp"
#include "orient/metrics.hpp"
#include "orient/rotation.hpp"
#include "support.hpp"

namespace {

using Quatd = orient::Quat<double>;
using Vec3d = orient::Vec3<double>;
using orient::deg2rad;
using orient::rad2deg;

Quatd rotX(double deg) { return Quatd(Eigen::AngleAxisd(deg2rad(deg), Vec3d::UnitX())); }
Quatd rotZ(double deg) { return Quatd(Eigen::AngleAxisd(deg2rad(deg), Vec3d::UnitZ())); }
Quatd rotAxis(double deg, const Vec3d& axis) {
  return Quatd(Eigen::AngleAxisd(deg2rad(deg), axis.normalized()));
}

const double kNaN = std::numeric_limits<double>::quiet_NaN();

TEST(Metrics, PureHeadingError) {
  const Quatd r = orient::eulerToQuat(0.3, -0.4, 1.1);
  const Quatd q = rotZ(10.0) * r;  // 10° about the earth vertical
  EXPECT_NEAR(rad2deg(orient::totalError(q, r)), 10.0, 1e-9);
  EXPECT_NEAR(rad2deg(orient::headingError(q, r)), 10.0, 1e-9);
  EXPECT_NEAR(rad2deg(orient::inclinationError(q, r)), 0.0, 1e-6);
  // A sensor-frame rotation about the sensor's z axis is NOT a pure heading error for a tilted sensor.
  const Quatd q_body = r * rotZ(10.0);
  EXPECT_GT(rad2deg(orient::inclinationError(q_body, r)), 1.0);
}

TEST(Metrics, PureTiltError) {
  const Quatd r = orient::eulerToQuat(-0.2, 0.5, -2.0);
  for (const Vec3d& axis : {Vec3d(1, 0, 0), Vec3d(0, 1, 0), Vec3d(1, -2, 0)}) {
    const Quatd q = rotAxis(7.0, axis) * r;  // horizontal axis in the earth frame
    const auto a = orient::errorAngles(q, r);
    EXPECT_NEAR(rad2deg(a.inclination), 7.0, 1e-9);
    EXPECT_NEAR(rad2deg(a.heading), 0.0, 1e-9);
    EXPECT_NEAR(rad2deg(a.total), 7.0, 1e-9);
  }
}

TEST(Metrics, CombinedErrorKnownValues) {
  // e = Rz(30°) ⊗ Rx(40°): e_w = cos15°·cos20°, e_z = sin15°·cos20°, so heading = 30°,
  // inclination = 40° and total = 2·acos(cos15°·cos20°) = 2·acos(0.907673) = 49.6284° (≠ √(30² + 40²) = 50°).
  const double total_expected = 2.0 * rad2deg(std::acos(std::cos(deg2rad(15.0)) * std::cos(deg2rad(20.0))));
  EXPECT_NEAR(total_expected, 49.6284, 1e-3);
  const Quatd r = orient::eulerToQuat(0.1, 0.2, 0.3);
  for (const Quatd& e : {Quatd(rotZ(30.0) * rotX(40.0)), Quatd(rotX(40.0) * rotZ(30.0))}) {
    const auto a = orient::errorAngles(e * r, r);
    EXPECT_NEAR(rad2deg(a.heading), 30.0, 1e-9);
    EXPECT_NEAR(rad2deg(a.inclination), 40.0, 1e-9);
    EXPECT_NEAR(rad2deg(a.total), total_expected, 1e-9);
  }
  // The error quaternion is q ⊗ r*.
  const Quatd q = rotZ(30.0) * rotX(40.0) * r;
  EXPECT_LT(orient::angleBetween(orient::errorQuat(q, r), Quatd(rotZ(30.0) * rotX(40.0))), 1e-12);
}

TEST(Metrics, SignInvarianceAndLargeErrors) {
  const Quatd r = orient::eulerToQuat(0.7, -0.1, 2.5);
  const Quatd q = rotAxis(25.0, Vec3d(0.3, -1.0, 0.6)) * r;
  const Quatd mq(-q.w(), -q.x(), -q.y(), -q.z()), mr(-r.w(), -r.x(), -r.y(), -r.z());
  const auto a = orient::errorAngles(q, r);
  for (const auto& b :
       {orient::errorAngles(mq, r), orient::errorAngles(q, mr), orient::errorAngles(mq, mr)}) {
    EXPECT_NEAR(a.total, b.total, 1e-12);
    EXPECT_NEAR(a.heading, b.heading, 1e-12);
    EXPECT_NEAR(a.inclination, b.inclination, 1e-12);
  }
  EXPECT_NEAR(rad2deg(a.total), 25.0, 1e-9);
  // 180° heading error: e_w = 0, atan(|e_z/e_w|) → π without NaN.
  const auto h = orient::errorAngles(rotZ(180.0) * r, r);
  EXPECT_NEAR(rad2deg(h.heading), 180.0, 1e-6);
  EXPECT_NEAR(rad2deg(h.total), 180.0, 1e-6);
  EXPECT_NEAR(rad2deg(h.inclination), 0.0, 1e-6);
  // Identical orientations: exactly zero (no NaN from clamping).
  const auto z = orient::errorAngles(r, r);
  EXPECT_EQ(z.total, 0.0);
  EXPECT_EQ(z.inclination, 0.0);
  EXPECT_EQ(z.heading, 0.0);
  // A slightly unnormalised estimate gives the same angles.
  const Quatd q2(q.coeffs() * 1.001);
  EXPECT_NEAR(orient::totalError(q2, r), a.total, 1e-12);
}

TEST(Metrics, SeriesNaNReferenceAndMask) {
  const Quatd base = orient::eulerToQuat(0.2, 0.3, 0.4);
  const Quatd nanq(kNaN, kNaN, kNaN, kNaN);
  // heading errors 3°, NaN-reference, 4°, 12° (masked out); plus a tilt sample of 5°.
  std::vector<Quatd> ref = {base, nanq, base, base, base};
  std::vector<Quatd> est = {rotZ(3.0) * base, base, rotZ(-4.0) * base, rotZ(12.0) * base, rotX(5.0) * base};
  const auto s = orient::computeErrors(est, ref);
  ASSERT_EQ(s.size(), 5u);
  EXPECT_TRUE(std::isnan(s.total_deg[1]) && std::isnan(s.heading_deg[1]) && std::isnan(s.inclination_deg[1]));
  EXPECT_NEAR(s.heading_deg[2], 4.0, 1e-9);

  const std::vector<bool> mask = {true, true, true, false, true};
  const auto r = orient::rmse(s, mask);
  EXPECT_EQ(r.n, 3u);  // sample 1: NaN reference, sample 3: masked
  EXPECT_NEAR(r.heading_deg, std::sqrt((9.0 + 16.0 + 0.0) / 3.0), 1e-9);
  EXPECT_NEAR(r.inclination_deg, std::sqrt(25.0 / 3.0), 1e-6);
  EXPECT_NEAR(r.total_deg, std::sqrt((9.0 + 16.0 + 25.0) / 3.0), 1e-9);

  const std::vector<std::uint8_t> bytes = {1, 1, 1, 0, 1};
  const auto rb = orient::rmse(s, std::span<const std::uint8_t>(bytes));
  EXPECT_EQ(rb.n, r.n);
  EXPECT_DOUBLE_EQ(rb.total_deg, r.total_deg);

  const auto all = orient::rmse(s);
  EXPECT_EQ(all.n, 4u);
  EXPECT_NEAR(all.heading_deg, std::sqrt((9.0 + 16.0 + 144.0) / 4.0), 1e-9);

  const auto none = orient::rmse(s, std::vector<bool>(5, false));
  EXPECT_EQ(none.n, 0u);
  EXPECT_TRUE(std::isnan(none.total_deg));

  EXPECT_THROW((void)orient::rmse(s, std::vector<bool>(4, true)), std::invalid_argument);
  EXPECT_THROW((void)orient::computeErrors(std::span<const Quatd>(est).first(4), ref), std::invalid_argument);
}

TEST(Metrics, MatrixOverloadMatchesQuaternionOverload) {
  std::vector<Quatd> est, ref;
  Eigen::MatrixXd E(6, 4), R(6, 4);
  for (int k = 0; k < 6; ++k) {
    ref.push_back(orient::eulerToQuat(0.1 * k, -0.2 * k, 0.3 * k));
    est.push_back(rotAxis(2.0 + k, Vec3d(1.0, 0.5 * k, 2.0 - k)) * ref.back());
    E.row(k) = orient::toWxyz(est.back()).transpose();
    R.row(k) = orient::toWxyz(ref.back()).transpose();
  }
  R.row(3).setConstant(kNaN);
  ref[3] = Quatd(kNaN, kNaN, kNaN, kNaN);
  const auto a = orient::computeErrors(est, ref);
  const auto b = orient::computeErrors(E, R);
  ASSERT_EQ(b.size(), 6u);
  for (int k = 0; k < 6; ++k) {
    if (k == 3) {
      EXPECT_TRUE(std::isnan(b.total_deg[3]));
      continue;
    }
    EXPECT_DOUBLE_EQ(a.total_deg[k], b.total_deg[k]);
    EXPECT_DOUBLE_EQ(a.heading_deg[k], b.heading_deg[k]);
    EXPECT_DOUBLE_EQ(a.inclination_deg[k], b.inclination_deg[k]);
    EXPECT_NEAR(a.total_deg[k], 2.0 + k, 1e-9);
  }
  EXPECT_THROW((void)orient::computeErrors(Eigen::MatrixXd(6, 3), R), std::invalid_argument);
  EXPECT_THROW((void)orient::computeErrors(Eigen::MatrixXd(5, 4), R), std::invalid_argument);
}

/// A JSON file with `content` in a temporary directory of its own, removed with it.
class TempFile {
 public:
  TempFile(const std::string& name, const std::string& content)
      : path_(dir_.write(name + ".json", content)) {}
  const std::filesystem::path& path() const { return path_; }

 private:
  orient::test::TempDir dir_{"orient_test_metrics"};
  std::filesystem::path path_;
};

TEST(Metrics, GroupAggregationOnSyntheticTrials) {
  const TempFile f("orient_trials", R"({
    "groups": [{"name": "all_trials", "level": 0}, {"name": "rotation", "level": 2},
               {"name": "disturbed", "level": 1}, {"name": "empty", "level": 2}],
    "trials": {
      "t1": {"description": "a", "groups": ["all_trials", "rotation"]},
      "t2": {"description": "b", "groups": ["all_trials", "rotation"]},
      "t3": {"description": "c", "groups": ["all_trials", "disturbed"]},
      "t4": {"description": "d", "groups": ["all_trials", "disturbed"]},
      "t5": {"description": "e", "groups": ["all_trials", "empty"]}
    }})");
  const auto trials = orient::loadBroadTrials(f.path());
  ASSERT_EQ(trials.groups.size(), 4u);
  EXPECT_EQ(trials.groups[2], "disturbed");
  ASSERT_EQ(trials.trials.size(), 5u);
  EXPECT_EQ(trials.trials.at("t3").at(1), "disturbed");

  std::map<std::string, orient::Rmse> res;
  res["t1"] = {2.0, 1.0, 1.5, 100};
  res["t2"] = {4.0, 3.0, 2.5, 100};
  res["t3"] = {10.0, 8.0, 6.0, 50};
  res["t5"] = {kNaN, kNaN, kNaN, 0};      // not evaluated (no valid sample): skipped
  res["other"] = {99.0, 99.0, 99.0, 10};  // not in the dataset: ignored
  // t4 absent: skipped
  const auto g = orient::groupMeans(f.path(), res);
  ASSERT_EQ(g.count("all_trials"), 1u);
  EXPECT_EQ(g.at("all_trials").count, 3u);
  EXPECT_NEAR(g.at("all_trials").total_deg, (2.0 + 4.0 + 10.0) / 3.0, 1e-12);
  EXPECT_NEAR(g.at("all_trials").heading_deg, (1.0 + 3.0 + 8.0) / 3.0, 1e-12);
  EXPECT_NEAR(g.at("all_trials").inclination_deg, (1.5 + 2.5 + 6.0) / 3.0, 1e-12);
  EXPECT_EQ(g.at("rotation").count, 2u);
  EXPECT_NEAR(g.at("rotation").total_deg, 3.0, 1e-12);
  EXPECT_EQ(g.at("disturbed").count, 1u);
  EXPECT_NEAR(g.at("disturbed").heading_deg, 8.0, 1e-12);
  EXPECT_EQ(g.count("empty"), 0u);
  EXPECT_EQ(g.size(), 3u);
}

TEST(Metrics, TrialsJsonErrors) {
  // A missing file is an I/O error (exit code 4) naming the file.
  try {
    (void)orient::loadBroadTrials("/nonexistent/dir/trials.json");
    ADD_FAILURE() << "no error for a missing trials.json";
  } catch (const orient::IoError& e) {
    EXPECT_EQ(e.file(), "/nonexistent/dir/trials.json");
    EXPECT_EQ(orient::exitCodeFor(e), orient::kExitIo);
  }
  EXPECT_THROW((void)orient::groupMeans(std::filesystem::path("/nonexistent/dir/trials.json"), {}),
               orient::IoError);
  // Content that is not BROAD's trials.json is a data error (exit code 3) naming the file.
  const TempFile bad("orient_bad", "{ not json");
  const TempFile wrong("orient_wrong", R"({"groups": {"a": 1}, "trials": {}})");
  const TempFile nogroups("orient_nogroups", R"({"groups": [{"name": "x"}], "trials": {"t": {}}})");
  for (const TempFile* f : {&bad, &wrong, &nogroups}) {
    try {
      (void)orient::loadBroadTrials(f->path());
      ADD_FAILURE() << "no error for " << f->path();
    } catch (const orient::DataError& e) {
      EXPECT_EQ(e.file(), f->path().string());
      EXPECT_EQ(orient::exitCodeFor(e), orient::kExitData);
    }
  }
}

TEST(Metrics, RealBroadTrialsJson) {
  const std::filesystem::path p = std::filesystem::path(ORIENT_SHARED_DIR) / "data/broad/trials.json";
  if (!std::filesystem::exists(p)) GTEST_SKIP() << "BROAD trials.json not found at " << p;
  const auto t = orient::loadBroadTrials(p);
  EXPECT_EQ(t.trials.size(), 39u);
  EXPECT_EQ(t.groups.front(), "all_trials");
  std::map<std::string, orient::Rmse> res;
  res["02_undisturbed_slow_rotation_B"] = {3.0, 2.0, 1.0, 10};
  const auto g = orient::groupMeans(t, res);
  EXPECT_EQ(g.at("all_trials").count, 1u);
  EXPECT_EQ(g.at("rotation").count, 1u);
  EXPECT_EQ(g.count("disturbed"), 0u);
}

}  // namespace
