// orient — BROAD error metrics and per-group aggregation (see metrics.hpp).
#include "orient/metrics.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "orient/errors.hpp"

namespace orient {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

ErrorAngles anglesOf(const Quat<double>& e) {
  const double w = std::abs(e.w());
  const double z = std::abs(e.z());
  ErrorAngles a;
  a.total = 2.0 * std::acos(std::min(1.0, w));
  a.heading = 2.0 * std::atan2(z, w);
  a.inclination = 2.0 * std::acos(std::min(1.0, std::sqrt(w * w + z * z)));
  return a;
}

void push(ErrorSeries& s, const ErrorAngles& a) {
  s.total_deg.push_back(rad2deg(a.total));
  s.heading_deg.push_back(rad2deg(a.heading));
  s.inclination_deg.push_back(rad2deg(a.inclination));
}

template <typename UseFn>
Rmse rmseImpl(const ErrorSeries& s, UseFn use) {
  if (s.heading_deg.size() != s.total_deg.size() || s.inclination_deg.size() != s.total_deg.size()) {
    throw std::invalid_argument("orient::rmse: the three error series differ in length");
  }
  double st = 0.0, sh = 0.0, si = 0.0;
  std::size_t n = 0;
  for (std::size_t k = 0; k < s.size(); ++k) {
    if (!use(k)) continue;
    const double t = s.total_deg[k], h = s.heading_deg[k], i = s.inclination_deg[k];
    if (std::isnan(t) || std::isnan(h) || std::isnan(i)) continue;
    st += t * t;
    sh += h * h;
    si += i * i;
    ++n;
  }
  Rmse r;
  r.n = n;
  if (n == 0) {
    r.total_deg = r.heading_deg = r.inclination_deg = kNaN;
  } else {
    const double dn = static_cast<double>(n);
    r.total_deg = std::sqrt(st / dn);
    r.heading_deg = std::sqrt(sh / dn);
    r.inclination_deg = std::sqrt(si / dn);
  }
  return r;
}

}  // namespace

Quat<double> errorQuat(const Quat<double>& q_est, const Quat<double>& q_ref) {
  return (q_est * q_ref.conjugate()).normalized();
}

ErrorAngles errorAngles(const Quat<double>& q_est, const Quat<double>& q_ref) {
  if (!q_est.coeffs().allFinite() || !q_ref.coeffs().allFinite()) return {kNaN, kNaN, kNaN};
  return anglesOf(errorQuat(q_est, q_ref));
}

double totalError(const Quat<double>& q_est, const Quat<double>& q_ref) {
  return errorAngles(q_est, q_ref).total;
}
double headingError(const Quat<double>& q_est, const Quat<double>& q_ref) {
  return errorAngles(q_est, q_ref).heading;
}
double inclinationError(const Quat<double>& q_est, const Quat<double>& q_ref) {
  return errorAngles(q_est, q_ref).inclination;
}

ErrorSeries computeErrors(std::span<const Quat<double>> q_est, std::span<const Quat<double>> q_ref) {
  if (q_est.size() != q_ref.size()) {
    throw std::invalid_argument("orient::computeErrors: estimate has " + std::to_string(q_est.size()) +
                                " samples but reference has " + std::to_string(q_ref.size()));
  }
  ErrorSeries s;
  s.total_deg.reserve(q_est.size());
  s.heading_deg.reserve(q_est.size());
  s.inclination_deg.reserve(q_est.size());
  for (std::size_t k = 0; k < q_est.size(); ++k) push(s, errorAngles(q_est[k], q_ref[k]));
  return s;
}

ErrorSeries computeErrors(const Eigen::Ref<const Eigen::MatrixXd>& q_est_wxyz,
                          const Eigen::Ref<const Eigen::MatrixXd>& q_ref_wxyz) {
  if (q_est_wxyz.cols() != 4 || q_ref_wxyz.cols() != 4) {
    throw std::invalid_argument("orient::computeErrors: quaternion matrices must have 4 columns [w x y z]");
  }
  if (q_est_wxyz.rows() != q_ref_wxyz.rows()) {
    throw std::invalid_argument("orient::computeErrors: estimate has " + std::to_string(q_est_wxyz.rows()) +
                                " rows but reference has " + std::to_string(q_ref_wxyz.rows()));
  }
  ErrorSeries s;
  const auto n = static_cast<std::size_t>(q_est_wxyz.rows());
  s.total_deg.reserve(n);
  s.heading_deg.reserve(n);
  s.inclination_deg.reserve(n);
  for (Eigen::Index k = 0; k < q_est_wxyz.rows(); ++k) {
    const Quat<double> q(q_est_wxyz(k, 0), q_est_wxyz(k, 1), q_est_wxyz(k, 2), q_est_wxyz(k, 3));
    const Quat<double> r(q_ref_wxyz(k, 0), q_ref_wxyz(k, 1), q_ref_wxyz(k, 2), q_ref_wxyz(k, 3));
    push(s, errorAngles(q, r));
  }
  return s;
}

Rmse rmse(const ErrorSeries& series, const std::vector<bool>& mask) {
  if (mask.size() != series.size()) {
    throw std::invalid_argument("orient::rmse: mask has " + std::to_string(mask.size()) +
                                " entries but the series has " + std::to_string(series.size()));
  }
  return rmseImpl(series, [&](std::size_t k) { return static_cast<bool>(mask[k]); });
}

Rmse rmse(const ErrorSeries& series, std::span<const std::uint8_t> mask) {
  if (mask.size() != series.size()) {
    throw std::invalid_argument("orient::rmse: mask has " + std::to_string(mask.size()) +
                                " entries but the series has " + std::to_string(series.size()));
  }
  return rmseImpl(series, [&](std::size_t k) { return mask[k] != 0; });
}

Rmse rmse(const ErrorSeries& series) {
  return rmseImpl(series, [](std::size_t) { return true; });
}

BroadTrials loadBroadTrials(const std::filesystem::path& trials_json) {
  std::ifstream in(trials_json);
  if (!in) throw IoError(trials_json.string(), "cannot open the BROAD trials list");
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    throw DataError(trials_json.string(), std::string("not valid JSON: ") + e.what());
  }
  BroadTrials out;
  try {
    if (!j.is_object() || !j.contains("groups") || !j.at("groups").is_array() || !j.contains("trials") ||
        !j.at("trials").is_object()) {
      throw std::runtime_error("expected an object with a \"groups\" array and a \"trials\" object");
    }
    for (const auto& g : j.at("groups")) out.groups.push_back(g.at("name").get<std::string>());
    for (const auto& [name, trial] : j.at("trials").items()) {
      auto& groups = out.trials[name];
      for (const auto& g : trial.at("groups")) groups.push_back(g.get<std::string>());
    }
  } catch (const std::exception& e) {
    throw DataError(trials_json.string(), std::string("not the BROAD trials.json layout: ") + e.what());
  }
  return out;
}

std::map<std::string, GroupMean> groupMeans(const BroadTrials& trials,
                                            const std::map<std::string, Rmse>& per_trial) {
  std::map<std::string, GroupMean> sums;
  for (const auto& [name, groups] : trials.trials) {
    const auto it = per_trial.find(name);
    if (it == per_trial.end()) continue;
    const Rmse& r = it->second;
    if (r.n == 0 || !std::isfinite(r.total_deg) || !std::isfinite(r.heading_deg) ||
        !std::isfinite(r.inclination_deg)) {
      continue;
    }
    for (const auto& g : groups) {
      GroupMean& m = sums[g];
      m.total_deg += r.total_deg;
      m.heading_deg += r.heading_deg;
      m.inclination_deg += r.inclination_deg;
      ++m.count;
    }
  }
  for (auto& [g, m] : sums) {
    const double c = static_cast<double>(m.count);
    m.total_deg /= c;
    m.heading_deg /= c;
    m.inclination_deg /= c;
  }
  return sums;
}

std::map<std::string, GroupMean> groupMeans(const std::filesystem::path& trials_json,
                                            const std::map<std::string, Rmse>& per_trial) {
  return groupMeans(loadBroadTrials(trials_json), per_trial);
}

}  // namespace orient
