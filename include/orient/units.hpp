// orient — units found in input files: the unit enums, their parsers (the names the CLI accepts) and
// the factors converting each to the SI units used inside orient (rad/s, m/s², µT, s).
#pragma once

#include <string_view>

#include "orient/export.hpp"

namespace orient {

/// Angular-rate unit found in a file (MilliDegPerSec: millidegrees per second, "mdps").
enum class GyrUnit { RadPerSec, DegPerSec, MilliDegPerSec };
/// Specific-force unit found in a file; G means standard gravity, 1 g = 9.80665 m/s²; MilliG 1e-3 g.
enum class AccUnit { MetrePerSec2, G, MilliG };
/// Magnetic-field unit found in a file: 1 gauss = 100 µT, 1 mG = 0.1 µT, 1 nT = 0.001 µT.
enum class MagUnit { MicroTesla, NanoTesla, Gauss, MilliGauss };
/// Time-stamp unit found in a file.
enum class TimeUnit { Sec, MilliSec, MicroSec, NanoSec };

/// Parse "rad/s" | "deg/s" (also "dps") | "mdps" (also "mdeg/s"). Throws UsageError listing the
/// accepted names.
[[nodiscard]] ORIENT_API GyrUnit parseGyrUnit(std::string_view s);
/// Parse "m/s2" (also "m/s^2", "m/s²", "mps2") | "g" | "mg" (milli-g). Throws UsageError.
[[nodiscard]] ORIENT_API AccUnit parseAccUnit(std::string_view s);
/// Parse "uT" (also "µT") | "nT" | "gauss" (also "G", "Gs") | "mG" (also "mgauss"). Throws UsageError.
[[nodiscard]] ORIENT_API MagUnit parseMagUnit(std::string_view s);
/// Parse "s" | "ms" | "us" (also "µs") | "ns". Throws UsageError.
[[nodiscard]] ORIENT_API TimeUnit parseTimeUnit(std::string_view s);

/// Factor converting a value in the given unit to rad/s.
[[nodiscard]] ORIENT_API double toSiFactor(GyrUnit u) noexcept;
/// Factor converting a value in the given unit to m/s².
[[nodiscard]] ORIENT_API double toSiFactor(AccUnit u) noexcept;
/// Factor converting a value in the given unit to µT.
[[nodiscard]] ORIENT_API double toSiFactor(MagUnit u) noexcept;
/// Factor converting a value in the given unit to s.
[[nodiscard]] ORIENT_API double toSiFactor(TimeUnit u) noexcept;

}  // namespace orient
