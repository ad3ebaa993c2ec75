// SPDX-License-Identifier: BSD-3-Clause
// flowslam/io/dataset: KITTI odometry sequences (image_0, times.txt, calib.txt, optional poses).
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

/// KITTI's camera rate (Geiger et al. 2012: 10 Hz).
inline constexpr double kKittiFps = 10.0;

/// Reads one row of 12 numbers, a row-major 3×4 [R | t], into an SE3d. R must be orthonormal to 1e-3 (KITTI
/// files keep 6–7 digits; the rotation is re-orthonormalised through the quaternion), else ParseError.
[[nodiscard]] inline SE3d kitti_pose_from_fields(const std::vector<std::string_view>& f, std::size_t first,
                                                 const std::string& file, long line) {
  Mat3d R;
  Vec3d t;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 4; ++c) {
      const double v = detail::expect_finite_double(f[first + static_cast<std::size_t>(4 * r + c)], file, line,
                                                    "pose entry");
      if (c < 3) R(r, c) = v;
      else t(r) = v;
    }
  }
  if ((R.transpose() * R - Mat3d::Identity()).cwiseAbs().maxCoeff() > 1e-3 || R.determinant() < 0.0) {
    throw ParseError(file, line, "the 3x3 block is not a rotation (orthonormal to 1e-3, det +1)");
  }
  return SE3d(Eigen::Quaterniond(R).normalized(), t);
}

/// A KITTI odometry sequence folder (`dataset/sequences/NN`):
///   image_0/NNNNNN.png  left grey camera (all *.png, sorted by name)
///   times.txt           one time in seconds per image (e.g. `1.036224e-01`), strictly increasing
///   calib.txt           `P0: p00 … p23` (3×4 projection, row-major): fx = p00, cx = p02, fy = p11, cy = p12
///   poses               optional: `poses.txt` in the folder, or `../../poses/NN.txt`, or `poses/NN.txt`;
///                       12 numbers per row, the camera-to-world 3×4 of cam0 (world = first camera)
/// The settings file (explicit, or root/sequence.yaml), when given, replaces calib.txt; the image size comes from
/// the first image when the settings do not give it; fps is kKittiFps (rectified images: no distortion).
class KittiDataset : public detail::SequenceBase {
 public:
  explicit KittiDataset(const std::filesystem::path& root,
                        const std::optional<std::filesystem::path>& settings_path = std::nullopt) {
    detail::require_directory(root, "KITTI sequence");
    root_ = root;
    const std::string seq = detail::folder_name(root);
    name_ = "kitti:" + seq;
    if (const auto sp = detail::resolve_settings_path(root, settings_path)) {
      settings_ = read_settings(*sp, kKittiFps);
      adopt_settings_warnings();
    } else {
      settings_.camera = read_calib(root / "calib.txt");
    }

    const auto images = detail::list_images(root / "image_0", {".png"});
    const auto times = detail::read_times_file(root / "times.txt", images.size(), root / "image_0");
    for (std::size_t i = 0; i < images.size(); ++i) frames_.push_back(FrameRecord{i, times[i], images[i], std::nullopt});
    fill_image_size_from_first_frame();

    std::error_code ec;
    const std::filesystem::path candidates[] = {root / "poses.txt", root / ".." / ".." / "poses" / (seq + ".txt"),
                                                root / "poses" / (seq + ".txt")};
    bool found = false;
    for (const auto& p : candidates) {
      if (std::filesystem::is_regular_file(p, ec)) {
        read_poses(p);
        found = true;
        break;
      }
    }
    if (!found) warnings_.push_back("no KITTI poses file for '" + root.string() + "': no ground truth");
  }

  /// The P0 row of a KITTI calib.txt as a pinhole camera without distortion (width/height left 0).
  [[nodiscard]] static CameraCalibration read_calib(const std::filesystem::path& calib) {
    detail::require_file(calib, "KITTI calibration (or pass a settings file)");
    const std::string file = calib.string();
    for (const auto& l : detail::read_data_lines(calib)) {
      auto f = detail::split_fields(l.text, " \t");
      if (f.empty() || f[0] != "P0:") continue;
      if (f.size() != 13) {
        throw ParseError(file, l.number, "P0 needs 12 numbers, found " + std::to_string(f.size() - 1));
      }
      double p[12];
      for (std::size_t k = 0; k < 12; ++k) p[k] = detail::expect_finite_double(f[k + 1], file, l.number, "P0 entry");
      if (!(p[0] > 0 && p[5] > 0)) throw ParseError(file, l.number, "P0 focal lengths must be > 0");
      CameraCalibration c;
      c.fx = p[0];
      c.cx = p[2];
      c.fy = p[5];
      c.cy = p[6];
      c.fps = kKittiFps;
      c.rgb = true;
      return c;
    }
    throw Error("KITTI calibration '" + file + "' has no 'P0:' line");
  }

 private:
  void read_poses(const std::filesystem::path& path) {
    const std::string file = path.string();
    const auto lines = detail::read_data_lines(path);
    if (lines.size() != frames_.size()) {
      throw Error("KITTI: '" + file + "' has " + std::to_string(lines.size()) + " poses but the sequence has " +
                  std::to_string(frames_.size()) + " images");
    }
    for (std::size_t i = 0; i < lines.size(); ++i) {
      const auto f = detail::split_fields(lines[i].text, " \t");
      if (f.size() != 12) {
        throw ParseError(file, lines[i].number, "expected 12 numbers (3x4 pose), found " + std::to_string(f.size()));
      }
      frames_[i].T_world_cam = kitti_pose_from_fields(f, 0, file, lines[i].number);
    }
  }
};

static_assert(Dataset<KittiDataset>);

FLOWSLAM_END_NAMESPACE
