// orient — offline smoothing for Ekf21: a Rauch–Tung–Striebel smoother over the filter's error
// state [η, x_g, x_a, x_m, m_N, m_U], run backwards over what the forward filter recorded.
//
// The forward pass is Ekf21 itself, unchanged: Ekf21Smoother::update() calls Ekf21::update() and then
// copies, from the public state, what the backward pass needs (Ekf21SmootherRecord: the posterior
// state and covariance, and the gyroscope sample and dt that recompute the transition into the
// sample). The backward pass relinearises nothing: F and Q are recomputed at the forward pass's
// linearisation points. A filter that is not smoothed pays nothing. For a recording too long to
// keep every record, the checkpointed two-pass scheme (Ekf21SmootherOptions::max_records,
// ekf21SmoothCheckpointed) keeps a copy of the forward pass every K samples and regenerates each
// segment's records in the backward pass. docs/ekf21.md ("Offline smoothing") gives the
// equations, the memory figures and where the chain of samples is cut.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <span>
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
  /// Most samples the smoother accepts (0 = no limit); one more makes update() throw
  /// std::length_error.
  std::size_t max_samples = 0;
  /// Most records held in memory at once (0 = no limit: one per sample). A recording longer than
  /// this is smoothed by the checkpointed two-pass scheme with segments of max_records samples
  /// (ekf21SmoothCheckpointed; docs/ekf21.md gives the memory formula): Ekf21Smoother then keeps the
  /// inputs and a snapshot of the forward pass every max_records samples instead of the records,
  /// and smooth(sink) hands out the smoothed records segment by segment. The result is bit-identical
  /// to the all-in-memory smoother's; the cost is one more forward pass.
  std::size_t max_records = 0;
  /// Also smooth the covariance (P^s = P⁺ + G (P^s_{k+1} − P⁻_{k+1}) Gᵀ): needed for covariance(k)
  /// to return the smoothed covariance; about twice the backward pass's cost.
  bool covariance = false;
};

/// One sample as the smoother's forward pass takes it (has_mag = false: a 6D update, mag unused).
template <typename T>
struct Ekf21SmootherInput {
  Vec3<T> gyr = Vec3<T>::Zero(), acc = Vec3<T>::Zero(), mag = Vec3<T>::Zero();
  T dt = T(0);  ///< s
  bool has_mag = true;
};

/// A re-readable recording for the checkpointed smoother: read() is called once in the forward
/// pass and once more, segment by segment from the end, in the backward pass, and must return the
/// same samples each time.
template <typename T>
class Ekf21SmootherSource {
 public:
  virtual ~Ekf21SmootherSource() = default;
  [[nodiscard]] virtual std::size_t size() const = 0;
  /// Samples first .. first + out.size() − 1 into out.
  virtual void read(std::size_t first, std::span<Ekf21SmootherInput<T>> out) const = 0;
};

/// Receives smoothed records: those of samples first .. first + records.size() − 1.
using Ekf21SmoothedSink =
    std::function<void(std::size_t first, std::span<const Ekf21SmootherRecord> records)>;

/// The forward pass of the smoother: the filter and what ties each sample to the previous one.
/// A copyable value: a copy taken before sample k regenerates the records from k on bit for bit.
template <typename T>
struct ORIENT_API Ekf21SmootherForward {
  Ekf21<T> filter;
  T prev_mag_bad_time = T(0);          ///< the previous sample's magnetometer gate timer
  std::uint32_t prev_fit_widened = 0;  ///< the previous sample's count of widened sphere-fit priors
  bool prev_init_done = false;
  bool prev_initialised = false;
  bool started = false;  ///< a sample has been recorded

  explicit Ekf21SmootherForward(const Ekf21Params& params = Ekf21Params()) : filter(params) {}
  /// One sample through the filter; returns its record.
  Ekf21SmootherRecord step(const Ekf21SmootherInput<T>& in);
  /// The record of the filter's current state for a sample whose update returned `flags`.
  Ekf21SmootherRecord record(std::uint32_t flags);
  void reset();
};

extern template struct Ekf21SmootherForward<double>;
extern template struct Ekf21SmootherForward<float>;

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
  std::uint32_t update(const Ekf21SmootherInput<T>& in);
  /// Reserve memory for n samples (throws std::length_error beyond max_samples).
  void reserve(std::size_t n);

  /// The backward pass over everything recorded; afterwards the per-sample getters return the
  /// smoothed estimates and update() is refused until clear().
  /// Throws std::logic_error when the recording is checkpointed (use smooth(sink)).
  void smooth();
  /// The backward pass, handing the smoothed records to `sink`: all at once when they are held in
  /// memory, else segment by segment from the last (options.max_records). The per-sample getters
  /// below are not available for a checkpointed recording (its records are not kept).
  void smooth(const Ekf21SmoothedSink& sink);
  [[nodiscard]] bool smoothed() const { return smoothed_; }
  [[nodiscard]] std::size_t size() const { return n_; }
  /// The recording exceeded options.max_records: inputs and checkpoints are kept, not the records.
  [[nodiscard]] bool checkpointed() const { return !checkpoints_.empty() && n_ > opt_.max_records; }
  /// Segments smoothed separately (the chain is cut at re-initialisations, long gaps, ...).
  [[nodiscard]] std::size_t segments() const { return breaks_; }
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
  /// quaternion() and quaternionEnuState() of a record (as handed out by smooth(sink)).
  [[nodiscard]] static QuatT quaternionOf(const Ekf21SmootherRecord& r, const Ekf21Params& params);
  [[nodiscard]] static QuatT quaternionEnuStateOf(const Ekf21SmootherRecord& r);

  /// The forward filter (its current state is that of the last sample). Use filter() to call
  /// setInitialOrientation() before the first update.
  [[nodiscard]] Ekf21<T>& filter() { return fw_.filter; }
  [[nodiscard]] const Ekf21<T>& filter() const { return fw_.filter; }
  [[nodiscard]] const Ekf21SmootherOptions& options() const { return opt_; }
  /// Bytes held by the recording (capacities of the records, inputs and checkpoints).
  [[nodiscard]] std::size_t memoryBytes() const;

 private:
  std::uint32_t append(const Ekf21SmootherRecord& r);

  Ekf21SmootherForward<T> fw_;
  Ekf21SmootherOptions opt_;
  std::vector<Ekf21SmootherRecord> rec_;
  std::deque<Ekf21SmootherInput<T>> inputs_;          ///< with max_records: every sample's input
  std::vector<Ekf21SmootherForward<T>> checkpoints_;  ///< with max_records: before samples 0, K, 2K, ...
  std::size_t n_ = 0;
  std::size_t breaks_ = 0;  ///< records with link kLinkBreak
  bool smoothed_ = false;
};

extern template class Ekf21Smoother<double>;
extern template class Ekf21Smoother<float>;
using Ekf21Smootherd = Ekf21Smoother<double>;
using Ekf21Smootherf = Ekf21Smoother<float>;

/// Checkpointed two-pass smoothing of `source` (docs/ekf21.md, "Offline smoothing"): the forward pass
/// from `forward` (a filter's state and its ties; left in the state after the last sample) keeps a
/// copy of itself before every `segment`-th sample; the backward pass then, segment by segment from
/// the last, re-runs the forward pass from the segment's checkpoint to regenerate its records,
/// smooths back through them and hands them to `sink` (the last segment first). The records are
/// bit-identical to those of Ekf21Smoother::smooth() over the same samples. Memory:
/// ⌈N / segment⌉ checkpoints and `segment` records and inputs; returns the bytes so held.
/// Throws std::invalid_argument for segment = 0.
template <typename T>
ORIENT_API std::size_t ekf21SmoothCheckpointed(Ekf21SmootherForward<T>& forward,
                                               const Ekf21SmootherSource<T>& source, std::size_t segment,
                                               const Ekf21SmootherOptions& options,
                                               const Ekf21SmoothedSink& sink);

extern template ORIENT_API std::size_t ekf21SmoothCheckpointed<double>(Ekf21SmootherForward<double>&,
                                                                       const Ekf21SmootherSource<double>&,
                                                                       std::size_t,
                                                                       const Ekf21SmootherOptions&,
                                                                       const Ekf21SmoothedSink&);
extern template ORIENT_API std::size_t ekf21SmoothCheckpointed<float>(Ekf21SmootherForward<float>&,
                                                                      const Ekf21SmootherSource<float>&,
                                                                      std::size_t,
                                                                      const Ekf21SmootherOptions&,
                                                                      const Ekf21SmoothedSink&);

/// Batch call: Ekf21 forward over the N samples of `in`, then smoothed (checkpointed when N exceeds
/// options.max_records: then the memory beyond in and out is that of ekf21SmoothCheckpointed); `out` as for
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
