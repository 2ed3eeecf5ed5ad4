// orient — units found in input files: parsing their names and the factors to SI (see units.hpp).
#include "orient/units.hpp"

#include <numbers>
#include <string>

#include "orient/errors.hpp"
#include "text_detail.hpp"

namespace orient {

namespace {

[[noreturn]] void badUnit(std::string_view what, std::string_view s, std::string_view accepted) {
  throw UsageError("unknown " + std::string(what) + " unit '" + std::string(s) +
                   "' (accepted: " + std::string(accepted) + ")");
}

}  // namespace

GyrUnit parseGyrUnit(std::string_view s) {
  s = detail::trim(s);
  if (s == "rad/s" || s == "rads") return GyrUnit::RadPerSec;
  if (s == "deg/s" || s == "dps" || s == "degs" || s == "°/s") return GyrUnit::DegPerSec;
  if (s == "mdps" || s == "mdeg/s") return GyrUnit::MilliDegPerSec;
  badUnit("gyroscope", s, "rad/s, deg/s (dps), mdps");
}

AccUnit parseAccUnit(std::string_view s) {
  s = detail::trim(s);
  if (s == "m/s2" || s == "m/s^2" || s == "mps2" || s == "m/s²") return AccUnit::MetrePerSec2;
  if (s == "g" || s == "G") return AccUnit::G;
  if (s == "mg" || s == "mG") return AccUnit::MilliG;
  badUnit("accelerometer", s, "m/s2 (m/s^2), g, mg");
}

MagUnit parseMagUnit(std::string_view s) {
  s = detail::trim(s);
  if (s == "uT" || s == "ut" || s == "µT") return MagUnit::MicroTesla;
  if (s == "nT" || s == "nt") return MagUnit::NanoTesla;
  if (detail::iequals(s, "gauss") || s == "Gs" || s == "G") return MagUnit::Gauss;
  if (s == "mG" || detail::iequals(s, "mgauss") || detail::iequals(s, "milligauss"))
    return MagUnit::MilliGauss;
  badUnit("magnetometer", s, "uT, nT, gauss (G), mG");
}

TimeUnit parseTimeUnit(std::string_view s) {
  s = detail::trim(s);
  if (s == "s") return TimeUnit::Sec;
  if (s == "ms") return TimeUnit::MilliSec;
  if (s == "us" || s == "µs") return TimeUnit::MicroSec;
  if (s == "ns") return TimeUnit::NanoSec;
  badUnit("time", s, "s, ms, us, ns");
}

double toSiFactor(GyrUnit u) noexcept {
  switch (u) {
    case GyrUnit::DegPerSec:
      return std::numbers::pi / 180.0;
    case GyrUnit::MilliDegPerSec:
      return std::numbers::pi / 180.0 * 1e-3;
    case GyrUnit::RadPerSec:
      break;
  }
  return 1.0;
}
double toSiFactor(AccUnit u) noexcept {
  switch (u) {
    case AccUnit::G:
      return 9.80665;
    case AccUnit::MilliG:
      return 9.80665e-3;
    case AccUnit::MetrePerSec2:
      break;
  }
  return 1.0;
}
double toSiFactor(MagUnit u) noexcept {
  switch (u) {
    case MagUnit::NanoTesla:
      return 1e-3;
    case MagUnit::Gauss:
      return 100.0;
    case MagUnit::MilliGauss:
      return 0.1;
    case MagUnit::MicroTesla:
      break;
  }
  return 1.0;
}
double toSiFactor(TimeUnit u) noexcept {
  switch (u) {
    case TimeUnit::MilliSec:
      return 1e-3;
    case TimeUnit::MicroSec:
      return 1e-6;
    case TimeUnit::NanoSec:
      return 1e-9;
    case TimeUnit::Sec:
      break;
  }
  return 1.0;
}

}  // namespace orient
