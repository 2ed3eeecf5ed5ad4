// The per-sample updates allocate nothing: a counting replacement of the global operator new /
// delete (which, the executable defining them, also serves liborient.so) counts every heap
// allocation made while Ekf21 (9D and 6D, double and float), Madgwick and Mahony process a
// simulated recording. The recording and the filters are created before counting starts.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <vector>

#include "orient/ekf21.hpp"
#include "orient/madgwick.hpp"
#include "orient/mahony.hpp"
#include "orient/simulate.hpp"

namespace {
std::atomic<long> g_allocations{0};
std::atomic<bool> g_counting{false};

void* countedAlloc(std::size_t n) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  void* p = std::malloc(n == 0 ? 1 : n);
  if (!p) throw std::bad_alloc();
  return p;
}

void* countedAlignedAlloc(std::size_t n, std::align_val_t al) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  const std::size_t a = static_cast<std::size_t>(al);
  void* p = std::aligned_alloc(a, ((n == 0 ? 1 : n) + a - 1) / a * a);
  if (!p) throw std::bad_alloc();
  return p;
}
}  // namespace

void* operator new(std::size_t n) { return countedAlloc(n); }
void* operator new[](std::size_t n) { return countedAlloc(n); }
void* operator new(std::size_t n, std::align_val_t al) { return countedAlignedAlloc(n, al); }
void* operator new[](std::size_t n, std::align_val_t al) { return countedAlignedAlloc(n, al); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

using namespace orient;

namespace {

/// Counts the heap allocations made by fn().
template <typename Fn>
long allocationsDuring(Fn&& fn) {
  g_allocations.store(0);
  g_counting.store(true);
  fn();
  g_counting.store(false);
  return g_allocations.load();
}

template <typename T>
struct Rec {
  std::vector<Vec3<T>> gyr, acc, mag;
  T dt;
};

template <typename T>
Rec<T> recording() {
  // brisk: motion, rests (zero-rate updates), initialisation; magdist: magnetometer rejection.
  Rec<T> r;
  for (const char* name : {"brisk", "magdist"}) {
    SimConfig c = simScenario(name);
    if (c.mag_disturbances.empty()) c.duration = 40;
    const SimResult sim = simulate(c);
    r.dt = T(1.0 / sim.config.rate_hz);
    for (const SimSample& s : sim.imu) {
      r.gyr.push_back(s.gyr_body.cast<T>());
      r.acc.push_back(s.acc_body.cast<T>());
      r.mag.push_back(s.mag_body.cast<T>());
    }
  }
  return r;
}

}  // namespace

TEST(NoAlloc, CounterSeesAllocations) {
  // The counter itself works: a vector growing allocates.
  const long n = allocationsDuring([] {
    std::vector<int> v;
    for (int i = 0; i < 100; ++i) v.push_back(i);
    EXPECT_EQ(v.size(), 100u);
  });
  EXPECT_GT(n, 0);
}

template <typename T>
void checkEkf21(bool with_mag) {
  const Rec<T> r = recording<T>();
  Ekf21<T> f;
  std::uint32_t all_flags = 0;
  const long n = allocationsDuring([&] {
    for (std::size_t i = 0; i < r.gyr.size(); ++i) {
      all_flags |=
          with_mag ? f.update(r.gyr[i], r.acc[i], r.mag[i], r.dt) : f.update(r.gyr[i], r.acc[i], r.dt);
    }
  });
  EXPECT_EQ(n, 0) << "Ekf21 update allocated " << n << " times";
  EXPECT_TRUE(f.initialised());
  EXPECT_TRUE(all_flags & kFlagStill) << "the recording should exercise the zero-rate update";
  if (with_mag) {
    EXPECT_TRUE(all_flags & kFlagMagDisturbed) << "the recording should exercise mag rejection";
  }
}

TEST(NoAlloc, Ekf21Update9dDouble) { checkEkf21<double>(true); }
TEST(NoAlloc, Ekf21Update9dFloat) { checkEkf21<float>(true); }
TEST(NoAlloc, Ekf21Update6dDouble) { checkEkf21<double>(false); }
TEST(NoAlloc, Ekf21Update6dFloat) { checkEkf21<float>(false); }

template <typename Filter, typename T>
void checkBaseline() {
  const Rec<T> r = recording<T>();
  Filter f;
  const long n = allocationsDuring([&] {
    for (std::size_t i = 0; i < r.gyr.size(); ++i) {
      if (i % 2 == 0) {
        f.update(r.gyr[i], r.acc[i], r.mag[i], r.dt);
      } else {
        f.update(r.gyr[i], r.acc[i], r.dt);
      }
    }
  });
  EXPECT_EQ(n, 0) << "update allocated " << n << " times";
  EXPECT_NEAR(f.quaternion().norm(), T(1), T(1e-4));
}

TEST(NoAlloc, MadgwickFloat) { checkBaseline<Madgwick<float>, float>(); }
TEST(NoAlloc, MadgwickDouble) { checkBaseline<Madgwick<double>, double>(); }
TEST(NoAlloc, MahonyFloat) { checkBaseline<Mahony<float>, float>(); }
TEST(NoAlloc, MahonyDouble) { checkBaseline<Mahony<double>, double>(); }
