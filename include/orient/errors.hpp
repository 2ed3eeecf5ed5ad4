// orient — the library's error hierarchy and the process exit codes of the orient tools.
//
//   std::runtime_error
//   └── Error                 exit 1, anything not classified below
//       ├── UsageError        exit 2, bad option or parameter value
//       ├── DataError         exit 3, input readable but its content is wrong (file, line, column)
//       ├── CalibrationError  exit 3, no calibration from these samples / invalid calibration file
//       └── IoError           exit 4, file missing, a directory, unreadable or not writable
//
// Every error the library throws on bad input or a failed file operation is one of these; the CLI
// prints what() and exits with exit_code().
#pragma once

#include <cstddef>
#include <exception>
#include <stdexcept>
#include <string>

#include "orient/export.hpp"

namespace orient {

/// Process exit codes of the orient tools, by error class.
inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;  ///< anything not classified below
inline constexpr int kExitUsage = 2;    ///< bad command line / option value (UsageError)
inline constexpr int kExitData = 3;     ///< input readable but its content is wrong (DataError, ...)
inline constexpr int kExitIo = 4;       ///< file missing, unreadable or not writable (IoError)

/// Common base of orient's typed exceptions; exit_code() tells the CLI which exit status to use.
class ORIENT_API Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
  /// Exit status for this error class (kExitUsage, kExitData, kExitIo).
  [[nodiscard]] virtual int exit_code() const noexcept { return kExitFailure; }
};

/// Bad option value (unit name, column mapping, ...). Exit code 2.
class ORIENT_API UsageError : public Error {
 public:
  using Error::Error;
  [[nodiscard]] int exit_code() const noexcept override { return kExitUsage; }
};

/// The input could be read but its content is not what was expected. Exit code 3.
/// what() reads "FILE:LINE: column C (NAME): MESSAGE" (parts omitted when unknown).
class ORIENT_API DataError : public Error {
 public:
  /// @param file display name of the input; @param line 1-based line number (0 = not applicable);
  /// @param column 1-based field index (0 = not applicable); @param column_name header name ("" if
  /// unknown); @param message what was expected / found.
  DataError(std::string file, std::size_t line, std::size_t column, std::string column_name,
            std::string message);
  /// Convenience for errors that concern a whole file (no line / column).
  DataError(std::string file, std::string message);
  [[nodiscard]] int exit_code() const noexcept override { return kExitData; }
  [[nodiscard]] const std::string& file() const noexcept { return file_; }
  [[nodiscard]] std::size_t line() const noexcept { return line_; }
  [[nodiscard]] std::size_t column() const noexcept { return column_; }
  [[nodiscard]] const std::string& column_name() const noexcept { return column_name_; }
  /// The message without the location prefix.
  [[nodiscard]] const std::string& message() const noexcept { return message_; }

 private:
  std::string file_;
  std::size_t line_ = 0;
  std::size_t column_ = 0;
  std::string column_name_;
  std::string message_;
};

/// A file is missing, is a directory, cannot be opened, read or written. Exit code 4.
/// what() reads "FILE: MESSAGE".
class ORIENT_API IoError : public Error {
 public:
  IoError(std::string file, std::string message);
  [[nodiscard]] int exit_code() const noexcept override { return kExitIo; }
  [[nodiscard]] const std::string& file() const noexcept { return file_; }

 private:
  std::string file_;
};

/// A calibration cannot be computed (too few or degenerate samples, an implausible fit) or a
/// calibration file is invalid or cannot be written. what() says what is wrong and, for files,
/// names the file. Exit code 3, as for other input whose content is unfit.
class ORIENT_API CalibrationError : public Error {
 public:
  using Error::Error;
  [[nodiscard]] int exit_code() const noexcept override { return kExitData; }
};

/// Exit status for any exception: Error::exit_code() for orient errors, kExitFailure otherwise.
[[nodiscard]] ORIENT_API int exitCodeFor(const std::exception& e) noexcept;

}  // namespace orient
