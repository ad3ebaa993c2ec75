// SPDX-License-Identifier: BSD-3-Clause
// flowslam/io/dataset: the Dataset concept every sequence reader models, and its frame record.
#pragma once

#include <concepts>
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "flowslam/core/error.hpp"
#include "flowslam/core/types.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/io/settings.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// One image of a sequence.
struct FrameRecord {
  std::size_t index = 0;                ///< 0-based position in the sequence
  TimestampNs t_ns = 0;                 ///< capture time, integer nanoseconds (strictly increasing)
  std::filesystem::path image_path;     ///< the image file (read lazily by load_image)
  std::optional<SE3d> T_world_cam;      ///< ground-truth camera-to-world pose (camera optical frame), if known
};

/// A monocular image sequence: frames with times (and optional ground truth), one calibrated camera, and
/// lazy image loading. `load_image(i)` returns an 8-bit single-channel image (CV_8UC1) or throws
/// flowslam::Error naming the path.
template <typename D>
concept Dataset = requires(const D& d, std::size_t i) {
  { d.frames() } -> std::same_as<const std::vector<FrameRecord>&>;
  { d.camera() } -> std::same_as<const CameraCalibration&>;
  { d.name() } -> std::convertible_to<std::string>;
  { d.load_image(i) } -> std::same_as<cv::Mat>;
  { d.size() } -> std::convertible_to<std::size_t>;
};

/// Reads `path` as an 8-bit grey image the way ORB-SLAM3's Tracking::GrabImageMonocular does: cv::imread
/// unchanged, then a 3-channel image goes through cv::COLOR_RGB2GRAY when `rgb` (ORB-SLAM3's `Camera.RGB`)
/// else cv::COLOR_BGR2GRAY, and a 4-channel one through RGBA2GRAY / BGRA2GRAY. Throws flowslam::Error
/// naming the path when the file is missing, unreadable, or not 8-bit.
[[nodiscard]] inline cv::Mat load_gray_image(const std::filesystem::path& path, bool rgb) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw Error("image '" + path.string() + "' does not exist");
  cv::Mat img;
  try {
    img = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw Error("cannot read image '" + path.string() + "': " + e.err);
  }
  if (img.empty()) throw Error("cannot read image '" + path.string() + "' (not an image OpenCV can decode)");
  if (img.depth() != CV_8U) throw Error("image '" + path.string() + "' is not 8-bit; flowslam reads 8-bit images");
  cv::Mat gray;
  switch (img.channels()) {
    case 1: return img;
    case 3: cv::cvtColor(img, gray, rgb ? cv::COLOR_RGB2GRAY : cv::COLOR_BGR2GRAY); return gray;
    case 4: cv::cvtColor(img, gray, rgb ? cv::COLOR_RGBA2GRAY : cv::COLOR_BGRA2GRAY); return gray;
    default:
      throw Error("image '" + path.string() + "' has " + std::to_string(img.channels()) + " channels");
  }
}

FLOWSLAM_END_NAMESPACE
