// SPDX-License-Identifier: BSD-3-Clause
// Test support: an empty scratch folder per test.
#pragma once

#include <filesystem>
#include <string>

namespace flowslam::testing {

/// <tmp>/flowslam_test_<name>, emptied and created.
inline std::filesystem::path fresh_temp_dir(const std::string& name) {
  const auto d = std::filesystem::temp_directory_path() / ("flowslam_test_" + name);
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

}  // namespace flowslam::testing
