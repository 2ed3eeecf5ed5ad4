#include "orient/simulate.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>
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

// A generator for one optional feature (tag, index): independent of the main stream and of the
// other features, so switching a feature on changes nothing else.
std::mt19937_64 featureRng(std::uint64_t seed, std::uint64_t tag, std::uint64_t index = 0) {
  std::seed_seq seq{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32),
                    static_cast<std::uint32_t>(tag), static_cast<std::uint32_t>(index)};
  return std::mt19937_64(seq);
}

struct Sinusoid {
  double omega, phase, amp;  // rad/s, rad, amplitude
};

// Minimum-jerk step 10x³ − 15x⁴ + 6x⁵ on [0, 1] and its first two derivatives.
struct Window {
  double w = 0, dw = 0, ddw = 0;
};
Window translationWindow(const SimTranslation& tr, double t) {
  Window out;
  if (t < tr.t_start || t >= tr.t_end) return out;
  const double taper = std::min(tr.taper, 0.5 * (tr.t_end - tr.t_start));
  const double u = t - tr.t_start, v = tr.t_end - t;
  out.w = 1;
  if (taper <= 0) return out;
  auto mj = [&](double x, double sign) {
    out.w = x * x * x * (10 - 15 * x + 6 * x * x);
    out.dw = sign * 30 * x * x * (1 - x) * (1 - x) / taper;
    out.ddw = 60 * x * (1 - x) * (1 - 2 * x) / (taper * taper);
  };
  if (u < taper) {
    mj(u / taper, 1.0);
  } else if (v < taper) {
    mj(v / taper, -1.0);
  }
  return out;
}

struct TranslationPlan {
  SimTranslation seg;
  std::vector<Sinusoid> axis[3];
  double scale = 1;
};

// Unscaled position and acceleration of a translation burst at t (ENU).
void evalTranslation(const TranslationPlan& pl, double t, Vec3<double>& p, Vec3<double>& a) {
  p.setZero();
  a.setZero();
  const Window win = translationWindow(pl.seg, t);
  if (win.w == 0 && win.dw == 0 && win.ddw == 0) return;
  const double tau = t - pl.seg.t_start;
  for (int k = 0; k < 3; ++k) {
    double s0 = 0, s1 = 0, s2 = 0;
    for (const auto& c : pl.axis[k]) {
      const double ph = c.omega * tau + c.phase;
      const double sn = std::sin(ph), cs = std::cos(ph);
      s0 += c.amp * sn;
      s1 += c.amp * c.omega * cs;
      s2 -= c.amp * c.omega * c.omega * sn;
    }
    p(k) = pl.scale * win.w * s0;
    a(k) = pl.scale * (win.ddw * s0 + 2 * win.dw * s1 + win.w * s2);
  }
}

struct VibrationPlan {
  SimVibration seg;
  std::vector<Sinusoid> acc[3], gyr[3];
};

double sumSin(const std::vector<Sinusoid>& comps, double t) {
  double v = 0;
  for (const auto& c : comps) v += c.amp * std::sin(c.omega * t + c.phase);
  return v;
}

// Cosine ramp of a turn: 0 outside [t_start, t_end], 1 inside after `ramp` s.
double turnEnvelope(const SimTurn& tu, double t) {
  if (t < tu.t_start || t >= tu.t_end) return 0;
  const double ramp = std::min(tu.ramp, 0.5 * (tu.t_end - tu.t_start));
  if (ramp <= 0) return 1;
  const double x = std::min({1.0, (t - tu.t_start) / ramp, (tu.t_end - t) / ramp});
  return 0.5 - 0.5 * std::cos(kPi * x);
}

void validateConfig(const SimConfig& c) {
  if (!(c.rate_hz > 0) || !(c.duration > 0)) {
    throw std::invalid_argument("simulate: rate_hz and duration must be positive");
  }
  for (const auto& tr : c.translations) {
    if (!(tr.f_min > 0) || !(tr.f_max >= tr.f_min) || !(tr.t_end > tr.t_start) || tr.components < 1 ||
        !(tr.peak_acc >= 0) || !std::isfinite(tr.f_max) || !std::isfinite(tr.peak_acc)) {
      throw std::invalid_argument(
          "simulate: a translation needs 0 < f_min <= f_max, t_end > t_start, peak_acc >= 0 and at least "
          "one component");
    }
  }
  for (const auto& v : c.vibrations) {
    if (!(v.f_min > 0) || !(v.f_max >= v.f_min) || !std::isfinite(v.f_max) || v.components < 1 ||
        !(v.acc_rms >= 0) || !(v.gyr_rms >= 0)) {
      throw std::invalid_argument(
          "simulate: a vibration needs 0 < f_min <= f_max, rms values >= 0 and at least one component");
    }
  }
  if (c.poses < 0 || (c.poses > 0 && (!(c.pose_move > 0) || !(c.pose_hold >= 0)))) {
    throw std::invalid_argument("simulate: poses must be >= 0, pose_move > 0 and pose_hold >= 0");
  }
}

// Gyroscope scale factors and misalignment: K_g = diag(1 + s) · A (its own generator).
Mat3<double> gyroMatrix(const SimConfig& c) {
  Mat3<double> kg = Mat3<double>::Identity();
  std::mt19937_64 g = featureRng(c.seed, 1);
  std::normal_distribution<double> Nf(0.0, 1.0);  // own distributions: the main one caches a second value
  const double th = c.gyr_misalignment_deg * kPi / 180.0;
  for (int a = 0; a < 3; ++a) {
    const Vec3<double> e = Vec3<double>::Unit(a);
    Vec3<double> u(Nf(g), Nf(g), Nf(g));
    u -= u.dot(e) * e;
    u.normalize();
    kg.row(a) = ((1.0 + c.gyr_scale_error(a)) * (std::cos(th) * e + std::sin(th) * u)).transpose();
  }
  return kg;
}

// Translation bursts: random components, scaled so that the acceleration's peak norm over the
// segment's n samples (dt apart) is peak_acc.
std::vector<TranslationPlan> planTranslations(const SimConfig& c, std::size_t n, double dt) {
  std::vector<TranslationPlan> trans;
  for (std::size_t k = 0; k < c.translations.size(); ++k) {
    std::mt19937_64 g = featureRng(c.seed, 2, k);
    std::uniform_real_distribution<double> Uf(0.0, 1.0);
    TranslationPlan pl;
    pl.seg = c.translations[k];
    const double lf0 = std::log(pl.seg.f_min), lf1 = std::log(pl.seg.f_max);
    for (auto& axis : pl.axis) {
      for (int j = 0; j < pl.seg.components; ++j) {
        const double om = 2 * kPi * std::exp(lf0 + (lf1 - lf0) * Uf(g));
        // equal acceleration amplitudes: position amplitude 1/ω²
        axis.push_back(Sinusoid{om, 2 * kPi * Uf(g), (0.5 + 0.5 * Uf(g)) / (om * om)});
      }
    }
    double peak_a = 0;
    Vec3<double> p, a;
    for (std::size_t i = 0; i < n; ++i) {
      const double t = static_cast<double>(i) * dt;
      if (t < pl.seg.t_start || t >= pl.seg.t_end) continue;
      evalTranslation(pl, t, p, a);
      peak_a = std::max(peak_a, a.norm());
    }
    pl.scale = peak_a > 0 ? pl.seg.peak_acc / peak_a : 0.0;
    trans.push_back(std::move(pl));
  }
  return trans;
}

std::vector<VibrationPlan> planVibrations(const SimConfig& c) {
  std::vector<VibrationPlan> vibs;
  for (std::size_t k = 0; k < c.vibrations.size(); ++k) {
    std::mt19937_64 g = featureRng(c.seed, 3, k);
    std::uniform_real_distribution<double> Uf(0.0, 1.0);
    VibrationPlan pl;
    pl.seg = c.vibrations[k];
    const double ka = std::sqrt(2.0 / pl.seg.components);  // rms of K unit sinusoids = √(K/2)
    auto draw = [&](std::vector<Sinusoid>& comps, double rms) {
      for (int j = 0; j < pl.seg.components; ++j) {
        const double f = pl.seg.f_min + (pl.seg.f_max - pl.seg.f_min) * Uf(g);
        comps.push_back(Sinusoid{2 * kPi * f, 2 * kPi * Uf(g), rms * ka});
      }
    };
    for (auto& axis : pl.acc) draw(axis, pl.seg.acc_rms);
    for (auto& axis : pl.gyr) draw(axis, pl.seg.gyr_rms);
    vibs.push_back(std::move(pl));
  }
  return vibs;
}

// Still poses: targets with evenly spread "up" directions and random headings.
std::vector<Quat<double>> planPoses(const SimConfig& c) {
  std::vector<Quat<double>> pose_q;
  if (c.poses <= 0) return pose_q;
  std::mt19937_64 g = featureRng(c.seed, 4);
  std::uniform_real_distribution<double> Uf(0.0, 1.0);
  const double golden = kPi * (3.0 - std::sqrt(5.0));
  for (int k = 0; k < c.poses; ++k) {
    const double z = 1.0 - 2.0 * (k + 0.5) / c.poses, r = std::sqrt(std::max(0.0, 1 - z * z));
    const Vec3<double> up_body(r * std::cos(golden * k), r * std::sin(golden * k), z);
    const Quat<double> align = Quat<double>::FromTwoVectors(up_body, Vec3<double>::UnitZ());
    const Quat<double> head(Eigen::AngleAxis<double>(2 * kPi * Uf(g), Vec3<double>::UnitZ()));
    pose_q.push_back((head * align).normalized());
  }
  return pose_q;
}

// Earth-frame magnetic disturbance at t (sum of the active ones, with their ramps).
Vec3<double> magDisturbance(const SimConfig& c, double t) {
  Vec3<double> d_n = Vec3<double>::Zero();
  for (const auto& d : c.mag_disturbances) {
    double k = 0;
    if (t >= d.t_start && t < d.t_end) {
      k = 1;
      if (d.ramp > 0) k = std::min({1.0, (t - d.t_start) / d.ramp, (d.t_end - t) / d.ramp});
    }
    d_n += k * d.field_earth;
  }
  return d_n;
}

// The vibration's linear acceleration and spurious rate at t (body frame).
struct VibrationAt {
  bool on = false;
  Vec3<double> acc = Vec3<double>::Zero(), gyr = Vec3<double>::Zero();
};
VibrationAt vibrationAt(const std::vector<VibrationPlan>& vibs, double t) {
  VibrationAt v;
  for (const auto& pl : vibs) {
    if (t < pl.seg.t_start || t >= pl.seg.t_end) continue;
    v.on = true;
    for (int k = 0; k < 3; ++k) {
      v.acc(k) += sumSin(pl.acc[k], t);
      v.gyr(k) += sumSin(pl.gyr[k], t);
    }
  }
  return v;
}

// The simulation's state from sample to sample: the main generator (rotation components, initial
// orientation, bias random walks, noise), the feature plans and the true orientation and biases.
class Simulator {
 public:
  explicit Simulator(const SimConfig& c)
      : c_(c),
        dt_(1.0 / c.rate_hz),
        n_(static_cast<std::size_t>(std::llround(c.duration * c.rate_hz))),
        rng_(c.seed) {
    drawRotation();
    if (c.random_initial) q_ = Quat<double>(N_(rng_), N_(rng_), N_(rng_), N_(rng_)).normalized();
    const double dip = c.dip_deg * kPi / 180.0;
    m_n_ = Vec3<double>(0, c.field_norm * std::cos(dip), -c.field_norm * std::sin(dip));
    g_up_ = Vec3<double>(0, 0, c.gravity);
    // --- optional features (their own generators, see featureRng) ---
    has_kg_ = !c.gyr_scale_error.isZero() || c.gyr_misalignment_deg != 0;
    if (has_kg_) kg_ = gyroMatrix(c);
    has_ka_ = c.acc_matrix != Mat3<double>::Identity();
    has_soft_ = c.mag_soft_iron != Mat3<double>::Identity();
    gyr_range_ = c.gyr_range_dps * kPi / 180.0;
    trans_ = planTranslations(c, n_, dt_);
    vibs_ = planVibrations(c);
    pose_q_ = planPoses(c);
    bg_ = c.gyr_bias;
    ba_ = c.acc_bias;
    bm_ = c.mag_bias;
    sg_ = c.gyr_noise / std::sqrt(dt_);
    sa_ = c.acc_noise / std::sqrt(dt_);
    sm_ = c.mag_noise / std::sqrt(dt_);
  }

  SimResult run() {
    SimResult res;
    res.config = c_;
    res.imu.reserve(n_);
    res.truth.reserve(n_);
    for (std::size_t i = 0; i < n_; ++i) step(i, res);
    return res;
  }

 private:
  Vec3<double> randn3() { return Vec3<double>(N_(rng_), N_(rng_), N_(rng_)); }

  // Angular rate: per axis a sum of 4 sinusoids (0.05–0.8 Hz), normalised to peak ≈ max rate.
  void drawRotation() {
    for (auto& axis : comps_) {
      for (auto& k : axis) {
        k.f = 0.05 + 0.75 * U_(rng_);
        k.phase = 2 * kPi * U_(rng_);
        k.amp = 0.5 + 0.5 * U_(rng_);
      }
    }
    double amp_sum = 0;
    for (auto& k : comps_[0]) amp_sum += k.amp;
    peak_ = c_.max_rate_dps * kPi / 180.0;
    // The norm of the 3-axis rate can reach √3 times one axis' peak; scale so |ω| ≤ max rate.
    scale_ = amp_sum > 0 ? peak_ / (amp_sum * std::sqrt(3.0)) * 1.6 : 0.0;
  }

  // The random rotation's rate at t under the motion envelope env (body frame).
  Vec3<double> randomRate(double env, double t) const {
    Vec3<double> w = Vec3<double>::Zero();
    if (env <= 0) return w;
    for (int a = 0; a < 3; ++a) {
      double v = 0;
      for (const auto& k : comps_[a]) v += k.amp * std::sin(2 * kPi * k.f * t + k.phase);
      w(a) = env * scale_ * v;
    }
    if (w.norm() > peak_ && peak_ > 0) w *= peak_ / w.norm();
    return w;
  }

  // Rotation beyond the random one: turns about earth axes (body frame); none while no turn is active.
  std::optional<Vec3<double>> turnRate(double t) const {
    Vec3<double> w_earth = Vec3<double>::Zero();
    for (const auto& tu : c_.turns) {
      const double k = turnEnvelope(tu, t);
      if (k > 0) w_earth += k * tu.rate_dps * kPi / 180.0 * tu.axis_earth.normalized();
    }
    if (w_earth.isZero()) return std::nullopt;
    return Vec3<double>(q_.toRotationMatrix().transpose() * w_earth);
  }

  // Rotation beyond the random one: the moves between still poses (body frame); none while holding.
  std::optional<Vec3<double>> poseRate(double t) {
    const double period = c_.pose_move + c_.pose_hold;
    const auto seg = static_cast<int>(std::floor((t - c_.still_start) / period));
    const double tau = t - c_.still_start - seg * period;
    if (seg >= c_.poses || tau >= c_.pose_move) return std::nullopt;
    if (seg != pose_planned_) {  // plan the move from the current attitude to pose `seg`
      pose_rv_ = logQuat<double>(q_.conjugate() * pose_q_[static_cast<std::size_t>(seg)]);
      pose_planned_ = seg;
    }
    // ∫ (π / 2T) sin(π τ / T) dτ over [0, T] = 1
    return Vec3<double>(pose_rv_ * (kPi / (2 * c_.pose_move)) * std::sin(kPi * tau / c_.pose_move));
  }

  // Earth-frame linear acceleration (shaking and translations) at t; p_n gets the translations' position.
  Vec3<double> linearAcc(double t, Vec3<double>& p_n) const {
    Vec3<double> a_n = Vec3<double>::Zero();
    for (const auto& s : c_.shaking) {
      if (t >= s.t_start && t < s.t_end)
        a_n += s.amplitude * std::sin(2 * kPi * s.frequency * t) * s.dir_earth.normalized();
    }
    p_n.setZero();
    for (const auto& pl : trans_) {
      Vec3<double> p, a;
      evalTranslation(pl, t, p, a);
      p_n += p;
      a_n += a;
    }
    return a_n;
  }

  // The sensor readings of the true motion. (The plain model's expressions are kept as they were,
  // so that its output stays bit-identical.)
  void measure(SimSample& s, const Mat3<double>& R, const Vec3<double>& w, const Vec3<double>& a_n,
               const Vec3<double>& d_n, const VibrationAt& vib) {
    if (has_kg_ || vib.on) {
      const Vec3<double> gw = has_kg_ ? Vec3<double>(kg_ * w) : w;
      s.gyr_body = gw + vib.gyr + bg_ + sg_ * randn3();
    } else {
      s.gyr_body = w + bg_ + sg_ * randn3();
    }
    if (gyr_range_ > 0) s.gyr_body = s.gyr_body.cwiseMax(-gyr_range_).cwiseMin(gyr_range_);
    if (has_ka_ || vib.on) {
      Vec3<double> f = R.transpose() * (a_n + g_up_) + vib.acc;
      if (has_ka_) f = c_.acc_matrix * f;
      s.acc_body = f + ba_ + sa_ * randn3();
    } else {
      s.acc_body = R.transpose() * (a_n + g_up_) + ba_ + sa_ * randn3();
    }
    if (has_soft_) {
      s.mag_body = c_.mag_soft_iron * (R.transpose() * (m_n_ + d_n)) + bm_ + sm_ * randn3();
    } else {
      s.mag_body = R.transpose() * (m_n_ + d_n) + bm_ + sm_ * randn3();
    }
  }

  void step(std::size_t i, SimResult& res) {
    const double t = static_cast<double>(i) * dt_;
    const double env = motionEnvelope(c_, t);
    Vec3<double> w_extra = Vec3<double>::Zero();
    if (const auto turn = c_.turns.empty() ? std::nullopt : turnRate(t)) w_extra += *turn;
    if (const auto pose = c_.poses > 0 && t >= c_.still_start ? poseRate(t) : std::nullopt) w_extra += *pose;
    Vec3<double> w = randomRate(env, t);
    if (!w_extra.isZero()) w += w_extra;
    if (i > 0) {
      q_ = (q_ * expQuat<double>(w * dt_)).normalized();
      // biases: constant + random walk
      bg_ += c_.gyr_bias_rw * std::sqrt(dt_) * randn3();
      ba_ += c_.acc_bias_rw * std::sqrt(dt_) * randn3();
      bm_ += c_.mag_bias_rw * std::sqrt(dt_) * randn3();
    }
    Vec3<double> p_n;
    const Vec3<double> a_n = linearAcc(t, p_n);
    const VibrationAt vib = vibrationAt(vibs_, t);
    const Vec3<double> d_n = magDisturbance(c_, t);
    const Mat3<double> R = q_.toRotationMatrix();
    SimSample s;
    s.t = t;
    measure(s, R, w, a_n, d_n, vib);
    SimTruth tr;
    tr.t = t;
    tr.q_earth_body = q_;
    tr.rate_body = w;
    tr.bias_gyr = bg_;
    tr.bias_acc = ba_;
    tr.bias_mag = bm_;
    tr.lin_acc_body = R.transpose() * a_n;
    if (vib.on) tr.lin_acc_body += vib.acc;
    tr.mag_dist_body = R.transpose() * d_n;
    tr.pos_earth = p_n;
    tr.still = env == 0 && a_n.isZero() && w_extra.isZero() && !vib.on;
    res.imu.push_back(s);
    res.truth.push_back(tr);
  }

  struct Comp {
    double f, phase, amp;
  };

  const SimConfig& c_;
  double dt_;
  std::size_t n_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> N_{0.0, 1.0};
  std::uniform_real_distribution<double> U_{0.0, 1.0};
  Comp comps_[3][4]{};
  double peak_ = 0, scale_ = 0;
  Quat<double> q_ = Quat<double>::Identity();
  Vec3<double> m_n_, g_up_;
  bool has_kg_ = false, has_ka_ = false, has_soft_ = false;
  Mat3<double> kg_ = Mat3<double>::Identity();
  double gyr_range_ = 0;
  std::vector<TranslationPlan> trans_;
  std::vector<VibrationPlan> vibs_;
  std::vector<Quat<double>> pose_q_;
  int pose_planned_ = -1;
  Vec3<double> pose_rv_ = Vec3<double>::Zero();
  Vec3<double> bg_, ba_, bm_;
  double sg_ = 0, sa_ = 0, sm_ = 0;
};

}  // namespace

SimResult simulate(const SimConfig& c) {
  validateConfig(c);
  return Simulator(c).run();
}

std::vector<std::string> simScenarioNames() {
  return {"still", "slow",      "brisk",    "magdist",  "shaking", "bursts",
          "spin",  "vibration", "slowturn", "hardiron", "poses"};
}

namespace {
// The gyroscope of the stress recordings: bias, scale-factor errors of 1–2 % and 0.5° misalignment.
void stressGyro(SimConfig& c) {
  constexpr double d2r = kPi / 180.0;
  c.gyr_bias = Vec3<double>(0.3, -0.2, 0.4) * d2r;
  c.gyr_scale_error = Vec3<double>(0.01, -0.015, 0.02);
  c.gyr_misalignment_deg = 0.5;
}
}  // namespace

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
  } else if (name == "bursts") {
    // Vigorous hand-held translation: three bursts of 2, 5 and 10 g peak at 1–3, 2–5 and 4–8 Hz
    // lasting 20, 40 and 10 s, each returning to its start, while turning at up to 60 °/s; rests
    // between them. Stress gyroscope (stressGyro).
    c.duration = 130;
    c.max_rate_dps = 60;
    c.rest_every = 40;
    c.rest_duration = 6;
    stressGyro(c);
    c.translations.push_back(SimTranslation{10, 30, 2 * 9.81, 1, 3, 1.0, 6});
    c.translations.push_back(SimTranslation{50, 90, 5 * 9.81, 2, 5, 1.0, 6});
    c.translations.push_back(SimTranslation{105, 115, 10 * 9.81, 4, 8, 1.0, 6});
  } else if (name == "spin") {
    // Fast rotation up to 2000 °/s with 4 s breaks every 15 s; stress gyroscope, ±2000 °/s range
    // (the peak is reached on the rate norm, so single axes stay below the range).
    c.duration = 90;
    c.max_rate_dps = 2000;
    c.rest_every = 15;
    c.rest_duration = 4;
    stressGyro(c);
    c.gyr_range_dps = 2000;
  } else if (name == "vibration") {
    // Slow motion with 40 s of vibration: 5 m/s² rms linear acceleration and 0.2 rad/s rms
    // spurious gyroscope reading per axis, 30–150 Hz (aliased at the lower rates).
    c.duration = 90;
    c.max_rate_dps = 45;
    c.rest_every = 30;
    c.rest_duration = 4;
    stressGyro(c);
    SimVibration v;
    v.t_start = 25;
    v.t_end = 65;
    v.acc_rms = 5;
    v.gyr_rms = 0.2;
    c.vibrations.push_back(v);
  } else if (name == "slowturn") {
    // Minutes of slow pans about the vertical: +1 °/s for 60 s, −2 °/s for 120 s, +1.5 °/s for 80 s,
    // with rests between; a 0.25 °/s gyroscope bias.
    c.duration = 300;
    c.max_rate_dps = 0;
    c.gyr_bias = Vec3<double>(0.15, -0.1, 0.17) * d2r;  // |b| ≈ 0.25 °/s
    c.turns.push_back(SimTurn{10, 70, 1.0, Vec3<double>(0, 0, 1), 1.0});
    c.turns.push_back(SimTurn{80, 200, -2.0, Vec3<double>(0, 0, 1), 1.0});
    c.turns.push_back(SimTurn{210, 290, 1.5, Vec3<double>(0, 0, 1), 1.0});
  } else if (name == "hardiron") {
    // Brisk motion through many orientations (for `orient calibrate mag`) with a 15 µT hard iron and
    // a soft iron of a few per cent.
    c.duration = 180;
    c.max_rate_dps = 120;
    c.rest_every = 20;
    c.rest_duration = 3;
    c.gyr_bias = Vec3<double>(0.3, -0.2, 0.4) * d2r;
    c.mag_bias = Vec3<double>(9, -6, 10);
    c.mag_bias *= 15.0 / c.mag_bias.norm();
    c.mag_soft_iron << 1.04, 0.02, -0.01, 0.02, 0.97, 0.015, -0.01, 0.015, 1.01;
  } else if (name == "poses") {
    // 14 still poses (3 s each, 2 s turns between) for `orient calibrate acc`: an accelerometer with
    // offset, scale errors of 1–2 % and misalignment, low noise.
    c.duration = 5 + 14 * 5.0 + 1;
    c.max_rate_dps = 0;
    c.poses = 14;
    c.pose_hold = 3;
    c.pose_move = 2;
    c.gyr_bias = Vec3<double>(0.3, -0.2, 0.4) * d2r;
    c.acc_noise = 0.004;
    c.acc_bias = Vec3<double>(0.12, -0.08, 0.15);
    c.acc_matrix << 1.015, 0.004, -0.003, 0.0, 0.988, 0.005, 0.0, 0.0, 1.02;
  } else {
    std::string names;
    for (const auto& n : simScenarioNames()) names += (names.empty() ? "" : ", ") + n;
    throw std::invalid_argument("unknown scenario '" + name + "' (valid: " + names + ")");
  }
  return c;
}

}  // namespace orient
