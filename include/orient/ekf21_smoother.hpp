// orient — offline smoothing for Ekf21: a Rauch–Tung–Striebel smoother over the filter's error
// state [η, x_g, x_a, x_m, m_N, m_U], run backwards over what the forward filter recorded.
//
// The forward pass is Ekf21 itself, unchanged: Ekf21Smoother::update() calls Ekf21::update() and then
// copies, from the public state, what the backward pass needs (Ekf21SmootherRecord: the posterior
// state and covariance, and the gyroscope sample and dt that recompute the transition into the
// sample). The backward pass relinearises nothing: F and Q are recomputed at the forward pass's
// linearisation points. A filter that is not smoothed pays nothing. docs/ekf21.md ("Offline
// smoothing") gives the equations, the memory figures and where the chain of samples is cut.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "orient/ekf21.hpp"
#include "orient/export.hpp"

namespace orient {

/// What the smoother keeps per sample, in single precision: 127 × 4 = 508 bytes
/// (≈ 508 MB for one hour at 286 Hz). After smooth() the state and covariance fields hold the
/// smoothed values.
struct ORIENT_API Ekf21SmootherRecord {
  float q[4];           ///< posterior q̃ (ENU), [w x y z]
  float bias_gyr[3];    ///< x_g, rad/s
  float bias_acc[3];    ///< x_a, m/s²
  float bias_mag[3];    ///< x_m, µT
  float mag_ref[3];     ///< m_n (ENU), µT
  float P[105];         ///< lower triangle of the 14×14 covariance, column by column
  float gyr[3];         ///< the gyroscope sample that propagated the previous posterior to this one
  float dt;             ///< s, the interval of that propagation
  std::uint32_t flags;  ///< the filter's flags of this sample
  std::uint32_t link;   ///< how this sample is tied to the previous one (Ekf21Smoother::Link)
};

/// Options of the smoother.
struct ORIENT_API Ekf21SmootherOptions {
  /// Most samples the smoother records (0 = no limit); one more makes update() throw
  /// std::length_error. Memory is about kBytesPerSample per sample.
  std::size_t max_samples = 0;
  /// Also smooth the covariance (P^s = P⁺ + G (P^s_{k+1} − P⁻_{k+1}) Gᵀ): needed for covariance(k)
  /// to return the smoothed covariance; about twice the backward pass's cost.
  bool covariance = false;
};

/// Ekf21 forward, then Rauch–Tung–Striebel backward. T = double or float (the filter's type; the
/// backward pass always computes in double).
template <typename T>
class ORIENT_API Ekf21Smoother {
 public:
  using Vec3T = Vec3<T>;
  using QuatT = Quat<T>;
  using MatP = Eigen::Matrix<T, 14, 14>;
  /// How sample k is tied to sample k − 1 in the backward pass.
  enum Link : std::uint32_t {
    kLinkBreak = 0,   ///< no tie: a segment starts here (first sample, re-initialisation, long gap, ...)
    kLinkTransition,  ///< the filter's time update (F, Q recomputed from gyr, dt, flags)
    kLinkSame,        ///< a rejected sample: the state is the previous one, unchanged
  };
  static constexpr std::size_t kBytesPerSample = sizeof(Ekf21SmootherRecord);

  explicit Ekf21Smoother(const Ekf21Params& params = Ekf21Params(),
                         const Ekf21SmootherOptions& options = Ekf21SmootherOptions());

  /// One sample through the forward filter, recorded. Returns the filter's flags.
  /// Throws std::length_error beyond options.max_samples, std::logic_error after smooth().
  std::uint32_t update(const Vec3T& gyr_body, const Vec3T& acc_body, const Vec3T& mag_body, T dt);
  std::uint32_t update(const Vec3T& gyr_body, const Vec3T& acc_body, T dt);  ///< 6D
  /// Reserve memory for n samples (throws std::length_error beyond max_samples).
  void reserve(std::size_t n);

  /// The backward pass over everything recorded; afterwards the per-sample getters return the
  /// smoothed estimates and update() is refused until clear().
  void smooth();
  [[nodiscard]] bool smoothed() const { return smoothed_; }
  [[nodiscard]] std::size_t size() const { return rec_.size(); }
  /// Segments smoothed separately (the chain is cut at re-initialisations, long gaps, ...).
  [[nodiscard]] std::size_t segments() const;
  /// Forget the recording and restart the filter (reset()).
  void clear();

  // --- per sample k < size(): filtered before smooth(), smoothed after ---
  /// Sensor-to-earth in Params::frame, w ≥ 0, with the gyr_latency prediction of Ekf21::quaternion().
  [[nodiscard]] QuatT quaternion(std::size_t k) const;
  [[nodiscard]] QuatT quaternionEnuState(std::size_t k) const;  ///< q̃ (ENU) itself, no latency prediction
  [[nodiscard]] Vec3T gyrBias(std::size_t k) const;
  [[nodiscard]] Vec3T accBias(std::size_t k) const;
  [[nodiscard]] Vec3T magBias(std::size_t k) const;
  [[nodiscard]] Vec3T magRefEarth(std::size_t k) const;
  /// Filtered covariance, or after smooth() with options.covariance the smoothed one.
  [[nodiscard]] MatP covariance(std::size_t k) const;
  [[nodiscard]] std::uint32_t flags(std::size_t k) const;
  [[nodiscard]] const Ekf21SmootherRecord& record(std::size_t k) const { return rec_.at(k); }

  /// The forward filter (its current state is that of the last sample). Use filter() to call
  /// setInitialOrientation() before the first update.
  [[nodiscard]] Ekf21<T>& filter() { return f_; }
  [[nodiscard]] const Ekf21<T>& filter() const { return f_; }
  [[nodiscard]] const Ekf21SmootherOptions& options() const { return opt_; }
  /// Bytes held by the recording (capacity).
  [[nodiscard]] std::size_t memoryBytes() const { return rec_.capacity() * sizeof(Ekf21SmootherRecord); }

 private:
  std::uint32_t append(std::uint32_t flags);

  Ekf21<T> f_;
  Ekf21SmootherOptions opt_;
  std::vector<Ekf21SmootherRecord> rec_;
  bool smoothed_ = false;
  // the previous sample's mag gate (a new field reference, which no flag marks, cuts the chain)
  T prev_mag_bad_time_ = T(0);
  bool prev_init_done_ = false;
  bool prev_initialised_ = false;
};

extern template class Ekf21Smoother<double>;
extern template class Ekf21Smoother<float>;
using Ekf21Smootherd = Ekf21Smoother<double>;
using Ekf21Smootherf = Ekf21Smoother<float>;

/// Batch call: Ekf21 forward over the N samples of `in`, then smoothed; `out` as for
/// Ekf21::updateBatch (rate, linear acceleration and field recomputed with the smoothed biases and
/// orientation). The forward pass starts from `filter`'s state and leaves `filter` in the state
/// after the last sample, as updateBatch would. Throws std::invalid_argument as updateBatch,
/// std::length_error beyond options.max_samples.
template <typename T>
ORIENT_API void ekf21SmoothBatch(Ekf21<T>& filter, const Ekf21BatchInput<T>& in,
                                 const Ekf21BatchOutput<T>& out,
                                 const Ekf21SmootherOptions& options = Ekf21SmootherOptions());
/// The same from a new filter with these parameters.
template <typename T>
ORIENT_API void ekf21SmoothBatch(const Ekf21Params& params, const Ekf21BatchInput<T>& in,
                                 const Ekf21BatchOutput<T>& out,
                                 const Ekf21SmootherOptions& options = Ekf21SmootherOptions());

extern template ORIENT_API void ekf21SmoothBatch<double>(Ekf21<double>&, const Ekf21BatchInput<double>&,
                                                         const Ekf21BatchOutput<double>&,
                                                         const Ekf21SmootherOptions&);
extern template ORIENT_API void ekf21SmoothBatch<float>(Ekf21<float>&, const Ekf21BatchInput<float>&,
                                                        const Ekf21BatchOutput<float>&,
                                                        const Ekf21SmootherOptions&);
extern template ORIENT_API void ekf21SmoothBatch<double>(const Ekf21Params&, const Ekf21BatchInput<double>&,
                                                         const Ekf21BatchOutput<double>&,
                                                         const Ekf21SmootherOptions&);
extern template ORIENT_API void ekf21SmoothBatch<float>(const Ekf21Params&, const Ekf21BatchInput<float>&,
                                                        const Ekf21BatchOutput<float>&,
                                                        const Ekf21SmootherOptions&);

}  // namespace orient
