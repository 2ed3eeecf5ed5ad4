// orient-paper21-replay: runs Paper21 (the full 21-state model) over a recorded CSV, sample by
// sample, for instruction counts under callgrind and for comparing outputs between two builds.
//
//   orient-paper21-replay FILE.csv [double|float] [PASSES] [DUMP]
//
// FILE.csv is read with CsvImuReader (SI units, a header as in data/broad_excerpt.csv) into memory
// first, so that a profile of the filter holds the filter alone: under
// `valgrind --tool=callgrind --toggle-collect='*runPasses*'` the count is the filter's, and the
// inclusive count of Paper21::update divided by the samples run (printed) is the cost per sample.
// PASSES (default 1) repeats the recording, the filter reset between passes. DUMP, if given, gets
// per sample the quaternion, the state and the diagonal of the covariance as text (17 significant
// digits), for a difference against another build's dump.
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <vector>

#include "orient/csv.hpp"
#include "orient/paper21.hpp"

namespace {

using namespace orient;

struct Recording {
  std::vector<ImuSample> samples;
};

template <typename T>
__attribute__((noinline)) std::uint64_t runPasses(const Recording& rec, int passes, std::FILE* dump) {
  Paper21<T> f;
  std::uint64_t flags_or = 0;
  for (int p = 0; p < passes; ++p) {
    f.reset();
    double t_prev = 0.0;
    for (std::size_t i = 0; i < rec.samples.size(); ++i) {
      const ImuSample& s = rec.samples[i];
      const T dt = i == 0 ? T(0) : T(s.t - t_prev);
      t_prev = s.t;
      flags_or |= f.update(s.gyr_body.cast<T>(), s.acc_body.cast<T>(), s.mag_body.cast<T>(), dt);
      if (dump != nullptr) {
        const auto q = f.quaternion();
        std::fprintf(dump, "%zu %.17g %.17g %.17g %.17g", i, double(q.w()), double(q.x()), double(q.y()),
                     double(q.z()));
        const auto x = f.state21();
        for (int k = 3; k < 21; ++k) std::fprintf(dump, " %.17g", double(x(k)));
        for (int k = 0; k < 21; ++k) std::fprintf(dump, " %.17g", double(f.covariance21()(k, k)));
        std::fprintf(dump, " %u\n", unsigned(f.flags()));
      }
    }
  }
  const auto q = f.quaternion();
  std::printf("last q = [%.12f %.12f %.12f %.12f]\n", double(q.w()), double(q.x()), double(q.y()),
              double(q.z()));
  return flags_or;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s FILE.csv [double|float] [PASSES] [DUMP]\n", argv[0]);
    return 2;
  }
  try {
    Recording rec;
    CsvImuReader reader{std::string(argv[1])};
    ImuSample s;
    while (reader.next(s)) rec.samples.push_back(s);
    const std::string type = argc > 2 ? argv[2] : "double";
    const int passes = argc > 3 ? std::atoi(argv[3]) : 1;
    std::FILE* dump = nullptr;
    if (argc > 4) {
      dump = std::fopen(argv[4], "w");
      if (dump == nullptr) {
        std::fprintf(stderr, "%s: cannot write %s\n", argv[0], argv[4]);
        return 4;
      }
    }
    if (type != "double" && type != "float") {
      std::fprintf(stderr, "%s: type must be double or float, not %s\n", argv[0], type.c_str());
      return 2;
    }
    const std::uint64_t flags =
        type == "double" ? runPasses<double>(rec, passes, dump) : runPasses<float>(rec, passes, dump);
    if (dump != nullptr) std::fclose(dump);
    std::printf("%zu samples x %d passes = %zu updates (%s), flags seen 0x%llx\n", rec.samples.size(), passes,
                rec.samples.size() * std::size_t(passes), type.c_str(),
                static_cast<unsigned long long>(flags));
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", argv[0], e.what());
    return 3;
  }
}
