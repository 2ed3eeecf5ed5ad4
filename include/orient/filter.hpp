// orient — filter selection: which filter to run (FilterKind, FilterConfig) and AnyFilter, one type
// that holds any of them behind one per-sample interface. The CLI, the evaluation, the report and
// the Python bindings all create and drive their filters through AnyFilter.
//
// The filters: Ekf21 (the two-step EKF, compact model), Paper21 (the same filter with the paper's
// full 21-state model, selected by Ekf21Params::model), Ekf21 inside an Ekf21Smoother (offline
// smoothing of the compact model), Madgwick and Mahony (the classical baselines).
//
// Frames: AnyFilter's orientation is sensor-to-earth in Ekf21Params::frame of its configuration
// (ENU by default), Hamilton [w x y z]. The baselines run in ENU; their estimate is turned to NED on
// request.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>
#include <variant>

#include "orient/ekf21.hpp"
#include "orient/ekf21_smoother.hpp"
#include "orient/errors.hpp"
#include "orient/export.hpp"
#include "orient/madgwick.hpp"
#include "orient/mahony.hpp"
#include "orient/paper21.hpp"

namespace orient {

/// Which filter to run.
enum class FilterKind { Ekf21, Madgwick, Mahony };

/// Parse "ekf21" | "madgwick" | "mahony" (case-sensitive). Throws UsageError listing the names.
[[nodiscard]] ORIENT_API FilterKind parseFilterKind(std::string_view name);
/// The name parseFilterKind() accepts for `kind`.
[[nodiscard]] ORIENT_API std::string_view filterName(FilterKind kind) noexcept;

/// A filter and its parameters. Only the parameter set of `kind` is used.
struct ORIENT_API FilterConfig {
  FilterKind kind = FilterKind::Ekf21;  ///< filter to run
  Ekf21Params ekf;                      ///< Ekf21 parameters; ekf.frame is the output frame of every filter
  Paper21Params paper21;                ///< the p21_* parameters, used when ekf.model is Paper21
  MadgwickParams madgwick;              ///< Madgwick parameters
  MahonyParams mahony;                  ///< Mahony parameters
  bool use_mag = true;                  ///< false: 6D (gyroscope + accelerometer only)
  /// Ekf21 (compact model) only: smooth the whole trial offline (Ekf21Smoother, forward then
  /// Rauch–Tung–Striebel backward) instead of the causal filter's estimates.
  bool smooth = false;
  /// Options of that smoother (the checkpointed scheme above max_records samples).
  Ekf21SmootherOptions smooth_options;
};

/// N samples in row-major N×3 arrays (SI units, sensor frame) for AnyFilter::updateRows().
struct FilterRows {
  const double* gyr = nullptr;  ///< N×3 angular rate [rad/s]
  const double* acc = nullptr;  ///< N×3 specific force [m/s²]
  const double* mag = nullptr;  ///< N×3 magnetic field [µT], or nullptr: 6D updates
  const double* t = nullptr;    ///< N time stamps [s], or nullptr: every sample dt
  std::size_t n = 0;            ///< number of samples
  double dt = 0.0;              ///< [s] the interval of every sample without t; with t, of the first only
};

/// The per-sample outputs of a filter besides its orientation; NaN where the filter does not estimate
/// them (Madgwick: none; Mahony: rate and gyroscope bias only).
struct ORIENT_API FilterEstimates {
  Vec3<double> rate;      ///< bias-corrected angular rate [rad/s], body
  Vec3<double> lin_acc;   ///< linear acceleration, gravity removed [m/s²], body
  Vec3<double> field;     ///< magnetic field [µT], body; NaN after a sample without a magnetometer reading
  Vec3<double> bias_gyr;  ///< gyroscope bias [rad/s]
  Vec3<double> bias_acc;  ///< accelerometer bias [m/s²]
  Vec3<double> bias_mag;  ///< magnetometer bias [µT]; NaN after a sample without a magnetometer reading
};

/// One of the filters, chosen at run time from a FilterConfig.
class ORIENT_API AnyFilter {
 public:
  using Vec3d = Vec3<double>;
  using Quatd = Quat<double>;

  /// The filter of config.kind; for Ekf21, config.ekf.model chooses Ekf21 or Paper21 and
  /// config.smooth runs the Ekf21 inside an Ekf21Smoother. config.use_mag is the caller's to apply.
  /// @throws UsageError if config.smooth is set for a filter other than the compact Ekf21.
  explicit AnyFilter(const FilterConfig& config);

  [[nodiscard]] FilterKind kind() const noexcept { return kind_; }
  [[nodiscard]] Frame frame() const noexcept { return frame_; }

  /// 9D update with the filter's own update(); returns its flags (Ekf21, Paper21) or 0 (baselines).
  std::uint32_t update(const Vec3d& gyr_body, const Vec3d& acc_body, const Vec3d& mag_body, double dt);
  /// 6D update, as update() above.
  std::uint32_t update(const Vec3d& gyr_body, const Vec3d& acc_body, double dt);
  /// One row of a stream in which the magnetometer reading may be absent (mag_body == nullptr).
  /// Ekf21 and Paper21 handle everything themselves (rejection, multi-rate). The baselines have no
  /// multi-rate input: a row whose gyroscope or accelerometer reading is not finite is not passed
  /// to them (kFlagRejected), one without a finite magnetometer reading is a 6D update (kFlagNoMag).
  /// @return the row's flags (kFlag* of ekf21.hpp).
  std::uint32_t updateRow(const Vec3d& gyr_body, const Vec3d& acc_body, const Vec3d* mag_body, double dt);
  /// Flags of a row skipped without calling the filter: kFlagRejected, kFlagNoMag unless has_mag, and
  /// kFlagInitialising while an Ekf21 or Paper21 is not initialised.
  [[nodiscard]] std::uint32_t skipFlags(bool has_mag) const;

  /// Feed rows.n samples, calling visit(i) after sample i (read the estimates from *this there).
  template <typename Visit>
  void updateRows(const FilterRows& rows, Visit&& visit);

  /// Start from this orientation (sensor-to-earth in frame()) instead of initialising from the data;
  /// sigma_rad is the Ekf21 / Paper21 initial orientation uncertainty (unused by the baselines).
  void setInitialOrientation(const Quatd& q_earth_body, double sigma_rad = 0.2);

  /// Orientation, sensor-to-earth in frame(): Ekf21 / Paper21 as they report it (w >= 0), the
  /// baselines' estimate turned to frame() with its sign as the filter keeps it.
  [[nodiscard]] Quatd quaternion() const;
  /// Roll, pitch, yaw (intrinsic ZYX) [rad] in frame() (the baselines': of canonical(quaternion())).
  [[nodiscard]] Vec3d eulerRad() const;
  /// Rate, linear acceleration, field and biases (NaN where not estimated).
  [[nodiscard]] FilterEstimates estimates() const;
  /// Ekf21 / Paper21: not yet initialised from a stationary window; the baselines: false.
  [[nodiscard]] bool initialising() const;

  /// The filter itself, or nullptr when it is of another kind. ekf21() is also the smoother's filter.
  [[nodiscard]] Ekf21<double>* ekf21() noexcept;
  [[nodiscard]] const Ekf21<double>* ekf21() const noexcept;
  [[nodiscard]] Paper21<double>* paper21() noexcept { return std::get_if<Paper21<double>>(&filter_); }
  [[nodiscard]] const Paper21<double>* paper21() const noexcept {
    return std::get_if<Paper21<double>>(&filter_);
  }
  [[nodiscard]] Ekf21Smoother<double>* smoother() noexcept {
    return std::get_if<Ekf21Smoother<double>>(&filter_);
  }
  [[nodiscard]] Madgwick<double>* madgwick() noexcept { return std::get_if<Madgwick<double>>(&filter_); }
  [[nodiscard]] const Madgwick<double>* madgwick() const noexcept {
    return std::get_if<Madgwick<double>>(&filter_);
  }
  [[nodiscard]] Mahony<double>* mahony() noexcept { return std::get_if<Mahony<double>>(&filter_); }
  [[nodiscard]] const Mahony<double>* mahony() const noexcept {
    return std::get_if<Mahony<double>>(&filter_);
  }

 private:
  std::variant<Ekf21<double>, Paper21<double>, Ekf21Smoother<double>, Madgwick<double>, Mahony<double>>
      filter_;
  FilterKind kind_;
  Frame frame_;
  Vec3d last_gyr_ = Vec3d::Zero();  ///< the baselines' last gyroscope sample (their rate estimate)
};

template <typename Visit>
void AnyFilter::updateRows(const FilterRows& rows, Visit&& visit) {
  std::visit(
      [&](auto& f) {
        for (std::size_t i = 0; i < rows.n; ++i) {
          const double dt = rows.t == nullptr || i == 0 ? rows.dt : rows.t[i] - rows.t[i - 1];
          const Vec3d g(rows.gyr[3 * i], rows.gyr[3 * i + 1], rows.gyr[3 * i + 2]);
          const Vec3d a(rows.acc[3 * i], rows.acc[3 * i + 1], rows.acc[3 * i + 2]);
          if (rows.mag != nullptr) {
            f.update(g, a, Vec3d(rows.mag[3 * i], rows.mag[3 * i + 1], rows.mag[3 * i + 2]), dt);
          } else {
            f.update(g, a, dt);
          }
          last_gyr_ = g;
          visit(i);
        }
      },
      filter_);
}

}  // namespace orient
