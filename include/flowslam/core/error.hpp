// SPDX-License-Identifier: BSD-3-Clause
// flowslam/core: the boundary error type and the assertion macro.
//
// Bad files and bad settings raise flowslam::Error at the boundary (io/, eval/, programs), with the
// file and line (or key) that caused it; inside the tracking loop failures are values, not exceptions.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <utility>

#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// Error raised for bad input: malformed files, wrong settings, impossible requests.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

/// Error located in a text file: "FILE:LINE: message".
class ParseError : public Error {
 public:
  ParseError(std::string file, long line, const std::string& message)
      : Error(file + ":" + std::to_string(line) + ": " + message), file_(std::move(file)), line_(line) {}
  [[nodiscard]] const std::string& file() const noexcept { return file_; }
  [[nodiscard]] long line() const noexcept { return line_; }

 private:
  std::string file_;
  long line_;
};

namespace detail {
[[noreturn]] inline void assert_failed(const char* expr, const char* msg, const char* file, int line) {
  std::fprintf(stderr, "flowslam: assertion '%s' failed at %s:%d: %s\n", expr, file, line, msg);
  std::abort();
}
}  // namespace detail

FLOWSLAM_END_NAMESPACE

/// Programming-error check (always on; cheap conditions only). Bad *input* throws flowslam::Error.
#define FLOWSLAM_ASSERT(cond, msg)                                                      \
  do {                                                                                  \
    if (!(cond)) ::flowslam::detail::assert_failed(#cond, msg, __FILE__, __LINE__);     \
  } while (false)
