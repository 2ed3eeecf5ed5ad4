// orient — magnetometer / accelerometer calibration (see include/orient/calibration.hpp).
#include "orient/calibration.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <Eigen/SVD>
#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <utility>

namespace orient {

namespace {

using Json = nlohmann::ordered_json;

// ---- small numeric helpers ------------------------------------------------------------------------

/// Text of a number with `digits` decimals, for messages.
std::string num(double v, int digits = 1) {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(digits);
  os << v;
  return os.str();
}

/// Square root of a symmetric positive-definite matrix (V √Λ Vᵀ).
Mat3d symSqrt(const Mat3d& e) {
  Eigen::SelfAdjointEigenSolver<Mat3d> es(e);
  return es.eigenvectors() * es.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal() *
         es.eigenvectors().transpose();
}

/// Symmetric factor P of the polar decomposition M = Q P (|M x| = |P x| for every x).
Mat3d symmetricPolar(const Mat3d& m) {
  Eigen::JacobiSVD<Mat3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Mat3d p = svd.matrixV() * svd.singularValues().asDiagonal() * svd.matrixV().transpose();
  return 0.5 * (p + p.transpose());
}

/// Median of a copy of `v` (v non-empty).
double median(std::vector<double> v) {
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  double m = *mid;
  if (v.size() % 2 == 0) m = 0.5 * (m + *std::max_element(v.begin(), mid));
  return m;
}

/// Robust standard deviation 1.4826·MAD of the values.
double madSigma(const std::vector<double>& v) {
  const double med = median(v);
  std::vector<double> dev(v.size());
  std::transform(v.begin(), v.end(), dev.begin(), [med](double x) { return std::abs(x - med); });
  return 1.4826 * median(std::move(dev));
}

/// λmin/λmax of the covariance of the points (0 for fewer than 2 points or no spread).
double covEigenRatio(const std::vector<Vec3d>& pts) {
  if (pts.size() < 2) return 0.0;
  Vec3d mean = Vec3d::Zero();
  for (const Vec3d& p : pts) mean += p;
  mean /= static_cast<double>(pts.size());
  Mat3d cov = Mat3d::Zero();
  for (const Vec3d& p : pts) cov += (p - mean) * (p - mean).transpose();
  const Vec3d ev = Eigen::SelfAdjointEigenSolver<Mat3d>(cov, Eigen::EigenvaluesOnly).eigenvalues();
  return ev(2) > 0.0 ? std::max(0.0, ev(0)) / ev(2) : 0.0;
}

// Equal-area partition of the unit sphere: 4 bands of equal height in z (Archimedes: equal height
// = equal area), each cut into 6 sectors of longitude, so every cell has area 4π/24.
constexpr int kBands = 4;
constexpr int kSectors = 6;
constexpr int kCells = kBands * kSectors;

/// Cell of unit vector u in the partition of the sphere into `bands` equal-height bands of `sectors`
/// longitude sectors each (all cells of equal area).
int sphereCell(const Vec3d& u, int bands = kBands, int sectors = kSectors) {
  const int band = std::clamp(static_cast<int>(std::floor((u.z() + 1.0) * 0.5 * bands)), 0, bands - 1);
  const double lon = std::atan2(u.y(), u.x()) + std::numbers::pi;  // [0, 2π]
  const int sector =
      std::clamp(static_cast<int>(std::floor(lon / (2.0 * std::numbers::pi) * sectors)), 0, sectors - 1);
  return band * sectors + sector;
}

struct Coverage {
  int cells_hit = 0;
  double spread = 0.0;  ///< λmin/λmax of the direction covariance
  [[nodiscard]] double fraction() const { return static_cast<double>(cells_hit) / kCells; }
};

/// Coverage of the directions of M (p − c) over the points.
Coverage directionCoverage(const std::vector<Vec3d>& pts, const Vec3d& c, const Mat3d& m) {
  std::array<bool, kCells> hit{};
  std::vector<Vec3d> dirs;
  dirs.reserve(pts.size());
  for (const Vec3d& p : pts) {
    const Vec3d v = m * (p - c);
    const double n = v.norm();
    if (!(n > 0.0)) continue;
    dirs.push_back(v / n);
    hit[static_cast<std::size_t>(sphereCell(dirs.back()))] = true;
  }
  Coverage cov;
  cov.cells_hit = static_cast<int>(std::count(hit.begin(), hit.end(), true));
  cov.spread = covEigenRatio(dirs);
  return cov;
}

// ---- linear fits ----------------------------------------------------------------------------------

/// Mean and RMS distance from it, used to normalise points before algebraic fits.
struct Normaliser {
  Vec3d mean = Vec3d::Zero();
  double scale = 1.0;
  explicit Normaliser(const std::vector<Vec3d>& pts) {
    for (const Vec3d& p : pts) mean += p;
    mean /= static_cast<double>(pts.size());
    double ss = 0.0;
    for (const Vec3d& p : pts) ss += (p - mean).squaredNorm();
    scale = std::sqrt(ss / static_cast<double>(pts.size()));
    if (!(scale > 0.0)) scale = 1.0;
  }
  [[nodiscard]] Vec3d operator()(const Vec3d& p) const { return (p - mean) / scale; }
};

struct SphereFit {
  bool ok = false;
  Vec3d centre = Vec3d::Zero();
  double radius = 0.0;
};

/// Linear least-squares sphere |p|² = 2 c·p + d on normalised points.
SphereFit fitSphere(const std::vector<Vec3d>& pts) {
  SphereFit fit;
  if (pts.size() < 4) return fit;
  const Normaliser nz(pts);
  Eigen::Matrix4d ata = Eigen::Matrix4d::Zero();
  Eigen::Vector4d atb = Eigen::Vector4d::Zero();
  for (const Vec3d& p : pts) {
    const Vec3d q = nz(p);
    const Eigen::Vector4d row(2.0 * q.x(), 2.0 * q.y(), 2.0 * q.z(), 1.0);
    ata += row * row.transpose();
    atb += row * q.squaredNorm();
  }
  const Eigen::ColPivHouseholderQR<Eigen::Matrix4d> qr(ata);
  if (qr.rank() < 4) return fit;
  const Eigen::Vector4d x = qr.solve(atb);
  const Vec3d cq = x.head<3>();
  const double r2 = x(3) + cq.squaredNorm();
  if (!(r2 > 0.0) || !x.allFinite()) return fit;
  fit.ok = true;
  fit.centre = nz.mean + nz.scale * cq;
  fit.radius = nz.scale * std::sqrt(r2);
  return fit;
}

struct EllipsoidFit {
  bool ok = false;
  Vec3d centre = Vec3d::Zero();
  Mat3d m_unit = Mat3d::Identity();  ///< symmetric PD, maps the ellipsoid onto the unit sphere
  double axis_ratio = 1.0;           ///< largest / smallest semi-axis
};

/// General quadric qᵀAq + 2bᵀq + c = 0 (10 parameters, unit-norm total least squares on
/// normalised points: eigenvector of the smallest eigenvalue of DᵀD), converted to centre and
/// shape when it is an ellipsoid.
EllipsoidFit fitEllipsoid(const std::vector<Vec3d>& pts) {
  EllipsoidFit fit;
  if (pts.size() < 10) return fit;
  using Vec10 = Eigen::Matrix<double, 10, 1>;
  using Mat10 = Eigen::Matrix<double, 10, 10>;
  const Normaliser nz(pts);
  Mat10 dtd = Mat10::Zero();
  for (const Vec3d& p : pts) {
    const Vec3d q = nz(p);
    Vec10 row;
    row << q.x() * q.x(), q.y() * q.y(), q.z() * q.z(), 2.0 * q.x() * q.y(), 2.0 * q.x() * q.z(),
        2.0 * q.y() * q.z(), 2.0 * q.x(), 2.0 * q.y(), 2.0 * q.z(), 1.0;
    dtd.selfadjointView<Eigen::Lower>().rankUpdate(row);
  }
  dtd = dtd.selfadjointView<Eigen::Lower>();
  const Eigen::SelfAdjointEigenSolver<Mat10> es(dtd);
  if (es.info() != Eigen::Success) return fit;
  Vec10 v = es.eigenvectors().col(0);
  Mat3d a;
  a << v(0), v(3), v(4), v(3), v(1), v(5), v(4), v(5), v(2);
  Vec3d ev = Eigen::SelfAdjointEigenSolver<Mat3d>(a, Eigen::EigenvaluesOnly).eigenvalues();
  if (ev(2) < 0.0) {  // the sign of v is arbitrary
    v = -v;
    a = -a;
    ev = -ev.reverse().eval();
  }
  if (!(ev(0) > 1e-12 * ev(2))) return fit;  // not an ellipsoid (hyperboloid, cylinder, ...)
  const Vec3d b = v.segment<3>(6);
  const Vec3d q0 = -a.ldlt().solve(b);
  const double k = q0.dot(a * q0) - v(9);  // (q − q0)ᵀ A (q − q0) = k
  if (!(k > 0.0)) return fit;
  const Mat3d e_raw = a / (k * nz.scale * nz.scale);
  const Vec3d er = Eigen::SelfAdjointEigenSolver<Mat3d>(e_raw, Eigen::EigenvaluesOnly).eigenvalues();
  fit.centre = nz.mean + nz.scale * q0;
  fit.m_unit = symSqrt(e_raw);
  fit.axis_ratio = std::sqrt(er(2) / er(0));
  fit.ok = fit.centre.allFinite() && fit.m_unit.allFinite();
  return fit;
}

// ---- nonlinear norm fit ---------------------------------------------------------------------------

struct NormFit {
  Vec3d offset = Vec3d::Zero();
  Mat3d matrix = Mat3d::Identity();
  int iterations = 0;
};

/// The least-squares problem of refineNormFit(): residuals r_j = |M (p_j − o)| − radius over the
/// parameters x = [o, M] (full model: all nine entries of M, row-major; diagonal model: diag(M)).
class NormFitProblem {
 public:
  using VecX = Eigen::VectorXd;
  using MatX = Eigen::MatrixXd;

  NormFitProblem(const std::vector<Vec3d>& pts, double radius, bool full_model)
      : pts_(pts), radius_(radius), full_(full_model), np_(full_model ? 12 : 6) {}

  [[nodiscard]] int parameters() const { return np_; }

  void unpack(const VecX& x, Vec3d& o, Mat3d& m) const {
    o = x.head<3>();
    if (full_) {
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) m(r, c) = x(3 + 3 * r + c);
    } else {
      m = x.segment<3>(3).asDiagonal();
    }
  }

  [[nodiscard]] VecX pack(const Vec3d& o, const Mat3d& m) const {
    VecX x(np_);
    x.head<3>() = o;
    if (full_) {
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) x(3 + 3 * r + c) = m(r, c);
    } else {
      x.segment<3>(3) = m.diagonal();
    }
    return x;
  }

  /// Sum of squared residuals.
  [[nodiscard]] double cost(const Vec3d& o, const Mat3d& m) const {
    double s = 0.0;
    for (const Vec3d& p : pts_) {
      const double r = (m * (p - o)).norm() - radius_;
      s += r * r;
    }
    return s;
  }

  /// The gauge of M: its symmetric polar factor (full model) or |diag(M)|.
  [[nodiscard]] Mat3d gauge(const Mat3d& m) const {
    return full_ ? symmetricPolar(m) : Mat3d(m.diagonal().cwiseAbs().asDiagonal());
  }

  /// JᵀJ (full, symmetric) and Jᵀr at (o, m); `row` is scratch of parameters() entries.
  void normalEquations(const Vec3d& o, const Mat3d& m, MatX& jtj, VecX& jtr, VecX& row) const {
    jtj.setZero();
    jtr.setZero();
    for (const Vec3d& p : pts_) {
      const Vec3d v = p - o;
      const Vec3d y = m * v;
      const double n = y.norm();
      if (!(n > 0.0)) continue;
      const Vec3d u = y / n;
      row.head<3>() = -(m.transpose() * u);
      if (full_) {
        for (int r = 0; r < 3; ++r) row.segment<3>(3 + 3 * r) = u(r) * v;
      } else {
        row.segment<3>(3) = u.cwiseProduct(v);
      }
      jtj.selfadjointView<Eigen::Lower>().rankUpdate(row);
      jtr += row * (n - radius_);
    }
    jtj = jtj.selfadjointView<Eigen::Lower>();
  }

 private:
  const std::vector<Vec3d>& pts_;
  double radius_;
  bool full_;
  int np_;
};

/// One Levenberg–Marquardt iteration of refineNormFit(): raise the damping until a step does not
/// increase the cost, then take it (out, f, lambda updated). False when no damping up to the maximum
/// gives such a step; `step_rel` gets the step's size relative to the parameters.
bool levenbergMarquardtStep(const NormFitProblem& prob, const NormFitProblem::MatX& jtj,
                            const NormFitProblem::VecX& jtr, NormFit& out, double& f, double& lambda,
                            double& step_rel) {
  constexpr double kLambdaMin = 1e-9;
  constexpr double kLambdaMax = 1e12;
  const NormFitProblem::VecX x = prob.pack(out.offset, out.matrix);
  const double dmax = jtj.diagonal().maxCoeff();
  while (lambda <= kLambdaMax) {
    NormFitProblem::MatX a = jtj;
    a.diagonal() += lambda * (jtj.diagonal().array() + 1e-12 * dmax).matrix();
    const NormFitProblem::VecX dx = a.ldlt().solve(-jtr);
    Vec3d o_new;
    Mat3d m_new;
    prob.unpack(x + dx, o_new, m_new);
    const double f_new = prob.cost(o_new, m_new);
    if (dx.allFinite() && f_new <= f) {
      out.offset = o_new;
      out.matrix = prob.gauge(m_new);
      step_rel = dx.norm() / std::max(1.0, x.norm());
      lambda = std::max(kLambdaMin, lambda * 0.1);
      f = f_new;
      return true;
    }
    lambda *= 10.0;
  }
  return false;
}

/// Levenberg–Marquardt on r_j = |M (p_j − o)| − radius. Full model: 12 parameters (o and a general
/// M); three of them (a rotation M → QM) leave every residual unchanged, so the damping keeps them
/// still and M is re-gauged to its symmetric polar factor after each step. Diagonal model: o and
/// diag(M), 6 parameters.
NormFit refineNormFit(const std::vector<Vec3d>& pts, const Vec3d& o0, const Mat3d& m0, double radius,
                      bool full_model, int max_iterations) {
  const NormFitProblem prob(pts, radius, full_model);
  const int np = prob.parameters();
  NormFit out;
  out.offset = o0;
  out.matrix = prob.gauge(m0);
  double f = prob.cost(out.offset, out.matrix);
  double lambda = 1e-3;
  NormFitProblem::MatX jtj(np, np);
  NormFitProblem::VecX jtr(np);
  NormFitProblem::VecX row(np);
  for (int it = 0; it < max_iterations; ++it) {
    out.iterations = it + 1;
    prob.normalEquations(out.offset, out.matrix, jtj, jtr, row);
    const double f_old = f;
    double step_rel = 0.0;
    if (!levenbergMarquardtStep(prob, jtj, jtr, out, f, lambda, step_rel)) break;
    const double decrease = f_old - f;
    if (decrease <= 1e-15 * std::max(f, 1e-300) || step_rel < 1e-12) break;
  }
  return out;
}

// ---- JSON helpers ---------------------------------------------------------------------------------

[[noreturn]] void fileError(const std::string& source, const std::string& problem) {
  throw CalibrationError("calibration file '" + source + "': " + problem);
}

double readFinite(const Json& j, const std::string& what, const std::string& source) {
  if (!j.is_number()) fileError(source, what + " is " + j.dump() + ", expected a finite number");
  const double v = j.get<double>();
  if (!std::isfinite(v)) fileError(source, what + " is not a finite number");
  return v;
}

Vec3d readVec3(const Json& sec, const std::string& sec_name, const char* key, const std::string& source) {
  const std::string what = sec_name + "." + key;
  if (!sec.contains(key)) fileError(source, "missing " + what);
  const Json& j = sec[key];
  if (!j.is_array() || j.size() != 3) fileError(source, what + " must be an array of 3 numbers");
  Vec3d v;
  for (int i = 0; i < 3; ++i) {
    v(i) = readFinite(j[static_cast<std::size_t>(i)], what + "[" + std::to_string(i) + "]", source);
  }
  return v;
}

Mat3d readMat3(const Json& sec, const std::string& sec_name, const std::string& source) {
  const std::string what = sec_name + ".matrix";
  if (!sec.contains("matrix")) fileError(source, "missing " + what);
  const Json& j = sec["matrix"];
  const auto bad_shape = [&] {
    fileError(source, what + " must be a 3x3 array of arrays (3 rows of 3 numbers)");
  };
  if (!j.is_array() || j.size() != 3) bad_shape();
  Mat3d m;
  for (std::size_t r = 0; r < 3; ++r) {
    if (!j[r].is_array() || j[r].size() != 3) bad_shape();
    for (std::size_t c = 0; c < 3; ++c) {
      m(static_cast<int>(r), static_cast<int>(c)) =
          readFinite(j[r][c], what + "[" + std::to_string(r) + "][" + std::to_string(c) + "]", source);
    }
  }
  return m;
}

double readOptionalFinite(const Json& sec, const std::string& sec_name, const char* key,
                          const std::string& source) {
  if (!sec.contains(key)) return 0.0;
  return readFinite(sec[key], sec_name + "." + key, source);
}

std::size_t readOptionalCount(const Json& sec, const std::string& sec_name, const char* key,
                              const std::string& source) {
  if (!sec.contains(key)) return 0;
  const Json& j = sec[key];
  if (!j.is_number_integer() || j.get<long long>() < 0) {
    fileError(source, sec_name + "." + key + " is " + j.dump() + ", expected a non-negative integer");
  }
  return j.get<std::size_t>();
}

Json vecJson(const Vec3d& v) { return Json::array({v(0), v(1), v(2)}); }

Json matJson(const Mat3d& m) {
  Json rows = Json::array();
  for (int r = 0; r < 3; ++r) rows.push_back(Json::array({m(r, 0), m(r, 1), m(r, 2)}));
  return rows;
}

/// Checks shared by save and load: finite numbers, mag matrix symmetric PD, acc matrix PD.
void validate(const Calibration& cal, const std::string& source) {
  const auto finite = [&](double v, const char* what) {
    if (!std::isfinite(v)) fileError(source, std::string(what) + " is not a finite number");
  };
  if (!cal.mag.offset_uT.allFinite()) fileError(source, "mag.offset_uT is not finite");
  if (!cal.mag.matrix.allFinite()) fileError(source, "mag.matrix is not finite");
  if (!cal.acc.offset_ms2.allFinite()) fileError(source, "acc.offset_ms2 is not finite");
  if (!cal.acc.matrix.allFinite()) fileError(source, "acc.matrix is not finite");
  finite(cal.mag.field_norm_uT, "mag.field_norm_uT");
  finite(cal.mag.residual_rms_uT, "mag.residual_rms_uT");
  finite(cal.mag.coverage, "mag.coverage");
  if (cal.mag.dip_deg) finite(*cal.mag.dip_deg, "mag.dip_deg");
  finite(cal.acc.residual_rms_ms2, "acc.residual_rms_ms2");

  const Mat3d& mm = cal.mag.matrix;
  const double asym = (mm - mm.transpose()).cwiseAbs().maxCoeff();
  if (asym > 1e-6 * std::max(1.0, mm.cwiseAbs().maxCoeff())) {
    fileError(source, "mag.matrix is not symmetric (largest |M - M^T| entry " + num(asym, 6) + ")");
  }
  const auto check_pd = [&](const Mat3d& m, const char* what) {
    const Mat3d sym = 0.5 * (m + m.transpose());
    const double lmin = Eigen::SelfAdjointEigenSolver<Mat3d>(sym, Eigen::EigenvaluesOnly).eigenvalues()(0);
    if (!(lmin > 0.0)) {
      fileError(source, std::string(what) +
                            " is not positive definite (smallest eigenvalue of its symmetric part " +
                            num(lmin, 6) + ")");
    }
  };
  check_pd(mm, "mag.matrix");
  check_pd(cal.acc.matrix, "acc.matrix");
}

}  // namespace

// ---- JSON -----------------------------------------------------------------------------------------

std::string calibrationToJson(const Calibration& cal) {
  Json j;
  j["format"] = "orient-calibration";
  j["version"] = 1;
  Json mag;
  mag["offset_uT"] = vecJson(cal.mag.offset_uT);
  mag["matrix"] = matJson(cal.mag.matrix);
  mag["field_norm_uT"] = cal.mag.field_norm_uT;
  mag["residual_rms_uT"] = cal.mag.residual_rms_uT;
  mag["coverage"] = cal.mag.coverage;
  mag["dip_deg"] = cal.mag.dip_deg ? Json(*cal.mag.dip_deg) : Json(nullptr);
  mag["n_used"] = cal.mag.n_used;
  mag["n_rejected"] = cal.mag.n_rejected;
  j["mag"] = std::move(mag);
  Json acc;
  acc["offset_ms2"] = vecJson(cal.acc.offset_ms2);
  acc["matrix"] = matJson(cal.acc.matrix);
  acc["residual_rms_ms2"] = cal.acc.residual_rms_ms2;
  acc["n_poses"] = cal.acc.n_poses;
  j["acc"] = std::move(acc);
  return j.dump(2) + "\n";
}

Calibration calibrationFromJson(const std::string& text, const std::string& source) {
  Json j;
  try {
    j = Json::parse(text);
  } catch (const Json::exception& e) {  // syntax errors, NaN/Infinity tokens, number overflow
    fileError(source, std::string("not valid JSON (") + e.what() + ")");
  }
  if (!j.is_object()) fileError(source, "top level must be a JSON object");
  if (!j.contains("format") || j["format"] != "orient-calibration") {
    fileError(source, "\"format\" must be \"orient-calibration\"");
  }
  if (!j.contains("version") || !j["version"].is_number_integer()) {
    fileError(source, "\"version\" missing or not an integer");
  }
  if (j["version"].get<long long>() != 1) {
    fileError(source, "unsupported version " + j["version"].dump() + " (this build reads version 1)");
  }
  for (const char* sec : {"mag", "acc"}) {
    if (!j.contains(sec) || !j[sec].is_object())
      fileError(source, std::string("missing object \"") + sec + "\"");
  }
  Calibration cal;
  const Json& mag = j["mag"];
  cal.mag.offset_uT = readVec3(mag, "mag", "offset_uT", source);
  cal.mag.matrix = readMat3(mag, "mag", source);
  cal.mag.field_norm_uT = readOptionalFinite(mag, "mag", "field_norm_uT", source);
  cal.mag.residual_rms_uT = readOptionalFinite(mag, "mag", "residual_rms_uT", source);
  cal.mag.coverage = readOptionalFinite(mag, "mag", "coverage", source);
  if (mag.contains("dip_deg") && !mag["dip_deg"].is_null()) {
    cal.mag.dip_deg = readFinite(mag["dip_deg"], "mag.dip_deg", source);
  }
  cal.mag.n_used = readOptionalCount(mag, "mag", "n_used", source);
  cal.mag.n_rejected = readOptionalCount(mag, "mag", "n_rejected", source);
  const Json& acc = j["acc"];
  cal.acc.offset_ms2 = readVec3(acc, "acc", "offset_ms2", source);
  cal.acc.matrix = readMat3(acc, "acc", source);
  cal.acc.residual_rms_ms2 = readOptionalFinite(acc, "acc", "residual_rms_ms2", source);
  cal.acc.n_poses = readOptionalCount(acc, "acc", "n_poses", source);
  validate(cal, source);
  return cal;
}

void saveCalibration(const Calibration& cal, const std::string& path) {
  validate(cal, path);
  const std::string text = calibrationToJson(cal);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) fileError(path, "cannot open for writing");
  out << text;
  out.close();
  if (!out) fileError(path, "write failed");
}

Calibration loadCalibration(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fileError(path, "cannot open for reading");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) fileError(path, "read failed");
  return calibrationFromJson(ss.str(), path);
}

// ---- magnetometer ---------------------------------------------------------------------------------

namespace {

/// The magnetometer samples a fit works on, with the index of each in the input (to pair it with
/// its accelerometer sample).
struct MagPoints {
  std::vector<Vec3d> pts;
  std::vector<std::size_t> src;  ///< index into the input of each point
  std::size_t n_nonfinite = 0;   ///< non-finite samples skipped (counted as rejected)
};

/// Even subsampling to at most opt.max_samples; non-finite samples are skipped.
MagPoints subsampleFinite(const std::vector<Vec3d>& mag_uT, const MagCalibrationOptions& opt) {
  const std::size_t n_in = mag_uT.size();
  const std::size_t n_sel = std::min(n_in, std::max<std::size_t>(opt.max_samples, 1));
  MagPoints mp;
  mp.src.reserve(n_sel);
  mp.pts.reserve(n_sel);
  for (std::size_t k = 0; k < n_sel; ++k) {
    const std::size_t i =
        n_sel == n_in ? k : static_cast<std::size_t>((static_cast<unsigned long long>(k) * n_in) / n_sel);
    if (!mag_uT[i].allFinite()) {
      ++mp.n_nonfinite;
      continue;
    }
    mp.src.push_back(i);
    mp.pts.push_back(mag_uT[i]);
  }
  if (mp.pts.size() < opt.min_samples) {
    throw CalibrationError("calibrateMag: only " + std::to_string(mp.pts.size()) +
                           " usable magnetometer samples; at least " + std::to_string(opt.min_samples) +
                           " are needed — record longer while turning the sensor through many orientations");
  }
  return mp;
}

/// The error for a recording whose field directions cover too little of the sphere; `why` adds
/// which test failed.
[[noreturn]] void refuseCoverage(const MagCalibrationOptions& opt, double fraction, double spread,
                                 const std::string& why) {
  throw CalibrationError(
      "calibrateMag: the recording covers only " + num(100.0 * fraction, 0) + " % of orientations (" +
      std::to_string(static_cast<int>(std::lround(fraction * kCells))) + " of " + std::to_string(kCells) +
      " direction cells; direction spread " + num(spread, 3) + ", minimum " +
      num(opt.min_direction_spread, 3) + ")" + why + "; turn the sensor through more orientations");
}

/// Thins out directions (seen from `centre`) the recording dwells in: cells of a 288-cell
/// equal-area partition holding more than twice the mean count keep that many of their samples,
/// evenly spread over their occurrences, so that they dominate neither the fit nor the residual
/// scale.
void balanceDirections(MagPoints* mp, const Vec3d& centre) {
  constexpr int kFineBands = 12;
  constexpr int kFineSectors = 24;
  std::vector<Vec3d>& pts = mp->pts;
  std::vector<int> cell(pts.size());
  std::vector<std::size_t> count(kFineBands * kFineSectors, 0);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const Vec3d d = (pts[i] - centre).normalized();
    cell[i] = d.allFinite() ? sphereCell(d, kFineBands, kFineSectors) : 0;
    ++count[static_cast<std::size_t>(cell[i])];
  }
  const auto occupied = static_cast<std::size_t>(
      std::count_if(count.begin(), count.end(), [](std::size_t c) { return c > 0; }));
  const std::size_t cap = std::max<std::size_t>(2 * pts.size() / std::max<std::size_t>(occupied, 1), 1);
  std::vector<std::size_t> seen(count.size(), 0);
  std::size_t w = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const auto c = static_cast<std::size_t>(cell[i]);
    const std::size_t j = seen[c]++;
    if (count[c] > cap && ((j + 1) * cap) / count[c] == (j * cap) / count[c]) continue;
    pts[w] = pts[i];
    mp->src[w] = mp->src[i];
    ++w;
  }
  pts.resize(w);
  mp->src.resize(w);
}

/// Robust start: a sphere fit, refitted after balancing the directions when asked to.
SphereFit robustSphere(MagPoints* mp, const MagCalibrationOptions& opt) {
  SphereFit sphere = fitSphere(mp->pts);
  if (!sphere.ok) refuseCoverage(opt, 0.0, 0.0, ": the samples do not determine a sphere");
  if (!opt.balance_directions) return sphere;
  balanceDirections(mp, sphere.centre);
  sphere = fitSphere(mp->pts);
  if (!sphere.ok) refuseCoverage(opt, 0.0, 0.0, ": the samples do not determine a sphere");
  return sphere;
}

/// Flags of the residuals within ±thr.
std::vector<char> within(const std::vector<double>& r, double thr) {
  std::vector<char> keep(r.size());
  for (std::size_t i = 0; i < r.size(); ++i) keep[i] = std::abs(r[i]) <= thr;
  return keep;
}

/// The points whose flag is set.
std::vector<Vec3d> gather(const std::vector<Vec3d>& pts, const std::vector<char>& keep) {
  std::vector<Vec3d> out;
  out.reserve(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i)
    if (keep[i]) out.push_back(pts[i]);
  return out;
}

/// Degeneracy before any ellipsoid fit: too few samples agree with the sphere, or the samples lie
/// (nearly) in one plane and determine no ellipsoid.
void checkDetermined(const std::vector<Vec3d>& in_pts, std::size_t n_pts, const Vec3d& centre,
                     const MagCalibrationOptions& opt) {
  const double raw_spread = covEigenRatio(in_pts);
  if (in_pts.size() < opt.min_samples) {
    throw CalibrationError("calibrateMag: only " + std::to_string(in_pts.size()) + " of " +
                           std::to_string(n_pts) +
                           " samples agree with a sphere; the field is not homogeneous (magnetic "
                           "disturbance?) — record again away from iron and magnets");
  }
  if (raw_spread < opt.min_direction_spread) {
    const Coverage c = directionCoverage(in_pts, centre, Mat3d::Identity());
    refuseCoverage(opt, c.fraction(), raw_spread,
                   ": the field directions lie nearly in one plane, e.g. a rotation about a single axis");
  }
}

/// A magnetometer model: corrected = m · (raw − offset), of mean norm `field`.
struct MagModel {
  Vec3d offset = Vec3d::Zero();
  Mat3d m = Mat3d::Identity();
  double field = 0.0;
};

/// Ellipsoid fit of the inliers refined on the geometric residual, scaled so that M preserves the
/// mean field norm B = mean |m − c|. Refuses an ellipsoid that is not positive definite or too
/// elongated (`sphere_centre` only serves the coverage figure of the message).
MagModel fitModel(const std::vector<Vec3d>& in_pts, const Vec3d& sphere_centre,
                  const MagCalibrationOptions& opt) {
  const EllipsoidFit ell = fitEllipsoid(in_pts);
  if (!ell.ok) {
    const Coverage c = directionCoverage(in_pts, sphere_centre, Mat3d::Identity());
    refuseCoverage(opt, c.fraction(), c.spread, ": the ellipsoid fit is not positive definite");
  }
  if (ell.axis_ratio > opt.max_axis_ratio) {
    const Coverage c = directionCoverage(in_pts, ell.centre, ell.m_unit);
    refuseCoverage(opt, c.fraction(), c.spread,
                   ": the fitted ellipsoid is implausible (axis ratio " + num(ell.axis_ratio, 2) + " > " +
                       num(opt.max_axis_ratio, 2) + ")");
  }
  double r0 = 0.0;
  for (const Vec3d& p : in_pts) r0 += (p - ell.centre).norm();
  r0 /= static_cast<double>(in_pts.size());
  const NormFit nf = refineNormFit(in_pts, ell.centre, r0 * ell.m_unit, r0, true, 50);
  double b = 0.0;
  for (const Vec3d& p : in_pts) b += (p - nf.offset).norm();
  b /= static_cast<double>(in_pts.size());
  return MagModel{nf.offset, nf.matrix * (b / r0), b};
}

/// The model and the samples it was fitted to.
struct MagFit {
  MagModel model;
  std::vector<char> inlier;   ///< per point: used by the final fit
  std::vector<Vec3d> in_pts;  ///< the points used
  int iterations = 0;         ///< fits performed
};

/// Ellipsoid fit iterated with MAD-based outlier rejection, starting from the inliers of the
/// sphere; stops when the inlier set no longer changes or after opt.max_outlier_iterations fits.
MagFit fitRejectingOutliers(const std::vector<Vec3d>& pts, const SphereFit& sphere,
                            const MagCalibrationOptions& opt) {
  MagFit fit;
  std::vector<double> r_all(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) r_all[i] = (pts[i] - sphere.centre).norm() - sphere.radius;
  fit.inlier = within(r_all, opt.outlier_k * std::max(madSigma(r_all), opt.outlier_floor * sphere.radius));
  fit.in_pts = gather(pts, fit.inlier);
  checkDetermined(fit.in_pts, pts.size(), sphere.centre, opt);
  fit.model = MagModel{sphere.centre, Mat3d::Identity(), sphere.radius};
  for (int it = 0; it < std::max(1, opt.max_outlier_iterations); ++it) {
    fit.iterations = it + 1;
    fit.model = fitModel(fit.in_pts, sphere.centre, opt);
    const MagModel& md = fit.model;
    for (std::size_t i = 0; i < pts.size(); ++i) r_all[i] = (md.m * (pts[i] - md.offset)).norm() - md.field;
    std::vector<double> r_in;
    r_in.reserve(fit.in_pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i)
      if (fit.inlier[i]) r_in.push_back(r_all[i]);
    const std::vector<char> next =
        within(r_all, opt.outlier_k * std::max(madSigma(r_in), opt.outlier_floor * md.field));
    if (next == fit.inlier || it + 1 >= opt.max_outlier_iterations) break;
    if (static_cast<std::size_t>(std::count(next.begin(), next.end(), 1)) < opt.min_samples) {
      throw CalibrationError("calibrateMag: fewer than " + std::to_string(opt.min_samples) +
                             " samples remain after outlier rejection; the field is not homogeneous "
                             "(magnetic disturbance?) — record again away from iron and magnets");
    }
    fit.inlier = next;
    fit.in_pts = gather(pts, fit.inlier);
  }
  return fit;
}

/// Coverage of the corrected directions. A poorly determined ellipsoid can spread a small patch of
/// directions over much of the sphere, so the directions seen from the centre of a plain sphere fit
/// (4 parameters, far better determined) must show the coverage too: the smaller of both views.
/// For a recording that does cover the sphere, both agree (seen from any interior point, a closed
/// surface covers every direction).
Coverage correctedCoverage(const std::vector<Vec3d>& in_pts, const MagModel& model) {
  Coverage cov = directionCoverage(in_pts, model.offset, model.m);
  if (const SphereFit sph = fitSphere(in_pts); sph.ok) {
    const Coverage cs = directionCoverage(in_pts, sph.centre, Mat3d::Identity());
    cov.cells_hit = std::min(cov.cells_hit, cs.cells_hit);
    cov.spread = std::min(cov.spread, cs.spread);
  }
  return cov;
}

/// The calibration of a fit with its figures (residual RMS, coverage, samples used and rejected).
MagCalibration calibrationOf(const MagFit& fit, const MagPoints& mp, const Coverage& cov) {
  MagCalibration cal;
  cal.offset_uT = fit.model.offset;
  cal.matrix = 0.5 * (fit.model.m + fit.model.m.transpose());
  cal.field_norm_uT = fit.model.field;
  double ss = 0.0;
  for (const Vec3d& p : fit.in_pts) {
    const double r = (cal.matrix * (p - cal.offset_uT)).norm() - cal.field_norm_uT;
    ss += r * r;
  }
  cal.residual_rms_uT = std::sqrt(ss / static_cast<double>(fit.in_pts.size()));
  cal.coverage = cov.fraction();
  cal.n_used = fit.in_pts.size();
  cal.n_rejected = mp.pts.size() - fit.in_pts.size() + mp.n_nonfinite;
  return cal;
}

/// Dip: mean angle of the corrected field below the horizontal plane, "up" from the accelerometer,
/// over the inliers whose |acc| is within opt.dip_acc_tolerance of g. Sets res->n_dip_samples, and
/// res->calibration.dip_deg when there are at least opt.min_dip_samples of them.
void estimateDip(const MagPoints& mp, const std::vector<char>& inlier, const std::vector<Vec3d>& acc_ms2,
                 const MagCalibrationOptions& opt, MagCalibrationResult* res) {
  MagCalibration& cal = res->calibration;
  double sum = 0.0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < mp.pts.size(); ++i) {
    if (!inlier[i]) continue;
    const Vec3d& a = acc_ms2[mp.src[i]];
    const double an = a.norm();
    if (!std::isfinite(an) || std::abs(an - opt.gravity_ms2) > opt.dip_acc_tolerance * opt.gravity_ms2)
      continue;
    const Vec3d h = cal.apply(mp.pts[i]);
    const double s = std::clamp(h.dot(a) / (h.norm() * an), -1.0, 1.0);
    sum += -std::asin(s);
    ++n;
  }
  res->n_dip_samples = n;
  if (n >= std::max<std::size_t>(opt.min_dip_samples, 1)) cal.dip_deg = rad2deg(sum / static_cast<double>(n));
}

}  // namespace

MagCalibrationResult calibrateMag(const std::vector<Vec3d>& mag_uT, const std::vector<Vec3d>* acc_ms2,
                                  const MagCalibrationOptions& opt) {
  if (acc_ms2 != nullptr && acc_ms2->size() != mag_uT.size()) {
    throw CalibrationError("calibrateMag: " + std::to_string(acc_ms2->size()) +
                           " accelerometer samples for " + std::to_string(mag_uT.size()) +
                           " magnetometer samples; they must be paired");
  }
  MagCalibrationResult res;
  res.n_input = mag_uT.size();
  res.cells_total = kCells;
  MagPoints mp = subsampleFinite(mag_uT, opt);
  const SphereFit sphere = robustSphere(&mp, opt);
  res.n_considered = mp.pts.size() + mp.n_nonfinite;
  const MagFit fit = fitRejectingOutliers(mp.pts, sphere, opt);
  res.iterations = fit.iterations;
  const Coverage cov = correctedCoverage(fit.in_pts, fit.model);
  res.cells_hit = cov.cells_hit;
  res.direction_spread = cov.spread;
  if (cov.fraction() < opt.min_coverage || cov.spread < opt.min_direction_spread) {
    refuseCoverage(opt, cov.fraction(), cov.spread, "");
  }
  res.calibration = calibrationOf(fit, mp, cov);
  if (acc_ms2 != nullptr) estimateDip(mp, fit.inlier, *acc_ms2, opt, &res);
  return res;
}

// ---- accelerometer --------------------------------------------------------------------------------

AccCalibrationResult calibrateAcc(const std::vector<Vec3d>& acc_ms2, const std::vector<Vec3d>& gyr_rads,
                                  double rate_hz, const AccCalibrationOptions& opt) {
  if (acc_ms2.size() != gyr_rads.size()) {
    throw CalibrationError("calibrateAcc: " + std::to_string(acc_ms2.size()) + " accelerometer samples but " +
                           std::to_string(gyr_rads.size()) + " gyroscope samples; they must be paired");
  }
  if (!(rate_hz > 0.0) || !std::isfinite(rate_hz)) {
    throw CalibrationError("calibrateAcc: sampling rate must be positive, got " + num(rate_hz, 3) + " Hz");
  }
  AccCalibrationResult res;
  const double g = opt.gravity_ms2;

  // 1. Still intervals: runs of samples with |gyr| below the threshold, trimmed at both ends, long
  //    enough, and with a small accelerometer spread.
  const auto min_len = static_cast<std::size_t>(std::ceil(opt.min_still_duration_s * rate_hz));
  const auto trim = static_cast<std::size_t>(std::lround(std::max(0.0, opt.edge_trim_s) * rate_hz));
  const std::size_t n = acc_ms2.size();
  std::size_t n_intervals = 0;
  const auto still = [&](std::size_t k) {
    return gyr_rads[k].allFinite() && acc_ms2[k].allFinite() &&
           gyr_rads[k].norm() < opt.gyr_still_threshold_rads;
  };
  std::size_t i = 0;
  while (i < n) {
    if (!still(i)) {
      ++i;
      continue;
    }
    std::size_t e = i;
    while (e < n && still(e)) ++e;
    const std::size_t b = i + trim;
    const std::size_t end = e >= trim ? e - trim : 0;
    i = e;
    if (end <= b || end - b < std::max<std::size_t>(min_len, 1)) continue;
    ++n_intervals;
    Vec3d mean = Vec3d::Zero();
    for (std::size_t k = b; k < end; ++k) mean += acc_ms2[k];
    mean /= static_cast<double>(end - b);
    Vec3d var = Vec3d::Zero();
    for (std::size_t k = b; k < end; ++k) var += (acc_ms2[k] - mean).cwiseAbs2();
    const double sd = std::sqrt(var.maxCoeff() / static_cast<double>(end - b));
    if (sd > opt.acc_std_threshold_ms2 || !(mean.norm() > 0.0)) continue;
    res.poses.push_back(StillPose{b, end, mean, sd});
  }

  // 2. Distinct, well-spread directions.
  std::vector<Vec3d> distinct;
  const double cos_sep = std::cos(deg2rad(opt.min_pose_separation_deg));
  for (const StillPose& p : res.poses) {
    const Vec3d d = p.mean_acc_ms2.normalized();
    if (std::none_of(distinct.begin(), distinct.end(), [&](const Vec3d& q) { return q.dot(d) > cos_sep; })) {
      distinct.push_back(d);
    }
  }
  res.n_distinct = distinct.size();
  if (distinct.size() < std::max<std::size_t>(opt.min_poses, 1)) {
    throw CalibrationError(
        "calibrateAcc: found only " + std::to_string(distinct.size()) + " distinct still poses (" +
        std::to_string(res.poses.size()) + " still intervals of at least " +
        num(opt.min_still_duration_s, 1) + " s, " + std::to_string(n_intervals) +
        " before the accelerometer-spread check); at least " + std::to_string(opt.min_poses) +
        " are needed — hold the sensor still for " +
        num(opt.min_still_duration_s + 2.0 * opt.edge_trim_s, 1) +
        " s or more in each of at least that many different attitudes (e.g. each axis up and down)");
  }
  res.direction_spread = covEigenRatio(distinct);
  if (res.direction_spread < opt.min_direction_spread) {
    throw CalibrationError("calibrateAcc: the " + std::to_string(distinct.size()) +
                           " poses point nearly in one plane (direction spread " +
                           num(res.direction_spread, 3) + ", minimum " + num(opt.min_direction_spread, 3) +
                           "); add poses with other axes pointing up or down");
  }

  // 3. Initial guess from an ellipsoid (full model) or a sphere (diagonal model), then LM.
  std::vector<Vec3d> means;
  means.reserve(res.poses.size());
  for (const StillPose& p : res.poses) means.push_back(p.mean_acc_ms2);
  res.full_model = distinct.size() >= opt.min_poses_full_model;
  Vec3d o0 = Vec3d::Zero();
  Mat3d m0 = Mat3d::Identity();
  const EllipsoidFit ell = res.full_model ? fitEllipsoid(means) : EllipsoidFit{};
  if (ell.ok) {
    o0 = ell.centre;
    m0 = g * ell.m_unit;
  } else if (const SphereFit sph = fitSphere(means); sph.ok) {
    o0 = sph.centre;
    m0 = (g / sph.radius) * Mat3d::Identity();
  } else {
    double mean_norm = 0.0;
    for (const Vec3d& a : means) mean_norm += a.norm();
    m0 *= g / (mean_norm / static_cast<double>(means.size()));
  }
  const NormFit nf = refineNormFit(means, o0, m0, g, res.full_model, opt.max_iterations);
  res.iterations = nf.iterations;

  // 4. Plausibility and figures.
  const Vec3d sv = Eigen::JacobiSVD<Mat3d>(nf.matrix).singularValues();
  const double hi = 1.0 + opt.max_scale_deviation;
  if (!nf.matrix.allFinite() || !nf.offset.allFinite() || sv(0) > hi || sv(2) < 1.0 / hi) {
    throw CalibrationError("calibrateAcc: implausible fit (scale factors " + num(sv(2), 3) + " .. " +
                           num(sv(0), 3) + ", offset " + num(nf.offset.norm(), 2) +
                           " m/s^2); is the input in m/s^2, and were the poses really still?");
  }
  AccCalibration& cal = res.calibration;
  cal.offset_ms2 = nf.offset;
  cal.matrix = nf.matrix;
  double ss = 0.0;
  for (const Vec3d& a : means) {
    const double r = cal.apply(a).norm() - g;
    ss += r * r;
  }
  cal.residual_rms_ms2 = std::sqrt(ss / static_cast<double>(means.size()));
  cal.n_poses = means.size();
  return res;
}

}  // namespace orient
