// SPDX-License-Identifier: BSD-3-Clause
// flowslam/io/dataset: TartanAir (v1) monocular sequences: image_left/*.png and pose_left.txt (NED).
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "flowslam/core/error.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/io/dataset/concepts.hpp"
#include "flowslam/io/dataset/detail/sequence.hpp"
#include "flowslam/io/detail/parse.hpp"
#include "flowslam/io/settings.hpp"
#include "flowslam/io/trajectory.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// TartanAir has no time stamps; frames are spaced 1 / 10 s apart unless the settings give `Camera.fps`.
inline constexpr double kTartanAirFps = 10.0;

/// TartanAir's pinhole camera (TartanAir data_type.md): 640×480, fx = fy = 320, cx = 320, cy = 240, no distortion.
[[nodiscard]] inline CameraCalibration tartanair_default_camera() {
  CameraCalibration c;
  c.model = CameraCalibration::Model::pinhole_radtan;
  c.width = 640;
  c.height = 480;
  c.fx = 320.0;
  c.fy = 320.0;
  c.cx = 320.0;
  c.cy = 240.0;
  c.fps = kTartanAirFps;
  // TartanAir's images are RGB PNGs, which cv::imread hands back as BGR: Camera.RGB 0 (COLOR_BGR2GRAY) gives their
  // true luminance. (ORB-SLAM3's TUM/EuRoC files say 1, which on a BGR buffer swaps the red and blue weights; on
  // hospital P000 that grey image costs the initialization 12 frames, docs/pipeline.md.)
  c.rgb = false;
  return c;
}

// The NED → optical conversion (T_world_cam = P · T_ned_body · Pᵀ, DROID-SLAM's [1, 2, 0, 4, 5, 3, 6]) is
// tartanair_optical_from_ned in flowslam/io/trajectory.hpp.

/// A TartanAir v1 sequence folder:
///   image_left/NNNNNN_left.png  (all *.png, sorted by name; frame i ↔ line i of pose_left.txt)
///   pose_left.txt               (optional; `tx ty tz qx qy qz qw` per line, NED, camera-to-world)
///   sequence.yaml               (optional ORB-SLAM3 settings, used when no settings path is passed)
///   times.txt                   (optional, not in TartanAir itself: one time in seconds per image, KITTI-style;
///                                flowslam's sequence generator writes it to show dropped frames)
/// Poses are converted to the optical frame (see tartanair_optical_from_ned). Times: from times.txt when present,
/// else t_i = i / fps, fps = `Camera.fps` or kTartanAirFps. Without settings the camera is
/// tartanair_default_camera().
class TartanAirDataset : public detail::SequenceBase {
 public:
  explicit TartanAirDataset(const std::filesystem::path& root,
                            const std::optional<std::filesystem::path>& settings_path = std::nullopt) {
    detail::require_directory(root, "TartanAir sequence");
    root_ = root;
    name_ = "tartanair:" + detail::folder_name(root);
    if (const auto sp = detail::resolve_settings_path(root, settings_path)) {
      settings_ = read_settings(*sp, kTartanAirFps);
      adopt_settings_warnings();
    } else {
      settings_.camera = tartanair_default_camera();
    }
    const auto images = detail::list_images(root / "image_left", {".png"});
    frames_.resize(images.size());
    for (std::size_t i = 0; i < images.size(); ++i) {
      frames_[i].index = i;
      frames_[i].t_ns = detail::frame_time_from_fps(i, settings_.camera.fps);
      frames_[i].image_path = images[i];
    }
    std::error_code ec;
    if (std::filesystem::is_regular_file(root / "times.txt", ec)) {
      const auto times = detail::read_times_file(root / "times.txt", images.size(), root / "image_left");
      for (std::size_t i = 0; i < images.size(); ++i) frames_[i].t_ns = times[i];
    }
    const auto pose_file = root / "pose_left.txt";
    if (std::filesystem::exists(pose_file, ec)) {
      read_poses(pose_file, images.size(), (root / "image_left").string());
    } else {
      warnings_.push_back("no pose_left.txt in '" + root.string() + "': no ground truth");
    }
    fill_image_size_from_first_frame();
  }

 private:
  void read_poses(const std::filesystem::path& pose_file, std::size_t n_images, const std::string& image_dir) {
    const std::string file = pose_file.string();
    const auto lines = detail::read_data_lines(pose_file);
    if (lines.size() != n_images) {
      throw Error("TartanAir: '" + file + "' has " + std::to_string(lines.size()) + " poses but '" + image_dir +
                  "' has " + std::to_string(n_images) + " images");
    }
    static constexpr const char* kNames[] = {"tx", "ty", "tz", "qx", "qy", "qz", "qw"};
    for (std::size_t i = 0; i < lines.size(); ++i) {
      const auto& l = lines[i];
      const auto f = detail::split_fields(l.text);
      if (f.size() != 7) {
        throw ParseError(file, l.number, "expected 7 fields (tx ty tz qx qy qz qw), found " + std::to_string(f.size()));
      }
      double v[7];
      for (std::size_t k = 0; k < 7; ++k) v[k] = detail::expect_finite_double(f[k], file, l.number, kNames[k]);
      const Eigen::Quaterniond q = detail::checked_unit_quaternion(v[6], v[3], v[4], v[5], file, l.number);
      frames_[i].T_world_cam = tartanair_optical_from_ned(SE3d(q, Vec3d(v[0], v[1], v[2])));
    }
  }
};

static_assert(Dataset<TartanAirDataset>);

FLOWSLAM_END_NAMESPACE
