// orient — parameter reflection tables and their text / JSON forms (see params_io.hpp).
#include "orient/params_io.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <system_error>
#include <type_traits>

#include "orient/errors.hpp"
#include "text_detail.hpp"

namespace orient {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Table entries. The lambdas are captureless and convert to the plain function pointers of ParamInfoT.
#define ORIENT_PARAM_D(P, field, unit, lo, hi, desc)                                       \
  ParamInfoT<P> {                                                                          \
#field, unit, desc, lo, hi, ParamKind::Double, false,                                  \
        [](const P& p) -> double { return p.field; }, [](P & p, double v) { p.field = v; } \
  }
#define ORIENT_PARAM_NAN(P, field, unit, lo, hi, desc)                                     \
  ParamInfoT<P> {                                                                          \
#field, unit, desc, lo, hi, ParamKind::Double, true,                                   \
        [](const P& p) -> double { return p.field; }, [](P & p, double v) { p.field = v; } \
  }
#define ORIENT_PARAM_B(P, field, desc)                                                                       \
  ParamInfoT<P> {                                                                                            \
#field, "", desc, 0.0, 1.0, ParamKind::Bool, false,                                                      \
        [](const P& p) -> double { return p.field ? 1.0 : 0.0; },                                            \
                                                               [](P & p, double v) { p.field = (v != 0.0); } \
  }

std::vector<ParamInfo> makeEkf21Table() {
  using P = Ekf21Params;
  std::vector<ParamInfo> t = {
      ORIENT_PARAM_D(P, gyr_noise, "rad/s/√Hz", 1e-9, 100.0,
                     "gyroscope white noise density (plus unmodelled scale errors)"),
      ORIENT_PARAM_D(P, gyr_bias_rw, "rad/s/√s", 0.0, 10.0,
                     "random-walk density of the gyroscope bias, eq. (22)"),
      ORIENT_PARAM_D(P, gyr_bias_lambda, "1/s", 0.0, 1000.0,
                     "correlation factor of the gyroscope bias, eq. (4); 0 = pure random walk"),
      ORIENT_PARAM_D(P, gyr_bias_sigma0, "rad/s", 0.0, 100.0,
                     "initial std of the gyroscope bias (no still window)"),
      ORIENT_PARAM_D(P, gyr_range, "rad/s", 0.0, 1e5,
                     "gyroscope full-scale range; 0 = unknown (no saturation check)"),
      ORIENT_PARAM_D(P, gyr_saturated_noise, "rad/s/√Hz", 1e-9, 1000.0,
                     "gyroscope noise density used while an axis is at its range"),
      ORIENT_PARAM_D(P, gyr_latency, "s", 0.0, 1.0,
                     "gyroscope latency: the orientation output is predicted this far ahead along the "
                     "unbiased rate (0 = off, the paper)"),
      ORIENT_PARAM_D(P, acc_noise, "m/s²/√Hz", 1e-9, 1000.0,
                     "accelerometer white noise density plus linear-acceleration allowance"),
      ORIENT_PARAM_D(P, acc_bias_rw, "m/s²/√s", 0.0, 100.0,
                     "random-walk density of the accelerometer bias, eq. (24)"),
      ORIENT_PARAM_D(P, acc_bias_lambda, "1/s", 0.0, 1000.0,
                     "correlation factor of the accelerometer bias, eq. (5)"),
      ORIENT_PARAM_D(P, acc_bias_sigma0, "m/s²", 0.0, 100.0, "initial std of the accelerometer bias"),
      ORIENT_PARAM_D(P, gravity, "m/s²", 0.1, 100.0, "local gravity |g_n|"),
      ORIENT_PARAM_D(P, mag_noise, "µT/√Hz", 1e-9, 1e4,
                     "magnetometer white noise density plus small disturbances"),
      ORIENT_PARAM_D(P, mag_bias_rw, "µT/√s", 0.0, 1e3,
                     "random-walk density of the magnetometer bias x_m, eq. (26)"),
      ORIENT_PARAM_D(P, mag_bias_lambda, "1/s", 0.0, 1000.0,
                     "correlation factor of the magnetometer bias, eq. (6)"),
      ORIENT_PARAM_D(P, mag_bias_sigma0, "µT", 0.0, 1e4,
                     "initial std of x_m (hard iron left after calibration)"),
      ORIENT_PARAM_D(P, gamma, "1", 0.0, 0.999, "weakening factor Γ of eq. (6)"),
      ORIENT_PARAM_NAN(P, dip_deg, "deg", -90.0, 90.0,
                       "dip angle δ of the earth field, eq. (7); null/NaN = estimate"),
      ORIENT_PARAM_NAN(P, field_norm, "µT", 1e-3, 1e5, "norm of the earth field |m_n|; null/NaN = estimate"),
      ORIENT_PARAM_B(P, covariance_inflation, "second step (covariance inflation) on; false = one-step EKF"),
      ORIENT_PARAM_D(P, inflation_gate, "1", 1e-3, 1e9,
                     "NIS above which S is inflated (χ²(3) 99 % quantile = 11.34)"),
      ORIENT_PARAM_B(P, mag_heading_only, "magnetometer corrects heading (and x_m) only, never tilt"),
      ORIENT_PARAM_D(
          P, acc_lowpass_tau, "s", 0.0, 1e3,
          "time constant of the earth-frame low-pass of the specific force before the accelerometer "
          "update; 0 = raw samples (the paper)"),
      ORIENT_PARAM_B(P, rest_detection, "zero-rate updates while the sensor is still"),
      ORIENT_PARAM_D(P, rest_sigmas, "1", 0.0, 1e3,
                     "standard deviations (sensor noise from the initial still window, low-passed, plus "
                     "the bias uncertainty) the low-passed rate and field may deviate while still; 0 = "
                     "rest_gyr_threshold"),
      ORIENT_PARAM_D(P, rest_gyr_threshold, "rad/s", 0.0, 100.0,
                     "|ω| below this counts as still while the sensor's noise is unknown"),
      ORIENT_PARAM_D(P, rest_acc_threshold, "m/s²", 0.0, 1000.0,
                     "|f - mean f| below this for a sample to count as still"),
      ORIENT_PARAM_D(P, rest_time, "s", 0.0, 1e6, "still this long before the zero-rate update starts"),
      ORIENT_PARAM_D(P, rest_filter_tau, "s", 0.0, 1e3,
                     "time constant of the low-pass applied before the still tests"),
      ORIENT_PARAM_B(P, mag_rejection, "skip the magnetometer update when the field's norm or dip is off"),
      ORIENT_PARAM_D(P, mag_norm_tolerance, "1", 0.0, 100.0,
                     "relative deviation of |m - x_m| from |m_n| accepted"),
      ORIENT_PARAM_D(P, mag_dip_tolerance_deg, "deg", 0.0, 180.0,
                     "deviation of the dip from δ still accepted"),
      ORIENT_PARAM_D(P, mag_ref_rw, "µT/√s", 0.0, 1e3,
                     "random walk of the earth field m_n (m_N, m_U states)"),
      ORIENT_PARAM_D(P, mag_accept_time, "s", 0.0, 1e9,
                     "a field off its reference this long becomes the new reference"),
      ORIENT_PARAM_D(P, mag_recovery_time, "s", 0.0, 1e6,
                     "after a disturbance, the field must be back this long"),
      ORIENT_PARAM_D(P, mag_gate_sigmas, "1", 0.0, 1e3,
                     "the gate's field is low-passed until the norm tolerance is this many standard "
                     "deviations of its noise; 0 = raw samples"),
      ORIENT_PARAM_D(P, mag_fit_time, "s", 0.0, 1e6,
                     "blocks of the raw field fitted with a sphere (hard iron and field strength); 0 = off"),
      ORIENT_PARAM_D(P, heading_reset_deg, "deg", 0.0, 180.0,
                     "heading off the undisturbed field by more than this (for heading_reset_time) is "
                     "re-initialised from the field; 0 = never"),
      ORIENT_PARAM_D(P, heading_reset_time, "s", 0.0, 1e6,
                     "how long the heading must be that far off before it is re-initialised"),
      ORIENT_PARAM_D(P, tilt_reset_deg, "deg", 0.0, 180.0,
                     "tilt off the low-passed specific force by more than this (for tilt_reset_time) is "
                     "re-initialised from it; 0 = off"),
      ORIENT_PARAM_D(P, tilt_reset_time, "s", 0.0, 1e6, "see tilt_reset_deg"),
      ORIENT_PARAM_D(P, init_window, "s", 0.0, 1e6, "length of the still window used for initialisation"),
      ORIENT_PARAM_D(P, init_max_wait, "s", 0.0, 1e9, "give up waiting for a still window after this long"),
      ORIENT_PARAM_D(P, init_tilt_sigma_deg, "deg", 0.0, 180.0,
                     "initial std of roll/pitch when starting in motion"),
      ORIENT_PARAM_D(P, init_heading_sigma_deg, "deg", 0.0, 180.0,
                     "initial std of heading when starting in motion"),
      ORIENT_PARAM_D(P, gap_periods, "1", 1.0, 1e9,
                     "a dt above this many running-mean sample periods is flagged as a gap"),
      ORIENT_PARAM_D(P, max_dt, "s", 1e-9, 1e9,
                     "a gap longer than this is not measured: orientation variance grows by "
                     "(gap_rate_sigma·dt)², biases and field kept"),
      ORIENT_PARAM_D(P, gap_rate_sigma, "rad/s", 0.0, 1e3,
                     "std of the unmeasured rate change over a gap longer than max_dt"),
      ParamInfo{"frame", "", "earth frame of the orientation output: \"enu\" or \"ned\"", 0.0, 1.0,
                ParamKind::Frame, false,
                [](const P& p) -> double { return p.frame == Frame::NED ? 1.0 : 0.0; },
                [](P& p, double v) { p.frame = (v != 0.0) ? Frame::NED : Frame::ENU; }},
      ParamInfo{"model", "",
                "filter model: \"compact\" (Ekf21, 14-state covariance) or \"paper21\" (Paper21, the full "
                "21-state model; its own noise parameters are the p21_* ones)",
                0.0, 1.0, ParamKind::Model, false,
                [](const P& p) -> double { return p.model == Ekf21Model::Paper21 ? 1.0 : 0.0; },
                [](P& p, double v) { p.model = (v != 0.0) ? Ekf21Model::Paper21 : Ekf21Model::Compact; }},
  };
  return t;
}

std::vector<ParamInfoT<Paper21Params>> makePaper21Table() {
  using P = Paper21Params;
  return {
      ORIENT_PARAM_D(P, p21_gyr_noise, "rad/s/√Hz", 1e-9, 100.0,
                     "paper21: gyroscope white noise density v_g"),
      ORIENT_PARAM_D(P, p21_rate_noise, "rad/s²/√Hz", 1e-9, 1e6,
                     "paper21: density of the angular acceleration driving the rate state ω"),
      ORIENT_PARAM_D(P, p21_acc_noise, "m/s²/√Hz", 1e-9, 1000.0,
                     "paper21: accelerometer white noise density v_a"),
      ORIENT_PARAM_D(P, p21_lin_acc_sigma, "m/s²", 0.0, 1000.0,
                     "paper21: stationary std of the earth-frame linear acceleration a (Gauss–Markov)"),
      ORIENT_PARAM_D(P, p21_lin_acc_tau, "s", 0.0, 1e6,
                     "paper21: correlation time of a (1/λ); 0 = random walk of density p21_lin_acc_sigma"),
      ORIENT_PARAM_D(P, p21_mag_noise, "µT/√Hz", 1e-9, 1e4, "paper21: magnetometer white noise density v_m"),
      ORIENT_PARAM_D(P, p21_field_rw, "µT/√s", 0.0, 1e3, "paper21: random walk of the earth field state m"),
      ORIENT_PARAM_B(P, p21_rate_inflation,
                     "paper21: second step on the gyroscope inflates the prior of ω (state side)"),
  };
}

std::vector<ParamInfoT<MadgwickParams>> makeMadgwickTable() {
  using P = MadgwickParams;
  return {ORIENT_PARAM_D(P, beta, "rad/s", 0.0, 100.0, "gradient-descent gain β (corrective rate ≈ 2β)")};
}

std::vector<ParamInfoT<MahonyParams>> makeMahonyTable() {
  using P = MahonyParams;
  return {
      ORIENT_PARAM_D(P, kp, "rad/s", 0.0, 1000.0, "proportional gain per unit direction error"),
      ORIENT_PARAM_D(P, ki, "rad/s²", 0.0, 1000.0,
                     "integral (gyroscope-bias) gain per unit direction error; 0 disables bias learning")};
}

#undef ORIENT_PARAM_D
#undef ORIENT_PARAM_NAN
#undef ORIENT_PARAM_B

using detail::lower;
using detail::trim;

/// Shortest round-trip text of a double ("nan", "inf", "-inf" for non-finite values).
std::string formatDouble(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string rangeText(double lo, double hi) {
  std::string s = "[";
  s.append(formatDouble(lo)).append(", ").append(formatDouble(hi)).append("]");
  return s;
}

template <typename P>
const ParamInfoT<P>& requireParam(std::string_view name) {
  const ParamInfoT<P>* info = findParam<P>(name);
  if (info == nullptr) {
    std::string msg = "unknown parameter '";
    msg.append(name).append("'; valid names: ").append(paramNames<P>());
    throw UsageError(msg);
  }
  return *info;
}

template <typename P>
void checkedSet(P& p, const ParamInfoT<P>& info, double v) {
  switch (info.kind) {
    case ParamKind::Double:
      if (std::isnan(v)) {
        if (!info.nan_allowed) {
          std::string msg = "parameter '";
          msg.append(info.name).append("' must be a number in ").append(rangeText(info.min, info.max));
          msg.append(" (NaN not allowed)");
          throw UsageError(msg);
        }
      } else if (!(v >= info.min && v <= info.max)) {
        std::string msg = "parameter '";
        msg.append(info.name).append("' = ").append(formatDouble(v)).append(" is out of range; valid range ");
        msg.append(rangeText(info.min, info.max));
        if (!info.unit.empty() && info.unit != "1") msg.append(" ").append(info.unit);
        if (info.nan_allowed) msg.append(", or nan/null to estimate it");
        throw UsageError(msg);
      }
      break;
    case ParamKind::Bool:
    case ParamKind::Frame:
    case ParamKind::Model:
      if (v != 0.0 && v != 1.0) {
        std::string msg = "parameter '";
        msg.append(info.name).append("' = ").append(formatDouble(v)).append(": expected 0 or 1");
        throw UsageError(msg);
      }
      break;
  }
  info.set(p, v);
}

template <typename P>
double parseValue(const ParamInfoT<P>& info, std::string_view text) {
  const std::string_view s = trim(text);
  const std::string l = lower(s);
  switch (info.kind) {
    case ParamKind::Bool:
      if (l == "true" || l == "1" || l == "yes" || l == "on") return 1.0;
      if (l == "false" || l == "0" || l == "no" || l == "off") return 0.0;
      {
        std::string msg = "parameter '";
        msg.append(info.name).append("': '").append(s).append("' is not a bool; expected true or false");
        throw UsageError(msg);
      }
    case ParamKind::Frame:
      if (l == "enu") return 0.0;
      if (l == "ned") return 1.0;
      {
        std::string msg = "parameter '";
        msg.append(info.name).append("': '").append(s).append("' is not a frame; expected enu or ned");
        throw UsageError(msg);
      }
    case ParamKind::Model:
      if (l == "compact") return 0.0;
      if (l == "paper21") return 1.0;
      {
        std::string msg = "parameter '";
        msg.append(info.name).append("': '").append(s).append(
            "' is not a model; expected compact or paper21");
        throw UsageError(msg);
      }
    case ParamKind::Double:
      break;
  }
  if (l == "null") return kNaN;
  double v = 0;
  std::string_view num = s;
  if (!num.empty() && num.front() == '+') num.remove_prefix(1);
  const auto r = std::from_chars(num.data(), num.data() + num.size(), v);
  if (num.empty() || r.ec == std::errc::invalid_argument || r.ptr != num.data() + num.size()) {
    std::string msg = "parameter '";
    msg.append(info.name).append("': '").append(s).append("' is not a number; valid range ");
    msg.append(rangeText(info.min, info.max));
    throw UsageError(msg);
  }
  if (r.ec == std::errc::result_out_of_range) {
    std::string msg = "parameter '";
    msg.append(info.name).append("': '").append(s).append("' is out of range; valid range ");
    msg.append(rangeText(info.min, info.max));
    throw UsageError(msg);
  }
  return v;
}

template <typename P>
nlohmann::ordered_json valueJson(const ParamInfoT<P>& info, const P& p) {
  const double v = info.get(p);
  switch (info.kind) {
    case ParamKind::Bool:
      return v != 0.0;
    case ParamKind::Frame:
      return v != 0.0 ? "ned" : "enu";
    case ParamKind::Model:
      return v != 0.0 ? "paper21" : "compact";
    case ParamKind::Double:
      break;
  }
  if (!std::isfinite(v)) return nullptr;
  return v;
}

template <typename P>
void setParamImpl(P& p, std::string_view name, std::string_view value) {
  const auto& info = requireParam<P>(name);
  checkedSet(p, info, parseValue(info, value));
}

template <typename P>
nlohmann::ordered_json plainObject(const P& p) {
  nlohmann::ordered_json j = nlohmann::ordered_json::object();
  for (const auto& info : paramTable<P>()) j[info.name] = valueJson(info, p);
  return j;
}

std::string dumpObject(const nlohmann::ordered_json& j) {
  std::string out = j.dump(2);
  out.push_back('\n');
  return out;
}

template <typename P>
std::string toJsonImpl(const P& p) {
  return dumpObject(plainObject(p));
}

template <typename P>
nlohmann::ordered_json annotatedObject(const P& p) {
  nlohmann::ordered_json j = nlohmann::ordered_json::object();
  for (const auto& info : paramTable<P>()) {
    nlohmann::ordered_json e = nlohmann::ordered_json::object();
    e["value"] = valueJson(info, p);
    e["unit"] = info.unit;
    e["description"] = info.description;
    if (info.kind == ParamKind::Double) {
      e["min"] = std::isfinite(info.min) ? nlohmann::ordered_json(info.min) : nlohmann::ordered_json(nullptr);
      e["max"] = std::isfinite(info.max) ? nlohmann::ordered_json(info.max) : nlohmann::ordered_json(nullptr);
      if (info.nan_allowed) e["nan_means"] = "estimate";
    } else if (info.kind == ParamKind::Bool) {
      e["type"] = "bool";
    } else if (info.kind == ParamKind::Model) {
      e["type"] = "model";
      e["choices"] = {"compact", "paper21"};
    } else {
      e["type"] = "frame";
      e["choices"] = {"enu", "ned"};
    }
    j[info.name] = std::move(e);
  }
  return j;
}

/// The Ekf21 family's object: the Ekf21Params fields, then the p21_* fields when the model is paper21
/// (they have no effect on the compact model).
template <typename Fn>
nlohmann::ordered_json familyObject(const Ekf21Params& p, const Paper21Params& p21, Fn object) {
  nlohmann::ordered_json j = object(p);
  if (p.model == Ekf21Model::Paper21) {
    const nlohmann::ordered_json extra = object(p21);
    for (const auto& [key, value] : extra.items()) j[key] = value;
  }
  return j;
}

}  // namespace

const std::vector<ParamInfo>& ekf21ParamTable() {
  static const std::vector<ParamInfo> table = makeEkf21Table();
  return table;
}
const std::vector<ParamInfoT<MadgwickParams>>& madgwickParamTable() {
  static const std::vector<ParamInfoT<MadgwickParams>> table = makeMadgwickTable();
  return table;
}
const std::vector<ParamInfoT<MahonyParams>>& mahonyParamTable() {
  static const std::vector<ParamInfoT<MahonyParams>> table = makeMahonyTable();
  return table;
}
const std::vector<ParamInfoT<Paper21Params>>& paper21ParamTable() {
  static const std::vector<ParamInfoT<Paper21Params>> table = makePaper21Table();
  return table;
}

template <typename P>
const std::vector<ParamInfoT<P>>& paramTable() {
  if constexpr (std::is_same_v<P, Ekf21Params>) {
    return ekf21ParamTable();
  } else if constexpr (std::is_same_v<P, MadgwickParams>) {
    return madgwickParamTable();
  } else if constexpr (std::is_same_v<P, Paper21Params>) {
    return paper21ParamTable();
  } else {
    static_assert(std::is_same_v<P, MahonyParams>, "no parameter table for this type");
    return mahonyParamTable();
  }
}

template <typename P>
const ParamInfoT<P>* findParam(std::string_view name) {
  const auto& t = paramTable<P>();
  const auto it = std::find_if(t.begin(), t.end(), [&](const ParamInfoT<P>& i) { return i.name == name; });
  return it == t.end() ? nullptr : &*it;
}

template <typename P>
std::string paramNames() {
  std::string s;
  for (const auto& info : paramTable<P>()) {
    if (!s.empty()) s.append(", ");
    s.append(info.name);
  }
  return s;
}

void setParam(Ekf21Params& p, std::string_view name, std::string_view value) { setParamImpl(p, name, value); }
void setParam(MadgwickParams& p, std::string_view name, std::string_view value) {
  setParamImpl(p, name, value);
}
void setParam(MahonyParams& p, std::string_view name, std::string_view value) {
  setParamImpl(p, name, value);
}
void setParam(Paper21Params& p, std::string_view name, std::string_view value) {
  setParamImpl(p, name, value);
}

void applyFilterAssignment(Ekf21Params& p, Paper21Params& p21, std::string_view assignment) {
  const auto eq = assignment.find('=');
  const std::string_view name = trim(assignment.substr(0, eq == std::string_view::npos ? 0 : eq));
  if (eq != std::string_view::npos && name.starts_with("p21_")) {
    applyParamAssignment(p21, assignment);
  } else {
    applyParamAssignment(p, assignment);
  }
}

template <typename P>
void setParamValue(P& p, std::string_view name, double value) {
  checkedSet(p, requireParam<P>(name), value);
}

template <typename P>
std::string getParamString(const P& p, std::string_view name) {
  const auto& info = requireParam<P>(name);
  const double v = info.get(p);
  switch (info.kind) {
    case ParamKind::Bool:
      return v != 0.0 ? "true" : "false";
    case ParamKind::Frame:
      return v != 0.0 ? "ned" : "enu";
    case ParamKind::Model:
      return v != 0.0 ? "paper21" : "compact";
    case ParamKind::Double:
      break;
  }
  return formatDouble(v);
}

template <typename P>
void applyParamAssignment(P& p, std::string_view assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string_view::npos) {
    std::string msg = "expected name=value, got '";
    msg.append(assignment).append("'; valid names: ").append(paramNames<P>());
    throw UsageError(msg);
  }
  setParamImpl(p, trim(assignment.substr(0, eq)), assignment.substr(eq + 1));
}

static std::string paramMsg(const std::string& key, std::string_view what) {
  std::string msg = "parameter '";
  msg.append(key).append(what);
  return msg;
}

namespace {

/// The parameter file's text as a JSON object; UsageError prefixed with `display_name` otherwise.
nlohmann::json parseParamsObject(std::string_view json_text, std::string_view display_name) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(json_text.begin(), json_text.end());
  } catch (const nlohmann::json::exception& e) {
    // parse_error, and also out_of_range for a number too large for a double ("1e999"; found by
    // fuzz_params_json, tests/test_fuzz_regressions.cpp)
    std::string msg(display_name);
    msg.append(": not valid JSON: ").append(e.what());
    throw UsageError(msg);
  }
  if (!j.is_object()) {
    std::string msg(display_name);
    msg.append(": expected a JSON object {\"name\": value, ...}");
    throw UsageError(msg);
  }
  return j;
}

}  // namespace

template <typename P>
void applyParamsJsonText(P& p, std::string_view json_text, std::string_view display_name) {
  const nlohmann::json j = parseParamsObject(json_text, display_name);
  P result = p;
  for (const auto& [key, value] : j.items()) {
    const ParamInfoT<P>* info = findParam<P>(key);
    try {
      if (info == nullptr) {
        requireParam<P>(key);  // throws with the list of valid names
      }
      double v = 0;
      if (value.is_null()) {
        v = kNaN;
        if (info->kind != ParamKind::Double) throw UsageError(paramMsg(key, "' cannot be null"));
      } else if (value.is_boolean()) {
        if (info->kind != ParamKind::Bool) throw UsageError(paramMsg(key, "': a bool is not valid here"));
        v = value.template get<bool>() ? 1.0 : 0.0;
      } else if (value.is_number()) {
        if (info->kind == ParamKind::Frame) throw UsageError(paramMsg(key, "': expected \"enu\" or \"ned\""));
        if (info->kind == ParamKind::Model) {
          throw UsageError(paramMsg(key, "': expected \"compact\" or \"paper21\""));
        }
        v = value.template get<double>();
      } else if (value.is_string()) {
        v = parseValue(*info, value.template get<std::string>());
      } else {
        throw UsageError(paramMsg(key, "': expected a number, bool, string or null"));
      }
      checkedSet(result, *info, v);
    } catch (const UsageError& e) {
      std::string msg(display_name);
      msg.append(": ").append(e.what());
      throw UsageError(msg);
    }
  }
  p = result;
}

namespace {

std::string readParamsFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path, "cannot open parameter file");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw IoError(path, "read failed");
  return ss.str();
}

}  // namespace

template <typename P>
void applyParamsJson(P& p, const std::string& path) {
  applyParamsJsonText(p, readParamsFile(path), path);
}

template <typename P>
P loadParamsJson(const std::string& path) {
  P p{};
  applyParamsJson(p, path);
  return p;
}

std::string paramsToJson(const Ekf21Params& p) { return toJsonImpl(p); }
std::string paramsToJson(const MadgwickParams& p) { return toJsonImpl(p); }
std::string paramsToJson(const MahonyParams& p) { return toJsonImpl(p); }
std::string paramsToJson(const Paper21Params& p) { return toJsonImpl(p); }

template <typename P>
std::string paramsToAnnotatedJson(const P& p) {
  return dumpObject(annotatedObject(p));
}

std::string paramsToJson(const Ekf21Params& p, const Paper21Params& p21) {
  return dumpObject(familyObject(p, p21, [](const auto& x) { return plainObject(x); }));
}

std::string paramsToAnnotatedJson(const Ekf21Params& p, const Paper21Params& p21) {
  return dumpObject(familyObject(p, p21, [](const auto& x) { return annotatedObject(x); }));
}

void applyParamsJsonText(Ekf21Params& p, Paper21Params& p21, std::string_view json_text,
                         std::string_view display_name) {
  const nlohmann::json j = parseParamsObject(json_text, display_name);
  nlohmann::json own = nlohmann::json::object();
  nlohmann::json paper = nlohmann::json::object();
  for (const auto& [key, value] : j.items()) (key.starts_with("p21_") ? paper : own)[key] = value;
  Ekf21Params p_new = p;
  Paper21Params p21_new = p21;
  applyParamsJsonText(p_new, own.dump(), display_name);
  applyParamsJsonText(p21_new, paper.dump(), display_name);
  p = p_new;
  p21 = p21_new;
}

void applyParamsJson(Ekf21Params& p, Paper21Params& p21, const std::string& path) {
  applyParamsJsonText(p, p21, readParamsFile(path), path);
}

const std::vector<std::string>& presetNames() {
  static const std::vector<std::string> names = {"default", "paper"};
  return names;
}

void applyPreset(Ekf21Params& p, Paper21Params& p21, std::string_view name) {
  const std::string n = lower(trim(name));
  if (n != "default" && n != "paper") {
    std::string msg = "unknown preset '";
    msg.append(name).append("'; presets: default, paper");
    throw UsageError(msg);
  }
  p = Ekf21Params();
  p21 = Paper21Params();
  if (n == "default") return;
  // The model and the two-step update of the paper.
  p.model = Ekf21Model::Paper21;
  p.covariance_inflation = true;
  // Every addition beyond the paper off: the magnetometer corrects tilt too (eq. 28 as written), no
  // output latency prediction, raw accelerometer samples, no zero-rate updates, no magnetometer
  // rejection (and so no field re-referencing), no heading or tilt re-acquisition.
  p.mag_heading_only = false;
  p.gyr_latency = 0.0;
  p.acc_lowpass_tau = 0.0;
  p.rest_detection = false;
  p.mag_rejection = false;
  p.heading_reset_deg = 0.0;
  p.tilt_reset_deg = 0.0;
}

#define ORIENT_INSTANTIATE(P)                                                   \
  template const std::vector<ParamInfoT<P>>& paramTable<P>();                   \
  template const ParamInfoT<P>* findParam<P>(std::string_view);                 \
  template std::string paramNames<P>();                                         \
  template void setParamValue<P>(P&, std::string_view, double);                 \
  template std::string getParamString<P>(const P&, std::string_view);           \
  template void applyParamAssignment<P>(P&, std::string_view);                  \
  template P loadParamsJson<P>(const std::string&);                             \
  template void applyParamsJson<P>(P&, const std::string&);                     \
  template void applyParamsJsonText<P>(P&, std::string_view, std::string_view); \
  template std::string paramsToAnnotatedJson<P>(const P&);

ORIENT_INSTANTIATE(Ekf21Params)
ORIENT_INSTANTIATE(MadgwickParams)
ORIENT_INSTANTIATE(MahonyParams)
ORIENT_INSTANTIATE(Paper21Params)
#undef ORIENT_INSTANTIATE

}  // namespace orient
