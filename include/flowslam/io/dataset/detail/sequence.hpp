// SPDX-License-Identifier: BSD-3-Clause
// flowslam/io/dataset: shared machinery of the sequence readers (storage, image lists, ground-truth association).
#pragma once

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstddef>
#include <filesystem>
#include <iterator>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "flowslam/core/error.hpp"
#include "flowslam/core/types.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/io/dataset/concepts.hpp"
#include "flowslam/io/detail/parse.hpp"
#include "flowslam/io/settings.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

namespace detail {

/// Storage and the common half of the Dataset interface; each reader fills it in its constructor.
class SequenceBase {
 public:
  [[nodiscard]] const std::vector<FrameRecord>& frames() const noexcept { return frames_; }
  [[nodiscard]] const CameraCalibration& camera() const noexcept { return settings_.camera; }
  /// The settings in force (read from a file, or built-in defaults when `settings().source` is empty).
  [[nodiscard]] const Settings& settings() const noexcept { return settings_; }
  [[nodiscard]] const std::string& name() const noexcept { return name_; }
  [[nodiscard]] std::size_t size() const noexcept { return frames_.size(); }
  [[nodiscard]] const std::filesystem::path& root() const noexcept { return root_; }
  /// Non-fatal remarks: unused settings keys, frames without ground truth, assumptions made.
  [[nodiscard]] const std::vector<std::string>& warnings() const noexcept { return warnings_; }
  /// True when at least one frame has a ground-truth pose.
  [[nodiscard]] bool has_ground_truth() const noexcept {
    return std::any_of(frames_.begin(), frames_.end(), [](const FrameRecord& f) { return f.T_world_cam.has_value(); });
  }

  /// Frame `i` as an 8-bit grey image (see load_gray_image). Throws flowslam::Error naming the path when it is
  /// missing or unreadable, or when its size differs from the camera's width × height.
  [[nodiscard]] cv::Mat load_image(std::size_t i) const {
    if (i >= frames_.size()) {
      throw Error("dataset '" + name_ + "': frame " + std::to_string(i) + " out of range (" +
                  std::to_string(frames_.size()) + " frames)");
    }
    cv::Mat img = load_gray_image(frames_[i].image_path, settings_.camera.rgb);
    if (img.cols != settings_.camera.width || img.rows != settings_.camera.height) {
      throw Error("image '" + frames_[i].image_path.string() + "' is " + std::to_string(img.cols) + "x" +
                  std::to_string(img.rows) + " but the camera is " + std::to_string(settings_.camera.width) + "x" +
                  std::to_string(settings_.camera.height));
    }
    return img;
  }

 protected:
  std::string name_;
  std::filesystem::path root_;
  Settings settings_;
  std::vector<FrameRecord> frames_;
  std::vector<std::string> warnings_;

  /// Throws flowslam::Error naming the first frame whose image file does not exist (checked once at open, so
  /// a bad sequence fails before tracking starts).
  void require_images_exist() const {
    for (const FrameRecord& f : frames_) {
      std::error_code ec;
      if (!std::filesystem::is_regular_file(f.image_path, ec)) {
        throw Error("dataset '" + name_ + "': image '" + f.image_path.string() + "' (frame " +
                    std::to_string(f.index) + ") does not exist");
      }
    }
  }

  /// Fills a camera size the settings left at 0 from the first image's header; adds a warning.
  void fill_image_size_from_first_frame() {
    CameraCalibration& cam = settings_.camera;
    if (cam.width > 0 && cam.height > 0) return;
    if (frames_.empty()) throw Error("dataset '" + name_ + "': no frames, cannot tell the image size");
    const cv::Mat img = load_gray_image(frames_.front().image_path, cam.rgb);
    cam.width = img.cols;
    cam.height = img.rows;
    warnings_.push_back("camera size " + std::to_string(cam.width) + "x" + std::to_string(cam.height) +
                        " taken from the first image '" + frames_.front().image_path.string() + "'");
  }

  /// Copies the settings' warnings into the dataset's.
  void adopt_settings_warnings() {
    warnings_.insert(warnings_.end(), settings_.warnings.begin(), settings_.warnings.end());
  }
};

/// `root` must be an existing directory; throws flowslam::Error naming `what` otherwise.
inline void require_directory(const std::filesystem::path& dir, std::string_view what) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) {
    throw Error(std::string(what) + ": '" + dir.string() + "' is not a directory");
  }
}

/// `file` must be an existing regular file; throws flowslam::Error naming `what` otherwise.
inline void require_file(const std::filesystem::path& file, std::string_view what) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec)) {
    throw Error(std::string(what) + ": '" + file.string() + "' does not exist");
  }
}

/// The settings file to use: `explicit_path` when given (it must exist), else `root/sequence.yaml` when
/// present (written by flowslam's generator), else nullopt.
inline std::optional<std::filesystem::path> resolve_settings_path(const std::filesystem::path& root,
                                                                  const std::optional<std::filesystem::path>& explicit_path) {
  if (explicit_path) {
    require_file(*explicit_path, "settings file");
    return explicit_path;
  }
  std::error_code ec;
  const auto seq = root / "sequence.yaml";
  if (std::filesystem::is_regular_file(seq, ec)) return seq;
  return std::nullopt;
}

/// The last named component of `dir` ("seq" for "a/seq", "a/seq/" and "a/seq/."), made absolute first.
inline std::string folder_name(const std::filesystem::path& dir) {
  auto p = std::filesystem::absolute(dir).lexically_normal();
  if (p.filename().empty()) p = p.parent_path();
  return p.filename().string();
}

/// Lower-cased extension of `p` (".png").
inline std::string lower_extension(const std::filesystem::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

/// Regular files in `dir` whose lower-cased extension is one of `exts`, sorted by file name (byte order, so
/// zero-padded numbers sort numerically). Throws flowslam::Error when the folder is missing or has none.
inline std::vector<std::filesystem::path> list_images(const std::filesystem::path& dir,
                                                      const std::vector<std::string>& exts = {".png", ".jpg", ".jpeg"}) {
  require_directory(dir, "image folder");
  std::vector<std::filesystem::path> out;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    const std::string ext = lower_extension(entry.path());
    if (std::find(exts.begin(), exts.end(), ext) != exts.end()) out.push_back(entry.path());
  }
  if (out.empty()) throw Error("image folder '" + dir.string() + "' has no images");
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.filename().string() < b.filename().string(); });
  return out;
}

/// t_i = round(i / fps) in nanoseconds.
[[nodiscard]] inline TimestampNs frame_time_from_fps(std::size_t i, double fps) {
  return static_cast<TimestampNs>(std::llround(static_cast<double>(i) * 1e9 / fps));
}

/// One ground-truth pose sample (world-from-X at time t).
struct PoseSample {
  TimestampNs t_ns = 0;
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  Vec3d p = Vec3d::Zero();
};

/// Largest distance in time between an image and the ground-truth samples used for its pose: 0.02 s, the
/// association threshold of the TUM RGB-D benchmark tools (associate.py, `--max_difference 0.02`).
inline constexpr TimestampNs kMaxGroundTruthGapNs = 20'000'000;

/// Ground truth at time `t`: when samples a ≤ t ≤ b bracket it and both lie within `max_gap` of t, the
/// position is interpolated linearly and the rotation by slerp (Eigen) between them; else the nearest sample is
/// used if it lies within `max_gap`; else nullopt. `samples` must be strictly increasing in time.
[[nodiscard]] inline std::optional<PoseSample> pose_at(const std::vector<PoseSample>& samples, TimestampNs t,
                                                       TimestampNs max_gap = kMaxGroundTruthGapNs) {
  if (samples.empty()) return std::nullopt;
  const auto it = std::lower_bound(samples.begin(), samples.end(), t,
                                   [](const PoseSample& s, TimestampNs v) { return s.t_ns < v; });
  if (it != samples.end() && it->t_ns == t) return *it;
  const PoseSample* after = it != samples.end() ? &*it : nullptr;
  const PoseSample* before = it != samples.begin() ? &*std::prev(it) : nullptr;
  if (before && after && t - before->t_ns <= max_gap && after->t_ns - t <= max_gap) {
    const double a = static_cast<double>(t - before->t_ns) / static_cast<double>(after->t_ns - before->t_ns);
    PoseSample out;
    out.t_ns = t;
    out.p = (1.0 - a) * before->p + a * after->p;
    out.q = before->q.slerp(a, after->q).normalized();
    return out;
  }
  const PoseSample* nearest = nullptr;
  if (before && (!after || t - before->t_ns <= after->t_ns - t)) nearest = before;
  else nearest = after;
  if (nearest && std::abs(nearest->t_ns - t) <= max_gap) return *nearest;
  return std::nullopt;
}

/// Sets each frame's T_world_cam = (ground truth of X at the frame time) · T_X_cam, per pose_at; adds one
/// warning giving the number of frames left without ground truth, if any.
inline void associate_ground_truth(std::vector<FrameRecord>& frames, const std::vector<PoseSample>& samples,
                                   const SE3d& T_x_cam, std::vector<std::string>& warnings,
                                   const std::string& gt_file) {
  std::size_t missing = 0;
  for (FrameRecord& f : frames) {
    if (const auto s = pose_at(samples, f.t_ns)) {
      f.T_world_cam = SE3d(s->q, s->p) * T_x_cam;
    } else {
      f.T_world_cam.reset();
      ++missing;
    }
  }
  if (missing > 0) {
    warnings.push_back(std::to_string(missing) + " of " + std::to_string(frames.size()) +
                       " frames have no ground truth in '" + gt_file + "' within 0.02 s");
  }
}

/// Reads a TUM-format trajectory `stamp tx ty tz qx qy qz qw` (also UZH-FPV's groundtruth.txt): '#' comments,
/// white-space or comma separated, strictly increasing times, unit quaternions (see checked_unit_quaternion).
/// Every fault is a ParseError naming the file and line.
[[nodiscard]] inline std::vector<PoseSample> read_tum_poses(const std::filesystem::path& path) {
  const std::string file = path.string();
  const auto lines = read_data_lines(path);
  if (lines.empty()) throw Error("ground-truth file '" + file + "' has no poses");
  std::vector<PoseSample> out;
  out.reserve(lines.size());
  for (const TextLine& l : lines) {
    const auto f = split_fields(l.text);
    if (f.size() != 8) {
      throw ParseError(file, l.number, "expected 8 fields (timestamp tx ty tz qx qy qz qw), found " +
                                           std::to_string(f.size()));
    }
    PoseSample s;
    s.t_ns = expect_timestamp_ns(f[0], file, l.number);
    double v[7];
    static constexpr const char* kNames[] = {"tx", "ty", "tz", "qx", "qy", "qz", "qw"};
    for (int k = 0; k < 7; ++k) v[k] = expect_finite_double(f[static_cast<std::size_t>(k + 1)], file, l.number, kNames[k]);
    s.p = Vec3d(v[0], v[1], v[2]);
    s.q = checked_unit_quaternion(v[6], v[3], v[4], v[5], file, l.number);
    if (!out.empty() && s.t_ns <= out.back().t_ns) {
      throw ParseError(file, l.number, s.t_ns == out.back().t_ns ? "duplicate timestamp" : "timestamps not increasing");
    }
    out.push_back(s);
  }
  return out;
}

/// Throws ParseError at `line` when `t` does not come strictly after `prev`.
inline void require_increasing(std::optional<TimestampNs> prev, TimestampNs t, const std::string& file, long line) {
  if (prev && t <= *prev) {
    throw ParseError(file, line, t == *prev ? "duplicate timestamp" : "timestamps not increasing");
  }
}

/// Reads a `times.txt` (KITTI's format: one time in seconds per line, decimal text, strictly increasing) that
/// must hold exactly `n_images` times, one per image of `image_dir`; errors name the file (and line, or both
/// counts).
[[nodiscard]] inline std::vector<TimestampNs> read_times_file(const std::filesystem::path& path, std::size_t n_images,
                                                              const std::filesystem::path& image_dir) {
  require_file(path, "times file");
  const std::string file = path.string();
  const auto lines = read_data_lines(path);
  if (lines.size() != n_images) {
    throw Error("'" + file + "' has " + std::to_string(lines.size()) + " times but '" + image_dir.string() +
                "' has " + std::to_string(n_images) + " images");
  }
  std::vector<TimestampNs> out;
  out.reserve(lines.size());
  std::optional<TimestampNs> prev;
  for (const auto& l : lines) {
    const auto f = split_fields(l.text, " \t");
    if (f.size() != 1) {
      throw ParseError(file, l.number, "expected one time in seconds, found " + std::to_string(f.size()) + " fields");
    }
    const TimestampNs t = expect_timestamp_ns(f[0], file, l.number);
    require_increasing(prev, t, file, l.number);
    prev = t;
    out.push_back(t);
  }
  return out;
}

}  // namespace detail

FLOWSLAM_END_NAMESPACE
