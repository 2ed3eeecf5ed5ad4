// Shared by tests/test_stress.cpp and tests/test_stress_targets.cpp: run a simulated stress recording
// through orient::Ekf21d and reduce it to error figures against the simulator's truth.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

#include "orient/ekf21.hpp"
#include "orient/metrics.hpp"
#include "orient/simulate.hpp"

namespace stress {

using orient::Ekf21d;
using orient::Ekf21Params;
using orient::SimConfig;
using orient::SimResult;
using Vec3d = orient::Vec3<double>;
using Quatd = orient::Quat<double>;

constexpr double kR2D = 180.0 / std::numbers::pi;

/// A time window [from, to) in s.
struct Window {
  double from = 0, to = 1e300;
};

struct Figures {
  double total_rmse_deg = 0, incl_rmse_deg = 0, heading_rmse_deg = 0;  ///< over the windows
  double incl_max_deg = 0;                                             ///< over the windows
  std::size_t n = 0;                                                   ///< samples in the windows
  // flags over the whole recording (after the initialisation)
  std::size_t samples = 0;
  std::size_t moving = 0, still_while_moving = 0;  ///< truth not still; of those flagged kFlagStill
  std::size_t mag_flagged = 0;                     ///< kFlagMagDisturbed | kFlagMagInflated
  std::size_t reinitialised = 0, acc_skipped = 0;
  double stillFalsePositive() const { return moving ? double(still_while_moving) / double(moving) : 0.0; }
  double magFalsePositive() const { return samples ? double(mag_flagged) / double(samples) : 0.0; }
};

/// Yaw (ZYX, ENU) of a sensor-to-earth quaternion, rad.
inline double yaw(const Quatd& q) {
  return std::atan2(2 * (q.w() * q.z() + q.x() * q.y()), 1 - 2 * (q.y() * q.y() + q.z() * q.z()));
}

/// Runs the recording through Ekf21d with parameters p (9D, or 6D with use_mag = false). The error
/// figures are taken over the samples inside any of `windows` (all samples when empty); the optional
/// yaw_est / yaw_true receive the unwrapped yaw of the estimate and of the truth (rad) per sample.
inline Figures run(const SimResult& sim, const Ekf21Params& p, bool use_mag,
                   const std::vector<Window>& windows, std::vector<double>* yaw_est = nullptr,
                   std::vector<double>* yaw_true = nullptr) {
  Ekf21d f(p);
  Figures fig;
  double s_tot = 0, s_inc = 0, s_head = 0;
  const double dt = 1.0 / sim.config.rate_hz;
  double ye_prev = 0, yt_prev = 0, ye_acc = 0, yt_acc = 0;
  for (std::size_t i = 0; i < sim.imu.size(); ++i) {
    const auto& s = sim.imu[i];
    const double dti = i == 0 ? 0.0 : dt;
    const std::uint32_t fl =
        use_mag ? f.update(s.gyr_body, s.acc_body, s.mag_body, dti) : f.update(s.gyr_body, s.acc_body, dti);
    const Quatd q = f.quaternion();
    const Quatd& r = sim.truth[i].q_earth_body;
    if (yaw_est && yaw_true) {
      const double ye = yaw(q), yt = yaw(r);
      if (i > 0) {
        ye_acc += std::remainder(ye - ye_prev, 2 * std::numbers::pi);
        yt_acc += std::remainder(yt - yt_prev, 2 * std::numbers::pi);
      } else {
        ye_acc = ye;
        yt_acc = yt;
      }
      ye_prev = ye;
      yt_prev = yt;
      yaw_est->push_back(ye_acc);
      yaw_true->push_back(yt_acc);
    }
    if (!(fl & orient::kFlagInitialising)) {
      ++fig.samples;
      if (!sim.truth[i].still) {
        ++fig.moving;
        if (fl & orient::kFlagStill) ++fig.still_while_moving;
      }
      if (fl & (orient::kFlagMagDisturbed | orient::kFlagMagInflated)) ++fig.mag_flagged;
      if (fl & orient::kFlagReinitialised) ++fig.reinitialised;
      if (fl & orient::kFlagAccSkipped) ++fig.acc_skipped;
    }
    bool in = windows.empty();
    for (const auto& w : windows) in = in || (s.t >= w.from && s.t < w.to);
    if (!in) continue;
    const orient::ErrorAngles e = orient::errorAngles(q, r);
    s_tot += e.total * e.total;
    s_inc += e.inclination * e.inclination;
    s_head += e.heading * e.heading;
    fig.incl_max_deg = std::max(fig.incl_max_deg, e.inclination * kR2D);
    ++fig.n;
  }
  if (fig.n > 0) {
    fig.total_rmse_deg = std::sqrt(s_tot / double(fig.n)) * kR2D;
    fig.incl_rmse_deg = std::sqrt(s_inc / double(fig.n)) * kR2D;
    fig.heading_rmse_deg = std::sqrt(s_head / double(fig.n)) * kR2D;
  }
  return fig;
}

inline void print(const std::string& name, const Figures& f) {
  std::printf(
      "%-34s total %7.3f  incl %7.3f (max %7.3f)  heading %7.3f deg | still-FP %5.1f %%  mag-flagged %5.1f "
      "%%  "
      "reinit %zu  acc-skipped %zu\n",
      name.c_str(), f.total_rmse_deg, f.incl_rmse_deg, f.incl_max_deg, f.heading_rmse_deg,
      100 * f.stillFalsePositive(), 100 * f.magFalsePositive(), f.reinitialised, f.acc_skipped);
}

/// A named scenario at a given rate (Hz).
inline SimConfig scenario(const std::string& name, double rate_hz = 100) {
  SimConfig c = orient::simScenario(name);
  c.rate_hz = rate_hz;
  return c;
}

/// The translation bursts of a configuration as windows.
inline std::vector<Window> burstWindows(const SimConfig& c) {
  std::vector<Window> w;
  for (const auto& t : c.translations) w.push_back({t.t_start, t.t_end});
  return w;
}

/// The hard-iron recording with |b_m| = norm_uT (direction of the "hardiron" scenario), soft iron kept.
inline SimConfig hardIron(double norm_uT, double rate_hz = 100) {
  SimConfig c = scenario("hardiron", rate_hz);
  c.mag_bias *= norm_uT / c.mag_bias.norm();
  return c;
}

/// Turn-angle errors of the "slowturn" recording (deg): for each turn, the estimated change of yaw
/// over the turn minus the true one.
inline std::vector<double> turnAngleErrors(const SimResult& sim, const std::vector<double>& ye,
                                           const std::vector<double>& yt) {
  std::vector<double> out;
  const double dt = 1.0 / sim.config.rate_hz;
  for (const auto& tu : sim.config.turns) {
    const auto a = static_cast<std::size_t>(std::lround(tu.t_start / dt));
    const auto b = std::min(ye.size() - 1, static_cast<std::size_t>(std::lround(tu.t_end / dt)));
    out.push_back(((ye[b] - ye[a]) - (yt[b] - yt[a])) * kR2D);
  }
  return out;
}

}  // namespace stress
