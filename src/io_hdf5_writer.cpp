// orient — HDF5 estimate writer (HDF5 C API; one chunked, extendible dataset per quantity).
#include <hdf5.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <mutex>

#include "orient/writers.hpp"

namespace orient {

namespace {

/// The HDF5 library is the serial build: every call of this file runs under this lock.
std::mutex& hdf5Lock() {
  static std::mutex m;
  return m;
}

constexpr hsize_t kChunkRows = 8192;

/// Silences HDF5's automatic error printing while alive (errors become IoError here).
class Quiet {
 public:
  Quiet() {
    H5Eget_auto2(H5E_DEFAULT, &func_, &data_);
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~Quiet() { H5Eset_auto2(H5E_DEFAULT, func_, data_); }
  Quiet(const Quiet&) = delete;
  Quiet& operator=(const Quiet&) = delete;

 private:
  H5E_auto2_t func_ = nullptr;
  void* data_ = nullptr;
};

/// A variable-length UTF-8 string attribute on `obj`; false on failure.
bool putStringAttribute(hid_t obj, const std::string& key, const std::string& value) {
  const hid_t type = H5Tcopy(H5T_C_S1);
  if (type < 0) return false;
  H5Tset_size(type, H5T_VARIABLE);
  H5Tset_cset(type, H5T_CSET_UTF8);
  const hid_t space = H5Screate(H5S_SCALAR);
  const hid_t attr = H5Acreate2(obj, key.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT);
  const char* p = value.c_str();
  const bool ok = attr >= 0 && H5Awrite(attr, type, static_cast<const void*>(&p)) >= 0;
  if (attr >= 0) H5Aclose(attr);
  H5Sclose(space);
  H5Tclose(type);
  return ok;
}

std::string joinColumns(const std::vector<std::string>& c) {
  std::string s;
  for (std::size_t i = 0; i < c.size(); ++i) {
    if (i > 0) s += ',';
    s += c[i];
  }
  return s;
}

}  // namespace

struct Hdf5EstimateWriter::Impl {
  struct Set {
    Hdf5Dataset spec;
    std::size_t offset = 0;  // first value of the row
    hid_t id = H5I_INVALID_HID;
    std::vector<double> f64;         // buffered rows (float datasets)
    std::vector<std::uint32_t> u32;  // buffered rows (integer datasets)
  };
  std::string path, name;
  hid_t file = H5I_INVALID_HID;
  std::vector<Set> sets;
  std::size_t width = 0;
  std::size_t rows = 0;      // rows accepted
  std::size_t buffered = 0;  // rows in the buffers
  std::size_t on_disk = 0;   // rows written to the file

  [[noreturn]] void fail(const std::string& what) const { throw IoError(name, "HDF5 output: " + what); }

  /// Writes the buffered rows: a whole chunk (kChunkRows rows; the last one of the file padded with
  /// zeros past the dataset's extent, never read) straight to the file with H5Dwrite_chunk on a
  /// little-endian host, whose doubles and uint32 are the file's types: no copy through libhdf5's
  /// chunk cache and no conversion. Elsewhere through H5Dwrite with a hyperslab.
  void flushBuffers() {
    if (buffered == 0) return;
    const std::lock_guard<std::mutex> lock(hdf5Lock());
    const Quiet quiet;
    for (auto& s : sets) {
      const hsize_t w = s.spec.columns.size();
      const int rank = w == 1 ? 1 : 2;
      const hsize_t new_size[2] = {on_disk + buffered, w};
      if (H5Dset_extent(s.id, new_size) < 0) fail("cannot extend dataset '" + s.spec.name + "'");
      if constexpr (std::endian::native == std::endian::little) {
        const hsize_t offset[2] = {on_disk, 0};
        herr_t st = 0;
        if (s.spec.integer) {
          s.u32.resize(kChunkRows * w, 0u);
          st = H5Dwrite_chunk(s.id, H5P_DEFAULT, 0, offset, s.u32.size() * sizeof(std::uint32_t),
                              s.u32.data());
        } else {
          s.f64.resize(kChunkRows * w, 0.0);
          st = H5Dwrite_chunk(s.id, H5P_DEFAULT, 0, offset, s.f64.size() * sizeof(double), s.f64.data());
        }
        if (st < 0) fail("write failed on dataset '" + s.spec.name + "' (disk full?)");
        s.f64.clear();
        s.u32.clear();
        continue;
      }
      const hid_t fspace = H5Dget_space(s.id);
      const hsize_t start[2] = {on_disk, 0};
      const hsize_t count[2] = {buffered, w};
      H5Sselect_hyperslab(fspace, H5S_SELECT_SET, start, nullptr, count, nullptr);
      const hid_t mspace = H5Screate_simple(rank, count, nullptr);
      const herr_t st = s.spec.integer
                            ? H5Dwrite(s.id, H5T_NATIVE_UINT32, mspace, fspace, H5P_DEFAULT, s.u32.data())
                            : H5Dwrite(s.id, H5T_NATIVE_DOUBLE, mspace, fspace, H5P_DEFAULT, s.f64.data());
      H5Sclose(mspace);
      H5Sclose(fspace);
      if (st < 0) fail("write failed on dataset '" + s.spec.name + "' (disk full?)");
      s.f64.clear();
      s.u32.clear();
    }
    on_disk += buffered;
    buffered = 0;
  }

  void closeAll(bool check) {
    const std::lock_guard<std::mutex> lock(hdf5Lock());
    const Quiet quiet;
    bool ok = true;
    for (auto& s : sets) {
      if (s.id >= 0 && H5Dclose(s.id) < 0) ok = false;
      s.id = H5I_INVALID_HID;
    }
    if (file >= 0 && H5Fclose(file) < 0) ok = false;
    file = H5I_INVALID_HID;
    if (check && !ok) fail("close failed");
  }
};

Hdf5EstimateWriter::Hdf5EstimateWriter(const std::string& path, std::vector<Hdf5Dataset> datasets,
                                       std::vector<std::pair<std::string, std::string>> file_attributes,
                                       std::string name)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.path = path;
  m.name = name.empty() ? path : std::move(name);
  if (datasets.empty()) throw UsageError("HDF5 writer needs at least one dataset");
  for (auto& d : datasets) {
    if (d.columns.empty()) throw UsageError("HDF5 dataset '" + d.name + "' has no columns");
    Impl::Set s;
    s.offset = m.width;
    m.width += d.columns.size();
    s.spec = std::move(d);
    m.sets.push_back(std::move(s));
  }
  const std::lock_guard<std::mutex> lock(hdf5Lock());
  const Quiet quiet;
  m.file = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  if (m.file < 0) throw IoError(m.name, "cannot create the HDF5 output file");
  bool ok = true;
  for (const auto& [k, v] : file_attributes) ok = ok && putStringAttribute(m.file, k, v);
  for (auto& s : m.sets) {
    const hsize_t w = s.spec.columns.size();
    const int rank = w == 1 ? 1 : 2;
    const hsize_t dims[2] = {0, w};
    const hsize_t maxdims[2] = {H5S_UNLIMITED, w};
    const hsize_t chunk[2] = {kChunkRows, w};
    const hid_t space = H5Screate_simple(rank, dims, maxdims);
    const hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
    H5Pset_chunk(dcpl, rank, chunk);
    s.id = H5Dcreate2(m.file, s.spec.name.c_str(), s.spec.integer ? H5T_STD_U32LE : H5T_IEEE_F64LE, space,
                      H5P_DEFAULT, dcpl, H5P_DEFAULT);
    H5Pclose(dcpl);
    H5Sclose(space);
    if (s.id < 0) {
      ok = false;
      break;
    }
    ok = ok && putStringAttribute(s.id, "unit", s.spec.unit) &&
         putStringAttribute(s.id, "columns", joinColumns(s.spec.columns));
    if (s.spec.integer) {
      s.u32.reserve(kChunkRows * w);
    } else {
      s.f64.reserve(kChunkRows * w);
    }
  }
  if (!ok) {
    for (auto& s : m.sets)
      if (s.id >= 0) H5Dclose(s.id);
    H5Fclose(m.file);
    m.file = H5I_INVALID_HID;
    throw IoError(m.name, "cannot create the HDF5 datasets");
  }
}

Hdf5EstimateWriter::~Hdf5EstimateWriter() {
  if (impl_ && impl_->file >= 0) impl_->closeAll(false);
}

void Hdf5EstimateWriter::writeRow(std::span<const double> values) {
  Impl& m = *impl_;
  if (values.size() != m.width)
    throw UsageError("row has " + std::to_string(values.size()) + " values but the HDF5 writer has " +
                     std::to_string(m.width) + " columns");
  if (m.file < 0) throw UsageError("HDF5 writer: writeRow after close");
  for (auto& s : m.sets) {
    const std::size_t w = s.spec.columns.size();
    if (s.spec.integer) {
      for (std::size_t i = 0; i < w; ++i) {
        const double v = values[s.offset + i];
        s.u32.push_back(std::isfinite(v) && v > 0 ? static_cast<std::uint32_t>(std::lround(v)) : 0u);
      }
    } else {
      s.f64.insert(s.f64.end(), values.begin() + static_cast<std::ptrdiff_t>(s.offset),
                   values.begin() + static_cast<std::ptrdiff_t>(s.offset + w));
    }
  }
  ++m.rows;
  if (++m.buffered == kChunkRows) m.flushBuffers();
}

void Hdf5EstimateWriter::close() {
  Impl& m = *impl_;
  if (m.file < 0) return;
  try {
    m.flushBuffers();
  } catch (...) {
    m.closeAll(false);
    throw;
  }
  m.closeAll(true);
}

std::size_t Hdf5EstimateWriter::rows() const noexcept { return impl_->rows; }
std::size_t Hdf5EstimateWriter::width() const noexcept { return impl_->width; }

}  // namespace orient
