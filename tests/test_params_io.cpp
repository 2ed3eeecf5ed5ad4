// Tests of the parameter reflection tables and their text / JSON forms (params_io.hpp).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <string>

#include "orient/io.hpp"
#include "orient/params_io.hpp"
#include "support.hpp"

namespace fs = std::filesystem;
using namespace orient;

namespace {

/// A file with `content` in this program's temporary directory (removed at exit).
fs::path tempFile(const std::string& name, const std::string& content) {
  static const orient::test::TempDir dir("orient_test_params");
  return dir.write(name, content);
}

template <typename F>
std::string usageErrorOf(F&& f) {
  try {
    f();
  } catch (const UsageError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no UsageError";
  return {};
}

/// Field names declared in `struct NAME {` ... `};` of a header (lines "double|bool|Frame x = ...").
std::vector<std::string> declaredFields(const std::string& header, const std::string& struct_name) {
  std::ifstream in(header);
  std::string line;
  bool inside = false;
  std::vector<std::string> names;
  const std::regex field(R"(^\s*(double|bool|Frame|Ekf21Model)\s+(\w+)\s*=)");
  while (std::getline(in, line)) {
    if (!inside) {
      inside = line.find("struct " + struct_name + " {") != std::string::npos ||
               line.find("struct ORIENT_API " + struct_name + " {") != std::string::npos;
      continue;
    }
    if (line.rfind("};", 0) == 0) break;
    std::smatch m;
    if (std::regex_search(line, m, field)) names.push_back(m[2]);
  }
  return names;
}

bool bitEqual(double a, double b) {
  return std::memcmp(&a, &b, sizeof a) == 0 || (std::isnan(a) && std::isnan(b));
}

}  // namespace

TEST(ParamsIo, TableCoversEveryEkf21Field) {
  const auto& t = ekf21ParamTable();
  // Every field declared in ekf21.hpp must have an entry, in declaration order.
  const auto declared =
      declaredFields(std::string(ORIENT_SOURCE_DIR) + "/include/orient/ekf21.hpp", "Ekf21Params");
  ASSERT_GE(declared.size(), 30u);
  ASSERT_EQ(t.size(), declared.size());
  for (std::size_t i = 0; i < t.size(); ++i) EXPECT_EQ(t[i].name, declared[i]);
  std::set<std::string> names;
  for (const auto& i : t) {
    EXPECT_TRUE(names.insert(i.name).second) << "duplicate " << i.name;
    EXPECT_FALSE(i.description.empty()) << i.name;
    ASSERT_NE(i.get, nullptr);
    ASSERT_NE(i.set, nullptr);
    if (i.kind == ParamKind::Double) {
      EXPECT_FALSE(i.unit.empty()) << i.name;
      EXPECT_LE(i.min, i.max) << i.name;
      // the default must be valid
      const double v = i.get(Ekf21Params{});
      if (std::isnan(v)) {
        EXPECT_TRUE(i.nan_allowed) << i.name;
      } else {
        EXPECT_GE(v, i.min) << i.name;
        EXPECT_LE(v, i.max) << i.name;
      }
    }
  }
  EXPECT_TRUE(names.count("gyr_noise"));
  EXPECT_TRUE(names.count("frame"));
  EXPECT_TRUE(findParam<Ekf21Params>("dip_deg")->nan_allowed);
  EXPECT_EQ(findParam<Ekf21Params>("nope"), nullptr);
  EXPECT_EQ(madgwickParamTable().size(),
            declaredFields(std::string(ORIENT_SOURCE_DIR) + "/include/orient/madgwick.hpp", "MadgwickParams")
                .size());
  EXPECT_EQ(
      mahonyParamTable().size(),
      declaredFields(std::string(ORIENT_SOURCE_DIR) + "/include/orient/mahony.hpp", "MahonyParams").size());
  EXPECT_EQ(madgwickParamTable().size(), 1u);
}

TEST(ParamsIo, SetterWritesTheRightField) {
  // Setting each double field to a distinct valid value must change exactly that field.
  for (const auto& info : ekf21ParamTable()) {
    Ekf21Params p;
    const double before = info.get(p);
    double v = 0;
    if (info.kind == ParamKind::Double) {
      v = std::isnan(before) ? info.min : (before == info.max ? info.min : info.max);
    } else {
      v = before != 0.0 ? 0.0 : 1.0;
    }
    setParamValue(p, info.name, v);
    EXPECT_EQ(info.get(p), v) << info.name;
    for (const auto& other : ekf21ParamTable()) {
      if (other.name == info.name) continue;
      EXPECT_TRUE(bitEqual(other.get(p), other.get(Ekf21Params{}))) << info.name << " changed " << other.name;
    }
  }
}

TEST(ParamsIo, SetParamFromText) {
  Ekf21Params p;
  setParam(p, "gyr_noise", "0.01");
  EXPECT_EQ(p.gyr_noise, 0.01);
  setParam(p, "covariance_inflation", "false");
  EXPECT_FALSE(p.covariance_inflation);
  setParam(p, "covariance_inflation", "1");
  EXPECT_TRUE(p.covariance_inflation);
  setParam(p, "frame", "NED");
  EXPECT_EQ(p.frame, Frame::NED);
  setParam(p, "dip_deg", "64.5");
  EXPECT_EQ(p.dip_deg, 64.5);
  setParam(p, "dip_deg", "nan");
  EXPECT_TRUE(std::isnan(p.dip_deg));
  setParam(p, "field_norm", " 49 ");
  EXPECT_EQ(p.field_norm, 49.0);
  setParam(p, "field_norm", "null");
  EXPECT_TRUE(std::isnan(p.field_norm));
  applyParamAssignment(p, "acc_noise=0.2");
  EXPECT_EQ(p.acc_noise, 0.2);

  MadgwickParams mg;
  setParam(mg, "beta", "0.3");
  EXPECT_EQ(mg.beta, 0.3);
  MahonyParams mh;
  setParam(mh, "ki", "0.01");
  EXPECT_EQ(mh.ki, 0.01);
}

TEST(ParamsIo, ErrorsListNamesAndRanges) {
  Ekf21Params p;
  std::string m = usageErrorOf([&] { setParam(p, "gyro_noise", "1"); });
  EXPECT_NE(m.find("unknown parameter 'gyro_noise'"), std::string::npos) << m;
  EXPECT_NE(m.find("gyr_noise"), std::string::npos) << m;
  EXPECT_NE(m.find("max_dt"), std::string::npos) << m;

  m = usageErrorOf([&] { setParam(p, "gyr_noise", "-1"); });
  EXPECT_NE(m.find("out of range"), std::string::npos) << m;
  EXPECT_NE(m.find("[1e-09, 100]"), std::string::npos) << m;

  m = usageErrorOf([&] { setParam(p, "dip_deg", "95"); });
  EXPECT_NE(m.find("[-90, 90]"), std::string::npos) << m;
  m = usageErrorOf([&] { setParam(p, "gyr_noise", "nan"); });
  EXPECT_NE(m.find("NaN not allowed"), std::string::npos) << m;
  m = usageErrorOf([&] { setParam(p, "gyr_noise", "0.1x"); });
  EXPECT_NE(m.find("not a number"), std::string::npos) << m;
  m = usageErrorOf([&] { setParam(p, "gyr_noise", ""); });
  EXPECT_NE(m.find("not a number"), std::string::npos) << m;
  m = usageErrorOf([&] { setParam(p, "rest_detection", "maybe"); });
  EXPECT_NE(m.find("expected true or false"), std::string::npos) << m;
  m = usageErrorOf([&] { setParam(p, "frame", "xyz"); });
  EXPECT_NE(m.find("enu or ned"), std::string::npos) << m;
  m = usageErrorOf([&] { applyParamAssignment(p, "gyr_noise"); });
  EXPECT_NE(m.find("name=value"), std::string::npos) << m;
  // failed sets leave the value untouched
  EXPECT_EQ(p.gyr_noise, Ekf21Params{}.gyr_noise);
  EXPECT_EQ(p.frame, Frame::ENU);

  MahonyParams mh;
  m = usageErrorOf([&] { setParam(mh, "beta", "1"); });
  EXPECT_NE(m.find("kp, ki"), std::string::npos) << m;
}

TEST(ParamsIo, GetParamStringRoundTrips) {
  Ekf21Params p;
  p.gyr_noise = 0.1 + 0.2;  // not exactly representable as a short decimal
  EXPECT_EQ(getParamString(p, "dip_deg"), "nan");
  EXPECT_EQ(getParamString(p, "frame"), "enu");
  EXPECT_EQ(getParamString(p, "rest_detection"), "true");
  Ekf21Params q;
  for (const auto& info : ekf21ParamTable()) setParam(q, info.name, getParamString(p, info.name));
  for (const auto& info : ekf21ParamTable()) EXPECT_TRUE(bitEqual(info.get(p), info.get(q))) << info.name;
}

TEST(ParamsIo, JsonRoundTripIsBitExact) {
  Ekf21Params p;
  p.gyr_noise = 1.0 / 3.0;
  p.dip_deg = 64.123456789012345;
  p.frame = Frame::NED;
  p.mag_rejection = false;
  const std::string js = paramsToJson(p);
  EXPECT_NE(js.find("\"field_norm\": null"), std::string::npos) << js;
  EXPECT_NE(js.find("\"frame\": \"ned\""), std::string::npos) << js;
  EXPECT_NE(js.find("\"mag_rejection\": false"), std::string::npos) << js;
  const fs::path f = tempFile("p.json", js);
  const Ekf21Params q = loadParamsJson(f.string());
  for (const auto& info : ekf21ParamTable()) EXPECT_TRUE(bitEqual(info.get(p), info.get(q))) << info.name;

  // Defaults print NaN as null and read back as NaN
  const Ekf21Params d = loadParamsJson(tempFile("d.json", paramsToJson(Ekf21Params{})).string());
  EXPECT_TRUE(std::isnan(d.dip_deg));
  EXPECT_TRUE(std::isnan(d.field_norm));

  MahonyParams mh;
  mh.kp = 0.74;
  mh.ki = 0.0012;
  const auto mh2 = loadParamsJson<MahonyParams>(tempFile("m.json", paramsToJson(mh)).string());
  EXPECT_EQ(mh2.kp, 0.74);
  EXPECT_EQ(mh2.ki, 0.0012);
}

TEST(ParamsIo, PresetsAndTheFamilyJson) {
  Ekf21Params p;
  Paper21Params p21;
  p.gyr_noise = 0.5;
  p21.p21_mag_noise = 2.0;
  applyPreset(p, p21, "Paper");
  EXPECT_EQ(p.model, Ekf21Model::Paper21);
  EXPECT_EQ(p.gyr_noise, Ekf21Params{}.gyr_noise);  // a preset starts from the defaults
  EXPECT_EQ(p21.p21_mag_noise, Paper21Params{}.p21_mag_noise);
  EXPECT_FALSE(p.mag_heading_only);
  EXPECT_FALSE(p.rest_detection);
  EXPECT_TRUE(p.covariance_inflation);
  EXPECT_EQ(p.gyr_latency, 0.0);
  applyPreset(p, p21, "default");
  EXPECT_EQ(p.model, Ekf21Model::Compact);
  EXPECT_TRUE(p.mag_heading_only);
  EXPECT_NE(usageErrorOf([&] { applyPreset(p, p21, "vqf"); }).find("presets: default, paper"),
            std::string::npos);

  // the family JSON lists the p21_* fields with the paper21 model only, and reads back bit-exactly
  EXPECT_EQ(paramsToJson(p, p21).find("p21_"), std::string::npos);
  p.model = Ekf21Model::Paper21;
  p21.p21_lin_acc_tau = 1.0 / 7.0;
  const std::string js = paramsToJson(p, p21);
  EXPECT_NE(js.find("\"p21_lin_acc_tau\""), std::string::npos) << js;
  Ekf21Params q;
  Paper21Params q21;
  applyParamsJson(q, q21, tempFile("family.json", js).string());
  EXPECT_EQ(q.model, Ekf21Model::Paper21);
  EXPECT_TRUE(bitEqual(q21.p21_lin_acc_tau, p21.p21_lin_acc_tau));
  EXPECT_NE(paramsToAnnotatedJson(p, p21).find("\"p21_rate_inflation\""), std::string::npos);
  // a refused name changes nothing
  q21.p21_acc_noise = 3.0;
  EXPECT_NE(usageErrorOf([&] {
              applyParamsJsonText(q, q21, R"({"gyr_noise": 0.2, "p21_nope": 1})");
            }).find("p21_nope"),
            std::string::npos);
  EXPECT_EQ(q.gyr_noise, Ekf21Params{}.gyr_noise);
  EXPECT_EQ(q21.p21_acc_noise, 3.0);
}

TEST(ParamsIo, JsonPartialAndStringValues) {
  Ekf21Params p;
  p.acc_noise = 0.7;
  applyParamsJsonText(p, R"({"gyr_noise": 0.02, "dip_deg": "60", "rest_detection": false, "frame": "NED"})");
  EXPECT_EQ(p.gyr_noise, 0.02);
  EXPECT_EQ(p.dip_deg, 60.0);
  EXPECT_FALSE(p.rest_detection);
  EXPECT_EQ(p.frame, Frame::NED);
  EXPECT_EQ(p.acc_noise, 0.7);  // untouched
}

TEST(ParamsIo, JsonErrorsNameTheFile) {
  const fs::path bad_key = tempFile("bad_key.json", R"({"gyr_noise": 0.01, "gyro_bias": 1})");
  std::string m = usageErrorOf([&] { (void)loadParamsJson(bad_key.string()); });
  EXPECT_NE(m.find(bad_key.string()), std::string::npos) << m;
  EXPECT_NE(m.find("gyro_bias"), std::string::npos) << m;
  EXPECT_NE(m.find("valid names"), std::string::npos) << m;

  const fs::path bad_range = tempFile("bad_range.json", R"({"gravity": -3})");
  m = usageErrorOf([&] { (void)loadParamsJson(bad_range.string()); });
  EXPECT_NE(m.find(bad_range.string()), std::string::npos) << m;
  EXPECT_NE(m.find("[0.1, 100]"), std::string::npos) << m;

  const fs::path syntax = tempFile("syntax.json", R"({"gravity": 9.8,)");
  m = usageErrorOf([&] { (void)loadParamsJson(syntax.string()); });
  EXPECT_NE(m.find("not valid JSON"), std::string::npos) << m;

  const fs::path arr = tempFile("arr.json", "[1,2]");
  m = usageErrorOf([&] { (void)loadParamsJson(arr.string()); });
  EXPECT_NE(m.find("JSON object"), std::string::npos) << m;

  const fs::path wrong_type = tempFile("wt.json", R"({"rest_detection": 3})");
  m = usageErrorOf([&] { (void)loadParamsJson(wrong_type.string()); });
  EXPECT_NE(m.find("rest_detection"), std::string::npos) << m;

  const fs::path null_bool = tempFile("nb.json", R"({"frame": null})");
  m = usageErrorOf([&] { (void)loadParamsJson(null_bool.string()); });
  EXPECT_NE(m.find("cannot be null"), std::string::npos) << m;

  const fs::path null_double = tempFile("nd.json", R"({"gyr_noise": null})");
  m = usageErrorOf([&] { (void)loadParamsJson(null_double.string()); });
  EXPECT_NE(m.find("NaN not allowed"), std::string::npos) << m;

  try {
    (void)loadParamsJson("/nonexistent/params.json");
    ADD_FAILURE() << "no IoError";
  } catch (const IoError& e) {
    EXPECT_EQ(e.exit_code(), kExitIo);
    EXPECT_NE(std::string(e.what()).find("/nonexistent/params.json"), std::string::npos);
  }
}

TEST(ParamsIo, AnnotatedJsonHasUnits) {
  const std::string js = paramsToAnnotatedJson(Ekf21Params{});
  const std::string expect =
      "\"gyr_noise\": {\n    \"value\": " + getParamString(Ekf21Params{}, "gyr_noise") +
      ",\n    \"unit\": \"rad/s/√Hz\"";
  EXPECT_NE(js.find(expect), std::string::npos) << js;
  EXPECT_NE(js.find("\"nan_means\": \"estimate\""), std::string::npos);
  EXPECT_NE(js.find("\"choices\""), std::string::npos);
  const std::string mj = paramsToAnnotatedJson(MadgwickParams{});
  EXPECT_NE(mj.find("\"beta\""), std::string::npos);
}
