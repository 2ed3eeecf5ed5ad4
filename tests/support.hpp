// Shared helpers of the orient test programs: temporary directories, whole-file reads and writes,
// and running a program (the orient CLI) with its exit status and output captured.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>

namespace orient::test {

namespace fs = std::filesystem;

/// Whole content of a file, bytes as stored ("" when it cannot be read).
inline std::string readFile(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// Writes `content` to `p` (created or truncated), bytes as given.
inline void writeFile(const fs::path& p, std::string_view content) {
  std::ofstream(p, std::ios::binary) << content;
}

/// A new, empty directory under the system's temporary directory, removed with everything in it
/// when the object goes out of scope. The name is `prefix`, the process id and a per-process count,
/// plus a random number, so tests running in parallel (one process per test under CTest) never share
/// one.
class TempDir {
 public:
  explicit TempDir(std::string_view prefix = "orient_test") {
    static std::atomic<unsigned> count{0};
    path_ =
        fs::temp_directory_path() / (std::string(prefix) + "_" + std::to_string(::getpid()) + "_" +
                                     std::to_string(count++) + "_" + std::to_string(std::random_device{}()));
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  [[nodiscard]] const fs::path& path() const { return path_; }
  /// Path of `name` inside the directory, as a string (the file need not exist).
  [[nodiscard]] std::string file(const std::string& name) const { return (path_ / name).string(); }
  /// Writes `content` to `name` inside the directory and returns its path.
  fs::path write(const std::string& name, std::string_view content) const {
    const fs::path p = path_ / name;
    writeFile(p, content);
    return p;
  }

 private:
  fs::path path_;
};

/// Exit status and output of a finished process.
struct ProcessResult {
  int code = -1;    ///< exit status; -1 when it did not exit normally (killed by a signal)
  std::string out;  ///< standard output
  std::string err;  ///< standard error
  /// Both streams, standard output first.
  [[nodiscard]] std::string output() const { return out + err; }
};

/// Runs `command` through /bin/sh (it may hold redirections and pipes) with its standard output
/// written to `out` and its standard error to `err` (both to the one file when they are the same).
/// Returns the exit status; -1 when it did not exit normally (killed by a signal).
inline int runShellTo(const std::string& command, const fs::path& out, const fs::path& err) {
  // Built by append: GCC 12 reports a false -Wrestrict on "literal" + std::string.
  std::string cmd = "( ";
  cmd.append(command).append(" ) >'").append(out.string()).append("' 2>");
  if (out == err) {
    cmd.append("&1");
  } else {
    cmd.append("'").append(err.string()).append("'");
  }
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

/// Runs `command` through /bin/sh (it may hold redirections and pipes), with standard output and
/// standard error captured in files of `scratch` (a directory that exists).
inline ProcessResult runShell(const std::string& command, const fs::path& scratch) {
  static std::atomic<unsigned> count{0};
  const std::string k = std::to_string(::getpid()) + "_" + std::to_string(count++);
  const fs::path o = scratch / ("stdout_" + k + ".txt");
  const fs::path e = scratch / ("stderr_" + k + ".txt");
  ProcessResult r;
  r.code = runShellTo(command, o, e);
  r.out = readFile(o);
  r.err = readFile(e);
  std::error_code ec;
  fs::remove(o, ec);
  fs::remove(e, ec);
  return r;
}

/// Runs the program `exe` with `args` (shell words, quoted by the caller where needed).
inline ProcessResult runProgram(const fs::path& exe, const std::string& args, const fs::path& scratch) {
  std::string command = "'";
  command.append(exe.string()).append("' ").append(args);
  return runShell(command, scratch);
}

}  // namespace orient::test
