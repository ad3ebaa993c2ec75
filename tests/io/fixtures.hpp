// SPDX-License-Identifier: BSD-3-Clause
// Test support for io/: a scratch folder per test, and writers for the small text and image fixtures.
#pragma once

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <system_error>
#include <utility>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "flowslam/core/error.hpp"

namespace flowslam::testing {

/// A fresh empty folder under the system temp dir, removed with everything in it on destruction.
class TempDir {
 public:
  TempDir() {
    static std::atomic<int> counter{0};
    const auto stamp = std::chrono::steady_clock::now().time_since_epoch().count();
    path_ = std::filesystem::temp_directory_path() /
            ("flowslam_io_" + std::to_string(stamp) + "_" + std::to_string(counter++));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  [[nodiscard]] const std::filesystem::path& path() const noexcept { return path_; }
  [[nodiscard]] std::filesystem::path operator/(const std::string& rel) const { return path_ / rel; }

 private:
  std::filesystem::path path_;
};

/// Writes `text` to `path` (creating parent folders), byte for byte.
inline void write_text(const std::filesystem::path& path, const std::string& text) {
  std::filesystem::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
  if (!out) throw std::runtime_error("test fixture: cannot write " + path.string());
}

/// Writes a small 3-channel BGR image whose pixels are (b, g, r) (creating parent folders).
inline void write_image(const std::filesystem::path& path, int width = 8, int height = 6, int b = 10, int g = 120,
                        int r = 240) {
  std::filesystem::create_directories(path.parent_path());
  const cv::Mat img(height, width, CV_8UC3, cv::Scalar(b, g, r));
  if (!cv::imwrite(path.string(), img)) throw std::runtime_error("test fixture: cannot write " + path.string());
}

/// Writes a small single-channel image of constant `value`.
inline void write_gray_image(const std::filesystem::path& path, int width = 8, int height = 6, int value = 77) {
  std::filesystem::create_directories(path.parent_path());
  const cv::Mat img(height, width, CV_8UC1, cv::Scalar(value));
  if (!cv::imwrite(path.string(), img)) throw std::runtime_error("test fixture: cannot write " + path.string());
}

/// what() of the flowslam::Error that `f()` throws, or "<no error>" (any other exception propagates, and fails).
template <typename F>
std::string error_of(F&& f) {
  try {
    std::forward<F>(f)();
  } catch (const ::flowslam::Error& e) {
    return e.what();
  }
  return "<no error>";
}

}  // namespace flowslam::testing
