// orient-filter-rate: the filter-only rate of `orient run` on a recording — the samples read into
// memory first (CSV through CsvImuReader, HDF5 through readBroadImu), then timed: Ekf21d update and
// every value of an output row fetched (quaternion, Euler angles, rate, linear acceleration, field,
// biases), nothing parsed, formatted or written. Prints the best of RUNS passes, wall clock and the
// process's CPU time (the figure to compare on a loaded machine), as seconds and samples/s: the
// yardstick that bench/run_io.sh compares `orient run` with.
//
// Usage: orient-filter-rate FILE [RUNS]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <string>
#include <vector>

#include "orient/ekf21.hpp"
#include "orient/io.hpp"

int main(int argc, char** argv) {
  using namespace orient;
  if (argc < 2) {
    std::fprintf(stderr, "usage: orient-filter-rate FILE [RUNS]\n");
    return 2;
  }
  const std::string path = argv[1];
  const int runs = argc > 2 ? std::max(1, std::atoi(argv[2])) : 3;
  try {
    std::vector<ImuSample> samples;
    const std::string ext = path.size() > 3 ? path.substr(path.find_last_of('.') + 1) : "";
    if (ext == "h5" || ext == "hdf5") {
      samples = readBroadImu(path);
    } else {
      CsvImuReader r(path);
      ImuSample s;
      while (r.next(s)) samples.push_back(s);
    }
    const auto cpuNow = [] {
      timespec ts{};
      clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
      return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
    };
    double best = 1e300, best_cpu = 1e300, sink = 0;
    for (int k = 0; k < runs; ++k) {
      Ekf21d f;
      const double c0 = cpuNow();
      const auto t0 = std::chrono::steady_clock::now();
      double t_prev = 0;
      for (std::size_t i = 0; i < samples.size(); ++i) {
        const ImuSample& s = samples[i];
        const double dt = i == 0 ? 0.0 : s.t - t_prev;
        t_prev = s.t;
        const std::uint32_t flags = s.has_mag ? f.update(s.gyr_body, s.acc_body, s.mag_body, dt)
                                              : f.update(s.gyr_body, s.acc_body, dt);
        const auto q = f.quaternion();
        const auto e = f.eulerRad();
        sink += q.w() + e(2) + f.rate()(0) + f.linAcc()(1) + f.field()(2) + f.gyrBias()(0) + f.accBias()(1) +
                f.magBias()(2) + flags;
      }
      best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      best_cpu = std::min(best_cpu, cpuNow() - c0);
    }
    const double n = static_cast<double>(samples.size());
    std::printf(
        "%zu samples, best of %d: wall %.4f s (%.0f samples/s), cpu %.4f s (%.0f samples/s), checksum %.6g\n",
        samples.size(), runs, best, n / best, best_cpu, n / best_cpu, sink);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "orient-filter-rate: %s\n", e.what());
    return 1;
  }
  return 0;
}
