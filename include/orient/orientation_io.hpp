// orient — orientation files: an orientation time series (quaternions or ZYX Euler angles, optional
// time and score mask) read from a CSV file through the shared tokenizer (csv_tokenizer.hpp), or
// the reference orientation of a BROAD trial.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "orient/export.hpp"
#include "orient/rotation.hpp"

namespace orient {

/// An orientation time series read from a CSV file.
struct ORIENT_API OrientationSeries {
  std::vector<double> t;           ///< time stamps [s]; empty when the file has no `t` column
  std::vector<Quat<double>> q;     ///< q_enu_body per row (NaN rows kept as NaN)
  std::vector<std::uint8_t> mask;  ///< rows to score; empty = all
};

/// Read orientations from a CSV: a header row, then one row per sample. Columns, matched
/// case-insensitively: `qw,qx,qy,qz` (or `w,x,y,z`), otherwise `roll_deg,pitch_deg,yaw_deg` (or
/// `roll,pitch,yaw`, degrees; ZYX). An optional `t` column gives time (s), an optional `movement`
/// column a score mask. Delimiter ',' ';' or tab (detected from the header). Blank and '#' comment
/// lines are skipped; fields are trimmed as CsvTokenizer's trimField(). An empty field or "nan" (any
/// case) reads as NaN: the row is kept, with a NaN orientation (not scored) or a NaN time. Throws
/// IoError / DataError (file, line, column: a missing field or one that is not a number).
[[nodiscard]] ORIENT_API OrientationSeries readOrientationCsv(const std::string& path);

/// Read a reference: a BROAD .hdf5 file (opt_quat, movement, t = i / sampling_rate) or an
/// orientation CSV (readOrientationCsv()).
[[nodiscard]] ORIENT_API OrientationSeries readReference(const std::string& path);

}  // namespace orient
