// SPDX-License-Identifier: BSD-3-Clause
// flowslam/io/dataset: UZH-FPV drone racing sequences (left_images.txt, rpg-format groundtruth.txt, fisheye camera).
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

/// A UZH-FPV sequence folder (Delmerico et al., ICRA 2019):
///   left_images.txt  `id timestamp image_name` per line ('#' comments), seconds, strictly increasing
///   <image_name>     e.g. img/image_0_0.png, relative to the folder
///   groundtruth.txt  optional, rpg format `timestamp tx ty tz qx qy qz qw` of the IMU body in the world
/// The camera (a KannalaBrandt8 equidistant fisheye for the Snapdragon's) comes from the settings file, explicit
/// or root/sequence.yaml; there is none built in, so its absence is an error. Ground truth: T_world_cam =
/// T_world_imu(t) · T_imu_cam with T_imu_cam the settings' `Tbc` / `IMU.T_b_c1`; when the settings give none,
/// T_imu_cam is taken as the identity (and a warning says so). Interpolated as detail::pose_at (0.02 s).
class UzhFpvDataset : public detail::SequenceBase {
 public:
  explicit UzhFpvDataset(const std::filesystem::path& root,
                         const std::optional<std::filesystem::path>& settings_path = std::nullopt) {
    detail::require_directory(root, "UZH-FPV sequence");
    root_ = root;
    name_ = "uzh_fpv:" + detail::folder_name(root);
    const auto sp = detail::resolve_settings_path(root, settings_path);
    if (!sp) {
      throw Error("UZH-FPV sequence '" + root.string() + "': a settings file is required (the fisheye "
                  "calibration); pass one or put sequence.yaml in the folder");
    }
    settings_ = read_settings(*sp);
    adopt_settings_warnings();

    const auto list = root / "left_images.txt";
    detail::require_file(list, "UZH-FPV image list");
    const std::string file = list.string();
    const auto lines = detail::read_data_lines(list);
    if (lines.empty()) throw Error("UZH-FPV image list '" + file + "' has no images");
    std::optional<TimestampNs> prev;
    for (const auto& l : lines) {
      const auto f = detail::split_fields(l.text, " \t");
      if (f.size() != 3) {
        throw ParseError(file, l.number, "expected 'id timestamp image_name', found " + std::to_string(f.size()) + " fields");
      }
      (void)detail::expect_int64(f[0], file, l.number, "id");
      const TimestampNs t = detail::expect_timestamp_ns(f[1], file, l.number);
      detail::require_increasing(prev, t, file, l.number);
      prev = t;
      frames_.push_back(FrameRecord{frames_.size(), t, root / std::string(f[2]), std::nullopt});
    }
    require_images_exist();
    fill_image_size_from_first_frame();

    const auto gt = root / "groundtruth.txt";
    std::error_code ec;
    if (std::filesystem::is_regular_file(gt, ec)) {
      SE3d T_imu_cam;
      if (settings_.T_body_cam) {
        T_imu_cam = *settings_.T_body_cam;
      } else {
        warnings_.push_back("settings give no Tbc / IMU.T_b_c1: the IMU ground truth is used as the camera pose");
      }
      detail::associate_ground_truth(frames_, detail::read_tum_poses(gt), T_imu_cam, warnings_, gt.string());
    } else {
      warnings_.push_back("no '" + gt.string() + "': no ground truth");
    }
  }
};

static_assert(Dataset<UzhFpvDataset>);

FLOWSLAM_END_NAMESPACE
