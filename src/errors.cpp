// orient — the error classes: their messages and the exit code of an exception (see errors.hpp).
#include "orient/errors.hpp"

#include <string>
#include <utility>

namespace orient {

namespace {

std::string formatDataError(const std::string& file, std::size_t line, std::size_t column,
                            const std::string& column_name, const std::string& message) {
  std::string s = file;
  if (line > 0) s.append(":").append(std::to_string(line));
  s.append(": ");
  if (column > 0) {
    s.append("column ").append(std::to_string(column));
    if (!column_name.empty()) s.append(" (").append(column_name).append(")");
    s.append(": ");
  }
  s += message;
  return s;
}

}  // namespace

DataError::DataError(std::string file, std::size_t line, std::size_t column, std::string column_name,
                     std::string message)
    : Error(formatDataError(file, line, column, column_name, message)),
      file_(std::move(file)),
      line_(line),
      column_(column),
      column_name_(std::move(column_name)),
      message_(std::move(message)) {}

DataError::DataError(std::string file, std::string message)
    : DataError(std::move(file), 0, 0, {}, std::move(message)) {}

IoError::IoError(std::string file, std::string message)
    : Error(file + ": " + message), file_(std::move(file)) {}

int exitCodeFor(const std::exception& e) noexcept {
  if (const auto* oe = dynamic_cast<const Error*>(&e)) return oe->exit_code();
  return kExitFailure;
}

}  // namespace orient
