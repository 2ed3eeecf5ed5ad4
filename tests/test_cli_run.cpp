// Tests of `orient run`'s output and input handling: --output-columns, --precision, time written back
// from ms, HDF5 output (read back with the HDF5 C API), FIFO and <(...) inputs read once, a live run
// to a named file interrupted by SIGINT, several inputs with -j and their output names.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <hdf5.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "orient/io.hpp"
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
  static const orient::test::TempDir d("orient_test_cli_run");
  return d.path();
}

std::string slurp(const fs::path& p) { return orient::test::readFile(p); }
using orient::test::writeFile;

std::string q(const fs::path& p) { return "'" + p.string() + "'"; }

/// Run `orient ARGS` through bash (for <(...)).
Result run(const std::string& args) {
  const std::string inner = "'" + kCli + "' " + args;
  std::string esc;
  for (char c : inner) esc += c == '\'' ? std::string("'\\''") : std::string(1, c);
  orient::test::ProcessResult r = orient::test::runShell("bash -c '" + esc + "'", tmpDir());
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

void expectContains(const std::string& hay, const std::string& needle) {
  EXPECT_NE(hay.find(needle), std::string::npos) << "expected '" << needle << "' in:\n" << hay;
}

/// A simulated 9D recording (10 s at 100 Hz), made once.
const fs::path& sim9() {
  static const fs::path p = [] {
    fs::path f = tmpDir() / "sim9.csv";
    const Result r = run("simulate --scenario brisk --duration 10 --seed 5 -o " + q(f));
    EXPECT_EQ(r.rc, 0) << r.err;
    return f;
  }();
  return p;
}

/// The full default output of sim9 (exact values), made once.
const std::string& sim9Full() {
  static const std::string s = [] {
    const Result r = run("run " + q(sim9()) + " -q");
    EXPECT_EQ(r.rc, 0) << r.err;
    return r.out;
  }();
  return s;
}

std::size_t columnOf(const std::string& header, const std::string& name) {
  const auto h = split(header);
  for (std::size_t i = 0; i < h.size(); ++i)
    if (h[i] == name) return i;
  ADD_FAILURE() << "no column " << name << " in " << header;
  return 0;
}

// ---- HDF5 reading (C API) -----------------------------------------------------------------------

struct H5Data {
  std::vector<hsize_t> dims;
  std::vector<double> values;
  std::string unit, columns;
  bool is_uint32 = false;
};

std::string readStringAttr(hid_t obj, const char* name) {
  if (H5Aexists(obj, name) <= 0) return "<absent>";
  const hid_t a = H5Aopen(obj, name, H5P_DEFAULT);
  const hid_t t = H5Aget_type(a);
  std::string s;
  if (H5Tis_variable_str(t) > 0) {
    char* p = nullptr;
    const hid_t mt = H5Tcopy(H5T_C_S1);
    H5Tset_size(mt, H5T_VARIABLE);
    H5Tset_cset(mt, H5T_CSET_UTF8);
    if (H5Aread(a, mt, &p) >= 0 && p != nullptr) {
      s = p;
      H5free_memory(p);
    }
    H5Tclose(mt);
  }
  H5Tclose(t);
  H5Aclose(a);
  return s;
}

H5Data readDataset(const fs::path& file, const char* name) {
  H5Data d;
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  EXPECT_GE(f, 0) << file;
  if (f < 0) return d;
  const hid_t ds = H5Dopen2(f, name, H5P_DEFAULT);
  EXPECT_GE(ds, 0) << "dataset " << name;
  if (ds >= 0) {
    const hid_t sp = H5Dget_space(ds);
    const int rank = H5Sget_simple_extent_ndims(sp);
    d.dims.resize(static_cast<std::size_t>(rank));
    H5Sget_simple_extent_dims(sp, d.dims.data(), nullptr);
    hsize_t n = 1;
    for (auto x : d.dims) n *= x;
    const hid_t t = H5Dget_type(ds);
    d.is_uint32 = H5Tget_class(t) == H5T_INTEGER && H5Tget_size(t) == 4 && H5Tget_sign(t) == H5T_SGN_NONE;
    d.values.resize(n);
    H5Dread(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, d.values.data());
    d.unit = readStringAttr(ds, "unit");
    d.columns = readStringAttr(ds, "columns");
    H5Tclose(t);
    H5Sclose(sp);
    H5Dclose(ds);
  }
  H5Fclose(f);
  return d;
}

}  // namespace

// ---- columns and precision ------------------------------------------------------------------------

TEST(RowWriterDigits, SignificantDigitsAreExactlyThoseOfToCharsGeneral) {
  // the writer's fast path (scaling + integer print) must give to_chars' (printf %.Ng) text
  std::mt19937_64 g(11);
  std::uniform_real_distribution<double> decade(-25, 25), u(-1, 1);
  std::ostringstream out;
  orient::WriteOptions w;
  w.write_header = false;
  std::string want;
  for (int n = 1; n <= 17; ++n) {
    w.significant_digits = {n};
    orient::CsvEstimateWriter csv(out, {"x"}, w);
    for (int i = 0; i < 20000; ++i) {
      double x = u(g) * std::pow(10.0, decade(g));
      if (i % 5 == 0) x = std::round(x * 1e4) / 1e4;                         // short decimals
      if (i % 7 == 0) x = (i % 2 ? 0.5 : 9.5) * std::pow(10.0, i % 13 - 6);  // ties and round-ups
      if (i % 101 == 0) x = i % 2 ? 0.0 : -0.0;
      csv.writeRow(std::vector<double>{x});
      char b[64];
      const auto r = std::to_chars(b, b + sizeof b, x, std::chars_format::general, n);
      want.append(b, r.ptr).append("\n");
    }
  }
  EXPECT_EQ(out.str(), want);
}

TEST(CliRunColumns, SelectionWritesThoseColumnsWithTheSameValues) {
  const auto full = lines(sim9Full());
  const Result r = run("run " + q(sim9()) + " -q --output-columns t,quat,bias_gyr,yaw_deg,flags");
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto sel = lines(r.out);
  ASSERT_EQ(sel.size(), full.size());
  EXPECT_EQ(sel[0], "t,qw,qx,qy,qz,bias_gyr_x_rad_s,bias_gyr_y_rad_s,bias_gyr_z_rad_s,yaw_deg,flags");
  for (std::size_t i = 1; i < full.size(); i += 97) {
    const auto a = split(full[i]);
    const auto b = split(sel[i]);
    ASSERT_EQ(b.size(), 10u);
    const std::vector<std::string> names = {
        "t",       "qw",   "qx", "qy", "qz", "bias_gyr_x_rad_s", "bias_gyr_y_rad_s", "bias_gyr_z_rad_s",
        "yaw_deg", "flags"};
    for (std::size_t k = 0; k < names.size(); ++k)
      EXPECT_EQ(b[k], a[columnOf(full[0], names[k])]) << names[k];
  }
}

TEST(CliRunColumns, UnknownOrRepeatedNameIsAUsageError) {
  Result r = run("run " + q(sim9()) + " --output-columns quat,speed");
  EXPECT_EQ(r.rc, 2);
  expectContains(r.err, "unknown name 'speed'");
  expectContains(r.err, "bias_gyr");
  r = run("run " + q(sim9()) + " --output-columns quat,qw");
  EXPECT_EQ(r.rc, 2);
  expectContains(r.err, "repeats column 'qw'");
}

TEST(CliRunPrecision, SignificantDigitsCloseToExactAndSmaller) {
  const auto full = lines(sim9Full());
  const Result r = run("run " + q(sim9()) + " -q --precision 6");
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto p6 = lines(r.out);
  ASSERT_EQ(p6.size(), full.size());
  EXPECT_LT(r.out.size(), sim9Full().size() * 3 / 4);
  const std::size_t flags_col = columnOf(full[0], "flags");
  for (std::size_t i = 1; i < full.size(); i += 53) {
    const auto a = split(full[i]);
    const auto b = split(p6[i]);
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t k = 1; k < a.size(); ++k) {
      if (a[k] == "nan") {
        EXPECT_EQ(b[k], "nan");
        continue;
      }
      const double x = std::strtod(a[k].c_str(), nullptr), y = std::strtod(b[k].c_str(), nullptr);
      EXPECT_LE(std::fabs(x - y), 5e-6 * std::fabs(x) + 1e-300)
          << "column " << k << ": " << a[k] << " vs " << b[k];
      std::size_t digits = 0;  // significant digits: those after the leading zeros
      bool leading = true;
      for (char c : b[k].substr(0, b[k].find('e'))) {
        if (c < '0' || c > '9') continue;
        if (c != '0') leading = false;
        digits += leading ? 0 : 1;
      }
      EXPECT_LE(digits, 6u) << b[k];
    }
    EXPECT_EQ(b[flags_col], a[flags_col]);
    // t keeps 15 significant digits: 4.77 where the exact double 0.01 * 477 reads 4.7700000000000005
    EXPECT_NEAR(std::strtod(b[0].c_str(), nullptr), std::strtod(a[0].c_str(), nullptr), 1e-13);
    EXPECT_LE(b[0].size(), 5u) << b[0];
  }
  EXPECT_EQ(run("run " + q(sim9()) + " --precision 0").rc, 2);
  EXPECT_EQ(run("run " + q(sim9()) + " --precision lots").rc, 2);
}

TEST(CliRunTime, MillisecondTimeStampsWrittenBackWithoutConversionNoise) {
  std::ostringstream in;
  in.precision(10);
  in << "t,gx,gy,gz,ax,ay,az\n";
  for (int i = 0; i < 400; ++i) in << 123000 + 3 * i + (i % 3 == 0 ? 0.5 : 0.0) << ",0,0,0,0,0,9.81\n";
  const fs::path f = tmpDir() / "ms.csv";
  writeFile(f, in.str());
  const Result r = run("run " + q(f) + " -q --time-unit ms --output-columns t");
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto l = lines(r.out);
  ASSERT_EQ(l.size(), 401u);
  for (int i = 0; i < 400; ++i) {
    const double got = std::strtod(l[static_cast<std::size_t>(i) + 1].c_str(), nullptr);
    EXPECT_LE(l[static_cast<std::size_t>(i) + 1].size(), 9u) << l[static_cast<std::size_t>(i) + 1];
    EXPECT_NEAR(got, (123000 + 3 * i + (i % 3 == 0 ? 0.5 : 0.0)) / 1000.0, 1e-12);
  }
  EXPECT_EQ(l[1], "123.0005");
  EXPECT_EQ(l[2], "123.003");
  EXPECT_EQ(l[3], "123.006");
  EXPECT_EQ(l[4], "123.0095");
}

TEST(CliRunTime, EpochTimeStampsInTheSummaryAreNotRounded) {
  std::ostringstream in;
  in << "t,gx,gy,gz,ax,ay,az\n";
  in.precision(17);
  for (int i = 0; i < 300; ++i) in << 1700000000.0 + 0.01 * i << ",0,0,0,0,0,9.81\n";
  const fs::path f = tmpDir() / "epoch.csv";
  writeFile(f, in.str());
  const Result r = run("run " + q(f) + " -o /dev/null");
  ASSERT_EQ(r.rc, 0) << r.err;
  expectContains(r.err, "time: 1700000000.000 s to 1700000002.990 s");
  EXPECT_EQ(r.err.find("e+09"), std::string::npos) << r.err;
}

// ---- HDF5 output -----------------------------------------------------------------------------------

TEST(CliRunHdf5, OneDatasetPerQuantityWithUnitsAndTheCsvValues) {
  const fs::path h5 = tmpDir() / "est.h5";
  const Result r = run("run " + q(sim9()) + " -q -o " + q(h5));
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto full = lines(sim9Full());
  const std::size_t n = full.size() - 1;
  struct Want {
    const char* name;
    std::size_t width;
    const char* unit;
    const char* first_column;
  };
  const Want wants[] = {{"t", 1, "s", "t"},
                        {"quat", 4, "1", "qw"},
                        {"euler_deg", 3, "deg", "roll_deg"},
                        {"rate", 3, "rad/s", "rate_x_rad_s"},
                        {"lin_acc", 3, "m/s^2", "lin_acc_x_m_s2"},
                        {"bias_gyr", 3, "rad/s", "bias_gyr_x_rad_s"},
                        {"bias_acc", 3, "m/s^2", "bias_acc_x_m_s2"},
                        {"bias_mag", 3, "uT", "bias_mag_x_uT"},
                        {"flags", 1, "1", "flags"}};
  for (const auto& w : wants) {
    const H5Data d = readDataset(h5, w.name);
    ASSERT_EQ(d.dims.size(), w.width == 1 ? 1u : 2u) << w.name;
    EXPECT_EQ(d.dims[0], n) << w.name;
    if (w.width > 1) {
      EXPECT_EQ(d.dims[1], w.width) << w.name;
    }
    EXPECT_EQ(d.unit, w.unit) << w.name;
    EXPECT_EQ(d.columns.substr(0, std::strlen(w.first_column)), w.first_column) << w.name;
    EXPECT_EQ(d.is_uint32, std::string(w.name) == "flags") << w.name;
    const std::size_t c0 = columnOf(full[0], w.first_column);
    for (std::size_t i = 0; i < n; i += 41) {
      const auto row = split(full[i + 1]);
      for (std::size_t k = 0; k < w.width; ++k) {
        const double csv = std::strtod(row[c0 + k].c_str(), nullptr);
        const double h = d.values[i * w.width + k];
        if (std::isnan(csv)) {
          EXPECT_TRUE(std::isnan(h));
        } else {
          EXPECT_EQ(h, csv) << w.name << " row " << i;  // the exact CSV reads back as the same double
        }
      }
    }
  }
}

TEST(CliRunHdf5, SelectedColumnsAndBroadInput) {
  const fs::path h5 = tmpDir() / "tiny_est.hdf5";
  const Result r =
      run("run " + q(kFix + "tiny_broad.hdf5") + " -q --output-columns quat,yaw_deg -o " + q(h5));
  ASSERT_EQ(r.rc, 0) << r.err;
  const H5Data quat = readDataset(h5, "quat");
  const H5Data yaw = readDataset(h5, "yaw_deg");
  ASSERT_EQ(quat.dims.size(), 2u);
  ASSERT_EQ(yaw.dims.size(), 1u);
  EXPECT_EQ(quat.dims[0], yaw.dims[0]);
  EXPECT_GT(quat.dims[0], 0u);
  EXPECT_EQ(yaw.unit, "deg");
  for (std::size_t i = 0; i < quat.dims[0]; ++i) {
    const double* qq = &quat.values[4 * i];
    EXPECT_NEAR(qq[0] * qq[0] + qq[1] * qq[1] + qq[2] * qq[2] + qq[3] * qq[3], 1.0, 1e-9);
  }
  // stdout cannot take HDF5
  const Result s = run("run " + q(sim9()) + " --format hdf5");
  EXPECT_EQ(s.rc, 2);
  expectContains(s.err, "HDF5 output needs a file name");
}

// ---- inputs that are not regular files ----------------------------------------------------------------

// HDF5 input is streamed block by block: a file whose imu_gyr is corrupt after the first blocks (one
// gzip chunk overwritten) ends the run with the data error (exit 3) naming the file and the dataset,
// and leaves no output behind (neither the named file nor its temporary), for CSV and HDF5 output.
TEST(CliRunHdf5, CorruptDataMidStreamFailsNamingTheFileAndWritesNothing) {
  if (std::system("/usr/bin/python3 -c 'import h5py' >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "/usr/bin/python3 with h5py not available";
  const fs::path dir = tmpDir() / "corrupt_mid";
  fs::create_directories(dir);
  const fs::path in = dir / "mid.hdf5";
  const std::string py =
      "/usr/bin/python3 -c 'import h5py, numpy as np\n"
      "n = 30000; t = np.arange(n) / 100.0; path = \"" +
      in.string() +
      "\"\n"
      "f = h5py.File(path, \"w\")\n"
      "kw = dict(chunks=(1000, 3), compression=\"gzip\")\n"
      "f.create_dataset(\"imu_gyr\", data=np.c_[0.1 * np.sin(t), 0.05 * np.cos(t), 0 * t], **kw)\n"
      "f.create_dataset(\"imu_acc\", data=np.c_[0 * t, 0 * t, 9.81 + 0 * t], **kw)\n"
      "f.create_dataset(\"imu_mag\", data=np.c_[20 + 0 * t, 0 * t, -40 + 0 * t], **kw)\n"
      "f.attrs[\"sampling_rate\"] = 100.0\n"
      "info = f[\"imu_gyr\"].id.get_chunk_info(20); f.close()\n"
      "with open(path, \"r+b\") as g:\n"
      "  g.seek(info.byte_offset); g.write(bytes(range(256)) * (info.size // 256 + 1))\n"
      "'";
  ASSERT_EQ(std::system(py.c_str()), 0);
  for (const char* name : {"out.csv", "out.h5"}) {
    const fs::path out = dir / name;
    const Result r = run("run " + q(in) + " -q -o " + q(out));
    EXPECT_EQ(r.rc, 3) << r.err;
    expectContains(r.err, "mid.hdf5");
    expectContains(r.err, "imu_gyr");
    EXPECT_FALSE(fs::exists(out)) << name;
  }
  std::size_t left = 0;
  for (const auto& e : fs::directory_iterator(dir)) left += e.path().filename() != "mid.hdf5" ? 1 : 0;
  EXPECT_EQ(left, 0u) << "a temporary output was left behind";
}

TEST(CliRunInput, ProcessSubstitutionAndFifoAreReadOnce) {
  Result r = run("run <(cat " + q(sim9()) + ") -q");
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_EQ(r.out, sim9Full());
  const fs::path fifo = tmpDir() / "in.fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  ASSERT_EQ(std::system(("(cat " + q(sim9()) + " > " + q(fifo) + ") &").c_str()), 0);  // blocks until read
  r = run("run " + q(fifo) + " -q");
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_EQ(r.out, sim9Full());
}

TEST(CliRunInput, StdinCutAnywhereGivesTheOutputOfTheFile) {
  // CRLF line ends, a comment and a blank line; the pipe delivers pieces cut inside the header,
  // inside numbers, between '\r' and '\n' and across the reader's read size, one after another
  std::string text = "# written by a test\r\n";
  int n = 0;
  for (const std::string& l : lines(slurp(sim9()))) {
    text += l + "\r\n";
    if (++n == 10) text += "\r\n";
  }
  const fs::path f = tmpDir() / "crlf.csv";
  writeFile(f, text);
  const Result file = run("run " + q(f) + " -q");
  ASSERT_EQ(file.rc, 0) << file.err;
  ASSERT_GT(lines(file.out).size(), 900u);
  std::vector<std::size_t> cuts{1, 7, 30, text.find('\r', 40) + 1, 4096, 4103, 65536 + 3, 65536 + 4099};
  for (std::size_t c = 70000; c < text.size(); c += 9973) cuts.push_back(c);
  cuts.push_back(text.size());
  std::string feeder = "{ ";
  std::size_t from = 0;
  for (std::size_t k = 0; k < cuts.size(); ++k) {
    const fs::path piece = tmpDir() / ("piece" + std::to_string(k));
    writeFile(piece, text.substr(from, cuts[k] - from));
    from = cuts[k];
    feeder += "cat " + q(piece) + "; sleep 0.02; ";
  }
  feeder += "}";
  const Result piped = run("run - -q < <(" + feeder + ")");
  ASSERT_EQ(piped.rc, 0) << piped.err;
  EXPECT_EQ(piped.out, file.out);
}

// ---- live output to a named file, interrupted -----------------------------------------------------------

TEST(CliRunLive, NamedFileGrowsAsRowsArriveAndSigintKeepsThemWithTheSummary) {
  const auto in = lines(slurp(sim9()));
  ASSERT_GT(in.size(), 200u);
  const fs::path out = tmpDir() / "live.csv";
  const fs::path err = tmpDir() / "live_err.txt";
  int p[2];
  ASSERT_EQ(::pipe(p), 0);
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::dup2(p[0], STDIN_FILENO);
    ::close(p[0]);
    ::close(p[1]);
    const int fd = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, STDERR_FILENO);
    ::execl(kCli.c_str(), kCli.c_str(), "run", "-", "-o", out.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  ::close(p[0]);
  std::string chunk;
  for (std::size_t i = 0; i <= 150; ++i) chunk += in[i] + "\n";  // header + 150 samples
  ASSERT_EQ(::write(p[1], chunk.data(), chunk.size()), static_cast<ssize_t>(chunk.size()));
  // the rows appear in the named file while the input stays open
  std::size_t rows = 0;
  for (int k = 0; k < 200 && rows < 151; ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    rows = lines(slurp(out)).size();
  }
  EXPECT_EQ(rows, 151u) << "the named output did not grow while the input was open";
  ::kill(pid, SIGINT);
  int st = 0;
  ::waitpid(pid, &st, 0);
  ::close(p[1]);
  ASSERT_TRUE(WIFEXITED(st));
  EXPECT_EQ(WEXITSTATUS(st), 128 + SIGINT);
  const auto got = lines(slurp(out));
  EXPECT_EQ(got.size(), 151u);
  const std::string e = slurp(err);
  expectContains(e, "interrupted by signal");
  expectContains(e, "samples read: 150, rows written: 150");
  // the rows are those of the whole run
  const auto full = lines(sim9Full());
  for (std::size_t i = 0; i < got.size(); ++i) EXPECT_EQ(got[i], full[i]) << "row " << i;
}

// ---- several inputs ------------------------------------------------------------------------------------

TEST(CliRunMany, FoldersAndFilesWithJobsOneOutputEachAndOneTable) {
  const fs::path dir = tmpDir() / "many_in";
  fs::create_directories(dir);
  fs::copy_file(sim9(), dir / "a.csv", fs::copy_options::overwrite_existing);
  fs::copy_file(sim9(), dir / "b.csv", fs::copy_options::overwrite_existing);
  writeFile(dir / "notes.md", "not a recording\n");
  const fs::path out = tmpDir() / "many_out";
  const Result r = run("run " + q(dir) + " " + q(kFix + "tiny_broad.hdf5") + " -j 2 -o " + q(out));
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_EQ(slurp(out / "a.est.csv"), sim9Full());
  EXPECT_EQ(slurp(out / "b.est.csv"), sim9Full());
  EXPECT_TRUE(fs::exists(out / "tiny_broad.est.csv"));
  EXPECT_FALSE(fs::exists(out / "notes.est.csv"));
  expectContains(r.err, "3 inputs, 2 jobs");
  expectContains(r.err, "a.csv");
  expectContains(r.err, "tiny_broad.hdf5");
  expectContains(r.err, "0 of 3 inputs failed");
  // HDF5 for all of them
  const Result h = run("run " + q(dir) + " -q --format hdf5 -o " + q(out));
  ASSERT_EQ(h.rc, 0) << h.err;
  EXPECT_EQ(readDataset(out / "a.est.h5", "quat").dims.size(), 2u);
}

TEST(CliRunMany, ABadInputFailsAloneAndNameClashesAreRefused) {
  const fs::path out = tmpDir() / "bad_out";
  const Result r = run("run " + q(sim9()) + " " + q(kFix + "not_number.csv") + " -o " + q(out));
  EXPECT_EQ(r.rc, 3) << r.err;
  EXPECT_TRUE(fs::exists(out / "sim9.est.csv"));
  EXPECT_FALSE(fs::exists(out / "not_number.est.csv"));
  // (the input column is as wide as the longest input name)
  EXPECT_TRUE(std::regex_search(r.err, std::regex("not_number\\.csv +error \\(exit 3\\)"))) << r.err;
  expectContains(r.err, "1 of 2 inputs failed");
  const fs::path other = tmpDir() / "other";
  fs::create_directories(other);
  fs::copy_file(sim9(), other / "sim9.csv", fs::copy_options::overwrite_existing);
  const Result c = run("run " + q(sim9()) + " " + q(other / "sim9.csv") + " -o " + q(out));
  EXPECT_EQ(c.rc, 2);
  expectContains(c.err, "would both be written to");
  const Result f = run("run " + q(sim9()) + " " + q(sim9()) + " -o " + q(out / "sim9.est.csv"));
  EXPECT_EQ(f.rc, 2);
  expectContains(f.err, "-o names a folder");
}

TEST(CliRunSmooth, SmoothedRowsBeatFilteredAgainstTheTruthWithTheSameLayoutAndFlags) {
  const fs::path imu = tmpDir() / "smooth_sim.csv", truth = tmpDir() / "smooth_truth.csv";
  const Result s =
      run("simulate --scenario brisk --duration 40 --seed 3 -o " + q(imu) + " --truth " + q(truth));
  ASSERT_EQ(s.rc, 0) << s.err;
  const fs::path f = tmpDir() / "smooth_f.csv", m = tmpDir() / "smooth_s.csv";
  ASSERT_EQ(run("run " + q(imu) + " -q -o " + q(f)).rc, 0);
  const Result rs = run("run " + q(imu) + " -q --smooth -o " + q(m));
  ASSERT_EQ(rs.rc, 0) << rs.err;
  const auto a = lines(slurp(f)), b = lines(slurp(m));
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a[0], b[0]);
  const std::size_t flags = columnOf(a[0], "flags");
  for (std::size_t i = 1; i < a.size(); i += 53) EXPECT_EQ(split(a[i])[flags], split(b[i])[flags]);
  // total RMSE from `orient eval`: the smoothed rows are closer to the truth
  const auto rmse = [&](const fs::path& est) {
    const Result e = run("eval " + q(est) + " " + q(truth) + " --csv -");
    EXPECT_EQ(e.rc, 0) << e.err;
    return std::stod(split(lines(e.out).at(1)).at(2));
  };
  const double rf = rmse(f), rsm = rmse(m);
  std::printf("brisk 40 s: total RMSE filtered %.3f deg, smoothed %.3f deg\n", rf, rsm);
  EXPECT_LT(rsm, 0.8 * rf);
}

TEST(CliRunSmooth, OtherFiltersAreAUsageError) {
  for (const char* filt : {"madgwick", "mahony"}) {
    const Result r = run("run " + q(sim9()) + " -q --smooth --filter " + filt + " -o -");
    EXPECT_EQ(r.rc, 2) << filt;
    expectContains(r.err, "--smooth needs --filter ekf21");
  }
  const Result r = run("run " + q(sim9()) + " -q --smooth --set model=paper21 -o -");
  EXPECT_EQ(r.rc, 2);
  expectContains(r.err, "--smooth needs --filter ekf21");
}

TEST(CliEvalSmooth, DatasetModeScoresTheSmoother) {
  const fs::path broad = fs::path(ORIENT_SHARED_DIR) / "data" / "broad";
  if (!fs::exists(broad / "trials.json")) GTEST_SKIP() << "BROAD data not found under " << broad;
  const Result f = run("eval --dataset " + q(broad) + " --trials 05_ --csv -");
  const Result s = run("eval --dataset " + q(broad) + " --trials 05_ --smooth --csv -");
  ASSERT_EQ(f.rc, 0) << f.err;
  ASSERT_EQ(s.rc, 0) << s.err;
  const auto last = [](const std::string& out) { return std::stod(split(lines(out).back()).at(2)); };
  std::printf("BROAD 05: total RMSE filtered %.3f deg, smoothed %.3f deg\n", last(f.out), last(s.out));
  EXPECT_LT(last(s.out), last(f.out));
  const Result bad = run("eval --dataset " + q(broad) + " --trials 05_ --smooth --filter madgwick");
  EXPECT_EQ(bad.rc, 2);
  expectContains(bad.err, "--smooth needs --filter ekf21");
}

TEST(CliRunSmooth, CheckpointedAboveTheSampleLimitWritesTheSameRows) {
  // above --smooth-max-samples the checkpointed scheme runs: the same bytes out
  const Result full = run("run " + q(sim9()) + " -q --smooth -o -");
  const Result cp = run("run " + q(sim9()) + " -q --smooth --smooth-max-samples 100 -o -");
  ASSERT_EQ(full.rc, 0) << full.err;
  ASSERT_EQ(cp.rc, 0) << cp.err;
  EXPECT_GT(lines(full.out).size(), 300u);
  EXPECT_EQ(cp.out, full.out);
  const Result plain = run("run " + q(sim9()) + " -q -o -");
  EXPECT_NE(plain.out, full.out);
}

TEST(CliRunSmooth, CheckpointedWithSkippedRowsAndEvery) {
  // rows the filter never sees (a repeated time stamp, a NaN) and --every 3 map rows to samples
  // unevenly: the rows still take the smoothed estimates of their own samples
  std::vector<std::string> rows = lines(slurp(sim9()));
  ASSERT_GT(rows.size(), 600u);
  rows.insert(rows.begin() + 400, rows[399]);  // row 399 repeats t: skipped, not filtered, written
  rows[250] = "2.49,nan,0,0,0,0,9.8,20,0,-40";
  const fs::path f = tmpDir() / "smooth_skips.csv";
  std::string text;
  for (const auto& r : rows) text += r + "\n";
  writeFile(f, text);
  const Result full = run("run " + q(f) + " -q --smooth --every 3 -o -");
  const Result cp = run("run " + q(f) + " -q --smooth --every 3 --smooth-max-samples 37 -o -");
  ASSERT_EQ(full.rc, 0) << full.err;
  ASSERT_EQ(cp.rc, 0) << cp.err;
  EXPECT_GT(lines(full.out).size(), 300u);
  EXPECT_EQ(cp.out, full.out);
}
