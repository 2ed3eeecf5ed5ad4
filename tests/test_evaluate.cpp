// Tests of the evaluation layer (evaluate.hpp): filter dispatch, per-trial scoring with known error
// rotations, dataset aggregation, orientation-CSV comparison, and (when present) the real BROAD data.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "orient/evaluate.hpp"
#include "orient/simulate.hpp"
#include "support.hpp"

using namespace orient;

namespace {

constexpr double kD2R = std::numbers::pi / 180.0;

// A synthetic BROAD trial: a sensor resting level (north-facing) for `n` samples at 100 Hz; the
// reference is the identity rotated by `ref_err` (so every filter's error is known).
BroadTrial stillTrial(std::size_t n, const Quat<double>& ref) {
  BroadTrial t;
  t.sampling_rate = 100.0;
  t.imu_gyr = MatX3RowMajor::Zero(static_cast<Eigen::Index>(n), 3);
  t.imu_acc = MatX3RowMajor::Zero(static_cast<Eigen::Index>(n), 3);
  t.imu_mag = MatX3RowMajor::Zero(static_cast<Eigen::Index>(n), 3);
  t.opt_quat = MatX4RowMajor::Zero(static_cast<Eigen::Index>(n), 4);
  const double dip = 60.0 * kD2R;
  for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(n); ++i) {
    t.imu_acc.row(i) << 0.0, 0.0, 9.81;
    t.imu_mag.row(i) << 0.0, 45.0 * std::cos(dip), -45.0 * std::sin(dip);
    t.opt_quat.row(i) << ref.w(), ref.x(), ref.y(), ref.z();
  }
  t.movement.assign(n, 1);
  return t;
}

}  // namespace

TEST(Evaluate, FilterNamesRoundTrip) {
  for (FilterKind k : {FilterKind::Ekf21, FilterKind::Madgwick, FilterKind::Mahony}) {
    EXPECT_EQ(parseFilterKind(filterName(k)), k);
  }
  EXPECT_THROW((void)parseFilterKind("vqf"), UsageError);
}

// Reference = identity turned 5° about the vertical: the heading error is 5°, the inclination 0;
// turned 3° about east: inclination 3°, heading 0. Every filter starts at the true (identity)
// orientation of a still, level sensor, so the RMSEs must equal the imposed errors.
TEST(Evaluate, KnownErrorRotationsGiveKnownRmse) {
  const Quat<double> yaw5(Eigen::AngleAxisd(5.0 * kD2R, Vec3<double>::UnitZ()));
  const Quat<double> tilt3(Eigen::AngleAxisd(3.0 * kD2R, Vec3<double>::UnitX()));
  for (FilterKind k : {FilterKind::Ekf21, FilterKind::Madgwick, FilterKind::Mahony}) {
    FilterConfig c;
    c.kind = k;
    const TrialEvaluation h = evaluateTrial(c, stillTrial(500, yaw5), "yaw", true);
    EXPECT_NEAR(h.rmse.heading_deg, 5.0, 0.05) << filterName(k);
    EXPECT_NEAR(h.rmse.total_deg, 5.0, 0.05) << filterName(k);
    EXPECT_LT(h.rmse.inclination_deg, 0.05) << filterName(k);
    EXPECT_EQ(h.rmse.n, 500u);
    EXPECT_EQ(h.errors.size(), 500u);
    const TrialEvaluation i = evaluateTrial(c, stillTrial(500, tilt3), "tilt", false);
    EXPECT_NEAR(i.rmse.inclination_deg, 3.0, 0.05) << filterName(k);
    EXPECT_LT(i.rmse.heading_deg, 0.05) << filterName(k);
    EXPECT_EQ(i.errors.size(), 0u);  // not kept
  }
}

TEST(Evaluate, MovementMaskAndNanReferenceRowsAreSkipped) {
  const Quat<double> yaw5(Eigen::AngleAxisd(5.0 * kD2R, Vec3<double>::UnitZ()));
  BroadTrial t = stillTrial(400, yaw5);
  for (Eigen::Index i = 0; i < 100; ++i) t.opt_quat.row(i).setConstant(std::nan(""));
  for (std::size_t i = 300; i < 400; ++i) t.movement[i] = 0;
  // Rows 300..399 get a huge error that must not count (outside movement).
  const Quat<double> yaw90(Eigen::AngleAxisd(90.0 * kD2R, Vec3<double>::UnitZ()));
  for (Eigen::Index i = 300; i < 400; ++i) t.opt_quat.row(i) << yaw90.w(), yaw90.x(), yaw90.y(), yaw90.z();
  const TrialEvaluation e = evaluateTrial(FilterConfig{}, t, "masked");
  EXPECT_EQ(e.rmse.n, 200u);
  EXPECT_NEAR(e.rmse.heading_deg, 5.0, 0.05);
}

TEST(Evaluate, SimulatedMotionIsTrackedByAllFilters) {
  // A real (simulated) motion: the EKF must beat a generous bound, and the result must not depend
  // on the number of threads.
  const SimResult sim = simulate(simScenario("slow"));
  const std::size_t n = sim.imu.size();
  BroadTrial t;
  t.sampling_rate = 1.0 / (sim.imu[1].t - sim.imu[0].t);
  t.imu_gyr.resize(static_cast<Eigen::Index>(n), 3);
  t.imu_acc.resize(static_cast<Eigen::Index>(n), 3);
  t.imu_mag.resize(static_cast<Eigen::Index>(n), 3);
  t.opt_quat.resize(static_cast<Eigen::Index>(n), 4);
  t.movement.assign(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    t.imu_gyr.row(k) = sim.imu[i].gyr_body.transpose();
    t.imu_acc.row(k) = sim.imu[i].acc_body.transpose();
    t.imu_mag.row(k) = sim.imu[i].mag_body.transpose();
    const Quat<double>& q = sim.truth[i].q_earth_body;
    t.opt_quat.row(k) << q.w(), q.x(), q.y(), q.z();
    t.movement[i] = sim.imu[i].t >= 10.0 ? 1 : 0;
  }
  BroadDataset ds;
  ds.structure.groups = {"all_trials", "odd"};
  ds.structure.trials["a"] = {"all_trials"};
  ds.structure.trials["b"] = {"all_trials", "odd"};
  ds.trials.push_back(LoadedTrial{"a", t});
  ds.trials.push_back(LoadedTrial{"b", t});
  EvalOptions one;
  one.threads = 1;
  EvalOptions two;
  two.threads = 2;
  const DatasetEvaluation e1 = evaluateDataset(ds, FilterConfig{}, one);
  const DatasetEvaluation e2 = evaluateDataset(ds, FilterConfig{}, two);
  ASSERT_EQ(e1.trials.size(), 2u);
  EXPECT_LT(e1.trials[0].rmse.total_deg, 3.0);
  EXPECT_EQ(e1.trials[0].rmse.total_deg, e2.trials[1].rmse.total_deg);
  EXPECT_EQ(e1.groups.at("all_trials").count, 2u);
  EXPECT_EQ(e1.groups.at("odd").count, 1u);
  EXPECT_EQ(e1.group_order, (std::vector<std::string>{"all_trials", "odd"}));
  FilterConfig mad;
  mad.kind = FilterKind::Madgwick;
  EXPECT_LT(evaluateDataset(ds, mad, one).trials[0].rmse.total_deg, 10.0);
  // Output formats carry the numbers.
  const std::string json = evaluationJson(e1, "ekf21");
  EXPECT_NE(json.find("\"all_trials\""), std::string::npos);
  std::ostringstream csv;
  writeEvaluationCsv(e1, csv);
  EXPECT_EQ(csv.str().rfind("kind,name,total_deg", 0), 0u);
  EXPECT_NE(formatEvaluationTable(e1).find("odd"), std::string::npos);
}

TEST(Evaluate, OrientationCsvComparison) {
  const orient::test::TempDir tmp("orient_test_evaluate");
  const std::filesystem::path& dir = tmp.path();
  const Quat<double> yaw10(Eigen::AngleAxisd(10.0 * kD2R, Vec3<double>::UnitZ()));
  {
    std::ofstream est(dir / "est.csv");
    est << "t,qw,qx,qy,qz\n";
    for (int i = 0; i < 10; ++i) est << i * 0.1 << ",1,0,0,0\n";
    std::ofstream ref(dir / "ref.csv");
    ref << "t;roll_deg;pitch_deg;yaw_deg\n";  // Euler reference, other delimiter, double rate
    for (int i = 0; i < 20; ++i) ref << i * 0.05 << ";0;0;10\n";
  }
  const OrientationSeries est = readOrientationCsv((dir / "est.csv").string());
  const OrientationSeries ref = readReference((dir / "ref.csv").string());
  ASSERT_EQ(est.q.size(), 10u);
  ASSERT_EQ(ref.q.size(), 20u);
  EXPECT_LT(angleBetween(ref.q[3], yaw10), 1e-12);
  std::vector<std::uint8_t> mask;
  const ErrorSeries e = compareSeries(est, ref, &mask);
  const Rmse r = rmse(e, std::span<const std::uint8_t>(mask));
  EXPECT_EQ(r.n, 10u);
  EXPECT_NEAR(r.heading_deg, 10.0, 1e-9);
  EXPECT_NEAR(r.inclination_deg, 0.0, 1e-9);
  // No orientation columns → DataError; missing file → IoError.
  {
    std::ofstream bad(dir / "bad.csv");
    bad << "t,a,b\n0,1,2\n";
  }
  EXPECT_THROW((void)readOrientationCsv((dir / "bad.csv").string()), DataError);
  EXPECT_THROW((void)readOrientationCsv((dir / "nope.csv").string()), IoError);
}

TEST(Evaluate, RealBroadTrialIfPresent) {
  const std::filesystem::path dir = std::filesystem::path(ORIENT_SHARED_DIR) / "data" / "broad";
  if (!std::filesystem::exists(dir / "trials.json")) GTEST_SKIP() << "BROAD data not found in " << dir;
  const std::vector<std::string> only = {"01_", "05_"};  // 01 is listed but not shipped
  const BroadDataset ds = loadBroadDataset(dir, only);
  ASSERT_EQ(ds.trials.size(), 1u);
  ASSERT_EQ(ds.missing.size(), 1u);  // an absent file is skipped, not an error
  EXPECT_EQ(ds.missing[0].rfind("01_", 0), 0u);
  const DatasetEvaluation e = evaluateDataset(ds, FilterConfig{});
  // Slow rotation with breaks, undisturbed: a working filter is within a few degrees.
  EXPECT_LT(e.trials[0].rmse.total_deg, 3.0);
  EXPECT_GT(e.trials[0].rmse.n, 10000u);
}

// Loading overlapped with filtering gives the same scores as loading first, for 1 and 2 workers.
TEST(Evaluate, OverlappedLoadingMatchesLoadThenScore) {
  const std::filesystem::path dir = std::filesystem::path(ORIENT_SHARED_DIR) / "data" / "broad";
  if (!std::filesystem::exists(dir / "trials.json")) GTEST_SKIP() << "BROAD data not found in " << dir;
  const std::vector<std::string> only = {"01_", "05_", "10_", "29_"};
  const DatasetEvaluation ref = evaluateDataset(loadBroadDataset(dir, only), FilterConfig{});
  for (unsigned threads : {1u, 2u}) {
    EvalOptions o;
    o.threads = threads;
    const DatasetEvaluation e = evaluateDatasetDir(dir, only, FilterConfig{}, o);
    ASSERT_EQ(e.trials.size(), 3u);
    EXPECT_EQ(e.missing, ref.missing);
    for (std::size_t i = 0; i < e.trials.size(); ++i) {
      EXPECT_EQ(e.trials[i].name, ref.trials[i].name);
      EXPECT_EQ(e.trials[i].rmse.total_deg, ref.trials[i].rmse.total_deg);
    }
    EXPECT_EQ(e.group_order, ref.group_order);
  }
  // A folder without trials.json is an error naming the file.
  try {
    (void)evaluateDatasetDir(dir / "nope", {}, FilterConfig{});
    FAIL() << "no exception";
  } catch (const IoError& err) {
    EXPECT_NE(std::string(err.what()).find("trials.json"), std::string::npos);
  }
}
