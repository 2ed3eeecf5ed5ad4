// Sensors at their own rates: a gyroscope-driven Ekf21 with accelerometer and magnetometer samples
// on some rows only (lock-step vs multi-rate), jittered per-sensor time stamps merged by
// mergeSensorStreams(), a magnetometer that stops for 60 s, and the CLI with a log whose
// magnetometer fields are empty on 9 rows of 10 and with separate sensor files.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "orient/ekf21.hpp"
#include "orient/io.hpp"
#include "orient/metrics.hpp"
#include "orient/simulate.hpp"
#include "support.hpp"

namespace orient {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
using Vec3d = Vec3<double>;

/// Which rows of a simulated recording carry an accelerometer / magnetometer sample.
struct Pattern {
  int acc_every = 1, acc_phase = 0;
  int mag_every = 1, mag_phase = 0;
  double mag_off_from = -1, mag_off_to = -1;  ///< s: no magnetometer samples in [from, to)
};

struct RunResult {
  std::vector<Quat<double>> q;
  ErrorSeries err;
};

RunResult runPattern(const SimResult& sim, const Pattern& p) {
  Ekf21d f;
  RunResult r;
  std::vector<Quat<double>> ref;
  for (std::size_t i = 0; i < sim.imu.size(); ++i) {
    const SimSample& s = sim.imu[i];
    const double dt = i == 0 ? 0.0 : s.t - sim.imu[i - 1].t;
    const int k = static_cast<int>(i);
    const bool acc = k % p.acc_every == p.acc_phase;
    const bool mag = k % p.mag_every == p.mag_phase && !(s.t >= p.mag_off_from && s.t < p.mag_off_to);
    f.update(s.gyr_body, acc ? &s.acc_body : nullptr, mag ? &s.mag_body : nullptr, dt);
    r.q.push_back(f.quaternion());
    ref.push_back(sim.truth[i].q_earth_body);
  }
  r.err = computeErrors(r.q, ref);
  return r;
}

/// RMSE over the samples with t in [from, to).
Rmse rmseBetween(const SimResult& sim, const ErrorSeries& e, double from, double to = 1e300) {
  std::vector<bool> mask(e.size());
  for (std::size_t i = 0; i < e.size(); ++i) mask[i] = sim.imu[i].t >= from && sim.imu[i].t < to;
  return rmse(e, mask);
}

// The magnetometer at a tenth and the accelerometer at half of the gyroscope's rate, their samples
// on rows that are not the first: within 0.2° total RMSE of the lock-step run after the start-up
// (slow: after the first second, before which the heading has no magnetometer sample yet; brisk:
// after 15 s). brisk's 5 µT hard iron is unknown at the start, and until its estimate converges the
// magnetometer gate's decisions depend on the magnetometer's rate: in 5–15 s it flags 37 % of the
// lock-step samples and 4 % of the tenth-rate ones, so the two converge differently (5–15 s RMSE
// 4.4° and 3.7°; `orient run` on `orient simulate --scenario brisk --duration 60`, both patterns);
// over the whole run they stay within 0.3°.
TEST(MultiRate, SlowerAccAndMagWithinTwoTenthsOfADegreeOfLockStep) {
  for (const char* scenario : {"slow", "brisk"}) {
    SimConfig c = simScenario(scenario);
    c.duration = 60;
    const SimResult sim = simulate(c);
    const double from = std::string(scenario) == "brisk" ? 15.0 : 1.0;
    const RunResult lock_run = runPattern(sim, {});
    const RunResult multi_run = runPattern(sim, {2, 1, 10, 3});
    const RunResult first_run = runPattern(sim, {2, 0, 10, 0});
    const Rmse lock = rmseBetween(sim, lock_run.err, from);
    const Rmse multi = rmseBetween(sim, multi_run.err, from);
    const Rmse first_row = rmseBetween(sim, first_run.err, from);
    const Rmse lock_all = rmseBetween(sim, lock_run.err, 1.0),
               multi_all = rmseBetween(sim, multi_run.err, 1.0);
    std::printf(
        "%s from %.0f s: lock-step %.3f°, acc 1/2 + mag 1/10 %.3f° (mag from row 0: %.3f°); from 1 s: %.3f° "
        "/ %.3f°\n",
        scenario, from, lock.total_deg, multi.total_deg, first_row.total_deg, lock_all.total_deg,
        multi_all.total_deg);
    EXPECT_LT(std::abs(multi.total_deg - lock.total_deg), 0.2) << scenario;
    EXPECT_LT(std::abs(first_row.total_deg - lock.total_deg), 0.2) << scenario;
    EXPECT_LT(std::abs(multi_all.total_deg - lock_all.total_deg), 0.3) << scenario;
  }
}

// A magnetometer whose first sample comes after the still initial window: the heading, arbitrary
// until then, is set from the field when it arrives (it was once never used: 110° off).
TEST(MultiRate, LateMagnetometerSetsTheHeading) {
  SimConfig c = simScenario("slow");
  c.duration = 30;
  const SimResult sim = simulate(c);
  Pattern p;
  p.mag_off_from = 0;
  p.mag_off_to = 3.0;  // the still window (1 s) has passed without a field
  const RunResult r = runPattern(sim, p);
  const Rmse after = rmseBetween(sim, r.err, 3.5);
  std::printf("magnetometer from 3 s on: heading RMSE after 3.5 s %.3f°\n", after.heading_deg);
  EXPECT_LT(after.heading_deg, 1.5);
  const std::size_t at = static_cast<std::size_t>(3.05 * c.rate_hz);  // 50 ms after the first field
  EXPECT_LT(std::abs(r.err.heading_deg[at]), 5.0);
}

// A magnetometer that stops for 60 s and comes back: the heading drifts only with the gyroscope
// meanwhile, and within 10 s of its return is back to the lock-step run's accuracy.
TEST(MultiRate, MagnetometerStopsForAMinuteAndComesBack) {
  SimConfig c = simScenario("slow");
  c.duration = 110;
  const SimResult sim = simulate(c);
  const RunResult lock = runPattern(sim, {});
  Pattern p;
  p.mag_off_from = 20;
  p.mag_off_to = 80;
  const RunResult gap = runPattern(sim, p);
  const Rmse during = rmseBetween(sim, gap.err, 20, 80);
  const Rmse after = rmseBetween(sim, gap.err, 90);
  const Rmse after_lock = rmseBetween(sim, lock.err, 90);
  std::printf("magnetometer off 20-80 s: heading RMSE during %.3f°, after 90 s %.3f° (lock-step %.3f°)\n",
              during.heading_deg, after.heading_deg, after_lock.heading_deg);
  EXPECT_LT(during.heading_deg, 5.0);
  EXPECT_LT(after.total_deg, after_lock.total_deg + 0.2);
}

/// The gyroscope every g_lo..g_hi samples of a 400 Hz simulation (its rate averaged over each
/// interval, as a sensor's decimation filter would), the accelerometer every 6–10 and the
/// magnetometer every 30–50 samples on their own clocks, merged by mergeSensorStreams() and filtered;
/// the total RMSE after the first second.
double mergedRun(const SimResult& sim, int g_lo, int g_hi, std::size_t* n_gyr) {
  std::mt19937 rng(7);
  std::vector<SensorReading> gyr, acc, mag;
  std::vector<std::size_t> gyr_index;
  std::uniform_int_distribution<int> g_step(g_lo, g_hi), a_step(6, 10), m_step(30, 50);
  Vec3d sum = Vec3d::Zero();
  int in_sum = 0, next_g = g_step(rng);
  for (std::size_t i = 1; i < sim.imu.size(); ++i) {
    sum += sim.imu[i].gyr_body;
    if (++in_sum == next_g) {
      gyr.push_back({sim.imu[i].t, sum / in_sum});
      gyr_index.push_back(i);
      sum.setZero();
      in_sum = 0;
      next_g = g_step(rng);
    }
  }
  for (std::size_t i = 2; i < sim.imu.size(); i += static_cast<std::size_t>(a_step(rng)))
    acc.push_back({sim.imu[i].t, sim.imu[i].acc_body});
  for (std::size_t i = 5; i < sim.imu.size(); i += static_cast<std::size_t>(m_step(rng)))
    mag.push_back({sim.imu[i].t, sim.imu[i].mag_body});
  const std::vector<ImuSample> rows = mergeSensorStreams(gyr, acc, mag);
  Ekf21d f;
  std::vector<Quat<double>> est, ref;
  std::vector<bool> mask;
  double t_prev = rows.front().t;
  std::size_t g = 0;
  for (const ImuSample& s : rows) {
    f.update(s.gyr_body, s.acc_body, s.mag_body, s.t - t_prev);
    t_prev = s.t;
    if (std::isfinite(s.gyr_body(0))) {
      est.push_back(f.quaternion());
      ref.push_back(sim.truth[gyr_index[g++]].q_earth_body);
      mask.push_back(s.t >= 1.0);
    }
  }
  EXPECT_EQ(g, gyr.size());
  *n_gyr = gyr.size();
  return rmse(computeErrors(est, ref), mask).total_deg;
}

// Jittered time stamps: the gyroscope at 80–133 Hz instead of 100 Hz, the accelerometer and the
// magnetometer on their own jittered clocks between the gyroscope's samples.
TEST(MultiRate, JitteredPerSensorTimeStampsMerged) {
  SimConfig c = simScenario("slow");
  c.duration = 60;
  c.rate_hz = 400;
  const SimResult sim = simulate(c);
  std::size_t n_regular = 0, n_jitter = 0;
  const double regular = mergedRun(sim, 4, 4, &n_regular);
  const double jitter = mergedRun(sim, 3, 5, &n_jitter);
  SimConfig c100 = c;
  c100.rate_hz = 100;
  const SimResult sim100 = simulate(c100);
  const Rmse lock = rmseBetween(sim100, runPattern(sim100, {}).err, 1.0);
  std::printf(
      "acc and mag on their own jittered clocks: gyroscope at 100 Hz %.3f°, at 80-133 Hz %.3f° (%zu "
      "samples); 100 Hz lock-step %.3f°\n",
      regular, jitter, n_jitter, lock.total_deg);
  EXPECT_LT(regular, lock.total_deg + 0.2);
  EXPECT_LT(jitter, regular + 0.3);
  EXPECT_LT(jitter, 1.0);
}

TEST(MultiRate, MergeRejectsUnorderedStreamsNamingThem) {
  const std::vector<SensorReading> g = {{0.0, Vec3d::Zero()}, {0.01, Vec3d::Zero()}};
  const std::vector<SensorReading> a = {{0.02, Vec3d::Zero()}, {0.02, Vec3d::Zero()}};
  const std::vector<std::string> names = {"G.csv", "A.csv", "M.csv"};
  try {
    (void)mergeSensorStreams(g, a, {}, names);
    FAIL() << "no error";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("A.csv"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("reading 2"), std::string::npos) << e.what();
  }
  const std::vector<ImuSample> m =
      mergeSensorStreams(g, std::vector<SensorReading>{{0.01, Vec3d(1, 2, 3)}}, {});
  ASSERT_EQ(m.size(), 2u);
  EXPECT_TRUE(std::isnan(m[0].acc_body(0)));
  EXPECT_EQ(m[1].acc_body, Vec3d(1, 2, 3));
  EXPECT_FALSE(m[1].has_mag);
}

// Readings of rows without a gyroscope sample are held for the next one that has it.
TEST(MultiRate, RowsWithoutGyroscopeAreHeldForTheNext) {
  SimConfig c = simScenario("slow");
  c.duration = 30;
  const SimResult sim = simulate(c);
  Ekf21d held, direct;
  const Vec3d nan3 = Vec3d::Constant(kNaN);
  for (std::size_t i = 0; i < sim.imu.size(); ++i) {
    const SimSample& s = sim.imu[i];
    const double dt = i == 0 ? 0.0 : s.t - sim.imu[i - 1].t;
    // the magnetometer's reading in a row of its own half-way to the gyroscope's (its dt is carried)
    if (i % 10 == 0) {
      held.update(nan3, nullptr, &s.mag_body, dt / 2);
      held.update(s.gyr_body, &s.acc_body, nullptr, dt / 2);
    } else {
      held.update(s.gyr_body, &s.acc_body, nullptr, dt);
    }
    direct.update(s.gyr_body, &s.acc_body, i % 10 == 0 ? &s.mag_body : nullptr, dt);
  }
  EXPECT_LT(held.quaternion().angularDistance(direct.quaternion()), 1e-12);
}

#ifdef ORIENT_CLI_PATH
namespace fs = std::filesystem;

std::string num(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

/// Yaw column of an `orient run` CSV, by the header's "yaw_deg".
std::vector<double> yawColumn(const std::string& csv) {
  std::istringstream in(csv);
  std::string line;
  std::getline(in, line);
  std::size_t col = 0, k = 0;
  for (std::size_t a = 0; a <= line.size(); ++k) {
    std::size_t b = line.find(',', a);
    if (b == std::string::npos) b = line.size();
    if (line.substr(a, b - a) == "yaw_deg") col = k;
    a = b + 1;
  }
  std::vector<double> out;
  while (std::getline(in, line)) {
    std::size_t a = 0;
    for (std::size_t j = 0; j < col; ++j) a = line.find(',', a) + 1;
    out.push_back(std::stod(line.substr(a, line.find(',', a) - a)));
  }
  return out;
}

double wrap180(double d) { return std::remainder(d, 360.0); }

std::string xyz(const Vec3d& v) {
  std::string s = num(v(0));
  s.append(",").append(num(v(1))).append(",").append(num(v(2)));
  return s;
}

// A new user's log: 100 Hz, the magnetometer fields empty on 9 rows of 10 (first on row 4), the
// sensor still, turned 90° about the vertical, still again: the run does not stop, the summary gives
// each sensor's rate, and the turn comes out within 1° (and the heading against the truth too).
TEST(MultiRateCli, MagnetometerOnEveryTenthRowGivesTheTurn) {
  SimConfig c;
  c.rate_hz = 100;
  c.duration = 20;
  c.still_start = 5;
  c.max_rate_dps = 0;
  c.gyr_bias = Vec3d(0.2, -0.1, 0.15) * (std::numbers::pi / 180);
  c.turns.push_back({6.0, 9.5, 30.0, Vec3d(0, 0, 1), 0.5});  // 30 °/s for 3.5 s less the ramps: 90°
  const SimResult sim = simulate(c);
  test::TempDir dir("orient_multirate");
  std::string csv = "t,gx,gy,gz,ax,ay,az,mx,my,mz\n";
  for (std::size_t i = 0; i < sim.imu.size(); ++i) {
    const SimSample& s = sim.imu[i];
    csv += num(s.t);
    for (const Vec3d* v : {&s.gyr_body, &s.acc_body}) csv.append(",").append(xyz(*v));
    csv.append(",").append(i % 10 == 4 ? xyz(s.mag_body) : std::string(",,")).append("\n");
  }
  const fs::path in = dir.write("log.csv", csv);
  const test::ProcessResult r = test::runProgram(
      ORIENT_CLI_PATH, "run '" + in.string() + "' -o '" + dir.file("est.csv") + "'", dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("magnetometer 200 (10 Hz)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("1800 without magnetometer"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("rejected: 0"), std::string::npos) << r.err;
  const std::vector<double> yaw = yawColumn(test::readFile(dir.file("est.csv")));
  ASSERT_EQ(yaw.size(), sim.imu.size());
  const auto truth_yaw = [&](std::size_t i) { return rad2deg(quatToEuler(sim.truth[i].q_earth_body)(2)); };
  const std::size_t before = 550, after = sim.imu.size() - 1;  // 5.5 s and the end
  const double turn = wrap180(yaw[after] - yaw[before]);
  const double true_turn = wrap180(truth_yaw(after) - truth_yaw(before));
  std::printf("turn %.3f° (truth %.3f°), heading error before %.3f°, after %.3f°\n", turn, true_turn,
              wrap180(yaw[before] - truth_yaw(before)), wrap180(yaw[after] - truth_yaw(after)));
  EXPECT_NEAR(std::abs(true_turn), 90.0, 1.0);
  EXPECT_NEAR(turn, true_turn, 1.0);
  EXPECT_LT(std::abs(wrap180(yaw[after] - truth_yaw(after))), 1.0);
  EXPECT_LT(std::abs(wrap180(yaw[before] - truth_yaw(before))), 1.0);
}

// Separate sensor files, each with its own time column and rate, merged: one row per gyroscope
// sample, the same estimate as the single file with empty fields at those rows; likewise one
// long-format file.
TEST(MultiRateCli, SeparateSensorFilesEqualTheSingleFile) {
  SimConfig c = simScenario("slow");
  c.duration = 20;
  const SimResult sim = simulate(c);
  test::TempDir dir("orient_multirate");
  std::string g = "t,x,y,z\n", a = "t,ax,ay,az\n", m = "time,x,y,z\n", one = "t,gx,gy,gz,ax,ay,az,mx,my,mz\n";
  for (std::size_t i = 0; i < sim.imu.size(); ++i) {
    const SimSample& s = sim.imu[i];
    g += num(s.t) + "," + xyz(s.gyr_body) + "\n";
    if (i % 2 == 1) a += num(s.t) + "," + xyz(s.acc_body) + "\n";
    if (i % 10 == 3) m += num(s.t) + "," + xyz(s.mag_body) + "\n";
    one += num(s.t) + "," + xyz(s.gyr_body) + "," + (i % 2 == 1 ? xyz(s.acc_body) : ",,") + "," +
           (i % 10 == 3 ? xyz(s.mag_body) : ",,") + "\n";
  }
  const std::string G = dir.write("G.csv", g).string(), A = dir.write("A.csv", a).string(),
                    M = dir.write("M.csv", m).string(), O = dir.write("one.csv", one).string();
  // the magnetometer's time column is called "time": --columns t=time would rename it in all
  // files, so it is renamed back here to show the error first
  test::ProcessResult r = test::runProgram(
      ORIENT_CLI_PATH,
      "run --gyr '" + G + "' --acc '" + A + "' --mag '" + M + "' -o '" + dir.file("m.csv") + "'", dir.path());
  EXPECT_EQ(r.code, 3) << r.err;
  EXPECT_NE(r.err.find("M.csv"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("'t'"), std::string::npos) << r.err;
  test::writeFile(M, std::string("t").append(m.substr(4)));
  r = test::runProgram(
      ORIENT_CLI_PATH,
      "run --gyr '" + G + "' --acc '" + A + "' --mag '" + M + "' -o '" + dir.file("m.csv") + "'", dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("gyroscope 2000 (100 Hz), accelerometer 1000 (50 Hz), magnetometer 200 (10 Hz)"),
            std::string::npos)
      << r.err;
  const test::ProcessResult r1 =
      test::runProgram(ORIENT_CLI_PATH, "run '" + O + "' -o '" + dir.file("o.csv") + "'", dir.path());
  ASSERT_EQ(r1.code, 0) << r1.err;
  EXPECT_EQ(test::readFile(dir.file("m.csv")), test::readFile(dir.file("o.csv")));
  // the same readings in one long-format file (t,sensor,x,y,z), in time order
  std::string lf = "t,sensor,x,y,z\n";
  for (std::size_t i = 0; i < sim.imu.size(); ++i) {
    const SimSample& s = sim.imu[i];
    lf.append(num(s.t)).append(",gyr,").append(xyz(s.gyr_body)).append("\n");
    if (i % 2 == 1) lf.append(num(s.t)).append(",acc,").append(xyz(s.acc_body)).append("\n");
    if (i % 10 == 3) lf.append(num(s.t)).append(",mag,").append(xyz(s.mag_body)).append("\n");
  }
  const std::string L = dir.write("long.csv", lf).string();
  r = test::runProgram(ORIENT_CLI_PATH, "run '" + L + "' -o '" + dir.file("l.csv") + "'", dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(test::readFile(dir.file("l.csv")), test::readFile(dir.file("o.csv")));
  const std::string bad = dir.write("bad.csv", "t,sensor,x,y,z\n0,gyr,0,0,0\n0,baro,1,2,3\n").string();
  r = test::runProgram(ORIENT_CLI_PATH, "run '" + bad + "'", dir.path());
  EXPECT_EQ(r.code, 3) << r.err;
  EXPECT_NE(r.err.find("bad.csv:3: column 2 (sensor): unknown sensor 'baro'"), std::string::npos) << r.err;
  // an input file and sensor files together is a usage error
  r = test::runProgram(ORIENT_CLI_PATH, "run '" + O + "' --gyr '" + G + "' --acc '" + A + "'", dir.path());
  EXPECT_EQ(r.code, 2) << r.err;
}
#endif

}  // namespace
}  // namespace orient
