// Inputs found by the fuzzers (fuzz/), kept as regression tests.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <stdexcept>
#include <string>

#include "broad_detail.hpp"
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

// fuzz_hdf5 (an out-of-memory under ASan): a 4.6 KB file with a corrupt superblock on which
// libhdf5 callocs about 2 GB and then fails the open. glibc's calloc hands out lazily zeroed pages,
// so a Release build rejects the file in 0.03 s with 13 MB; ASan's calloc zeroes every page
// (7.7 s, 2.2 GB), so .ci/run and fuzz/run.sh cap single allocations (max_allocation_size_mb).
TEST(FuzzRegression, Hdf5HugeCallocIsADataError) {
  const auto t0 = std::chrono::steady_clock::now();
  try {
    (void)orient::readBroad(kDir + "hdf5_huge_calloc.hdf5");
    FAIL() << "expected an error";
  } catch (const orient::DataError& e) {
    EXPECT_NE(std::string(e.what()).find("hdf5_huge_calloc.hdf5"), std::string::npos) << e.what();
  }
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0);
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

// fuzz_hdf5: a corrupt dataset object header on which libhdf5 1.10.8's H5Dopen2 reads 262,146
// bytes past a heap buffer (ASan: heap-buffer-overflow inside H5O_msg_read) and, in a Release
// build, then segfaulted converting the garbage type it had read — all inside the library. Two
// defences: readBroad() runs libhdf5 in a reader process (a crash ends that process and the caller
// gets a DataError naming the file; the Hdf5ChildProcess tests below crash it on purpose), and the
// number type is checked before any conversion (its bits must lie inside its bytes), which now
// stops this file before the segfault. Under ASan the over-read itself still ends the reader
// process (its report appears on stderr before the test passes: that is the reader dying).
TEST(FuzzRegression, Hdf5LibraryHeaderOverreadEndsInAnError) {
  const std::string file = kDir + "hdf5_libhdf5_header_overread.hdf5";
  try {
    (void)orient::readBroad(file);
    FAIL() << "expected an error";
  } catch (const orient::DataError& e) {
    const std::string what = e.what();
    std::cerr << "readBroad: " << what << "\n";
    EXPECT_NE(what.find("hdf5_libhdf5_header_overread.hdf5"), std::string::npos) << what;
    // Release: "dataset 'opt_quat' has a number type whose bits lie outside its bytes: the file is
    // corrupt"; ASan: "the HDF5 library crashed reading this file (signal 6, SIGABRT); the file is
    // corrupt" (or "the HDF5 reader process failed ..." without abort_on_error).
    EXPECT_NE(what.find("corrupt"), std::string::npos) << what;
    EXPECT_EQ(e.exit_code(), orient::kExitData);
  }
  // readBroadImu never opens the corrupt dataset; the file's missing attribute is reported.
  try {
    (void)orient::readBroadImu(file);
    FAIL() << "expected an error";
  } catch (const orient::DataError& e) {
    EXPECT_NE(std::string(e.what()).find("hdf5_libhdf5_header_overread.hdf5"), std::string::npos) << e.what();
  }
}

// fuzz_hdf5 (two runs of 600 s): more corrupt files on which libhdf5 1.10.8 itself crashed in
// a Release build. _b, _c: corrupt object headers (ASan: heap-buffer-overflow in memcpy under
// H5O_msg_read, inside H5Dopen2; a segfault in-process in Release, every time) — only the reader
// process stands between them and the caller.
// _a: a corrupt enumeration type on which H5Tget_native_type writes past its buffers (valgrind);
// the enum's member count and base type are now checked first, so in a Release build it is a
// plain DataError even in-process (under ASan an earlier over-read may end the reader first).
TEST(FuzzRegression, Hdf5LibrarySegfaultsEndInAnError) {
  for (const char* name : {"hdf5_libhdf5_segfault_b.hdf5", "hdf5_libhdf5_segfault_c.hdf5"}) {
    try {
      (void)orient::readBroad(kDir + name);
      ADD_FAILURE() << name << ": expected an error";
    } catch (const orient::DataError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(name), std::string::npos) << what;
      // Release: "the HDF5 library crashed reading this file (signal 11, SIGSEGV); the file is
      // corrupt". Where the over-read lands elsewhere (valgrind's heap layout) libhdf5 returns
      // garbage instead of crashing and a shape check refuses it ("... the file is corrupt"): the
      // contract is an error naming the file either way (Hdf5ChildProcess.* crash on purpose).
      EXPECT_NE(what.find("corrupt"), std::string::npos) << what;
    }
  }
  try {
    (void)orient::readBroad(kDir + "hdf5_libhdf5_segfault_a.hdf5");
    FAIL() << "expected an error";
  } catch (const orient::DataError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("hdf5_libhdf5_segfault_a.hdf5"), std::string::npos) << what;
    EXPECT_NE(what.find("corrupt"), std::string::npos) << what;
  }
}

// fuzz_hdf5: an integer type whose bits lie outside its bytes made libhdf5's conversion
// (H5T__bit_copy) die of SIGBUS in H5Dread. The type is now checked first, in-process too.
TEST(FuzzRegression, Hdf5TypeWithBitsOutsideItsBytesIsRefused) {
  try {
    (void)orient::readBroadInProcess(kDir + "hdf5_type_bits_outside.hdf5");
    FAIL() << "expected an error";
  } catch (const orient::DataError& e) {
    EXPECT_NE(std::string(e.what()).find("number type whose bits lie outside its bytes"), std::string::npos)
        << e.what();
  }
}

// Every other regression input gives the same error in the child process as in-process.
TEST(FuzzRegression, IsolatedAndInProcessReadersGiveTheSameErrors) {
  for (const char* name : {"hdf5_corrupt_superblock.hdf5", "hdf5_huge_shape.hdf5",
                           "hdf5_huge_element_type.hdf5", "hdf5_compact_without_data.hdf5"}) {
    std::string isolated;
    std::string in_process;
    try {
      (void)orient::readBroad(kDir + name);
    } catch (const orient::DataError& e) {
      isolated = std::string("DataError ") + e.what();
    } catch (const orient::IoError& e) {
      isolated = std::string("IoError ") + e.what();
    }
    try {
      (void)orient::readBroadInProcess(kDir + name);
    } catch (const orient::DataError& e) {
      in_process = std::string("DataError ") + e.what();
    } catch (const orient::IoError& e) {
      in_process = std::string("IoError ") + e.what();
    }
    EXPECT_FALSE(isolated.empty()) << name;
    EXPECT_EQ(isolated, in_process) << name;
  }
}

// The parent side of the child-process reader, with readers that fail on purpose: every way the
// child can end becomes an exception naming the file, never a crash or a hang of the caller.
namespace {
[[noreturn]] orient::BroadTrial killedReader(const std::string&) {
  std::raise(SIGKILL);
  std::abort();
}
[[noreturn]] orient::BroadTrial segfaultReader(const std::string&) {
  std::raise(SIGSEGV);  // under ASan the sanitizer's handler turns this into exit status 1
  std::abort();
}
[[noreturn]] orient::BroadTrial exitingReader(const std::string&) { ::_exit(7); }
[[noreturn]] orient::BroadTrial dataErrorReader(const std::string& path) {
  throw orient::DataError(path, "dataset 'imu_acc' has shape (3, 3), expected (N, 3)");
}
[[noreturn]] orient::BroadTrial ioErrorReader(const std::string& path) {
  throw orient::IoError(path, "cannot open: Permission denied");
}
[[noreturn]] orient::BroadTrial otherErrorReader(const std::string&) { throw std::logic_error("unexpected"); }
orient::BroadTrial emptyReader(const std::string&) {
  orient::BroadTrial t;
  t.opt_quat.resize(0, 4);
  t.opt_pos.resize(0, 3);
  t.sampling_rate = 100.0;
  return t;
}

std::string errorOf(orient::detail::BroadReader reader) {
  try {
    (void)orient::detail::readBroadInChild("/data/trial.hdf5", reader);
  } catch (const orient::DataError& e) {
    return std::string("DataError: ") + e.what();
  } catch (const orient::IoError& e) {
    return std::string("IoError: ") + e.what();
  } catch (const std::exception& e) {
    return std::string("other: ") + e.what();
  }
  return "no error";
}
}  // namespace

TEST(Hdf5ChildProcess, EveryEndOfTheChildIsReported) {
  EXPECT_EQ(
      errorOf(&killedReader),
      "DataError: /data/trial.hdf5: the HDF5 library crashed reading this file (signal 9, SIGKILL (out of "
      "memory?)); the file is corrupt");
  const std::string segv = errorOf(&segfaultReader);
  // Release: signal 11, SIGSEGV; ASan catches the signal and exits (status 1) or, with
  // abort_on_error=1 as in CI, aborts (signal 6, SIGABRT).
  EXPECT_TRUE(segv ==
                  "DataError: /data/trial.hdf5: the HDF5 library crashed reading this file (signal 11, "
                  "SIGSEGV); the file is corrupt" ||
              segv ==
                  "DataError: /data/trial.hdf5: the HDF5 library crashed reading this file (signal 6, "
                  "SIGABRT); the file is corrupt" ||
              segv.find("DataError: /data/trial.hdf5: the HDF5 reader process failed (exit status") == 0)
      << segv;
  EXPECT_EQ(
      errorOf(&exitingReader),
      "DataError: /data/trial.hdf5: the HDF5 reader process failed (exit status 7); the file is probably "
      "corrupt");
  EXPECT_EQ(errorOf(&dataErrorReader),
            "DataError: /data/trial.hdf5: dataset 'imu_acc' has shape (3, 3), expected (N, 3)");
  EXPECT_EQ(errorOf(&ioErrorReader), "IoError: /data/trial.hdf5: cannot open: Permission denied");
  EXPECT_EQ(errorOf(&otherErrorReader), "other: /data/trial.hdf5: unexpected");
  EXPECT_EQ(errorOf(&emptyReader), "no error");
  const orient::BroadTrial t = orient::detail::readBroadInChild("x", &emptyReader);
  EXPECT_EQ(t.size(), 0u);
  EXPECT_EQ(t.opt_quat.cols(), 4);
  EXPECT_EQ(t.sampling_rate, 100.0);
}

namespace {
char procState(int pid) {
  std::FILE* f = std::fopen(("/proc/" + std::to_string(pid) + "/stat").c_str(), "r");
  if (f == nullptr) return '?';
  char buf[512] = {};
  const std::size_t n = std::fread(buf, 1, sizeof buf - 1, f);
  std::fclose(f);
  const std::string s(buf, n);
  const std::size_t close = s.rfind(')');
  return close != std::string::npos && close + 2 < s.size() ? s[close + 2] : '?';
}
}  // namespace

// A reader that ended between two reads (here killed from outside; in use: its idle exit) is not
// the next file's fault: the next read forks a new reader and succeeds.
TEST(Hdf5ChildProcess, ReaderEndedBetweenReadsIsReplaced) {
  EXPECT_EQ(errorOf(&emptyReader), "no error");
  const int pid = orient::detail::broadReaderPid();
  ASSERT_GT(pid, 0);
  ASSERT_EQ(::kill(pid, SIGKILL), 0);
  for (int i = 0; i < 400 && procState(pid) != 'Z'; ++i) ::usleep(5000);
  ASSERT_EQ(procState(pid), 'Z');
  EXPECT_EQ(errorOf(&emptyReader), "no error");
  EXPECT_NE(orient::detail::broadReaderPid(), pid);
  EXPECT_GT(orient::detail::broadReaderPid(), 0);
}

// A process forked from one that has a reader (multiprocessing, a daemon) does not talk to the
// parent's reader: it starts its own, and the parent's keeps working.
TEST(Hdf5ChildProcess, AForkedCallerStartsItsOwnReader) {
  EXPECT_EQ(errorOf(&emptyReader), "no error");
  const int parent_reader = orient::detail::broadReaderPid();
  ASSERT_GT(parent_reader, 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    const bool ok = errorOf(&emptyReader) == "no error" && orient::detail::broadReaderPid() > 0 &&
                    orient::detail::broadReaderPid() != parent_reader;
    ::_exit(ok ? 0 : 1);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
  EXPECT_EQ(errorOf(&emptyReader), "no error");
  EXPECT_EQ(orient::detail::broadReaderPid(), parent_reader);
}
