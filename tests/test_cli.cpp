// Tests of the `orient` command-line tool: runs the built binary (ORIENT_CLI_PATH) on the fixtures in
// tests/data/cli/ and on files made with `orient simulate`, and checks exit codes, messages and output.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "orient/ekf21.hpp"
#include "orient/madgwick.hpp"
#include "orient/paper21.hpp"
#include "orient/rotation.hpp"
#include "support.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kCli = ORIENT_CLI_PATH;
const std::string kFix = std::string(ORIENT_SOURCE_DIR) + "/tests/data/cli/";

struct Result {
  int rc = -1;
  std::string out, err;
};

/// This program's scratch directory, removed at exit.
const fs::path& tmpDir() {
  static const orient::test::TempDir d("orient_test_cli");
  return d.path();
}

std::string slurp(const fs::path& p) { return orient::test::readFile(p); }
using orient::test::writeFile;

/// Run `orient ARGS` through the shell (ARGS may contain redirections / pipes before it via `prefix`).
Result run(const std::string& args, const std::string& prefix = "") {
  orient::test::ProcessResult r = orient::test::runShell(prefix + "'" + kCli + "' " + args, tmpDir());
  return {r.code, std::move(r.out), std::move(r.err)};
}

std::vector<std::string> lines(const std::string& s) {
  std::vector<std::string> v;
  std::istringstream in(s);
  std::string l;
  while (std::getline(in, l)) v.push_back(l);
  return v;
}

std::vector<std::string> split(const std::string& s, char d = ',') {
  std::vector<std::string> v;
  std::string f;
  std::istringstream in(s);
  while (std::getline(in, f, d)) v.push_back(f);
  if (!s.empty() && s.back() == d) v.emplace_back();
  return v;
}

/// CSV text → rows of doubles (header dropped).
std::vector<std::vector<double>> table(const std::string& csv) {
  std::vector<std::vector<double>> t;
  const auto ls = lines(csv);
  for (std::size_t i = 1; i < ls.size(); ++i) {
    std::vector<double> row;
    for (const auto& f : split(ls[i])) row.push_back(std::strtod(f.c_str(), nullptr));
    t.push_back(row);
  }
  return t;
}

const std::string kColumns =
    "t,qw,qx,qy,qz,roll_deg,pitch_deg,yaw_deg,rate_x_rad_s,rate_y_rad_s,rate_z_rad_s,lin_acc_x_m_s2,"
    "lin_acc_y_m_s2,lin_acc_z_m_s2,field_x_uT,field_y_uT,field_z_uT,bias_gyr_x_rad_s,bias_gyr_y_rad_s,"
    "bias_gyr_z_rad_s,bias_acc_x_m_s2,bias_acc_y_m_s2,bias_acc_z_m_s2,bias_mag_x_uT,bias_mag_y_uT,"
    "bias_mag_z_uT,flags";

/// A simulated 9D recording (10 s at 100 Hz), made once.
const fs::path& sim9() {
  static const fs::path p = [] {
    fs::path f = tmpDir() / "sim9.csv";
    const Result r = run("simulate --scenario brisk --duration 10 --seed 5 -o '" + f.string() +
                         "' --truth '" + (tmpDir() / "sim9_truth.csv").string() + "'");
    EXPECT_EQ(r.rc, 0) << r.err;
    return f;
  }();
  return p;
}

std::string q(const fs::path& p) { return "'" + p.string() + "'"; }

void expectContains(const std::string& hay, const std::string& needle) {
  EXPECT_NE(hay.find(needle), std::string::npos) << "expected '" << needle << "' in:\n" << hay;
}

}  // namespace

// ---- bad inputs: exit code and message (file, line, column) ----------------------------------------

TEST(CliBadInput, MissingFile) {
  const Result r = run("run " + kFix + "does_not_exist.csv");
  EXPECT_EQ(r.rc, 4);
  expectContains(r.err, "does_not_exist.csv: no such file");
}

TEST(CliBadInput, Directory) {  // a folder is read as its recordings (test_cli_run.cpp); here it has none
  fs::create_directories(tmpDir() / "empty_dir");
  const Result r = run("run " + q(tmpDir() / "empty_dir"));
  EXPECT_EQ(r.rc, 4);
  expectContains(r.err, "is a directory");
}

TEST(CliBadInput, EmptyFile) {
  const Result r = run("run " + kFix + "empty.csv");
  EXPECT_EQ(r.rc, 3);
  expectContains(r.err, "empty.csv: empty file");
}

TEST(CliBadInput, HeaderWithoutNeededColumns) {
  const Result r = run("run " + kFix + "no_columns.csv");
  EXPECT_EQ(r.rc, 3);
  expectContains(r.err, "no_columns.csv:1: missing required column(s) 't' (t), 'gx' (gyr_x)");
  expectContains(r.err, "the header has 'time', 'gyro_x'");
}

TEST(CliBadInput, TooFewFields) {
  const Result r = run("run " + kFix + "too_few.csv");
  EXPECT_EQ(r.rc, 3);
  expectContains(r.err, "too_few.csv:3: column 9 (my): too few fields: expected 10 fields");
}

TEST(CliBadInput, TooManyFields) {
  const Result r = run("run " + kFix + "too_many.csv");
  EXPECT_EQ(r.rc, 3);
  expectContains(r.err, "too_many.csv:4: column 11: too many fields");
}

TEST(CliBadInput, NotANumber) {
  const Result r = run("run " + kFix + "not_number.csv");
  EXPECT_EQ(r.rc, 3);
  expectContains(r.err, "not_number.csv:3: column 6 (ay): expected a number, found \"abc\"");
}

TEST(CliBadInput, TruncatedLastLine) {
  const Result r = run("run " + kFix + "truncated.csv");
  EXPECT_EQ(r.rc, 3);
  expectContains(r.err, "truncated.csv:4: column 8 (mx): truncated last line");
}

TEST(CliBadInput, BinaryGarbage) {
  const Result r = run("run " + kFix + "binary.bin");
  EXPECT_EQ(r.rc, 3);
  expectContains(r.err, "binary.bin:1: binary data");
}

TEST(CliBadInput, Hdf5WithoutDatasets) {
  const Result r = run("run " + kFix + "no_datasets.hdf5");
  EXPECT_EQ(r.rc, 3);
  expectContains(r.err, "no_datasets.hdf5: missing dataset 'imu_gyr'");
}

// A file on which libhdf5 1.10 itself segfaults (found by fuzzing): the CLI reports it and exits 3
// instead of dying with the library (readBroad runs libhdf5 in a reader process).
TEST(CliBadInput, Hdf5FileThatCrashesLibhdf5) {
  const std::string file = std::string(ORIENT_SOURCE_DIR) + "/tests/data/fuzz/hdf5_libhdf5_segfault_b.hdf5";
  const Result r =
      run("eval " + std::string(ORIENT_SOURCE_DIR) + "/data/broad_excerpt_ref.csv '" + file + "'");
  EXPECT_EQ(r.rc, 3) << r.err;
  expectContains(r.err, "hdf5_libhdf5_segfault_b.hdf5: ");  // "the HDF5 library crashed ..." in Release
  expectContains(r.err, "corrupt");
}

TEST(CliBadInput, SameErrorsOnStdin) {
  // stdin skips malformed lines by default (--on-bad-line skip); with fail, the file's errors
  Result r = run("run --on-bad-line fail -", "cat " + kFix + "not_number.csv | ");
  EXPECT_EQ(r.rc, 3);
  expectContains(r.err, "<stdin>:3: column 6 (ay): expected a number");
  r = run("run --on-bad-line fail -", "cat " + kFix + "truncated.csv | ");
  EXPECT_EQ(r.rc, 3);
  expectContains(r.err, "<stdin>:4: column 8 (mx): truncated last line");
  r = run("run -", "cat " + kFix + "truncated.csv | ");
  EXPECT_EQ(r.rc, 0);
  expectContains(r.err,
                 "malformed lines skipped (--on-bad-line skip; no output row): 1 (line 4: column 8 (mx): "
                 "truncated last line");
  r = run("run -", "cat " + kFix + "empty.csv | ");
  EXPECT_EQ(r.rc, 3);
  expectContains(r.err, "empty");
  r = run("run -", "cat " + kFix + "binary.bin | ");
  EXPECT_EQ(r.rc, 3);
  expectContains(r.err, "<stdin>:1: binary data");
}

TEST(CliBadInput, FailedRunLeavesNoOutputFile) {
  const fs::path dir = tmpDir() / "failed";
  fs::create_directories(dir);
  const fs::path out = dir / "out.csv";
  // the error is on line 3, after one row has been written to the temporary file
  const Result r = run("run " + kFix + "not_number.csv -o " + q(out));
  EXPECT_EQ(r.rc, 3);
  EXPECT_FALSE(fs::exists(out));
  EXPECT_TRUE(fs::is_empty(dir)) << "temporary file left behind";
}

TEST(CliBadInput, UnwritableOutput) {
  const Result r = run("run " + q(sim9()) + " -o /nonexistent_dir/out.csv");
  EXPECT_EQ(r.rc, 4);
  expectContains(r.err, "/nonexistent_dir/out.csv");
}

// ---- bad samples --------------------------------------------------------------------------------------

TEST(CliBadSample, NanRowIsFlaggedAndKeepsTheEstimate) {
  const Result r = run("run " + kFix + "nan_row.csv");
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto t = table(r.out);
  ASSERT_EQ(t.size(), 4u);
  const auto flags = static_cast<unsigned>(t[2][26]);
  EXPECT_NE(flags & 16u, 0u);
  for (int c = 1; c <= 4; ++c)
    EXPECT_EQ(t[2][static_cast<std::size_t>(c)], t[1][static_cast<std::size_t>(c)]);
  EXPECT_EQ(static_cast<unsigned>(t[3][26]) & 16u, 0u);
  expectContains(r.err, "rejected: 1 (1 NaN/Inf gyroscope)");
}

TEST(CliBadSample, NonIncreasingTimeSkippedOrFails) {
  Result r = run("run " + kFix + "nonincreasing.csv");
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto t = table(r.out);
  ASSERT_EQ(t.size(), 4u);
  EXPECT_NE(static_cast<unsigned>(t[2][26]) & 16u, 0u);
  EXPECT_EQ(t[2][0], 0.005);
  EXPECT_EQ(t[2][1], t[1][1]);
  expectContains(r.err, "1 non-increasing time stamp");

  const fs::path out = tmpDir() / "fail_out.csv";
  r = run("run " + kFix + "nonincreasing.csv --on-bad-sample fail -o " + q(out));
  EXPECT_EQ(r.rc, 3);
  expectContains(r.err, "nonincreasing.csv:4: time stamp 0.005 is not after the previous one");
  EXPECT_FALSE(fs::exists(out));
  r = run("run " + kFix + "nan_row.csv --on-bad-sample fail");
  EXPECT_EQ(r.rc, 3);
  expectContains(r.err, "nan_row.csv:4: non-finite gyroscope value");
}

TEST(CliBadSample, GapIsReported) {
  std::string csv = "t,gx,gy,gz,ax,ay,az\n";
  for (int i = 0; i < 300; ++i) {
    const double t = i < 150 ? i * 0.01 : 1.49 + 2.0 + (i - 150) * 0.01;  // a 2 s gap after 1.49 s
    std::ostringstream l;
    l << std::setprecision(17) << t << ",0,0,0,0,0,9.81\n";
    csv += l.str();
  }
  const fs::path f = tmpDir() / "gap.csv";
  writeFile(f, csv);
  const Result r = run("run " + q(f) + " -o " + q(tmpDir() / "gap_out.csv"));
  ASSERT_EQ(r.rc, 0) << r.err;
  expectContains(r.err, "gaps (dt > 10 periods): 1, largest 2 s");
  expectContains(r.err, "line 152");
}

// ---- output -------------------------------------------------------------------------------------------

TEST(CliRun, OneRowPerInputRowWithTheDocumentedColumns) {
  const fs::path out = tmpDir() / "run_out.csv";
  const Result r = run("run " + q(sim9()) + " -o " + q(out));
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_TRUE(r.out.empty());  // summary on stderr, nothing on stdout
  const auto in = lines(slurp(sim9()));
  const auto ol = lines(slurp(out));
  ASSERT_EQ(ol.size(), in.size());
  EXPECT_EQ(ol[0], kColumns);
  const auto t = table(slurp(out));
  const auto ti = table(slurp(sim9()));
  for (std::size_t i = 0; i < t.size(); ++i) {
    ASSERT_EQ(t[i].size(), 27u);
    EXPECT_EQ(t[i][0], ti[i][0]);
    const double n = std::hypot(t[i][1], t[i][2], t[i][3]);
    EXPECT_NEAR(std::sqrt(n * n + t[i][4] * t[i][4]), 1.0, 1e-9);
  }
  expectContains(r.err, "samples read: 1000, rows written: 1000");
  expectContains(r.err, "nominal 100 Hz");
  // the estimate is close to the truth at the end (sanity: the right filter ran on the right data)
  const auto truth = table(slurp(tmpDir() / "sim9_truth.csv"));
  const auto& e = t.back();
  const auto& g = truth.back();
  const double dot = std::abs(e[1] * g[1] + e[2] * g[2] + e[3] * g[3] + e[4] * g[4]);
  EXPECT_LT(2 * std::acos(std::min(1.0, dot)) * 180 / std::numbers::pi, 5.0);
  // stdout gives the same bytes
  const Result r2 = run("run -q " + q(sim9()));
  EXPECT_TRUE(r2.out == slurp(out));
}

TEST(CliRun, EveryN) {
  const Result r = run("run -q --every 10 " + q(sim9()));
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto t = table(r.out);
  ASSERT_EQ(t.size(), 100u);
  EXPECT_EQ(t[0][0], 0.0);
  EXPECT_NEAR(t[1][0], 0.1, 1e-12);
  const auto full = table(run("run -q " + q(sim9())).out);
  EXPECT_EQ(t[7], full[70]);
  EXPECT_EQ(run("run --every 0 " + q(sim9())).rc, 2);
}

TEST(CliRun, JsonLines) {
  const Result r = run("run -q --format jsonl --no-mag " + q(sim9()));
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto ls = lines(r.out);
  ASSERT_EQ(ls.size(), 1000u);
  const auto j = nlohmann::json::parse(ls[500]);
  EXPECT_EQ(j.size(), 27u);
  EXPECT_TRUE(j["field_x_uT"].is_null());  // 6D: no field estimate → NaN → null
  EXPECT_TRUE(j["qw"].is_number());
  EXPECT_NE(j["flags"].get<unsigned>() & 256u, 0u);  // kFlagNoMag
  EXPECT_NEAR(j["t"].get<double>(), 5.0, 1e-12);
}

TEST(CliRun, SixDInput) {
  const fs::path f = tmpDir() / "sim6.csv";
  ASSERT_EQ(run("simulate --scenario still --duration 3 --no-mag -o " + q(f)).rc, 0);
  EXPECT_EQ(lines(slurp(f))[0], "t,gx,gy,gz,ax,ay,az");
  const Result r = run("run " + q(f));
  ASSERT_EQ(r.rc, 0) << r.err;
  expectContains(r.err, "(ekf21, 6D)");
  const auto t = table(r.out);
  ASSERT_EQ(t.size(), 300u);
  EXPECT_NE(static_cast<unsigned>(t[100][26]) & 256u, 0u);
  EXPECT_TRUE(std::isnan(t[100][14]));
}

TEST(CliRun, UnitsColumnsDelimiterAndTimeUnit) {
  // The same recording in other units, names, delimiter and time unit gives the same estimate.
  const auto src = table(slurp(sim9()));
  std::ostringstream o;
  o << std::setprecision(17) << "# converted\nTime_ms;GyroX;GyroY;GyroZ;AccX;AccY;AccZ;MagX;MagY;MagZ\n";
  for (const auto& r : src) {
    o << r[0] * 1000;
    for (int i = 1; i <= 3; ++i) o << ';' << r[static_cast<std::size_t>(i)] * 180 / std::numbers::pi;
    for (int i = 4; i <= 6; ++i) o << ';' << r[static_cast<std::size_t>(i)] / 9.80665;
    for (int i = 7; i <= 9; ++i) o << ';' << r[static_cast<std::size_t>(i)] / 100;
    o << '\n';
  }
  const fs::path f = tmpDir() / "units.csv";
  writeFile(f, o.str());
  const Result r = run(
      "run -q " + q(f) +
      " --columns "
      "t=Time_ms,gyr_x=GyroX,gyr_y=GyroY,gyr_z=GyroZ,acc_x=AccX,acc_y=AccY,acc_z=AccZ,mag_x=MagX,mag_y=MagY,"
      "mag_z=MagZ --time-unit ms --gyr-unit deg/s --acc-unit g --mag-unit gauss");
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto a = table(r.out);
  const auto b = table(run("run -q " + q(sim9())).out);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); i += 50)
    for (int c = 0; c <= 4; ++c)
      EXPECT_NEAR(a[i][static_cast<std::size_t>(c)], b[i][static_cast<std::size_t>(c)], 1e-7)
          << i << "," << c;
  // forcing the wrong delimiter fails with the header named
  const Result bad = run("run -q " + q(f) + " --delimiter , --time-unit ms");
  EXPECT_EQ(bad.rc, 3);
  expectContains(bad.err, "missing required column");
  EXPECT_EQ(run("run -q " + q(f) + " --gyr-unit furlong/s").rc, 2);
  EXPECT_EQ(run("run -q " + q(f) + " --columns gyro_x=G").rc, 2);
}

TEST(CliRun, RateWithoutTimeColumn) {
  std::string csv = "gx,gy,gz,ax,ay,az\n";
  for (int i = 0; i < 50; ++i) csv += "0.01,0,0,0,0,9.81\n";
  const fs::path f = tmpDir() / "notime.csv";
  writeFile(f, csv);
  EXPECT_EQ(run("run -q " + q(f)).rc, 3);
  const Result r = run("run -q --rate 50 " + q(f));
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto t = table(r.out);
  ASSERT_EQ(t.size(), 50u);
  EXPECT_EQ(t[10][0], 10.0 / 50.0);
  // same on stdin
  const Result s = run("run -q --rate 50 -", "cat " + q(f) + " | ");
  EXPECT_TRUE(s.out == r.out);
}

TEST(CliRun, Remap) {
  // Write the recording as a sensor mounted with (x, y, z)_file = (x, z, -y); --remap x,-z,y undoes it.
  const auto src = table(slurp(sim9()));
  std::ostringstream o;
  o << std::setprecision(17) << "t,gx,gy,gz,ax,ay,az,mx,my,mz\n";
  for (const auto& r : src) {
    o << r[0];
    for (int s = 0; s < 3; ++s) {
      const std::size_t b = 1 + 3 * static_cast<std::size_t>(s);
      o << ',' << r[b] << ',' << r[b + 2] << ',' << -r[b + 1];
    }
    o << '\n';
  }
  const fs::path f = tmpDir() / "remap.csv";
  writeFile(f, o.str());
  const auto a = table(run("run -q --remap x,-z,y " + q(f)).out);
  const auto b = table(run("run -q " + q(sim9())).out);
  const auto c = table(run("run -q " + q(f)).out);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a.back(), b.back());  // sign flips and permutations are exact
  EXPECT_GT(std::abs(c.back()[1] - b.back()[1]) + std::abs(c.back()[2] - b.back()[2]), 1e-3);
  const Result bad = run("run -q --remap x,x,y " + q(f));
  EXPECT_EQ(bad.rc, 2);
  expectContains(bad.err, "axis x given twice");
  EXPECT_EQ(run("run -q --remap x,y " + q(f)).rc, 2);
}

TEST(CliRun, FrameNed) {
  const auto enu = table(run("run -q " + q(sim9())).out);
  const auto ned = table(run("run -q --frame ned " + q(sim9())).out);
  ASSERT_EQ(enu.size(), ned.size());
  for (std::size_t i = 100; i < enu.size(); i += 100) {
    const orient::Quat<double> qe(enu[i][1], enu[i][2], enu[i][3], enu[i][4]);
    const orient::Quat<double> qn(ned[i][1], ned[i][2], ned[i][3], ned[i][4]);
    // Compare components (up to sign): 2·acos(|dot|) cannot resolve angles below ~1e-8 rad.
    const orient::Quat<double> qc = orient::enuToNed(qe);
    EXPECT_LT(std::min((qc.coeffs() - qn.coeffs()).norm(), (qc.coeffs() + qn.coeffs()).norm()), 1e-12);
  }
  EXPECT_EQ(run("run -q --frame xyz " + q(sim9())).rc, 2);
}

TEST(CliRun, Baselines) {
  for (const std::string f : {"madgwick", "mahony"}) {
    const Result r = run("run --filter " + f + " " + q(sim9()));
    ASSERT_EQ(r.rc, 0) << r.err;
    expectContains(r.err, "(" + f + ", 9D)");
    const auto t = table(r.out);
    ASSERT_EQ(t.size(), 1000u);
    EXPECT_TRUE(std::isnan(t[500][11]));  // no linear acceleration estimate
    EXPECT_EQ(std::isnan(t[500][17]), f == "madgwick");
  }
  const Result r = run("run -q --filter mahony --set ki=0.01 " + q(sim9()));
  EXPECT_EQ(r.rc, 0);
  EXPECT_EQ(run("run -q --filter mahony --set beta=0.1 " + q(sim9())).rc, 2);
  EXPECT_EQ(run("run -q --filter kalman " + q(sim9())).rc, 2);
}

TEST(CliRun, InitialQuaternion) {
  const Result r = run("run -q --q0 1,0,0,0 --filter madgwick " + q(sim9()));
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto t = table(r.out);
  EXPECT_NEAR(t[0][1], 1.0, 1e-3);  // started from the given orientation, not from TRIAD
  const auto d = table(run("run -q --filter madgwick " + q(sim9())).out);
  EXPECT_GT(std::abs(d[0][1] - t[0][1]), 1e-2);
  EXPECT_EQ(run("run -q --q0 1,0,0 " + q(sim9())).rc, 2);
  EXPECT_EQ(run("run -q --q0 0,0,0,0 " + q(sim9())).rc, 2);
  EXPECT_EQ(run("run -q --q0 1,0,0,0 " + q(sim9())).rc, 0);
}

TEST(CliRun, Hdf5Input) {
  const Result r = run("run " + kFix + "tiny_broad.hdf5");
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto t = table(r.out);
  ASSERT_EQ(t.size(), 200u);
  EXPECT_EQ(t[100][0], 100 / 100.0);
  expectContains(r.err, "samples read: 200");
}

TEST(CliRun, StdinMatchesFile) {
  const Result f = run("run -q " + q(sim9()));
  const Result s = run("run -q -", "cat " + q(sim9()) + " | ");
  ASSERT_EQ(s.rc, 0) << s.err;
  EXPECT_TRUE(s.out == f.out);
}

TEST(CliRun, StdinStreamsRowByRow) {
  // The first row must come out while the producer is still sleeping before the second.
  const auto in = lines(slurp(sim9()));
  const std::string script =
      "start=$(date +%s%N); ( printf '%s\\n%s\\n' '" + in[0] + "' '" + in[1] +
      "'; sleep 1; printf '%s\\n' '" + in[2] + "' ) | '" + kCli +
      "' run -q - | while IFS= read -r l; do echo $(( ($(date +%s%N) - start) / 1000000 )); done";
  const fs::path sh = tmpDir() / "stream.sh";
  writeFile(sh, script);
  ASSERT_EQ(std::system(("sh " + q(sh) + " >" + q(tmpDir() / "stream_times.txt")).c_str()), 0);
  const auto times = lines(slurp(tmpDir() / "stream_times.txt"));
  ASSERT_EQ(times.size(), 3u);  // header + 2 rows
  EXPECT_LT(std::stol(times[1]), 800) << "first row not written before the next sample arrived";
  EXPECT_GE(std::stol(times[2]), 950);
}

// ---- parameters ---------------------------------------------------------------------------------------

TEST(CliParams, UnknownAndOutOfRange) {
  Result r = run("run -q --set gyro_noise=1 " + q(sim9()));
  EXPECT_EQ(r.rc, 2);
  expectContains(r.err, "unknown parameter 'gyro_noise'; valid names: gyr_noise, gyr_bias_rw");
  r = run("run -q --set gyr_noise=-2 " + q(sim9()));
  EXPECT_EQ(r.rc, 2);
  expectContains(r.err, "out of range; valid range [1e-09, 100]");
  r = run("run -q --set gyr_noise " + q(sim9()));
  EXPECT_EQ(r.rc, 2);
  r = run("run -q --params " + kFix + "params_unknown_key.json " + q(sim9()));
  EXPECT_EQ(r.rc, 2);
  expectContains(r.err, "params_unknown_key.json: unknown parameter 'gyro_bias'");
  r = run("run -q --params /nonexistent/p.json " + q(sim9()));
  EXPECT_EQ(r.rc, 4);
  expectContains(r.err, "/nonexistent/p.json");
}

TEST(CliParams, SetAndParamsChangeTheResult) {
  const auto base = run("run -q " + q(sim9())).out;
  const auto set = run("run -q --set gyr_noise=0.05 --set covariance_inflation=false " + q(sim9())).out;
  EXPECT_TRUE(base != set);
  // params_good.json sets gyr_noise = 0.0123 (and dip_deg null, frame enu: the defaults)
  const auto file = run("run -q --params " + kFix + "params_good.json " + q(sim9())).out;
  const auto same = run("run -q --set gyr_noise=0.0123 " + q(sim9())).out;
  EXPECT_TRUE(file == same);
  EXPECT_TRUE(file != base);
  // --set after --params wins
  const auto both = run("run -q --params " + kFix + "params_good.json --set gyr_noise=0.05 " + q(sim9())).out;
  const auto only = run("run -q --set gyr_noise=0.05 " + q(sim9())).out;
  EXPECT_TRUE(both == only);
}

TEST(CliParams, ParamsCommand) {
  Result r = run("params");
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["gyr_noise"]["value"].get<double>(), orient::Ekf21Params{}.gyr_noise);
  EXPECT_EQ(j["acc_noise"]["value"].get<double>(), orient::Ekf21Params{}.acc_noise);
  EXPECT_EQ(j["gyr_noise"]["unit"].get<std::string>(), "rad/s/√Hz");
  EXPECT_TRUE(j["dip_deg"]["value"].is_null());
  EXPECT_FALSE(j["gyr_noise"]["description"].get<std::string>().empty());
  // --plain is accepted by --params and reproduces the defaults exactly
  r = run("params --plain --set gyr_noise=0.02");
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto p = nlohmann::json::parse(r.out);
  EXPECT_EQ(p["gyr_noise"].get<double>(), 0.02);
  EXPECT_TRUE(p["field_norm"].is_null());
  const fs::path pf = tmpDir() / "plain.json";
  writeFile(pf, run("params --plain").out);
  EXPECT_TRUE(run("run -q --params " + q(pf) + " " + q(sim9())).out == run("run -q " + q(sim9())).out);
  const auto m = nlohmann::json::parse(run("params --plain --filter madgwick").out);
  EXPECT_EQ(m["beta"].get<double>(), orient::MadgwickParams{}.beta);
}

TEST(CliParams, PaperPresetListsTheFilterAsPublished) {
  Result r = run("params --preset paper --plain");
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto p = nlohmann::json::parse(r.out);
  EXPECT_EQ(p["model"].get<std::string>(), "paper21");
  EXPECT_TRUE(p["covariance_inflation"].get<bool>());
  for (const char* off : {"mag_heading_only", "rest_detection", "mag_rejection"})
    EXPECT_FALSE(p[off].get<bool>()) << off;
  for (const char* zero : {"gyr_latency", "acc_lowpass_tau", "heading_reset_deg", "tilt_reset_deg"})
    EXPECT_EQ(p[zero].get<double>(), 0.0) << zero;
  // the model's own parameters are listed with it, and the listing reads back as it is
  EXPECT_EQ(p["p21_acc_noise"].get<double>(), orient::Paper21Params{}.p21_acc_noise);
  const fs::path pf = tmpDir() / "paper.json";
  writeFile(pf, r.out);
  r = run("params --plain --params " + q(pf) + " --set p21_acc_noise=0.25");
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto back = nlohmann::json::parse(r.out);
  EXPECT_EQ(back["p21_acc_noise"].get<double>(), 0.25);
  EXPECT_EQ(back["model"].get<std::string>(), "paper21");
  // the preset runs the paper21 model: the same output as setting the fields one by one
  std::string sets = "--set model=paper21";
  for (const char* f : {"mag_heading_only=false", "rest_detection=false", "mag_rejection=false",
                        "gyr_latency=0", "acc_lowpass_tau=0", "heading_reset_deg=0", "tilt_reset_deg=0"})
    sets += std::string(" --set ") + f;
  const auto preset = run("run -q --preset paper " + q(sim9()));
  ASSERT_EQ(preset.rc, 0) << preset.err;
  EXPECT_EQ(preset.out, run("run -q " + sets + " " + q(sim9())).out);
  EXPECT_NE(preset.out, run("run -q " + q(sim9())).out);
  // unknown names and filters without presets are refused
  r = run("params --preset papr");
  EXPECT_EQ(r.rc, 2);
  expectContains(r.err, "papr");
  r = run("run -q --filter madgwick --preset paper " + q(sim9()));
  EXPECT_EQ(r.rc, 2);
  expectContains(r.err, "--preset applies to --filter ekf21");
}

// ---- simulate and help ------------------------------------------------------------------------------------

TEST(CliSimulate, WritesImuAndTruth) {
  const fs::path imu = tmpDir() / "s_imu.csv";
  const fs::path truth = tmpDir() / "s_truth.csv";
  const Result r = run("simulate --scenario magdist --duration 2 --rate 50 --seed 9 -o " + q(imu) +
                       " --truth " + q(truth));
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto a = lines(slurp(imu));
  const auto b = lines(slurp(truth));
  ASSERT_EQ(a.size(), 101u);
  ASSERT_EQ(b.size(), 101u);
  EXPECT_EQ(a[0], "t,gx,gy,gz,ax,ay,az,mx,my,mz");
  EXPECT_EQ(b[0].rfind("t,qw,qx,qy,qz,wx,wy,wz,bgx,bgy,bgz,bax,bay,baz,bmx,bmy,bmz", 0), 0u);
  EXPECT_EQ(table(slurp(imu))[50][0], 1.0);
  // deterministic in the seed
  const fs::path imu2 = tmpDir() / "s_imu2.csv";
  ASSERT_EQ(run("simulate --scenario magdist --duration 2 --rate 50 --seed 9 -o " + q(imu2)).rc, 0);
  EXPECT_TRUE(slurp(imu) == slurp(imu2));
  const Result bad = run("simulate --scenario nope -o " + q(imu2));
  EXPECT_EQ(bad.rc, 2);
  expectContains(bad.err, "valid: ");
}

TEST(CliHelp, DocumentsEveryOption) {
  const Result r = run("run --help");
  EXPECT_EQ(r.rc, 0);
  for (const char* opt : {"--output", "--format", "--every", "--filter", "--params", "--set", "--columns",
                          "--gyr-unit", "--acc-unit", "--mag-unit", "--time-unit", "--rate", "--delimiter",
                          "--frame", "--remap", "--on-bad-sample", "--q0", "--no-mag", "--quiet"})
    expectContains(r.out, opt);
  EXPECT_EQ(run("").rc, 2);            // no subcommand
  EXPECT_EQ(run("frobnicate").rc, 2);  // unknown subcommand
  EXPECT_EQ(run("run").rc, 2);         // missing input
  EXPECT_EQ(run("--help").rc, 0);
}
