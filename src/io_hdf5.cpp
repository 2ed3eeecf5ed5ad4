// orient — BROAD trial reader on the HDF5 C API (private dependency; nothing of HDF5 in the headers).
#include <hdf5.h>

#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <optional>

#include "broad_detail.hpp"
#include "orient/broad.hpp"

namespace orient {

namespace {

/// Owns an hid_t and closes it with the matching H5*close function.
class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle() = default;
  Handle(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  ~Handle() { reset(); }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  Handle(Handle&& o) noexcept : id_(o.id_), closer_(o.closer_) { o.id_ = H5I_INVALID_HID; }
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) {
      reset();
      id_ = o.id_;
      closer_ = o.closer_;
      o.id_ = H5I_INVALID_HID;
    }
    return *this;
  }
  [[nodiscard]] hid_t get() const noexcept { return id_; }
  [[nodiscard]] bool valid() const noexcept { return id_ >= 0; }
  void reset() noexcept {
    if (id_ >= 0 && closer_ != nullptr) closer_(id_);
    id_ = H5I_INVALID_HID;
  }

 private:
  hid_t id_ = H5I_INVALID_HID;
  Closer closer_ = nullptr;
};

/// Silences HDF5's automatic error printing for its lifetime and restores the previous handler.
class QuietHdf5 {
 public:
  QuietHdf5() {
    H5Eget_auto2(H5E_DEFAULT, &func_, &data_);
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~QuietHdf5() { H5Eset_auto2(H5E_DEFAULT, func_, data_); }
  QuietHdf5(const QuietHdf5&) = delete;
  QuietHdf5& operator=(const QuietHdf5&) = delete;

 private:
  H5E_auto2_t func_ = nullptr;
  void* data_ = nullptr;
};

std::string shapeString(const std::vector<hsize_t>& dims) {
  std::string s = "(";
  for (std::size_t i = 0; i < dims.size(); ++i) {
    if (i > 0) s += ", ";
    s += std::to_string(dims[i]);
  }
  if (dims.size() == 1) s += ",";
  return s + ")";
}

class BroadFile {
 public:
  explicit BroadFile(const std::string& path) : path_(path) {
    namespace fs = std::filesystem;
    std::error_code ec;
    const fs::file_status st = fs::status(path, ec);
    if (!fs::exists(st)) throw IoError(path, "no such file");
    if (fs::is_directory(st)) throw IoError(path, "is a directory, expected an HDF5 file");
    if (std::FILE* f = std::fopen(path.c_str(), "rb"); f == nullptr) {
      const int err = errno;
      throw IoError(path, std::string("cannot open for reading: ") + std::strerror(err));
    } else {
      std::fclose(f);
    }
    if (H5Fis_hdf5(path.c_str()) <= 0)
      throw DataError(path, "not an HDF5 file (expected a BROAD trial .hdf5 file)");
    file_ = Handle(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
    if (!file_.valid()) throw DataError(path, "cannot open as HDF5 (corrupt or unsupported file)");
  }

  [[nodiscard]] const std::string& path() const noexcept { return path_; }

  [[nodiscard]] bool hasDataset(const char* name) const {
    return H5Lexists(file_.get(), name, H5P_DEFAULT) > 0 &&
           H5Oexists_by_name(file_.get(), name, H5P_DEFAULT) > 0;
  }

  /// The dataset `name`, checked to hold doubles with shape (n, cols) (n = npos: any, set on return)
  /// and storage for all of them.
  [[nodiscard]] Handle openMatrix(const char* name, std::size_t& n, int cols) const {
    Handle ds = openDataset(name);
    const std::vector<hsize_t> dims = datasetDims(ds, name);
    // (built with append: operator+ chains trigger a false -Wrestrict in GCC 12's libstdc++)
    std::string expected = "(";
    expected.append(n == npos ? std::string("N") : std::to_string(n)).append(", ");
    expected.append(std::to_string(cols)).append(")");
    if (dims.size() != 2 || dims[1] != static_cast<hsize_t>(cols) || (n != npos && dims[0] != n))
      throw DataError(path_, "dataset '" + std::string(name) + "' has shape " + shapeString(dims) +
                                 ", expected " + expected);
    checkNumeric(ds, name);
    n = static_cast<std::size_t>(dims[0]);
    checkStorage(ds, name, static_cast<hsize_t>(n) * static_cast<hsize_t>(cols));
    return ds;
  }

  /// Dataset of doubles with shape (n, cols) (n = npos: any, set on return). Returns row-major values.
  template <int Cols>
  Eigen::Matrix<double, Eigen::Dynamic, Cols, Eigen::RowMajor> readMatrix(const char* name,
                                                                          std::size_t& n) const {
    const Handle ds = openMatrix(name, n, Cols);
    Eigen::Matrix<double, Eigen::Dynamic, Cols, Eigen::RowMajor> m(static_cast<Eigen::Index>(n), Cols);
    if (n > 0 && H5Dread(ds.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, m.data()) < 0)
      throw DataError(path_, "cannot read dataset '" + std::string(name) + "' as float64");
    return m;
  }

  /// The dataset `name` of doubles with shape (n, 3), checked by openMatrix(), opened for
  /// reading rows in blocks (readRows): its chunk cache holds one whole chunk (up to kMaxChunkCache), so
  /// that a compressed chunk is inflated once, not once per block.
  [[nodiscard]] Handle openRows(const char* name, std::size_t& n) const {
    Handle ds = openMatrix(name, n, 3);
    Handle dcpl(H5Dget_create_plist(ds.get()), H5Pclose);
    if (!dcpl.valid() || H5Pget_layout(dcpl.get()) != H5D_CHUNKED) return ds;
    hsize_t chunk[2] = {0, 0};
    Handle t(H5Dget_type(ds.get()), H5Tclose);
    if (H5Pget_chunk(dcpl.get(), 2, chunk) != 2 || !t.valid()) return ds;
    const long double bytes = static_cast<long double>(chunk[0]) * static_cast<long double>(chunk[1]) *
                              static_cast<long double>(H5Tget_size(t.get()));
    if (bytes <= 1024.0L * 1024.0L || bytes > static_cast<long double>(kMaxChunkCache)) return ds;
    Handle dapl(H5Pcreate(H5P_DATASET_ACCESS), H5Pclose);
    if (!dapl.valid() || H5Pset_chunk_cache(dapl.get(), 521, static_cast<std::size_t>(bytes) + 4096, 1.0) < 0)
      return ds;
    // (a dataset open twice is one object with the first open's cache: close it first)
    ds.reset();
    Handle cached(H5Dopen2(file_.get(), name, dapl.get()), H5Dclose);
    return cached.valid() ? std::move(cached) : openDataset(name);
  }

  /// Rows [first, first + count) of a dataset from openRows() as row-major doubles.
  void readRows(const Handle& ds, const char* name, hsize_t first, hsize_t count, double* out) const {
    Handle space(H5Dget_space(ds.get()), H5Sclose);
    const hsize_t start[2] = {first, 0};
    const hsize_t block[2] = {count, 3};
    Handle mem(H5Screate_simple(2, block, nullptr), H5Sclose);
    if (!space.valid() || !mem.valid() ||
        H5Sselect_hyperslab(space.get(), H5S_SELECT_SET, start, nullptr, block, nullptr) < 0 ||
        H5Dread(ds.get(), H5T_NATIVE_DOUBLE, mem.get(), space.get(), H5P_DEFAULT, out) < 0)
      throw DataError(path_, "cannot read dataset '" + std::string(name) + "' as float64");
  }

  /// Dataset of booleans / small integers with shape (n,); values reported as 0/1.
  [[nodiscard]] std::vector<std::uint8_t> readFlags(const char* name, std::size_t n) const {
    Handle ds = openDataset(name);
    const std::vector<hsize_t> dims = datasetDims(ds, name);
    if (dims.size() != 1 || dims[0] != n)
      throw DataError(path_, "dataset '" + std::string(name) + "' has shape " + shapeString(dims) +
                                 ", expected (" + std::to_string(n) + ",)");
    Handle ftype(H5Dget_type(ds.get()), H5Tclose);
    const H5T_class_t cls = H5Tget_class(ftype.get());
    std::vector<std::uint8_t> flags(n, 0);
    if (n == 0) return flags;
    checkStorage(ds, name, static_cast<hsize_t>(n));
    if (cls == H5T_ENUM || cls == H5T_BITFIELD) {
      // h5py stores bool as an enum over int8 {FALSE=0, TRUE=1}: read the raw base integers.
      // A corrupt enum (member count, base type) makes libhdf5 write past its buffers in
      // H5Tget_native_type (valgrind, fuzz input hdf5_libhdf5_segfault_a): check it first.
      if (cls == H5T_ENUM) {
        const int members = H5Tget_nmembers(ftype.get());
        Handle base(H5Tget_super(ftype.get()), H5Tclose);
        if (members < 0 || members > 256 || !base.valid() || H5Tget_class(base.get()) != H5T_INTEGER ||
            !bitsInsideBytes(base.get(), H5T_INTEGER))
          throw DataError(path_, "dataset '" + std::string(name) + "' has a corrupt enumeration type");
      } else if (!bitsInsideBytes(ftype.get(), H5T_BITFIELD)) {
        throw DataError(path_, "dataset '" + std::string(name) + "' has a corrupt bitfield type");
      }
      Handle mtype(H5Tget_native_type(ftype.get(), H5T_DIR_ASCEND), H5Tclose);
      const std::size_t sz = H5Tget_size(mtype.get());
      if (!mtype.valid() || sz == 0 || sz > 8)
        throw DataError(path_, "dataset '" + std::string(name) + "' has an unsupported element type");
      std::vector<unsigned char> raw(n * sz);
      if (H5Dread(ds.get(), mtype.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, raw.data()) < 0)
        throw DataError(path_, "cannot read dataset '" + std::string(name) + "'");
      for (std::size_t i = 0; i < n; ++i) {
        bool any = false;
        for (std::size_t k = 0; k < sz; ++k) any = any || raw[i * sz + k] != 0;
        flags[i] = any ? 1 : 0;
      }
    } else if (cls == H5T_INTEGER || cls == H5T_FLOAT) {
      checkNumeric(ds, name);
      std::vector<double> v(n);
      if (H5Dread(ds.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) < 0)
        throw DataError(path_, "cannot read dataset '" + std::string(name) + "'");
      for (std::size_t i = 0; i < n; ++i) flags[i] = v[i] != 0.0 ? 1 : 0;
    } else {
      throw DataError(path_, "dataset '" + std::string(name) + "' is not boolean/integer");
    }
    return flags;
  }

  [[nodiscard]] double readDoubleAttr(const char* name) const {
    if (H5Aexists(file_.get(), name) <= 0)
      throw DataError(path_, "missing attribute '" + std::string(name) + "'");
    Handle a(H5Aopen(file_.get(), name, H5P_DEFAULT), H5Aclose);
    Handle sp(H5Aget_space(a.get()), H5Sclose);
    if (!a.valid() || !sp.valid() || H5Sget_simple_extent_npoints(sp.get()) != 1)
      throw DataError(path_, "attribute '" + std::string(name) + "' is not a single number");
    Handle t(H5Aget_type(a.get()), H5Tclose);
    const H5T_class_t cls = H5Tget_class(t.get());
    if (cls != H5T_FLOAT && cls != H5T_INTEGER)
      throw DataError(path_, "attribute '" + std::string(name) + "' is not a number");
    double v = 0.0;
    if (H5Aread(a.get(), H5T_NATIVE_DOUBLE, &v) < 0)
      throw DataError(path_, "cannot read attribute '" + std::string(name) + "'");
    return v;
  }

  /// String attribute (variable or fixed length); nullopt when absent or not a string.
  [[nodiscard]] std::optional<std::string> readStringAttr(const char* name) const {
    if (H5Aexists(file_.get(), name) <= 0) return std::nullopt;
    Handle a(H5Aopen(file_.get(), name, H5P_DEFAULT), H5Aclose);
    if (!a.valid()) return std::nullopt;
    Handle ft(H5Aget_type(a.get()), H5Tclose);
    Handle sp(H5Aget_space(a.get()), H5Sclose);
    if (H5Tget_class(ft.get()) != H5T_STRING || H5Sget_simple_extent_npoints(sp.get()) != 1)
      return std::nullopt;
    Handle mt(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_cset(mt.get(), H5Tget_cset(ft.get()));
    if (H5Tis_variable_str(ft.get()) > 0) {
      H5Tset_size(mt.get(), H5T_VARIABLE);
      char* s = nullptr;
      if (H5Aread(a.get(), mt.get(), &s) < 0) return std::nullopt;
      std::string out = s != nullptr ? std::string(s) : std::string();
      if (s != nullptr) H5free_memory(s);
      return out;
    }
    const std::size_t sz = H5Tget_size(ft.get());
    H5Tset_size(mt.get(), sz);
    H5Tset_strpad(mt.get(), H5T_STR_NULLPAD);
    std::string out(sz, '\0');
    if (sz > 0 && H5Aread(a.get(), mt.get(), out.data()) < 0) return std::nullopt;
    while (!out.empty() && (out.back() == '\0' || out.back() == ' ')) out.pop_back();
    return out;
  }

  static constexpr std::size_t npos = static_cast<std::size_t>(-1);
  static constexpr std::size_t kMaxChunkCache = std::size_t{256} << 20;

 private:
  [[nodiscard]] Handle openDataset(const char* name) const {
    if (!hasDataset(name)) throw DataError(path_, "missing dataset '" + std::string(name) + "'");
    Handle ds(H5Dopen2(file_.get(), name, H5P_DEFAULT), H5Dclose);
    if (!ds.valid()) throw DataError(path_, "cannot open dataset '" + std::string(name) + "'");
    return ds;
  }

  [[nodiscard]] std::vector<hsize_t> datasetDims(const Handle& ds, const char* name) const {
    Handle sp(H5Dget_space(ds.get()), H5Sclose);
    const int rank = sp.valid() ? H5Sget_simple_extent_ndims(sp.get()) : -1;
    if (rank < 0) throw DataError(path_, "cannot read the shape of dataset '" + std::string(name) + "'");
    std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
    if (rank > 0) H5Sget_simple_extent_dims(sp.get(), dims.data(), nullptr);
    // A corrupt file can claim any shape: refuse one the file cannot plausibly hold (even
    // compressed 64:1) before allocating for it (found by fuzz_hdf5).
    std::error_code ec;
    const auto file_bytes = static_cast<long double>(std::filesystem::file_size(path_, ec));
    long double elements = 1;
    for (const hsize_t d : dims) elements *= static_cast<long double>(d);
    if (!ec && elements * 8.0L > 64.0L * file_bytes + 1e6L) {
      std::string msg = "dataset '";
      msg.append(name).append("' claims shape ").append(shapeString(dims));
      msg.append(", more data than the file (").append(std::to_string(static_cast<long long>(file_bytes)));
      msg.append(" bytes) can hold: the file is corrupt");
      throw DataError(path_, msg);
    }
    return dims;
  }

  // A compact dataset carries its data in the object header, a contiguous one (once written) in one
  // block: fewer stored bytes than the shape needs is a corrupt file, on which libhdf5 1.10 copies
  // from a null buffer (found by fuzz_hdf5: a segfault in H5Dread). Chunked storage may be sparse
  // (unwritten chunks read as the fill value) and is not checked.
  void checkStorage(const Handle& ds, const char* name, hsize_t elements) const {
    Handle pl(H5Dget_create_plist(ds.get()), H5Pclose);
    Handle t(H5Dget_type(ds.get()), H5Tclose);
    const H5D_layout_t layout = pl.valid() ? H5Pget_layout(pl.get()) : H5D_LAYOUT_ERROR;
    const hsize_t need = elements * static_cast<hsize_t>(t.valid() ? H5Tget_size(t.get()) : 0);
    const hsize_t stored = H5Dget_storage_size(ds.get());
    if (layout == H5D_LAYOUT_ERROR || (layout == H5D_COMPACT && stored < need) ||
        (layout == H5D_CONTIGUOUS && stored != 0 && stored < need)) {
      std::string msg = "dataset '";
      msg.append(name)
          .append("' stores ")
          .append(std::to_string(stored))
          .append(" bytes where its shape needs ");
      msg.append(std::to_string(need)).append(": the file is corrupt");
      throw DataError(path_, msg);
    }
  }

  void checkNumeric(const Handle& ds, const char* name) const {
    Handle t(H5Dget_type(ds.get()), H5Tclose);
    const H5T_class_t cls = H5Tget_class(t.get());
    if (cls != H5T_FLOAT && cls != H5T_INTEGER)
      throw DataError(path_, "dataset '" + std::string(name) + "' is not numeric (expected float64)");
    // A corrupt type can claim elements of gigabytes, which libhdf5 would then try to convert
    // (found by fuzz_hdf5: 15 s and 4 GB for a 4.6 KB file): numbers are at most 8 bytes here.
    const std::size_t size = H5Tget_size(t.get());
    if (size < 1 || size > 8 || H5Tget_precision(t.get()) > 64) {
      std::string msg = "dataset '";
      msg.append(name).append("' has a ").append(std::to_string(size));
      msg.append("-byte number type (expected float64): the file is corrupt or not a BROAD file");
      throw DataError(path_, msg);
    }
    // Its bits must lie inside its bytes: libhdf5's integer/float conversion reads wherever the
    // type says (fuzz_hdf5: a SIGBUS in H5T__bit_copy on an integer type whose bits lie outside).
    if (!bitsInsideBytes(t.get(), cls))
      throw DataError(path_, "dataset '" + std::string(name) +
                                 "' has a number type whose bits lie outside its bytes: the file is corrupt");
  }

  /// An integer / float / bitfield type of 1–8 bytes whose precision, offset (and float fields)
  /// lie inside its bytes.
  static bool bitsInsideBytes(hid_t t, H5T_class_t cls) {
    const std::size_t size = H5Tget_size(t);
    if (size < 1 || size > 8) return false;
    const std::size_t bits = 8 * size;
    const std::size_t precision = H5Tget_precision(t);
    const int offset = H5Tget_offset(t);
    bool ok = precision >= 1 && offset >= 0 && static_cast<std::size_t>(offset) + precision <= bits;
    if (ok && cls == H5T_FLOAT) {
      std::size_t spos = 0, epos = 0, esize = 0, mpos = 0, msize = 0;
      ok = H5Tget_fields(t, &spos, &epos, &esize, &mpos, &msize) >= 0 && spos < bits && esize >= 1 &&
           msize >= 1 && epos + esize <= bits && mpos + msize <= bits;
    }
    return ok;
  }

  std::string path_;
  Handle file_;
};

double checkedRate(double rate, const std::string& path) {
  if (!(rate > 0.0) || !std::isfinite(rate))
    throw DataError(
        path, "attribute 'sampling_rate' must be a positive number of Hz, found " + std::to_string(rate));
  return rate;
}

}  // namespace

BroadTrial readBroadInProcess(const std::string& path) {
  QuietHdf5 quiet;
  BroadFile f(path);
  BroadTrial tr;
  std::size_t n = BroadFile::npos;
  tr.imu_gyr = f.readMatrix<3>("imu_gyr", n);
  tr.imu_acc = f.readMatrix<3>("imu_acc", n);
  tr.imu_mag = f.readMatrix<3>("imu_mag", n);
  tr.opt_quat = f.readMatrix<4>("opt_quat", n);
  if (f.hasDataset("opt_pos")) {
    tr.opt_pos = f.readMatrix<3>("opt_pos", n);
    tr.has_opt_pos = true;
  } else {
    tr.opt_pos.resize(0, 3);
  }
  tr.movement = f.readFlags("movement", n);
  tr.sampling_rate = checkedRate(f.readDoubleAttr("sampling_rate"), path);
  tr.info = f.readStringAttr("info").value_or(std::string());
  return tr;
}

struct detail::BroadImuBlocks::Impl {
  explicit Impl(const std::string& path) : file(path) {}
  BroadFile file;
  std::array<Handle, 3> sets;
  std::size_t n = BroadFile::npos;
  double rate = 0.0;
};

detail::BroadImuBlocks::BroadImuBlocks(const std::string& path) {
  QuietHdf5 quiet;
  auto m = std::make_unique<Impl>(path);
  m->sets[0] = m->file.openRows("imu_gyr", m->n);
  m->sets[1] = m->file.openRows("imu_acc", m->n);
  m->sets[2] = m->file.openRows("imu_mag", m->n);
  m->rate = checkedRate(m->file.readDoubleAttr("sampling_rate"), path);
  impl_ = std::move(m);
}

detail::BroadImuBlocks::~BroadImuBlocks() {
  if (!impl_) return;
  QuietHdf5 quiet;
  impl_.reset();
}

std::size_t detail::BroadImuBlocks::size() const noexcept { return impl_->n; }

double detail::BroadImuBlocks::samplingRate() const noexcept { return impl_->rate; }

void detail::BroadImuBlocks::read(std::size_t first, std::size_t count, double* gyr, double* acc,
                                  double* mag) const {
  if (count == 0) return;
  Impl& m = *impl_;
  if (first > m.n || count > m.n - first)
    throw DataError(m.file.path(), "rows " + std::to_string(first) + ".." + std::to_string(first + count) +
                                       " requested of " + std::to_string(m.n));
  QuietHdf5 quiet;
  const char* names[3] = {"imu_gyr", "imu_acc", "imu_mag"};
  double* out[3] = {gyr, acc, mag};
  for (std::size_t k = 0; k < 3; ++k) m.file.readRows(m.sets[k], names[k], first, count, out[k]);
}

}  // namespace orient
