// orient — readBroad() / readBroadImu(): the HDF5 library runs in a forked reader process.
//
// Why: fuzzing found corrupt files on which libhdf5 1.10 itself over-reads a heap buffer and
// segfaults inside H5Dopen2, before any check of ours can run (fuzz/README.md). No input check on
// our side can prevent that, so the library call runs where a crash cannot take the caller down.
//
// How: the first read forks a reader process that serves one request at a time over a socket pair:
// the caller sends (reader function, path); the reader runs it, writes the trial (or the error it
// threw) into an anonymous memory file (memfd) shared with the caller and replies with the byte
// count; the caller copies the arrays out with pread. A BroadImuStream instead asks for one block
// of rows at a time (stream id, path, first row, count): the reader keeps the stream's file open,
// reads the rows with hyperslab selections into one reused buffer and writes them to the start of
// the memory file, whose pages are then reused block after block, so that nothing grows with the
// recording (a new reader, after one ended, opens the file again by its path); the stream's end
// closes it. Streams of several threads take turns block by block. When the reader dies instead (a
// signal, an abnormal exit), the caller reaps it, throws a DataError naming the file and forks a
// new reader at the next read. The reader stays alive between reads, so its heap and the memory
// file stay warm: on these VMs a first touch of a page costs about 12 µs, and a fresh process per
// file cost 0.1 s per BROAD trial (docs/performance.md). It exits when the caller exits (end of
// file on the socket) or after kIdleMs without a request.
#include <algorithm>
#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <mutex>
#include <new>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "broad_detail.hpp"
#include "orient/broad.hpp"

#if defined(__linux__)
#include <fcntl.h>
#include <malloc.h>
#include <poll.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>
#define ORIENT_ISOLATED_HDF5 1
#else
#define ORIENT_ISOLATED_HDF5 0
#endif

namespace orient {

namespace {
/// Rows of imu_gyr / imu_acc / imu_mag at most in one block (BroadImuStream::read; in the reader
/// process, 3 × 1.5 MB of the memory file).
constexpr std::uint64_t kMaxBlockRows = 65536;
}  // namespace

#if ORIENT_ISOLATED_HDF5
namespace {

constexpr std::uint64_t kMagic = 0x3548'4454'4e45'4952ULL;  // "RIENTDH5"
constexpr std::uint64_t kEndMagic = ~kMagic;
constexpr int kIdleMs = 5000;                        // the reader exits after this long unused
constexpr int kIdleExit = 0;                         // its exit status then (and on end of file)
constexpr int kHandBackFailed = 3;                   // its exit status when the memory file fails
constexpr std::uint64_t kShrinkBytes = 64ULL << 20;  // memory file emptied after a larger trial

enum class Outcome : std::uint32_t { kOk = 0, kIoError = 1, kDataError = 2, kOther = 3 };

/// Fixed-size record at the start of the memory file. Everything after it is raw bytes whose sizes
/// the record gives; the data ends with kEndMagic so a short or stale file is detected.
struct Header {
  std::uint64_t magic = kMagic;
  std::uint32_t outcome = 0;
  std::uint32_t has_opt_pos = 0;
  std::uint64_t n_imu = 0;       // rows of imu_gyr / imu_acc / imu_mag
  std::uint64_t n_quat = 0;      // rows of opt_quat
  std::uint64_t n_pos = 0;       // rows of opt_pos
  std::uint64_t n_movement = 0;  // movement flags
  std::uint64_t info_bytes = 0;
  std::uint64_t file_bytes = 0;     // error: file name
  std::uint64_t message_bytes = 0;  // error: message
  double sampling_rate = 0.0;
  std::uint64_t total_rows = 0;  // a block: rows of the whole file
};
static_assert(std::is_trivially_copyable_v<Header>);

/// What a request asks for: a whole trial (by a reader function), rows of a stream, or the end of one.
enum class Kind : std::uint64_t { kTrial = 0, kBlock = 1, kClose = 2 };

/// A request: its kind; for a trial, which reader (a function address — valid in the reader, which
/// is a fork of the caller); for a block, the caller's stream and its rows (count 0: only open the
/// file and reply its size); the length of the path that follows.
struct Request {
  Kind kind = Kind::kTrial;
  std::uintptr_t reader = 0;
  std::uint64_t stream = 0;
  std::uint64_t first = 0;
  std::uint64_t count = 0;
  std::uint64_t path_bytes = 0;
};

bool sendAll(int fd, const void* data, std::size_t bytes) {
  const auto* p = static_cast<const char*>(data);
  while (bytes > 0) {
    const ssize_t w = ::send(fd, p, bytes, MSG_NOSIGNAL);  // no SIGPIPE when the other end is gone
    if (w < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    p += w;
    bytes -= static_cast<std::size_t>(w);
  }
  return true;
}

bool recvAll(int fd, void* data, std::size_t bytes) {
  auto* p = static_cast<char*>(data);
  while (bytes > 0) {
    const ssize_t r = ::recv(fd, p, bytes, 0);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    p += r;
    bytes -= static_cast<std::size_t>(r);
  }
  return true;
}

// ---- the reader process ----

/// Writes sequentially into the memory file from offset 0 with pwrite (its pages, once
/// allocated, are reused by the next trial).
class MemWriter {
 public:
  explicit MemWriter(int fd) : fd_(fd) {}
  bool put(const void* data, std::size_t bytes) {
    const auto* p = static_cast<const char*>(data);
    while (bytes > 0) {
      const ssize_t w = ::pwrite(fd_, p, bytes, static_cast<off_t>(offset_));
      if (w < 0) {
        if (errno == EINTR) continue;
        return false;
      }
      p += w;
      offset_ += static_cast<std::uint64_t>(w);
      bytes -= static_cast<std::size_t>(w);
    }
    return true;
  }
  [[nodiscard]] std::uint64_t bytes() const noexcept { return offset_; }

 private:
  int fd_;
  std::uint64_t offset_ = 0;
};

bool putTrial(MemWriter& w, const BroadTrial& t) {
  Header h;
  h.outcome = static_cast<std::uint32_t>(Outcome::kOk);
  h.has_opt_pos = t.has_opt_pos ? 1U : 0U;
  h.n_imu = static_cast<std::uint64_t>(t.imu_gyr.rows());
  h.n_quat = static_cast<std::uint64_t>(t.opt_quat.rows());
  h.n_pos = static_cast<std::uint64_t>(t.opt_pos.rows());
  h.n_movement = t.movement.size();
  h.info_bytes = t.info.size();
  h.sampling_rate = t.sampling_rate;
  const auto put = [&w](const auto& m) {
    return w.put(m.data(), static_cast<std::size_t>(m.size()) * sizeof(double));
  };
  if (t.imu_acc.rows() != t.imu_gyr.rows() || t.imu_mag.rows() != t.imu_gyr.rows()) return false;
  return w.put(&h, sizeof h) && put(t.imu_gyr) && put(t.imu_acc) && put(t.imu_mag) && put(t.opt_quat) &&
         put(t.opt_pos) && w.put(t.movement.data(), t.movement.size()) &&
         w.put(t.info.data(), t.info.size()) && w.put(&kEndMagic, sizeof kEndMagic);
}

bool putError(MemWriter& w, Outcome outcome, const std::string& file, const std::string& message) {
  Header h;
  h.outcome = static_cast<std::uint32_t>(outcome);
  h.file_bytes = file.size();
  h.message_bytes = message.size();
  return w.put(&h, sizeof h) && w.put(file.data(), file.size()) && w.put(message.data(), message.size()) &&
         w.put(&kEndMagic, sizeof kEndMagic);
}

/// Runs body(w) for a request on `path`, an exception it throws written as the reply instead;
/// returns the number of bytes written to the memory file (0: writing failed).
template <class Body>
std::uint64_t guarded(int mem, const std::string& path, Body&& body) {
  MemWriter w(mem);
  bool ok = false;
  try {
    ok = body(w);
  } catch (const DataError& e) {
    ok = putError(w, Outcome::kDataError, e.file(), e.message());
  } catch (const IoError& e) {
    const std::string what = e.what();
    const std::size_t prefix = e.file().size() + 2;  // what() is "FILE: MESSAGE"
    ok = putError(w, Outcome::kIoError, e.file(), what.size() >= prefix ? what.substr(prefix) : what);
  } catch (const std::bad_alloc&) {
    ok = putError(w, Outcome::kOther, path, "out of memory reading the file");
  } catch (const std::exception& e) {
    ok = putError(w, Outcome::kOther, path, e.what());
  } catch (...) {
    ok = putError(w, Outcome::kOther, path, "unknown exception reading the file");
  }
  return ok ? w.bytes() : 0;
}

/// The files of the caller's streams, open in the reader process (a stream's first block request,
/// or the first after a new reader was forked, opens it again by its path), and one block buffer.
struct Streams {
  std::map<std::uint64_t, std::unique_ptr<detail::BroadImuBlocks>> open;
  std::vector<double> block;
};

std::uint64_t serveBlock(int mem, const std::string& path, const Request& req, Streams& st) {
  return guarded(mem, path, [&](MemWriter& w) {
    auto it = st.open.find(req.stream);
    if (it == st.open.end())
      it = st.open.emplace(req.stream, std::make_unique<detail::BroadImuBlocks>(path)).first;
    const detail::BroadImuBlocks& b = *it->second;
    const std::uint64_t n = b.size();
    if (req.first > n || req.count > n - req.first || req.count > kMaxBlockRows)
      throw DataError(path, "HDF5 reader process: rows beyond the file requested");
    const auto rows = static_cast<std::size_t>(req.count);
    st.block.resize(9 * rows);
    b.read(static_cast<std::size_t>(req.first), rows, st.block.data(), st.block.data() + 3 * rows,
           st.block.data() + 6 * rows);
    Header h;
    h.n_imu = req.count;
    h.total_rows = n;
    h.sampling_rate = b.samplingRate();
    return w.put(&h, sizeof h) && w.put(st.block.data(), st.block.size() * sizeof(double)) &&
           w.put(&kEndMagic, sizeof kEndMagic);
  });
}

/// Runs one request; returns the number of bytes written to the memory file (0: writing failed).
std::uint64_t serve(int mem, const std::string& path, const Request& req, Streams& st) {
  switch (req.kind) {
    case Kind::kTrial: {
      // NOLINTNEXTLINE(performance-no-int-to-ptr): the address came from this same program image
      const auto read = reinterpret_cast<detail::BroadReader>(req.reader);
      return guarded(mem, path, [&](MemWriter& w) { return putTrial(w, read(path)); });
    }
    case Kind::kBlock:
      return serveBlock(mem, path, req, st);
    case Kind::kClose:
      st.open.erase(req.stream);
      if (st.open.empty()) std::vector<double>().swap(st.block);
      return guarded(mem, path, [&](MemWriter& w) {
        const Header h;
        return w.put(&h, sizeof h) && w.put(&kEndMagic, sizeof kEndMagic);
      });
  }
  return 0;
}

/// Closes every descriptor but stdin/stdout/stderr and the two the reader needs, so that a
/// long-lived reader does not hold the caller's pipes open (a consumer would never see their end).
void closeOtherFds(int a, int b) {
  const int lo = a < b ? a : b;
  const int hi = a < b ? b : a;
  const long open_max = ::sysconf(_SC_OPEN_MAX);
  const int fd_max = open_max > 0 && open_max < (1 << 20) ? static_cast<int>(open_max) - 1 : 1023;
  const auto closeRange = [fd_max](int from, int to) {  // [from, to]
    if (from > to) return;
#if defined(__GLIBC__) && (__GLIBC__ > 2 || (__GLIBC__ == 2 && __GLIBC_MINOR__ >= 34))
    if (::close_range(static_cast<unsigned>(from), static_cast<unsigned>(to), 0) == 0) return;
#endif
    for (int fd = from; fd <= std::min(to, fd_max); ++fd) ::close(fd);  // no close_range here
  };
  closeRange(3, lo - 1);
  closeRange(lo + 1, hi - 1);
  closeRange(hi + 1, ~0U >> 1);
}

[[noreturn]] void readerMain(int sock, int mem) {
  closeOtherFds(sock, mem);
#if defined(__GLIBC__)
  // Keep the reader's heap: large blocks from the heap instead of fresh mmaps, and no trimming, so
  // that the next trial reuses pages already touched (here the first touch of a page is the cost).
  // The reader is a process of its own, so this changes nothing for the caller's allocations.
  ::mallopt(M_MMAP_THRESHOLD, 32 << 20);
  ::mallopt(M_TRIM_THRESHOLD, 1 << 30);
#endif
  const int null = sock > 2 && mem > 2 ? ::open("/dev/null", O_RDWR | O_CLOEXEC) : -1;
  if (null >= 0) {  // the reader prints nothing; stderr stays for a sanitizer's report
    ::dup2(null, 0);
    ::dup2(null, 1);
    if (null > 2) ::close(null);
  }
  Streams streams;
  for (;;) {
    pollfd p{sock, POLLIN, 0};
    const int r = ::poll(&p, 1, kIdleMs);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) ::_exit(kIdleExit);  // idle (or poll failed): the caller forks a new reader
    Request req;
    if (!recvAll(sock, &req, sizeof req) || req.path_bytes > (1U << 20)) ::_exit(kIdleExit);  // caller gone
    std::string path(static_cast<std::size_t>(req.path_bytes), '\0');
    if (!recvAll(sock, path.data(), path.size())) ::_exit(kIdleExit);
    const std::uint64_t bytes = serve(mem, path, req, streams);
    if (bytes == 0) ::_exit(kHandBackFailed);
    if (!sendAll(sock, &bytes, sizeof bytes)) ::_exit(kIdleExit);
  }
}

// ---- the caller's side ----

std::string signalName(int sig) {
  // strsignal() is not thread-safe; the signals a crashing reader ends with:
  const char* name = sig == SIGSEGV   ? ", SIGSEGV"
                     : sig == SIGBUS  ? ", SIGBUS"
                     : sig == SIGABRT ? ", SIGABRT"
                     : sig == SIGFPE  ? ", SIGFPE"
                     : sig == SIGILL  ? ", SIGILL"
                     : sig == SIGKILL ? ", SIGKILL (out of memory?)"
                                      : "";
  return "signal " + std::to_string(sig) + name;
}

/// Sequential reads from the memory file, bounded by the byte count the reader replied.
class MemReader {
 public:
  MemReader(int fd, std::uint64_t size, const std::string& path) : fd_(fd), size_(size), path_(path) {}
  void read(void* dst, std::uint64_t bytes) {
    if (!fits(bytes, 1)) fail("its output is truncated");
    auto* p = static_cast<char*>(dst);
    std::uint64_t left = bytes;
    while (left > 0) {
      const ssize_t r = ::pread(fd_, p, left, static_cast<off_t>(offset_));
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0) fail("cannot read its output");
      p += r;
      offset_ += static_cast<std::uint64_t>(r);
      left -= static_cast<std::uint64_t>(r);
    }
  }
  /// Whether `count` items of `item` bytes each fit in what is left (overflow-safe).
  [[nodiscard]] bool fits(std::uint64_t count, std::uint64_t item) const noexcept {
    return count <= (size_ - offset_) / item;
  }
  [[nodiscard]] bool atEnd() const noexcept { return offset_ == size_; }
  [[noreturn]] void fail(const char* what) const {
    throw DataError(path_, std::string("HDF5 reader process: ") + what);
  }

 private:
  int fd_;
  std::uint64_t size_;
  std::uint64_t offset_ = 0;
  const std::string& path_;
};

std::string readString(MemReader& r, std::uint64_t bytes) {
  if (!r.fits(bytes, 1)) r.fail("its output is truncated");
  std::string s(static_cast<std::size_t>(bytes), '\0');
  r.read(s.data(), bytes);
  return s;
}

template <int Cols>
void readMatrix(MemReader& r, Eigen::Matrix<double, Eigen::Dynamic, Cols, Eigen::RowMajor>& m,
                std::uint64_t rows) {
  if (!r.fits(rows, Cols * sizeof(double))) r.fail("its output is truncated");
  m.resize(static_cast<Eigen::Index>(rows), Cols);
  r.read(m.data(), rows * Cols * sizeof(double));
}

void readEnd(MemReader& r) {
  std::uint64_t end = 0;
  r.read(&end, sizeof end);
  if (end != kEndMagic || !r.atEnd()) r.fail("its output is corrupt");
}

/// The reply's header; the error it carries thrown as what the reader threw.
Header parseHeader(MemReader& r) {
  Header h;
  r.read(&h, sizeof h);
  if (h.magic != kMagic) r.fail("its output is corrupt");
  const auto outcome = static_cast<Outcome>(h.outcome);
  if (outcome != Outcome::kOk) {
    const std::string file = readString(r, h.file_bytes);
    const std::string message = readString(r, h.message_bytes);
    readEnd(r);
    switch (outcome) {
      case Outcome::kIoError:
        throw IoError(file, message);
      case Outcome::kDataError:
        throw DataError(file, message);
      case Outcome::kOther:
        throw Error(file + ": " + message);
      case Outcome::kOk:
        break;
    }
    r.fail("its output is corrupt");
  }
  return h;
}

BroadTrial parse(MemReader& r) {
  const Header h = parseHeader(r);
  BroadTrial t;
  readMatrix<3>(r, t.imu_gyr, h.n_imu);
  readMatrix<3>(r, t.imu_acc, h.n_imu);
  readMatrix<3>(r, t.imu_mag, h.n_imu);
  readMatrix<4>(r, t.opt_quat, h.n_quat);
  readMatrix<3>(r, t.opt_pos, h.n_pos);
  t.has_opt_pos = h.has_opt_pos != 0;
  if (!r.fits(h.n_movement, 1)) r.fail("its output is truncated");
  t.movement.resize(static_cast<std::size_t>(h.n_movement));
  r.read(t.movement.data(), h.n_movement);
  t.info = readString(r, h.info_bytes);
  t.sampling_rate = h.sampling_rate;
  readEnd(r);
  return t;
}

/// Whether a fork now could leave the reader deadlocked. glibc's fork() holds malloc's locks across
/// the fork, so a child of a multi-threaded process can allocate; the allocator of AddressSanitizer
/// (GCC 12) does not, and a child forked while another thread allocates waits on a lock no thread
/// of the child will release. Sanitizer builds therefore fork only while single-threaded and read
/// in the calling process otherwise.
bool forkUnsafe() {
#if defined(__SANITIZE_ADDRESS__)
  FILE* f = std::fopen("/proc/self/status", "r");
  if (f == nullptr) return true;
  char line[256];
  long threads = 0;
  while (std::fgets(line, sizeof line, f) != nullptr) {
    if (std::sscanf(line, "Threads: %ld", &threads) == 1) break;
  }
  std::fclose(f);
  return threads != 1;
#else
  return false;
#endif
}

/// The caller's handle on the reader process: at most one per process, used under a mutex.
class ReaderProcess {
 public:
  ~ReaderProcess() { stop(); }

  int pid() {
    const std::lock_guard<std::mutex> lock(mutex_);
    return pid_ > 0 && owner_ == ::getpid() ? static_cast<int>(pid_) : -1;
  }

  /// Forks the reader now (if none is alive), so that a caller about to start threads forks while
  /// it is still single-threaded.
  void prepare() {
    const std::lock_guard<std::mutex> lock(mutex_);
    start();
  }

  BroadTrial read(const std::string& path, detail::BroadReader reader) {
    const std::lock_guard<std::mutex> lock(mutex_);
    Request req;
    req.kind = Kind::kTrial;
    req.reader = reinterpret_cast<std::uintptr_t>(reader);
    BroadTrial t;
    if (!exchange(req, path, [&t](MemReader& r) { t = parse(r); }))
      return reader(path);  // no memfd / socket / fork here: read in this process
    return t;
  }

  /// Rows [first, first + count) of `path` for the caller's stream `stream` into out (9 × count
  /// doubles: gyr, acc, mag, each count × 3); count 0 only opens the file. Sets the file's rows and
  /// sampling rate. False when no reader process can be made (the caller reads in this process).
  bool readBlock(std::uint64_t stream, const std::string& path, std::uint64_t first, std::uint64_t count,
                 double* out, std::uint64_t& total_rows, double& rate) {
    const std::lock_guard<std::mutex> lock(mutex_);
    Request req;
    req.kind = Kind::kBlock;
    req.stream = stream;
    req.first = first;
    req.count = count;
    return exchange(req, path, [&](MemReader& r) {
      const Header h = parseHeader(r);
      if (h.n_imu != count || !r.fits(count, 9 * sizeof(double))) r.fail("its output is truncated");
      if (count > 0) r.read(out, count * 9 * sizeof(double));
      readEnd(r);
      total_rows = h.total_rows;
      rate = h.sampling_rate;
    });
  }

  /// The reader process closes the file of `stream` (if it is alive; failures are ignored).
  void closeStream(std::uint64_t stream, const std::string& path) noexcept {
    const std::lock_guard<std::mutex> lock(mutex_);
    int status = 0;
    if (pid_ <= 0 || owner_ != ::getpid() || ::waitpid(pid_, &status, WNOHANG) == pid_) return;
    Request req;
    req.kind = Kind::kClose;
    req.stream = stream;
    try {
      (void)exchange(req, path, [](MemReader& r) {
        (void)parseHeader(r);
        readEnd(r);
      });
    } catch (...) {  // a reader that failed here is replaced at the next request
    }
  }

 private:
  /// Sends `req` for `path` and hands the reply to parse(MemReader&); false when no reader process
  /// can be made. Throws what the reader replied, or a DataError when it died serving the request.
  /// The caller holds mutex_.
  template <class Parse>
  bool exchange(Request req, const std::string& path, Parse&& parse) {
    // A reader found dead before this request was sent (idle exit, or killed from outside) is
    // replaced and the request sent again; one that dies while serving it is the file's fault.
    req.path_bytes = path.size();
    for (int attempt = 0; attempt < 2; ++attempt) {
      if (!start()) return false;
      std::uint64_t bytes = 0;
      const bool sent = sendAll(sock_, &req, sizeof req) && sendAll(sock_, path.data(), path.size());
      if (sent && recvAll(sock_, &bytes, sizeof bytes)) {
        MemReader r(mem_, bytes, path);
        try {
          parse(r);
        } catch (...) {
          shrink(bytes);
          throw;
        }
        shrink(bytes);
        return true;
      }
      const int status = reap();
      if (WIFEXITED(status) && WEXITSTATUS(status) == kIdleExit && attempt == 0) continue;
      if (WIFSIGNALED(status))
        throw DataError(path, "the HDF5 library crashed reading this file (" + signalName(WTERMSIG(status)) +
                                  "); the file is corrupt");
      throw DataError(path, "the HDF5 reader process failed (exit status " +
                                std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) +
                                "); the file is probably corrupt");
    }
    throw DataError(path, "the HDF5 reader process exited before reading the file");
  }

  /// Ensures a live reader; false when none can be made.
  bool start() {
    // A fork of the process that started the reader must not talk to it (the other process
    // does): forget it without touching it. A reader that ended between requests (idle exit,
    // killed from outside) is not this file's fault: forget it too.
    int status = 0;
    if (pid_ > 0 && (owner_ != ::getpid() || ::waitpid(pid_, &status, WNOHANG) == pid_)) forget();
    if (pid_ > 0) return true;
    if (forkUnsafe()) return false;
    int sv[2] = {-1, -1};
    mem_ = ::memfd_create("orient-hdf5", MFD_CLOEXEC);
    if (mem_ < 0) return false;
    if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) != 0) {
      ::close(mem_);
      mem_ = -1;
      return false;
    }
    const pid_t pid = ::fork();
    if (pid == 0) {
      ::close(sv[0]);
      readerMain(sv[1], mem_);
    }
    ::close(sv[1]);
    if (pid < 0) {
      ::close(sv[0]);
      ::close(mem_);
      mem_ = -1;
      return false;
    }
    pid_ = pid;
    owner_ = ::getpid();
    sock_ = sv[0];
    return true;
  }

  /// Waits for the (dead or dying) reader and returns its status; the next start() forks anew.
  int reap() {
    ::close(sock_);  // a reader still alive sees end of file and exits
    sock_ = -1;
    int status = 0;
    pid_t w = 0;
    do {
      w = ::waitpid(pid_, &status, 0);
    } while (w < 0 && errno == EINTR);
    if (w != pid_) status = 0;  // ECHILD: the caller ignores SIGCHLD; the status is gone
    forget();
    return status;
  }

  /// Drops this process's handles on the reader (the next start() forks a new one).
  void forget() {
    if (sock_ >= 0) ::close(sock_);
    if (mem_ >= 0) ::close(mem_);
    pid_ = -1;
    sock_ = mem_ = -1;
  }

  void shrink(std::uint64_t bytes) {
    // After a large trial the memory file gives its pages back; failing to is harmless.
    if (bytes > kShrinkBytes && ::ftruncate(mem_, 0) != 0) return;
  }

  void stop() {
    if (pid_ > 0 && owner_ == ::getpid()) reap();
  }

  std::mutex mutex_;
  pid_t pid_ = -1;
  pid_t owner_ = -1;
  int sock_ = -1;
  int mem_ = -1;
};

ReaderProcess& readerProcess() {
  static ReaderProcess p;
  return p;
}

}  // namespace

int detail::broadReaderPid() { return readerProcess().pid(); }

void detail::prepareBroadReader() { readerProcess().prepare(); }

BroadTrial detail::readBroadInChild(const std::string& path, BroadReader read) {
  return readerProcess().read(path, read);
}

namespace {
bool readBlockInChild(std::uint64_t stream, const std::string& path, std::uint64_t first, std::uint64_t count,
                      double* out, std::uint64_t& total_rows, double& rate) {
  return readerProcess().readBlock(stream, path, first, count, out, total_rows, rate);
}
void closeStreamInChild(std::uint64_t stream, const std::string& path) {
  readerProcess().closeStream(stream, path);
}
}  // namespace
#else
BroadTrial detail::readBroadInChild(const std::string& path, BroadReader read) { return read(path); }
int detail::broadReaderPid() { return -1; }
void detail::prepareBroadReader() {}
namespace {
bool readBlockInChild(std::uint64_t, const std::string&, std::uint64_t, std::uint64_t, double*,
                      std::uint64_t&, double&) {
  return false;
}
void closeStreamInChild(std::uint64_t, const std::string&) {}
}  // namespace
#endif

BroadTrial readBroad(const std::string& path) { return detail::readBroadInChild(path, &readBroadInProcess); }

// ---- BroadImuStream: blocks of rows from the reader process into one reused buffer ----

struct BroadImuStream::Impl {
  std::string path;
  std::uint64_t id = 0;
  std::size_t n = 0, pos = 0;
  double rate = 0.0;
  std::unique_ptr<detail::BroadImuBlocks> local;  // read in this process (no reader process here)
  std::vector<double> block;                      // gyr, acc, mag of one block (reused)

  /// Rows [first, first + count) into block; the reader process, or this one when none can be made.
  void fetch(std::size_t first, std::size_t count) {
    block.resize(9 * count);
    if (!local) {
      std::uint64_t rows = 0;
      double r = 0.0;
      if (readBlockInChild(id, path, first, count, block.data(), rows, r)) {
        if (rows != n || !(r == rate)) throw DataError(path, "the file changed while it was read");
        return;
      }
      local = std::make_unique<detail::BroadImuBlocks>(path);
      if (local->size() != n || !(local->samplingRate() == rate))
        throw DataError(path, "the file changed while it was read");
    }
    local->read(first, count, block.data(), block.data() + 3 * count, block.data() + 6 * count);
  }
};

BroadImuStream::BroadImuStream(const std::string& path) : impl_(std::make_unique<Impl>()) {
  static std::atomic<std::uint64_t> next_id{1};
  Impl& m = *impl_;
  m.path = path;
  m.id = next_id.fetch_add(1);
  std::uint64_t rows = 0;
  if (readBlockInChild(m.id, path, 0, 0, nullptr, rows, m.rate)) {
    m.n = static_cast<std::size_t>(rows);
    return;
  }
  m.local = std::make_unique<detail::BroadImuBlocks>(path);
  m.n = m.local->size();
  m.rate = m.local->samplingRate();
}

BroadImuStream::~BroadImuStream() {
  if (impl_ && !impl_->local) closeStreamInChild(impl_->id, impl_->path);
}

std::size_t BroadImuStream::size() const noexcept { return impl_->n; }
double BroadImuStream::samplingRate() const noexcept { return impl_->rate; }
std::size_t BroadImuStream::position() const noexcept { return impl_->pos; }

std::size_t BroadImuStream::read(std::span<ImuSample> out) {
  Impl& m = *impl_;
  const std::size_t count = std::min({out.size(), m.n - m.pos, static_cast<std::size_t>(kMaxBlockRows)});
  if (count == 0) return 0;
  m.fetch(m.pos, count);
  const double* g = m.block.data();
  const double* a = g + 3 * count;
  const double* b = g + 6 * count;
  for (std::size_t i = 0; i < count; ++i) {
    ImuSample& s = out[i];
    s.t = static_cast<double>(m.pos + i) / m.rate;
    s.gyr_body = Vec3<double>(g[3 * i], g[3 * i + 1], g[3 * i + 2]);
    s.acc_body = Vec3<double>(a[3 * i], a[3 * i + 1], a[3 * i + 2]);
    s.mag_body = Vec3<double>(b[3 * i], b[3 * i + 1], b[3 * i + 2]);
    s.has_mag = true;
  }
  m.pos += count;
  return count;
}

std::vector<ImuSample> readBroadImu(const std::string& path) {
  BroadImuStream in(path);
  std::vector<ImuSample> out(in.size());
  for (std::size_t at = 0; at < out.size();) {
    const std::size_t got = in.read(std::span<ImuSample>(out).subspan(at));
    if (got == 0) throw DataError(path, "fewer samples than the file declares");
    at += got;
  }
  return out;
}

}  // namespace orient
