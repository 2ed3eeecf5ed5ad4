// orient — filter selection and the run-time filter wrapper AnyFilter (see filter.hpp).
#include "orient/filter.hpp"

#include <limits>
#include <string>
#include <type_traits>

#include "orient/errors.hpp"
#include "orient/rotation.hpp"

namespace orient {

namespace {

using Vec3d = Vec3<double>;
using Quatd = Quat<double>;

template <typename F, typename Filter>
constexpr bool kIs = std::is_same_v<std::remove_cvref_t<Filter>, F>;

// The two filters with the Ekf21 interface (flags, estimates, getState()).
template <typename Filter>
constexpr bool kIsEkf = kIs<Ekf21<double>, Filter> || kIs<Paper21<double>, Filter>;

void checkSmoothable(const FilterConfig& config) {
  if (config.smooth && (config.kind != FilterKind::Ekf21 || config.ekf.model != Ekf21Model::Compact)) {
    throw UsageError(
        "smoothing is implemented for the compact ekf21 filter only (not " +
        std::string(config.kind == FilterKind::Ekf21 ? "model paper21" : filterName(config.kind)) + ")");
  }
}

using Variant =
    std::variant<Ekf21<double>, Paper21<double>, Ekf21Smoother<double>, Madgwick<double>, Mahony<double>>;

Variant makeFilter(const FilterConfig& config) {
  checkSmoothable(config);
  switch (config.kind) {
    case FilterKind::Madgwick:
      return Variant(std::in_place_type<Madgwick<double>>, config.madgwick);
    case FilterKind::Mahony:
      return Variant(std::in_place_type<Mahony<double>>, config.mahony);
    case FilterKind::Ekf21:
      break;
  }
  if (config.ekf.model == Ekf21Model::Paper21)
    return Variant(std::in_place_type<Paper21<double>>, config.ekf, config.paper21);
  if (config.smooth)
    return Variant(std::in_place_type<Ekf21Smoother<double>>, config.ekf, config.smooth_options);
  return Variant(std::in_place_type<Ekf21<double>>, config.ekf);
}

}  // namespace

FilterKind parseFilterKind(std::string_view name) {
  if (name == "ekf21") return FilterKind::Ekf21;
  if (name == "madgwick") return FilterKind::Madgwick;
  if (name == "mahony") return FilterKind::Mahony;
  std::string msg = "unknown filter '";
  msg.append(name).append("' (expected ekf21, madgwick or mahony)");
  throw UsageError(msg);
}

std::string_view filterName(FilterKind kind) noexcept {
  switch (kind) {
    case FilterKind::Ekf21:
      return "ekf21";
    case FilterKind::Madgwick:
      return "madgwick";
    case FilterKind::Mahony:
      return "mahony";
  }
  return "?";
}

AnyFilter::AnyFilter(const FilterConfig& config)
    : filter_(makeFilter(config)), kind_(config.kind), frame_(config.ekf.frame) {}

std::uint32_t AnyFilter::update(const Vec3d& gyr, const Vec3d& acc, const Vec3d& mag, double dt) {
  return std::visit(
      [&](auto& f) -> std::uint32_t {
        if constexpr (kIsEkf<decltype(f)> || kIs<Ekf21Smoother<double>, decltype(f)>) {
          return f.update(gyr, acc, mag, dt);
        } else {
          f.update(gyr, acc, mag, dt);
          last_gyr_ = gyr;
          return 0;
        }
      },
      filter_);
}

std::uint32_t AnyFilter::update(const Vec3d& gyr, const Vec3d& acc, double dt) {
  return std::visit(
      [&](auto& f) -> std::uint32_t {
        if constexpr (kIsEkf<decltype(f)> || kIs<Ekf21Smoother<double>, decltype(f)>) {
          return f.update(gyr, acc, dt);
        } else {
          f.update(gyr, acc, dt);
          last_gyr_ = gyr;
          return 0;
        }
      },
      filter_);
}

std::uint32_t AnyFilter::updateRow(const Vec3d& gyr, const Vec3d& acc, const Vec3d* mag, double dt) {
  return std::visit(
      [&](auto& f) -> std::uint32_t {
        if constexpr (kIsEkf<decltype(f)> || kIs<Ekf21Smoother<double>, decltype(f)>) {
          return mag != nullptr ? f.update(gyr, acc, *mag, dt) : f.update(gyr, acc, dt);
        } else {
          const bool finite = gyr.allFinite() && acc.allFinite();
          const bool use_mag = mag != nullptr && mag->allFinite();
          std::uint32_t flags = use_mag ? 0u : std::uint32_t(kFlagNoMag);
          if (!finite) return flags | kFlagRejected;
          if (use_mag) {
            f.update(gyr, acc, *mag, dt);
          } else {
            f.update(gyr, acc, dt);
          }
          last_gyr_ = gyr;
          return flags;
        }
      },
      filter_);
}

std::uint32_t AnyFilter::skipFlags(bool has_mag) const {
  std::uint32_t f = kFlagRejected | (has_mag ? 0u : std::uint32_t(kFlagNoMag));
  if (initialising()) f |= kFlagInitialising;
  return f;
}

void AnyFilter::setInitialOrientation(const Quatd& q, double sigma_rad) {
  std::visit(
      [&](auto& f) {
        if constexpr (kIsEkf<decltype(f)>) {
          f.setInitialOrientation(q, sigma_rad);
        } else if constexpr (kIs<Ekf21Smoother<double>, decltype(f)>) {
          f.filter().setInitialOrientation(q, sigma_rad);
        } else {
          f.setQuaternion(frame_ == Frame::NED ? nedToEnu(q) : q);
        }
      },
      filter_);
}

Quatd AnyFilter::quaternion() const {
  return std::visit(
      [&](const auto& f) -> Quatd {
        if constexpr (kIsEkf<decltype(f)>) {
          return f.quaternion();
        } else if constexpr (kIs<Ekf21Smoother<double>, decltype(f)>) {
          return f.filter().quaternion();
        } else {
          return frame_ == Frame::NED ? enuToNed(f.quaternion()) : f.quaternion();
        }
      },
      filter_);
}

Vec3d AnyFilter::eulerRad() const {
  const Ekf21<double>* ekf = ekf21();
  if (ekf != nullptr) return ekf->eulerRad();
  if (const auto* p = paper21()) return p->eulerRad();
  return quatToEuler(canonical(quaternion()));
}

namespace {

template <typename Filter>
FilterEstimates ekfEstimates(const Filter& f) {
  const Vec3d nan3 = Vec3d::Constant(std::numeric_limits<double>::quiet_NaN());
  const bool no_mag = (f.flags() & kFlagNoMag) != 0;
  return {f.rate(),    f.linAcc(),  no_mag ? nan3 : f.field(),
          f.gyrBias(), f.accBias(), no_mag ? nan3 : f.magBias()};
}

}  // namespace

FilterEstimates AnyFilter::estimates() const {
  if (const Ekf21<double>* ekf = ekf21()) return ekfEstimates(*ekf);
  if (const auto* p = paper21()) return ekfEstimates(*p);
  const Vec3d nan3 = Vec3d::Constant(std::numeric_limits<double>::quiet_NaN());
  if (const auto* m = mahony()) return {last_gyr_ - m->gyrBias(), nan3, nan3, m->gyrBias(), nan3, nan3};
  return {nan3, nan3, nan3, nan3, nan3, nan3};
}

bool AnyFilter::initialising() const {
  if (const Ekf21<double>* ekf = ekf21()) return !ekf->getState().init_done;
  if (const auto* p = paper21()) return !p->getState().init_done;
  return false;
}

Ekf21<double>* AnyFilter::ekf21() noexcept {
  if (auto* s = std::get_if<Ekf21Smoother<double>>(&filter_)) return &s->filter();
  return std::get_if<Ekf21<double>>(&filter_);
}

const Ekf21<double>* AnyFilter::ekf21() const noexcept {
  if (const auto* s = std::get_if<Ekf21Smoother<double>>(&filter_)) return &s->filter();
  return std::get_if<Ekf21<double>>(&filter_);
}

}  // namespace orient
