// orient calibrate — fit a magnetometer (hard/soft iron) or accelerometer (offset, scale,
// misalignment) calibration from a recording and write it as JSON (docs/calibration.md).
#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "cli_common.hpp"
#include "orient/calibration.hpp"

namespace orient::cli {

namespace {

namespace fs = std::filesystem;

/// A CalibrationError (unfit recording, invalid calibration file) on its way to main(): exit code 3
/// (bad input data) with the library's message unchanged.
class CalibrationFailed : public Error {
 public:
  explicit CalibrationFailed(const std::string& message) : Error(message) {}
  [[nodiscard]] int exit_code() const noexcept override { return kExitData; }
};

struct CalibrateOptions {
  std::string input;
  InputOptions in;
  std::string output;  ///< "" / "-" = JSON on stdout
  double min_coverage = -1.0;
  bool quiet = false;
};

/// The samples of a recording, SI units, sensor frame (after --remap).
struct Recording {
  std::string name;
  std::vector<Vec3d> gyr_rads, acc_ms2, mag_uT;
  std::vector<double> t;
  bool has_mag = false;
};

Recording readAll(const CalibrateOptions& o) {
  auto src = openSource(o.input, o.in);
  Recording r;
  r.name = src->name();
  r.has_mag = src->hasMag();
  ImuSample s;
  while (src->next(s)) {
    r.t.push_back(s.t);
    r.gyr_rads.push_back(s.gyr_body);
    r.acc_ms2.push_back(s.acc_body);
    if (r.has_mag) r.mag_uT.push_back(s.mag_body);
  }
  if (r.t.empty()) throw DataError(r.name, "no data rows after the header");
  return r;
}

/// Sampling rate (Hz): --rate, or 1 / median of the positive time-stamp differences.
double samplingRate(const Recording& r, const InputOptions& in) {
  if (in.rate_hz > 0) return in.rate_hz;
  std::vector<double> dt;
  dt.reserve(r.t.size());
  for (std::size_t i = 1; i < r.t.size(); ++i) {
    const double d = r.t[i] - r.t[i - 1];
    if (std::isfinite(d) && d > 0) dt.push_back(d);
  }
  if (dt.empty()) throw DataError(r.name, "cannot tell the sampling rate: no increasing time stamps");
  const auto mid = dt.begin() + static_cast<std::ptrdiff_t>(dt.size() / 2);
  std::nth_element(dt.begin(), mid, dt.end());
  return 1.0 / *mid;
}

/// The calibration to update: the existing -o file (its other section is kept), else identity.
Calibration startingCalibration(const std::string& output) {
  if (output.empty() || output == "-") return {};
  std::error_code ec;
  if (!fs::exists(output, ec)) return {};
  return loadCalibrationFile(output);
}

void writeCalibration(const Calibration& cal, const std::string& output) {
  OutputTarget target(output);
  target.stream() << calibrationToJson(cal);
  target.commit();
}

std::string fmtVec(const Vec3d& v, int decimals) {
  return fmt::format("({:.{}f}, {:.{}f}, {:.{}f})", v(0), decimals, v(1), decimals, v(2), decimals);
}

void printMatrix(const Mat3d& m) {
  for (int i = 0; i < 3; ++i)
    fmt::print(stderr, "    [{:9.6f} {:9.6f} {:9.6f}]\n", m(i, 0), m(i, 1), m(i, 2));
}

/// Scale s = trace/3 and the largest deviation max |M − s·I| of a correction matrix.
std::pair<double, double> nearIdentity(const Mat3d& m) {
  const double s = m.trace() / 3.0;
  return {s, (m - s * Mat3d::Identity()).cwiseAbs().maxCoeff()};
}

void calibrateMagCommand(const CalibrateOptions& o) {
  Calibration cal = startingCalibration(o.output);
  const Recording r = readAll(o);
  if (!r.has_mag) {
    throw DataError(r.name,
                    "no magnetometer data (columns mx,my,mz missing, see --columns, or --no-mag "
                    "given); `orient calibrate mag` needs the magnetometer");
  }
  MagCalibrationOptions mo;
  if (o.min_coverage >= 0) mo.min_coverage = o.min_coverage;
  MagCalibrationResult res;
  try {
    res = calibrateMag(r.mag_uT, &r.acc_ms2, mo);
  } catch (const CalibrationError& e) {
    throw CalibrationFailed(std::string(r.name).append(": ").append(e.what()));
  }
  const MagCalibration& m = res.calibration;
  cal.mag = m;
  writeCalibration(cal, o.output);
  if (o.quiet) return;
  const auto [s, dev] = nearIdentity(m.matrix);
  const std::string out = o.output.empty() || o.output == "-" ? std::string("<stdout>") : o.output;
  fmt::print(stderr, "orient calibrate mag: {} -> {}\n", r.name, out);
  fmt::print(stderr, "  samples: {} read, {} fitted, {} rejected as outliers, {} refits\n", res.n_input,
             m.n_used, m.n_rejected, res.iterations);
  fmt::print(stderr, "  hard-iron offset: {} uT (|offset| {:.3f} uT)\n", fmtVec(m.offset_uT, 3),
             m.offset_uT.norm());
  fmt::print(stderr,
             "  soft-iron matrix (corrected = M (raw - offset)); scale {:.4f}, max |M - s I| {:.4f}:\n", s,
             dev);
  printMatrix(m.matrix);
  fmt::print(stderr, "  field strength: {:.3f} uT, residual RMS {:.3f} uT ({:.2f} %)\n", m.field_norm_uT,
             m.residual_rms_uT, 100.0 * m.residual_rms_uT / m.field_norm_uT);
  fmt::print(stderr, "  coverage: {:.0f} % ({} of {} direction cells), direction spread {:.3f}\n",
             100.0 * m.coverage, res.cells_hit, res.cells_total, res.direction_spread);
  if (m.dip_deg) {
    fmt::print(stderr, "  dip: {:.2f} deg (from {} samples with |acc| close to g)\n", *m.dip_deg,
               res.n_dip_samples);
  } else {
    fmt::print(stderr, "  dip: not determined ({} samples with |acc| close to g)\n", res.n_dip_samples);
  }
  if (cal.acc.n_poses > 0) fmt::print(stderr, "  acc section kept from {}\n", out);
}

void calibrateAccCommand(const CalibrateOptions& o) {
  Calibration cal = startingCalibration(o.output);
  const Recording r = readAll(o);
  const double rate = samplingRate(r, o.in);
  AccCalibrationResult res;
  try {
    res = calibrateAcc(r.acc_ms2, r.gyr_rads, rate);
  } catch (const CalibrationError& e) {
    throw CalibrationFailed(std::string(r.name).append(": ").append(e.what()));
  }
  const AccCalibration& a = res.calibration;
  cal.acc = a;
  writeCalibration(cal, o.output);
  if (o.quiet) return;
  const auto [s, dev] = nearIdentity(a.matrix);
  const std::string out = o.output.empty() || o.output == "-" ? std::string("<stdout>") : o.output;
  fmt::print(stderr, "orient calibrate acc: {} -> {}\n", r.name, out);
  fmt::print(stderr,
             "  samples: {} at {:.6g} Hz; still poses: {} ({} distinct directions), direction "
             "spread {:.3f}\n",
             r.t.size(), rate, res.poses.size(), res.n_distinct, res.direction_spread);
  fmt::print(stderr, "  model: {}, {} iterations\n",
             res.full_model ? "offset + full scale/misalignment matrix" : "offset + per-axis scale",
             res.iterations);
  fmt::print(stderr, "  offset: {} m/s^2 (|offset| {:.4f} m/s^2)\n", fmtVec(a.offset_ms2, 4),
             a.offset_ms2.norm());
  fmt::print(stderr, "  matrix (corrected = M (raw - offset)); scale {:.4f}, max |M - s I| {:.4f}:\n", s,
             dev);
  printMatrix(a.matrix);
  fmt::print(stderr, "  residual RMS of |pose mean| - g: {:.4f} m/s^2\n", a.residual_rms_ms2);
  if (cal.mag.field_norm_uT > 0) fmt::print(stderr, "  mag section kept from {}\n", out);
}

void addCommon(CLI::App& sub, CalibrateOptions& o, const char* what) {
  sub.add_option("input", o.input,
                 fmt::format("Recording {}: a CSV file in the `orient run` format (same input options), "
                             "'-' for CSV on stdin, or a BROAD .hdf5 trial",
                             what))
      ->required();
  addInputOptions(sub, o.in);
  sub.add_option("-o,--output", o.output,
                 "Calibration JSON to write (default: standard output). If the file exists and is a valid "
                 "calibration, its other section (acc resp. mag) is kept")
      ->group("Output");
  sub.add_flag("-q,--quiet", o.quiet, "No report on stderr");
}

}  // namespace

Calibration loadCalibrationFile(const std::string& path) {
  std::error_code ec;
  const auto st = fs::status(path, ec);
  if (!fs::exists(st)) throw IoError(path, "no such file");
  if (fs::is_directory(st)) throw IoError(path, "is a directory, expected a calibration file");
  try {
    return loadCalibration(path);
  } catch (const CalibrationError& e) {
    throw CalibrationFailed(e.what());  // the message names the file already
  }
}

void registerCalibrate(CLI::App& app) {
  CLI::App* cal =
      app.add_subcommand("calibrate",
                         "Fit a magnetometer or accelerometer calibration from a recording (JSON, see "
                         "docs/calibration.md); apply it with `orient run --calibration`");
  cal->require_subcommand(1);

  auto mo = std::make_shared<CalibrateOptions>();
  CLI::App* mag = cal->add_subcommand(
      "mag",
      "Hard- and soft-iron fit from a recording turned through many orientations (exit 3 if it "
      "covers too little of the sphere)");
  addCommon(*mag, *mo, "turned slowly through as many orientations as possible");
  mag->add_option("--min-coverage", mo->min_coverage,
                  "Minimal fraction of the 24 direction cells the field must visit (default 0.4)")
      ->check(CLI::Range(0.0, 1.0));
  mag->callback([mo] { calibrateMagCommand(*mo); });

  auto ao = std::make_shared<CalibrateOptions>();
  CLI::App* acc = cal->add_subcommand(
      "acc",
      "Offset, scale and misalignment fit from still poses in different attitudes (found "
      "automatically; hold each pose >= 1.2 s, 6 or more poses, 10+ for the full matrix)");
  addCommon(*acc, *ao, "with still poses in at least 6 different attitudes");
  acc->callback([ao] { calibrateAccCommand(*ao); });
}

}  // namespace orient::cli
