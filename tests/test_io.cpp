// Tests of the I/O layer: CSV reader (units, delimiters, mapping, errors), BROAD reader, writers.
#include <gtest/gtest.h>
#include <unistd.h>

#include <bit>
#include <charconv>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <numbers>
#include <random>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include "orient/io.hpp"
#include "support.hpp"

namespace fs = std::filesystem;
using namespace orient;

namespace {

const std::string kHeader9 = "t,gx,gy,gz,ax,ay,az,mx,my,mz\n";

std::vector<ImuSample> readAll(const std::string& text, CsvReadOptions opts = {}) {
  std::istringstream in(text);
  CsvImuReader r(in, "mem.csv", std::move(opts));
  std::vector<ImuSample> v;
  ImuSample s;
  while (r.next(s)) v.push_back(s);
  return v;
}

/// Run the reader over text and return the DataError it throws (fails the test if none).
DataError dataErrorOf(const std::string& text, CsvReadOptions opts = {}) {
  try {
    (void)readAll(text, std::move(opts));
  } catch (const DataError& e) {
    return e;
  }
  ADD_FAILURE() << "no DataError for input: " << text.substr(0, 80);
  return DataError("none", "none");
}

/// This program's scratch directory, removed at exit.
const fs::path& tempDir() {
  static const orient::test::TempDir d("orient_test_io");
  return d.path();
}

bool h5pyAvailable() {
  static const bool ok = std::system("/usr/bin/python3 -c 'import h5py' >/dev/null 2>&1") == 0;
  return ok;
}

const std::string kBroadDir = std::string(ORIENT_SHARED_DIR) + "/data/broad";
const std::string kBroadFile = kBroadDir + "/02_undisturbed_slow_rotation_B.hdf5";

}  // namespace

// ---- errors / exit codes ----------------------------------------------------------------------------

TEST(IoErrors, ExitCodesByClass) {
  EXPECT_EQ(UsageError("x").exit_code(), 2);
  EXPECT_EQ(DataError("f", 1, 2, "gx", "m").exit_code(), 3);
  EXPECT_EQ(IoError("f", "m").exit_code(), 4);
  EXPECT_EQ(exitCodeFor(DataError("f", "m")), 3);
  EXPECT_EQ(exitCodeFor(IoError("f", "m")), 4);
  EXPECT_EQ(exitCodeFor(UsageError("u")), 2);
  EXPECT_EQ(exitCodeFor(std::runtime_error("other")), 1);
  const DataError e("a.csv", 12, 3, "gy", "expected a number");
  EXPECT_STREQ(e.what(), "a.csv:12: column 3 (gy): expected a number");
  EXPECT_EQ(e.line(), 12u);
  EXPECT_EQ(e.column(), 3u);
  EXPECT_EQ(e.column_name(), "gy");
  EXPECT_EQ(e.file(), "a.csv");
}

// ---- units ------------------------------------------------------------------------------------------

TEST(IoUnits, ParseNames) {
  EXPECT_EQ(parseGyrUnit("rad/s"), GyrUnit::RadPerSec);
  EXPECT_EQ(parseGyrUnit("deg/s"), GyrUnit::DegPerSec);
  EXPECT_EQ(parseAccUnit("m/s2"), AccUnit::MetrePerSec2);
  EXPECT_EQ(parseAccUnit("g"), AccUnit::G);
  EXPECT_EQ(parseMagUnit("uT"), MagUnit::MicroTesla);
  EXPECT_EQ(parseMagUnit("nT"), MagUnit::NanoTesla);
  EXPECT_EQ(parseMagUnit("gauss"), MagUnit::Gauss);
  EXPECT_EQ(parseMagUnit("mG"), MagUnit::MilliGauss);
  EXPECT_EQ(parseTimeUnit("s"), TimeUnit::Sec);
  EXPECT_EQ(parseTimeUnit("ms"), TimeUnit::MilliSec);
  EXPECT_EQ(parseTimeUnit("us"), TimeUnit::MicroSec);
  EXPECT_EQ(parseTimeUnit("ns"), TimeUnit::NanoSec);
  try {
    (void)parseMagUnit("tesla");
    FAIL() << "no throw";
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("tesla"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("gauss"), std::string::npos);  // lists accepted names
    EXPECT_EQ(e.exit_code(), 2);
  }
  EXPECT_THROW((void)parseGyrUnit("rpm"), UsageError);
  EXPECT_EQ(parseAccUnit("mg"), AccUnit::MilliG);  // milli-g, as loggers write it
  EXPECT_THROW((void)parseAccUnit("km/h"), UsageError);
  EXPECT_THROW((void)parseTimeUnit("min"), UsageError);
}

TEST(IoUnits, EachSensorUnitConverted) {
  const std::string row = "1,180,-90,360,1,-2,0.5,1000,2000,-500\n";
  struct Case {
    GyrUnit g;
    AccUnit a;
    MagUnit m;
    Vec3<double> gyr, acc, mag;
  };
  const double pi = std::numbers::pi;
  const std::vector<Case> cases = {
      {GyrUnit::RadPerSec,
       AccUnit::MetrePerSec2,
       MagUnit::MicroTesla,
       {180, -90, 360},
       {1, -2, 0.5},
       {1000, 2000, -500}},
      {GyrUnit::DegPerSec,
       AccUnit::G,
       MagUnit::NanoTesla,
       {pi, -pi / 2, 2 * pi},
       {9.80665, -2 * 9.80665, 0.5 * 9.80665},
       {1, 2, -0.5}},
      {GyrUnit::DegPerSec,
       AccUnit::G,
       MagUnit::Gauss,
       {pi, -pi / 2, 2 * pi},
       {9.80665, -19.6133, 4.903325},
       {1e5, 2e5, -5e4}},
      {GyrUnit::RadPerSec,
       AccUnit::MetrePerSec2,
       MagUnit::MilliGauss,
       {180, -90, 360},
       {1, -2, 0.5},
       {100, 200, -50}},
  };
  for (const auto& c : cases) {
    CsvReadOptions o;
    o.gyr_unit = c.g;
    o.acc_unit = c.a;
    o.mag_unit = c.m;
    const auto v = readAll(kHeader9 + row, o);
    ASSERT_EQ(v.size(), 1u);
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(v[0].gyr_body(k), c.gyr(k), 1e-12 * std::abs(c.gyr(k)));
      EXPECT_NEAR(v[0].acc_body(k), c.acc(k), 1e-12 * std::abs(c.acc(k)));
      EXPECT_NEAR(v[0].mag_body(k), c.mag(k), 1e-12 * std::abs(c.mag(k)));
    }
    EXPECT_TRUE(v[0].has_mag);
    EXPECT_DOUBLE_EQ(v[0].t, 1.0);
  }
}

TEST(IoUnits, EachTimeUnitConverted) {
  const std::string text = "t,gx,gy,gz,ax,ay,az\n1500,0,0,0,0,0,9.81\n3000,0,0,0,0,0,9.81\n";
  const std::vector<std::pair<TimeUnit, double>> cases = {{TimeUnit::Sec, 1500.0},
                                                          {TimeUnit::MilliSec, 1.5},
                                                          {TimeUnit::MicroSec, 1.5e-3},
                                                          {TimeUnit::NanoSec, 1.5e-6}};
  for (const auto& [unit, t0] : cases) {
    CsvReadOptions o;
    o.time_unit = unit;
    const auto v = readAll(text, o);
    ASSERT_EQ(v.size(), 2u);
    EXPECT_DOUBLE_EQ(v[0].t, t0);
    EXPECT_DOUBLE_EQ(v[1].t, 2 * t0);
  }
}

TEST(IoUnits, RateInsteadOfTimeColumn) {
  CsvReadOptions o;
  o.rate_hz = 200.0;
  const auto v = readAll("gx,gy,gz,ax,ay,az\n0,0,0,0,0,1\n0,0,0,0,0,2\n0,0,0,0,0,3\n", o);
  ASSERT_EQ(v.size(), 3u);
  EXPECT_DOUBLE_EQ(v[0].t, 0.0);
  EXPECT_DOUBLE_EQ(v[1].t, 1.0 / 200.0);
  EXPECT_DOUBLE_EQ(v[2].t, 2.0 / 200.0);
  EXPECT_DOUBLE_EQ(v[2].acc_body.z(), 3.0);
  // without rate the missing time column is an error that suggests the rate option
  const DataError e = dataErrorOf("gx,gy,gz,ax,ay,az\n0,0,0,0,0,1\n");
  EXPECT_NE(e.message().find("'t' (t)"), std::string::npos) << e.what();
  EXPECT_NE(e.message().find("sampling rate"), std::string::npos) << e.what();
  CsvReadOptions bad;
  bad.rate_hz = -5.0;
  std::istringstream in("gx,gy,gz,ax,ay,az\n");
  EXPECT_THROW(CsvImuReader(in, "x", bad), UsageError);
}

// ---- format -----------------------------------------------------------------------------------------

TEST(IoCsv, DelimiterDetection) {
  for (const char d : {',', ';', '\t'}) {
    std::string text = "t,gx,gy,gz,ax,ay,az\n0.5,1,2,3,4,5,6\n";
    for (char& c : text) {
      if (c == ',') c = d;
    }
    std::istringstream in(text);
    CsvImuReader r(in, "d.csv");
    EXPECT_EQ(r.delimiter(), d);
    ImuSample s;
    ASSERT_TRUE(r.next(s));
    EXPECT_DOUBLE_EQ(s.t, 0.5);
    EXPECT_DOUBLE_EQ(s.gyr_body.y(), 2.0);
    EXPECT_DOUBLE_EQ(s.acc_body.z(), 6.0);
    EXPECT_FALSE(r.next(s));
  }
}

TEST(IoCsv, ForcedDelimiter) {
  // header has more commas than semicolons but ';' is forced: "a,b" is one column name
  CsvReadOptions o;
  o.delimiter = ';';
  o.columns[ImuColumn::T] = "a,b";
  const auto v = readAll("a,b;gx;gy;gz;ax;ay;az\n1;2;3;4;5;6;7\n", o);
  ASSERT_EQ(v.size(), 1u);
  EXPECT_DOUBLE_EQ(v[0].t, 1.0);
  EXPECT_DOUBLE_EQ(v[0].acc_body.z(), 7.0);
}

TEST(IoCsv, SixDimensionalWithoutMag) {
  std::istringstream in("t,gx,gy,gz,ax,ay,az\n0,0.1,0.2,0.3,0,0,9.81\n");
  CsvImuReader r(in, "6d.csv");
  EXPECT_FALSE(r.hasMag());
  ImuSample s;
  s.mag_body = Vec3<double>(7, 7, 7);
  ASSERT_TRUE(r.next(s));
  EXPECT_FALSE(s.has_mag);
  EXPECT_EQ(s.mag_body, Vec3<double>::Zero());
  EXPECT_DOUBLE_EQ(s.gyr_body.z(), 0.3);
  // require_mag turns the absence into an error naming the mag columns
  CsvReadOptions o;
  o.require_mag = true;
  const DataError e = dataErrorOf("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,1\n", o);
  EXPECT_NE(e.message().find("'mx' (mag_x)"), std::string::npos) << e.what();
}

TEST(IoCsv, PartialMagColumnsRejected) {
  const DataError e = dataErrorOf("t,gx,gy,gz,ax,ay,az,mx,my\n0,0,0,0,0,0,1,2,3\n");
  EXPECT_NE(e.message().find("'mz' (mag_z)"), std::string::npos) << e.what();
  EXPECT_EQ(e.message().find("'mx' (mag_x)"), std::string::npos) << e.what();
  EXPECT_NE(e.message().find("all present or all absent"), std::string::npos) << e.what();
}

TEST(IoCsv, ExtraColumnsIgnoredAndOrderFree) {
  // columns in another order, an extra text column, whitespace around names and values
  const auto v = readAll(" az , label ,ax,ay, t ,gz,gy,gx\n 9.5 , still ,1,2, 0.25 ,6,5,4\n");
  ASSERT_EQ(v.size(), 1u);
  EXPECT_DOUBLE_EQ(v[0].t, 0.25);
  EXPECT_EQ(v[0].gyr_body, Vec3<double>(4, 5, 6));
  EXPECT_EQ(v[0].acc_body, Vec3<double>(1, 2, 9.5));
}

TEST(IoCsv, ColumnMapping) {
  const ColumnMap m = parseColumnMap(" gyr_x=GyroX, acc_x = AccX ,t=time");
  EXPECT_EQ(m[ImuColumn::GyrX], "GyroX");
  EXPECT_EQ(m[ImuColumn::AccX], "AccX");
  EXPECT_EQ(m[ImuColumn::T], "time");
  EXPECT_EQ(m[ImuColumn::GyrY], "gy");  // untouched default
  EXPECT_EQ(m[ImuColumn::MagZ], "mz");
  CsvReadOptions o;
  o.columns = m;
  const auto v = readAll("time,GyroX,gy,gz,AccX,ay,az\n2,0.5,0,0,-1,0,0\n", o);
  ASSERT_EQ(v.size(), 1u);
  EXPECT_DOUBLE_EQ(v[0].t, 2.0);
  EXPECT_DOUBLE_EQ(v[0].gyr_body.x(), 0.5);
  EXPECT_DOUBLE_EQ(v[0].acc_body.x(), -1.0);
  EXPECT_EQ(parseColumnMap("").names, ColumnMap{}.names);
}

TEST(IoCsv, ColumnMappingErrors) {
  try {
    (void)parseColumnMap("gyro_x=GyroX");
    FAIL() << "no throw";
  } catch (const UsageError& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("unknown logical column 'gyro_x'"), std::string::npos) << w;
    EXPECT_NE(w.find("gyr_x"), std::string::npos) << w;  // lists valid names
    EXPECT_NE(w.find("mag_z"), std::string::npos) << w;
  }
  EXPECT_THROW((void)parseColumnMap("gyr_x"), UsageError);
  EXPECT_THROW((void)parseColumnMap("gyr_x="), UsageError);
  EXPECT_THROW((void)parseColumnMap("gyr_x=A,gyr_x=B"), UsageError);
}

TEST(IoCsv, CaseInsensitiveFallback) {
  const std::string text = "T,GX,Gy,gz,AX,AY,AZ\n1,2,3,4,5,6,7\n";
  const auto v = readAll(text);
  ASSERT_EQ(v.size(), 1u);
  EXPECT_DOUBLE_EQ(v[0].gyr_body.x(), 2.0);
  CsvReadOptions strict;
  strict.case_insensitive_fallback = false;
  const DataError e = dataErrorOf(text, strict);
  EXPECT_NE(e.message().find("'gx' (gyr_x)"), std::string::npos) << e.what();
  // exact match wins over a case-insensitive one
  const auto w = readAll("t,gx,GX,gy,gz,ax,ay,az\n0,1,99,2,3,4,5,6\n");
  EXPECT_DOUBLE_EQ(w[0].gyr_body.x(), 1.0);
}

TEST(IoCsv, CrlfCommentsBlankLinesAndLineNumbers) {
  const std::string text =
      "# recorded 2024\r\n"
      "\r\n"
      "t,gx,gy,gz,ax,ay,az\r\n"  // line 3
      "0,1,2,3,4,5,6\r\n"        // line 4
      "   \r\n"                  // 5 blank
      "# pause\r\n"              // 6 comment
      "  # indented comment\n"   // 7
      "1,1,2,3,4,5,6.5\r\n";     // line 8, CRLF
  std::istringstream in(text);
  CsvImuReader r(in, "crlf.csv");
  EXPECT_EQ(r.line(), 3u);
  EXPECT_EQ(r.header().back(), "az");  // no '\r' kept
  ImuSample s;
  ASSERT_TRUE(r.next(s));
  EXPECT_EQ(r.line(), 4u);
  ASSERT_TRUE(r.next(s));
  EXPECT_EQ(r.line(), 8u);
  EXPECT_DOUBLE_EQ(s.acc_body.z(), 6.5);
  EXPECT_FALSE(r.next(s));
  EXPECT_EQ(r.samplesRead(), 2u);
}

TEST(IoCsv, LastLineWithoutNewlineAccepted) {
  const auto v = readAll("t,gx,gy,gz,ax,ay,az\n0,1,2,3,4,5,6\n1,1,2,3,4,5,7");
  ASSERT_EQ(v.size(), 2u);
  EXPECT_DOUBLE_EQ(v[1].acc_body.z(), 7.0);
}

TEST(IoCsv, NanInfAndSignsPassedThrough) {
  const auto v = readAll("t,gx,gy,gz,ax,ay,az\n0,nan,inf,-inf,+1.5,NaN,1e-3\n");
  ASSERT_EQ(v.size(), 1u);
  EXPECT_TRUE(std::isnan(v[0].gyr_body.x()));
  EXPECT_TRUE(std::isinf(v[0].gyr_body.y()) && v[0].gyr_body.y() > 0);
  EXPECT_TRUE(std::isinf(v[0].gyr_body.z()) && v[0].gyr_body.z() < 0);
  EXPECT_DOUBLE_EQ(v[0].acc_body.x(), 1.5);
  EXPECT_TRUE(std::isnan(v[0].acc_body.y()));
  EXPECT_DOUBLE_EQ(v[0].acc_body.z(), 1e-3);
}

TEST(IoCsv, BomAndQuotedHeader) {
  const auto v = readAll("\xEF\xBB\xBF\"t\",\"gx\",\"gy\",\"gz\",\"ax\",\"ay\",\"az\"\n0,\"1\",2,3,4,5,6\n");
  ASSERT_EQ(v.size(), 1u);
  EXPECT_DOUBLE_EQ(v[0].gyr_body.x(), 1.0);
}

TEST(IoCsv, StreamsAcrossBufferRefillsAndLongLines) {
  // > 256 KiB of rows plus one 400 KB ignored field: exercises compaction and buffer growth
  std::string text = "t,gx,gy,gz,ax,ay,az,note\n";
  const int n = 30000;
  for (int i = 0; i < n; ++i) {
    text += std::to_string(i) + ",0.125,-0.25,0.5,1,2," + std::to_string(i % 7) + ",";
    if (i == n / 2) text += std::string(400000, 'x');
    text += "\n";
  }
  std::istringstream in(text);
  CsvImuReader r(in, "big.csv");
  ImuSample s;
  int count = 0;
  while (r.next(s)) {
    ASSERT_DOUBLE_EQ(s.t, count) << "at sample " << count;
    ASSERT_DOUBLE_EQ(s.acc_body.z(), count % 7);
    ++count;
  }
  EXPECT_EQ(count, n);
  EXPECT_EQ(r.line(), static_cast<std::size_t>(n + 1));
}

// ---- bad input ---------------------------------------------------------------------------------------

TEST(IoCsvErrors, EmptyFileAndOnlyComments) {
  for (const std::string text : {"", "\n\n", "# only a comment\n\n"}) {
    const DataError e = dataErrorOf(text);
    EXPECT_NE(e.message().find("no header"), std::string::npos) << e.what();
    EXPECT_EQ(e.file(), "mem.csv");
    EXPECT_EQ(e.exit_code(), 3);
  }
}

TEST(IoCsvErrors, MissingColumnListsMissingAndHeader) {
  const DataError e = dataErrorOf("# c\nt,gx,gy,ax,ay,az,temp\n0,0,0,0,0,0,0\n");
  EXPECT_EQ(e.line(), 2u);
  const std::string m = e.message();
  EXPECT_NE(m.find("missing required column(s) 'gz' (gyr_z)"), std::string::npos) << m;
  EXPECT_NE(m.find("'temp'"), std::string::npos) << m;  // shows what the header has
  EXPECT_EQ(m.find("'gx' (gyr_x)"), std::string::npos) << m;
  EXPECT_NE(std::string(e.what()).find("mem.csv:2:"), std::string::npos) << e.what();
}

TEST(IoCsvErrors, TooFewFields) {
  const DataError e = dataErrorOf(kHeader9 + "0,1,2,3,4,5,6,7,8,9\n0,1,2,3,4,5,6,7\n");
  EXPECT_EQ(e.line(), 3u);
  EXPECT_EQ(e.column(), 9u);
  EXPECT_EQ(e.column_name(), "my");
  EXPECT_NE(e.message().find("too few fields"), std::string::npos) << e.what();
  EXPECT_NE(e.message().find("expected 10 fields"), std::string::npos) << e.what();
  EXPECT_NE(e.message().find("found 8"), std::string::npos) << e.what();
  EXPECT_NE(std::string(e.what()).find("mem.csv:3: column 9 (my)"), std::string::npos) << e.what();
}

TEST(IoCsvErrors, TooManyFields) {
  const DataError e = dataErrorOf("t,gx,gy,gz,ax,ay,az\n\n0,1,2,3,4,5,6,7\n");
  EXPECT_EQ(e.line(), 3u);
  EXPECT_EQ(e.column(), 8u);
  EXPECT_NE(e.message().find("too many fields"), std::string::npos) << e.what();
  EXPECT_NE(e.message().find("found 8"), std::string::npos) << e.what();
}

TEST(IoCsvErrors, NotANumberQuotedAndTruncated) {
  const DataError e = dataErrorOf("t,gx,gy,gz,ax,ay,az\n0,1,2,3,4,5,6\n0,1,abc,3,4,5,6\n");
  EXPECT_EQ(e.line(), 3u);
  EXPECT_EQ(e.column(), 3u);
  EXPECT_EQ(e.column_name(), "gy");
  EXPECT_NE(e.message().find("expected a number, found \"abc\""), std::string::npos) << e.what();
  EXPECT_NE(std::string(e.what()).find("mem.csv:3: column 3 (gy):"), std::string::npos) << e.what();

  const std::string longField(200, 'z');
  const DataError l = dataErrorOf("t,gx,gy,gz,ax,ay,az\n0,1,2,3,4,5," + longField + "\n");
  EXPECT_EQ(l.column(), 7u);
  EXPECT_NE(l.message().find("\"" + std::string(40, 'z') + "...\""), std::string::npos) << l.what();
  EXPECT_LT(l.message().size(), 120u);

  // trailing garbage after a number, an empty time field and a decimal comma are all rejected
  EXPECT_EQ(dataErrorOf("t,gx,gy,gz,ax,ay,az\n0,1.5x,2,3,4,5,6\n").column(), 2u);
  const DataError empty = dataErrorOf("t,gx,gy,gz,ax,ay,az\n,1,2,3,4,5,6\n");
  EXPECT_EQ(empty.column(), 1u);
  EXPECT_NE(empty.message().find("empty field"), std::string::npos) << empty.what();
  EXPECT_EQ(dataErrorOf("t;gx;gy;gz;ax;ay;az\n0;1,5;2;3;4;5;6\n").column(), 2u);
}

TEST(IoCsvErrors, TruncatedLastLine) {
  const DataError e = dataErrorOf("t,gx,gy,gz,ax,ay,az\n0,1,2,3,4,5,6\n1,1,2,3");
  EXPECT_EQ(e.line(), 3u);
  EXPECT_EQ(e.column(), 5u);
  EXPECT_EQ(e.column_name(), "ax");
  EXPECT_NE(e.message().find("truncated last line"), std::string::npos) << e.what();
}

TEST(IoCsvErrors, BinaryData) {
  std::string text = "t,gx,gy,gz,ax,ay,az\n0,1,2,3,4,5,6\n0,1";
  text += '\0';
  text += "\x01\x02,3,4,5,6\n";
  const DataError e = dataErrorOf(text);
  EXPECT_EQ(e.line(), 3u);
  EXPECT_NE(e.message().find("binary data"), std::string::npos) << e.what();
  EXPECT_NE(e.message().find("0x00"), std::string::npos) << e.what();
  // an HDF5 file given as CSV: its signature line is not text
  const DataError h = dataErrorOf(std::string("\x89HDF\r\n\x1a\n\0\0\0", 11));
  EXPECT_NE(h.message().find("binary data"), std::string::npos) << h.what();
  EXPECT_EQ(h.line(), 1u);
}

TEST(IoCsvErrors, DuplicateHeaderName) {
  const DataError e = dataErrorOf("t,gx,gx,gy,gz,ax,ay,az\n");
  EXPECT_NE(e.message().find("more than one column named 'gx'"), std::string::npos) << e.what();
}

// ---- files ---------------------------------------------------------------------------------------------

TEST(IoFiles, FixtureWithMappingUnitsCrlfSemicolon) {
  const std::string path = std::string(ORIENT_SOURCE_DIR) + "/tests/data/io/imu_6d_semicolon_crlf.csv";
  CsvReadOptions o;
  o.columns = parseColumnMap("t=Time,gyr_x=gyrox,gyr_y=GyroY,gyr_z=GyroZ,acc_x=AccX,acc_y=AccY,acc_z=AccZ");
  o.gyr_unit = GyrUnit::DegPerSec;
  o.acc_unit = AccUnit::G;
  CsvImuReader r(path, o);
  EXPECT_EQ(r.name(), path);
  EXPECT_EQ(r.delimiter(), ';');
  EXPECT_FALSE(r.hasMag());
  ImuSample s;
  ASSERT_TRUE(r.next(s));
  EXPECT_NEAR(s.gyr_body.x(), 1.5 * std::numbers::pi / 180, 1e-15);
  EXPECT_DOUBLE_EQ(s.acc_body.z(), 9.80665);
  ASSERT_TRUE(r.next(s));
  EXPECT_EQ(r.line(), 5u);
  EXPECT_DOUBLE_EQ(s.t, 0.01);
  EXPECT_NEAR(s.gyr_body.z(), -1.25 * std::numbers::pi / 180, 1e-15);
  EXPECT_FALSE(r.next(s));
}

TEST(IoFiles, MissingFileAndDirectoryAreIoErrors) {
  const fs::path d = tempDir();
  try {
    CsvImuReader r((d / "does_not_exist.csv").string());
    FAIL() << "no throw";
  } catch (const IoError& e) {
    EXPECT_EQ(e.exit_code(), 4);
    EXPECT_NE(std::string(e.what()).find("does_not_exist.csv"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("no such file"), std::string::npos) << e.what();
  }
  try {
    CsvImuReader r(d.string());
    FAIL() << "no throw";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("directory"), std::string::npos) << e.what();
  }
  // display name replaces the path in messages from the data
  const fs::path f = d / "bad.csv";
  { std::ofstream(f) << "t,gx,gy,gz,ax,ay,az\n0,1,2,3,4,5\n"; }
  try {
    CsvImuReader r(f.string(), {}, "upload#7");
    ImuSample s;
    r.next(s);
    FAIL() << "no throw";
  } catch (const DataError& e) {
    EXPECT_EQ(e.file(), "upload#7");
    EXPECT_NE(std::string(e.what()).find("upload#7:2: column 7 (az)"), std::string::npos) << e.what();
  }
  fs::remove_all(d);
}

// ---- writers --------------------------------------------------------------------------------------------

TEST(IoWriter, CsvRoundTripThroughReaderIsExact) {
  std::mt19937_64 rng(42);
  std::normal_distribution<double> nd(0.0, 3.0);
  std::vector<std::string> cols{"t", "gx", "gy", "gz", "ax", "ay", "az", "mx", "my", "mz"};
  std::vector<std::array<double, 10>> rows(500);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    rows[i][0] = static_cast<double>(i) / 285.714;
    for (std::size_t k = 1; k < 10; ++k)
      rows[i][k] = nd(rng) * std::pow(10.0, static_cast<double>(k % 5) - 2);
  }
  rows[3][5] = std::numeric_limits<double>::quiet_NaN();
  rows[4][8] = -std::numeric_limits<double>::infinity();
  rows[5][2] = 1e-300;
  std::ostringstream out;
  CsvEstimateWriter w(out, cols);
  for (const auto& r : rows) w.writeRow(r);
  EXPECT_EQ(w.rows(), rows.size());

  std::istringstream in(out.str());
  CsvImuReader r(in, "roundtrip");
  ImuSample s;
  std::size_t i = 0;
  while (r.next(s)) {
    ASSERT_LT(i, rows.size());
    const auto& e = rows[i];
    const std::array<double, 10> got{s.t,
                                     s.gyr_body.x(),
                                     s.gyr_body.y(),
                                     s.gyr_body.z(),
                                     s.acc_body.x(),
                                     s.acc_body.y(),
                                     s.acc_body.z(),
                                     s.mag_body.x(),
                                     s.mag_body.y(),
                                     s.mag_body.z()};
    for (std::size_t k = 0; k < 10; ++k) {
      if (std::isnan(e[k])) {
        EXPECT_TRUE(std::isnan(got[k]));
      } else {
        EXPECT_EQ(got[k], e[k]) << "row " << i << " col " << k;  // bit-exact
      }
    }
    ++i;
  }
  EXPECT_EQ(i, rows.size());
}

TEST(IoWriter, FixedPrecisionDelimiterAndHeaderQuoting) {
  std::ostringstream out;
  WriteOptions o;
  o.precision = 3;
  o.delimiter = ';';
  CsvEstimateWriter w(out, {"t", "a;b"}, o);
  const std::array<double, 2> row{1.23456, -0.0004};
  w.writeRow(row);
  EXPECT_EQ(out.str(), "t;\"a;b\"\n1.235;-0.000\n");
  o.write_header = false;
  std::ostringstream out2;
  CsvEstimateWriter w2(out2, {"x"}, o);
  w2.writeRow(std::array<double, 1>{2.0});
  EXPECT_EQ(out2.str(), "2.000\n");
}

TEST(IoWriter, JsonLines) {
  std::ostringstream out;
  auto w = makeRowWriter(parseOutputFormat("jsonl"), out, {"t", "q\"w", "yaw"});
  const double nan = std::numeric_limits<double>::quiet_NaN();
  w->writeRow(std::array<double, 3>{0.1, -1.5e-7, nan});
  w->writeRow(std::array<double, 3>{0.2, 1.0, std::numeric_limits<double>::infinity()});
  EXPECT_EQ(out.str(),
            "{\"t\":0.1,\"q\\\"w\":-1.5e-07,\"yaw\":null}\n{\"t\":0.2,\"q\\\"w\":1,\"yaw\":null}\n");
  EXPECT_EQ(w->rows(), 2u);
  EXPECT_EQ(parseOutputFormat("csv"), OutputFormat::Csv);
  EXPECT_THROW((void)parseOutputFormat("xml"), UsageError);
}

TEST(IoWriter, RowSizeCheckedAndWriteFailureIsIoError) {
  std::ostringstream out;
  CsvEstimateWriter w(out, {"a", "b"});
  EXPECT_THROW(w.writeRow(std::array<double, 1>{1.0}), UsageError);
  std::ostream broken(nullptr);  // no buffer: every write fails
  broken.clear();
  WriteOptions o;
  o.write_header = false;
  CsvEstimateWriter wb(broken, {"a"}, o, "out.csv");
  try {
    wb.writeRow(std::array<double, 1>{1.0});
    FAIL() << "no throw";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("out.csv"), std::string::npos);
    EXPECT_EQ(e.exit_code(), 4);
  }
}

// Exact output (the default) is written from Dragonbox digits by the writer's own layout code: every
// value must come out exactly as std::to_chars writes it (shortest round trip, fixed or scientific,
// whichever is shorter) — random bit patterns, decimal fractions, integers, powers of ten, the
// magnitudes where fixed and scientific notation tie, subnormals and the extremes.
TEST(IoWriter, ExactNumbersAreThoseOfStdToChars) {
  std::vector<double> v = {1.0,
                           -1.0,
                           0.5,
                           100000.0,
                           1e5,
                           123456.0,
                           1e15,
                           1e16,
                           1e17,
                           1e21,
                           1e22,
                           1e23,
                           0.001,
                           0.0001,
                           0.00001,
                           1.5e-5,
                           9.999e-5,
                           1e-4,
                           12345678901234567.0,
                           std::numeric_limits<double>::min(),
                           std::numeric_limits<double>::max(),
                           std::numeric_limits<double>::denorm_min(),
                           -std::numeric_limits<double>::max(),
                           std::numeric_limits<double>::epsilon(),
                           0.1,
                           0.2,
                           0.30000000000000004};
  for (int e = -30; e <= 30; ++e) {
    for (const double m : {1.0, 1.5, 9.0, 9.99, 1.2345678901234567, 3.0, 7.25}) {
      v.push_back(m * std::pow(10.0, e));
      v.push_back(-m * std::pow(10.0, e));
    }
  }
  std::mt19937_64 rng(11);
  for (int i = 0; i < 200000; ++i) {
    const double x = std::bit_cast<double>(rng());
    if (std::isfinite(x) && x != 0.0) v.push_back(x);
  }
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (int i = 0; i < 100000; ++i) v.push_back(unit(rng) * std::pow(10.0, static_cast<int>(rng() % 24) - 12));
  for (int i = 0; i < 20000; ++i)
    v.push_back(static_cast<double>(static_cast<std::int64_t>(rng() >> (rng() % 64))));
  std::ostringstream out;
  WriteOptions o;
  o.write_header = false;
  CsvEstimateWriter w(out, {"x"}, o);
  std::string expected;
  for (const double x : v) {
    w.writeRow(std::array<double, 1>{x});
    char buf[64];
    const auto r = std::to_chars(buf, buf + sizeof buf, x);
    expected.append(buf, r.ptr).push_back('\n');
  }
  const std::string got = out.str();
  if (got == expected) return;
  std::istringstream a(got), b(expected);
  std::string la, lb;
  int bad = 0;
  while (std::getline(a, la) && std::getline(b, lb) && bad < 10)
    if (la != lb) {
      ADD_FAILURE() << "written " << la << ", std::to_chars " << lb;
      ++bad;
    }
  FAIL() << "the exact output differs from std::to_chars";
}

namespace {
/// stringbuf that counts flushes (sync calls).
class CountingBuf : public std::stringbuf {
 public:
  int syncs = 0;

 protected:
  int sync() override {
    ++syncs;
    return std::stringbuf::sync();
  }
};
}  // namespace

TEST(IoWriter, FlushEachRowOption) {
  for (const bool flush : {false, true}) {
    CountingBuf buf;
    std::ostream os(&buf);
    WriteOptions o;
    o.flush_each_row = flush;
    o.write_header = false;
    CsvEstimateWriter w(os, {"a"}, o);
    for (int i = 0; i < 5; ++i) w.writeRow(std::array<double, 1>{double(i)});
    EXPECT_EQ(buf.syncs, flush ? 5 : 0);
    EXPECT_EQ(buf.str(), "0\n1\n2\n3\n4\n");
  }
}

// ---- BROAD / HDF5 ---------------------------------------------------------------------------------------

TEST(IoBroad, RealTrialShapesAndRate) {
  if (!fs::exists(kBroadFile)) GTEST_SKIP() << "BROAD data not found at " << kBroadFile;
  const BroadTrial tr = readBroad(kBroadFile);
  const auto n = static_cast<Eigen::Index>(tr.size());
  EXPECT_GT(n, 1000);
  EXPECT_EQ(tr.imu_acc.rows(), n);
  EXPECT_EQ(tr.imu_mag.rows(), n);
  EXPECT_EQ(tr.opt_quat.rows(), n);
  EXPECT_EQ(tr.opt_quat.cols(), 4);
  EXPECT_TRUE(tr.has_opt_pos);
  EXPECT_EQ(tr.opt_pos.rows(), n);
  EXPECT_EQ(tr.movement.size(), static_cast<std::size_t>(n));
  EXPECT_NEAR(tr.sampling_rate, 285.714, 1e-3);
  EXPECT_NE(tr.info.find("BROAD"), std::string::npos);
  // movement has both states; quaternions are unit where not NaN; some rows are NaN
  std::size_t moving = 0;
  for (auto m : tr.movement) moving += m;
  EXPECT_GT(moving, 0u);
  EXPECT_LT(moving, tr.movement.size());
  Eigen::Index nan_rows = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (tr.opt_quat.row(i).hasNaN()) {
      ++nan_rows;
    } else {
      ASSERT_NEAR(tr.opt_quat.row(i).norm(), 1.0, 1e-6) << "row " << i;
    }
  }
  EXPECT_GT(nan_rows, 0);
  // physical plausibility: mean |acc| near g, |mag| tens of µT
  EXPECT_NEAR(tr.imu_acc.rowwise().norm().mean(), 9.81, 0.5);
  const double mag = tr.imu_mag.rowwise().norm().mean();
  EXPECT_GT(mag, 10.0);
  EXPECT_LT(mag, 100.0);

  const std::vector<ImuSample> imu = readBroadImu(kBroadFile);
  ASSERT_EQ(imu.size(), tr.size());
  const std::size_t k = imu.size() / 2;
  EXPECT_DOUBLE_EQ(imu[k].t, static_cast<double>(k) / tr.sampling_rate);
  EXPECT_EQ(imu[k].gyr_body, tr.imu_gyr.row(static_cast<Eigen::Index>(k)).transpose());
  EXPECT_EQ(imu[k].mag_body, tr.imu_mag.row(static_cast<Eigen::Index>(k)).transpose());
  EXPECT_TRUE(imu[k].has_mag);
}

// readBroad() reads in a forked child and copies the arrays back; it must give exactly what the
// in-process reader gives (bit for bit, NaN rows included), with and without opt_pos.
TEST(IoBroad, ChildProcessReaderMatchesInProcess) {
  if (!h5pyAvailable()) GTEST_SKIP() << "/usr/bin/python3 with h5py not available";
  const fs::path d = tempDir();
  const fs::path a = d / "full.hdf5";
  const fs::path b = d / "nopos.hdf5";
  const std::string py =
      "/usr/bin/python3 -c 'import h5py, numpy as np\n"
      "r = np.random.default_rng(7); n = 1001\n"
      "for path, pos in ((\"" +
      a.string() + "\", True), (\"" + b.string() +
      "\", False)):\n"
      "  f = h5py.File(path, \"w\")\n"
      "  for k in (\"imu_gyr\", \"imu_acc\", \"imu_mag\"): f[k] = r.normal(size=(n, 3))\n"
      "  q = r.normal(size=(n, 4)); q[5:9] = np.nan; f[\"opt_quat\"] = q\n"
      "  if pos: f[\"opt_pos\"] = r.normal(size=(n, 3))\n"
      "  f[\"movement\"] = r.integers(0, 2, n).astype(bool)\n"
      "  f.attrs[\"sampling_rate\"] = 285.714\n"
      "  if pos: f.attrs[\"info\"] = \"a trial, \\u00b5T\"\n"
      "  f.close()'";
  ASSERT_EQ(std::system(py.c_str()), 0);
  const auto same = [](const auto& x, const auto& y) {
    return x.rows() == y.rows() && x.cols() == y.cols() &&
           (x.size() == 0 ||
            std::memcmp(x.data(), y.data(), static_cast<std::size_t>(x.size()) * sizeof(double)) == 0);
  };
  for (const fs::path& f : {a, b}) {
    const BroadTrial child = readBroad(f.string());
    const BroadTrial here = readBroadInProcess(f.string());
    ASSERT_EQ(child.size(), 1001u) << f;
    EXPECT_TRUE(same(child.imu_gyr, here.imu_gyr));
    EXPECT_TRUE(same(child.imu_acc, here.imu_acc));
    EXPECT_TRUE(same(child.imu_mag, here.imu_mag));
    EXPECT_TRUE(same(child.opt_quat, here.opt_quat));
    EXPECT_TRUE(std::isnan(child.opt_quat(6, 2)));
    EXPECT_TRUE(same(child.opt_pos, here.opt_pos));
    EXPECT_EQ(child.has_opt_pos, f == a);
    EXPECT_EQ(child.has_opt_pos, here.has_opt_pos);
    EXPECT_EQ(child.movement, here.movement);
    EXPECT_EQ(child.sampling_rate, here.sampling_rate);
    EXPECT_EQ(child.info, here.info);
  }
  EXPECT_EQ(readBroad(a.string()).info, "a trial, \u00b5T");
  EXPECT_TRUE(readBroad(b.string()).info.empty());
  const std::vector<ImuSample> imu = readBroadImu(b.string());
  ASSERT_EQ(imu.size(), 1001u);
  const BroadTrial here = readBroadInProcess(b.string());
  EXPECT_EQ(imu[500].acc_body, here.imu_acc.row(500).transpose());
  fs::remove_all(d);
}

// BroadImuStream reads blocks through the reader process: bit for bit what readBroadImu() and the
// in-process reader give, whatever the block sizes, for contiguous and gzip-chunked datasets (one
// chunk larger than HDF5's default chunk cache, as in the BROAD files, and many small chunks).
TEST(IoBroad, StreamMatchesTheWholeRead) {
  if (!h5pyAvailable()) GTEST_SKIP() << "/usr/bin/python3 with h5py not available";
  const fs::path d = tempDir();
  const fs::path a = d / "stream_contiguous.hdf5", b = d / "stream_one_chunk.hdf5",
                 c = d / "stream_chunks.hdf5";
  const std::string py =
      "/usr/bin/python3 -c 'import h5py, numpy as np\n"
      "r = np.random.default_rng(3); n = 60001\n"
      "for path, kw in ((\"" +
      a.string() + "\", {}), (\"" + b.string() + "\", dict(chunks=(n, 3), compression=\"gzip\")), (\"" +
      c.string() +
      "\", dict(chunks=(1000, 3), compression=\"gzip\"))):\n"
      "  f = h5py.File(path, \"w\")\n"
      "  for k in (\"imu_gyr\", \"imu_acc\", \"imu_mag\"): f.create_dataset(k, data=r.normal(size=(n, 3)), "
      "**kw)\n"
      "  f[\"opt_quat\"] = np.zeros((n, 4)); f[\"movement\"] = np.zeros(n, bool)\n"
      "  f.attrs[\"sampling_rate\"] = 285.714\n"
      "  f.close()'";
  ASSERT_EQ(std::system(py.c_str()), 0);
  for (const fs::path& f : {a, b, c}) {
    const BroadTrial here = readBroadInProcess(f.string());
    const std::vector<ImuSample> whole = readBroadImu(f.string());
    ASSERT_EQ(whole.size(), 60001u) << f;
    BroadImuStream in(f.string());
    ASSERT_EQ(in.size(), 60001u);
    EXPECT_EQ(in.samplingRate(), 285.714);
    std::vector<ImuSample> block(7777);
    std::size_t at = 0, calls = 0;
    for (std::size_t want = 1;; want = want * 3 + 1) {
      const std::size_t got = in.read(std::span<ImuSample>(block).first(std::min(want, block.size())));
      if (got == 0) break;
      ++calls;
      for (std::size_t i = 0; i < got; ++i, ++at) {
        const auto r = static_cast<Eigen::Index>(at);
        ASSERT_EQ(block[i].t, whole[at].t) << f << " sample " << at;
        ASSERT_EQ(block[i].gyr_body, here.imu_gyr.row(r).transpose()) << f << " sample " << at;
        ASSERT_EQ(block[i].acc_body, here.imu_acc.row(r).transpose()) << f << " sample " << at;
        ASSERT_EQ(block[i].mag_body, here.imu_mag.row(r).transpose()) << f << " sample " << at;
        ASSERT_EQ(block[i].mag_body, whole[at].mag_body);
        ASSERT_TRUE(block[i].has_mag);
      }
    }
    EXPECT_EQ(at, 60001u);
    EXPECT_EQ(in.position(), 60001u);
    EXPECT_GT(calls, 8u);
    EXPECT_EQ(in.read(block), 0u);
  }
  // several streams at once take turns in the one reader process
  const BroadTrial ta = readBroadInProcess(a.string()), tc = readBroadInProcess(c.string());
  BroadImuStream s1(a.string()), s2(c.string());
  std::vector<ImuSample> x(1000), y(1000);
  for (int k = 0; k < 5; ++k) {
    ASSERT_EQ(s1.read(x), 1000u);
    ASSERT_EQ(s2.read(y), 1000u);
    const Eigen::Index r = k * 1000 + 999;
    EXPECT_EQ(x[999].acc_body, ta.imu_acc.row(r).transpose());
    EXPECT_EQ(y[999].gyr_body, tc.imu_gyr.row(r).transpose());
    EXPECT_EQ(y[500].t, static_cast<double>(k * 1000 + 500) / 285.714);
  }
}

namespace {
/// The processes whose parent is this one (on Linux: the HDF5 reader process), from /proc.
std::vector<int> childProcesses() {
  std::vector<int> pids;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator("/proc", ec)) {
    const std::string name = e.path().filename().string();
    if (name.empty() || name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream f(e.path() / "stat");
    std::string stat((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    const std::size_t close = stat.rfind(')');
    if (close == std::string::npos) continue;
    std::istringstream rest(stat.substr(close + 2));
    char state = 0;
    int ppid = 0;
    rest >> state >> ppid;
    if (ppid == static_cast<int>(::getpid()) && state != 'Z') pids.push_back(std::stoi(name));
  }
  return pids;
}
}  // namespace

// The reader process ending between two blocks of a stream (killed here; in use: its idle exit while
// the caller is held up) is not the file's fault: the next block forks a new reader, which opens the
// file again by its path, and the stream goes on with the same samples.
TEST(IoBroad, StreamSurvivesTheReaderEndingBetweenBlocks) {
  if (!h5pyAvailable()) GTEST_SKIP() << "/usr/bin/python3 with h5py not available";
  const fs::path f = tempDir() / "stream_reader_ends.hdf5";
  const std::string py =
      "/usr/bin/python3 -c 'import h5py, numpy as np\n"
      "r = np.random.default_rng(9); f = h5py.File(\"" +
      f.string() +
      "\", \"w\")\n"
      "for k in (\"imu_gyr\", \"imu_acc\", \"imu_mag\"): f[k] = r.normal(size=(5000, 3))\n"
      "f[\"opt_quat\"] = np.zeros((5000, 4)); f[\"movement\"] = np.zeros(5000, bool)\n"
      "f.attrs[\"sampling_rate\"] = 50.0\n"
      "f.close()'";
  ASSERT_EQ(std::system(py.c_str()), 0);
  const BroadTrial here = readBroadInProcess(f.string());
  BroadImuStream in(f.string());
  std::vector<ImuSample> block(1000);
  ASSERT_EQ(in.read(block), 1000u);
  const std::vector<int> readers = childProcesses();
#if defined(__linux__) && !defined(__SANITIZE_ADDRESS__)
  ASSERT_EQ(readers.size(), 1u) << "expected the HDF5 reader process";
#endif
  for (const int pid : readers) ASSERT_EQ(::kill(pid, SIGKILL), 0);
  for (int i = 0; i < 400 && !childProcesses().empty(); ++i) ::usleep(5000);
  ASSERT_TRUE(childProcesses().empty());
  std::size_t at = 1000;
  for (std::size_t got = 0; (got = in.read(block)) > 0;) {
    for (std::size_t i = 0; i < got; ++i, ++at) {
      ASSERT_EQ(block[i].acc_body, here.imu_acc.row(static_cast<Eigen::Index>(at)).transpose()) << at;
      ASSERT_EQ(block[i].t, static_cast<double>(at) / 50.0);
    }
  }
  EXPECT_EQ(at, 5000u);
#if defined(__linux__) && !defined(__SANITIZE_ADDRESS__)
  EXPECT_EQ(childProcesses().size(), 1u) << "a new reader process";
#endif
}

// A file whose data is corrupt in the middle (one gzip chunk of imu_acc overwritten) opens, streams
// the blocks before it, then fails with a DataError naming the file and the dataset.
TEST(IoBroad, StreamCorruptChunkIsAnErrorNamingTheFile) {
  if (!h5pyAvailable()) GTEST_SKIP() << "/usr/bin/python3 with h5py not available";
  const fs::path f = tempDir() / "stream_corrupt_chunk.hdf5";
  const std::string py =
      "/usr/bin/python3 -c 'import h5py, numpy as np\n"
      "r = np.random.default_rng(5); n = 20000; path = \"" +
      f.string() +
      "\"\n"
      "f = h5py.File(path, \"w\")\n"
      "for k in (\"imu_gyr\", \"imu_acc\", \"imu_mag\"): f.create_dataset(k, data=r.normal(size=(n, 3)), "
      "chunks=(1000, 3), compression=\"gzip\")\n"
      "f.attrs[\"sampling_rate\"] = 100.0\n"
      "info = f[\"imu_acc\"].id.get_chunk_info(12); f.close()\n"
      "with open(path, \"r+b\") as g:\n"
      "  g.seek(info.byte_offset); g.write(bytes(range(256)) * (info.size // 256 + 1))\n"
      "'";
  ASSERT_EQ(std::system(py.c_str()), 0);
  BroadImuStream in(f.string());
  ASSERT_EQ(in.size(), 20000u);
  std::vector<ImuSample> block(1000);
  std::size_t read = 0;
  try {
    for (;;) {
      const std::size_t got = in.read(block);
      ASSERT_GT(got, 0u) << "the corrupt chunk was not reported";
      read += got;
    }
  } catch (const DataError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("stream_corrupt_chunk.hdf5"), std::string::npos) << what;
    EXPECT_NE(what.find("imu_acc"), std::string::npos) << what;
  }
  EXPECT_EQ(read, 12000u);
  EXPECT_THROW((void)readBroadImu(f.string()), DataError);
}

TEST(IoBroad, NotHdf5AndMissingFile) {
  const fs::path d = tempDir();
  const fs::path f = d / "plain.hdf5";
  { std::ofstream(f) << "t,gx\n1,2\n"; }
  try {
    (void)readBroad(f.string());
    FAIL() << "no throw";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("plain.hdf5"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("not an HDF5 file"), std::string::npos) << e.what();
  }
  EXPECT_THROW((void)readBroad((d / "nope.hdf5").string()), IoError);
  EXPECT_THROW((void)readBroadImu(d.string()), IoError);
  fs::remove_all(d);
}

TEST(IoBroad, MissingDatasetAndWrongShape) {
  if (!h5pyAvailable()) GTEST_SKIP() << "/usr/bin/python3 with h5py not available";
  const fs::path d = tempDir();
  const fs::path a = d / "missing.hdf5";
  const fs::path b = d / "shape.hdf5";
  const std::string py =
      "/usr/bin/python3 -c 'import h5py, numpy as np\n"
      "f = h5py.File(\"" +
      a.string() +
      "\", \"w\")\n"
      "f[\"imu_gyr\"] = np.zeros((10, 3)); f.attrs[\"sampling_rate\"] = 100.0\n"
      "f.close()\n"
      "f = h5py.File(\"" +
      b.string() +
      "\", \"w\")\n"
      "f[\"imu_gyr\"] = np.zeros((10, 3)); f[\"imu_acc\"] = np.zeros((10, 4)); f.attrs[\"sampling_rate\"] = "
      "100.0\n"
      "f.close()'";
  ASSERT_EQ(std::system(py.c_str()), 0);
  try {
    (void)readBroad(a.string());
    FAIL() << "no throw";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("missing.hdf5"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("missing dataset 'imu_acc'"), std::string::npos) << e.what();
  }
  try {
    (void)readBroadImu(b.string());
    FAIL() << "no throw";
  } catch (const DataError& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("'imu_acc' has shape (10, 4), expected (10, 3)"), std::string::npos) << w;
  }
  fs::remove_all(d);
}

namespace orient {
namespace {

// An empty sensor field reads as NaN: three empty fields of one sensor = no sample of it in that row.
TEST(IoCsv, EmptySensorFieldsAreAbsentReadings) {
  std::istringstream in("t,gx,gy,gz,ax,ay,az,mx,my,mz\n0,1,2,3,4,5,6,,,\n0.01,1,2,3,,,,7,8,9\n");
  CsvImuReader r(in, "mem.csv");
  ImuSample s;
  ASSERT_TRUE(r.next(s));
  EXPECT_TRUE(s.has_mag);
  EXPECT_TRUE(s.mag_body.array().isNaN().all());
  EXPECT_EQ(s.acc_body, Vec3<double>(4, 5, 6));
  ASSERT_TRUE(r.next(s));
  EXPECT_TRUE(s.acc_body.array().isNaN().all());
  EXPECT_EQ(s.mag_body, Vec3<double>(7, 8, 9));
}

// A file of one sensor (sensor_columns_optional): the time column and that sensor's three columns.
TEST(IoCsv, OneSensorFile) {
  CsvReadOptions o;
  o.sensor_columns_optional = true;
  o.columns = parseColumnMap("gyr_x=x,gyr_y=y,gyr_z=z");
  std::istringstream in("t,x,y,z\n0.5,1,2,3\n");
  CsvImuReader r(in, "G.csv", o);
  ImuSample s;
  ASSERT_TRUE(r.next(s));
  EXPECT_EQ(s.t, 0.5);
  EXPECT_EQ(s.gyr_body, Vec3<double>(1, 2, 3));
  EXPECT_TRUE(s.acc_body.array().isNaN().all());
  EXPECT_FALSE(r.hasMag());
  std::istringstream none("t,a,b,c\n0,1,2,3\n");
  EXPECT_THROW(CsvImuReader(none, "X.csv", o), DataError);
}

}  // namespace
}  // namespace orient
