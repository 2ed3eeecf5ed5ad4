// orient — internal: the small text helpers the library and the CLI share (trimming, lower case,
// case-insensitive comparison), ASCII only. Not installed.
#pragma once

#include <cctype>
#include <cstddef>
#include <string>
#include <string_view>

namespace orient::detail {

/// True for the ASCII white-space characters of std::isspace in the C locale.
[[nodiscard]] inline bool isSpace(char c) noexcept {
  return std::isspace(static_cast<unsigned char>(c)) != 0;
}

/// `s` without leading and trailing white space (std::isspace).
[[nodiscard]] inline std::string_view trim(std::string_view s) noexcept {
  while (!s.empty() && isSpace(s.front())) s.remove_prefix(1);
  while (!s.empty() && isSpace(s.back())) s.remove_suffix(1);
  return s;
}

/// `s` without leading and trailing spaces and tabs only.
[[nodiscard]] inline std::string_view trimBlanks(std::string_view s) noexcept {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

/// ASCII lower-case copy of `s`.
[[nodiscard]] inline std::string lower(std::string_view s) {
  std::string r(s);
  for (char& c : r) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return r;
}

/// ASCII case-insensitive equality.
[[nodiscard]] inline bool iequals(std::string_view a, std::string_view b) noexcept {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(a[i])) != std::tolower(static_cast<unsigned char>(b[i])))
      return false;
  }
  return true;
}

}  // namespace orient::detail
