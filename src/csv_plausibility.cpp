// orient — plausibility checks of the first seconds of an IMU input (see InputPlausibility in csv.hpp).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include "orient/csv.hpp"

namespace orient {

namespace {

double medianOf(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

std::string num(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g", x);
  return b;
}

template <class Unit>
struct UnitChoice {
  Unit unit;
  const char* name;
};

constexpr std::array<UnitChoice<AccUnit>, 3> kAccUnits{
    {{AccUnit::MetrePerSec2, "m/s2"}, {AccUnit::G, "g"}, {AccUnit::MilliG, "mg"}}};
constexpr std::array<UnitChoice<GyrUnit>, 3> kGyrUnits{
    {{GyrUnit::RadPerSec, "rad/s"}, {GyrUnit::DegPerSec, "deg/s"}, {GyrUnit::MilliDegPerSec, "mdps"}}};
constexpr std::array<UnitChoice<MagUnit>, 4> kMagUnits{{{MagUnit::MicroTesla, "uT"},
                                                        {MagUnit::NanoTesla, "nT"},
                                                        {MagUnit::Gauss, "gauss"},
                                                        {MagUnit::MilliGauss, "mG"}}};
constexpr std::array<UnitChoice<TimeUnit>, 4> kTimeUnits{{{TimeUnit::Sec, "s"},
                                                          {TimeUnit::MilliSec, "ms"},
                                                          {TimeUnit::MicroSec, "us"},
                                                          {TimeUnit::NanoSec, "ns"}}};

template <class Unit, std::size_t N>
const char* unitName(const std::array<UnitChoice<Unit>, N>& units, Unit u) {
  for (const auto& c : units)
    if (c.unit == u) return c.name;
  return "?";
}

// Ranges a reading must fall in to be plausible (SI).
constexpr double kAccLo = 5.0, kAccHi = 15.0;       // median |acc| [m/s²]: gravity ± motion
constexpr double kRateLo = 2.0, kRateHi = 50000.0;  // sampling rate [Hz] of an IMU log
constexpr double kGyrMax = 40.0;                    // [rad/s] ≈ 2300 °/s, above MEMS ranges
constexpr double kGyrStill = 0.1;                   // [rad/s] ≈ 5.7 °/s: |rate| while at rest
constexpr double kMagLo = 10.0, kMagHi = 200.0;     // median |mag| [µT]: Earth 25–65 + offsets
constexpr double kStillAccRel = 0.03;               // per-axis acc std / |acc| in a still window

/// Median of the norms of the finite vectors, and how many there were.
double medianNorm(const std::vector<Vec3<double>>& v, std::size_t* count) {
  std::vector<double> norms;
  for (const auto& x : v)
    if (x.allFinite()) norms.push_back(x.norm());
  *count = norms.size();
  return medianOf(std::move(norms));
}

/// The unit of `units` other than `declared` under which `raw` falls in [lo, hi] (the last such);
/// empty when none does.
template <class Unit, std::size_t N>
std::string unitInRange(const std::array<UnitChoice<Unit>, N>& units, Unit declared, double raw, double lo,
                        double hi) {
  std::string fix;
  for (const auto& c : units) {
    const double si = raw * toSiFactor(c.unit);
    if (c.unit != declared && si >= lo && si <= hi) fix = c.name;
  }
  return fix;
}

/// Median |acc| against gravity (→ --acc-unit).
void checkAcc(double am, std::size_t count, const CsvReadOptions& o, const std::string& over,
              std::vector<InputWarning>& out) {
  if (count < 10 || (am >= kAccLo && am <= kAccHi)) return;
  const std::string fix = unitInRange(kAccUnits, o.acc_unit, am / toSiFactor(o.acc_unit), kAccLo, kAccHi);
  std::string msg = "median |acc|" + over + " is " + num(am) + " m/s² read as " +
                    unitName(kAccUnits, o.acc_unit) + ", but gravity alone gives 9.81 m/s²";
  msg += fix.empty() ? "; the values fit none of m/s2, g, mg (raw sensor counts? scale them first)"
                     : ": the file looks like it is in " + fix + ": --acc-unit " + fix + "?";
  out.push_back({"acc-unit", msg});
}

/// The median time step [s] of the finite positive steps; NaN with fewer than 10 of them.
double medianStep(const std::vector<double>& t) {
  std::vector<double> dts;
  for (std::size_t i = 1; i < t.size(); ++i) {
    const double d = t[i] - t[i - 1];
    if (std::isfinite(d) && d > 0) dts.push_back(d);
  }
  return dts.size() >= 10 ? medianOf(std::move(dts)) : std::numeric_limits<double>::quiet_NaN();
}

/// The median time step `d` [s] gives a sampling rate outside IMU rates: the finding, naming the
/// time unit that gives the rate closest to 200 Hz.
InputWarning timeFinding(double d, const CsvReadOptions& o, const std::string& over) {
  const double raw = d / toSiFactor(o.time_unit);
  std::string fix;
  double fix_rate = 0, best = 1e300;
  for (const auto& c : kTimeUnits) {
    const double r = 1.0 / (raw * toSiFactor(c.unit));
    const double dist = std::abs(std::log(r / 200.0));
    if (c.unit != o.time_unit && r >= kRateLo && r <= kRateHi && dist < best) {
      best = dist;
      fix = c.name;
      fix_rate = r;
    }
  }
  std::string msg = "median time step" + over + " is " + num(raw) + " " + unitName(kTimeUnits, o.time_unit) +
                    ", a sampling rate of " + num(1.0 / d) + " Hz, outside what IMUs log (" + num(kRateLo) +
                    " Hz to " + num(kRateHi / 1000) + " kHz)";
  msg += fix.empty() ? "; check the time column"
                     : "; in " + fix + " it would be " + num(fix_rate) + " Hz: --time-unit " + fix + "?";
  return {"time-unit", msg};
}

/// Median time step against IMU rates (→ --time-unit); returns the sampling interval [s] to use for
/// the still windows (NaN when unknown or implausible).
double checkTime(const std::vector<double>& t, const CsvReadOptions& o, const std::string& over,
                 std::vector<InputWarning>& out) {
  if (o.rate_hz) return 1.0 / *o.rate_hz;
  const double d = medianStep(t);
  if (std::isnan(d)) return d;
  const double rate = 1.0 / d;
  if (rate >= kRateLo && rate <= kRateHi) return d;
  out.push_back(timeFinding(d, o, over));
  return std::numeric_limits<double>::quiet_NaN();
}

/// Mean gyroscope rate [rad/s] over samples [b, b + win) when the accelerometer is still there
/// (per-axis std below kStillAccRel · am); NaN when it is not still or a value is not finite.
double stillWindowRate(const std::vector<Vec3<double>>& acc, const std::vector<Vec3<double>>& gyr,
                       std::size_t b, std::size_t win, double am) {
  Vec3<double> s1 = Vec3<double>::Zero(), s2 = Vec3<double>::Zero(), g1 = Vec3<double>::Zero();
  for (std::size_t i = b; i < b + win; ++i) {
    if (!acc[i].allFinite() || !gyr[i].allFinite()) return std::numeric_limits<double>::quiet_NaN();
    s1 += acc[i];
    s2 += acc[i].cwiseProduct(acc[i]);
    g1 += gyr[i];
  }
  const double w = static_cast<double>(win);
  const Vec3<double> var = (s2 / w - (s1 / w).cwiseProduct(s1 / w)).cwiseMax(0.0);
  if (std::sqrt(var.maxCoeff()) < kStillAccRel * am) return (g1 / w).norm();
  return std::numeric_limits<double>::quiet_NaN();
}

/// Median gyroscope rate over the still windows (about 0.5 s each); NaN with fewer than two.
double stillGyroRate(const std::vector<Vec3<double>>& acc, const std::vector<Vec3<double>>& gyr, double am,
                     double dt_si) {
  std::size_t win = 50;
  if (std::isfinite(dt_si)) win = std::clamp<std::size_t>(static_cast<std::size_t>(0.5 / dt_si), 25, 500);
  std::vector<double> still_rate;
  for (std::size_t b = 0; b + win <= acc.size(); b += win) {
    const double r = stillWindowRate(acc, gyr, b, win, am);
    if (!std::isnan(r)) still_rate.push_back(r);
  }
  return still_rate.size() >= 2 ? medianOf(std::move(still_rate)) : std::numeric_limits<double>::quiet_NaN();
}

/// The largest gyroscope unit, smaller than the declared one, that makes both readings plausible.
std::string gyrFix(double gmax, double gstill, GyrUnit declared) {
  const double fg = toSiFactor(declared);
  for (const auto& c : kGyrUnits) {
    const double k = toSiFactor(c.unit) / fg;
    if (c.unit == declared) continue;
    if (gmax * k <= kGyrMax && (!std::isfinite(gstill) || gstill * k <= kGyrStill) && toSiFactor(c.unit) < fg)
      return c.name;
  }
  return {};
}

/// Gyroscope magnitude while the accelerometer is still, and its maximum, against rad/s (→ --gyr-unit).
void checkGyr(double gmax, double gstill, const CsvReadOptions& o, const std::string& over,
              std::vector<InputWarning>& out) {
  const bool too_fast = gmax > kGyrMax;
  const bool still_moving = std::isfinite(gstill) && gstill > kGyrStill;
  if (!too_fast && !still_moving) return;
  const double fg = toSiFactor(o.gyr_unit);
  const std::string fix = gyrFix(gmax, gstill, o.gyr_unit);
  const char* declared = unitName(kGyrUnits, o.gyr_unit);
  std::string msg;
  if (still_moving)
    msg = "while the accelerometer is still, the gyroscope reads " + num(gstill / fg) + " " + declared +
          " (" + num(gstill * 180 / std::numbers::pi) + " °/s), far above the bias of a sensor at rest";
  if (too_fast)
    msg += std::string(msg.empty() ? "" : "; ") + "the gyroscope reaches " + num(gmax / fg) + " " + declared +
           " (" + num(gmax * 180 / std::numbers::pi) + " °/s), beyond the range of MEMS gyroscopes";
  msg = "gyroscope read as " + std::string(declared) + over + ": " + msg;
  msg += fix.empty() ? "; check --gyr-unit" : ": --gyr-unit " + fix + "?";
  out.push_back({"gyr-unit", msg});
}

/// Median |mag| against the Earth's field (→ --mag-unit).
void checkMag(const std::vector<Vec3<double>>& mag, const CsvReadOptions& o, const std::string& over,
              std::vector<InputWarning>& out) {
  if (mag.size() < 10) return;
  std::size_t count = 0;
  const double med = medianNorm(mag, &count);
  if (count < 10 || (med >= kMagLo && med <= kMagHi)) return;
  const std::string fix = unitInRange(kMagUnits, o.mag_unit, med / toSiFactor(o.mag_unit), kMagLo, kMagHi);
  std::string msg = "median |mag|" + over + " is " + num(med) + " µT read as " +
                    unitName(kMagUnits, o.mag_unit) + ", but the Earth's field is 25-65 µT";
  msg += fix.empty() ? "; the values fit none of uT, nT, gauss, mG (raw counts? scale them first)"
                     : ": the file looks like it is in " + fix + ": --mag-unit " + fix + "?";
  out.push_back({"mag-unit", msg});
}

}  // namespace

InputPlausibility::InputPlausibility(const CsvReadOptions& opts) : opts_(opts) {
  t_.reserve(2000);
  gyr_.reserve(2000);
  acc_.reserve(2000);
}

void InputPlausibility::add(const ImuSample& s) {
  t_.push_back(s.t);
  gyr_.push_back(s.gyr_body);
  acc_.push_back(s.acc_body);
  if (s.has_mag) mag_.push_back(s.mag_body);
}

bool InputPlausibility::ready() const noexcept {
  if (t_.size() >= 2000) return true;
  return t_.size() >= 256 && std::isfinite(t_.back() - t_.front()) && t_.back() - t_.front() >= 3.0;
}

std::vector<InputWarning> InputPlausibility::findings() const {
  std::vector<InputWarning> out;
  const std::size_t n = t_.size();
  if (n < 20) return out;
  const std::string over = " over the first " + std::to_string(n) + " samples";
  std::size_t n_acc = 0;
  const double am = medianNorm(acc_, &n_acc);
  checkAcc(am, n_acc, opts_, over, out);
  const double dt_si = checkTime(t_, opts_, over, out);
  double gmax = 0;
  for (const auto& g : gyr_)
    if (g.allFinite()) gmax = std::max(gmax, g.cwiseAbs().maxCoeff());
  const double gstill =
      n_acc >= 10 && am > 0 ? stillGyroRate(acc_, gyr_, am, dt_si) : std::numeric_limits<double>::quiet_NaN();
  checkGyr(gmax, gstill, opts_, over, out);
  checkMag(mag_, opts_, over, out);
  return out;
}

}  // namespace orient
