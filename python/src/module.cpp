// orient._orient — pybind11 bindings of the orient C++ library (filters, rotation helpers, readers,
// metrics, simulator). The Python package `orient` (python/orient/__init__.py) re-exports everything.
//
// Conventions at this boundary: numpy float64 arrays, one sample per row; quaternions [w x y z]
// Hamilton, sensor-to-earth; SI units (s, rad/s, m/s², µT); Euler angles roll, pitch, yaw (ZYX).
// Batch inputs must already be float64, C-contiguous (N, 3) arrays: they are read in place (never
// copied), and anything else raises TypeError / ValueError naming the argument.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <numbers>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "orient/analysis.hpp"
#include "orient/ekf21.hpp"
#include "orient/ekf21_smoother.hpp"
#include "orient/filter.hpp"
#include "orient/io.hpp"
#include "orient/madgwick.hpp"
#include "orient/mahony.hpp"
#include "orient/metrics.hpp"
#include "orient/paper21.hpp"
#include "orient/params_io.hpp"
#include "orient/rotation.hpp"
#include "orient/simulate.hpp"
#include "orient/version.hpp"

namespace py = pybind11;
using namespace pybind11::literals;

namespace {

using ArrC = py::array_t<double, py::array::c_style>;
using ArrIn = py::array_t<double, py::array::c_style | py::array::forcecast>;
using Vec3d = orient::Vec3<double>;
using Quatd = orient::Quat<double>;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kRad2Deg = 180.0 / std::numbers::pi;
constexpr double kDeg2Rad = std::numbers::pi / 180.0;

// ---- exceptions -----------------------------------------------------------------------------------

py::object g_error, g_usage_error, g_data_error, g_io_error;

py::object makeExceptionType(py::module_& m, const char* name, py::tuple bases, const char* doc) {
  const std::string full = std::string("orient.") + name;
  PyObject* t = PyErr_NewExceptionWithDoc(full.c_str(), doc, bases.ptr(), nullptr);
  if (t == nullptr) throw py::error_already_set();
  py::object type = py::reinterpret_steal<py::object>(t);
  m.attr(name) = type;
  return type;
}

void raiseWith(const py::object& type, const std::string& msg, const py::dict& attrs = py::dict()) {
  py::object exc = type(msg);
  for (auto item : attrs) exc.attr(item.first) = item.second;
  PyErr_SetObject(type.ptr(), exc.ptr());
}

// ---- array helpers --------------------------------------------------------------------------------

std::string shapeString(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) {
    if (i > 0) s.append(", ");
    s.append(std::to_string(a.shape(i)));
  }
  if (a.ndim() == 1) s.append(",");
  s.append(")");
  return s;
}

std::string typeName(py::handle obj) {
  return py::str(py::type::of(obj).attr("__name__")).cast<std::string>();
}

/// A float64 C-contiguous numpy array of shape (rows, cols) (cols == 0: 1-D of length rows), taken as is.
/// rows < 0: any number of rows. Anything else raises TypeError (not an ndarray / wrong dtype) or
/// ValueError (shape, layout), naming the argument; nothing is ever copied or converted.
ArrC strictArray(py::handle obj, const char* name, py::ssize_t cols, py::ssize_t rows) {
  const std::string expected = cols > 0 ? "(N, " + std::to_string(cols) + ")" : std::string("(N,)");
  const std::string expected_n =
      rows < 0 ? expected
               : (cols > 0 ? "(" + std::to_string(rows) + ", " + std::to_string(cols) + ")"
                           : "(" + std::to_string(rows) + ",)");
  if (!py::isinstance<py::array>(obj)) {
    throw py::type_error(std::string(name) + " must be a numpy.ndarray of dtype float64 with shape " +
                         expected_n + ", got " + typeName(obj) +
                         " (convert with numpy.ascontiguousarray(x, dtype=numpy.float64))");
  }
  auto a = py::reinterpret_borrow<py::array>(obj);
  if (!a.dtype().equal(py::dtype::of<double>())) {
    throw py::type_error(std::string(name) + " must have dtype float64 (native byte order), got " +
                         py::str(a.dtype()).cast<std::string>() +
                         " (convert with numpy.ascontiguousarray(x, dtype=numpy.float64))");
  }
  const bool shape_ok = cols > 0 ? (a.ndim() == 2 && a.shape(1) == cols) : a.ndim() == 1;
  if (!shape_ok || (rows >= 0 && a.shape(0) != rows)) {
    throw py::value_error(std::string(name) + " must have shape " + expected_n + ", got " + shapeString(a));
  }
  constexpr int kAligned = py::detail::npy_api::NPY_ARRAY_ALIGNED_;
  if (!(a.flags() & py::array::c_style) || !(a.flags() & kAligned)) {
    throw py::value_error(std::string(name) + " must be C-contiguous and aligned (got strides " +
                          py::str(a.attr("strides")).cast<std::string>() +
                          "); use numpy.ascontiguousarray(x)");
  }
  return py::reinterpret_borrow<ArrC>(obj);
}

/// Optional strict array: None -> empty.
std::optional<ArrC> strictOptional(py::handle obj, const char* name, py::ssize_t cols, py::ssize_t rows) {
  if (obj.is_none()) return std::nullopt;
  return strictArray(obj, name, cols, rows);
}

/// Any array-like of exactly `n` numbers (converted; small per-sample inputs only).
void smallVector(py::handle obj, const char* name, std::size_t n, double* out) {
  ArrIn a;
  try {
    a = ArrIn::ensure(obj);
  } catch (const py::error_already_set&) {
    a = ArrIn();
  }
  if (!a || static_cast<std::size_t>(a.size()) != n ||
      (a.ndim() != 1 && !(a.ndim() == 2 && a.shape(0) == 1))) {
    if (PyErr_Occurred()) PyErr_Clear();
    throw py::type_error(std::string(name) + " must be a sequence of " + std::to_string(n) +
                         " numbers, got " + py::str(py::repr(obj)).cast<std::string>().substr(0, 80));
  }
  std::memcpy(out, a.data(), n * sizeof(double));
}

Vec3d vec3(py::handle obj, const char* name) {
  Vec3d v;
  smallVector(obj, name, 3, v.data());
  return v;
}

Quatd quatArg(py::handle obj, const char* name) {
  double w[4];
  smallVector(obj, name, 4, w);
  return Quatd(w[0], w[1], w[2], w[3]);
}

py::array_t<double> toNumpy(const Vec3d& v) {
  py::array_t<double> a(3);
  std::memcpy(a.mutable_data(), v.data(), 3 * sizeof(double));
  return a;
}

py::array_t<double> quatToNumpy(const Quatd& q) {
  py::array_t<double> a(4);
  auto r = a.mutable_unchecked<1>();
  r(0) = q.w();
  r(1) = q.x();
  r(2) = q.y();
  r(3) = q.z();
  return a;
}

template <typename Derived>
py::array_t<double> matToNumpy(const Eigen::MatrixBase<Derived>& m) {
  py::array_t<double> a({static_cast<py::ssize_t>(m.rows()), static_cast<py::ssize_t>(m.cols())});
  auto r = a.template mutable_unchecked<2>();
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    for (Eigen::Index j = 0; j < m.cols(); ++j) r(i, j) = m(i, j);
  return a;
}

py::array_t<double> newRows(py::ssize_t n, py::ssize_t cols) {
  if (cols == 0) return py::array_t<double>(n);
  return py::array_t<double>({n, cols});
}

/// Move a std::vector into a numpy array without copying (the array owns the vector).
template <typename T>
py::array_t<T> adopt(std::vector<T>&& v, std::vector<py::ssize_t> shape) {
  auto* heap = new std::vector<T>(std::move(v));
  py::capsule owner(heap, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  std::vector<py::ssize_t> strides(shape.size());
  py::ssize_t s = sizeof(T);
  for (std::size_t i = shape.size(); i-- > 0;) {
    strides[i] = s;
    s *= shape[i];
  }
  return py::array_t<T>(shape, strides, heap->data(), owner);
}

template <typename Derived>
py::array_t<double> rowMajorCopy(const Eigen::PlainObjectBase<Derived>& m) {
  static_assert(Derived::IsRowMajor || Derived::ColsAtCompileTime == 1);
  py::array_t<double> a({static_cast<py::ssize_t>(m.rows()), static_cast<py::ssize_t>(m.cols())});
  if (m.size() > 0)
    std::memcpy(a.mutable_data(), m.data(), static_cast<std::size_t>(m.size()) * sizeof(double));
  return a;
}

// ---- parameters (reflection tables of params_io.hpp) ------------------------------------------------

template <typename P>
void applyParam(P& p, const std::string& cls, const std::string& name, py::handle value) {
  const orient::ParamInfoT<P>* info = orient::findParam<P>(name);
  if (info == nullptr) {
    throw py::type_error(cls + "() got an unexpected keyword argument '" + name +
                         "'; valid parameters: " + orient::paramNames<P>());
  }
  const std::string bad = cls + " parameter '" + name + "': ";
  switch (info->kind) {
    case orient::ParamKind::Bool:
      if (!py::isinstance<py::bool_>(value)) {
        throw py::type_error(bad + "expected a bool, got " + typeName(value));
      }
      orient::setParamValue(p, name, value.cast<bool>() ? 1.0 : 0.0);
      return;
    case orient::ParamKind::Frame:
      if (!py::isinstance<py::str>(value)) {
        throw py::type_error(bad + "expected 'enu' or 'ned', got " + typeName(value));
      }
      orient::setParam(p, name, value.cast<std::string>());
      return;
    case orient::ParamKind::Model:
      if (!py::isinstance<py::str>(value)) {
        throw py::type_error(bad + "expected 'compact' or 'paper21', got " + typeName(value));
      }
      orient::setParam(p, name, value.cast<std::string>());
      return;
    case orient::ParamKind::Double:
      if (value.is_none() && info->nan_allowed) {
        orient::setParamValue(p, name, std::numeric_limits<double>::quiet_NaN());
        return;
      }
      if (py::isinstance<py::bool_>(value) ||
          !(py::isinstance<py::float_>(value) || py::isinstance<py::int_>(value) ||
            PyNumber_Check(value.ptr()))) {
        throw py::type_error(bad + "expected a number" + (info->unit.empty() ? "" : " in " + info->unit) +
                             ", got " + typeName(value));
      }
      orient::setParamValue(p, name, value.cast<double>());
      return;
  }
}

template <typename P>
void applyKwargs(P& p, const std::string& cls, const py::kwargs& kw) {
  for (auto item : kw) applyParam(p, cls, item.first.cast<std::string>(), item.second);
}

template <typename P>
py::dict paramsDict(const P& p) {
  py::dict d;
  for (const auto& info : orient::paramTable<P>()) {
    const double v = info.get(p);
    switch (info.kind) {
      case orient::ParamKind::Bool:
        d[info.name.c_str()] = py::bool_(v != 0.0);
        break;
      case orient::ParamKind::Frame:
        d[info.name.c_str()] = py::str(v != 0.0 ? "ned" : "enu");
        break;
      case orient::ParamKind::Model:
        d[info.name.c_str()] = py::str(v != 0.0 ? "paper21" : "compact");
        break;
      case orient::ParamKind::Double:
        d[info.name.c_str()] = py::float_(v);
        break;
    }
  }
  return d;
}

template <typename P>
py::list paramInfoList() {
  py::list out;
  for (const auto& info : orient::paramTable<P>()) {
    const char* kind = info.kind == orient::ParamKind::Bool    ? "bool"
                       : info.kind == orient::ParamKind::Frame ? "frame"
                       : info.kind == orient::ParamKind::Model ? "model"
                                                               : "float";
    py::dict e("name"_a = info.name, "unit"_a = info.unit, "description"_a = info.description,
               "kind"_a = kind, "default"_a = paramsDict(P())[info.name.c_str()]);
    if (info.kind == orient::ParamKind::Double) {
      e["min"] = info.min;
      e["max"] = info.max;
      e["nan_allowed"] = info.nan_allowed;
    }
    out.append(e);
  }
  return out;
}

double checkRate(double rate) {
  if (!(rate > 0.0) || !std::isfinite(rate)) {
    throw py::value_error("rate must be a finite sampling rate > 0 in Hz, got " + std::to_string(rate));
  }
  return rate;
}

double sampleDt(double rate, const py::object& dt) {
  if (dt.is_none()) return 1.0 / rate;
  return dt.cast<double>();
}

// ---- batch input bundle -----------------------------------------------------------------------------

struct BatchIn {
  ArrC gyr, acc;
  std::optional<ArrC> mag, t;
  py::ssize_t n = 0;
};

BatchIn batchIn(py::handle gyr, py::handle acc, py::handle mag, py::handle t) {
  BatchIn b;
  b.gyr = strictArray(gyr, "gyr", 3, -1);
  b.n = b.gyr.shape(0);
  b.acc = strictArray(acc, "acc", 3, b.n);
  b.mag = strictOptional(mag, "mag", 3, b.n);
  b.t = strictOptional(t, "t", 0, b.n);
  return b;
}

template <typename T>
std::span<const T> spanOf(const std::optional<py::array_t<T, py::array::c_style>>& a) {
  if (!a) return {};
  return {a->data(), static_cast<std::size_t>(a->size())};
}
std::span<const double> spanOf(const ArrC& a) { return {a.data(), static_cast<std::size_t>(a.size())}; }
std::span<double> spanOut(py::array_t<double>& a) {
  return {a.mutable_data(), static_cast<std::size_t>(a.size())};
}

// ---- filters ------------------------------------------------------------------------------------

struct PyEkf21 {
  PyEkf21(const orient::Ekf21Params& p, double r) : f(p), rate(r) {}
  orient::Ekf21d f;
  double rate;
  std::mutex mu;
};

/// Field-related outputs are NaN after a 6D sample, as in `orient run`.
Vec3d magOrNan(const PyEkf21& self, const Vec3d& v) {
  return (self.f.flags() & orient::kFlagNoMag) ? Vec3d::Constant(kNaN) : v;
}

using MaskArr = py::array_t<std::uint8_t, py::array::c_style>;

/// An optional per-row presence mask: None, or N booleans or integers (converted; non-zero = present).
std::optional<MaskArr> maskOptional(py::handle obj, const char* name, py::ssize_t n) {
  if (obj.is_none()) return std::nullopt;
  py::array a = py::array::ensure(obj);
  if (!a) throw py::type_error(std::string(name) + " must be None or an array of N booleans");
  const char kind = a.dtype().kind();
  if (kind != 'b' && kind != 'i' && kind != 'u')
    throw py::type_error(std::string(name) + " must be booleans (or integers), got dtype " +
                         py::str(a.dtype()).cast<std::string>());
  if (a.ndim() != 1 || a.shape(0) != n)
    throw py::value_error(std::string(name) + " must have shape (" + std::to_string(n) + ",), got " +
                          shapeString(a));
  py::module_ np = py::module_::import("numpy");
  return py::cast<MaskArr>(np.attr("ascontiguousarray")(a.attr("astype")("bool"), "dtype"_a = "uint8"));
}

py::dict ekfBatch(PyEkf21& self, py::handle gyr, py::handle acc, py::handle mag, py::handle t,
                  py::handle acc_mask, py::handle mag_mask, bool smooth, std::size_t smooth_max_records) {
  const BatchIn b = batchIn(gyr, acc, mag, t);
  const std::optional<MaskArr> am = maskOptional(acc_mask, "acc_mask", b.n);
  const std::optional<MaskArr> mm = maskOptional(mag_mask, "mag_mask", b.n);
  if (mm && !b.mag) throw py::value_error("mag_mask needs mag");
  const py::ssize_t n = b.n;
  auto quat = newRows(n, 4), euler = newRows(n, 3), rate = newRows(n, 3), lin = newRows(n, 3),
       field = newRows(n, 3), bg = newRows(n, 3), ba = newRows(n, 3), bm = newRows(n, 3);
  py::array_t<std::uint32_t> flags(n);
  orient::Ekf21BatchInput<double> in{spanOf(b.gyr),   spanOf(b.acc), spanOf(b.mag), spanOf(b.t),
                                     1.0 / self.rate, spanOf(am),    spanOf(mm)};
  // Euler angles are derived below from the output quaternions exactly as `orient run` writes them
  // (rad2deg(quatToEuler(q)) with q = quaternion() as stored), so both agree to the bit.
  orient::Ekf21BatchOutput<double> out{spanOut(quat),
                                       {},
                                       spanOut(rate),
                                       spanOut(lin),
                                       spanOut(field),
                                       spanOut(bg),
                                       spanOut(ba),
                                       spanOut(bm),
                                       {flags.mutable_data(), static_cast<std::size_t>(n)}};
  {
    py::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(self.mu);
    if (smooth) {
      orient::Ekf21SmootherOptions so;
      so.max_records = smooth_max_records;
      orient::ekf21SmoothBatch(self.f, in, out, so);
    } else {
      self.f.updateBatch(in, out);
    }
    const double* qp = quat.data();
    double* ep = euler.mutable_data();
    for (py::ssize_t i = 0; i < n; ++i) {
      const Vec3d e = orient::quatToEuler(Quatd(qp[4 * i], qp[4 * i + 1], qp[4 * i + 2], qp[4 * i + 3]));
      for (int k = 0; k < 3; ++k) ep[3 * i + k] = orient::rad2deg(e(k));
    }
    // As `orient run`: without a magnetometer sample there is no field / magnetometer-bias estimate.
    const std::uint32_t* fp = flags.data();
    double* fieldp = field.mutable_data();
    double* bmp = bm.mutable_data();
    for (py::ssize_t i = 0; i < n; ++i) {
      if (fp[i] & orient::kFlagNoMag) {
        for (int k = 0; k < 3; ++k) fieldp[3 * i + k] = bmp[3 * i + k] = kNaN;
      }
    }
  }
  return py::dict("quat"_a = quat, "euler_deg"_a = euler, "rate"_a = rate, "lin_acc"_a = lin,
                  "field"_a = field, "bias_gyr"_a = bg, "bias_acc"_a = ba, "bias_mag"_a = bm,
                  "flags"_a = flags);
}

struct PyPaper21 {
  PyPaper21(const orient::Ekf21Params& p, const orient::Paper21Params& p21, double r) : f(p, p21), rate(r) {}
  orient::Paper21<double> f;
  double rate;
  std::mutex mu;
};

py::dict paper21Batch(PyPaper21& self, py::handle gyr, py::handle acc, py::handle mag, py::handle t) {
  const BatchIn b = batchIn(gyr, acc, mag, t);
  const py::ssize_t n = b.n;
  auto quat = newRows(n, 4), euler = newRows(n, 3), rate = newRows(n, 3), lin = newRows(n, 3),
       field = newRows(n, 3), bg = newRows(n, 3), ba = newRows(n, 3), bm = newRows(n, 3);
  py::array_t<std::uint32_t> flags(n);
  const orient::Ekf21BatchInput<double> in{spanOf(b.gyr), spanOf(b.acc), spanOf(b.mag), spanOf(b.t),
                                           1.0 / self.rate};
  const orient::Ekf21BatchOutput<double> out{
      spanOut(quat), spanOut(euler), spanOut(rate),
      spanOut(lin),  spanOut(field), spanOut(bg),
      spanOut(ba),   spanOut(bm),    {flags.mutable_data(), static_cast<std::size_t>(n)}};
  {
    py::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(self.mu);
    self.f.updateBatch(in, out);
  }
  return py::dict("quat"_a = quat, "euler_deg"_a = euler, "rate"_a = rate, "lin_acc"_a = lin,
                  "field"_a = field, "bias_gyr"_a = bg, "bias_acc"_a = ba, "bias_mag"_a = bm,
                  "flags"_a = flags);
}

/// The members Ekf21 and Paper21 share (same names, same meaning): Py is PyEkf21 or PyPaper21.
template <typename Py>
void bindEkfCommon(py::class_<Py>& c) {
  c.def(
      "set_initial_orientation",
      [](Py& self, py::handle q, double sigma) {
        self.f.setInitialOrientation(quatArg(q, "q").normalized(), sigma);
      },
      "q"_a, "sigma"_a = 0.2,
      "Start from q [w x y z] (sensor-to-earth in params['frame']) with std sigma [rad]; call before the "
      "first update or after reset().");
  c.def(
      "reset", [](Py& self) { self.f.reset(); }, "Forget the state (parameters kept).");
  c.def_readwrite("rate_hz", &Py::rate, "Sampling rate [Hz] used when no time stamps are given.");
  c.def_property_readonly(
      "quaternion", [](Py& self) { return quatToNumpy(self.f.quaternion()); },
      "Orientation q_earth_body [w x y z], w >= 0, in params['frame'].");
  c.def_property_readonly(
      "euler_deg", [](Py& self) { return toNumpy(self.f.eulerRad().unaryExpr(&orient::rad2deg<double>)); },
      "Roll, pitch, yaw [deg].");
  c.def_property_readonly(
      "rate", [](Py& self) { return toNumpy(self.f.rate()); },
      "ω: unbiased angular rate [rad/s], sensor frame.");
  c.def_property_readonly(
      "lin_acc", [](Py& self) { return toNumpy(self.f.linAcc()); },
      "a: linear acceleration [m/s²], sensor frame, gravity removed.");
  c.def_property_readonly(
      "gyr_bias", [](Py& self) { return toNumpy(self.f.gyrBias()); },
      "x_g: gyroscope bias [rad/s], sensor frame.");
  c.def_property_readonly(
      "acc_bias", [](Py& self) { return toNumpy(self.f.accBias()); }, "x_a: accelerometer bias [m/s²].");
  c.def_property_readonly(
      "state21", [](Py& self) { return matToNumpy(self.f.state21()).attr("reshape")(21); },
      "The paper's 21-state x = [η, ω, x_g, a, x_a, m, x_m] (eq. 10).");
  c.def_property_readonly(
      "covariance21", [](Py& self) { return matToNumpy(self.f.covariance21()); },
      "21×21 covariance of state21's error.");
  c.def_property_readonly(
      "flags", [](Py& self) { return self.f.flags(); }, "Flags of the last sample (FLAG_* bit mask).");
  c.def_property_readonly(
      "initialised", [](Py& self) { return self.f.initialised(); }, "Whether a first estimate exists.");
}

template <typename Filter>
struct BaselineTraits;
template <>
struct BaselineTraits<orient::Madgwick<double>> {
  using Params = orient::MadgwickParams;
  static constexpr bool kHasBias = false;
  static orient::FilterConfig config(const Params& p) {
    orient::FilterConfig c;
    c.kind = orient::FilterKind::Madgwick;
    c.madgwick = p;
    return c;
  }
  static orient::Madgwick<double>& filter(orient::AnyFilter& f) { return *f.madgwick(); }
};
template <>
struct BaselineTraits<orient::Mahony<double>> {
  using Params = orient::MahonyParams;
  static constexpr bool kHasBias = true;
  static orient::FilterConfig config(const Params& p) {
    orient::FilterConfig c;
    c.kind = orient::FilterKind::Mahony;
    c.mahony = p;
    return c;
  }
  static orient::Mahony<double>& filter(orient::AnyFilter& f) { return *f.mahony(); }
};

/// A baseline filter (Madgwick or Mahony) in an AnyFilter (ENU).
template <typename Filter>
struct Baseline {
  using Tr = BaselineTraits<Filter>;
  Baseline(const typename Tr::Params& p, double r) : any(Tr::config(p)), rate(r) {}
  Filter& f() { return Tr::filter(any); }
  orient::AnyFilter any;
  double rate;
  std::mutex mu;
};

template <typename Filter>
py::dict baselineBatch(Baseline<Filter>& self, py::handle gyr, py::handle acc, py::handle mag, py::handle t) {
  using Tr = BaselineTraits<Filter>;
  const BatchIn b = batchIn(gyr, acc, mag, t);
  const py::ssize_t n = b.n;
  auto quat = newRows(n, 4), euler = newRows(n, 3);
  py::array_t<double> bias = Tr::kHasBias ? newRows(n, 3) : newRows(0, 3);
  // with time stamps dt_0 = 0, then t_i - t_{i-1}; without, 1 / rate for every sample
  const orient::FilterRows rows{b.gyr.data(),
                                b.acc.data(),
                                b.mag ? b.mag->data() : nullptr,
                                b.t ? b.t->data() : nullptr,
                                static_cast<std::size_t>(n),
                                b.t ? 0.0 : 1.0 / self.rate};
  double* q_out = quat.mutable_data();
  double* e_out = euler.mutable_data();
  double* b_out = Tr::kHasBias ? bias.mutable_data() : nullptr;
  {
    py::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(self.mu);
    self.any.updateRows(rows, [&](std::size_t i) {
      const Quatd q = orient::canonical(self.any.quaternion());
      q_out[4 * i] = q.w();
      q_out[4 * i + 1] = q.x();
      q_out[4 * i + 2] = q.y();
      q_out[4 * i + 3] = q.z();
      const Vec3d e = orient::quatToEuler(q);
      for (std::size_t k = 0; k < 3; ++k) e_out[3 * i + k] = orient::rad2deg(e(static_cast<Eigen::Index>(k)));
      if constexpr (Tr::kHasBias) {
        const Vec3d bb = self.f().gyrBias();
        for (std::size_t k = 0; k < 3; ++k) b_out[3 * i + k] = bb(static_cast<Eigen::Index>(k));
      }
    });
  }
  py::dict d("quat"_a = quat, "euler_deg"_a = euler);
  if (Tr::kHasBias) d["bias_gyr"] = bias;
  return d;
}

constexpr const char* kBatchDoc = R"doc(Run the filter over N samples; returns a dict of arrays.

gyr: (N, 3) float64 C-contiguous numpy array, angular rate [rad/s], sensor frame.
acc: (N, 3) float64, specific force [m/s²], sensor frame (≈ (0, 0, +9.81) level and still).
mag: (N, 3) float64 magnetic field [µT], sensor frame, or None (6D: heading only propagated).
t:   (N,) float64 time stamps [s], or None. With t, dt_i = t_i - t_{i-1} and dt_0 = 0 (what
     `orient run` does); without, dt = 1 / rate for every sample.
The arrays are read in place: other dtypes, shapes or non-contiguous arrays raise TypeError /
ValueError (convert with numpy.ascontiguousarray(x, dtype=numpy.float64)). NaN/Inf samples are
passed to the filter, which rejects them and flags them. The GIL is released while filtering.
)doc";

template <typename Filter>
void bindBaseline(py::module_& m, const char* name, const char* doc) {
  using B = Baseline<Filter>;
  using P = typename BaselineTraits<Filter>::Params;
  const std::string cls = name;
  py::class_<B> c(m, name, doc);
  c.def(py::init([cls](double rate, const py::kwargs& kw) {
          P p;
          applyKwargs(p, cls, kw);
          return std::make_unique<B>(p, checkRate(rate));
        }),
        "rate"_a,
        "Filter for samples at `rate` Hz; keyword arguments set the parameters (see param_info()).");
  c.def(
      "update",
      [](B& self, py::handle gyr, py::handle acc, py::handle mag, py::object dt) {
        const Vec3d g = vec3(gyr, "gyr"), a = vec3(acc, "acc");
        const double h = sampleDt(self.rate, dt);
        std::lock_guard<std::mutex> lock(self.mu);
        if (mag.is_none()) {
          self.any.update(g, a, h);
        } else {
          self.any.update(g, a, vec3(mag, "mag"), h);
        }
      },
      "gyr"_a, "acc"_a, "mag"_a = py::none(), "dt"_a = py::none(),
      "One sample: gyr [rad/s], acc [m/s²], mag [µT] or None (6D), all sensor frame; dt [s] defaults to "
      "1/rate.");
  c.def("update_batch", &baselineBatch<Filter>, "gyr"_a, "acc"_a, "mag"_a = py::none(), "t"_a = py::none(),
        kBatchDoc);
  c.def_property_readonly(
      "quaternion", [](B& self) { return quatToNumpy(orient::canonical(self.f().quaternion())); },
      "Orientation q_earth_body [w x y z] (sensor-to-ENU, w >= 0).");
  c.def_property_readonly(
      "euler", [](B& self) { return toNumpy(orient::quatToEuler(self.f().quaternion())); },
      "Roll, pitch, yaw [rad] (intrinsic ZYX) of the sensor-to-ENU orientation.");
  c.def_property_readonly(
      "euler_deg",
      [](B& self) {
        return toNumpy(orient::quatToEuler(orient::canonical(self.f().quaternion()))
                           .unaryExpr(&orient::rad2deg<double>));
      },
      "Roll, pitch, yaw [deg].");
  c.def(
      "set_quaternion", [](B& self, py::handle q) { self.f().setQuaternion(quatArg(q, "q").normalized()); },
      "q"_a, "Overwrite the orientation (sensor-to-ENU [w x y z]); the next sample does not re-initialise.");
  c.def(
      "reset", [](B& self) { self.f().reset(); }, "Back to identity and not initialised (parameters kept).");
  c.def_readwrite("rate_hz", &B::rate,
                  "Sampling rate [Hz] used when no time stamps are given (dt = 1/rate_hz).");
  c.def_property_readonly(
      "params", [](B& self) { return paramsDict(self.f().params()); }, "Current parameters as a dict.");
  c.def(
      "set_params",
      [cls](B& self, const py::kwargs& kw) {
        P p = self.f().params();
        applyKwargs(p, cls, kw);
        self.f().setParams(p);
      },
      "Change parameters (keyword arguments); the state is kept.");
  c.def_static("param_info", &paramInfoList<P>,
               "Name, unit, description, default and range of every parameter.");
  if constexpr (BaselineTraits<Filter>::kHasBias) {
    c.def_property_readonly(
        "gyr_bias", [](B& self) { return toNumpy(self.f().gyrBias()); },
        "Estimated gyroscope bias [rad/s], sensor frame (zero when ki == 0).");
  }
}

// ---- rotation helpers (vectorised over leading dimensions) ------------------------------------------

/// Apply fn(in_row, out_row) over the rows of x, whose trailing shape must be `in_shape`; the result has
/// shape leading + out_shape.
template <typename Fn>
py::array rowMap(py::handle x, const char* name, std::vector<py::ssize_t> in_shape,
                 std::vector<py::ssize_t> out_shape, Fn fn) {
  ArrIn a = ArrIn::ensure(x);
  if (!a) {
    PyErr_Clear();
    throw py::type_error(std::string(name) + " must be array-like of numbers");
  }
  const auto k = static_cast<py::ssize_t>(in_shape.size());
  bool ok = a.ndim() >= k;
  for (py::ssize_t i = 0; ok && i < k; ++i)
    ok = a.shape(a.ndim() - k + i) == in_shape[static_cast<std::size_t>(i)];
  if (!ok) {
    std::string want = "(..., ";
    for (std::size_t i = 0; i < in_shape.size(); ++i)
      want.append(i ? ", " : "").append(std::to_string(in_shape[i]));
    throw py::value_error(std::string(name) + " must have shape " + want + "), got " + shapeString(a));
  }
  std::vector<py::ssize_t> shape(a.shape(), a.shape() + a.ndim() - k);
  py::ssize_t rows = 1;
  for (auto s : shape) rows *= s;
  py::ssize_t in_size = 1, out_size = 1;
  for (auto s : in_shape) in_size *= s;
  for (auto s : out_shape) out_size *= s;
  shape.insert(shape.end(), out_shape.begin(), out_shape.end());
  py::array_t<double> out(shape);
  const double* src = a.data();
  double* dst = out.mutable_data();
  for (py::ssize_t r = 0; r < rows; ++r) fn(src + r * in_size, dst + r * out_size);
  return out;
}

/// Two-argument version: both inputs have the same leading shape, or one of them is a single row.
template <typename Fn>
py::array rowMap2(py::handle x, py::handle y, const char* nx, const char* ny, py::ssize_t kx, py::ssize_t ky,
                  std::vector<py::ssize_t> out_shape, Fn fn) {
  ArrIn a = ArrIn::ensure(x), b = ArrIn::ensure(y);
  if (!a || !b) {
    PyErr_Clear();
    throw py::type_error(std::string(nx) + " and " + ny + " must be array-like of numbers");
  }
  if (a.ndim() < 1 || a.shape(a.ndim() - 1) != kx)
    throw py::value_error(std::string(nx) + " must have shape (..., " + std::to_string(kx) + "), got " +
                          shapeString(a));
  if (b.ndim() < 1 || b.shape(b.ndim() - 1) != ky)
    throw py::value_error(std::string(ny) + " must have shape (..., " + std::to_string(ky) + "), got " +
                          shapeString(b));
  std::vector<py::ssize_t> la(a.shape(), a.shape() + a.ndim() - 1), lb(b.shape(), b.shape() + b.ndim() - 1);
  const py::ssize_t na = a.size() / kx, nb = b.size() / ky;
  std::vector<py::ssize_t> shape;
  if (la == lb || nb == 1) {
    shape = la;
  } else if (na == 1) {
    shape = lb;
  } else {
    throw py::value_error(std::string(nx) + " " + shapeString(a) + " and " + ny + " " + shapeString(b) +
                          " have different numbers of rows");
  }
  py::ssize_t rows = 1;
  for (auto s : shape) rows *= s;
  py::ssize_t out_size = 1;
  for (auto s : out_shape) out_size *= s;
  shape.insert(shape.end(), out_shape.begin(), out_shape.end());
  py::array_t<double> out(shape);
  double* dst = out.mutable_data();
  for (py::ssize_t r = 0; r < rows; ++r)
    fn(a.data() + (na == 1 ? 0 : r) * kx, b.data() + (nb == 1 ? 0 : r) * ky, dst + r * out_size);
  return out;
}

Quatd qIn(const double* p) { return Quatd(p[0], p[1], p[2], p[3]); }
void qOut(const Quatd& q, double* p) {
  p[0] = q.w();
  p[1] = q.x();
  p[2] = q.y();
  p[3] = q.z();
}
Vec3d vIn(const double* p) { return Vec3d(p[0], p[1], p[2]); }
void vOut(const Vec3d& v, double* p) {
  p[0] = v(0);
  p[1] = v(1);
  p[2] = v(2);
}
void mOut(const orient::Mat3<double>& R, double* p) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) p[3 * i + j] = R(i, j);
}
orient::Mat3<double> mIn(const double* p) {
  orient::Mat3<double> R;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R(i, j) = p[3 * i + j];
  return R;
}

void bindRotation(py::module_& m) {
  m.def(
      "exp_quat",
      [](py::handle rv) {
        return rowMap(rv, "rv", {3}, {4}, [](auto i, auto o) { qOut(orient::expQuat(vIn(i)), o); });
      },
      "rv"_a,
      "Unit quaternion [w x y z] of rotation vector(s) rv (..., 3) [rad] (angle |rv| about rv/|rv|).");
  m.def(
      "log_quat",
      [](py::handle q) {
        return rowMap(q, "q", {4}, {3}, [](auto i, auto o) { vOut(orient::logQuat(qIn(i)), o); });
      },
      "q"_a,
      "Rotation vector(s) (..., 3) [rad] of unit quaternion(s) q (..., 4) [w x y z]; angle in [0, π].");
  m.def(
      "exp_rot",
      [](py::handle rv) {
        return rowMap(rv, "rv", {3}, {3, 3}, [](auto i, auto o) { mOut(orient::expRot(vIn(i)), o); });
      },
      "rv"_a, "Rotation matrix (..., 3, 3) of rotation vector(s) (..., 3) [rad] (Rodrigues).");
  m.def(
      "log_rot",
      [](py::handle R) {
        return rowMap(R, "R", {3, 3}, {3}, [](auto i, auto o) { vOut(orient::logRot(mIn(i)), o); });
      },
      "R"_a, "Rotation vector(s) (..., 3) [rad] of rotation matrix(es) (..., 3, 3).");
  m.def(
      "quat_to_matrix",
      [](py::handle q) {
        return rowMap(q, "q", {4}, {3, 3},
                      [](auto i, auto o) { mOut(qIn(i).normalized().toRotationMatrix(), o); });
      },
      "q"_a, "R (..., 3, 3) with v_earth = R v_body for q_earth_body (..., 4) [w x y z].");
  m.def(
      "matrix_to_quat",
      [](py::handle R) {
        return rowMap(R, "R", {3, 3}, {4},
                      [](auto i, auto o) { qOut(orient::canonical(Quatd(mIn(i)).normalized()), o); });
      },
      "R"_a, "Unit quaternion(s) [w x y z] (w >= 0) of rotation matrix(es) (..., 3, 3).");
  m.def(
      "quat_to_euler",
      [](py::handle q, bool degrees) {
        const double s = degrees ? kRad2Deg : 1.0;
        return rowMap(q, "q", {4}, {3}, [s](auto i, auto o) { vOut(orient::quatToEuler(qIn(i)) * s, o); });
      },
      "q"_a, "degrees"_a = false,
      "Roll, pitch, yaw (..., 3) of q_earth_body (..., 4) [w x y z]: intrinsic ZYX, R = Rz(yaw) Ry(pitch) "
      "Rx(roll); rad unless degrees=True. In ENU, yaw = 0 when the sensor's y axis points north.");
  m.def(
      "euler_to_quat",
      [](py::handle rpy, bool degrees) {
        const double s = degrees ? kDeg2Rad : 1.0;
        return rowMap(rpy, "rpy", {3}, {4},
                      [s](auto i, auto o) { qOut(orient::eulerToQuat(Vec3d(vIn(i) * s)), o); });
      },
      "rpy"_a, "degrees"_a = false,
      "Quaternion(s) [w x y z] (..., 4) from roll, pitch, yaw (..., 3) (intrinsic ZYX; rad unless "
      "degrees=True).");
  m.def(
      "quat_multiply",
      [](py::handle p, py::handle q) {
        return rowMap2(p, q, "p", "q", 4, 4, {4}, [](auto a, auto b, auto o) { qOut(qIn(a) * qIn(b), o); });
      },
      "p"_a, "q"_a,
      "Hamilton product p ⊗ q of [w x y z] quaternions (..., 4); one side may be a single quaternion.");
  m.def(
      "quat_conj",
      [](py::handle q) {
        return rowMap(q, "q", {4}, {4}, [](auto i, auto o) { qOut(qIn(i).conjugate(), o); });
      },
      "q"_a, "Conjugate [w -x -y -z] (the inverse of a unit quaternion).");
  m.def(
      "quat_rotate",
      [](py::handle q, py::handle v) {
        return rowMap2(q, v, "q", "v", 4, 3, {3},
                       [](auto a, auto b, auto o) { vOut(qIn(a).normalized() * vIn(b), o); });
      },
      "q"_a, "v"_a, "q ⊗ v ⊗ q*: v_body (..., 3) rotated into the earth frame by q_earth_body (..., 4).");
  m.def(
      "angle_between",
      [](py::handle a, py::handle b) {
        return rowMap2(a, b, "a", "b", 4, 4, {},
                       [](auto x, auto y, auto o) { *o = orient::angleBetween(qIn(x), qIn(y)); });
      },
      "a"_a, "b"_a, "Angle [rad] in [0, π] of the rotation between orientations a and b (..., 4).");
  m.def(
      "enu_to_ned_quat",
      [](py::handle q) {
        return rowMap(q, "q", {4}, {4},
                      [](auto i, auto o) { qOut(orient::canonical(orient::enuToNed(qIn(i))), o); });
      },
      "q"_a, "Re-express sensor-to-ENU orientation(s) as sensor-to-NED (w >= 0).");
  m.def(
      "ned_to_enu_quat",
      [](py::handle q) {
        return rowMap(q, "q", {4}, {4},
                      [](auto i, auto o) { qOut(orient::canonical(orient::nedToEnu(qIn(i))), o); });
      },
      "q"_a, "Re-express sensor-to-NED orientation(s) as sensor-to-ENU (w >= 0).");
  m.def(
      "enu_to_ned_vec",
      [](py::handle v) {
        return rowMap(v, "v", {3}, {3}, [](auto i, auto o) { vOut(orient::enuToNed(vIn(i)), o); });
      },
      "v"_a,
      "ENU vector(s) (..., 3) in NED coordinates (x_ned = y_enu, y_ned = x_enu, z_ned = -z_enu); an "
      "involution.");
  m.def(
      "skew",
      [](py::handle v) {
        return rowMap(v, "v", {3}, {3, 3}, [](auto i, auto o) { mOut(orient::skew(vIn(i)), o); });
      },
      "v"_a, "Cross-product matrix [v×] (..., 3, 3): skew(u) @ w = u × w.");
}

// ---- readers ------------------------------------------------------------------------------------

std::string columnSpec(py::handle columns) {
  if (columns.is_none()) return {};
  if (py::isinstance<py::str>(columns)) return columns.cast<std::string>();
  if (py::isinstance<py::dict>(columns)) {
    std::string spec;
    for (auto item : columns.cast<py::dict>()) {
      if (!spec.empty()) spec.append(",");
      spec.append(py::str(item.first).cast<std::string>())
          .append("=")
          .append(py::str(item.second).cast<std::string>());
    }
    return spec;
  }
  throw py::type_error("columns must be None, a str 'gyr_x=GyroX,...' or a dict {'gyr_x': 'GyroX', ...}");
}

py::dict readCsv(const std::string& path, py::handle columns, const std::string& gyr_unit,
                 const std::string& acc_unit, const std::string& mag_unit, const std::string& time_unit,
                 std::optional<double> rate, std::optional<std::string> delimiter, bool require_mag) {
  orient::CsvReadOptions o;
  o.columns = orient::parseColumnMap(columnSpec(columns));
  o.gyr_unit = orient::parseGyrUnit(gyr_unit);
  o.acc_unit = orient::parseAccUnit(acc_unit);
  o.mag_unit = orient::parseMagUnit(mag_unit);
  o.time_unit = orient::parseTimeUnit(time_unit);
  if (rate) o.rate_hz = checkRate(*rate);
  if (delimiter) {
    if (delimiter->size() != 1)
      throw py::value_error("delimiter must be one character, got '" + *delimiter + "'");
    o.delimiter = (*delimiter)[0];
  }
  o.require_mag = require_mag;
  std::vector<double> t, gyr, acc, mag;
  bool has_mag = false;
  {
    py::gil_scoped_release release;
    orient::CsvImuReader reader(path, o);
    has_mag = reader.hasMag();
    orient::ImuSample s;
    while (reader.next(s)) {
      t.push_back(s.t);
      gyr.insert(gyr.end(), s.gyr_body.data(), s.gyr_body.data() + 3);
      acc.insert(acc.end(), s.acc_body.data(), s.acc_body.data() + 3);
      if (has_mag) mag.insert(mag.end(), s.mag_body.data(), s.mag_body.data() + 3);
    }
  }
  const auto n = static_cast<py::ssize_t>(t.size());
  py::dict d("t"_a = adopt(std::move(t), {n}), "gyr"_a = adopt(std::move(gyr), {n, 3}),
             "acc"_a = adopt(std::move(acc), {n, 3}));
  if (has_mag) d["mag"] = adopt(std::move(mag), {n, 3});
  return d;
}

py::dict readBroadPy(const std::string& path) {
  orient::BroadTrial tr;
  {
    py::gil_scoped_release release;
    tr = orient::readBroad(path);
  }
  const auto n = static_cast<py::ssize_t>(tr.size());
  py::array_t<double> t(n);
  for (py::ssize_t i = 0; i < n; ++i) t.mutable_data()[i] = static_cast<double>(i) / tr.sampling_rate;
  py::array_t<bool> movement(n);
  for (py::ssize_t i = 0; i < n; ++i)
    movement.mutable_data()[i] = tr.movement[static_cast<std::size_t>(i)] != 0;
  py::dict d("t"_a = t, "gyr"_a = rowMajorCopy(tr.imu_gyr), "acc"_a = rowMajorCopy(tr.imu_acc),
             "mag"_a = rowMajorCopy(tr.imu_mag), "opt_quat"_a = rowMajorCopy(tr.opt_quat),
             "movement"_a = movement, "sampling_rate"_a = tr.sampling_rate, "info"_a = tr.info);
  if (tr.has_opt_pos) d["opt_pos"] = rowMajorCopy(tr.opt_pos);
  return d;
}

// ---- metrics ---------------------------------------------------------------------------------------

py::dict errorsPy(py::handle q_est, py::handle q_ref) {
  ArrIn e = ArrIn::ensure(q_est), r = ArrIn::ensure(q_ref);
  if (!e || !r) {
    PyErr_Clear();
    throw py::type_error("q_est and q_ref must be array-like (N, 4) [w x y z]");
  }
  if (e.ndim() != 2 || e.shape(1) != 4)
    throw py::value_error("q_est must have shape (N, 4), got " + shapeString(e));
  if (r.ndim() != 2 || r.shape(1) != 4)
    throw py::value_error("q_ref must have shape (N, 4), got " + shapeString(r));
  if (e.shape(0) != r.shape(0))
    throw py::value_error("q_est " + shapeString(e) + " and q_ref " + shapeString(r) + " differ in length");
  using MapX4 = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>>;
  const MapX4 me(e.data(), e.shape(0), 4), mr(r.data(), r.shape(0), 4);
  orient::ErrorSeries s;
  {
    py::gil_scoped_release release;
    const Eigen::MatrixXd ce = me, cr = mr;
    s = orient::computeErrors(ce, cr);
  }
  const auto n = static_cast<py::ssize_t>(s.size());
  return py::dict("total_deg"_a = adopt(std::move(s.total_deg), {n}),
                  "heading_deg"_a = adopt(std::move(s.heading_deg), {n}),
                  "inclination_deg"_a = adopt(std::move(s.inclination_deg), {n}));
}

std::vector<double> seriesOf(const py::dict& errors, const char* key) {
  if (!errors.contains(key)) throw py::key_error(std::string("errors dict lacks '") + key + "'");
  ArrIn a = ArrIn::ensure(errors[key]);
  if (!a || a.ndim() != 1) {
    PyErr_Clear();
    throw py::value_error(std::string("errors['") + key + "'] must be a 1-D array");
  }
  return std::vector<double>(a.data(), a.data() + a.size());
}

py::dict rmseDict(const orient::Rmse& r) {
  return py::dict("total_deg"_a = r.total_deg, "heading_deg"_a = r.heading_deg,
                  "inclination_deg"_a = r.inclination_deg, "n"_a = r.n);
}

py::dict rmsePy(const py::dict& errors, py::handle mask) {
  orient::ErrorSeries s;
  s.total_deg = seriesOf(errors, "total_deg");
  s.heading_deg = seriesOf(errors, "heading_deg");
  s.inclination_deg = seriesOf(errors, "inclination_deg");
  if (s.heading_deg.size() != s.size() || s.inclination_deg.size() != s.size())
    throw py::value_error("the three error series differ in length");
  if (mask.is_none()) return rmseDict(orient::rmse(s));
  py::array m = py::array::ensure(mask);
  if (!m || m.ndim() != 1) {
    PyErr_Clear();
    throw py::type_error("mask must be a 1-D array of bool / 0-1 values");
  }
  if (static_cast<std::size_t>(m.size()) != s.size())
    throw py::value_error("mask has " + std::to_string(m.size()) + " values, errors have " +
                          std::to_string(s.size()));
  auto mb = py::array_t<std::uint8_t, py::array::forcecast>::ensure(m.attr("astype")("bool"));
  std::vector<std::uint8_t> bytes(mb.data(), mb.data() + mb.size());
  return rmseDict(orient::rmse(s, std::span<const std::uint8_t>(bytes)));
}

py::dict groupMeansPy(const std::string& trials_json, const py::dict& per_trial) {
  std::map<std::string, orient::Rmse> in;
  for (auto item : per_trial) {
    const auto r = item.second.cast<py::dict>();
    orient::Rmse x;
    x.total_deg = r["total_deg"].cast<double>();
    x.heading_deg = r["heading_deg"].cast<double>();
    x.inclination_deg = r["inclination_deg"].cast<double>();
    x.n = r.contains("n") ? r["n"].cast<std::size_t>() : 1;
    in[item.first.cast<std::string>()] = x;
  }
  const auto g = orient::groupMeans(std::filesystem::path(trials_json), in);
  py::dict out;
  for (const auto& [name, v] : g) {
    out[name.c_str()] = py::dict("total_deg"_a = v.total_deg, "heading_deg"_a = v.heading_deg,
                                 "inclination_deg"_a = v.inclination_deg, "count"_a = v.count);
  }
  return out;
}

// ---- simulator ---------------------------------------------------------------------------------------

void applySimOverride(orient::SimConfig& c, const std::string& k, py::handle v) {
  auto num = [&](double& f) { f = v.cast<double>(); };
  if (k == "rate" || k == "rate_hz") return num(c.rate_hz);
  if (k == "duration") return num(c.duration);
  if (k == "seed") {
    c.seed = v.cast<std::uint64_t>();
    return;
  }
  if (k == "max_rate_dps") return num(c.max_rate_dps);
  if (k == "still_start") return num(c.still_start);
  if (k == "rest_every") return num(c.rest_every);
  if (k == "rest_duration") return num(c.rest_duration);
  if (k == "random_initial") {
    c.random_initial = v.cast<bool>();
    return;
  }
  if (k == "gyr_bias") {
    c.gyr_bias = vec3(v, "gyr_bias");
    return;
  }
  if (k == "gyr_bias_rw") return num(c.gyr_bias_rw);
  if (k == "gyr_noise") return num(c.gyr_noise);
  if (k == "acc_bias") {
    c.acc_bias = vec3(v, "acc_bias");
    return;
  }
  if (k == "acc_bias_rw") return num(c.acc_bias_rw);
  if (k == "acc_noise") return num(c.acc_noise);
  if (k == "gravity") return num(c.gravity);
  if (k == "mag_bias") {
    c.mag_bias = vec3(v, "mag_bias");
    return;
  }
  if (k == "mag_bias_rw") return num(c.mag_bias_rw);
  if (k == "mag_noise") return num(c.mag_noise);
  if (k == "field_norm") return num(c.field_norm);
  if (k == "dip_deg") return num(c.dip_deg);
  throw py::type_error(
      "simulate() got an unexpected keyword argument '" + k +
      "'; valid: duration, seed, rate, max_rate_dps, still_start, rest_every, rest_duration, random_initial, "
      "gyr_bias, gyr_bias_rw, gyr_noise, acc_bias, acc_bias_rw, acc_noise, gravity, mag_bias, mag_bias_rw, "
      "mag_noise, field_norm, dip_deg");
}

py::dict simulatePy(const std::string& scenario, const py::kwargs& kw) {
  orient::SimConfig c = orient::simScenario(scenario);
  for (auto item : kw) {
    if (item.second.is_none()) continue;
    applySimOverride(c, item.first.cast<std::string>(), item.second);
  }
  orient::SimResult r;
  {
    py::gil_scoped_release release;
    r = orient::simulate(c);
  }
  const auto n = static_cast<py::ssize_t>(r.imu.size());
  std::vector<double> t(n), gyr(3 * n), acc(3 * n), mag(3 * n);
  std::vector<double> tq(4 * n), tr(3 * n), tbg(3 * n), tba(3 * n), tbm(3 * n), tla(3 * n), tmd(3 * n);
  std::vector<std::uint8_t> still(n);
  for (py::ssize_t i = 0; i < n; ++i) {
    const auto& s = r.imu[static_cast<std::size_t>(i)];
    const auto& x = r.truth[static_cast<std::size_t>(i)];
    t[i] = s.t;
    vOut(s.gyr_body, &gyr[3 * i]);
    vOut(s.acc_body, &acc[3 * i]);
    vOut(s.mag_body, &mag[3 * i]);
    qOut(orient::canonical(x.q_earth_body), &tq[4 * i]);
    vOut(x.rate_body, &tr[3 * i]);
    vOut(x.bias_gyr, &tbg[3 * i]);
    vOut(x.bias_acc, &tba[3 * i]);
    vOut(x.bias_mag, &tbm[3 * i]);
    vOut(x.lin_acc_body, &tla[3 * i]);
    vOut(x.mag_dist_body, &tmd[3 * i]);
    still[i] = x.still ? 1 : 0;
  }
  py::dict truth("quat"_a = adopt(std::move(tq), {n, 4}), "rate"_a = adopt(std::move(tr), {n, 3}),
                 "bias_gyr"_a = adopt(std::move(tbg), {n, 3}), "bias_acc"_a = adopt(std::move(tba), {n, 3}),
                 "bias_mag"_a = adopt(std::move(tbm), {n, 3}), "lin_acc"_a = adopt(std::move(tla), {n, 3}),
                 "mag_dist"_a = adopt(std::move(tmd), {n, 3}),
                 "still"_a = adopt(std::move(still), {n}).attr("astype")("bool"));
  return py::dict("t"_a = adopt(std::move(t), {n}), "gyr"_a = adopt(std::move(gyr), {n, 3}),
                  "acc"_a = adopt(std::move(acc), {n, 3}), "mag"_a = adopt(std::move(mag), {n, 3}),
                  "truth"_a = truth, "rate"_a = c.rate_hz, "scenario"_a = scenario);
}

// ---- analysis --------------------------------------------------------------------------------------

py::tuple welchPy(py::handle x, double fs, std::size_t segment_length, double overlap,
                  const std::string& window, bool detrend) {
  ArrIn a = ArrIn::ensure(x);
  if (!a || a.ndim() != 1) {
    PyErr_Clear();
    throw py::value_error("x must be a 1-D array of samples");
  }
  orient::WelchOptions o;
  o.segment_length = segment_length;
  o.overlap = overlap;
  o.detrend_mean = detrend;
  if (window == "hann") {
    o.window = orient::Window::Hann;
  } else if (window == "hamming") {
    o.window = orient::Window::Hamming;
  } else if (window == "blackman") {
    o.window = orient::Window::Blackman;
  } else if (window == "rectangular" || window == "boxcar") {
    o.window = orient::Window::Rectangular;
  } else {
    throw py::value_error("window must be 'hann', 'hamming', 'blackman' or 'rectangular', got '" + window +
                          "'");
  }
  orient::Psd p;
  {
    py::gil_scoped_release release;
    p = orient::welchPsd(std::span<const double>(a.data(), static_cast<std::size_t>(a.size())), fs, o);
  }
  const auto nf = static_cast<py::ssize_t>(p.freq_hz.size());
  return py::make_tuple(adopt(std::move(p.freq_hz), {nf}), adopt(std::move(p.density), {nf}));
}

}  // namespace

PYBIND11_MODULE(_orient, m) {
  m.doc() =
      "orient: IMU orientation estimation (AHRS). Quaternions [w x y z] Hamilton, sensor-to-earth; earth "
      "frame "
      "ENU by default; SI units (s, rad/s, m/s², µT).";
  m.attr("__version__") = orient::kVersion;  // project(orient VERSION ...) in CMakeLists.txt

  // Exceptions: orient.Error, and UsageError/DataError (also ValueError), IoError (also OSError).
  g_error = makeExceptionType(m, "Error", py::make_tuple(py::handle(PyExc_Exception)),
                              "Base class of orient's errors.");
  g_usage_error = makeExceptionType(m, "UsageError", py::make_tuple(g_error, py::handle(PyExc_ValueError)),
                                    "Bad option or parameter value.");
  g_data_error =
      makeExceptionType(m, "DataError", py::make_tuple(g_error, py::handle(PyExc_ValueError)),
                        "Input readable but its content is wrong (attributes file, line, column).");
  g_io_error = makeExceptionType(m, "IoError", py::make_tuple(g_error, py::handle(PyExc_OSError)),
                                 "File missing, unreadable or not writable (attribute file).");
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const orient::DataError& e) {
      raiseWith(g_data_error, e.what(),
                py::dict("file"_a = e.file(), "line"_a = e.line(), "column"_a = e.column(),
                         "column_name"_a = e.column_name(), "message"_a = e.message(),
                         "exit_code"_a = e.exit_code()));
    } catch (const orient::IoError& e) {
      raiseWith(g_io_error, e.what(), py::dict("file"_a = e.file(), "exit_code"_a = e.exit_code()));
    } catch (const orient::UsageError& e) {
      raiseWith(g_usage_error, e.what(), py::dict("exit_code"_a = e.exit_code()));
    } catch (const orient::Error& e) {
      raiseWith(g_error, e.what(), py::dict("exit_code"_a = e.exit_code()));
    }
  });

  // ---- Ekf21 ----
  py::class_<PyPaper21> p21(
      m, "Paper21",
      R"doc(The paper's full 21-state EKF (omega, a, m as states, the gyroscope as a measurement).

Paper21(rate, **params): the keyword arguments set any field of Ekf21Params (the shared ones:
frame, gravity, initialisation, gates) and the p21_* noise parameters of Paper21Params, in SI units;
Paper21.param_info() lists the p21_* ones. docs/paper21.md describes the model; Ekf21 (the compact
model) is the default filter and scores better on BROAD.
)doc");
  p21.def(py::init([](double rate, const py::kwargs& kw) {
            orient::Ekf21Params p;
            orient::Paper21Params q;
            for (auto item : kw) {
              const std::string name = item.first.cast<std::string>();
              if (name.rfind("p21_", 0) == 0) {
                applyParam(q, "Paper21", name, item.second);
              } else {
                applyParam(p, "Paper21", name, item.second);
              }
            }
            p.model = orient::Ekf21Model::Paper21;
            return std::make_unique<PyPaper21>(p, q, checkRate(rate));
          }),
          "rate"_a);
  p21.def(
      "update",
      [](PyPaper21& self, py::handle gyr, py::handle acc, py::handle mag, py::object dt) {
        const Vec3d g = vec3(gyr, "gyr"), a = vec3(acc, "acc");
        const double h = sampleDt(self.rate, dt);
        std::lock_guard<std::mutex> lock(self.mu);
        if (mag.is_none()) return self.f.update(g, a, h);
        return self.f.update(g, a, vec3(mag, "mag"), h);
      },
      "gyr"_a, "acc"_a, "mag"_a = py::none(), "dt"_a = py::none(),
      "One sample: gyr [rad/s], acc [m/s²], mag [µT] (None: 6D), sensor frame; dt [s] defaults to 1/rate. "
      "Returns the sample's flags.");
  p21.def("update_batch", &paper21Batch, "gyr"_a, "acc"_a, "mag"_a = py::none(), "t"_a = py::none(),
          "As Ekf21.update_batch (without masks or smoothing): (N,3) inputs, optional time stamps t; returns "
          "quat, euler_deg, rate, lin_acc, field, bias_gyr, bias_acc, bias_mag (N,·) and flags (N,).");
  p21.def_property_readonly(
      "params",
      [](PyPaper21& self) {
        py::dict d = paramsDict(self.f.params());
        for (auto item : paramsDict(self.f.params21())) d[item.first] = item.second;
        return d;
      },
      "Current parameters (the shared Ekf21Params and the p21_* ones) as a dict.");
  bindEkfCommon(p21);
  p21.def_static("param_info", &paramInfoList<orient::Paper21Params>,
                 "Name, unit, description, default and range of every p21_* parameter.");
  p21.def_property_readonly(
      "field", [](PyPaper21& self) { return toNumpy(self.f.field()); }, "m [µT], sensor frame.");
  p21.def_property_readonly(
      "mag_bias", [](PyPaper21& self) { return toNumpy(self.f.magBias()); }, "x_m [µT].");

  py::class_<orient::Ekf21State<double>>(m, "Ekf21State",
                                         "Opaque snapshot of an Ekf21's state (get_state() / set_state()).")
      .def_property_readonly(
          "q_earth_body", [](const orient::Ekf21State<double>& s) { return quatToNumpy(s.q_earth_body); },
          "Linearisation point q̃ [w x y z], sensor-to-ENU.")
      .def_property_readonly(
          "bias_gyr", [](const orient::Ekf21State<double>& s) { return toNumpy(s.bias_gyr); }, "x_g [rad/s]")
      .def_property_readonly(
          "bias_acc", [](const orient::Ekf21State<double>& s) { return toNumpy(s.bias_acc); }, "x_a [m/s²]")
      .def_property_readonly(
          "bias_mag", [](const orient::Ekf21State<double>& s) { return toNumpy(s.bias_mag); }, "x_m [µT]")
      .def_property_readonly(
          "P", [](const orient::Ekf21State<double>& s) { return matToNumpy(s.P); },
          "14×14 covariance of [η, x_g, x_a, x_m, m_N, m_U].")
      .def_readonly("samples", &orient::Ekf21State<double>::samples,
                    "Samples processed (including rejected).")
      .def_readonly("initialised", &orient::Ekf21State<double>::initialised)
      .def("__copy__", [](const orient::Ekf21State<double>& s) { return s; })
      .def("__deepcopy__", [](const orient::Ekf21State<double>& s, py::handle) { return s; });

  py::class_<PyEkf21> ekf(m, "Ekf21",
                          R"doc(The two-step extended Kalman filter of Farahan et al. (Sensors 2022).

Ekf21(rate, **params): rate is the sampling rate [Hz] (dt = 1/rate when no time stamps are given);
keyword arguments set any field of Ekf21Params in SI units (rad, s, m/s², µT; densities per √Hz),
e.g. Ekf21(rate=100, gyr_noise=0.004, frame='ned'). Ekf21.param_info() lists them with units and
ranges. An unknown name raises TypeError; a value out of range raises orient.UsageError.
Orientation outputs are sensor-to-earth, [w x y z], in params['frame'] (ENU by default).
)doc");
  ekf.def(py::init([](double rate, const py::kwargs& kw) {
            orient::Ekf21Params p;
            applyKwargs(p, "Ekf21", kw);
            if (p.model != orient::Ekf21Model::Compact) {
              throw py::value_error("Ekf21 runs model='compact'; for model='paper21' use orient.Paper21");
            }
            return std::make_unique<PyEkf21>(p, checkRate(rate));
          }),
          "rate"_a);
  ekf.def(
      "update",
      [](PyEkf21& self, py::handle gyr, py::handle acc, py::handle mag, py::object dt) {
        const Vec3d g = gyr.is_none() ? Vec3d::Constant(kNaN) : vec3(gyr, "gyr");
        const std::optional<Vec3d> a = acc.is_none() ? std::nullopt : std::optional<Vec3d>(vec3(acc, "acc"));
        const std::optional<Vec3d> m = mag.is_none() ? std::nullopt : std::optional<Vec3d>(vec3(mag, "mag"));
        const double h = sampleDt(self.rate, dt);
        std::lock_guard<std::mutex> lock(self.mu);
        return self.f.update(g, a ? &*a : nullptr, m ? &*m : nullptr, h);
      },
      "gyr"_a, "acc"_a, "mag"_a = py::none(), "dt"_a = py::none(),
      "One sample: gyr [rad/s], acc [m/s²], mag [µT], sensor frame; dt [s] (since the previous gyroscope "
      "sample) defaults to 1/rate. acc or mag None (or NaN): no sample of that sensor now, its correction "
      "is skipped (a slower sensor; mag None on every call = 6D). gyr None (or NaN): a sample of the other "
      "sensors only, used at the next call with a gyroscope reading (dt is carried). Returns the sample's "
      "flags (FLAG_* bit mask).");
  ekf.def(
      "update_batch", &ekfBatch, "gyr"_a, "acc"_a, "mag"_a = py::none(), "t"_a = py::none(),
      "acc_mask"_a = py::none(), "mag_mask"_a = py::none(), py::kw_only(), "smooth"_a = false,
      "smooth_max_records"_a = 0,
      (std::string(kBatchDoc) +
       "acc_mask, mag_mask: None or (N,) booleans, False where the row has no sample of that sensor (its "
       "correction is skipped; NaN rows are absent too). A row whose gyr is NaN holds its acc/mag for the "
       "next row with a gyroscope reading (merge_sensor_streams() builds such rows).\n" +
       "smooth=True: offline smoothing of the whole batch (the filter forward from its current state, "
       "then Rauch-Tung-Striebel backward, docs/ekf21.md): every row also uses the samples after it; the "
       "filter is left in the state after the last sample, as without smoothing. About 0.5 kB of memory "
       "per sample while it runs; with smooth_max_records=K > 0 a longer batch is smoothed by the "
       "checkpointed two-pass scheme instead (a filter snapshot every K samples, K records at a time, "
       "the same result, one more forward pass).\n" +
       "\nReturns {'quat': (N,4) [w x y z], 'euler_deg': (N,3) roll/pitch/yaw [deg], 'rate': (N,3) unbiased "
       "angular rate [rad/s], 'lin_acc': (N,3) [m/s²] gravity removed, 'field': (N,3) [µT], 'bias_gyr' "
       "[rad/s], 'bias_acc' [m/s²], 'bias_mag' [µT] (N,3) sensor frame ('field' and 'bias_mag' NaN on "
       "samples without magnetometer, as in `orient run`), 'flags': (N,) uint32}.")
          .c_str());
  ekf.def(
      "get_state", [](PyEkf21& self) { return self.f.getState(); },
      "Copy of the full state (an Ekf21State).");
  ekf.def(
      "set_state", [](PyEkf21& self, const orient::Ekf21State<double>& s) { self.f.setState(s); }, "state"_a,
      "Restore a state from get_state(); filtering then continues exactly as from that point.");
  bindEkfCommon(ekf);
  ekf.def_property_readonly(
      "params", [](PyEkf21& self) { return paramsDict(self.f.params()); }, "Current parameters as a dict.");
  ekf.def(
      "set_params",
      [](PyEkf21& self, const py::kwargs& kw) {
        orient::Ekf21Params p = self.f.params();
        applyKwargs(p, "Ekf21", kw);
        self.f.setParams(p);
      },
      "Change parameters (keyword arguments as in the constructor); the state is kept.");
  ekf.def_static("param_info", &paramInfoList<orient::Ekf21Params>,
                 "Name, unit, description, default and range of every parameter.");
  ekf.def_property_readonly(
      "euler", [](PyEkf21& self) { return toNumpy(self.f.eulerRad()); },
      "Roll, pitch, yaw [rad] (intrinsic ZYX).");
  ekf.def_property_readonly(
      "rotation_matrix", [](PyEkf21& self) { return matToNumpy(self.f.rotationMatrix()); },
      "R (3×3) with v_earth = R v_body.");
  ekf.def_property_readonly(
      "field", [](PyEkf21& self) { return toNumpy(magOrNan(self, self.f.field())); },
      "m: compensated magnetic field [µT], sensor frame (NaN after a sample without magnetometer).");
  ekf.def_property_readonly(
      "mag_bias", [](PyEkf21& self) { return toNumpy(magOrNan(self, self.f.magBias())); },
      "x_m: magnetometer bias [µT] (NaN after a sample without magnetometer).");
  ekf.def_property_readonly(
      "mag_ref_earth", [](PyEkf21& self) { return toNumpy(self.f.magRefEarth()); },
      "m_n: earth magnetic field [µT], ENU.");
  ekf.def_property_readonly(
      "dip_deg", [](PyEkf21& self) { return self.f.dipDeg(); }, "Magnetic dip δ in use [deg].");
  ekf.def_property_readonly(
      "covariance", [](PyEkf21& self) { return matToNumpy(self.f.covariance()); },
      "14×14 error covariance of [η (rad, earth frame), x_g, x_a, x_m, m_N, m_U].");
  ekf.def_property_readonly(
      "reported_covariance", [](PyEkf21& self) { return matToNumpy(self.f.reportedCovariance()); },
      "covariance with the orientation rows rescaled to the error under the measured noise "
      "(consistent with the defaults; the bias blocks are the filter's own).");
  ekf.def_property_readonly(
      "orientation_covariance", [](PyEkf21& self) { return matToNumpy(self.f.orientationCovariance()); },
      "3×3 covariance of η [rad², earth frame: x, y tilt, z heading], from reported_covariance.");
  ekf.def_property_readonly(
      "nis_acc", [](PyEkf21& self) { return self.f.nisAcc(); }, "NIS of the last accelerometer update.");
  ekf.def_property_readonly(
      "nis_mag", [](PyEkf21& self) { return self.f.nisMag(); }, "NIS of the last magnetometer update.");
  ekf.def_property_readonly(
      "diagnostics",
      [](PyEkf21& self) {
        const auto d = self.f.diagnostics();
        py::dict r;
        r["flags"] = d.flags;
        r["initialising"] = d.initialising;
        r["still"] = d.still;
        r["mag_disturbed"] = d.mag_disturbed;
        r["acc_disturbed"] = d.acc_disturbed;
        r["rejected"] = d.rejected;
        r["reinitialised"] = d.reinitialised;
        r["gyr_saturated"] = d.gyr_saturated;
        r["gap"] = d.gap;
        r["nis_acc"] = d.nis_acc;
        r["nis_mag"] = d.nis_mag;
        r["samples"] = d.samples;
        r["rejected_samples"] = d.rejected_samples;
        r["reinitialisations"] = d.reinitialisations;
        r["still_samples"] = d.still_samples;
        r["mag_disturbed_samples"] = d.mag_disturbed_samples;
        r["acc_disturbed_samples"] = d.acc_disturbed_samples;
        r["gyr_saturated_samples"] = d.gyr_saturated_samples;
        r["gap_samples"] = d.gap_samples;
        return r;
      },
      "The last sample's flags decoded (initialising, still, mag_disturbed, acc_disturbed, rejected, "
      "reinitialised, gyr_saturated, gap), the NIS of the last updates and running counts since reset() "
      "(*_samples, reinitialisations), as a dict.");

  bindBaseline<orient::Madgwick<double>>(
      m, "Madgwick",
      "Madgwick's gradient-descent AHRS (ICORR 2011). Madgwick(rate, beta=0.1): beta [rad/s] is the gain. "
      "Orientation sensor-to-ENU [w x y z]; initialised by TRIAD from the first sample.");
  bindBaseline<orient::Mahony<double>>(
      m, "Mahony",
      "Mahony's explicit complementary filter (IEEE TAC 2008). Mahony(rate, kp=0.5, ki=0.0): kp [rad/s], "
      "ki [rad/s²] (bias learning; 0 = off). Orientation sensor-to-ENU [w x y z].");

  // flags
  m.attr("FLAG_INITIALISING") = py::int_(static_cast<std::uint32_t>(orient::kFlagInitialising));
  m.attr("FLAG_STILL") = py::int_(static_cast<std::uint32_t>(orient::kFlagStill));
  m.attr("FLAG_MAG_DISTURBED") = py::int_(static_cast<std::uint32_t>(orient::kFlagMagDisturbed));
  m.attr("FLAG_ACC_DISTURBED") = py::int_(static_cast<std::uint32_t>(orient::kFlagAccDisturbed));
  m.attr("FLAG_REJECTED") = py::int_(static_cast<std::uint32_t>(orient::kFlagRejected));
  m.attr("FLAG_REINITIALISED") = py::int_(static_cast<std::uint32_t>(orient::kFlagReinitialised));
  m.attr("FLAG_GYR_SATURATED") = py::int_(static_cast<std::uint32_t>(orient::kFlagGyrSaturated));
  m.attr("FLAG_GAP") = py::int_(static_cast<std::uint32_t>(orient::kFlagGap));
  m.attr("FLAG_NO_MAG") = py::int_(static_cast<std::uint32_t>(orient::kFlagNoMag));
  m.attr("FLAG_ACC_SKIPPED") = py::int_(static_cast<std::uint32_t>(orient::kFlagAccSkipped));
  m.attr("FLAG_MAG_INFLATED") = py::int_(static_cast<std::uint32_t>(orient::kFlagMagInflated));
  m.attr("FLAG_ACC_INFLATED") = py::int_(static_cast<std::uint32_t>(orient::kFlagAccInflated));
  m.attr("FLAG_UPDATE_SKIPPED") = py::int_(static_cast<std::uint32_t>(orient::kFlagUpdateSkipped));
  m.attr("FLAG_REST_UPDATE") = py::int_(static_cast<std::uint32_t>(orient::kFlagRestUpdate));
  m.attr("FLAG_MAG_FIT") = py::int_(static_cast<std::uint32_t>(orient::kFlagMagFit));

  bindRotation(m);

  m.def("read_csv", &readCsv, "path"_a, py::kw_only(), "columns"_a = py::none(), "gyr_unit"_a = "rad/s",
        "acc_unit"_a = "m/s2", "mag_unit"_a = "uT", "time_unit"_a = "s", "rate"_a = py::none(),
        "delimiter"_a = py::none(), "require_mag"_a = false,
        R"doc(Read an IMU CSV file (header t,gx,gy,gz,ax,ay,az[,mx,my,mz] by default) into SI arrays.

columns: None, 'gyr_x=GyroX,...' or {'gyr_x': 'GyroX', ...} (logical names t, gyr_x..mag_z).
gyr_unit 'rad/s'|'deg/s'; acc_unit 'm/s2'|'g'; mag_unit 'uT'|'nT'|'gauss'|'mG'; time_unit 's'|'ms'|'us'|'ns';
rate: Hz, when the file has no time column (t_i = i / rate); delimiter: detected unless given.
Returns {'t': (N,) [s], 'gyr': (N,3) [rad/s], 'acc': (N,3) [m/s²], 'mag': (N,3) [µT] (only when present)},
sensor frame. Raises orient.DataError (with file/line/column) or orient.IoError.)doc");
  m.def(
      "merge_sensor_streams",
      [](py::handle gyr_t, py::handle gyr, py::handle acc_t, py::handle acc, py::handle mag_t,
         py::handle mag) {
        const auto readings = [](py::handle t, py::handle v, const char* tn, const char* vn) {
          const ArrC ta = strictArray(t, tn, 0, -1);
          const ArrC va = strictArray(v, vn, 3, ta.shape(0));
          std::vector<orient::SensorReading> r(static_cast<std::size_t>(ta.shape(0)));
          for (std::size_t i = 0; i < r.size(); ++i)
            r[i] = {ta.data()[i], Vec3d(va.data()[3 * i], va.data()[3 * i + 1], va.data()[3 * i + 2])};
          return r;
        };
        const auto g = readings(gyr_t, gyr, "gyr_t", "gyr");
        const auto a = readings(acc_t, acc, "acc_t", "acc");
        if (mag_t.is_none() != mag.is_none()) throw py::value_error("mag_t and mag: give both or neither");
        const auto m =
            mag.is_none() ? std::vector<orient::SensorReading>{} : readings(mag_t, mag, "mag_t", "mag");
        const std::vector<orient::ImuSample> merged = orient::mergeSensorStreams(g, a, m);
        const std::size_t n = merged.size();
        std::vector<double> t(n), gv(3 * n), av(3 * n), mv(3 * n, 0.0);
        for (std::size_t i = 0; i < n; ++i) {
          t[i] = merged[i].t;
          vOut(merged[i].gyr_body, &gv[3 * i]);
          vOut(merged[i].acc_body, &av[3 * i]);
          vOut(merged[i].mag_body, &mv[3 * i]);
        }
        const auto sn = static_cast<py::ssize_t>(n);
        py::dict d("t"_a = adopt(std::move(t), {sn}), "gyr"_a = adopt(std::move(gv), {sn, 3}),
                   "acc"_a = adopt(std::move(av), {sn, 3}));
        if (!m.empty()) d["mag"] = adopt(std::move(mv), {sn, 3});
        return d;
      },
      "gyr_t"_a, "gyr"_a, "acc_t"_a, "acc"_a, "mag_t"_a = py::none(), "mag"_a = py::none(),
      R"doc(Merge sensors sampled at their own times into rows for Ekf21.update_batch.

gyr_t, acc_t, mag_t: (N_k,) float64 increasing time stamps [s] of each sensor; gyr, acc, mag: (N_k, 3)
float64 readings (rad/s, m/s², µT). Returns {'t': (M,), 'gyr', 'acc'[, 'mag']: (M, 3)}: one row per
distinct time stamp of any sensor, NaN where that sensor has no reading then. Ekf21.update_batch(gyr,
acc, mag, t) uses the accelerometer / magnetometer readings of a row without a gyroscope reading at
the next row with one (sample-and-hold, no interpolation); select the rows with a gyroscope reading
(numpy.isfinite(gyr).all(axis=1)) for one estimate per gyroscope sample. Raises orient.DataError for
a non-finite or non-increasing time stamp.)doc");
  m.def("read_broad", &readBroadPy, "path"_a,
        R"doc(Read a BROAD trial (HDF5; Laidig et al. 2021).

Returns {'t': (N,) i/sampling_rate [s], 'gyr' [rad/s], 'acc' [m/s²], 'mag' [µT] (N,3) sensor frame,
'opt_quat': (N,4) reference q_enu_body [w x y z] (NaN rows where the markers were lost), 'opt_pos' (N,3) [m]
(if present), 'movement': (N,) bool (samples used by the metrics), 'sampling_rate' [Hz], 'info' str}.)doc");

  m.def(
      "errors", &errorsPy, "q_est"_a, "q_ref"_a,
      "BROAD error angles of q_est against q_ref ((N,4) [w x y z] each, sensor-to-earth): e = q_est ⊗ "
      "q_ref*; "
      "returns {'total_deg', 'heading_deg', 'inclination_deg'}: (N,) [deg], NaN where either input is NaN.");
  m.def("rmse", &rmsePy, "errors"_a, "mask"_a = py::none(),
        "RMSE [deg] of an errors() dict over the samples where mask (N,) is true (all when None) and the "
        "error is "
        "finite; returns {'total_deg', 'heading_deg', 'inclination_deg', 'n'}.");
  m.def("group_means", &groupMeansPy, "trials_json"_a, "per_trial"_a,
        "BROAD per-group means of per-trial RMSE dicts (per_trial: {trial name: rmse dict}), using "
        "trials.json.");

  m.def(
      "simulate", &simulatePy, "scenario"_a = "brisk",
      R"doc(Simulate a 9-axis IMU with known truth: simulate(scenario='brisk', duration=None, seed=None, rate=None, **config).

scenario: one of sim_scenario_names() ('still', 'slow', 'brisk', 'magdist', 'shaking'). Keyword overrides
(None = scenario value): duration [s], seed, rate [Hz], max_rate_dps, still_start, rest_every, rest_duration,
random_initial, gyr_bias (3,) [rad/s], gyr_bias_rw, gyr_noise, acc_bias (3,) [m/s²], acc_bias_rw, acc_noise,
gravity, mag_bias (3,) [µT], mag_bias_rw, mag_noise, field_norm [µT], dip_deg.
Returns {'t' (N,), 'gyr', 'acc', 'mag' (N,3) sensor frame, SI, 'rate' [Hz], 'scenario', 'truth': {'quat' (N,4)
sensor-to-ENU [w x y z], 'rate' [rad/s], 'bias_gyr', 'bias_acc', 'bias_mag', 'lin_acc' [m/s²], 'mag_dist' [µT]
(N,3) sensor frame, 'still' (N,) bool}}.)doc");
  m.def("sim_scenario_names", &orient::simScenarioNames, "Names accepted by simulate().");

  m.def("welch_psd", &welchPy, "x"_a, "fs"_a, py::kw_only(), "segment_length"_a = 1024, "overlap"_a = 0.5,
        "window"_a = "hann", "detrend"_a = true,
        "Welch one-sided PSD of x (N,) sampled at fs [Hz]: returns (freq [Hz], density [unit²/Hz]); windows "
        "with "
        "non-finite samples are skipped.");
}
