#pragma once
/// \file Locale-independent number parsing for the text formats.

#include <algorithm>
#include <charconv>
#include <cstdint>
#include <cmath>
#include <string_view>

namespace sscreg::io {

/// Parses the whole of `s` as a double; false on anything else (including empty).
inline bool parse_double(std::string_view s, double& out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto r = std::from_chars(s.data(), s.data() + s.size(), out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

/// Parses a plain non-negative decimal integer (digits only) that fits 64 bits.
inline bool parse_count(std::string_view s, std::uint64_t& out) {
  if (s.empty()) return false;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

/// Decimal places a number is written with ("1.25" -> 2, "2.5e-03" -> 4, "12" -> 0).
inline int decimals_of(std::string_view s) {
  int exponent = 0;
  const auto e = s.find_first_of("eE");
  if (e != std::string_view::npos) {
    double x = 0;
    if (parse_double(s.substr(e + 1), x) && std::abs(x) < 400.0) exponent = static_cast<int>(x);
    s = s.substr(0, e);
  }
  const auto dot = s.find('.');
  const int mantissa = dot == std::string_view::npos ? 0 : static_cast<int>(s.size() - dot - 1);
  return std::clamp(mantissa - exponent, 0, 400);
}

/// Splits on `delim`; delim == ' ' splits on runs of blanks and tabs.
template <typename F>
inline void split_fields(std::string_view line, char delim, F&& f) {
  std::size_t i = 0;
  const std::size_t n = line.size();
  if (delim == ' ') {
    while (i < n) {
      while (i < n && (line[i] == ' ' || line[i] == '\t')) ++i;
      if (i >= n) break;
      const std::size_t b = i;
      while (i < n && line[i] != ' ' && line[i] != '\t') ++i;
      f(line.substr(b, i - b));
    }
    return;
  }
  std::size_t b = 0;
  for (i = 0; i <= n; ++i) {
    if (i == n || line[i] == delim) {
      std::string_view t = line.substr(b, i - b);
      while (!t.empty() && (t.front() == ' ' || t.front() == '\t')) t.remove_prefix(1);
      while (!t.empty() && (t.back() == ' ' || t.back() == '\t')) t.remove_suffix(1);
      f(t);
      b = i + 1;
    }
  }
}

}  // namespace sscreg::io
