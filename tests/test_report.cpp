// Tests of the §5 analyses of a recording (report.hpp): filter trace, raw vs filtered analysis and its
// JSON, trace CSV, initial-orientation sensitivity.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>

#include "orient/params_io.hpp"
#include "orient/report.hpp"
#include "orient/simulate.hpp"
#include "support.hpp"

namespace {

using orient::Recording;

Recording toRec(const orient::SimResult& sim) {
  std::vector<orient::ImuSample> s(sim.imu.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    s[i].t = sim.imu[i].t;
    s[i].gyr_body = sim.imu[i].gyr_body;
    s[i].acc_body = sim.imu[i].acc_body;
    s[i].mag_body = sim.imu[i].mag_body;
    s[i].has_mag = true;
  }
  return orient::makeRecording(s, "sim");
}

Recording stillRec(double duration = 40) {
  orient::SimConfig c = orient::simScenario("still");
  c.duration = duration;
  return toRec(orient::simulate(c));
}

Recording movingRec(double duration = 45) {
  orient::SimConfig c = orient::simScenario("slow");
  c.duration = duration;
  return toRec(orient::simulate(c));
}

TEST(Report, SampleRateFromTimeStamps) {
  std::vector<double> t;
  for (int i = 0; i < 50; ++i) t.push_back(0.004 * i);
  t[20] += 0.5;  // one outlier does not move the median
  EXPECT_NEAR(orient::estimateSampleRate(t), 250.0, 1e-6);
  const std::vector<double> one{0.0};
  EXPECT_THROW((void)orient::estimateSampleRate(one), orient::DataError);
  const std::vector<double> flat(10, 1.0);
  EXPECT_THROW((void)orient::estimateSampleRate(flat), orient::DataError);
}

TEST(Report, TraceHasOneRowPerSampleAndUnbiasedRate) {
  const Recording rec = stillRec(20);
  EXPECT_NEAR(rec.fs_hz, 100.0, 1e-6);
  const orient::FilterTrace tr = orient::runEkf21Trace(rec);
  ASSERT_EQ(tr.size(), rec.size());
  ASSERT_EQ(tr.quat.rows(), static_cast<Eigen::Index>(rec.size()));
  // ω = gyr − x_g row by row, and the bias converges to the simulated 0.6 °/s per axis.
  const Eigen::Index last = tr.quat.rows() - 1;
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(tr.rate_body(last, k), rec.gyr_body(last, k) - tr.bias_gyr(last, k), 1e-12);
    EXPECT_GT(tr.sigma_gyr(last, k), 0.0);
  }
  const double b = orient::deg2rad(0.6);
  EXPECT_NEAR(tr.bias_gyr(last, 0), b, 0.1 * b);
  EXPECT_NEAR(tr.bias_gyr(last, 1), -b, 0.1 * b);
  EXPECT_NEAR(tr.quat.row(last).norm(), 1.0, 1e-9);
}

TEST(Report, AnalyzeStillRecordingJson) {
  const Recording rec = stillRec(40);
  const orient::FilterTrace tr = orient::runEkf21Trace(rec);
  const orient::AnalysisResult res = orient::analyzeRecording(rec, tr);
  ASSERT_TRUE(res.still.valid);
  ASSERT_TRUE(res.whole.valid);
  EXPECT_GT(res.still.samples, rec.size() * 7 / 10);  // most of a still recording is still
  EXPECT_NEAR(res.band.hi_hz, 50.0, 1e-6);

  const auto j = nlohmann::json::parse(orient::analysisJson(res, true));
  for (const char* s : {"gyr", "acc", "mag"}) {
    ASSERT_TRUE(j.contains(s)) << s;
    for (const char* a : {"x", "y", "z"}) {
      ASSERT_TRUE(j[s].contains(a)) << s << a;
      ASSERT_TRUE(j[s][a]["noise_reduction_db"].is_number()) << s << a;
      EXPECT_EQ(j[s][a]["scope"], "still");
      EXPECT_TRUE(j[s][a]["whole"]["psd"]["raw_db"].is_array());
      // Histogram counts sum to the samples analysed.
      std::size_t sum = 0;
      for (const auto& c : j[s][a]["still"]["histogram"]["raw_counts"]) sum += c.get<std::size_t>();
      EXPECT_EQ(sum, res.still.samples);
    }
  }
  // None of the outputs is a low-pass filter: white noise passes, so the in-band reduction is ~0 dB...
  for (int s = 0; s < 3; ++s) {
    for (int k = 0; k < 3; ++k) {
      const double db = res.still.sensors[s][k].cmp.noise_reduction_db;
      EXPECT_LT(std::abs(db), 1.0) << s << k;
    }
  }
  // ... whereas bias and gravity removal reduce the total mean square: gravity on z (~9.81 m/s² against
  // a linear acceleration of noise size) by far more than 30 dB, the 0.6 °/s gyroscope bias by ~2 dB.
  EXPECT_GT(j["acc"]["z"]["power_reduction_db"].get<double>(), 30.0);
  for (const char* a : {"x", "y", "z"}) {
    EXPECT_GT(j["gyr"][a]["power_reduction_db"].get<double>(), 0.5) << a;
    EXPECT_LT(std::abs(j["gyr"][a]["still"]["filtered"]["mean"].get<double>()), 2e-3) << a;
    EXPECT_NEAR(std::abs(j["gyr"][a]["still"]["raw"]["mean"].get<double>()), orient::deg2rad(0.6), 2e-3) << a;
  }
  // Filtered noise std equals the raw one (white noise of density 0.002 rad/s/√Hz at 100 Hz).
  const double sd = 0.002 * std::sqrt(100.0);
  EXPECT_NEAR(j["gyr"]["x"]["still"]["raw"]["std"].get<double>(), sd, 0.1 * sd);
  EXPECT_NEAR(j["gyr"]["x"]["still"]["filtered"]["std"].get<double>(), sd, 0.1 * sd);

  const std::string table = orient::formatAnalysisTable(res);
  EXPECT_NE(table.find("gyr"), std::string::npos);
  EXPECT_NE(table.find("mag"), std::string::npos);
}

TEST(Report, Paper21OutputsAreFilteredStates) {
  // With model paper21 ω, a and m are states: white sensor noise no longer passes. The accelerometer's
  // linear acceleration (a Gauss–Markov state of σ 0.2 m/s², τ 0.05 s) and the field (a random walk of
  // 0.002 µT/√s seen through the orientation) lose most of their noise; the rate follows the gyroscope
  // as fast as p21_rate_noise / p21_gyr_noise allows (docs/paper21.md, "Noise-power reduction").
  const Recording rec = stillRec(40);
  orient::Ekf21Params p;
  orient::Paper21Params p21;
  orient::applyPreset(p, p21, "paper");
  const orient::FilterTrace tr = orient::runEkf21Trace(rec, p, p21);
  ASSERT_EQ(tr.size(), rec.size());
  const orient::AnalysisResult res = orient::analyzeRecording(rec, tr);
  ASSERT_TRUE(res.still.valid);
  for (int k = 0; k < 3; ++k) {
    EXPECT_GT(res.still.sensors[1][k].cmp.noise_reduction_db, 30.0) << "acc " << k;
    EXPECT_GT(res.still.sensors[2][k].cmp.noise_reduction_db, 3.0) << "mag " << k;
    EXPECT_LT(std::abs(res.still.sensors[0][k].cmp.noise_reduction_db), 1.0) << "gyr " << k;
    EXPECT_GT(tr.sigma_gyr(tr.sigma_gyr.rows() - 1, k), 0.0);
  }
  // A slower rate model filters the rate too.
  p21.p21_rate_noise = 0.1;
  const orient::AnalysisResult slow = orient::analyzeRecording(rec, orient::runEkf21Trace(rec, p, p21));
  for (int k = 0; k < 3; ++k) EXPECT_GT(slow.still.sensors[0][k].cmp.noise_reduction_db, 10.0) << "gyr " << k;
  // The compact model's trace is unchanged by the p21_* parameters.
  const orient::FilterTrace compact = orient::runEkf21Trace(rec, orient::Ekf21Params{}, p21);
  EXPECT_EQ(compact.quat, orient::runEkf21Trace(rec).quat);
}

TEST(Report, AnalyzeWithoutMagnetometerHasNullMag) {
  Recording rec = stillRec(15);
  rec.has_mag = false;
  rec.mag_body.setConstant(std::nan(""));
  const orient::FilterTrace tr = orient::runEkf21Trace(rec);
  const auto j = nlohmann::json::parse(orient::analysisJson(orient::analyzeRecording(rec, tr)));
  EXPECT_TRUE(j["mag"].is_null());
  EXPECT_TRUE(j["gyr"]["y"]["noise_reduction_db"].is_number());
}

TEST(Report, AnalyzeRejectsMismatchedTrace) {
  const Recording rec = stillRec(10);
  const Recording other = stillRec(12);
  const orient::FilterTrace tr = orient::runEkf21Trace(other);
  EXPECT_THROW((void)orient::analyzeRecording(rec, tr), std::invalid_argument);
}

TEST(Report, TraceCsvHasHeaderAndStridedRows) {
  const Recording rec = stillRec(5);
  const orient::FilterTrace tr = orient::runEkf21Trace(rec);
  std::ostringstream out;
  orient::writeTraceCsv(out, rec, tr, nullptr, {}, 10);
  std::istringstream in(out.str());
  std::string header, line;
  std::getline(in, header);
  EXPECT_EQ(header.rfind("t,gyr_x,gyr_y,gyr_z,acc_x", 0), 0u);
  EXPECT_NE(header.find("sigma_mag_z,flags"), std::string::npos);
  std::size_t rows = 0;
  while (std::getline(in, line)) ++rows;
  EXPECT_EQ(rows, (rec.size() + 9) / 10);
}

TEST(Report, TraceWithReferenceHasReferenceColumnsAndNpyMatchesCsv) {
  const Recording rec = stillRec(3);
  const orient::FilterTrace tr = orient::runEkf21Trace(rec);
  // A reference rolled by 30 degrees about x, missing (NaN) on the first row.
  const double h = orient::deg2rad(15.0);
  std::vector<orient::Quat<double>> ref(rec.size(), orient::Quat<double>(std::cos(h), std::sin(h), 0, 0));
  ref[0] = orient::Quat<double>(std::nan(""), std::nan(""), std::nan(""), std::nan(""));
  std::ostringstream csv;
  orient::writeTraceCsv(csv, rec, tr, nullptr, {}, 1, ref);
  std::istringstream in(csv.str());
  std::string header, row0, row1;
  std::getline(in, header);
  std::getline(in, row0);
  std::getline(in, row1);
  EXPECT_NE(header.find(",ref_qw,ref_qx,ref_qy,ref_qz,ref_roll_deg,ref_pitch_deg,ref_yaw_deg"),
            std::string::npos);
  EXPECT_NE(row0.find("nan,nan,nan,nan,nan,nan,nan"), std::string::npos) << row0;
  // The last three fields of row 1: roll 30, pitch 0, yaw 0.
  std::vector<double> f;
  std::stringstream ss(row1);
  for (std::string c; std::getline(ss, c, ',');) f.push_back(std::stod(c));
  ASSERT_GE(f.size(), 3u);
  EXPECT_NEAR(f[f.size() - 3], 30.0, 1e-9);
  EXPECT_NEAR(f[f.size() - 2], 0.0, 1e-9);
  EXPECT_THROW(orient::writeTraceCsv(csv, rec, tr, nullptr, {}, 1, std::span(ref).first(3)),
               std::invalid_argument);

  // The .npy: format 1.0 header with the shape, then the same numbers as the CSV, row-major float64.
  std::ostringstream npy;
  const std::vector<std::string> cols = orient::writeTraceNpy(npy, rec, tr, nullptr, {}, 2, ref);
  const std::string b = npy.str();
  ASSERT_GT(b.size(), 10u);
  EXPECT_EQ(b.substr(0, 8), std::string("\x93NUMPY\x01\x00", 8));
  const std::size_t hlen = static_cast<unsigned char>(b[8]) | (static_cast<unsigned char>(b[9]) << 8);
  EXPECT_EQ((10 + hlen) % 64, 0u);
  const std::string hdr = b.substr(10, hlen);
  const std::size_t rows = (rec.size() + 1) / 2;
  EXPECT_NE(hdr.find("'descr': '<f8'"), std::string::npos) << hdr;
  EXPECT_NE(hdr.find("'shape': (" + std::to_string(rows) + ", " + std::to_string(cols.size()) + ")"),
            std::string::npos)
      << hdr;
  ASSERT_EQ(b.size(), 10 + hlen + rows * cols.size() * sizeof(double));
  EXPECT_EQ(cols.back(), "ref_yaw_deg");
  auto value = [&](std::size_t r, std::size_t c) {
    double v = 0;
    std::memcpy(&v, b.data() + 10 + hlen + (r * cols.size() + c) * sizeof(double), sizeof v);
    return v;
  };
  EXPECT_DOUBLE_EQ(value(1, 0), rec.t[2]);             // stride 2: row 1 is sample 2
  EXPECT_NEAR(value(1, cols.size() - 3), 30.0, 1e-9);  // ref_roll_deg
  EXPECT_TRUE(std::isnan(value(0, cols.size() - 1)));  // no reference on sample 0
  EXPECT_DOUBLE_EQ(value(rows - 1, 19), tr.quat(static_cast<Eigen::Index>(2 * (rows - 1)), 0));  // qw
  EXPECT_EQ(cols[19], "qw");
}

orient::SensitivityResult study(const Recording& rec) {
  const std::vector<orient::SensitivityStart> q0s = orient::defaultSensitivityStarts();
  orient::SensitivityResult r = orient::sensitivityStudy(rec, orient::Ekf21Params{}, q0s);
  EXPECT_EQ(r.runs.size(), q0s.size());
  for (const orient::SensitivityRun& run : r.runs) {
    EXPECT_EQ(run.settle_time_s.size(), 2u);
    EXPECT_GT(run.max_diff_deg, 5.0);  // the start really is wrong
  }
  return r;
}

double diffAt(const orient::SensitivityResult& r, std::size_t run, double t) {
  std::size_t k = 0;
  while (k + 1 < r.t.size() && r.t[k] < t) ++k;
  return r.runs[run].diff_deg[k];
}

// Still: tilt is corrected within seconds and the paper's small perturbation fully; a large heading
// error is only partly removed (heading and the hard-iron bias x_m are not separable without rotation)
// but it does not grow: no divergence.
TEST(Report, SensitivityStillRecordingConvergesInTiltAndStaysBounded) {
  const orient::SensitivityResult r = study(stillRec(40));
  const orient::SensitivityRun& paper = r.runs[1];  // the paper's perturbation, about 6-8 degrees
  EXPECT_TRUE(paper.start.relative);
  EXPECT_LT(paper.initial_diff_deg, 10.0);
  // Measured 28.3 s with the BROAD-tuned defaults (mag_noise 3 µT/√Hz makes heading slow to pull).
  EXPECT_LT(paper.settle_time_s[0], 40.0);
  EXPECT_LT(paper.final_diff_deg, 1.0);
  for (std::size_t i = 0; i < r.runs.size(); ++i) {
    const orient::SensitivityRun& run = r.runs[i];
    EXPECT_LT(run.final_inclination_diff_deg, 1.5) << i;
    EXPECT_LT(run.final_diff_deg, diffAt(r, i, 5.0) + 1.0) << i;  // not growing
  }
  const auto j = nlohmann::json::parse(orient::sensitivityJson(r));
  EXPECT_EQ(j["runs"].size(), r.runs.size());
  EXPECT_TRUE(j["runs"][1]["settle_time_s"]["1"].is_number());
  EXPECT_TRUE(j["runs"][1]["relative"].get<bool>());
  std::ostringstream csv;
  orient::writeSensitivityCsv(r, csv);
  EXPECT_NE(csv.str().find("settle_5deg_s"), std::string::npos);
}

// Moving: the small perturbation converges to the correct run; from a 90-degree roll error the
// tilt converges, but with the present defaults the heading keeps a residual (measured ~15 deg on
// this recording: a known limitation, docs/sensitivity.md) — asserted not to grow.
TEST(Report, SensitivityMovingRecordingConverges) {
  const orient::SensitivityResult r = study(movingRec(60));
  const orient::SensitivityRun& paper = r.runs[1];
  EXPECT_LT(paper.final_diff_deg, 1.0);
  EXPECT_LT(paper.settle_time_s[0], 25.0);
  EXPECT_LE(paper.settle_time_s[1], paper.settle_time_s[0]);  // within 5 deg before within 1 deg
  const orient::SensitivityRun& roll = r.runs[2];
  EXPECT_NEAR(roll.initial_diff_deg, 90.0, 1e-6);
  EXPECT_LT(roll.final_inclination_diff_deg, 1.5);
  EXPECT_LT(roll.final_diff_deg, 30.0);
}

TEST(Report, SensitivityValidatesInput) {
  const Recording rec = stillRec(3);
  const std::vector<orient::SensitivityStart> none;
  EXPECT_THROW((void)orient::sensitivityStudy(rec, {}, none), std::invalid_argument);
  const std::vector<orient::SensitivityStart> zero{{orient::Quat<double>(0, 0, 0, 0), false, ""}};
  EXPECT_THROW((void)orient::sensitivityStudy(rec, {}, zero), std::invalid_argument);
  const double n = orient::paperWrongInitialQuat().norm();
  EXPECT_NEAR(n, 1.0, 1e-12);
  EXPECT_NEAR(orient::paperWrongInitialQuat().w(),
              0.85 / std::sqrt(0.85 * 0.85 + 0.03 * 0.03 + 0.05 * 0.05 + 0.02 * 0.02), 1e-12);
}

// ---- the commands (run the built binary, ORIENT_BINARY_DIR/bin/orient, when it exists) ----------------

namespace fs = std::filesystem;

const fs::path kCli = fs::path(ORIENT_BINARY_DIR) / "bin" / "orient";

/// A new scratch directory for one test, removed at exit.
fs::path tempDir(const std::string& name) {
  static std::deque<orient::test::TempDir> dirs;
  return dirs.emplace_back("orient_test_report_" + name).path();
}

/// Simulated recording as CSV (t,gx,gy,gz,ax,ay,az,mx,my,mz); with `ref`, its true orientation as an
/// orientation CSV (t,qw,qx,qy,qz) at *ref.
fs::path writeSimCsv(const fs::path& dir, const std::string& scenario, double duration,
                     const fs::path* ref = nullptr) {
  orient::SimConfig c = orient::simScenario(scenario);
  c.duration = duration;
  const orient::SimResult sim = orient::simulate(c);
  if (ref) {
    std::ofstream r(*ref);
    r.precision(17);
    r << "t,qw,qx,qy,qz\n";
    for (const orient::SimTruth& x : sim.truth) {
      r << x.t << ',' << x.q_earth_body.w() << ',' << x.q_earth_body.x() << ',' << x.q_earth_body.y() << ','
        << x.q_earth_body.z() << '\n';
    }
  }
  const fs::path p = dir / (scenario + ".csv");
  std::ofstream f(p);
  f.precision(17);
  f << "t,gx,gy,gz,ax,ay,az,mx,my,mz\n";
  for (const orient::SimSample& s : sim.imu) {
    f << s.t;
    for (const auto* v : {&s.gyr_body, &s.acc_body, &s.mag_body})
      f << ',' << (*v)(0) << ',' << (*v)(1) << ',' << (*v)(2);
    f << '\n';
  }
  return p;
}

/// The shell command running the CLI with `args`.
std::string cliCommand(const std::string& args) {
  // Built by append: GCC 12 reports a false -Wrestrict on "literal" + std::string here.
  std::string cmd = "\"";
  cmd.append(kCli.string()).append("\" ").append(args);
  return cmd;
}

/// Runs the CLI with standard output and standard error in `log`; returns its exit status.
int runCli(const std::string& args, const fs::path& log) {
  return orient::test::runShellTo(cliCommand(args), log, log);
}

/// As runCli, with standard output and standard error in separate files.
int runCli2(const std::string& args, const fs::path& out, const fs::path& err) {
  return orient::test::runShellTo(cliCommand(args), out, err);
}

using orient::test::readFile;

#define REQUIRE_CLI()                                                       \
  do {                                                                      \
    if (!fs::exists(kCli)) GTEST_SKIP() << kCli << " not built (APPS off)"; \
  } while (0)

TEST(ReportCli, AnalyzeWritesDocumentedJson) {
  REQUIRE_CLI();
  const fs::path d = tempDir("analyze");
  const fs::path csv = writeSimCsv(d, "still", 30);
  ASSERT_EQ(runCli("analyze \"" + csv.string() + "\" --json \"" + (d / "a.json").string() + "\"", d / "log"),
            0)
      << readFile(d / "log");
  const auto j = nlohmann::json::parse(readFile(d / "a.json"));
  for (const char* s : {"gyr", "acc", "mag"}) {
    for (const char* a : {"x", "y", "z"}) EXPECT_TRUE(j[s][a]["noise_reduction_db"].is_number()) << s << a;
  }
  EXPECT_NEAR(j["fs_hz"].get<double>(), 100.0, 1e-6);
  EXPECT_GT(j["acc"]["z"]["power_reduction_db"].get<double>(), 30.0);
  EXPECT_NE(readFile(d / "log").find("noise_still_dB"), std::string::npos);  // the table
  // A bad option value is a usage error.
  EXPECT_EQ(runCli("analyze \"" + csv.string() + "\" --band 5,1", d / "log2"), 2);
  fs::remove_all(d);
}

TEST(ReportCli, SensitivityTableAndJson) {
  REQUIRE_CLI();
  const fs::path d = tempDir("sens");
  const fs::path csv = writeSimCsv(d, "still", 20);
  ASSERT_EQ(runCli("sensitivity \"" + csv.string() +
                       "\" --q0 0.85,0.03,0.05,0.02 --dq0 0.9990482,0.0436194,0,0 "
                       "--json \"" +
                       (d / "s.json").string() + "\"",
                   d / "log"),
            0)
      << readFile(d / "log");
  const auto j = nlohmann::json::parse(readFile(d / "s.json"));
  ASSERT_EQ(j["runs"].size(), 2u);
  EXPECT_FALSE(j["runs"][0]["relative"].get<bool>());
  EXPECT_NEAR(j["runs"][1]["initial_diff_deg"].get<double>(), 5.0, 1e-3);  // a 5 degree perturbation
  EXPECT_LT(j["runs"][1]["final_diff_deg"].get<double>(), 1.0);
  EXPECT_NE(readFile(d / "log").find("t<5deg_s"), std::string::npos);
  EXPECT_EQ(runCli("sensitivity \"" + csv.string() + "\" --q0 0,0,0,0", d / "log2"), 2);
  fs::remove_all(d);
}

/// True if the file starts with the PNG signature and has an IHDR chunk of non-zero size.
bool isPng(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  unsigned char h[24] = {};
  f.read(reinterpret_cast<char*>(h), 24);
  const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (!f || !std::equal(sig, sig + 8, h)) return false;
  const unsigned w = (h[16] << 24) | (h[17] << 16) | (h[18] << 8) | h[19];
  const unsigned hh = (h[20] << 24) | (h[21] << 16) | (h[22] << 8) | h[23];
  return std::string(reinterpret_cast<char*>(h + 12), 4) == "IHDR" && w > 0 && hh > 0;
}

std::string findChromium() {
  for (const char* c : {"/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome"}) {
    if (fs::exists(c)) return c;
  }
  return {};
}

TEST(ReportCli, ReportQuietPrintsNothingAndStillWritesTheNumbers) {
  REQUIRE_CLI();
  const fs::path d = tempDir("quiet");
  const fs::path csv = writeSimCsv(d, "still", 8);
  ASSERT_EQ(runCli2("report \"" + csv.string() + "\" -q --no-plots -o \"" + (d / "r").string() + "\"",
                    d / "out", d / "err"),
            0)
      << readFile(d / "err");
  EXPECT_EQ(readFile(d / "out"), "");
  EXPECT_TRUE(nlohmann::json::parse(readFile(d / "r" / "report.json"))["samples"].get<int>() > 700);
  EXPECT_EQ(nlohmann::json::parse(readFile(d / "r" / "report.json"))["model"], "compact");
  EXPECT_FALSE(readFile(d / "r" / "trace.csv").empty());
  // The filter as published: report.json says which model ran, and its filtered accelerometer is the
  // paper21 state (tens of dB below the raw noise) where the compact model's is the raw sample.
  ASSERT_EQ(runCli2("report \"" + csv.string() + "\" -q --no-plots --preset Paper -o \"" +
                        (d / "p").string() + "\"",
                    d / "out", d / "err"),
            0)
      << readFile(d / "err");
  const auto paper = nlohmann::json::parse(readFile(d / "p" / "report.json"));
  EXPECT_EQ(paper["model"], "paper21");
  EXPECT_EQ(paper["preset"], "paper");
  EXPECT_GT(nlohmann::json::parse(readFile(d / "p" / "analysis.json"))["acc"]["z"]["noise_reduction_db"]
                .get<double>(),
            30.0);
  // Without -q the table and the location are printed; REFERENCE with --no-reference is a usage error.
  ASSERT_EQ(runCli2("report \"" + csv.string() + "\" --no-plots -o \"" + (d / "r").string() + "\"", d / "out",
                    d / "err"),
            0);
  EXPECT_NE(readFile(d / "out").find("noise_still_dB"), std::string::npos);
  EXPECT_EQ(runCli("report \"" + csv.string() + "\" \"" + csv.string() +
                       "\" --no-reference --no-plots -o \"" + (d / "r").string() + "\"",
                   d / "log"),
            2)
      << readFile(d / "log");
  fs::remove_all(d);
}

// A BROAD trial is its own reference: the RMSE, the error and the reference orientation are there
// without passing the file twice, and --no-reference leaves them out.
TEST(ReportCli, BroadInputIsItsOwnReference) {
  REQUIRE_CLI();
  const char* env = std::getenv("ORIENT_SHARED_DIR");  // overrides the build's default, as for pytest
  const fs::path trial = fs::path(env && *env ? env : ORIENT_SHARED_DIR) / "data" / "broad" /
                         "35_disturbed_attached_magnet_4cm.hdf5";
  if (!fs::exists(trial)) GTEST_SKIP() << trial << " absent (the shared BROAD data): not tested";
  const fs::path d = tempDir("broad");
  ASSERT_EQ(runCli2("report \"" + trial.string() + "\" --no-plots -o \"" + (d / "r").string() + "\"",
                    d / "out", d / "err"),
            0)
      << readFile(d / "err");
  const auto meta = nlohmann::json::parse(readFile(d / "r" / "report.json"));
  ASSERT_TRUE(meta.contains("rmse_deg")) << meta.dump();
  EXPECT_EQ(meta["reference_source"], "input (opt_quat)");
  const double total = meta["rmse_deg"]["total"].get<double>();
  EXPECT_GT(total, 0.1);
  EXPECT_LT(total, 60.0);
  EXPECT_NE(readFile(d / "out").find("RMSE against"), std::string::npos);
  std::ifstream tf(d / "r" / "trace.csv");
  std::string header;
  std::getline(tf, header);
  EXPECT_NE(header.find("err_total_deg"), std::string::npos);
  EXPECT_NE(header.find("ref_roll_deg"), std::string::npos);
  const auto cols = meta["trace_npy_columns"];
  ASSERT_TRUE(cols.is_array());
  EXPECT_EQ(cols.back(), "ref_yaw_deg");
  EXPECT_EQ(meta["frame"], "enu");

  ASSERT_EQ(runCli2("report \"" + trial.string() + "\" --no-reference -q --no-plots -o \"" +
                        (d / "n").string() + "\"",
                    d / "out", d / "err"),
            0)
      << readFile(d / "err");
  const auto meta2 = nlohmann::json::parse(readFile(d / "n" / "report.json"));
  EXPECT_FALSE(meta2.contains("rmse_deg"));
  EXPECT_EQ(readFile(d / "out"), "");
  fs::remove_all(d);
}

/// The integer value of attribute `name` on the DOM dump's <body>, or -1000 if absent.
long bodyAttr(const std::string& dom, const std::string& name) {
  const std::string key = name + "=\"";
  const std::size_t p = dom.find(key);
  if (p == std::string::npos) return -1000;
  try {
    return std::stol(dom.substr(p + key.size(), 24));
  } catch (const std::exception&) {
    return -1000;
  }
}

// The page is one self-contained file: every figure is embedded (and also written as a PNG file beside
// it), nothing is loaded from the network, and in a real browser every figure decodes and the 3D replay
// draws both views and changes when the slider is moved.
TEST(ReportCli, ReportPageIsSelfContainedAndReplayMovesInHeadlessChromium) {
  REQUIRE_CLI();
  if (!fs::exists(fs::path(ORIENT_BINARY_DIR) / "python" / "orient" / "report.py")) {
    GTEST_SKIP() << "the Python package (with orient/report.py) is not in the build tree (PYTHON off)";
  }
  const fs::path d = tempDir("page");
  const fs::path ref = d / "truth.csv";
  const fs::path csv = writeSimCsv(d, "slow", 20, &ref);
  const fs::path out = d / "report";
  ASSERT_EQ(runCli("report \"" + csv.string() + "\" \"" + ref.string() + "\" -o \"" + out.string() + "\"",
                   d / "log"),
            0)
      << readFile(d / "log");
  const std::string page = readFile(out / "index.html");
  ASSERT_FALSE(page.empty());
  // Every <img> is an embedded PNG followed by the name of its file (searched by hand: std::regex
  // recurses per character and overflows the stack on 100 kB of base64).
  std::set<std::string> files;
  const std::string img = "<img src=\"data:image/png;base64,";
  for (std::size_t p = page.find(img); p != std::string::npos; p = page.find(img, p + 1)) {
    const std::size_t b = p + img.size();
    const std::size_t e = page.find('"', b);
    ASSERT_NE(e, std::string::npos);
    ASSERT_GT(e - b, 1000u);
    EXPECT_EQ(page.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/=", b),
              e);
    const std::string attr = "\" data-file=\"";
    ASSERT_EQ(page.compare(e, attr.size(), attr), 0);
    const std::size_t ne = page.find('"', e + attr.size());
    files.insert(page.substr(e + attr.size(), ne - e - attr.size()));
  }
  // Orientation, error, biases, 3 signal figures, 3 spectra, 3 histograms.
  EXPECT_GE(files.size(), 12u);
  for (const std::string& name : files) EXPECT_TRUE(isPng(out / name)) << name;
  EXPECT_TRUE(files.count("error.png"));
  // Self-contained: no external script, style or image.
  EXPECT_EQ(page.find("src=\"http"), std::string::npos);
  EXPECT_EQ(page.find("href=\"http"), std::string::npos);
  EXPECT_EQ(page.find("<script src"), std::string::npos);
  EXPECT_NE(page.find("id=\"replay-data\""), std::string::npos);
  EXPECT_NE(page.find("id=\"replay-ref\""), std::string::npos);
  // What a user looks for first comes first: the replay and the orientation before the dB table.
  EXPECT_LT(page.find("id=\"replay\""), page.find("data-file=\"orientation.png\""));
  EXPECT_LT(page.find("data-file=\"biases.png\""), page.find("noise reduction, still [dB]"));

  const std::string chromium = findChromium();
  if (chromium.empty()) GTEST_SKIP() << "chromium not installed: page checked without a browser";
  const fs::path profile = d / "profile";
  const std::string cmd =
      "\"" + chromium +
      "\" --headless --no-sandbox --disable-gpu --disable-background-networking "
      "--disable-component-update --disable-sync --no-first-run --virtual-time-budget=10000 "
      "--user-data-dir=\"" +
      profile.string() + "\" --dump-dom \"file://" + (out / "index.html").string() + "#selftest\" > \"" +
      (d / "dom.html").string() + "\" 2>/dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const std::string dom = readFile(d / "dom.html");
  const std::string n = std::to_string(files.size());
  EXPECT_NE(dom.find("data-figures=\"" + n + "\""), std::string::npos) << dom.substr(0, 400);
  EXPECT_NE(dom.find("data-figures-loaded=\"" + n + "\""), std::string::npos) << "not every figure loaded";
  EXPECT_EQ(dom.find("data-loaded=\"0\""), std::string::npos);
  // The replay: frames at about 20 per second, both views drawn (a 420×320 view with the board, its axes
  // and the grid has thousands of non-white pixels) and the estimate's view changes when the slider moves.
  const long frames = bodyAttr(dom, "data-replay-frames");
  EXPECT_GE(frames, 300);
  EXPECT_LE(frames, 3600);
  EXPECT_GT(bodyAttr(dom, "data-replay-ink"), 2000) << "blank estimate view";
  EXPECT_GT(bodyAttr(dom, "data-replay-ref-ink"), 2000) << "blank reference view";
  EXPECT_GT(bodyAttr(dom, "data-replay-diff"), 200) << "the view did not change when the slider moved";
  EXPECT_EQ(bodyAttr(dom, "data-replay-slider"), (frames - 1) / 2);
  fs::remove_all(d);
}

}  // namespace
