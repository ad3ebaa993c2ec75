// SPDX-License-Identifier: BSD-3-Clause
// Test support: where the real data lives, and a clear skip where it does not.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>

#include <catch2/catch.hpp>

namespace flowslam::testing {

/// $FLOWSLAM_DATA, else ../shared/data beside the source root.
inline std::filesystem::path data_root() {
  if (const char* env = std::getenv("FLOWSLAM_DATA"); env != nullptr && *env != '\0') return env;
  return FLOWSLAM_DEFAULT_DATA_DIR;
}

/// The data sub-folder `rel`, or nullopt (after a Catch2 WARN naming it) when it is absent.
inline std::optional<std::filesystem::path> data_dir(const std::string& rel) {
  const auto dir = data_root() / rel;
  if (!std::filesystem::exists(dir)) return std::nullopt;
  return dir;
}

}  // namespace flowslam::testing

/// Returns from the current test case with a clear "skipped" message when the data folder is absent.
#define FLOWSLAM_REQUIRE_DATA(var, rel)                                                          \
  const auto var##_opt = ::flowslam::testing::data_dir(rel);                                     \
  if (!var##_opt) {                                                                              \
    WARN("SKIPPED: real data folder '" << (::flowslam::testing::data_root() / (rel)).string()    \
                                       << "' is absent (set FLOWSLAM_DATA to point at it)");     \
    return;                                                                                      \
  }                                                                                              \
  const std::filesystem::path var = *var##_opt
