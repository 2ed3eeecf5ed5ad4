// The figures Ekf21d with its defaults should reach on the simulator's stress recordings but does not
// yet (CTest label "targets", not in the default run; see tests/CMakeLists.txt). Each test prints the
// figure it measures, so a run shows how far the filter is from each target.
#include <gtest/gtest.h>

#include "test_stress_common.hpp"

using namespace stress;

// Gyroscope scale errors of 1–2 % and 0.5° misalignment: total within 2°, inclination within 1°.
// Measured (after 10 s): spin (2000 °/s) 22.1–23.9° total / 17.6–17.8° incl at 50–200 Hz, 70.7° /
// 17.6° at 1000 Hz; brisk (150 °/s) 2.7–4.2° / 1.5–1.6° at 50–200 Hz. With an ideal gyroscope the
// spin recording gives 1.0–1.1° / 0.8° (test_stress.cpp): the gyroscope's errors are what fails.
TEST(StressTargets, GyroscopeScaleErrorsAndMisalignment) {
  for (const char* name : {"spin", "brisk"}) {
    for (double rate : {50.0, 100.0, 200.0, 1000.0}) {
      SimConfig c = scenario(name, rate);
      c.gyr_scale_error = Vec3d(0.01, -0.015, 0.02);
      c.gyr_misalignment_deg = 0.5;
      const Figures f = run(orient::simulate(c), Ekf21Params(), true, {{10, 1e300}});
      print(std::string(name) + ", stress gyro (" + std::to_string(int(rate)) + " Hz)", f);
      EXPECT_LT(f.total_rmse_deg, 2.0) << name << " " << rate;
      EXPECT_LT(f.incl_rmse_deg, 1.0) << name << " " << rate;
    }
  }
}

// The same figure at every sampling rate: brisk total within 1° at 50–1000 Hz (measured 0.70, 0.76,
// 1.06, 1.59°), vibration total within 1.5° (0.76° at 100 and 1000 Hz), spin with an ideal
// gyroscope within 2° (1.00–1.14°).
TEST(StressTargets, SameAccuracyAtEveryRate) {
  for (double rate : {50.0, 100.0, 200.0, 1000.0}) {
    const Figures b = run(orient::simulate(scenario("brisk", rate)), Ekf21Params(), true, {{10, 1e300}});
    print("brisk (" + std::to_string(int(rate)) + " Hz)", b);
    EXPECT_LT(b.total_rmse_deg, 1.0) << rate;
    SimConfig s = scenario("spin", rate);
    s.gyr_scale_error.setZero();
    s.gyr_misalignment_deg = 0;
    const Figures sp = run(orient::simulate(s), Ekf21Params(), true, {{5, 1e300}});
    print("spin, ideal gyro (" + std::to_string(int(rate)) + " Hz)", sp);
    EXPECT_LT(sp.total_rmse_deg, 2.0) << rate;
  }
  for (double rate : {100.0, 1000.0}) {
    const SimConfig c = scenario("vibration", rate);
    const Figures v =
        run(orient::simulate(c), Ekf21Params(), true, {{c.vibrations[0].t_start, c.vibrations[0].t_end}});
    print("vibration, during (" + std::to_string(int(rate)) + " Hz)", v);
    EXPECT_LT(v.total_rmse_deg, 1.5) << rate;
  }
}

// An undisturbed field is not flagged disturbed: at most 5 % of the samples with kFlagMagDisturbed or
// kFlagMagInflated on brisk at every rate (measured 1.7, 3.5, 16.2, 82.4 %), the soft-iron recording
// without hard iron (25 %) and the spin recording with an ideal gyroscope (0–1.3 % at 50–200 Hz, 44.4 %
// at 1000 Hz).
TEST(StressTargets, UndisturbedFieldIsNotFlagged) {
  for (double rate : {50.0, 100.0, 200.0, 1000.0}) {
    const Figures b = run(orient::simulate(scenario("brisk", rate)), Ekf21Params(), true, {});
    print("brisk (" + std::to_string(int(rate)) + " Hz)", b);
    EXPECT_LT(b.magFalsePositive(), 0.05) << "brisk " << rate;
    SimConfig s = scenario("spin", rate);
    s.gyr_scale_error.setZero();
    s.gyr_misalignment_deg = 0;
    const Figures sp = run(orient::simulate(s), Ekf21Params(), true, {});
    print("spin, ideal gyro (" + std::to_string(int(rate)) + " Hz)", sp);
    EXPECT_LT(sp.magFalsePositive(), 0.05) << "spin " << rate;
  }
  const Figures h = run(orient::simulate(hardIron(0.0)), Ekf21Params(), true, {});
  print("soft iron only", h);
  EXPECT_LT(h.magFalsePositive(), 0.05);
}
