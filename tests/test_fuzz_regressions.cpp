// Inputs found by the fuzzers (fuzz/), kept as regression tests.
#include <gtest/gtest.h>

#include <string>

#include "orient/io.hpp"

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
