// SPDX-License-Identifier: BSD-3-Clause
// flowslam/io/dataset: EuRoC MAV / ASL-format sequences (mav0/cam0 images, Kalibr sensor.yaml, ground truth).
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

/// The camera part of an ASL `sensor.yaml` (Kalibr's format, as shipped with EuRoC).
struct AslCameraSensor {
  CameraCalibration camera;
  SE3d T_body_cam;  ///< `T_BS`: sensor (camera) to body (IMU) frame
  std::vector<std::string> warnings;
};

/// Reads an ASL camera `sensor.yaml`: `intrinsics` [fu fv cu cv], `distortion_model` ("radial-tangential" →
/// pinhole_radtan with {k1 k2 p1 p2}, "equidistant" → kannala_brandt with {k1..k4}), `distortion_coefficients`,
/// `resolution` [w h], `rate_hz`, `camera_model` ("pinhole"), `T_BS` (rows/cols/data). The file is not a
/// `%YAML:1.0` file, so the directive is put in front before cv::FileStorage reads it. Errors name file and key.
[[nodiscard]] inline AslCameraSensor read_asl_camera_sensor(const std::filesystem::path& path) {
  detail::YamlKeys keys(path);
  AslCameraSensor out;
  CameraCalibration& cam = out.camera;
  if (const auto model = keys.opt_string("camera_model"); model && *model != "pinhole") {
    keys.fail("camera_model", "only \"pinhole\" is supported, found \"" + *model + "\"");
  }
  const std::string dist_model = keys.opt_string("distortion_model").value_or("radial-tangential");
  if (dist_model == "radial-tangential" || dist_model == "radtan") {
    cam.model = CameraCalibration::Model::pinhole_radtan;
  } else if (dist_model == "equidistant") {
    cam.model = CameraCalibration::Model::kannala_brandt;
  } else {
    keys.fail("distortion_model", "expected \"radial-tangential\" or \"equidistant\", found \"" + dist_model + "\"");
  }
  const auto k = keys.number_seq("intrinsics", 4);
  if (!(k[0] > 0 && k[1] > 0)) keys.fail("intrinsics", "focal lengths fu, fv must be > 0");
  cam.fx = k[0];
  cam.fy = k[1];
  cam.cx = k[2];
  cam.cy = k[3];
  if (keys.has("distortion_coefficients")) cam.distortion = keys.number_seq("distortion_coefficients", 4);
  else if (cam.model == CameraCalibration::Model::kannala_brandt) keys.fail("distortion_coefficients", "missing (required)");
  const auto res = keys.number_seq("resolution", 2);
  for (const double v : res) {
    if (!(v >= 1 && v <= 65536 && v == std::floor(v))) keys.fail("resolution", "expected two positive integers");
  }
  cam.width = static_cast<int>(res[0]);
  cam.height = static_cast<int>(res[1]);
  cam.fps = keys.opt_number("rate_hz", true).value_or(kDefaultFps);
  const auto T = keys.opt_rigid_transform("T_BS");
  if (!T) keys.fail("T_BS", "missing (required)");
  out.T_body_cam = *T;
  keys.mark_used("sensor_type");
  keys.mark_used("comment");
  for (const auto& key : keys.unused_keys()) out.warnings.push_back(path.string() + ": unknown key '" + key + "'; ignored");
  return out;
}

/// An EuRoC MAV (ASL format) sequence; `root` is the folder holding `mav0/` (or `mav0/` itself):
///   mav0/cam0/data.csv                         `#timestamp [ns],filename`, integer ns, strictly increasing
///   mav0/cam0/data/<filename>                  the images
///   mav0/cam0/sensor.yaml                      camera intrinsics and T_BS (camera → body)
///   mav0/state_groundtruth_estimate0/data.csv  optional: `ns, p_x p_y p_z, q_w q_x q_y q_z, ...` of the body
/// Camera: the settings file (explicit, or root/sequence.yaml) if any, else sensor.yaml. Ground truth:
/// T_world_cam = T_world_body(t) · T_BS, the body pose interpolated at each image time (detail::pose_at:
/// linear + slerp between the bracketing samples within 0.02 s, else the nearest within 0.02 s, else none).
class EurocDataset : public detail::SequenceBase {
 public:
  explicit EurocDataset(const std::filesystem::path& root,
                        const std::optional<std::filesystem::path>& settings_path = std::nullopt) {
    detail::require_directory(root, "EuRoC sequence");
    root_ = root;
    std::error_code ec;
    const auto mav0 = std::filesystem::is_directory(root / "mav0", ec) ? root / "mav0" : root;
    name_ = "euroc:" + detail::folder_name(mav0 == root ? root / ".." : root);
    const auto cam0 = mav0 / "cam0";
    detail::require_directory(cam0, "EuRoC camera folder");

    std::optional<AslCameraSensor> sensor;
    if (std::filesystem::is_regular_file(cam0 / "sensor.yaml", ec)) sensor = read_asl_camera_sensor(cam0 / "sensor.yaml");
    if (const auto sp = detail::resolve_settings_path(root, settings_path)) {
      settings_ = read_settings(*sp);
      adopt_settings_warnings();
    } else if (sensor) {
      settings_.camera = sensor->camera;
      settings_.source = cam0 / "sensor.yaml";
      warnings_.insert(warnings_.end(), sensor->warnings.begin(), sensor->warnings.end());
    } else {
      throw Error("EuRoC: no settings file given and no '" + (cam0 / "sensor.yaml").string() + "'");
    }

    read_image_list(cam0 / "data.csv", cam0 / "data");
    require_images_exist();
    fill_image_size_from_first_frame();

    const auto gt = mav0 / "state_groundtruth_estimate0" / "data.csv";
    if (std::filesystem::is_regular_file(gt, ec)) {
      SE3d T_body_cam;
      if (sensor) {
        T_body_cam = sensor->T_body_cam;
      } else if (settings_.T_body_cam) {
        T_body_cam = *settings_.T_body_cam;
      } else {
        warnings_.push_back("no T_BS (sensor.yaml) nor Tbc (settings): ground truth taken as the camera's pose");
      }
      detail::associate_ground_truth(frames_, read_groundtruth(gt), T_body_cam, warnings_, gt.string());
    } else {
      warnings_.push_back("no '" + gt.string() + "': no ground truth");
    }
  }

 private:
  void read_image_list(const std::filesystem::path& csv, const std::filesystem::path& data_dir) {
    detail::require_file(csv, "EuRoC image list");
    const std::string file = csv.string();
    const auto lines = detail::read_data_lines(csv);
    if (lines.empty()) throw Error("EuRoC image list '" + file + "' has no images");
    std::optional<TimestampNs> prev;
    for (const auto& l : lines) {
      const auto f = detail::split_fields(l.text, ",");
      if (f.size() != 2 || f[1].empty()) {
        throw ParseError(file, l.number, "expected 'timestamp_ns,filename', found " + std::to_string(f.size()) + " fields");
      }
      const TimestampNs t = detail::expect_int64(f[0], file, l.number, "timestamp [ns]");
      detail::require_increasing(prev, t, file, l.number);
      prev = t;
      frames_.push_back(FrameRecord{frames_.size(), t, data_dir / std::string(f[1]), std::nullopt});
    }
  }

  static std::vector<detail::PoseSample> read_groundtruth(const std::filesystem::path& csv) {
    const std::string file = csv.string();
    const auto lines = detail::read_data_lines(csv);
    if (lines.empty()) throw Error("EuRoC ground truth '" + file + "' has no poses");
    std::vector<detail::PoseSample> out;
    out.reserve(lines.size());
    std::optional<TimestampNs> prev;
    static constexpr const char* kNames[] = {"p_x", "p_y", "p_z", "q_w", "q_x", "q_y", "q_z"};
    for (const auto& l : lines) {
      const auto f = detail::split_fields(l.text, ",");
      if (f.size() < 8) {
        throw ParseError(file, l.number, "expected at least 8 fields (ns, p_xyz, q_wxyz), found " + std::to_string(f.size()));
      }
      detail::PoseSample s;
      s.t_ns = detail::expect_int64(f[0], file, l.number, "timestamp [ns]");
      detail::require_increasing(prev, s.t_ns, file, l.number);
      prev = s.t_ns;
      double v[7];
      for (std::size_t k = 0; k < 7; ++k) v[k] = detail::expect_finite_double(f[k + 1], file, l.number, kNames[k]);
      s.p = Vec3d(v[0], v[1], v[2]);
      s.q = detail::checked_unit_quaternion(v[3], v[4], v[5], v[6], file, l.number);
      out.push_back(s);
    }
    return out;
  }
};

static_assert(Dataset<EurocDataset>);

FLOWSLAM_END_NAMESPACE
