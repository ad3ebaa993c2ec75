// SPDX-License-Identifier: BSD-3-Clause
// flowslam/io/dataset: TUM RGB-D / TUM mono-style sequences (rgb.txt + groundtruth.txt), colour images only.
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
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// The standard calibration of the TUM RGB-D Kinects (`freiburg` = 1, 2 or 3), as published on the benchmark's
/// "File Formats" page and in ORB-SLAM3's TUM1/2/3.yaml: 640×480, 30 Hz, Camera.RGB 1, distortion
/// {k1 k2 p1 p2 k3} (none for freiburg3, whose images are already undistorted).
[[nodiscard]] inline CameraCalibration tum_rgbd_camera(int freiburg) {
  CameraCalibration c;
  c.model = CameraCalibration::Model::pinhole_radtan;
  c.width = 640;
  c.height = 480;
  c.fps = 30.0;
  c.rgb = true;
  switch (freiburg) {
    case 1:
      c.fx = 517.306408, c.fy = 516.469215, c.cx = 318.643040, c.cy = 255.313989;
      c.distortion = {0.262383, -0.953104, -0.005358, 0.002628, 1.163314};
      break;
    case 2:
      c.fx = 520.908620, c.fy = 521.007327, c.cx = 325.141442, c.cy = 249.701764;
      c.distortion = {0.231222, -0.784899, -0.003257, -0.000105, 0.917205};
      break;
    case 3:
      c.fx = 535.4, c.fy = 539.2, c.cx = 320.1, c.cy = 247.6;
      break;
    default:
      throw Error("TUM RGB-D: no camera 'freiburg" + std::to_string(freiburg) + "' (1, 2 or 3)");
  }
  return c;
}

/// Which TUM Kinect a folder name names: "freiburg1/2/3" (e.g. rgbd_dataset_freiburg1_xyz) or "fr1/2/3"; 0 if none.
[[nodiscard]] inline int tum_freiburg_from_name(const std::string& folder_name) {
  for (int k = 1; k <= 3; ++k) {
    const std::string d = std::to_string(k);
    if (folder_name.find("freiburg" + d) != std::string::npos) return k;
  }
  for (int k = 1; k <= 3; ++k) {
    if (folder_name.find("fr" + std::to_string(k)) != std::string::npos) return k;
  }
  return 0;
}

/// A TUM RGB-D (or TUM-layout monocular) sequence folder:
///   rgb.txt          `timestamp path` per line ('#' comments), seconds as decimal text, strictly increasing
///   groundtruth.txt  optional, `timestamp tx ty tz qx qy qz qw` of the colour camera's optical centre
/// Camera: the settings file (explicit, or root/sequence.yaml) if any, else tum_rgbd_camera() of the Kinect named
/// in the folder name (tum_freiburg_from_name); neither is an error. Ground truth is interpolated at each image
/// time (detail::pose_at, 0.02 s as in the benchmark's associate.py).
class TumDataset : public detail::SequenceBase {
 public:
  explicit TumDataset(const std::filesystem::path& root,
                      const std::optional<std::filesystem::path>& settings_path = std::nullopt) {
    detail::require_directory(root, "TUM sequence");
    root_ = root;
    const std::string folder = detail::folder_name(root);
    name_ = "tum:" + folder;
    if (const auto sp = detail::resolve_settings_path(root, settings_path)) {
      settings_ = read_settings(*sp);
      adopt_settings_warnings();
    } else {
      const int fr = tum_freiburg_from_name(folder);
      if (fr == 0) {
        throw Error("TUM sequence '" + root.string() + "': no settings file, and the folder name names no Kinect "
                    "(freiburg1/2/3) to take the standard calibration from");
      }
      settings_.camera = tum_rgbd_camera(fr);
      warnings_.push_back("camera: the standard TUM freiburg" + std::to_string(fr) + " calibration (from the folder name)");
    }

    const auto list = root / "rgb.txt";
    detail::require_file(list, "TUM image list");
    const std::string file = list.string();
    const auto lines = detail::read_data_lines(list);
    if (lines.empty()) throw Error("TUM image list '" + file + "' has no images");
    std::optional<TimestampNs> prev;
    for (const auto& l : lines) {
      const auto f = detail::split_fields(l.text, " \t");
      if (f.size() != 2) {
        throw ParseError(file, l.number, "expected 'timestamp path', found " + std::to_string(f.size()) + " fields");
      }
      const TimestampNs t = detail::expect_timestamp_ns(f[0], file, l.number);
      detail::require_increasing(prev, t, file, l.number);
      prev = t;
      frames_.push_back(FrameRecord{frames_.size(), t, root / std::string(f[1]), std::nullopt});
    }
    require_images_exist();
    fill_image_size_from_first_frame();

    const auto gt = root / "groundtruth.txt";
    std::error_code ec;
    if (std::filesystem::is_regular_file(gt, ec)) {
      detail::associate_ground_truth(frames_, detail::read_tum_poses(gt), SE3d(), warnings_, gt.string());
    } else {
      warnings_.push_back("no '" + gt.string() + "': no ground truth");
    }
  }
};

static_assert(Dataset<TumDataset>);

FLOWSLAM_END_NAMESPACE
