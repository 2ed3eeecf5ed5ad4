// orient — reflection tables of the filter parameter structs (Ekf21Params, MadgwickParams,
// MahonyParams): name, unit, description and valid range of every field, plus string / JSON
// conversion built on them. Used by `orient run --set/--params`, `orient params` and the Python
// bindings (keyword arguments), so that a new field needs one table entry and nothing else.
//
// Values cross this interface as doubles: a bool field is 0 / 1, the frame field is 0 (ENU) / 1 (NED).
// Textual forms (setParam, JSON): numbers as usual ("nan" / JSON null for the fields whose NaN means
// "estimate"), bools as true/false (also 1/0, yes/no, on/off), the frame as "enu" / "ned".
// JSON layout of a parameter file: one flat object {"name": value, ...}; fields not named keep their
// current (default) value; an unknown name is an error.
//
// Errors: an unknown name, a value that does not parse or is out of range throws UsageError (exit 2)
// listing the valid names / the valid range; a parameter file that cannot be opened throws IoError
// (exit 4); a parameter file that is not valid JSON or holds a bad entry throws UsageError whose
// message starts with the file name.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "orient/ekf21.hpp"
#include "orient/export.hpp"
#include "orient/madgwick.hpp"
#include "orient/mahony.hpp"
#include "orient/paper21.hpp"

namespace orient {

/// Kind of a parameter field.
enum class ParamKind {
  Double,  ///< a double, range-checked against [min, max]
  Bool,    ///< a bool (0 / 1 as double)
  Frame,   ///< orient::Frame (0 = ENU, 1 = NED as double; "enu" / "ned" as text)
  Model,   ///< orient::Ekf21Model (0 = compact, 1 = paper21 as double; "compact" / "paper21" as text)
};

/// One field of a parameter struct P.
template <typename P>
struct ORIENT_API ParamInfoT {
  std::string name;         ///< field name, as in the C++ struct and in JSON / --set
  std::string unit;         ///< unit ("rad/s/√Hz", "s", "1" for dimensionless, "" for bool / frame)
  std::string description;  ///< one-line description
  double min = 0;           ///< smallest valid value (inclusive; Double only)
  double max = 0;           ///< largest valid value (inclusive; may be +inf; Double only)
  ParamKind kind = ParamKind::Double;
  bool nan_allowed = false;  ///< NaN is valid and means "estimate from the data" (dip_deg, field_norm)
  double (*get)(const P&) = nullptr;  ///< read the field as a double (bool 0/1, frame 0 ENU / 1 NED)
  void (*set)(P&, double) = nullptr;  ///< write the field (no range check; use setParamValue)
};

/// Field description of Ekf21Params.
using ParamInfo = ParamInfoT<Ekf21Params>;

/// Every field of Ekf21Params, in declaration order.
[[nodiscard]] ORIENT_API const std::vector<ParamInfo>& ekf21ParamTable();
/// Every field of MadgwickParams.
[[nodiscard]] ORIENT_API const std::vector<ParamInfoT<MadgwickParams>>& madgwickParamTable();
/// Every field of MahonyParams.
[[nodiscard]] ORIENT_API const std::vector<ParamInfoT<MahonyParams>>& mahonyParamTable();

/// Every field of Paper21Params (the p21_* parameters of model=paper21).
[[nodiscard]] ORIENT_API const std::vector<ParamInfoT<Paper21Params>>& paper21ParamTable();
/// The table of P (one of Ekf21Params, MadgwickParams, MahonyParams, Paper21Params).
template <typename P>
[[nodiscard]] ORIENT_API const std::vector<ParamInfoT<P>>& paramTable();

/// Entry of `name` in P's table, or nullptr.
template <typename P>
[[nodiscard]] ORIENT_API const ParamInfoT<P>* findParam(std::string_view name);

/// Comma-separated list of P's parameter names (for messages).
template <typename P>
[[nodiscard]] ORIENT_API std::string paramNames();

/// Set a field from its textual value (see the header comment). Throws UsageError on an unknown name
/// (listing the valid names), an unparsable value, or an out-of-range value (giving the range).
ORIENT_API void setParam(Ekf21Params& p, std::string_view name, std::string_view value);
ORIENT_API void setParam(MadgwickParams& p, std::string_view name, std::string_view value);
ORIENT_API void setParam(MahonyParams& p, std::string_view name, std::string_view value);
ORIENT_API void setParam(Paper21Params& p, std::string_view name, std::string_view value);
/// "name=value" for the Ekf21 family: a p21_* name goes to `p21`, any other to `p`.
ORIENT_API void applyFilterAssignment(Ekf21Params& p, Paper21Params& p21, std::string_view assignment);

/// Set a field from a double (bool: 0/1, frame: 0/1), range-checked. Throws UsageError as setParam.
template <typename P>
ORIENT_API void setParamValue(P& p, std::string_view name, double value);

/// Textual value of a field ("0.005", "nan", "true", "enu"); round-trips through setParam exactly.
/// Throws UsageError on an unknown name.
template <typename P>
[[nodiscard]] ORIENT_API std::string getParamString(const P& p, std::string_view name);

/// Parse "name=value" and apply it with setParam. Throws UsageError on a missing '='.
template <typename P>
ORIENT_API void applyParamAssignment(P& p, std::string_view assignment);

/// Read a parameter file (flat JSON object) on top of the defaults. Throws IoError / UsageError.
template <typename P = Ekf21Params>
[[nodiscard]] ORIENT_API P loadParamsJson(const std::string& path);

/// Apply a parameter file on top of `p` (fields not in the file are kept).
template <typename P>
ORIENT_API void applyParamsJson(P& p, const std::string& path);

/// Apply JSON text (flat object) on top of `p`; `display_name` prefixes error messages.
template <typename P>
ORIENT_API void applyParamsJsonText(P& p, std::string_view json_text,
                                    std::string_view display_name = "<json>");

/// Plain JSON {"name": value, ...} (pretty-printed, NaN as null, frame as "enu"/"ned"); readable back
/// by loadParamsJson, bit-exactly (doubles are written in shortest round-trip form).
[[nodiscard]] ORIENT_API std::string paramsToJson(const Ekf21Params& p);
[[nodiscard]] ORIENT_API std::string paramsToJson(const MadgwickParams& p);
[[nodiscard]] ORIENT_API std::string paramsToJson(const MahonyParams& p);
[[nodiscard]] ORIENT_API std::string paramsToJson(const Paper21Params& p);

/// The Ekf21 family as one plain JSON object: the Ekf21Params fields, then, when p.model is paper21,
/// the p21_* fields (readable back by applyParamsJson(p, p21, path)).
[[nodiscard]] ORIENT_API std::string paramsToJson(const Ekf21Params& p, const Paper21Params& p21);
/// The same as annotated JSON (see below).
[[nodiscard]] ORIENT_API std::string paramsToAnnotatedJson(const Ekf21Params& p, const Paper21Params& p21);
/// Apply a parameter file of the Ekf21 family: p21_* names go to `p21`, every other name to `p`.
/// Nothing is changed when a name or value is refused (UsageError; IoError for the file).
ORIENT_API void applyParamsJson(Ekf21Params& p, Paper21Params& p21, const std::string& path);
ORIENT_API void applyParamsJsonText(Ekf21Params& p, Paper21Params& p21, std::string_view json_text,
                                    std::string_view display_name = "<json>");

/// Names of the parameter presets of the Ekf21 family: "default" (the compact model with its
/// defaults) and "paper" (the filter as published: model paper21 with the second step, and every
/// addition beyond the paper off — heading-only magnetometer, latency prediction, accelerometer
/// low-pass, rest detection, magnetometer rejection and field re-referencing, heading and tilt
/// re-acquisition).
[[nodiscard]] ORIENT_API const std::vector<std::string>& presetNames();
/// Replace `p` and `p21` by a preset (case-insensitive name). Throws UsageError on an unknown name.
ORIENT_API void applyPreset(Ekf21Params& p, Paper21Params& p21, std::string_view name);

/// Annotated JSON {"name": {"value": v, "unit": u, "description": d, "min": a, "max": b}, ...}
/// (min/max only for Double fields; an infinite bound as null; "nan_means": "estimate" where NaN is valid).
template <typename P>
[[nodiscard]] ORIENT_API std::string paramsToAnnotatedJson(const P& p);

}  // namespace orient
