// orient simulate — write a simulated IMU recording (in the `orient run` input format) and its truth.
#include <fmt/core.h>

#include <array>
#include <cmath>
#include <memory>
#include <stdexcept>

#include "cli_common.hpp"
#include "orient/simulate.hpp"

namespace orient::cli {

namespace {

struct SimulateOptions {
  std::string scenario;
  double duration = 0;  // 0 = the scenario's
  double rate = 0;      // 0 = the scenario's
  std::uint64_t seed = 1;
  bool seed_given = false;
  std::string imu_path, truth_path;
  bool no_mag = false;
  // sensor errors and motion (empty / negative = the scenario's)
  std::vector<double> hard_iron, soft_iron, acc_bias, acc_matrix, gyr_bias, gyr_scale_error;
  double gyr_misalignment = -1;
  double max_rate = -1;
  int poses = -1;
};

/// A 3-vector option: "x,y,z".
Vec3<double> vec3Option(const std::vector<double>& v, const char* name) {
  if (v.size() != 3)
    throw UsageError(fmt::format("{}: expected 3 comma-separated numbers, got {}", name, v.size()));
  return Vec3<double>(v[0], v[1], v[2]);
}

/// A 3×3 matrix option: 9 numbers (row-major) or 3 (the diagonal).
Mat3<double> mat3Option(const std::vector<double>& v, const char* name) {
  Mat3<double> m = Mat3<double>::Zero();
  if (v.size() == 3) {
    m.diagonal() << v[0], v[1], v[2];
  } else if (v.size() == 9) {
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) m(r, k) = v[static_cast<std::size_t>(3 * r + k)];
  } else {
    throw UsageError(fmt::format("{}: expected 9 (row-major) or 3 (diagonal) comma-separated numbers, got {}",
                                 name, v.size()));
  }
  return m;
}

void applyOverrides(const SimulateOptions& o, SimConfig& cfg) {
  constexpr double d2r = 3.14159265358979323846 / 180.0;
  if (!o.hard_iron.empty()) cfg.mag_bias = vec3Option(o.hard_iron, "--hard-iron");
  if (!o.soft_iron.empty()) {
    cfg.mag_soft_iron = mat3Option(o.soft_iron, "--soft-iron");
    if (std::abs(cfg.mag_soft_iron.determinant()) < 1e-6)
      throw UsageError("--soft-iron: the matrix is singular");
  }
  if (!o.acc_bias.empty()) cfg.acc_bias = vec3Option(o.acc_bias, "--acc-bias");
  if (!o.acc_matrix.empty()) {
    cfg.acc_matrix = mat3Option(o.acc_matrix, "--acc-matrix");
    if (std::abs(cfg.acc_matrix.determinant()) < 1e-6)
      throw UsageError("--acc-matrix: the matrix is singular");
  }
  if (!o.gyr_bias.empty()) cfg.gyr_bias = vec3Option(o.gyr_bias, "--gyr-bias") * d2r;
  if (!o.gyr_scale_error.empty()) cfg.gyr_scale_error = vec3Option(o.gyr_scale_error, "--gyr-scale-error");
  if (o.gyr_misalignment >= 0) cfg.gyr_misalignment_deg = o.gyr_misalignment;
  if (o.max_rate >= 0) cfg.max_rate_dps = o.max_rate;
  if (o.poses >= 0) {
    cfg.poses = o.poses;
    if (o.duration <= 0) cfg.duration = cfg.still_start + o.poses * (cfg.pose_move + cfg.pose_hold) + 1.0;
  }
}

void simulateCommand(const SimulateOptions& o, bool seed_given) {
  SimConfig cfg;
  try {
    cfg = simScenario(o.scenario);
  } catch (const std::invalid_argument&) {
    std::string names;
    for (const auto& n : simScenarioNames()) names.append(names.empty() ? "" : ", ").append(n);
    throw UsageError(fmt::format("unknown scenario '{}'; valid: {}", o.scenario, names));
  }
  if (o.duration > 0) cfg.duration = o.duration;
  if (o.rate > 0) cfg.rate_hz = o.rate;
  if (seed_given) cfg.seed = o.seed;
  applyOverrides(o, cfg);
  SimResult r;
  try {
    r = simulate(cfg);
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }

  // Both files are written under temporary names and renamed only when both are complete.
  OutputTarget imu_out(o.imu_path);
  std::unique_ptr<OutputTarget> truth_out;
  {
    std::vector<std::string> cols = {"t", "gx", "gy", "gz", "ax", "ay", "az"};
    if (!o.no_mag) cols.insert(cols.end(), {"mx", "my", "mz"});
    CsvEstimateWriter w(imu_out.stream(), cols, {}, imu_out.name());
    std::array<double, 10> row{};
    for (const auto& s : r.imu) {
      row[0] = s.t;
      for (int i = 0; i < 3; ++i) {
        row[static_cast<std::size_t>(1 + i)] = s.gyr_body(i);
        row[static_cast<std::size_t>(4 + i)] = s.acc_body(i);
        row[static_cast<std::size_t>(7 + i)] = s.mag_body(i);
      }
      w.writeRow(std::span<const double>(row.data(), cols.size()));
    }
  }
  if (!o.truth_path.empty()) {
    truth_out = std::make_unique<OutputTarget>(o.truth_path);
    const std::vector<std::string> cols = {"t",   "qw",  "qx",  "qy",  "qz",  "wx",  "wy",  "wz",
                                           "bgx", "bgy", "bgz", "bax", "bay", "baz", "bmx", "bmy",
                                           "bmz", "lax", "lay", "laz", "dmx", "dmy", "dmz", "still"};
    CsvEstimateWriter w(truth_out->stream(), cols, {}, truth_out->name());
    std::array<double, 24> row{};
    for (const auto& t : r.truth) {
      const Quat<double> q = canonical(t.q_earth_body);
      row[0] = t.t;
      row[1] = q.w();
      row[2] = q.x();
      row[3] = q.y();
      row[4] = q.z();
      const std::array<const Vec3<double>*, 6> vs = {&t.rate_body, &t.bias_gyr,     &t.bias_acc,
                                                     &t.bias_mag,  &t.lin_acc_body, &t.mag_dist_body};
      for (std::size_t k = 0; k < vs.size(); ++k)
        for (int i = 0; i < 3; ++i) row[5 + 3 * k + static_cast<std::size_t>(i)] = (*vs[k])(i);
      row[23] = t.still ? 1.0 : 0.0;
      w.writeRow(row);
    }
  }
  imu_out.commit();
  if (truth_out) truth_out->commit();
  fmt::print(stderr, "orient simulate: scenario {}, {} samples at {} Hz ({} s, seed {}) -> {}{}\n",
             o.scenario, r.imu.size(), cfg.rate_hz, cfg.duration, cfg.seed, imu_out.name(),
             truth_out ? fmt::format(", truth -> {}", truth_out->name()) : std::string());
}

}  // namespace

void registerSimulate(CLI::App& app) {
  auto o = std::make_shared<SimulateOptions>();
  std::string names;
  for (const auto& n : simScenarioNames()) names.append(names.empty() ? "" : ", ").append(n);
  CLI::App* sub = app.add_subcommand(
      "simulate", "Simulate an IMU recording with known truth (IMU CSV in the `orient run` input format)");
  sub->add_option("--scenario", o->scenario, "Scenario: " + names)->required();
  sub->add_option("--duration", o->duration, "Duration in s (default: the scenario's)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--rate", o->rate, "Sampling rate in Hz (default: the scenario's, 100)")
      ->check(CLI::PositiveNumber);
  auto* seed =
      sub->add_option("--seed", o->seed, "Random seed (the output is a deterministic function of it)");
  sub->add_option("-o,--output", o->imu_path,
                  "IMU CSV: t,gx,gy,gz,ax,ay,az,mx,my,mz (s, rad/s, m/s², µT); '-' = stdout")
      ->required();
  sub->add_option(
      "--truth", o->truth_path,
      "Truth CSV: t,qw,qx,qy,qz (sensor-to-ENU), wx,wy,wz (rad/s), bgx..bgz (rad/s), bax..baz (m/s²), "
      "bmx..bmz (µT), lax..laz (m/s², body), dmx..dmz (µT, disturbance, body), still (0/1)");
  sub->add_flag("--no-mag", o->no_mag, "Write no magnetometer columns (a 6D recording)");
  sub->add_option("--max-rate", o->max_rate, "Peak rate of the random rotation, deg/s (0 = none)")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--poses", o->poses,
                  "Turn through N still poses (3 s still, 2 s turning; for `orient calibrate acc`); "
                  "sets the duration unless --duration is given. Use --max-rate 0 for still poses")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--hard-iron", o->hard_iron, "Magnetometer hard iron X,Y,Z (uT, sensor frame)")
      ->delimiter(',');
  sub->add_option("--soft-iron", o->soft_iron,
                  "Soft iron S (raw = S m + hard iron): 9 numbers row-major, or 3 (diagonal)")
      ->delimiter(',');
  sub->add_option("--acc-bias", o->acc_bias, "Accelerometer offset X,Y,Z (m/s^2)")->delimiter(',');
  sub->add_option(
         "--acc-matrix", o->acc_matrix,
         "Accelerometer scale/misalignment K (raw = K f + offset): 9 numbers row-major, or 3 (diagonal)")
      ->delimiter(',');
  sub->add_option("--gyr-bias", o->gyr_bias, "Gyroscope bias X,Y,Z (deg/s)")->delimiter(',');
  sub->add_option("--gyr-scale-error", o->gyr_scale_error,
                  "Gyroscope scale-factor errors X,Y,Z (fractions, 0.01 = 1 % high)")
      ->delimiter(',');
  sub->add_option("--gyr-misalignment", o->gyr_misalignment,
                  "Gyroscope axis misalignment, deg (each axis tilted in a random direction)")
      ->check(CLI::Range(0.0, 10.0));
  sub->callback([o, seed] { simulateCommand(*o, seed->count() > 0); });
}

}  // namespace orient::cli
