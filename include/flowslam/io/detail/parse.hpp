// SPDX-License-Identifier: BSD-3-Clause
// flowslam/io: strict text parsers shared by the dataset and trajectory readers (exact timestamps, finite numbers).
#pragma once

#include <charconv>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include <Eigen/Geometry>

#include "flowslam/core/error.hpp"
#include "flowslam/core/types.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

namespace detail {

/// True for the ASCII white-space characters (space, \t, \n, \v, \f, \r); locale-independent.
[[nodiscard]] constexpr bool is_space(char c) noexcept {
  return c == ' ' || c == '\t' || c == '\n' || c == '\v' || c == '\f' || c == '\r';
}

/// `s` without leading and trailing ASCII white space (so a CRLF line loses its '\r').
[[nodiscard]] constexpr std::string_view trim(std::string_view s) noexcept {
  std::size_t b = 0;
  std::size_t e = s.size();
  while (b < e && is_space(s[b])) ++b;
  while (e > b && is_space(s[e - 1])) --e;
  return s.substr(b, e - b);
}

/// Splits `line` at any character of `seps`.
///
/// White-space separators collapse: a run of them (and any at either end) delimits nothing extra. Every other
/// separator (e.g. ',') delimits exactly one field, so "1,,3" gives {"1", "", "3"} and "1,2," gives
/// {"1", "2", ""}: an empty CSV cell is kept so that the caller can report it. Every field is trimmed.
/// An empty or all-blank line gives no fields.
[[nodiscard]] inline std::vector<std::string_view> split_fields(std::string_view line,
                                                                std::string_view seps = " \t,") {
  std::vector<std::string_view> fields;
  const auto is_sep = [&](char c) { return seps.find(c) != std::string_view::npos; };
  // '\r' always counts as white space so that CRLF files parse like LF files.
  const auto is_ws_sep = [&](char c) { return (is_sep(c) && is_space(c)) || c == '\r'; };
  const auto is_hard_sep = [&](char c) { return is_sep(c) && !is_space(c); };

  std::size_t i = 0;
  const std::size_t n = line.size();
  while (i < n && is_ws_sep(line[i])) ++i;
  if (i == n) return fields;
  while (true) {
    // One field runs until the next separator of either kind.
    const std::size_t start = i;
    while (i < n && !is_ws_sep(line[i]) && !is_hard_sep(line[i])) ++i;
    fields.push_back(trim(line.substr(start, i - start)));
    // Skip white space; at most one hard separator follows.
    while (i < n && is_ws_sep(line[i])) ++i;
    if (i == n) break;
    if (is_hard_sep(line[i])) {
      ++i;
      while (i < n && is_ws_sep(line[i])) ++i;
      if (i == n) {  // "a,b," : a trailing empty cell
        fields.emplace_back();
        break;
      }
    }
  }
  return fields;
}

/// Parses a whole field as a finite double (e.g. "1.5", "-2e-3", "+4"); nullopt for empty text, NaN, ±inf,
/// out-of-range values, surrounding white space or any trailing character.
///
/// Uses std::from_chars (locale-independent, correctly rounded) rather than strtod.
[[nodiscard]] inline std::optional<double> parse_finite_double(std::string_view s) noexcept {
  if (!s.empty() && s.front() == '+') {  // from_chars rejects '+'; accept one, but not "+-1"
    s.remove_prefix(1);
    if (!s.empty() && s.front() == '-') return std::nullopt;
  }
  if (s.empty()) return std::nullopt;
  // from_chars accepts "inf"/"nan" spellings; only digits, '.', sign and exponent may appear here.
  for (const char c : s) {
    const bool ok = (c >= '0' && c <= '9') || c == '.' || c == '-' || c == '+' || c == 'e' || c == 'E';
    if (!ok) return std::nullopt;
  }
  double value = 0.0;
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), value, std::chars_format::general);
  if (ec != std::errc() || ptr != s.data() + s.size() || !std::isfinite(value)) return std::nullopt;
  return value;
}

/// Parses a whole field as a base-10 int64 ("42", "-7", "+3"); nullopt on overflow or any other character.
[[nodiscard]] inline std::optional<std::int64_t> parse_int64(std::string_view s) noexcept {
  if (!s.empty() && s.front() == '+') {
    s.remove_prefix(1);
    if (!s.empty() && s.front() == '-') return std::nullopt;
  }
  if (s.empty()) return std::nullopt;
  std::int64_t value = 0;
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), value, 10);
  if (ec != std::errc() || ptr != s.data() + s.size()) return std::nullopt;
  return value;
}

/// Parses a time in SECONDS written as decimal text into integer nanoseconds, exactly: by moving the decimal
/// point in the digit string, never through a double. Accepts "1305031102.175304", "-0.5", "12",
/// ".25", "3.", and exponent notation "1.403638128940097094e+09" (numpy's `%.18e`).
///
/// Digits below one nanosecond are rounded to the nearest nanosecond, ties away from zero (a `%.18e` time
/// below 10^9 s carries such digits). Returns nullopt for empty text, white space, any other character, a
/// missing mantissa, NaN/inf and values outside the int64 nanosecond range (about ±292 years).
[[nodiscard]] inline std::optional<TimestampNs> parse_timestamp_ns(std::string_view s) noexcept {
  bool negative = false;
  std::size_t i = 0;
  if (i < s.size() && (s[i] == '+' || s[i] == '-')) {
    negative = s[i] == '-';
    ++i;
  }
  // Mantissa: the significant digits (leading zeros dropped) and the count of digits after the point.
  std::string digits;
  long frac_digits = 0;
  bool any_digit = false;
  bool seen_point = false;
  for (; i < s.size(); ++i) {
    const char c = s[i];
    if (c >= '0' && c <= '9') {
      any_digit = true;
      if (seen_point) ++frac_digits;
      if (!(digits.empty() && c == '0')) digits.push_back(c);
    } else if (c == '.' && !seen_point) {
      seen_point = true;
    } else {
      break;
    }
  }
  if (!any_digit) return std::nullopt;
  long exponent = 0;
  if (i < s.size() && (s[i] == 'e' || s[i] == 'E')) {
    ++i;
    bool exp_negative = false;
    if (i < s.size() && (s[i] == '+' || s[i] == '-')) {
      exp_negative = s[i] == '-';
      ++i;
    }
    if (i == s.size()) return std::nullopt;
    for (; i < s.size(); ++i) {
      const char c = s[i];
      if (c < '0' || c > '9') return std::nullopt;
      if (exponent > 100000) return std::nullopt;  // absurd exponent: refuse rather than overflow `long`
      exponent = exponent * 10 + (c - '0');
    }
    if (exp_negative) exponent = -exponent;
  }
  if (i != s.size()) return std::nullopt;
  if (digits.empty()) return TimestampNs{0};  // "0", "0.000", "-0e5"

  // value_ns = digits × 10^shift, with shift = exponent − frac_digits + 9.
  const long shift = exponent - frac_digits + 9;
  const long n = static_cast<long>(digits.size());
  // Integer part: the first n + shift digits (padded with zeros when shift > 0); the rest is below 1 ns.
  const long int_len = n + shift;
  if (int_len > 19) return std::nullopt;  // > 10^19 ns cannot fit int64 (max ≈ 9.22e18)
  constexpr std::uint64_t kMax = static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max());
  std::uint64_t magnitude = 0;
  for (long k = 0; k < int_len; ++k) {
    const std::uint64_t d = k < n ? static_cast<std::uint64_t>(digits[static_cast<std::size_t>(k)] - '0') : 0U;
    if (magnitude > (std::numeric_limits<std::uint64_t>::max() - d) / 10U) return std::nullopt;
    magnitude = magnitude * 10U + d;
  }
  // Round half away from zero on the first dropped digit (digits are significant, so any later non-zero
  // digit only matters for exact ties, which round away from zero anyway).
  if (int_len < n) {
    const long first_dropped = int_len < 0 ? -1 : int_len;  // beyond the rounding digit when int_len < 0
    if (first_dropped >= 0 && digits[static_cast<std::size_t>(first_dropped)] >= '5') ++magnitude;
  }
  if (magnitude > kMax) return std::nullopt;
  const auto value = static_cast<std::int64_t>(magnitude);
  return negative ? -value : value;
}

/// One non-blank, non-comment line of a text file: its 1-based number and its trimmed text.
struct TextLine {
  long number = 0;
  std::string text;
};

/// Reads `path` as lines, dropping blank lines and lines whose first non-blank character is `comment`
/// (pass '\0' to keep them). Throws flowslam::Error naming the file when it cannot be opened.
[[nodiscard]] inline std::vector<TextLine> read_data_lines(const std::filesystem::path& path, char comment = '#') {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot open '" + path.string() + "' for reading");
  std::vector<TextLine> lines;
  std::string raw;
  long number = 0;
  while (std::getline(in, raw)) {
    ++number;
    const std::string_view t = trim(raw);
    if (t.empty()) continue;
    if (comment != '\0' && t.front() == comment) continue;
    lines.push_back(TextLine{number, std::string(t)});
  }
  if (in.bad()) throw Error("I/O error while reading '" + path.string() + "'");
  return lines;
}

/// parse_finite_double, throwing ParseError(file, line, "<what>: '<field>' is not a finite number").
[[nodiscard]] inline double expect_finite_double(std::string_view field, const std::string& file, long line,
                                                 std::string_view what) {
  if (const auto v = parse_finite_double(field)) return *v;
  throw ParseError(file, line, std::string(what) + ": '" + std::string(field) + "' is not a finite number");
}

/// parse_timestamp_ns, throwing ParseError(file, line, ...) on failure.
[[nodiscard]] inline TimestampNs expect_timestamp_ns(std::string_view field, const std::string& file, long line,
                                                     std::string_view what = "timestamp") {
  if (const auto v = parse_timestamp_ns(field)) return *v;
  throw ParseError(file, line,
                   std::string(what) + ": '" + std::string(field) + "' is not a time in seconds (decimal text)");
}

/// parse_int64, throwing ParseError(file, line, ...) on failure.
[[nodiscard]] inline std::int64_t expect_int64(std::string_view field, const std::string& file, long line,
                                               std::string_view what) {
  if (const auto v = parse_int64(field)) return *v;
  throw ParseError(file, line, std::string(what) + ": '" + std::string(field) + "' is not an integer");
}

/// Tolerance on | |q| − 1 | within which a file's quaternion is silently renormalised; beyond it the
/// file is rejected (text files keep 6–9 digits, so a real rotation is always well within 1e-3).
inline constexpr double kQuaternionNormTolerance = 1e-3;

/// Builds a unit quaternion from file values; normalises it when | |q| − 1 | ≤ kQuaternionNormTolerance,
/// else throws ParseError(file, line, ...) giving the norm.
[[nodiscard]] inline Eigen::Quaterniond checked_unit_quaternion(double qw, double qx, double qy, double qz,
                                                                const std::string& file, long line) {
  Eigen::Quaterniond q(qw, qx, qy, qz);
  const double norm = q.norm();
  if (!(std::abs(norm - 1.0) <= kQuaternionNormTolerance)) {
    throw ParseError(file, line,
                     "quaternion is not unit (norm " + std::to_string(norm) + ", tolerance " +
                         std::to_string(kQuaternionNormTolerance) + ")");
  }
  q.normalize();
  return q;
}

}  // namespace detail

FLOWSLAM_END_NAMESPACE
