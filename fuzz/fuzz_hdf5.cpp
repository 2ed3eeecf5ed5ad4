// libFuzzer target: readBroad on arbitrary bytes written to a file must throw orient::Error or
// succeed, never crash. Seed it with a small valid BROAD-layout file (see fuzz/README.md).
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

#include "orient/io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string path = "/tmp/orient_fuzz_" + std::to_string(getpid()) + ".hdf5";
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return 0;
  std::fwrite(data, 1, size, f);
  std::fclose(f);
  try {
    const orient::BroadTrial t = orient::readBroad(path);
    (void)t.size();
  } catch (const orient::Error&) {
  }
  return 0;
}
