// Inputs found by the fuzzers (fuzz/), kept as regression tests.
#include <gtest/gtest.h>

#include <chrono>
#include <string>

#include "orient/io.hpp"
#include "orient/params_io.hpp"

namespace {
const std::string kDir = std::string(ORIENT_SOURCE_DIR) + "/tests/data/fuzz/";
}

// fuzz_hdf5: a file with a valid HDF5 signature and a corrupt superblock. libhdf5 leaks 56 bytes
// inside H5Fopen on it (not our handles); readBroad must report it as bad data, not crash.
TEST(FuzzRegression, CorruptHdf5SuperblockIsADataError) {
  try {
    (void)orient::readBroad(kDir + "hdf5_corrupt_superblock.hdf5");
    FAIL() << "expected an error";
  } catch (const orient::Error& e) {
    EXPECT_NE(std::string(e.what()).find("hdf5_corrupt_superblock.hdf5"), std::string::npos) << e.what();
    EXPECT_GE(e.exit_code(), 3);
  }
}

// fuzz_params_json: "[8420e722" — a number too large for a double made nlohmann throw
// out_of_range, which escaped as an uncaught exception (std::terminate).
TEST(FuzzRegression, ParamsJsonNumberOverflowIsAUsageError) {
  orient::Ekf21Params p;
  for (const char* text : {"[8420e722", "{\"gyr_noise\": 1e999}", "{\"gyr_noise\": -8420e722}"}) {
    try {
      orient::applyParamsJsonText(p, text, "overflow.json");
      FAIL() << "expected an error for " << text;
    } catch (const orient::Error& e) {
      EXPECT_NE(std::string(e.what()).find("overflow.json"), std::string::npos) << e.what();
    }
  }
}

// fuzz_hdf5: a corrupt file claiming a dataset of ~2.5e15 rows made readBroad try to allocate it.
TEST(FuzzRegression, Hdf5ImplausibleShapeIsADataError) {
  try {
    (void)orient::readBroad(kDir + "hdf5_huge_shape.hdf5");
    FAIL() << "expected an error";
  } catch (const orient::Error& e) {
    EXPECT_NE(std::string(e.what()).find("hdf5_huge_shape.hdf5"), std::string::npos) << e.what();
  }
}

// fuzz_hdf5: a corrupt file on which libhdf5's metadata cache (H5C_protect) asks malloc for 2^63
// bytes. A real malloc returns NULL, libhdf5 fails the open and readBroad reports the file as
// corrupt (ASan needs allocator_may_return_null=1 to behave the same; .ci/run and fuzz/run.sh set it).
TEST(FuzzRegression, Hdf5AbsurdMetadataAllocationIsADataError) {
  try {
    (void)orient::readBroad(kDir + "hdf5_huge_metadata_alloc.hdf5");
    FAIL() << "expected an error";
  } catch (const orient::Error& e) {
    EXPECT_NE(std::string(e.what()).find("hdf5_huge_metadata_alloc.hdf5"), std::string::npos) << e.what();
    EXPECT_GE(e.exit_code(), 3);
  }
}

// fuzz_hdf5 (a timeout): a 4.6 KB file whose imu_acc has a float type of 4,294,967,166 bytes per
// element; libhdf5 spent 15 s and 4 GB converting it before failing. readBroad now refuses number
// types wider than 8 bytes before reading.
TEST(FuzzRegression, Hdf5HugeElementTypeIsRefusedQuickly) {
  const auto t0 = std::chrono::steady_clock::now();
  try {
    (void)orient::readBroad(kDir + "hdf5_huge_element_type.hdf5");
    FAIL() << "expected an error";
  } catch (const orient::Error& e) {
    EXPECT_NE(std::string(e.what()).find("imu_acc"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("byte number type"), std::string::npos) << e.what();
  }
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 2.0);
}

// fuzz_hdf5: imu_mag with compact layout and 0 stored bytes for its 16×3 doubles; libhdf5 1.10's
// H5Dread then memcpy'd from a null buffer (a segfault). readBroad checks the stored size first.
TEST(FuzzRegression, Hdf5CompactDatasetWithoutDataIsADataError) {
  try {
    (void)orient::readBroad(kDir + "hdf5_compact_without_data.hdf5");
    FAIL() << "expected an error";
  } catch (const orient::Error& e) {
    EXPECT_NE(std::string(e.what()).find("imu_mag"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("corrupt"), std::string::npos) << e.what();
  }
}

// fuzz_hdf5, FOUND AND NOT FIXED: a corrupt dataset object header on which libhdf5 1.10.8's
// H5Dopen2 reads 262,146 bytes past a heap buffer (ASan: heap-buffer-overflow inside
// H5O_msg_read) and, in a Release build, segfaults — inside the library, before any check of ours
// can run. The fix on our side would be to read HDF5 files in a separate process (posix_spawn of a
// reader, so that a crash of libhdf5 becomes a DataError); until then this test stays disabled
// (run it with --gtest_also_run_disabled_tests) and the input documents the crash. CSV input is
// not affected. fuzz/README.md lists it.
TEST(FuzzRegression, DISABLED_Hdf5LibraryHeaderOverreadEndsInAnError) {
  try {
    (void)orient::readBroad(kDir + "hdf5_libhdf5_header_overread.hdf5");
    FAIL() << "expected an error";
  } catch (const orient::Error& e) {
    EXPECT_NE(std::string(e.what()).find("hdf5_libhdf5_header_overread.hdf5"), std::string::npos) << e.what();
  }
}
