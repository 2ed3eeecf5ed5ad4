// libFuzzer target: readBroadInProcess on arbitrary bytes written to a file must throw
// orient::Error or succeed, never crash. In-process (not readBroad(), which forks a reader) so that
// libFuzzer sees the coverage; run it with -fork=1 -ignore_crashes=1 to go on past the known
// libhdf5 crash (fuzz/README.md). Seed it with a small valid BROAD-layout file.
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
    const orient::BroadTrial t = orient::readBroadInProcess(path);
    (void)t.size();
  } catch (const orient::Error&) {
  }
  return 0;
}
