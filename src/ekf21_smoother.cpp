// Ekf21Smoother: Rauch–Tung–Striebel smoothing over Ekf21's error state (docs/ekf21.md,
// "Offline smoothing").
#include "orient/ekf21_smoother.hpp"

#if defined(__linux__)
#include <sys/mman.h>
#endif

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <span>
#include <stdexcept>
#include <string>

namespace orient {

namespace {

// Asks the kernel to back [p, p + bytes) with huge pages (transparent huge pages in "madvise" mode),
// before the memory is first touched: a recording of a million samples is half a gigabyte, and in
// 4 kB pages its first-touch page faults cost more than the backward pass (measured in a VM). A hint
// only: where it is refused or unsupported nothing changes.
void adviseHugePages(void* p, std::size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  constexpr std::uintptr_t k2M = std::uintptr_t(1) << 21;
  if (bytes < 2 * k2M) return;
  const std::uintptr_t a = reinterpret_cast<std::uintptr_t>(p);
  const std::uintptr_t b = (a + k2M - 1) & ~(k2M - 1), e = (a + bytes) & ~(k2M - 1);
  if (e > b) (void)madvise(reinterpret_cast<void*>(b), e - b, MADV_HUGEPAGE);
#else
  (void)p;
  (void)bytes;
#endif
}

// The recording grows by doubling into a new buffer that is advised before it is filled (std::vector's
// own growth would touch the new buffer before it could be advised).
/// A vector of the record (stored as float).
template <typename T>
Vec3<T> vec3Of(const float (&v)[3]) {
  return Vec3<T>(T(v[0]), T(v[1]), T(v[2]));
}

void growRecords(std::vector<Ekf21SmootherRecord>* rec, std::size_t n) {
  if (n <= rec->capacity()) return;
  std::vector<Ekf21SmootherRecord> next;
  next.reserve(n);
  adviseHugePages(next.data(), n * sizeof(Ekf21SmootherRecord));
  next.insert(next.end(), rec->begin(), rec->end());
  rec->swap(next);
}

using Mat14 = Eigen::Matrix<double, 14, 14>;
using Vec14 = Eigen::Matrix<double, 14, 1>;
using Quatd = Quat<double>;
using Vec3d = Vec3<double>;
using Mat3d = Mat3<double>;

// The smoothing state of one sample, in double: the nominal state and (optionally) its covariance.
struct Nominal {
  Quatd q = Quatd::Identity();
  Vec3d bg = Vec3d::Zero(), ba = Vec3d::Zero(), bm = Vec3d::Zero(), mn = Vec3d::Zero();
};

Nominal loadNominal(const Ekf21SmootherRecord& r) {
  Nominal x;
  x.q = Quatd(r.q[0], r.q[1], r.q[2], r.q[3]);
  x.bg = vec3Of<double>(r.bias_gyr);
  x.ba = vec3Of<double>(r.bias_acc);
  x.bm = vec3Of<double>(r.bias_mag);
  x.mn = vec3Of<double>(r.mag_ref);
  return x;
}

void storeNominal(const Nominal& x, Ekf21SmootherRecord* r) {
  const Quatd q = x.q.normalized();
  r->q[0] = static_cast<float>(q.w());
  r->q[1] = static_cast<float>(q.x());
  r->q[2] = static_cast<float>(q.y());
  r->q[3] = static_cast<float>(q.z());
  for (int i = 0; i < 3; ++i) {
    r->bias_gyr[i] = static_cast<float>(x.bg(i));
    r->bias_acc[i] = static_cast<float>(x.ba(i));
    r->bias_mag[i] = static_cast<float>(x.bm(i));
    r->mag_ref[i] = static_cast<float>(x.mn(i));
  }
}

// The packed lower triangle into the full matrix (both triangles), column by column.
template <int J = 0>
void loadP(const float* packed, Mat14* P) {
  if constexpr (J < 14) {
    constexpr int n = 14 - J;
    const auto col = Eigen::Map<const Eigen::Matrix<float, n, 1>>(packed).template cast<double>();
    P->col(J).template tail<n>() = col;
    P->row(J).template tail<n>() = col.transpose();
    loadP<J + 1>(packed + n, P);
  }
}

void loadP(const Ekf21SmootherRecord& r, Mat14* P) { loadP(r.P, P); }

void storeP(const Mat14& P, Ekf21SmootherRecord* r) {
  int n = 0;
  for (int j = 0; j < 14; ++j) {
    for (int i = j; i < 14; ++i) r->P[n++] = static_cast<float>(P(i, j));
  }
}

void gaussMarkov(double lambda, double rw2, double dt, double* phi, double* q) {
  if (lambda <= 0.0) {
    *phi = 1.0;
    *q = rw2 * dt;
  } else {
    *phi = std::exp(-lambda * dt);
    *q = rw2 * (1.0 - (*phi) * (*phi)) / (2.0 * lambda);
  }
}

// In-place Cholesky factor (lower triangle) of a symmetric positive definite 14×14 matrix, with
// the diagonal's reciprocals in inv_diag; reads and writes the lower triangle only. Right-looking,
// so that every inner loop runs down a contiguous column, and unrolled at compile time (template
// recursion over the pivot J and the column C), so that every column segment has a fixed size:
// with run-time sizes the loop overhead cost more than the 455 multiply-adds.
template <int J, int C>
void choleskyUpdateColumns(Mat14& L) {
  if constexpr (C < 14) {
    L.col(C).template tail<14 - C>() -= L(C, J) * L.col(J).template tail<14 - C>();
    choleskyUpdateColumns<J, C + 1>(L);
  }
}

template <int J = 0>
bool cholesky14(Mat14* A, double* inv_diag) {
  if constexpr (J < 14) {
    Mat14& L = *A;
    const double d = L(J, J);
    if (!(d > 0.0) || !std::isfinite(d)) return false;
    const double l = std::sqrt(d);
    const double inv = 1.0 / l;
    L(J, J) = l;
    inv_diag[J] = inv;
    if constexpr (J < 13) {
      L.col(J).template tail<13 - J>() *= inv;
      choleskyUpdateColumns<J, J + 1>(L);
    }
    return cholesky14<J + 1>(A, inv_diag);
  } else {
    return true;
  }
}

// x ← (L Lᵀ)⁻¹ x, L from cholesky14: forward substitution by columns of L (axpys), back
// substitution by dot products with them (both contiguous), unrolled as cholesky14.
template <int I = 0>
void forwardSubst(const Mat14& L, const double* inv_diag, Vec14& x) {
  if constexpr (I < 14) {
    x(I) *= inv_diag[I];
    if constexpr (I < 13) x.template tail<13 - I>() -= x(I) * L.col(I).template tail<13 - I>();
    forwardSubst<I + 1>(L, inv_diag, x);
  }
}

template <int I = 13>
void backSubst(const Mat14& L, const double* inv_diag, Vec14& x) {
  if constexpr (I >= 0) {
    if constexpr (I < 13) x(I) -= L.col(I).template tail<13 - I>().dot(x.template tail<13 - I>());
    x(I) *= inv_diag[I];
    backSubst<I - 1>(L, inv_diag, x);
  }
}

void cholSolve(const Mat14& L, const double* inv_diag, Vec14& x) {
  forwardSubst(L, inv_diag, x);
  backSubst(L, inv_diag, x);
}

template <typename Derived>
void cholSolve(const Mat14& L, const double* inv_diag, Eigen::MatrixBase<Derived>& X) {
  for (int c = 0; c < X.cols(); ++c) {
    Vec14 x = X.col(c);
    cholSolve(L, inv_diag, x);
    X.col(c) = x;
  }
}

// The time update of Ekf21 (src/ekf21.cpp, timeUpdate) as a linear map, at the forward pass's
// linearisation point: the propagated nominal state, F (through A and the φ) and Q.
struct Transition {
  Quatd q_prior;                     ///< q̃⁻ of the next sample
  Mat3d A;                           ///< ∂η'/∂x_g
  double phi_g, phi_a, phi_m;        ///< bias correlation factors
  double q_eta, q_g, q_a, q_m, q_r;  ///< diagonal of Q per block
};

struct Coeffs {
  double gyr_n2, gyr_sat_n2, gyr_rw2, acc_rw2, mag_rw2, ref_rw2;
  double lg, la, lm;
};

Transition transition(const Coeffs& c, const Nominal& post, const Ekf21SmootherRecord& next) {
  Transition t;
  const double dt = next.dt;
  const Vec3d gyr = vec3Of<double>(next.gyr);
  const Vec3d phi = (gyr - post.bg) * dt;
  Quatd q = post.q * expQuat<double>(phi);
  q.normalize();
  t.q_prior = q;
  const Mat3d R = q.toRotationMatrix();
  t.A = (-dt) * R * rightJacobian<double>(phi);
  gaussMarkov(c.lg, c.gyr_rw2, dt, &t.phi_g, &t.q_g);
  gaussMarkov(c.la, c.acc_rw2, dt, &t.phi_a, &t.q_a);
  gaussMarkov(c.lm, c.mag_rw2, dt, &t.phi_m, &t.q_m);
  t.q_eta = ((next.flags & kFlagGyrSaturated) != 0 ? c.gyr_sat_n2 : c.gyr_n2) * dt;
  t.q_r = c.ref_rw2 * dt;
  return t;
}

// F X for a 14×m block X (F = I except the η rows: + A X_g, and the φ on the bias rows).
template <typename Derived>
void applyF(const Transition& t, Eigen::MatrixBase<Derived>& X) {
  X.template topRows<3>() += t.A * X.template middleRows<3>(3);
  X.template middleRows<3>(3) *= t.phi_g;
  X.template middleRows<3>(6) *= t.phi_a;
  X.template middleRows<3>(9) *= t.phi_m;
}

// Fᵀ y
Vec14 applyFt(const Transition& t, const Vec14& y) {
  Vec14 u = y;
  u.segment<3>(3) = t.phi_g * y.segment<3>(3) + t.A.transpose() * y.head<3>();
  u.segment<3>(6) *= t.phi_a;
  u.segment<3>(9) *= t.phi_m;
  return u;
}

// P⁻ = F P Fᵀ + Q by blocks (as the filter's time update): with D = diag(φ_g I, φ_a I, φ_m I, I₂)
// on the 11 states after η and Mt = P(:, η) + P(:, x_g) Aᵀ (14×3), the η columns become D Mt
// below η, the η,η block Mt_η + A Mt_g, and the rest D P D.
Mat14 propagate(const Transition& t, const Mat14& P) {
  Mat14 Pp = P;
  Eigen::Matrix<double, 14, 3> Mt = P.leftCols<3>();
  Mt.noalias() += P.middleCols<3>(3) * t.A.transpose();
  Mat3d Pee = Mt.topRows<3>();
  Pee.noalias() += t.A * Mt.middleRows<3>(3);
  const double phis[3] = {t.phi_g, t.phi_a, t.phi_m};
  for (int b = 0; b < 3; ++b) {
    if (phis[b] == 1.0) continue;
    const int o = 3 + 3 * b;
    Pp.block<3, 11>(o, 3) *= phis[b];
    Pp.block<11, 3>(3, o) *= phis[b];
    Mt.middleRows<3>(o) *= phis[b];
  }
  Pp.topLeftCorner<3, 3>() = 0.5 * (Pee + Pee.transpose());
  Pp.bottomLeftCorner<11, 3>() = Mt.bottomRows<11>();
  Pp.topRightCorner<3, 11>() = Mt.bottomRows<11>().transpose();
  for (int i = 0; i < 3; ++i) {
    Pp(i, i) += t.q_eta;
    Pp(3 + i, 3 + i) += t.q_g;
    Pp(6 + i, 6 + i) += t.q_a;
    Pp(9 + i, 9 + i) += t.q_m;
  }
  Pp(12, 12) += t.q_r;
  Pp(13, 13) += t.q_r;
  return Pp;
}

Coeffs coeffsOf(const Ekf21Params& p) {
  Coeffs c{};
  c.gyr_n2 = p.gyr_noise * p.gyr_noise;
  c.gyr_sat_n2 = p.gyr_saturated_noise * p.gyr_saturated_noise;
  c.gyr_rw2 = p.gyr_bias_rw * p.gyr_bias_rw;
  c.acc_rw2 = p.acc_bias_rw * p.acc_bias_rw;
  c.mag_rw2 = p.mag_bias_rw * p.mag_bias_rw;
  c.ref_rw2 = p.mag_ref_rw * p.mag_ref_rw;
  c.lg = p.gyr_bias_lambda;
  c.la = p.acc_bias_lambda;
  c.lm = p.mag_bias_lambda;
  return c;
}

// What the backward pass carries from sample k + 1 to sample k: the smoothed state of k + 1 (in
// double), its smoothed covariance (options.covariance) and its record (of which the backward step
// reads the tie to k: link, gyr, dt, flags, none of which smoothing changes).
struct Carry {
  Nominal xs;
  Mat14 Ps;
  Ekf21SmootherRecord next{};
  bool started = false;
};

// One Rauch–Tung–Striebel step through the time update from `cur` to `next` (see smooth()):
// returns false when the prior is not positive definite.
bool rtsStep(const Coeffs& c, bool with_cov, const Ekf21SmootherRecord& next, Ekf21SmootherRecord& cur,
             const Nominal& xf, Nominal& xs, Mat14& Ps) {
  Mat14 Pf, L;
  double inv_diag[14];
  loadP(cur, &Pf);
  const Transition t = transition(c, xf, next);
  const Mat14 Pprior = propagate(t, Pf);
  L = Pprior;
  if (!cholesky14(&L, inv_diag)) return false;
  Vec14 d;
  d.head<3>() = logQuat<double>(xs.q * t.q_prior.conjugate());
  d.segment<3>(3) = xs.bg - xf.bg;
  d.segment<3>(6) = xs.ba - xf.ba;
  d.segment<3>(9) = xs.bm - xf.bm;
  d(12) = xs.mn(1) - xf.mn(1);
  d(13) = xs.mn(2) - xf.mn(2);
  Vec14 y = d;
  cholSolve(L, inv_diag, y);
  const Vec14 dx = Pf.lazyProduct(applyFt(t, y));
  Nominal xn;
  xn.q = expQuat<double>(Vec3d(dx.head<3>())) * xf.q;
  xn.q.normalize();
  xn.bg = xf.bg + dx.segment<3>(3);
  xn.ba = xf.ba + dx.segment<3>(6);
  xn.bm = xf.bm + dx.segment<3>(9);
  xn.mn = xf.mn;
  xn.mn(1) += dx(12);
  xn.mn(2) += dx(13);
  if (with_cov) {
    // Gᵀ = (P⁻)⁻¹ F P⁺
    Mat14 Gt = Pf;
    applyF(t, Gt);
    cholSolve(L, inv_diag, Gt);
    const Mat14 D = Ps - Pprior;
    Mat14 Pn = Pf;
    Pn.noalias() += Gt.transpose() * (D * Gt);
    Ps = 0.5 * (Pn + Pn.transpose());
    storeP(Ps, &cur);
  }
  xs = xn;
  storeNominal(xs, &cur);
  return true;
}

// The backward step from sample k + 1 (`next`, smoothed state in xs, Ps) to sample k (`cur`, its
// record overwritten with the smoothed values).
void backStep(const Coeffs& c, bool with_cov, const Ekf21SmootherRecord& next, Ekf21SmootherRecord& cur,
              Nominal& xs, Mat14& Ps) {
  if (next.link == Ekf21Smootherd::kLinkSame) {
    storeNominal(xs, &cur);
    if (with_cov) storeP(Ps, &cur);
    return;
  }
  const Nominal xf = loadNominal(cur);
  if (next.link == Ekf21Smootherd::kLinkTransition && rtsStep(c, with_cov, next, cur, xf, xs, Ps)) return;
  // A segment starts at `next`, or a prior that is not positive definite (single-precision rounding
  // of a nearly singular P⁺): the chain is cut here, sample k keeps its filtered estimate.
  xs = xf;
  if (with_cov) loadP(cur, &Ps);
}

// The backward pass over consecutive records r (overwritten with the smoothed ones), the carry
// holding what comes after them (nothing when !carry.started: r ends the recording).
void backwardSweep(const Coeffs& c, bool with_cov, std::span<Ekf21SmootherRecord> r, Carry& carry) {
  if (r.empty()) return;
  std::size_t k = r.size();
  if (!carry.started) {
    carry.xs = loadNominal(r[k - 1]);
    if (with_cov) loadP(r[k - 1], &carry.Ps);
    carry.next = r[k - 1];
    carry.started = true;
    --k;
  }
  while (k > 0) {
    --k;
    const Ekf21SmootherRecord& next = k + 1 < r.size() ? r[k + 1] : carry.next;
    backStep(c, with_cov, next, r[k], carry.xs, carry.Ps);
  }
  carry.next = r[0];
}

template <typename T>
std::size_t segmentCount(std::size_t n, std::size_t segment) {
  return n == 0 ? 0 : (n - 1) / segment + 1;
}

// The backward half of the checkpointed scheme: checkpoints[j] is the forward pass before sample
// j · segment of `source`.
template <typename T>
std::size_t backwardCheckpointed(const std::vector<Ekf21SmootherForward<T>>& checkpoints,
                                 const Ekf21SmootherSource<T>& source, std::size_t segment,
                                 const Ekf21SmootherOptions& options, const Ekf21SmoothedSink& sink) {
  const std::size_t n = source.size();
  const std::size_t nseg = segmentCount<T>(n, segment);
  if (checkpoints.size() < nseg) throw std::logic_error("ekf21SmoothCheckpointed: missing checkpoints");
  if (nseg == 0) return 0;
  const Coeffs c = coeffsOf(checkpoints[0].filter.params());
  std::vector<Ekf21SmootherInput<T>> buf(std::min(segment, n));
  std::vector<Ekf21SmootherRecord> seg(buf.size());
  Carry carry;
  for (std::size_t j = nseg; j-- > 0;) {
    const std::size_t first = j * segment, count = std::min(segment, n - first);
    source.read(first, std::span(buf).first(count));
    Ekf21SmootherForward<T> fw = checkpoints[j];
    for (std::size_t i = 0; i < count; ++i) seg[i] = fw.step(buf[i]);
    const std::span<Ekf21SmootherRecord> s = std::span(seg).first(count);
    backwardSweep(c, options.covariance, s, carry);
    sink(first, s);
  }
  return checkpoints.capacity() * sizeof(Ekf21SmootherForward<T>) +
         buf.capacity() * sizeof(Ekf21SmootherInput<T>) + seg.capacity() * sizeof(Ekf21SmootherRecord);
}

template <typename T>
class DequeSource final : public Ekf21SmootherSource<T> {
 public:
  explicit DequeSource(const std::deque<Ekf21SmootherInput<T>>& d) : d_(d) {}
  [[nodiscard]] std::size_t size() const override { return d_.size(); }
  void read(std::size_t first, std::span<Ekf21SmootherInput<T>> out) const override {
    std::copy_n(d_.begin() + static_cast<std::ptrdiff_t>(first), out.size(), out.begin());
  }

 private:
  const std::deque<Ekf21SmootherInput<T>>& d_;
};

void throwTooMany(std::size_t n, std::size_t max_samples) {
  throw std::length_error("Ekf21Smoother: " + std::to_string(n) +
                          " samples exceed max_samples = " + std::to_string(max_samples) + " (" +
                          std::to_string(sizeof(Ekf21SmootherRecord)) + " bytes per sample)");
}

// The filter's state into the record (single precision).
template <typename T>
void fillState(const Ekf21State<T>& s, Ekf21SmootherRecord* r) {
  r->q[0] = static_cast<float>(s.q_earth_body.w());
  r->q[1] = static_cast<float>(s.q_earth_body.x());
  r->q[2] = static_cast<float>(s.q_earth_body.y());
  r->q[3] = static_cast<float>(s.q_earth_body.z());
  for (int i = 0; i < 3; ++i) {
    r->bias_gyr[i] = static_cast<float>(s.bias_gyr(i));
    r->bias_acc[i] = static_cast<float>(s.bias_acc(i));
    r->bias_mag[i] = static_cast<float>(s.bias_mag(i));
    r->mag_ref[i] = static_cast<float>(s.mag_ref_earth(i));
    r->gyr[i] = static_cast<float>(s.last_gyr(i));
  }
  int n = 0;
  for (int j = 0; j < 14; ++j) {
    for (int i = j; i < 14; ++i) r->P[n++] = static_cast<float>(s.P(i, j));
  }
  r->dt = static_cast<float>(s.last_dt);
}

}  // namespace

// ---- forward pass ----------------------------------------------------------------------------------

template <typename T>
Ekf21SmootherRecord Ekf21SmootherForward<T>::record(std::uint32_t flags) {
  const Ekf21State<T>& s = filter.getState();
  const Ekf21Params& p = filter.params();
  Ekf21SmootherRecord r;
  fillState(s, &r);
  r.flags = flags;
  // The tie to the previous sample. A new field reference (mag_accept_time) carries no flag: it is
  // the only way the gate's timer returns from "off" to 0 with ok_time set to its initial 1e9.
  using S = Ekf21Smoother<T>;
  std::uint32_t link = S::kLinkTransition;
  if (!started || !s.initialised || !prev_initialised) {
    link = S::kLinkBreak;
  } else if ((flags & kFlagRejected) != 0) {
    link = S::kLinkSame;
  } else if ((flags & kFlagReinitialised) != 0 || !(s.last_dt <= T(p.max_dt)) ||
             (!prev_init_done && s.init_done && s.init.win_time >= T(p.init_window)) ||
             (prev_mag_bad_time > T(0) && s.mag_gate.bad_time == T(0) && s.mag_gate.ok_time == T(1e9)) ||
             s.mag_fit.widened != prev_fit_widened) {
    // (a widened prior of the sphere fit is a new hard iron: a magnet fixed to the sensor, not one
    // it had before)
    link = S::kLinkBreak;
  }
  r.link = link;
  started = true;
  prev_initialised = s.initialised;
  prev_init_done = s.init_done;
  prev_mag_bad_time = s.mag_gate.bad_time;
  prev_fit_widened = s.mag_fit.widened;
  return r;
}

template <typename T>
Ekf21SmootherRecord Ekf21SmootherForward<T>::step(const Ekf21SmootherInput<T>& in) {
  return record(in.has_mag ? filter.update(in.gyr, in.acc, in.mag, in.dt)
                           : filter.update(in.gyr, in.acc, in.dt));
}

template <typename T>
void Ekf21SmootherForward<T>::reset() {
  filter.reset();
  prev_mag_bad_time = T(0);
  prev_fit_widened = 0;
  prev_init_done = false;
  prev_initialised = false;
  started = false;
}

// ---- Ekf21Smoother ---------------------------------------------------------------------------------

template <typename T>
Ekf21Smoother<T>::Ekf21Smoother(const Ekf21Params& params, const Ekf21SmootherOptions& options)
    : fw_(params), opt_(options) {}

template <typename T>
void Ekf21Smoother<T>::reserve(std::size_t n) {
  if (opt_.max_samples > 0 && n > opt_.max_samples) throwTooMany(n, opt_.max_samples);
  growRecords(&rec_, opt_.max_records > 0 ? std::min(n, opt_.max_records) : n);
}

template <typename T>
std::uint32_t Ekf21Smoother<T>::update(const Vec3T& gyr, const Vec3T& acc, const Vec3T& mag, T dt) {
  Ekf21SmootherInput<T> in;
  in.gyr = gyr;
  in.acc = acc;
  in.mag = mag;
  in.dt = dt;
  return update(in);
}

template <typename T>
std::uint32_t Ekf21Smoother<T>::update(const Vec3T& gyr, const Vec3T& acc, T dt) {
  Ekf21SmootherInput<T> in;
  in.gyr = gyr;
  in.acc = acc;
  in.dt = dt;
  in.has_mag = false;
  return update(in);
}

template <typename T>
std::uint32_t Ekf21Smoother<T>::update(const Ekf21SmootherInput<T>& in) {
  if (smoothed_) throw std::logic_error("Ekf21Smoother::update after smooth(): call clear() first");
  if (opt_.max_samples > 0 && n_ >= opt_.max_samples) throwTooMany(n_ + 1, opt_.max_samples);
  const std::size_t k = opt_.max_records;
  if (k > 0) {
    if (n_ % k == 0) checkpoints_.push_back(fw_);
    inputs_.push_back(in);
  }
  const Ekf21SmootherRecord r = fw_.step(in);
  ++n_;
  breaks_ += r.link == kLinkBreak ? 1 : 0;
  if (k == 0 || n_ <= k) return append(r);
  if (rec_.capacity() > 0) std::vector<Ekf21SmootherRecord>().swap(rec_);  // checkpointed from here on
  return r.flags;
}

template <typename T>
std::uint32_t Ekf21Smoother<T>::append(const Ekf21SmootherRecord& r) {
  if (rec_.size() == rec_.capacity()) {
    std::size_t next = std::max<std::size_t>(2 * rec_.capacity(), 4096);
    if (opt_.max_samples > 0) next = std::min(next, opt_.max_samples);
    if (opt_.max_records > 0) next = std::min(next, opt_.max_records);
    growRecords(&rec_, std::max(next, rec_.size() + 1));
  }
  rec_.push_back(r);
  return r.flags;
}

template <typename T>
void Ekf21Smoother<T>::clear() {
  rec_.clear();
  inputs_.clear();
  checkpoints_.clear();
  fw_.reset();
  n_ = 0;
  breaks_ = 0;
  smoothed_ = false;
}

template <typename T>
std::size_t Ekf21Smoother<T>::memoryBytes() const {
  return rec_.capacity() * sizeof(Ekf21SmootherRecord) + inputs_.size() * sizeof(Ekf21SmootherInput<T>) +
         checkpoints_.capacity() * sizeof(Ekf21SmootherForward<T>);
}

// The backward pass. With x⁺_k, P⁺_k the forward posterior of sample k (η = 0: the filter
// relinearises after each update) and x⁻_{k+1} = f(x⁺_k), P⁻_{k+1} = F P⁺_k Fᵀ + Q its propagation
// to the next sample, the smoothed estimate of sample k + 1, x^s_{k+1}, differs from the prior by
//   δ_{k+1} = x^s_{k+1} ⊖ x⁻_{k+1} = [Log(q^s q̃⁻⁻¹), x_g^s − x_g⁻, ...]
// in the error coordinates of that prior, and
//   δx_k = G_k δ_{k+1},  G_k = P⁺_k Fᵀ (P⁻_{k+1})⁻¹,   x^s_k = x⁺_k ⊕ δx_k,
//   P^s_k = P⁺_k + G_k (P^s_{k+1} − P⁻_{k+1}) G_kᵀ   (options.covariance).
// δx_k is evaluated as P⁺_k Fᵀ y with P⁻_{k+1} y = δ_{k+1} (one Cholesky factor, two
// substitutions), so the mean alone costs no 14×14 product. P^s_{k+1} is taken in the
// coordinates of the prior (the reparametrisation between the two is I up to |δη|).
template <typename T>
void Ekf21Smoother<T>::smooth() {
  if (smoothed_) return;
  if (checkpointed())
    throw std::logic_error("Ekf21Smoother::smooth: the recording exceeds max_records, use smooth(sink)");
  Carry carry;
  backwardSweep(coeffsOf(fw_.filter.params()), opt_.covariance, std::span(rec_), carry);
  smoothed_ = true;
}

template <typename T>
void Ekf21Smoother<T>::smooth(const Ekf21SmoothedSink& sink) {
  if (!checkpointed()) {
    smooth();
    sink(0, std::span<const Ekf21SmootherRecord>(rec_));
    return;
  }
  if (smoothed_)
    throw std::logic_error("Ekf21Smoother::smooth(sink): a checkpointed recording is smoothed once");
  backwardCheckpointed(checkpoints_, DequeSource<T>(inputs_), opt_.max_records, opt_, sink);
  smoothed_ = true;
}

template <typename T>
typename Ekf21Smoother<T>::QuatT Ekf21Smoother<T>::quaternionEnuStateOf(const Ekf21SmootherRecord& r) {
  return QuatT(T(r.q[0]), T(r.q[1]), T(r.q[2]), T(r.q[3])).normalized();
}

template <typename T>
typename Ekf21Smoother<T>::QuatT Ekf21Smoother<T>::quaternionOf(const Ekf21SmootherRecord& r,
                                                                const Ekf21Params& p) {
  QuatT q = quaternionEnuStateOf(r);
  if (p.gyr_latency > 0.0 && (r.flags & kFlagRejected) == 0) {
    const Vec3T rate = vec3Of<T>(r.gyr) - vec3Of<T>(r.bias_gyr);
    q = (q * expQuat<T>(Vec3T(rate * T(p.gyr_latency)))).normalized();
  }
  if (p.frame == Frame::NED) q = enuToNed(q);
  return canonical(q);
}

template <typename T>
typename Ekf21Smoother<T>::QuatT Ekf21Smoother<T>::quaternionEnuState(std::size_t k) const {
  return quaternionEnuStateOf(rec_.at(k));
}

template <typename T>
typename Ekf21Smoother<T>::QuatT Ekf21Smoother<T>::quaternion(std::size_t k) const {
  return quaternionOf(rec_.at(k), fw_.filter.params());
}

template <typename T>
typename Ekf21Smoother<T>::Vec3T Ekf21Smoother<T>::gyrBias(std::size_t k) const {
  return vec3Of<T>(rec_.at(k).bias_gyr);
}

template <typename T>
typename Ekf21Smoother<T>::Vec3T Ekf21Smoother<T>::accBias(std::size_t k) const {
  return vec3Of<T>(rec_.at(k).bias_acc);
}

template <typename T>
typename Ekf21Smoother<T>::Vec3T Ekf21Smoother<T>::magBias(std::size_t k) const {
  return vec3Of<T>(rec_.at(k).bias_mag);
}

template <typename T>
typename Ekf21Smoother<T>::Vec3T Ekf21Smoother<T>::magRefEarth(std::size_t k) const {
  return vec3Of<T>(rec_.at(k).mag_ref);
}

template <typename T>
typename Ekf21Smoother<T>::MatP Ekf21Smoother<T>::covariance(std::size_t k) const {
  Mat14 P;
  loadP(rec_.at(k), &P);
  return P.cast<T>();
}

template <typename T>
std::uint32_t Ekf21Smoother<T>::flags(std::size_t k) const {
  return rec_.at(k).flags;
}

// ---- checkpointed scheme ---------------------------------------------------------------------------

template <typename T>
std::size_t ekf21SmoothCheckpointed(Ekf21SmootherForward<T>& forward, const Ekf21SmootherSource<T>& source,
                                    std::size_t segment, const Ekf21SmootherOptions& options,
                                    const Ekf21SmoothedSink& sink) {
  if (segment == 0) throw std::invalid_argument("ekf21SmoothCheckpointed: segment must be > 0");
  const std::size_t n = source.size();
  if (options.max_samples > 0 && n > options.max_samples) throwTooMany(n, options.max_samples);
  std::vector<Ekf21SmootherForward<T>> checkpoints;
  checkpoints.reserve(segmentCount<T>(n, segment));
  {
    std::vector<Ekf21SmootherInput<T>> buf(std::min(segment, n));
    for (std::size_t first = 0; first < n; first += segment) {
      const std::size_t count = std::min(segment, n - first);
      checkpoints.push_back(forward);
      source.read(first, std::span(buf).first(count));
      for (std::size_t i = 0; i < count; ++i) (void)forward.step(buf[i]);
    }
  }
  return backwardCheckpointed(checkpoints, source, segment, options, sink);
}

// ---- batch -----------------------------------------------------------------------------------------

namespace {

template <typename T>
Vec3<T> at3(std::span<const T> s, std::size_t i) {
  return Vec3<T>(s[3 * i], s[3 * i + 1], s[3 * i + 2]);
}

template <typename T>
void put3(std::span<T> dst, std::size_t i, const Vec3<T>& v) {
  if (dst.empty()) return;
  dst[3 * i] = v(0);
  dst[3 * i + 1] = v(1);
  dst[3 * i + 2] = v(2);
}

// The batch's samples as the forward pass takes them: a row the masks mark absent for a sensor is
// given to the filter as NaN (absent) for it.
template <typename T>
class BatchSource final : public Ekf21SmootherSource<T> {
 public:
  explicit BatchSource(const Ekf21BatchInput<T>& in) : in_(in) {}
  [[nodiscard]] std::size_t size() const override { return in_.gyr_body.size() / 3; }
  void read(std::size_t first, std::span<Ekf21SmootherInput<T>> out) const override {
    for (std::size_t j = 0; j < out.size(); ++j) out[j] = at(first + j);
  }

 private:
  [[nodiscard]] Ekf21SmootherInput<T> at(std::size_t i) const {
    const Vec3<T> absent = Vec3<T>::Constant(std::numeric_limits<T>::quiet_NaN());
    Ekf21SmootherInput<T> s;
    s.dt = in_.t.empty() ? in_.dt : (i == 0 ? T(0) : in_.t[i] - in_.t[i - 1]);
    s.gyr = at3(in_.gyr_body, i);
    s.acc = !in_.acc_present.empty() && in_.acc_present[i] == 0 ? absent : at3(in_.acc_body, i);
    s.has_mag = !in_.mag_body.empty();
    if (s.has_mag)
      s.mag = !in_.mag_present.empty() && in_.mag_present[i] == 0 ? absent : at3(in_.mag_body, i);
    return s;
  }
  const Ekf21BatchInput<T>& in_;
};

// The size checks of updateBatch (on an empty run of it, for the same messages), and of the outputs.
template <typename T>
void checkBatch(const Ekf21Params& params, const Ekf21BatchInput<T>& in, const Ekf21BatchOutput<T>& out) {
  if (in.gyr_body.size() % 3 != 0) throw std::invalid_argument("ekf21SmoothBatch: gyr size not 3N");
  const std::size_t n3 = in.gyr_body.size();
  if (in.acc_body.size() != n3 || (!in.mag_body.empty() && in.mag_body.size() != n3) ||
      (!in.t.empty() && in.t.size() * 3 != n3)) {
    Ekf21<T> probe(params);  // a filter of its own: the checks must not touch the caller's
    probe.updateBatch(in, Ekf21BatchOutput<T>{});  // throws with the message naming the input
  }
  const std::size_t n = n3 / 3;
  auto check = [n](std::size_t got, std::size_t per, const char* what) {
    if (got == 0 || got == per * n) return;
    throw std::invalid_argument(std::string("ekf21SmoothBatch: ") + what + " has " + std::to_string(got) +
                                " values, expected " + std::to_string(per * n));
  };
  check(out.quat.size(), 4, "quat");
  check(out.euler_deg.size(), 3, "euler_deg");
  check(out.rate_body.size(), 3, "rate_body");
  check(out.lin_acc_body.size(), 3, "lin_acc_body");
  check(out.field_body.size(), 3, "field_body");
  check(out.bias_gyr.size(), 3, "bias_gyr");
  check(out.bias_acc.size(), 3, "bias_acc");
  check(out.bias_mag.size(), 3, "bias_mag");
  check(out.flags.size(), 1, "flags");
  if (in.t.empty() && !(in.dt > T(0))) throw std::invalid_argument("ekf21SmoothBatch: need t or dt > 0");
}

// The outputs of sample i from its smoothed record: rate, linear acceleration and field recomputed
// with the smoothed biases and orientation.
template <typename T>
void writeSample(const Ekf21Params& params, const Ekf21BatchInput<T>& in, const Ekf21BatchOutput<T>& out,
                 std::size_t i, const Ekf21SmootherRecord& r) {
  using V3 = Vec3<T>;
  const T nan = std::numeric_limits<T>::quiet_NaN();
  if (!out.quat.empty() || !out.euler_deg.empty()) {
    const Quat<T> q = Ekf21Smoother<T>::quaternionOf(r, params);
    if (!out.quat.empty()) {
      out.quat[4 * i] = q.w();
      out.quat[4 * i + 1] = q.x();
      out.quat[4 * i + 2] = q.y();
      out.quat[4 * i + 3] = q.z();
    }
    if (!out.euler_deg.empty())
      put3(out.euler_deg, i, V3(quatToEuler(q).unaryExpr([](T a) { return rad2deg(a); })));
  }
  const V3 bg = vec3Of<T>(r.bias_gyr), ba = vec3Of<T>(r.bias_acc), bm = vec3Of<T>(r.bias_mag);
  put3(out.rate_body, i, V3(at3(in.gyr_body, i) - bg));
  if (!out.lin_acc_body.empty()) {
    const V3 a = at3(in.acc_body, i);
    const Mat3<T> R = Ekf21Smoother<T>::quaternionEnuStateOf(r).toRotationMatrix();
    const bool ok =
        (in.acc_present.empty() || in.acc_present[i] != 0) && a.allFinite() && a.squaredNorm() > T(0);
    put3(out.lin_acc_body, i, ok ? V3(a - ba - T(params.gravity) * R.row(2).transpose()) : V3::Constant(nan));
  }
  if (!out.field_body.empty()) {
    const bool here = !in.mag_body.empty() && (in.mag_present.empty() || in.mag_present[i] != 0);
    const V3 m = here ? at3(in.mag_body, i) : V3::Constant(nan);
    const bool ok = m.allFinite() && m.squaredNorm() > T(0);
    const T gamma_scale = T(1.0 - params.gamma * params.gamma);
    put3(out.field_body, i, ok ? V3((m - bm) / gamma_scale) : V3::Constant(nan));
  }
  put3(out.bias_gyr, i, bg);
  put3(out.bias_acc, i, ba);
  put3(out.bias_mag, i, bm);
  if (!out.flags.empty()) out.flags[i] = r.flags;
}

}  // namespace

template <typename T>
void ekf21SmoothBatch(const Ekf21Params& params, const Ekf21BatchInput<T>& in, const Ekf21BatchOutput<T>& out,
                      const Ekf21SmootherOptions& options) {
  Ekf21<T> filter(params);
  ekf21SmoothBatch(filter, in, out, options);
}

template <typename T>
void ekf21SmoothBatch(Ekf21<T>& filter, const Ekf21BatchInput<T>& in, const Ekf21BatchOutput<T>& out,
                      const Ekf21SmootherOptions& options) {
  const Ekf21Params& params = filter.params();
  checkBatch(params, in, out);
  const BatchSource<T> source(in);
  const std::size_t n = source.size();
  const Ekf21SmoothedSink sink = [&](std::size_t first, std::span<const Ekf21SmootherRecord> recs) {
    for (std::size_t j = 0; j < recs.size(); ++j) writeSample(params, in, out, first + j, recs[j]);
  };
  if (options.max_records > 0 && n > options.max_records) {
    // the inputs are in memory already: the checkpointed scheme reads them again, copies nothing
    Ekf21SmootherForward<T> fw(params);
    fw.filter.setState(filter.getState());
    ekf21SmoothCheckpointed(fw, source, options.max_records, options, sink);
    filter.setState(fw.filter.getState());
    return;
  }
  Ekf21Smoother<T> sm(params, options);
  sm.reserve(n);
  sm.filter().setState(filter.getState());
  std::vector<Ekf21SmootherInput<T>> buf(1);
  for (std::size_t i = 0; i < n; ++i) {
    source.read(i, std::span(buf));
    sm.update(buf[0]);
  }
  sm.smooth(sink);
  filter.setState(sm.filter().getState());
}

template struct Ekf21SmootherForward<double>;
template struct Ekf21SmootherForward<float>;
template class Ekf21Smoother<double>;
template class Ekf21Smoother<float>;
template ORIENT_API std::size_t ekf21SmoothCheckpointed<double>(Ekf21SmootherForward<double>&,
                                                                const Ekf21SmootherSource<double>&,
                                                                std::size_t, const Ekf21SmootherOptions&,
                                                                const Ekf21SmoothedSink&);
template ORIENT_API std::size_t ekf21SmoothCheckpointed<float>(Ekf21SmootherForward<float>&,
                                                               const Ekf21SmootherSource<float>&, std::size_t,
                                                               const Ekf21SmootherOptions&,
                                                               const Ekf21SmoothedSink&);
template ORIENT_API void ekf21SmoothBatch<double>(Ekf21<double>&, const Ekf21BatchInput<double>&,
                                                  const Ekf21BatchOutput<double>&,
                                                  const Ekf21SmootherOptions&);
template ORIENT_API void ekf21SmoothBatch<float>(Ekf21<float>&, const Ekf21BatchInput<float>&,
                                                 const Ekf21BatchOutput<float>&, const Ekf21SmootherOptions&);
template ORIENT_API void ekf21SmoothBatch<double>(const Ekf21Params&, const Ekf21BatchInput<double>&,
                                                  const Ekf21BatchOutput<double>&,
                                                  const Ekf21SmootherOptions&);
template ORIENT_API void ekf21SmoothBatch<float>(const Ekf21Params&, const Ekf21BatchInput<float>&,
                                                 const Ekf21BatchOutput<float>&, const Ekf21SmootherOptions&);

}  // namespace orient
