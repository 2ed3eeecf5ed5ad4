// orient-bench: time per sample of the filters over a realistic simulated recording.
//
// The recording (simScenario("brisk"): 120 s at 100 Hz, motion up to 150 °/s with rests, gyroscope
// bias, hard-iron offset) is simulated once, before any timing, and converted to the filter's
// scalar type. In the per-sample benchmarks one iteration is one sample: the loop cycles through
// the recording, and at the end of each pass the filter is reset so that every pass sees the same
// recording from its start (initialisation included), as a real run would. The reported time is
// therefore the mean cost of one sample. The batch benchmark runs updateBatch() over the whole
// recording per iteration and reports the counter ns_per_sample (CPU time per sample; also
// wall_ns_per_sample). On a loaded machine compare the CPU column, not the wall-clock one. The
// ekf21/smooth/* benchmarks time offline smoothing (Ekf21Smoother) over the same recording the same way.
//
// The */real9d/*, */real6d/* benchmarks run the same way over a real recording,
// data/broad_excerpt.csv (17,143 samples of a BROAD trial at 286 Hz; another file with the same
// columns via ORIENT_BENCH_CSV=path), read with the library's CSV reader as `orient run` reads
// it, with each sample's dt from the time stamps (0 for the first). */magdist9d/* run the
// simulated scenario "magdist" (a 20 µT disturbance for 20 s) and */fast9d/* a simulated fast
// recording (up to 600 °/s, 286 Hz, no rests). All of these fetch the quaternion after every
// sample (included in the time), as a user of the estimate does.
//
// Usage: orient-bench [--benchmark_filter=REGEX] [--benchmark_format=json]
//        [--benchmark_repetitions=5 --benchmark_report_aggregates_only=true]
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <ctime>
#include <exception>
#include <string>
#include <vector>

#include "orient/ekf21.hpp"
#include "orient/ekf21_smoother.hpp"
#include "orient/io.hpp"
#include "orient/madgwick.hpp"
#include "orient/mahony.hpp"
#include "orient/paper21.hpp"
#include "orient/simulate.hpp"

namespace {

using namespace orient;

/// The recording in the filter's scalar type, plus flat row-major copies for the batch call.
template <typename T>
struct Recording {
  std::vector<Vec3<T>> gyr, acc, mag;
  std::vector<T> gyr_flat, acc_flat, mag_flat;
  T dt = T(0);
  std::size_t size() const { return gyr.size(); }
};

const SimResult& simulation() {
  static const SimResult sim = simulate(simScenario("brisk"));
  return sim;
}

template <typename T>
const Recording<T>& recording() {
  static const Recording<T> rec = [] {
    const SimResult& sim = simulation();
    Recording<T> r;
    r.dt = T(1.0 / sim.config.rate_hz);
    for (const SimSample& s : sim.imu) {
      r.gyr.push_back(s.gyr_body.cast<T>());
      r.acc.push_back(s.acc_body.cast<T>());
      r.mag.push_back(s.mag_body.cast<T>());
      for (int k = 0; k < 3; ++k) {
        r.gyr_flat.push_back(T(s.gyr_body(k)));
        r.acc_flat.push_back(T(s.acc_body(k)));
        r.mag_flat.push_back(T(s.mag_body(k)));
      }
    }
    return r;
  }();
  return rec;
}

/// CPU time of the calling thread, ns.
double threadCpuNs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return double(ts.tv_sec) * 1e9 + double(ts.tv_nsec);
}

/// Counters of a benchmark that runs n samples per iteration since t0 / cpu0: CPU time per sample
/// (comparable with the CPU column of the per-sample benchmarks) and wall time per sample.
void perSampleCounters(benchmark::State& state, std::size_t n, std::chrono::steady_clock::time_point t0,
                       double cpu0) {
  const double cpu = threadCpuNs() - cpu0;
  const double ns = std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count();
  const double samples = double(n) * double(state.iterations());
  state.counters["ns_per_sample"] = benchmark::Counter(cpu / samples);
  state.counters["wall_ns_per_sample"] = benchmark::Counter(ns / samples);
  state.SetItemsProcessed(static_cast<std::int64_t>(samples));
  state.SetLabel(std::to_string(n) + " samples/iteration");
}

template <typename T>
void setSampleCounters(benchmark::State& state) {
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
  state.SetLabel(std::to_string(recording<T>().size()) + " samples/pass");
}

template <typename T, bool kMag>
void BM_Ekf21Update(benchmark::State& state) {
  const Recording<T>& rec = recording<T>();
  Ekf21<T> f;
  std::size_t i = 0;
  for (auto _ : state) {
    std::uint32_t flags;
    if constexpr (kMag) {
      flags = f.update(rec.gyr[i], rec.acc[i], rec.mag[i], rec.dt);
    } else {
      flags = f.update(rec.gyr[i], rec.acc[i], rec.dt);
    }
    benchmark::DoNotOptimize(flags);
    if (++i == rec.size()) {
      i = 0;
      f.reset();
    }
  }
  benchmark::DoNotOptimize(f.quaternion());
  setSampleCounters<T>(state);
}

template <typename Filter, typename T>
void BM_Baseline9d(benchmark::State& state) {
  const Recording<T>& rec = recording<T>();
  Filter f;
  std::size_t i = 0;
  for (auto _ : state) {
    f.update(rec.gyr[i], rec.acc[i], rec.mag[i], rec.dt);
    benchmark::DoNotOptimize(f);
    if (++i == rec.size()) {
      i = 0;
      f.reset();
    }
  }
  benchmark::DoNotOptimize(f.quaternion());
  setSampleCounters<T>(state);
}

template <typename T>
void BM_Ekf21Batch(benchmark::State& state) {
  const Recording<T>& rec = recording<T>();
  const std::size_t n = rec.size();
  std::vector<T> quat(4 * n);
  std::vector<std::uint32_t> flags(n);
  Ekf21BatchInput<T> in;
  in.gyr_body = rec.gyr_flat;
  in.acc_body = rec.acc_flat;
  in.mag_body = rec.mag_flat;
  in.dt = rec.dt;
  Ekf21BatchOutput<T> out;
  out.quat = quat;
  out.flags = flags;
  const auto t0 = std::chrono::steady_clock::now();
  const double cpu0 = threadCpuNs();
  for (auto _ : state) {
    Ekf21<T> f;
    f.updateBatch(in, out);
    benchmark::DoNotOptimize(quat.data());
    benchmark::ClobberMemory();
  }
  perSampleCounters(state, n, t0, cpu0);
}

/// Offline smoothing over the same recording, timed like BM_Ekf21Batch: per iteration the forward
/// filter with its recording (Ekf21Smoother::update for every sample) and, when `backward`, the
/// backward pass (smooth(), with the smoothed covariance when `cov`) and the smoothed quaternion of
/// every sample. ekf21/smooth/.../double against ekf21/batch/double is the cost of smoothing relative to
/// the forward filter alone.
/// kSegment > 0: options.max_records = kSegment, the checkpointed scheme with segments of that many
/// samples (the smoothed quaternions then come from smooth(sink)).
template <typename T, bool kBackward, bool kCov, std::size_t kSegment = 0>
void BM_Ekf21Smooth(benchmark::State& state) {
  const Recording<T>& rec = recording<T>();
  const std::size_t n = rec.size();
  std::vector<T> quat(4 * n);
  Ekf21SmootherOptions opt;
  opt.covariance = kCov;
  opt.max_records = kSegment;
  const auto t0 = std::chrono::steady_clock::now();
  const double cpu0 = threadCpuNs();
  for (auto _ : state) {
    Ekf21Smoother<T> sm(Ekf21Params(), opt);
    sm.reserve(n);
    for (std::size_t i = 0; i < n; ++i) sm.update(rec.gyr[i], rec.acc[i], rec.mag[i], i == 0 ? T(0) : rec.dt);
    if (kBackward && sm.checkpointed()) {
      sm.smooth([&](std::size_t first, std::span<const Ekf21SmootherRecord> recs) {
        for (std::size_t j = 0; j < recs.size(); ++j) {
          const Quat<T> q = Ekf21Smoother<T>::quaternionOf(recs[j], sm.filter().params());
          quat[4 * (first + j)] = q.w();
          quat[4 * (first + j) + 3] = q.z();
        }
      });
      benchmark::DoNotOptimize(quat.data());
      continue;
    }
    if (kBackward) sm.smooth();
    for (std::size_t i = 0; i < n; ++i) {
      const Quat<T> q = sm.quaternion(i);
      quat[4 * i] = q.w();
      quat[4 * i + 3] = q.z();
    }
    benchmark::DoNotOptimize(quat.data());
    benchmark::ClobberMemory();
  }
  perSampleCounters(state, n, t0, cpu0);
}

/// A recording with its own dt per sample (real data, or a simulation other than "brisk").
template <typename T>
struct TimedRecording {
  std::vector<Vec3<T>> gyr, acc, mag;
  std::vector<T> dt;
  std::string error;  ///< non-empty if the recording could not be loaded
  std::size_t size() const { return gyr.size(); }
};

template <typename T>
TimedRecording<T> fromSamples(const std::vector<ImuSample>& samples) {
  TimedRecording<T> r;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const ImuSample& s = samples[i];
    r.gyr.push_back(s.gyr_body.cast<T>());
    r.acc.push_back(s.acc_body.cast<T>());
    r.mag.push_back(s.mag_body.cast<T>());
    r.dt.push_back(i == 0 ? T(0) : T(s.t - samples[i - 1].t));
  }
  return r;
}

std::vector<ImuSample> fromSimulation(const SimResult& sim) {
  std::vector<ImuSample> out;
  for (const SimSample& s : sim.imu) out.push_back({s.t, s.gyr_body, s.acc_body, s.mag_body, true});
  return out;
}

/// data/broad_excerpt.csv (or $ORIENT_BENCH_CSV), as double samples; empty + error on failure.
const std::vector<ImuSample>& realSamples(std::string* error) {
  static std::string err;
  static const std::vector<ImuSample> samples = [] {
    const char* env = std::getenv("ORIENT_BENCH_CSV");
    const std::string path =
        env != nullptr && *env != '\0' ? env : ORIENT_SOURCE_DIR "/data/broad_excerpt.csv";
    std::vector<ImuSample> out;
    try {
      CsvReadOptions opts;
      opts.require_mag = true;
      CsvImuReader reader(path, opts);
      ImuSample s;
      while (reader.next(s)) out.push_back(s);
    } catch (const std::exception& e) {
      err = e.what();
      out.clear();
    }
    return out;
  }();
  *error = err;
  return samples;
}

/// The fast simulated recording: brisk's sensor errors, up to 600 °/s without rests, at 286 Hz.
SimConfig fastConfig() {
  SimConfig c = simScenario("brisk");
  c.rate_hz = 286;
  c.duration = 60;
  c.max_rate_dps = 600;
  c.rest_every = 0;
  return c;
}

enum class Source { Real, MagDist, Fast };

template <typename T, Source kSource>
const TimedRecording<T>& timedRecording() {
  static const TimedRecording<T> rec = [] {
    if constexpr (kSource == Source::Real) {
      std::string error;
      TimedRecording<T> r = fromSamples<T>(realSamples(&error));
      r.error = error;
      return r;
    } else if constexpr (kSource == Source::MagDist) {
      return fromSamples<T>(fromSimulation(simulate(simScenario("magdist"))));
    } else {
      return fromSamples<T>(fromSimulation(simulate(fastConfig())));
    }
  }();
  return rec;
}

/// One iteration = one sample: update, then fetch the quaternion. Ekf21 or a baseline filter.
template <typename Filter, typename T, Source kSource, bool kMag>
void BM_Recorded(benchmark::State& state) {
  const TimedRecording<T>& rec = timedRecording<T, kSource>();
  if (rec.size() == 0) {
    state.SkipWithError(("no samples: " + rec.error).c_str());
    return;
  }
  Filter f;
  std::size_t i = 0;
  for (auto _ : state) {
    if constexpr (kMag) {
      f.update(rec.gyr[i], rec.acc[i], rec.mag[i], rec.dt[i]);
    } else {
      f.update(rec.gyr[i], rec.acc[i], rec.dt[i]);
    }
    Quat<T> q = f.quaternion();
    benchmark::DoNotOptimize(q);
    if (++i == rec.size()) {
      i = 0;
      f.reset();
    }
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
  state.SetLabel(std::to_string(rec.size()) + " samples/pass");
}

}  // namespace

BENCHMARK(BM_Ekf21Update<double, true>)->Name("ekf21/update9d/double");
BENCHMARK(BM_Ekf21Update<float, true>)->Name("ekf21/update9d/float");
BENCHMARK(BM_Ekf21Update<double, false>)->Name("ekf21/update6d/double");
BENCHMARK(BM_Ekf21Update<float, false>)->Name("ekf21/update6d/float");
BENCHMARK(BM_Baseline9d<Madgwick<float>, float>)->Name("madgwick/update9d/float");
BENCHMARK(BM_Baseline9d<Mahony<float>, float>)->Name("mahony/update9d/float");
BENCHMARK(BM_Baseline9d<Madgwick<double>, double>)->Name("madgwick/update9d/double");
BENCHMARK(BM_Baseline9d<Mahony<double>, double>)->Name("mahony/update9d/double");
BENCHMARK(BM_Recorded<Ekf21<double>, double, Source::Real, true>)->Name("ekf21/real9d/double");
BENCHMARK(BM_Recorded<Ekf21<float>, float, Source::Real, true>)->Name("ekf21/real9d/float");
BENCHMARK(BM_Recorded<Ekf21<double>, double, Source::Real, false>)->Name("ekf21/real6d/double");
BENCHMARK(BM_Recorded<Ekf21<float>, float, Source::Real, false>)->Name("ekf21/real6d/float");
BENCHMARK(BM_Recorded<Madgwick<float>, float, Source::Real, true>)->Name("madgwick/real9d/float");
BENCHMARK(BM_Recorded<Madgwick<double>, double, Source::Real, true>)->Name("madgwick/real9d/double");
BENCHMARK(BM_Recorded<Ekf21<double>, double, Source::MagDist, true>)->Name("ekf21/magdist9d/double");
BENCHMARK(BM_Recorded<Ekf21<float>, float, Source::MagDist, true>)->Name("ekf21/magdist9d/float");
BENCHMARK(BM_Recorded<Madgwick<float>, float, Source::MagDist, true>)->Name("madgwick/magdist9d/float");
BENCHMARK(BM_Recorded<Ekf21<double>, double, Source::Fast, true>)->Name("ekf21/fast9d/double");
BENCHMARK(BM_Recorded<Ekf21<float>, float, Source::Fast, true>)->Name("ekf21/fast9d/float");
BENCHMARK(BM_Recorded<Madgwick<float>, float, Source::Fast, true>)->Name("madgwick/fast9d/float");
BENCHMARK(BM_Ekf21Batch<double>)->Name("ekf21/batch/double")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Ekf21Smooth<double, false, false>)
    ->Name("ekf21/smooth/forward_recorded/double")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Ekf21Smooth<double, true, false>)
    ->Name("ekf21/smooth/forward_backward/double")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Ekf21Smooth<double, true, true>)
    ->Name("ekf21/smooth/forward_backward_cov/double")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Ekf21Smooth<double, true, false, 1000>)
    ->Name("ekf21/smooth/checkpointed1000/double")
    ->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();

// The full 21-state model (Paper21, model=paper21) through the same per-sample loop.
BENCHMARK(BM_Baseline9d<Paper21<double>, double>)->Name("ekf21/paper21/update9d/double");
BENCHMARK(BM_Baseline9d<Paper21<float>, float>)->Name("ekf21/paper21/update9d/float");
