// libFuzzer target: the parameters JSON reader must accept a valid file or throw orient::Error
// (naming the problem), never crash; what it accepts must print and read back identically.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "orient/io.hpp"
#include "orient/params_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  orient::Ekf21Params p;
  try {
    orient::applyParamsJsonText(p, text, "fuzz.json");
  } catch (const orient::Error&) {
    return 0;
  }
  orient::Ekf21Params q;
  try {
    orient::applyParamsJsonText(q, orient::paramsToJson(p), "roundtrip.json");
  } catch (const orient::Error&) {
    std::abort();  // what was accepted must read back
  }
  if (orient::paramsToJson(p) != orient::paramsToJson(q)) std::abort();
  return 0;
}
