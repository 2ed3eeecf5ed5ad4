// The fast Ekf21 (src/ekf21.cpp: block-structured covariance propagation, Cholesky-based symmetric
// update) against a plain dense reference of the same equations kept here: dense 14×14 F, G, Q,
// dense 3×14 H, and the product-form Joseph update P ← (I − K H) P (I − K H)ᵀ + K R Kᵀ with
// K = P Hᵀ S⁻¹. Both start from the same state (the fast filter's, once its initialisation is
// done) and run a long simulated recording; state and covariance must agree to 1e-9.
//
// Two comparisons:
//  * LogicOff: rest detection, magnetometer rejection, covariance inflation and the accelerometer
//    low-pass switched off; the reference then needs no decision from the fast path at all (it
//    checks the accelerometer gate itself).
//  * FullLogic (defaults): the second step (covariance inflation) is reproduced in the reference,
//    from its own NIS, and its decisions must match the fast path's kFlagAccInflated /
//    kFlagMagInflated; so is the low-pass of the specific force (acc_lowpass_tau) that forms the
//    accelerometer measurement. The rest detection and magnetometer rejection are detection logic
//    in step() (tuned separately); their decisions are taken from the fast path's flags
//    (kFlagRestUpdate: the zero-rate update y_g = x_g + v_g with the mean rate of the still block
//    the fast path had pending; kFlagMagDisturbed: no magnetometer update), and the numerics of
//    every update they imply are reproduced densely.
//    Recordings with rests, a magnetic disturbance and shaking make sure each path is exercised.
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cstdio>

#include "orient/ekf21.hpp"
#include "orient/simulate.hpp"

using namespace orient;

namespace {

using Vec3d = Vec3<double>;
using Mat3d = Mat3<double>;
using Quatd = Quat<double>;
using Mat14 = Eigen::Matrix<double, 14, 14>;
using Vec14 = Eigen::Matrix<double, 14, 1>;
using Mat3x14 = Eigen::Matrix<double, 3, 14>;

// State order [η, x_g, x_a, x_m, m_N, m_U] (14), as Ekf21State::P.
struct DenseEkf {
  Ekf21Params p;
  Quatd q = Quatd::Identity();
  Vec3d bg = Vec3d::Zero(), ba = Vec3d::Zero(), bm = Vec3d::Zero(), mref = Vec3d::Zero();
  Mat14 P = Mat14::Identity();
  Vec3d lp_acc_earth = Vec3d::Zero();  // low-passed specific force, ENU (Params::acc_lowpass_tau)

  void load(const Ekf21State<double>& s) {
    lp_acc_earth = s.lp_acc_earth;
    q = s.q_earth_body;
    bg = s.bias_gyr;
    ba = s.bias_acc;
    bm = s.bias_mag;
    mref = s.mag_ref_earth;
    P = s.P;
  }

  static void gaussMarkov(double lambda, double rw, double dt, double* phi, double* qv) {
    if (lambda <= 0) {
      *phi = 1;
      *qv = rw * rw * dt;
    } else {
      *phi = std::exp(-lambda * dt);
      *qv = rw * rw * (1 - *phi * *phi) / (2 * lambda);
    }
  }

  // P ← F P Fᵀ + G Q Gᵀ, all dense. Noise inputs w = [v_g (gyroscope white noise, rad/s), v_xg,
  // v_xa, v_xm, v_mN, v_mU]; the gyroscope noise enters η through −T R̃' (with J_r ≈ I for the
  // noise, the approximation docs/ekf21.md states), so its variance per sample is N_g²/T.
  void timeUpdate(const Vec3d& gyr, double dt) {
    const Vec3d phi = (gyr - bg) * dt;
    q = (q * expQuat<double>(phi)).normalized();
    const Mat3d R = q.toRotationMatrix();
    double fg, qg, fa, qa, fm, qm;
    gaussMarkov(p.gyr_bias_lambda, p.gyr_bias_rw, dt, &fg, &qg);
    gaussMarkov(p.acc_bias_lambda, p.acc_bias_rw, dt, &fa, &qa);
    gaussMarkov(p.mag_bias_lambda, p.mag_bias_rw, dt, &fm, &qm);
    Mat14 F = Mat14::Identity();
    F.block<3, 3>(0, 3) = -dt * R * rightJacobian(phi);
    F.block<3, 3>(3, 3) *= fg;
    F.block<3, 3>(6, 6) *= fa;
    F.block<3, 3>(9, 9) *= fm;
    Mat14 G = Mat14::Identity();
    G.block<3, 3>(0, 0) = -dt * R;
    Vec14 qd;
    qd << Vec3d::Constant(p.gyr_noise * p.gyr_noise / dt), Vec3d::Constant(qg), Vec3d::Constant(qa),
        Vec3d::Constant(qm), p.mag_ref_rw * p.mag_ref_rw * dt, p.mag_ref_rw * p.mag_ref_rw * dt;
    const Mat14 Q = qd.asDiagonal();
    P = F * P * F.transpose() + G * Q * G.transpose();
  }

  // Eq. (16)–(18) with the second step of §4, product-form Joseph update. Returns the NIS.
  double update(const Vec3d& eps, const Mat3x14& H, double r_var, bool* inflated) {
    Mat3d Rn = r_var * Mat3d::Identity();
    const Mat3d HPHt = H * P * H.transpose();
    Mat3d S = HPHt + Rn;
    const double nis = eps.dot(S.inverse() * eps);
    *inflated = false;
    if (p.covariance_inflation && nis > p.inflation_gate) {
      Rn *= nis / p.inflation_gate;
      S = HPHt + Rn;
      *inflated = true;
    }
    const Eigen::Matrix<double, 14, 3> K = P * H.transpose() * S.inverse();
    const Vec14 dx = K * eps;
    const Mat14 IKH = Mat14::Identity() - K * H;
    P = IKH * P * IKH.transpose() + K * Rn * K.transpose();
    P = (0.5 * (P + P.transpose())).eval();
    q = (expQuat<double>(dx.head<3>()) * q).normalized();
    bg += dx.segment<3>(3);
    ba += dx.segment<3>(6);
    bm += dx.segment<3>(9);
    mref(1) += dx(12);
    mref(2) += dx(13);
    return nis;
  }

  struct Decisions {
    bool acc_applied = false, mag_applied = false, rest_applied = false;
    bool acc_inflated = false, mag_inflated = false;
  };

  // One sample, in the order of Ekf21::step(). `fast_flags` (the fast path's flags of this sample)
  // are used only for the rest-detection and magnetometer-rejection decisions, and only when
  // that logic is on.
  // `rest_angle` / `rest_time` are the still block the fast path's zero-rate update uses when it
  // flags kFlagRestUpdate (its pending block before the sample: ∫ raw rate dt, and its duration).
  Decisions step(const Vec3d& gyr, const Vec3d& acc, const Vec3d& mag, double dt, std::uint32_t fast_flags,
                 const Vec3d& rest_angle, double rest_time) {
    Decisions d;
    timeUpdate(gyr, dt);
    const double an = acc.norm();
    if (an > 0.5 * p.gravity && an < 5 * p.gravity) {
      const Mat3d R = q.toRotationMatrix();
      const Vec3d g_up(0, 0, p.gravity);
      Mat3x14 H = Mat3x14::Zero();
      H.block<3, 3>(0, 0) = R.transpose() * skew(g_up);
      H.block<3, 3>(0, 6).setIdentity();
      Vec3d acc_meas = acc;  // the accelerometer measurement, low-passed in ENU when acc_lowpass_tau > 0
      if (p.acc_lowpass_tau > 0) {
        const Vec3d f_earth = R * (acc - ba);
        if (lp_acc_earth.squaredNorm() == 0) lp_acc_earth = f_earth;
        lp_acc_earth += dt / (p.acc_lowpass_tau + dt) * (f_earth - lp_acc_earth);
        acc_meas = R.transpose() * lp_acc_earth + ba;
      }
      update(acc_meas - (R.transpose() * g_up + ba), H, p.acc_noise * p.acc_noise / dt, &d.acc_inflated);
      d.acc_applied = true;
    }
    const bool mag_usable = mag.norm() > 0 && mag.norm() < 1e4 && mref.squaredNorm() > 0;
    if (mag_usable && !(p.mag_rejection && (fast_flags & kFlagMagDisturbed))) {
      const Mat3d R = q.toRotationMatrix();
      Mat3x14 H = Mat3x14::Zero();
      H.block<3, 3>(0, 0) = R.transpose() * skew(mref);
      if (p.mag_heading_only) H.block<3, 2>(0, 0).setZero();
      H.block<3, 3>(0, 9).setIdentity();
      H.block<3, 2>(0, 12) = R.transpose().rightCols<2>();
      update(mag - (R.transpose() * mref + bm), H, p.mag_noise * p.mag_noise / dt, &d.mag_inflated);
      d.mag_applied = true;
    }
    if (p.rest_detection && (fast_flags & kFlagRestUpdate)) {
      Mat3x14 H = Mat3x14::Zero();
      H.block<3, 3>(0, 3).setIdentity();
      bool inflated;
      update(rest_angle / rest_time - bg, H, p.gyr_noise * p.gyr_noise / rest_time, &inflated);
      d.rest_applied = true;
    }
    return d;
  }
};

struct Comparison {
  double q = 0, bias = 0, mref = 0, P = 0, P_scale = 0;
  long compared = 0, acc_updates = 0, mag_updates = 0, rest_updates = 0, acc_inflated = 0, mag_inflated = 0;
  long mag_skipped = 0, decision_mismatches = 0, reinitialised = 0;
};

// The sphere fit of the raw field (mag_fit_time) is not reproduced here: it is a dense 5×5 update
// every few seconds, checked on its own by Ekf21MagFit.*.
Comparison compare(const SimConfig& config, const Ekf21Params& params_in) {
  Ekf21Params params = params_in;
  params.mag_fit_time = 0;
  const SimResult sim = simulate(config);
  const double dt = 1.0 / config.rate_hz;
  Ekf21<double> fast(params);
  DenseEkf ref;
  ref.p = params;
  bool started = false;
  Comparison c;
  for (std::size_t i = 0; i < sim.imu.size(); ++i) {
    const SimSample& s = sim.imu[i];
    const Vec3d rest_angle = fast.getState().rest.pending_angle[0];
    const double rest_time = fast.getState().rest.pending_time[0];
    const std::uint32_t flags = fast.update(s.gyr_body, s.acc_body, s.mag_body, i == 0 ? 0.0 : dt);
    if (!started) {
      if (fast.getState().init_done) {
        ref.load(fast.getState());
        started = true;
      }
      continue;
    }
    const DenseEkf::Decisions d =
        ref.step(s.gyr_body, s.acc_body, s.mag_body, dt, flags, rest_angle, rest_time);
    c.reinitialised += (flags & kFlagReinitialised) ? 1 : 0;
    c.decision_mismatches += (d.acc_applied == bool(flags & kFlagAccSkipped)) ? 1 : 0;
    c.decision_mismatches += (d.acc_inflated != bool(flags & kFlagAccInflated)) ? 1 : 0;
    c.decision_mismatches += (d.mag_inflated != bool(flags & kFlagMagInflated)) ? 1 : 0;
    c.acc_updates += d.acc_applied;
    c.mag_updates += d.mag_applied;
    c.rest_updates += d.rest_applied;
    c.acc_inflated += d.acc_inflated;
    c.mag_inflated += d.mag_inflated;
    c.mag_skipped += (flags & kFlagMagDisturbed) ? 1 : 0;
    const Ekf21State<double>& st = fast.getState();
    const Quatd qf = canonical(st.q_earth_body), qr = canonical(ref.q);
    c.q = std::max(c.q, (qf.coeffs() - qr.coeffs()).cwiseAbs().maxCoeff());
    c.bias = std::max({c.bias, (st.bias_gyr - ref.bg).cwiseAbs().maxCoeff(),
                       (st.bias_acc - ref.ba).cwiseAbs().maxCoeff(),
                       (st.bias_mag - ref.bm).cwiseAbs().maxCoeff()});
    c.mref = std::max(c.mref, (st.mag_ref_earth - ref.mref).cwiseAbs().maxCoeff());
    c.P = std::max(c.P, (st.P - ref.P).cwiseAbs().maxCoeff());
    c.P_scale = std::max(c.P_scale, ref.P.cwiseAbs().maxCoeff());
    ++c.compared;
  }
  std::printf(
      "  %ld samples compared: max |Δq| %.2e, |Δbias| %.2e, |Δm_n| %.2e, |ΔP| %.2e (max |P| %.2e); "
      "updates acc %ld mag %ld rest %ld, inflated acc %ld mag %ld, mag skipped %ld\n",
      c.compared, c.q, c.bias, c.mref, c.P, c.P_scale, c.acc_updates, c.mag_updates, c.rest_updates,
      c.acc_inflated, c.mag_inflated, c.mag_skipped);
  return c;
}

constexpr double kTol = 1e-9;

void expectAgreement(const Comparison& c) {
  EXPECT_GT(c.compared, 1000);
  EXPECT_LT(c.q, kTol);
  EXPECT_LT(c.bias, kTol);
  EXPECT_LT(c.mref, kTol);
  EXPECT_LT(c.P, kTol);
  EXPECT_EQ(c.decision_mismatches, 0);
  EXPECT_EQ(c.reinitialised, 0);
}

SimConfig longBrisk() {
  SimConfig c = simScenario("brisk");
  c.duration = 300;  // 30,000 samples at 100 Hz
  return c;
}

}  // namespace

TEST(Ekf21Reference, LogicOff) {
  Ekf21Params p;
  p.rest_detection = false;
  p.mag_rejection = false;
  p.covariance_inflation = false;
  p.acc_lowpass_tau = 0;
  const Comparison c = compare(longBrisk(), p);
  expectAgreement(c);
  EXPECT_GT(c.mag_updates, 1000);
  EXPECT_EQ(c.rest_updates, 0);
}

TEST(Ekf21Reference, LogicOffWithGaussMarkovBiases) {
  // λ > 0 exercises the bias scaling blocks of F (φ ≠ 1) in the block propagation.
  Ekf21Params p;
  p.rest_detection = false;
  p.mag_rejection = false;
  p.covariance_inflation = false;
  p.acc_lowpass_tau = 0;
  p.gyr_bias_lambda = 0.01;
  p.acc_bias_lambda = 0.02;
  p.mag_bias_lambda = 0.005;
  SimConfig cfg = simScenario("brisk");
  expectAgreement(compare(cfg, p));
}

TEST(Ekf21Reference, FullLogic) {
  const Ekf21Params p;  // defaults: rest detection, magnetometer rejection, covariance inflation on
  Comparison total;
  for (const SimConfig& cfg : {longBrisk(), simScenario("magdist"), simScenario("shaking")}) {
    const Comparison c = compare(cfg, p);
    expectAgreement(c);
    total.rest_updates += c.rest_updates;
    total.acc_inflated += c.acc_inflated;
    total.mag_inflated += c.mag_inflated;
    total.mag_skipped += c.mag_skipped;
  }
  // The gated paths of the fast update were exercised (a zero-rate update per rest_time / 2 of rest:
  // 83 on these recordings).
  EXPECT_GT(total.rest_updates, 50);
  EXPECT_GT(total.mag_skipped, 100);
}

TEST(Ekf21Reference, SecondStepInflation) {
  // With the accelerometer low-pass and the tuned noise allowances the gate is seldom crossed; a
  // low gate and no low-pass make the second step (S₂ = H P Hᵀ + λR, gain recomputed) act often.
  // The noise densities are set to the simulator's (not the tuned defaults, which leave a wide
  // allowance), so that the NIS follows χ²(3) outside the shaking and far exceeds it within.
  Ekf21Params p;
  p.acc_lowpass_tau = 0;
  p.acc_noise = 0.01;
  p.mag_noise = 0.05;
  p.inflation_gate = 1.0;
  // With these small noises the magnetometer gate would see the field as disturbed for longer than
  // mag_accept_time and re-reference m_n (a path without a flag, not reproduced here).
  p.mag_rejection = false;
  p.rest_detection = false;
  const Comparison c = compare(simScenario("brisk"), p);
  expectAgreement(c);
  EXPECT_GT(c.acc_inflated, 100);
  EXPECT_GT(c.mag_inflated, 100);
}
