// Tests of the §5 analyses of a recording (report.hpp): filter trace, raw vs filtered analysis and its
// JSON, trace CSV, initial-orientation sensitivity.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>

#include "orient/report.hpp"
#include "orient/simulate.hpp"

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

fs::path tempDir(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("orient_test_report_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

/// Simulated still recording as CSV (t,gx,gy,gz,ax,ay,az,mx,my,mz).
fs::path writeSimCsv(const fs::path& dir, const std::string& scenario, double duration) {
  orient::SimConfig c = orient::simScenario(scenario);
  c.duration = duration;
  const orient::SimResult sim = orient::simulate(c);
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

int runCli(const std::string& args, const fs::path& log) {
  const std::string cmd = "\"" + kCli.string() + "\" " + args + " > \"" + log.string() + "\" 2>&1";
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

std::string readFile(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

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

TEST(ReportCli, ReportPageLoadsEveryFigureInHeadlessChromium) {
  REQUIRE_CLI();
  if (!fs::exists(fs::path(ORIENT_BINARY_DIR) / "python" / "orient" / "report.py")) {
    GTEST_SKIP() << "the Python package (with orient/report.py) is not in the build tree (PYTHON off)";
  }
  const fs::path d = tempDir("page");
  const fs::path csv = writeSimCsv(d, "still", 20);
  const fs::path out = d / "report";
  ASSERT_EQ(runCli("report \"" + csv.string() + "\" -o \"" + out.string() + "\"", d / "log"), 0)
      << readFile(d / "log");
  const std::string page = readFile(out / "index.html");
  ASSERT_FALSE(page.empty());
  std::set<std::string> imgs;
  const std::regex img_re("<img src=\"([^\"]+)\"");
  for (auto it = std::sregex_iterator(page.begin(), page.end(), img_re); it != std::sregex_iterator(); ++it) {
    imgs.insert((*it)[1].str());
  }
  // Orientation, 3 signal figures, biases, 3 spectra, 3 histograms.
  EXPECT_GE(imgs.size(), 11u);
  for (const std::string& name : imgs) EXPECT_TRUE(isPng(out / name)) << name;

  const std::string chromium = findChromium();
  if (chromium.empty()) GTEST_SKIP() << "chromium not installed: page checked without a browser";
  const fs::path profile = d / "profile";
  const std::string cmd =
      "\"" + chromium +
      "\" --headless --no-sandbox --disable-gpu --disable-background-networking "
      "--disable-component-update --disable-sync --no-first-run --virtual-time-budget=10000 "
      "--user-data-dir=\"" +
      profile.string() + "\" --dump-dom \"file://" + (out / "index.html").string() + "\" > \"" +
      (d / "dom.html").string() + "\" 2>/dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const std::string dom = readFile(d / "dom.html");
  const std::string n = std::to_string(imgs.size());
  EXPECT_NE(dom.find("data-figures=\"" + n + "\""), std::string::npos) << dom.substr(0, 400);
  EXPECT_NE(dom.find("data-figures-loaded=\"" + n + "\""), std::string::npos) << "not every figure loaded";
  for (const std::string& name : imgs) EXPECT_NE(dom.find(name), std::string::npos) << name;
  EXPECT_EQ(dom.find("data-loaded=\"0\""), std::string::npos);
  fs::remove_all(d);
}

}  // namespace
