// orient — orientation CSV files and BROAD reference orientations (see orientation_io.hpp).
#include "orient/orientation_io.hpp"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <numbers>

#include "orient/broad.hpp"
#include "orient/csv_tokenizer.hpp"
#include "orient/errors.hpp"
#include "text_detail.hpp"

namespace orient {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
/// Where the columns of an orientation CSV are (-1 = absent), from its header row.
struct OrientationColumns {
  std::vector<std::string> header;
  int t = -1;
  int movement = -1;
  int q[4] = {-1, -1, -1, -1};  ///< qw, qx, qy, qz
  int e[3] = {-1, -1, -1};      ///< roll, pitch, yaw [deg]
  bool quat = false;            ///< all four quaternion columns present (preferred over Euler angles)

  /// Index of the first header name (case-insensitive) among `names`, in the order given.
  [[nodiscard]] int find(std::initializer_list<const char*> names) const {
    for (const char* n : names) {
      for (std::size_t i = 0; i < header.size(); ++i) {
        if (detail::iequals(header[i], n)) return static_cast<int>(i);
      }
    }
    return -1;
  }
};

/// Locates the columns in the header row (the first line with data).
OrientationColumns orientationColumns(const std::vector<std::string_view>& fields, char delim,
                                      const std::string& path) {
  OrientationColumns c;
  for (const std::string_view f : fields) c.header.emplace_back(trimField(f, delim));
  c.t = c.find({"t", "time", "time_s"});
  c.movement = c.find({"movement"});
  c.q[0] = c.find({"qw", "w"});
  c.q[1] = c.find({"qx", "x"});
  c.q[2] = c.find({"qy", "y"});
  c.q[3] = c.find({"qz", "z"});
  c.e[0] = c.find({"roll_deg", "roll"});
  c.e[1] = c.find({"pitch_deg", "pitch"});
  c.e[2] = c.find({"yaw_deg", "yaw"});
  c.quat = c.q[0] >= 0 && c.q[1] >= 0 && c.q[2] >= 0 && c.q[3] >= 0;
  const bool euler = c.e[0] >= 0 && c.e[1] >= 0 && c.e[2] >= 0;
  if (!c.quat && !euler) {
    throw DataError(
        path, 0, 0, "",
        "no orientation columns: expected qw,qx,qy,qz or roll_deg,pitch_deg,yaw_deg in the header");
  }
  return c;
}

/// One data row's fields, with what a value needs for its error messages.
struct OrientationRow {
  const std::vector<std::string_view>& fields;
  const OrientationColumns& cols;
  char delim;
  const std::string& path;
  std::size_t line;

  /// Value of column `i` (empty or "nan" = NaN); a missing field or one that is not a number is a
  /// DataError naming file, line and column.
  [[nodiscard]] double value(int i) const {
    const auto col = static_cast<std::size_t>(i + 1);
    if (i < 0 || static_cast<std::size_t>(i) >= fields.size())
      throw DataError(path, line, col, i >= 0 ? cols.header[static_cast<std::size_t>(i)] : "",
                      "missing field");
    const std::string s(trimField(fields[static_cast<std::size_t>(i)], delim));
    if (s.empty() || detail::iequals(s, "nan")) return kNaN;
    char* end = nullptr;
    const double v = std::strtod(s.c_str(), &end);
    if (end == s.c_str() || *end != '\0')
      throw DataError(path, line, col, cols.header[static_cast<std::size_t>(i)], "not a number: '" + s + "'");
    return v;
  }
};

/// Appends one data row: time and mask when present, the orientation (normalised quaternion, or
/// from ZYX Euler angles in degrees; NaN when not finite).
void appendOrientationRow(const OrientationRow& row, OrientationSeries* s) {
  const OrientationColumns& c = row.cols;
  if (c.t >= 0) s->t.push_back(row.value(c.t));
  if (c.movement >= 0) s->mask.push_back(row.value(c.movement) != 0.0 ? 1 : 0);
  if (c.quat) {
    Quat<double> q(row.value(c.q[0]), row.value(c.q[1]), row.value(c.q[2]), row.value(c.q[3]));
    if (q.coeffs().allFinite() && q.norm() > 0) q.normalize();
    s->q.push_back(q);
    return;
  }
  const double d = std::numbers::pi / 180.0;
  const double r = row.value(c.e[0]) * d, p = row.value(c.e[1]) * d, y = row.value(c.e[2]) * d;
  if (std::isfinite(r) && std::isfinite(p) && std::isfinite(y)) {
    s->q.push_back(eulerToQuat(r, p, y));
  } else {
    s->q.push_back(Quat<double>(kNaN, kNaN, kNaN, kNaN));
  }
}

}  // namespace

OrientationSeries readOrientationCsv(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path, std::filesystem::is_directory(path) ? "is a directory" : "cannot open file");
  CsvTokenizer tok(path);
  CsvLine line;
  std::vector<std::string_view> fields;
  if (tok.nextRow(in, line, fields) != CsvTokenizer::Status::Line) throw DataError(path, "no header row");
  const OrientationColumns cols = orientationColumns(fields, tok.delimiter(), path);
  OrientationSeries s;
  while (tok.nextRow(in, line, fields) == CsvTokenizer::Status::Line)
    appendOrientationRow(OrientationRow{fields, cols, tok.delimiter(), path, line.number}, &s);
  return s;
}

OrientationSeries readReference(const std::string& path) {
  const std::string ext = detail::lower(std::filesystem::path(path).extension().string());
  if (ext == ".hdf5" || ext == ".h5") {
    const BroadTrial tr = readBroad(path);
    OrientationSeries s;
    s.t.resize(tr.size());
    s.q.resize(tr.size());
    for (std::size_t i = 0; i < tr.size(); ++i) {
      s.t[i] = static_cast<double>(i) / tr.sampling_rate;
      const auto row = tr.opt_quat.row(static_cast<Eigen::Index>(i));
      s.q[i] = Quat<double>(row(0), row(1), row(2), row(3));
    }
    s.mask = tr.movement;
    return s;
  }
  return readOrientationCsv(path);
}

}  // namespace orient
