// Tests of the `orient` command line as a new user meets it: an Arduino-style log
// (timestamp_ms,ax_g,...,gx_dps,...,mx_uT) made from `orient simulate` output, the plausibility checks
// that name the likely fix (and --strict), logger units, --no-header, --on-bad-line, `orient eval`'s
// options, the messages for unknown commands and usage errors, the output column names, the summary,
// and the docs' coverage of every subcommand. Runs the built binary (ORIENT_CLI_PATH).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "orient/io.hpp"
#include "support.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kCli = ORIENT_CLI_PATH;
const std::string kSrc = ORIENT_SOURCE_DIR;

struct Result {
  int rc = -1;
  std::string out, err;
};

/// This program's scratch directory, removed at exit.
const fs::path& tmpDir() {
  static const orient::test::TempDir d("orient_test_newuser");
  return d.path();
}

std::string slurp(const fs::path& p) { return orient::test::readFile(p); }
using orient::test::writeFile;

std::string q(const fs::path& p) {
  std::string r(1, '\'');
  r += p.string();
  r += '\'';
  return r;
}

/// Run `orient ARGS` through the shell; `prefix` goes before it (e.g. "cat f | ").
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
  return v;
}

std::size_t count(const std::string& hay, const std::string& needle) {
  std::size_t n = 0;
  for (std::size_t p = hay.find(needle); p != std::string::npos; p = hay.find(needle, p + 1)) ++n;
  return n;
}

/// A simulated 9D recording (20 s at 100 Hz; 5 s of rest first), SI units, made once.
const fs::path& simSi() {
  static const fs::path p = [] {
    fs::path f = tmpDir() / "sim.csv";
    const Result r = run("simulate --scenario brisk --duration 20 --seed 3 -o " + q(f));
    EXPECT_EQ(r.rc, 0) << r.err;
    return f;
  }();
  return p;
}

std::vector<std::vector<double>> readTable(const fs::path& p) {
  std::vector<std::vector<double>> t;
  const auto ls = lines(slurp(p));
  for (std::size_t i = 1; i < ls.size(); ++i) {
    std::vector<double> row;
    for (const auto& f : split(ls[i])) row.push_back(std::strtod(f.c_str(), nullptr));
    t.push_back(row);
  }
  return t;
}

std::string fmt17(double x) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", x);
  return b;
}

/// The simulation as an Arduino logger writes it: time in ms, acc in g, gyroscope in deg/s (scale
/// factors below), field in µT, columns in the logger's order and with its names.
fs::path arduinoLog(
    const std::string& name, double acc_scale = 1 / 9.80665, double gyr_scale = 180 / std::numbers::pi,
    double mag_scale = 1.0, double t_scale = 1000,
    const std::string& header = "timestamp_ms,ax_g,ay_g,az_g,gx_dps,gy_dps,gz_dps,mx_uT,my_uT,mz_uT") {
  const fs::path f = tmpDir() / name;
  const auto t = readTable(simSi());  // t,gx,gy,gz,ax,ay,az,mx,my,mz
  std::string s = header.empty() ? "" : header + "\n";
  for (const auto& r : t) {
    s += fmt17(r[0] * t_scale);
    for (int i = 4; i < 7; ++i) {
      s += ',';
      s += fmt17(r[static_cast<std::size_t>(i)] * acc_scale);
    }
    for (int i = 1; i < 4; ++i) {
      s += ',';
      s += fmt17(r[static_cast<std::size_t>(i)] * gyr_scale);
    }
    for (int i = 7; i < 10; ++i) {
      s += ',';
      s += fmt17(r[static_cast<std::size_t>(i)] * mag_scale);
    }
    s += "\n";
  }
  writeFile(f, s);
  return f;
}

const std::string kArduinoColumns =
    "--columns t=timestamp_ms,acc_x=ax_g,acc_y=ay_g,acc_z=az_g,gyr_x=gx_dps,gyr_y=gy_dps,gyr_z=gz_dps,"
    "mag_x=mx_uT,mag_y=my_uT,mag_z=mz_uT";

/// Column index of `name` in a CSV header line.
std::size_t col(const std::string& header, const std::string& name) {
  const auto h = split(header);
  for (std::size_t i = 0; i < h.size(); ++i)
    if (h[i] == name) return i;
  ADD_FAILURE() << name << " not in " << header;
  return 0;
}

/// Largest |difference| of the quaternion columns of two `orient run` outputs.
double maxQuatDiff(const std::string& a, const std::string& b) {
  const auto la = lines(a), lb = lines(b);
  EXPECT_EQ(la.size(), lb.size());
  double m = 0;
  for (std::size_t i = 1; i < std::min(la.size(), lb.size()); ++i) {
    const auto fa = split(la[i]), fb = split(lb[i]);
    for (std::size_t k = 1; k <= 4; ++k) m = std::max(m, std::abs(std::stod(fa[k]) - std::stod(fb[k])));
  }
  return m;
}

// ---- plausibility checks ------------------------------------------------------------------------------

TEST(NewUserChecks, ArduinoLogWithoutUnitsWarnsAndNamesEachFix) {
  const fs::path f = arduinoLog("arduino.csv");
  const Result r = run("run -o " + q(tmpDir() / "a_est.csv") + " " + q(f) + " " + kArduinoColumns);
  EXPECT_EQ(r.rc, 0) << r.err;  // warnings only
  EXPECT_NE(r.err.find("--acc-unit g?"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--time-unit ms?"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--gyr-unit deg/s?"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("[check acc-unit;"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("--mag-unit"), std::string::npos) << r.err;  // µT is right
  // with the units declared: no warning, and the same estimate as the SI file (up to the rounding of
  // the unit conversions)
  const Result ok =
      run("run " + q(f) + " " + kArduinoColumns + " --time-unit ms --acc-unit g --gyr-unit deg/s");
  ASSERT_EQ(ok.rc, 0) << ok.err;
  EXPECT_EQ(ok.err.find("warning"), std::string::npos) << ok.err;
  const Result si = run("run " + q(simSi()));
  ASSERT_EQ(si.rc, 0) << si.err;
  EXPECT_EQ(si.err.find("warning"), std::string::npos) << si.err;
  EXPECT_LT(maxQuatDiff(ok.out, si.out), 1e-6);
}

TEST(NewUserChecks, StrictMakesTheFirstFindingAnErrorNamingTheCheck) {
  const fs::path f = arduinoLog("arduino_strict.csv");
  const fs::path out = tmpDir() / "strict_out.csv";
  const Result r = run("run --strict -o " + q(out) + " " + q(f) + " " + kArduinoColumns +
                       " --time-unit ms --gyr-unit deg/s");
  EXPECT_EQ(r.rc, 3) << r.err;
  EXPECT_NE(r.err.find("orient: error: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("check acc-unit failed (--strict)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--acc-unit g?"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  // the time check on its own
  const Result t = run("run --strict " + q(f) + " " + kArduinoColumns + " --acc-unit g --gyr-unit deg/s");
  EXPECT_EQ(t.rc, 3);
  EXPECT_NE(t.err.find("check time-unit failed"), std::string::npos) << t.err;
  // ... and the gyroscope check on its own (still at the start: 0.7 °/s of bias read as rad/s)
  const Result g = run("run --strict " + q(f) + " " + kArduinoColumns + " --acc-unit g --time-unit ms");
  EXPECT_EQ(g.rc, 3);
  EXPECT_NE(g.err.find("check gyr-unit failed"), std::string::npos) << g.err;
  EXPECT_NE(g.err.find("--gyr-unit deg/s?"), std::string::npos) << g.err;
}

TEST(NewUserChecks, MillisecondsPerTickAtOneKilohertzAndMagnetometerInGauss) {
  // t in ms with dt = 1 (a 1 kHz logger) and the field in gauss
  const fs::path f = arduinoLog("khz.csv", 1.0, 1.0, 0.01, 100.0, "t,ax,ay,az,gx,gy,gz,mx,my,mz");
  const Result r = run("run -q " + q(f));
  EXPECT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.err.find("--time-unit ms?"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--mag-unit gauss?"), std::string::npos) << r.err;
  const Result ok = run("run -q " + q(f) + " --time-unit ms --mag-unit G");
  EXPECT_EQ(ok.rc, 0) << ok.err;
  EXPECT_EQ(ok.err.find("warning"), std::string::npos) << ok.err;
}

TEST(NewUserChecks, UnmappedMagnetometerColumnsAreNamed) {
  const fs::path f = arduinoLog("arduino_6d.csv");
  const std::string six =
      "--columns t=timestamp_ms,acc_x=ax_g,acc_y=ay_g,acc_z=az_g,gyr_x=gx_dps,gyr_y=gy_dps,gyr_z=gz_dps "
      "--time-unit ms --acc-unit g --gyr-unit deg/s";
  const Result r = run("run " + q(f) + " " + six);
  EXPECT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.err.find("'mx_uT', 'my_uT', 'mz_uT', which look like magnetometer axes"), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("check mag-columns"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(", 6D)"), std::string::npos) << r.err;
  // --no-mag says 6D is meant: no warning
  const Result nm = run("run -q " + q(f) + " " + six + " --no-mag");
  EXPECT_EQ(nm.rc, 0);
  EXPECT_EQ(nm.err.find("warning"), std::string::npos) << nm.err;
  // other spellings
  for (const std::string h :
       {"t,gx,gy,gz,ax,ay,az,magX,magY,magZ", "t,gx,gy,gz,ax,ay,az,mag_x,mag_y,mag_z"}) {
    const fs::path g = arduinoLog("mag_names.csv", 1, 1, 1, 1, h);
    const Result w = run("run -q " + q(g));
    EXPECT_NE(w.err.find("check mag-columns"), std::string::npos) << h << "\n" << w.err;
  }
}

TEST(NewUserChecks, OneHeaderMappedToTwoAxesAndReflections) {
  // gyr_y=gx as well as gyr_x=gx: both read the same field (warned), nothing is silently zero
  const Result d = run("run " + q(simSi()) + " --columns gyr_y=gx");
  EXPECT_EQ(d.rc, 0) << d.err;
  EXPECT_NE(d.err.find("header column 'gx' is mapped to both gyr_x and gyr_y"), std::string::npos) << d.err;
  EXPECT_NE(d.err.find("check duplicate-column"), std::string::npos) << d.err;
  // swapping two axes in the column mapping is a reflection
  const Result x = run("run -q " + q(simSi()) + " --columns gyr_x=gy,gyr_y=gx");
  EXPECT_EQ(x.rc, 0);
  EXPECT_NE(x.err.find("gyroscope mapping gyr_x=gy,gyr_y=gx,gyr_z=gz"), std::string::npos) << x.err;
  EXPECT_NE(x.err.find("check reflection"), std::string::npos) << x.err;
  const Result rot =
      run("run -q " + q(simSi()) + " --columns gyr_x=gy,gyr_y=gz,gyr_z=gx");  // cyclic: a rotation
  EXPECT_EQ(rot.err.find("reflection"), std::string::npos) << rot.err;
  // --remap reflection: a warning, an error with --strict
  const Result rw = run("run -q " + q(simSi()) + " --remap y,x,z");
  EXPECT_EQ(rw.rc, 0);
  EXPECT_NE(rw.err.find("--remap y,x,z is a reflection"), std::string::npos) << rw.err;
  const Result rs = run("run -q --strict " + q(simSi()) + " --remap y,x,z");
  EXPECT_EQ(rs.rc, 3);
  EXPECT_NE(rs.err.find("check reflection failed (--strict)"), std::string::npos) << rs.err;
}

TEST(NewUserUnits, LoggerUnitsGiveTheSiResult) {
  // mg, mdps, mG and the spellings m/s^2, dps, G
  const fs::path f = arduinoLog("milli.csv", 1000 / 9.80665, 180000 / std::numbers::pi, 10.0, 1.0,
                                "t,ax,ay,az,gx,gy,gz,mx,my,mz");
  const Result r = run("run " + q(f) + " --acc-unit mg --gyr-unit mdps --mag-unit mG");
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_EQ(r.err.find("warning"), std::string::npos) << r.err;
  const Result si = run("run " + q(simSi()) + " --acc-unit m/s^2 --gyr-unit rad/s");
  ASSERT_EQ(si.rc, 0) << si.err;
  EXPECT_LT(maxQuatDiff(r.out, si.out), 1e-6);
  const fs::path g =
      arduinoLog("gauss_dps.csv", 1.0, 180 / std::numbers::pi, 0.01, 1.0, "t,ax,ay,az,gx,gy,gz,mx,my,mz");
  const Result r2 = run("run " + q(g) + " --gyr-unit dps --mag-unit G");
  ASSERT_EQ(r2.rc, 0) << r2.err;
  EXPECT_LT(maxQuatDiff(r2.out, si.out), 1e-6);
  // unknown units list what is accepted
  const Result bad = run("run " + q(simSi()) + " --acc-unit furlongs");
  EXPECT_EQ(bad.rc, 2);
  EXPECT_NE(bad.err.find("accepted: m/s2 (m/s^2), g, mg"), std::string::npos) << bad.err;
  const Result badg = run("run " + q(simSi()) + " --gyr-unit rpm");
  EXPECT_NE(badg.err.find("rad/s, deg/s (dps), mdps"), std::string::npos) << badg.err;
}

// ---- --no-header
// --------------------------------------------------------------------------------------------

TEST(NewUserNoHeader, PositionalColumnsInTheDefaultOrderAndByNumber) {
  const std::string text = slurp(simSi());
  const fs::path f = tmpDir() / "noheader.csv";
  writeFile(f, text.substr(text.find('\n') + 1));
  const Result ref = run("run " + q(simSi()));
  const Result r = run("run --no-header " + q(f));
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_EQ(r.out, ref.out);
  EXPECT_NE(r.err.find("9D"), std::string::npos);
  // and on stdin
  const Result s = run("run --no-header -", "cat " + q(f) + " | ");
  ASSERT_EQ(s.rc, 0) << s.err;
  EXPECT_EQ(s.out, ref.out);
  // a logger order (t, acc, gyr, mag) mapped by column number
  const fs::path a = arduinoLog("noheader_arduino.csv", 1, 1, 1, 1, "");
  const Result m =
      run("run --no-header " + q(a) + " --columns acc_x=2,acc_y=3,acc_z=4,gyr_x=5,gyr_y=6,gyr_z=7");
  ASSERT_EQ(m.rc, 0) << m.err;
  EXPECT_EQ(m.out, ref.out);
  // without the header the first line is data: without --no-header it is a header without t
  const Result no = run("run " + q(f));
  EXPECT_EQ(no.rc, 3);
  EXPECT_NE(no.err.find("missing required column(s)"), std::string::npos) << no.err;
  // a file with too few columns names the positions
  writeFile(tmpDir() / "short.csv", "0,1,2\n0.01,1,2\n");
  const Result sh = run("run --no-header " + q(tmpDir() / "short.csv"));
  EXPECT_EQ(sh.rc, 3);
  EXPECT_NE(sh.err.find("without a header the columns are numbered 1 to 3"), std::string::npos) << sh.err;
}

// ---- --on-bad-line
// ---------------------------------------------------------------------------------------------

/// The simulation with serial noise on data lines 101 and 301 and a truncated last line.
fs::path noisyLog(std::size_t extra_noise = 0) {
  auto ls = lines(slurp(simSi()));
  ls[101] = "\x13\x7f@@ 0.2,-1";
  ls[301] = "12.5,0.1,0.2";
  for (std::size_t i = 0; i < extra_noise; ++i) ls[400 + 10 * i] = "garbage";
  std::string s;
  for (std::size_t i = 0; i < ls.size(); ++i) s += ls[i] + "\n";
  s += "20.01,0.1,0.";  // power cut
  const fs::path f = tmpDir() / ("noisy" + std::to_string(extra_noise) + ".csv");
  writeFile(f, s);
  return f;
}

TEST(NewUserBadLines, FileDefaultFailsNamingLineAndTheOption) {
  const fs::path out = tmpDir() / "noisy_out.csv";
  const Result r = run("run -o " + q(out) + " " + q(noisyLog()));
  EXPECT_EQ(r.rc, 3);
  EXPECT_NE(r.err.find(":102: "), std::string::npos) << r.err;  // line 102 (header = line 1)
  EXPECT_NE(r.err.find("--on-bad-line skip"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
}

TEST(NewUserBadLines, SkipCountsAndListsThemInTheSummary) {
  const fs::path out = tmpDir() / "skip_out.csv";
  const Result r = run("run --on-bad-line skip -o " + q(out) + " " + q(noisyLog()));
  ASSERT_EQ(r.rc, 0) << r.err;
  const std::size_t good = lines(slurp(simSi())).size() - 1 - 2;
  EXPECT_EQ(lines(slurp(out)).size(), good + 1);
  EXPECT_NE(r.err.find("malformed lines skipped (--on-bad-line skip; no output row): 3 (line 102: "),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("line 302: column 4 (gz): too few fields"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("truncated last line"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("samples read: " + std::to_string(good)), std::string::npos) << r.err;
}

TEST(NewUserBadLines, StdinSkipsByDefaultAndTheListIsCapped) {
  const Result r = run("run -o " + q(tmpDir() / "stdin_skip.csv") + " -", "cat " + q(noisyLog(12)) + " | ");
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.err.find("): 15 (line 102: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("; and 5 more)"), std::string::npos) << r.err;
  EXPECT_EQ(count(r.err, "line 4"), 10u - 2u) << r.err;  // lines 401.. 481 listed (of 401..511)
  const Result f = run("run --on-bad-line fail -", "cat " + q(noisyLog()) + " | ");
  EXPECT_EQ(f.rc, 3);
  EXPECT_NE(f.err.find("<stdin>:102:"), std::string::npos) << f.err;
}

TEST(NewUserBadLines, AFileOfBadLinesIsStillAnError) {
  std::string s = "t,gx,gy,gz,ax,ay,az\n";
  for (int i = 0; i < 30; ++i) s += "0;1;2;3;4;5;6\n";  // wrong delimiter throughout
  writeFile(tmpDir() / "allbad.csv", s);
  const Result r = run("run --on-bad-line skip " + q(tmpDir() / "allbad.csv"));
  EXPECT_EQ(r.rc, 3);
  EXPECT_NE(r.err.find("not stray noise"), std::string::npos) << r.err;
}

// ---- eval
// ---------------------------------------------------------------------------------------------------

struct EvalFiles {
  fs::path est, ref;
};

const EvalFiles& evalFiles() {
  static const EvalFiles f = [] {
    EvalFiles e{tmpDir() / "excerpt_est.csv", fs::path(kSrc) / "data/broad_excerpt_ref.csv"};
    const Result r = run("run -q " + q(fs::path(kSrc) / "data/broad_excerpt.csv") + " -o " + q(e.est));
    EXPECT_EQ(r.rc, 0) << r.err;
    return e;
  }();
  return f;
}

TEST(NewUserEval, CsvQuietAndJsonOnStdout) {
  const auto& f = evalFiles();
  const std::string pair = q(f.est) + " " + q(f.ref);
  const Result t = run("eval " + pair);
  ASSERT_EQ(t.rc, 0) << t.err;
  EXPECT_NE(t.out.find("RMSE [deg]"), std::string::npos);
  // --csv writes the file
  const fs::path csv = tmpDir() / "eval.csv";
  const Result c = run("eval " + pair + " --csv " + q(csv) + " -q");
  ASSERT_EQ(c.rc, 0) << c.err;
  EXPECT_EQ(c.out, "");  // -q: no table
  const auto cl = lines(slurp(csv));
  ASSERT_EQ(cl.size(), 2u);
  EXPECT_EQ(cl[0], "kind,name,total_deg,heading_deg,inclination_deg,count");
  EXPECT_EQ(cl[1].rfind("pair,", 0), 0u);
  // --json -: only JSON on stdout, the same numbers as the table
  const Result j = run("eval " + pair + " --json -");
  ASSERT_EQ(j.rc, 0) << j.err;
  const auto doc = nlohmann::json::parse(j.out);
  EXPECT_GT(doc["n"].get<int>(), 100);
  const double total = doc["total_deg"].get<double>();
  EXPECT_GT(total, 0.0);
  EXPECT_NE(t.out.find(fmt17(total).substr(0, 3)), std::string::npos);
  EXPECT_NEAR(std::stod(split(cl[1])[2]), total, 1e-5);
  // python3 -m json.tool accepts it
  if (std::system("command -v python3 >/dev/null 2>&1") == 0) {
    const Result py = run("eval " + pair + " --json - | python3 -m json.tool >/dev/null && echo ok");
    EXPECT_EQ(py.rc, 0) << py.err;
  }
  // --csv -: only CSV on stdout
  const Result cs = run("eval " + pair + " --csv -");
  ASSERT_EQ(cs.rc, 0);
  EXPECT_EQ(lines(cs.out).size(), 2u) << cs.out;
  // --series file
  const fs::path ser = tmpDir() / "series.csv";
  const Result s = run("eval " + pair + " -q --series " + q(ser));
  ASSERT_EQ(s.rc, 0) << s.err;
  EXPECT_EQ(lines(slurp(ser)).size(), lines(slurp(f.est)).size());
}

TEST(NewUserEval, OptionsThatDoNotApplyAreRefused) {
  const auto& f = evalFiles();
  const std::string pair = q(f.est) + " " + q(f.ref);
  for (const std::string opt :
       {"--filter madgwick", "--no-mag", "--threads 2", "--trials 29", "--set gyr_noise=0.01"}) {
    const Result r = run("eval " + pair + " " + opt);
    EXPECT_EQ(r.rc, 2) << opt;
    EXPECT_NE(r.err.find("applies with --dataset only"), std::string::npos) << opt << ": " << r.err;
    EXPECT_NE(r.err.find("orient: hint: see 'orient eval --help'"), std::string::npos) << r.err;
  }
  const Result q0 = run("eval " + pair + " --q0 1,0,0,0");
  EXPECT_EQ(q0.rc, 2);
  EXPECT_NE(q0.err.find("--q0 does not apply to eval"), std::string::npos) << q0.err;
  const Result two = run("eval " + pair + " --json - --csv -");
  EXPECT_EQ(two.rc, 2);
  EXPECT_NE(two.err.find("only one of --json, --csv, --series"), std::string::npos) << two.err;
  const Result none = run("eval");
  EXPECT_EQ(none.rc, 2);
  EXPECT_NE(none.err.find("give ESTIMATE.csv REFERENCE, or --dataset DIR"), std::string::npos) << none.err;
}

TEST(NewUserEval, DatasetModeHonoursQuietJsonAndCsv) {
  const fs::path dir = fs::path(ORIENT_SHARED_DIR) / "data/broad";
  if (!fs::exists(dir / "trials.json")) GTEST_SKIP() << "BROAD data not found at " << dir;
  const fs::path csv = tmpDir() / "ds.csv";
  const Result r = run("eval --dataset " + q(dir) + " --trials 02_ --json - --csv " + q(csv));
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto doc = nlohmann::json::parse(r.out);  // nothing but JSON on stdout
  EXPECT_TRUE(doc.contains("trials"));
  EXPECT_GE(lines(slurp(csv)).size(), 2u);
  const Result qq = run("eval --dataset " + q(dir) + " --trials 02_ -q");
  EXPECT_EQ(qq.rc, 0);
  EXPECT_EQ(qq.out, "");
}

// ---- messages ---------------------------------------------------------------------------------------------

TEST(NewUserMessages, UnknownCommandIsNamedWithTheClosest) {
  const Result r = run("rn x.csv");
  EXPECT_EQ(r.rc, 2);
  const auto ls = lines(r.err);
  ASSERT_EQ(ls.size(), 2u) << r.err;
  EXPECT_EQ(ls[0].rfind("orient: error: unknown command 'rn' (did you mean 'run'?)", 0), 0u) << r.err;
  EXPECT_EQ(ls[1], "orient: hint: see 'orient --help'");
  const Result e = run("evl");
  EXPECT_NE(e.err.find("did you mean 'eval'?"), std::string::npos) << e.err;
  const Result z = run("zzzzzz");
  EXPECT_EQ(z.rc, 2);
  EXPECT_NE(z.err.find("unknown command 'zzzzzz'; commands: run, simulate"), std::string::npos) << z.err;
}

TEST(NewUserMessages, HelpCommand) {
  const Result r = run("help run");
  EXPECT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.out.find("--on-bad-line"), std::string::npos);
  EXPECT_NE(r.out.find("field_{x,y,z}_uT"), std::string::npos);
  EXPECT_EQ(r.out, run("run --help").out);
  const Result top = run("help");
  EXPECT_EQ(top.rc, 0);
  EXPECT_NE(top.out.find("Subcommands"), std::string::npos) << top.out;
  const Result bad = run("help rnu");
  EXPECT_EQ(bad.rc, 2);
  EXPECT_NE(bad.err.find("did you mean 'run'?"), std::string::npos) << bad.err;
}

TEST(NewUserMessages, UsageErrorsAreOneLinePlusAHint) {
  for (const std::string args :
       {"run --filter kalman x.csv", "run --bogus x.csv", "run", "", "run x.csv --remap x,x,y"}) {
    const Result r = run(args);
    EXPECT_EQ(r.rc, 2) << args << ": " << r.err;
    const auto ls = lines(r.err);
    ASSERT_EQ(ls.size(), 2u) << args << ": " << r.err;
    EXPECT_EQ(ls[0].rfind("orient: error: ", 0), 0u) << ls[0];
    EXPECT_EQ(ls[1].rfind("orient: hint: see 'orient ", 0), 0u) << ls[1];
  }
  const Result r = run("run --filter kalman x.csv");
  EXPECT_EQ(lines(r.err)[0].rfind("orient: error: run: --filter", 0), 0u) << r.err;
  EXPECT_EQ(lines(r.err)[1], "orient: hint: see 'orient run --help'");
}

// ---- output names, summary, help
// ----------------------------------------------------------------------------

TEST(NewUserOutput, ColumnNamesCarryUnitsAndLegacyNamesOnRequest) {
  const Result r = run("run -q " + q(simSi()));
  ASSERT_EQ(r.rc, 0);
  const std::string header = lines(r.out)[0];
  EXPECT_EQ(
      header,
      "t,qw,qx,qy,qz,roll_deg,pitch_deg,yaw_deg,rate_x_rad_s,rate_y_rad_s,rate_z_rad_s,lin_acc_x_m_s2,"
      "lin_acc_y_m_s2,lin_acc_z_m_s2,field_x_uT,field_y_uT,field_z_uT,bias_gyr_x_rad_s,bias_gyr_y_rad_s,"
      "bias_gyr_z_rad_s,bias_acc_x_m_s2,bias_acc_y_m_s2,bias_acc_z_m_s2,bias_mag_x_uT,bias_mag_y_uT,"
      "bias_mag_z_uT,flags");
  const Result l = run("run -q --legacy-columns " + q(simSi()));
  ASSERT_EQ(l.rc, 0);
  EXPECT_EQ(
      lines(l.out)[0],
      "t,qw,qx,qy,qz,roll_deg,pitch_deg,yaw_deg,wx,wy,wz,lax,lay,laz,fx,fy,fz,bgx,bgy,bgz,bax,bay,baz,bmx,"
      "bmy,bmz,flags");
  // same numbers under either name
  EXPECT_EQ(r.out.substr(r.out.find('\n')), l.out.substr(l.out.find('\n')));
  const auto j = nlohmann::json::parse(lines(run("run -q --format jsonl " + q(simSi())).out)[10]);
  EXPECT_TRUE(j.contains("field_x_uT"));
}

TEST(NewUserOutput, SummaryEndsWithFinalOrientationAndBiases) {
  const Result r = run("run " + q(simSi()) + " -o " + q(tmpDir() / "sum.csv"));
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto ls = lines(r.err);
  ASSERT_GE(ls.size(), 3u);
  EXPECT_EQ(ls[ls.size() - 2].rfind("  final orientation (sensor-to-ENU): q = [", 0), 0u) << r.err;
  EXPECT_NE(ls[ls.size() - 2].find("roll "), std::string::npos);
  EXPECT_EQ(ls.back().rfind("  final biases (sensor frame): gyroscope [", 0), 0u) << r.err;
  EXPECT_NE(ls.back().find("°/s, accelerometer ["), std::string::npos);
  EXPECT_NE(ls.back().find("µT"), std::string::npos);
  EXPECT_NE(r.err.find("(magnetometer update skipped: field norm or dip off the reference)"),
            std::string::npos);
  // the printed final quaternion is the last output row's
  const auto out = lines(slurp(tmpDir() / "sum.csv"));
  const auto last = split(out.back());
  char want[64];
  std::snprintf(want, sizeof want, "q = [%.4f ", std::stod(last[1]));
  EXPECT_NE(ls[ls.size() - 2].find(want), std::string::npos) << want << " in " << ls[ls.size() - 2];
  // the gyroscope bias in °/s matches the last row's bias_gyr_x_rad_s
  std::snprintf(want, sizeof want, "gyroscope [%.3f ",
                std::stod(last[col(out[0], "bias_gyr_x_rad_s")]) * 180 / std::numbers::pi);
  EXPECT_NE(ls.back().find(want), std::string::npos) << want << " in " << ls.back();
  // madgwick has no bias estimate
  const Result m = run("run --filter madgwick " + q(simSi()) + " -o " + q(tmpDir() / "sum_m.csv"));
  EXPECT_NE(m.err.find("final biases: none estimated by this filter"), std::string::npos) << m.err;
}

TEST(NewUserOutput, RunHelpListsColumnsWithUnitsAndFlagBits) {
  const Result r = run("run --help");
  ASSERT_EQ(r.rc, 0);
  for (const std::string s :
       {"field_{x,y,z}_uT", "[rad/s]", "[m/s^2]", "4 mag disturbed", "16 rejected", "2048 acc inflated",
        "--legacy-columns", "--no-header", "--strict", "mdps", "mg"})
    EXPECT_NE(r.out.find(s), std::string::npos) << s;
}

TEST(NewUserDocs, CliDocHasASectionForEverySubcommand) {
  const std::string doc = slurp(fs::path(kSrc) / "docs/cli.md");
  const Result h = run("--help");
  ASSERT_EQ(h.rc, 0);
  std::size_t n = 0;
  for (const std::string name :
       {"run", "simulate", "params", "calibrate", "eval", "analyze", "report", "sensitivity"}) {
    EXPECT_NE(h.out.find("  " + name), std::string::npos) << name;
    EXPECT_NE(doc.find("`orient " + name), std::string::npos) << name;
    EXPECT_NE(doc.find("\n### `orient " + name) == std::string::npos ? doc.find("\n## `orient " + name)
                                                                     : doc.find("\n### `orient " + name),
              std::string::npos)
        << "no section for " << name;
    ++n;
  }
  EXPECT_EQ(n, 8u);
  const std::string readme = slurp(fs::path(kSrc) / "README.md");
  EXPECT_NE(readme.find("orient eval"), std::string::npos);
  EXPECT_NE(readme.find("data/broad_excerpt_ref.csv"), std::string::npos);
}

// The README's set-up commands print the table the README shows (and docs/cli.md, data/README.md
// quote): the figures of the shipped excerpt under the current filter.
TEST(NewUserDocs, ReadmeExcerptFiguresAreTheFiltersOwn) {
  const fs::path est = tmpDir() / "broad_excerpt_est.csv";
  const Result r = run("run " + q(fs::path(kSrc) / "data/broad_excerpt.csv") + " -o " + q(est));
  ASSERT_EQ(r.rc, 0) << r.err;
  const Result e = run("eval " + q(est) + " " + q(fs::path(kSrc) / "data/broad_excerpt_ref.csv"));
  ASSERT_EQ(e.rc, 0) << e.err;
  std::string table_line;
  for (const std::string& l : lines(e.out))
    if (l.rfind("RMSE [deg]", 0) == 0) table_line = l;
  ASSERT_FALSE(table_line.empty()) << e.out;
  for (const char* doc : {"README.md", "docs/cli.md"}) {
    EXPECT_NE(slurp(fs::path(kSrc) / doc).find(table_line), std::string::npos)
        << doc << " does not show the line the commands print: " << table_line;
  }
}

// ---- the library side: CsvImuReader and InputPlausibility
// ---------------------------------------------------

std::vector<orient::ImuSample> readAll(const std::string& text, const orient::CsvReadOptions& o,
                                       orient::CsvImuReader** keep = nullptr) {
  static std::istringstream in;
  static std::unique_ptr<orient::CsvImuReader> r;
  in = std::istringstream(text);
  r = std::make_unique<orient::CsvImuReader>(in, "x.csv", o);
  std::vector<orient::ImuSample> v;
  orient::ImuSample s;
  while (r->next(s)) v.push_back(s);
  if (keep != nullptr) *keep = r.get();
  return v;
}

TEST(NewUserReader, NoHeaderReadsTheFirstLineAsData) {
  orient::CsvReadOptions o;
  o.no_header = true;
  o.columns = orient::positionalColumnMap();
  const auto v = readAll("# comment\n0,1,2,3,4,5,6\n0.01,1,2,3,4,5,6\n", o);
  ASSERT_EQ(v.size(), 2u);
  EXPECT_EQ(v[0].gyr_body(2), 3.0);
  EXPECT_EQ(v[0].acc_body(0), 4.0);
  EXPECT_FALSE(v[0].has_mag);
  EXPECT_EQ(v[1].t, 0.01);
  o.rate_hz = 100;
  o.columns = orient::positionalColumnMap(false);
  const auto w = readAll("1;2;3;4;5;6;7;8;9\n", o);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_TRUE(w[0].has_mag);
  EXPECT_EQ(w[0].mag_body(2), 9.0);
}

TEST(NewUserReader, SkipPolicyKeepsLineNumbersAndReasons) {
  orient::CsvReadOptions o;
  o.on_bad_line = orient::BadLinePolicy::Skip;
  orient::CsvImuReader* r = nullptr;
  const auto v = readAll(
      "t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\nnoise\n0.01,0,0,x,0,0,9.8\n0.02,0,0,0,0,0,9.8\n0.03,0", o, &r);
  EXPECT_EQ(v.size(), 2u);
  ASSERT_EQ(r->badLineCount(), 3u);
  EXPECT_EQ(r->badLines()[0].line, 3u);
  EXPECT_EQ(r->badLines()[1].line, 4u);
  EXPECT_EQ(r->badLines()[1].reason, "column 4 (gz): expected a number, found \"x\"");
  EXPECT_EQ(r->badLines()[2].line, 6u);
  o.on_bad_line = orient::BadLinePolicy::Fail;
  EXPECT_THROW(readAll("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\nnoise\n", o), orient::DataError);
}

TEST(NewUserReader, UnitFactors) {
  EXPECT_EQ(orient::toSiFactor(orient::parseAccUnit("mg")), 9.80665e-3);
  EXPECT_EQ(orient::toSiFactor(orient::parseAccUnit("m/s^2")), 1.0);
  EXPECT_DOUBLE_EQ(orient::toSiFactor(orient::parseGyrUnit("mdps")), std::numbers::pi / 180e3);
  EXPECT_EQ(orient::parseGyrUnit("dps"), orient::GyrUnit::DegPerSec);
  EXPECT_EQ(orient::toSiFactor(orient::parseMagUnit("G")), 100.0);
  EXPECT_EQ(orient::toSiFactor(orient::parseMagUnit("mG")), 0.1);
  EXPECT_THROW((void)orient::parseMagUnit("T"), orient::UsageError);
}

TEST(NewUserReader, PlausibilityFindsNothingOnPlausibleData) {
  orient::CsvReadOptions o;
  orient::InputPlausibility p(o);
  for (int i = 0; i < 2000 && !p.ready(); ++i) {
    orient::ImuSample s;
    s.t = i * 0.01;
    s.gyr_body = orient::Vec3<double>(0.01, -0.005, 0.002 * std::sin(i));
    s.acc_body = orient::Vec3<double>(0.05 * std::sin(0.3 * i), 0.02, 9.81);
    s.mag_body = orient::Vec3<double>(20, 0, -40);
    s.has_mag = true;
    p.add(s);
  }
  EXPECT_TRUE(p.ready());
  EXPECT_TRUE(p.findings().empty());
  // the same in nT, mislabelled µT
  orient::InputPlausibility m(o);
  for (int i = 0; i < 300; ++i) {
    orient::ImuSample s;
    s.t = i * 0.01;
    s.acc_body = orient::Vec3<double>(0, 0, 9.81);
    s.mag_body = orient::Vec3<double>(20000, 0, -40000);
    s.has_mag = true;
    m.add(s);
  }
  const auto f = m.findings();
  ASSERT_EQ(f.size(), 1u);
  EXPECT_EQ(f[0].check, "mag-unit");
  EXPECT_NE(f[0].message.find("--mag-unit nT?"), std::string::npos) << f[0].message;
}

}  // namespace
