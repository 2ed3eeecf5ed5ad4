#include "orient/simulate.hpp"

#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>

namespace orient {

namespace {

constexpr double kPi = std::numbers::pi;

// Smooth envelope: 0 during rests (and the initial rest), 1 while moving, with 0.5 s cosine ramps.
double motionEnvelope(const SimConfig& c, double t) {
  if (c.max_rate_dps <= 0) return 0;
  const double ramp = 0.5;
  auto smooth = [ramp](double x) {  // 0 → 1 over [0, ramp]
    if (x <= 0) return 0.0;
    if (x >= ramp) return 1.0;
    return 0.5 - 0.5 * std::cos(kPi * x / ramp);
  };
  if (t < c.still_start) return 0;
  if (c.rest_every <= 0) return smooth(t - c.still_start);
  // Each period of rest_every s: motion first, then rest_duration s of rest.
  const double tm = std::fmod(t - c.still_start, c.rest_every);
  const double move_end = c.rest_every - c.rest_duration;
  return smooth(tm) * (1.0 - smooth(tm - (move_end - ramp)));
}

}  // namespace

SimResult simulate(const SimConfig& c) {
  if (!(c.rate_hz > 0) || !(c.duration > 0)) {
    throw std::invalid_argument("simulate: rate_hz and duration must be positive");
  }
  SimResult res;
  res.config = c;
  const double dt = 1.0 / c.rate_hz;
  const std::size_t n = static_cast<std::size_t>(std::llround(c.duration * c.rate_hz));
  res.imu.reserve(n);
  res.truth.reserve(n);

  std::mt19937_64 rng(c.seed);
  std::normal_distribution<double> N(0.0, 1.0);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  auto randn3 = [&]() { return Vec3<double>(N(rng), N(rng), N(rng)); };

  // Angular rate: per axis a sum of 4 sinusoids (0.05–0.8 Hz), normalised to peak ≈ max rate.
  struct Comp {
    double f, phase, amp;
  };
  Comp comps[3][4];
  for (auto& axis : comps) {
    for (auto& k : axis) {
      k.f = 0.05 + 0.75 * U(rng);
      k.phase = 2 * kPi * U(rng);
      k.amp = 0.5 + 0.5 * U(rng);
    }
  }
  double amp_sum = 0;
  for (auto& k : comps[0]) amp_sum += k.amp;
  const double peak = c.max_rate_dps * kPi / 180.0;
  // The norm of the 3-axis rate can reach √3 times one axis' peak; scale so |ω| ≤ max rate.
  const double scale = amp_sum > 0 ? peak / (amp_sum * std::sqrt(3.0)) * 1.6 : 0.0;

  Quat<double> q = Quat<double>::Identity();
  if (c.random_initial) {
    q = Quat<double>(N(rng), N(rng), N(rng), N(rng)).normalized();
  }
  const double dip = c.dip_deg * kPi / 180.0;
  const Vec3<double> m_n(0, c.field_norm * std::cos(dip), -c.field_norm * std::sin(dip));
  const Vec3<double> g_up(0, 0, c.gravity);

  Vec3<double> bg = c.gyr_bias, ba = c.acc_bias, bm = c.mag_bias;
  const double sg = c.gyr_noise / std::sqrt(dt), sa = c.acc_noise / std::sqrt(dt),
               sm = c.mag_noise / std::sqrt(dt);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) * dt;
    const double env = motionEnvelope(c, t);
    Vec3<double> w = Vec3<double>::Zero();
    if (env > 0) {
      for (int a = 0; a < 3; ++a) {
        double v = 0;
        for (const auto& k : comps[a]) v += k.amp * std::sin(2 * kPi * k.f * t + k.phase);
        w(a) = env * scale * v;
      }
      if (w.norm() > peak && peak > 0) w *= peak / w.norm();
    }
    if (i > 0) q = (q * expQuat<double>(w * dt)).normalized();
    // biases: constant + random walk
    if (i > 0) {
      bg += c.gyr_bias_rw * std::sqrt(dt) * randn3();
      ba += c.acc_bias_rw * std::sqrt(dt) * randn3();
      bm += c.mag_bias_rw * std::sqrt(dt) * randn3();
    }
    Vec3<double> a_n = Vec3<double>::Zero();
    for (const auto& s : c.shaking) {
      if (t >= s.t_start && t < s.t_end) a_n += s.amplitude * std::sin(2 * kPi * s.frequency * t) * s.dir_earth.normalized();
    }
    Vec3<double> d_n = Vec3<double>::Zero();
    for (const auto& d : c.mag_disturbances) {
      double k = 0;
      if (t >= d.t_start && t < d.t_end) {
        k = 1;
        if (d.ramp > 0) k = std::min({1.0, (t - d.t_start) / d.ramp, (d.t_end - t) / d.ramp});
      }
      d_n += k * d.field_earth;
    }
    const Mat3<double> R = q.toRotationMatrix();
    SimSample s;
    s.t = t;
    s.gyr_body = w + bg + sg * randn3();
    s.acc_body = R.transpose() * (a_n + g_up) + ba + sa * randn3();
    s.mag_body = R.transpose() * (m_n + d_n) + bm + sm * randn3();
    SimTruth tr;
    tr.t = t;
    tr.q_earth_body = q;
    tr.rate_body = w;
    tr.bias_gyr = bg;
    tr.bias_acc = ba;
    tr.bias_mag = bm;
    tr.lin_acc_body = R.transpose() * a_n;
    tr.mag_dist_body = R.transpose() * d_n;
    tr.still = env == 0 && a_n.isZero();
    res.imu.push_back(s);
    res.truth.push_back(tr);
  }
  return res;
}

std::vector<std::string> simScenarioNames() { return {"still", "slow", "brisk", "magdist", "shaking"}; }

SimConfig simScenario(const std::string& name) {
  constexpr double d2r = kPi / 180.0;
  SimConfig c;
  if (name == "still") {
    // A still sensor with a 0.6 °/s gyroscope bias on each axis.
    c.duration = 60;
    c.max_rate_dps = 0;
    c.gyr_bias = Vec3<double>(0.6, -0.6, 0.6) * d2r;
  } else if (name == "slow") {
    c.duration = 90;
    c.max_rate_dps = 30;
    c.rest_every = 20;
    c.gyr_bias = Vec3<double>(0.3, -0.2, 0.4) * d2r;
  } else if (name == "brisk") {
    // Brisk motion up to 150 °/s with rests, gyroscope bias and a 5 µT hard-iron offset.
    c.duration = 120;
    c.max_rate_dps = 150;
    c.rest_every = 15;
    c.rest_duration = 3;
    c.gyr_bias = Vec3<double>(0.5, -0.4, 0.3) * d2r;
    c.mag_bias = Vec3<double>(3, -3, 2.5);  // |b_m| ≈ 4.9 µT
    c.mag_bias *= 5.0 / c.mag_bias.norm();
  } else if (name == "magdist") {
    // A 20 µT disturbance for 20 s during slow motion.
    c.duration = 90;
    c.max_rate_dps = 20;
    c.gyr_bias = Vec3<double>(0.3, -0.2, 0.4) * d2r;
    SimMagDisturbance d;
    d.t_start = 40;
    d.t_end = 60;
    d.field_earth = Vec3<double>(1.0, -0.5, 0.3).normalized() * 20.0;
    c.mag_disturbances.push_back(d);
  } else if (name == "shaking") {
    // 4 m/s² of shaking for 30 s while turning slowly.
    c.duration = 80;
    c.max_rate_dps = 20;
    c.gyr_bias = Vec3<double>(0.3, -0.2, 0.4) * d2r;
    SimShaking s;
    s.t_start = 30;
    s.t_end = 60;
    s.amplitude = 4;
    s.frequency = 2.5;
    s.dir_earth = Vec3<double>(1, 0.5, 0.2);
    c.shaking.push_back(s);
  } else {
    std::string names;
    for (const auto& n : simScenarioNames()) names += (names.empty() ? "" : ", ") + n;
    throw std::invalid_argument("unknown scenario '" + name + "' (valid: " + names + ")");
  }
  return c;
}

}  // namespace orient
