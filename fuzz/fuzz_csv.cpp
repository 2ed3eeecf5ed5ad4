// libFuzzer target: the streaming CSV reader must either parse or throw orient::Error, never crash
// or hang, on any input (also with forced units, rate mode and column mapping).
#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>

#include "orient/io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  // The first byte selects reader options, the rest is the file.
  const std::uint8_t mode = data[0];
  const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
  orient::CsvReadOptions opts;
  if (mode & 1) opts.rate_hz = 100.0;
  if (mode & 2) opts.gyr_unit = orient::GyrUnit::DegPerSec;
  if (mode & 4) opts.case_insensitive_fallback = true;
  if (mode & 8) opts.delimiter = ';';
  try {
    std::istringstream in(text);
    orient::CsvImuReader reader(in, "fuzz.csv", opts);
    orient::ImuSample s;
    std::size_t n = 0;
    while (reader.next(s)) {
      if (++n > (1u << 20)) break;
    }
  } catch (const orient::Error&) {
  }
  return 0;
}
