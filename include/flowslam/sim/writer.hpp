// SPDX-License-Identifier: BSD-3-Clause
// flowslam/sim: writes a generated sequence in TartanAir's folder format (plus sequence.yaml, times.txt).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "flowslam/core/error.hpp"
#include "flowslam/io/settings.hpp"
#include "flowslam/io/trajectory.hpp"
#include "flowslam/sim/npy.hpp"
#include "flowslam/sim/sequence.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE
namespace sim {

struct WriteOptions {
  bool flow = false;   ///< also write flow/%06d_%06d_flow.npy and _mask.npy for consecutive frames
  bool depth = true;   ///< write depth_left/%06d_left_depth.npy
  /// Frame gaps k of a TartanAir-style flow benchmark: flow_gt/k{k}/%06d_%06d.png (KITTI 16-bit, see
  /// write_kitti_flow) from frame i to i + k for i = 0, flow_gt_stride, 2·flow_gt_stride, … (the layout of
  /// ../shared/data/tartanair_hospital_P000_189/flow_gt, which flowslam_flow --eval reads). Empty: none.
  std::vector<int> flow_gt_ks;
  int flow_gt_stride = 4;  ///< the hospital set's: pairs start every 4th frame
  /// Called after each frame with (frames done, total).
  std::function<void(int, int)> progress;
};

/// "%06d" of i.
[[nodiscard]] inline std::string frame_name(int i) {
  char b[16];
  std::snprintf(b, sizeof b, "%06d", i);
  return b;
}

/// ORB-SLAM3 settings of the simulated camera (File.version 1.0, pinhole, no distortion).
[[nodiscard]] inline Settings sequence_settings(const SequenceSpec& s) {
  Settings st;
  st.camera.model = CameraCalibration::Model::pinhole_radtan;
  st.camera.width = s.camera.width;
  st.camera.height = s.camera.height;
  st.camera.fx = s.camera.fx;
  st.camera.fy = s.camera.fy;
  st.camera.cx = s.camera.cx;
  st.camera.cy = s.camera.cy;
  st.camera.fps = s.fps;
  st.camera.rgb = true;
  return st;
}

/// Writes sequence.yaml: the camera in ORB-SLAM3 keys (io/settings.hpp write_settings) followed by the
/// generator's parameters as `Sim.*` keys (read_settings skips them silently, like the Viewer.* keys).
inline void write_sequence_yaml(const std::filesystem::path& path, const SequenceGenerator& gen) {
  const SequenceSpec& s = gen.spec();
  write_settings(path, sequence_settings(s));
  std::ofstream f(path, std::ios::app);
  if (!f) throw Error("cannot append to " + path.string());
  f.precision(17);
  const auto& m = s.motion;
  const auto& c = s.conditions;
  const auto& sc = s.scene;
  f << "\n# flowslam synthetic sequence (sim/); world frame: x, y down, z (see docs/sim.md)\n";
  f << "Sim.name: \"" << s.name << "\"\nSim.suite: \"" << s.suite << "\"\nSim.description: \"" << s.description << "\"\n";
  f << "Sim.seed: \"" << s.seed << "\"\n";
  f << "Sim.frames: " << s.frames << "\nSim.nominalFrames: " << s.nominal_frames << "\n";
  f << "Sim.revisit: " << (s.revisit ? 1 : 0) << "\n";
  f << "Sim.scene.kind: \"" << to_string(sc.kind) << "\"\nSim.scene.pathLength: " << sc.path_length
    << "\nSim.scene.clearance: " << sc.clearance << "\nSim.scene.lowTexture: " << (sc.low_texture ? 1 : 0)
    << "\nSim.scene.repetitive: " << (sc.repetitive ? 1 : 0) << "\nSim.scene.dynamicObjects: " << sc.dynamic_objects
    << "\nSim.scene.textureSize: " << sc.texture_size << "\nSim.scene.scale: " << sc.scale << "\n";
  f << "Sim.motion.profile: \"" << to_string(m.profile) << "\"\nSim.motion.speed: " << m.speed
    << "\nSim.motion.speedVariation: " << m.speed_variation << "\nSim.motion.height: " << m.height
    << "\nSim.motion.pitchDeg: " << m.pitch_deg << "\nSim.motion.yawAmpDeg: " << m.yaw_amp_deg
    << "\nSim.motion.pitchAmpDeg: " << m.pitch_amp_deg << "\nSim.motion.rollAmpDeg: " << m.roll_amp_deg
    << "\nSim.motion.rotFreqHz: " << m.rot_freq_hz << "\nSim.motion.lateralAmp: " << m.lateral_amp
    << "\nSim.motion.bankGain: " << m.bank_gain << "\n";
  f << "Sim.conditions.exposureGain: " << c.exposure_gain << "\nSim.conditions.readNoise: " << c.read_noise
    << "\nSim.conditions.shotNoise: " << c.shot_noise
    << "\nSim.conditions.illuminationChangeFrame: " << c.illumination_change_frame
    << "\nSim.conditions.blurExposure: " << c.blur_exposure_s << "\nSim.conditions.blurSubframes: " << c.blur_subframes
    << "\nSim.conditions.dropStart: " << c.drop_start << "\nSim.conditions.dropCount: " << c.drop_count << "\n";
  if (!f) throw Error("error while writing " + path.string());
}

/// Writes a flow as a KITTI 16-bit PNG: R = u·64 + 2¹⁵, G = v·64 + 2¹⁵ (rounded, clamped to 16 bits, so ±512 px at
/// 1/64 px), B = 1 where valid; 0 in all three at invalid pixels.
inline void write_kitti_flow(const std::filesystem::path& path, const FlowGt& gt) {
  cv::Mat png(gt.flow.size(), CV_16UC3, cv::Scalar::all(0));
  const auto encode = [](double d) {
    return static_cast<std::uint16_t>(std::clamp(std::lround(d * 64.0 + 32768.0), 0L, 65535L));
  };
  for (int y = 0; y < png.rows; ++y)
    for (int x = 0; x < png.cols; ++x) {
      if (gt.mask.at<std::uint8_t>(y, x) == 0) continue;
      const cv::Vec2f f = gt.flow.at<cv::Vec2f>(y, x);
      png.at<cv::Vec3w>(y, x) = cv::Vec3w(1, encode(f[1]), encode(f[0]));  // OpenCV's order: B, G, R
    }
  if (!cv::imwrite(path.string(), png)) throw Error("cannot write " + path.string());
}

/// Writes the whole sequence into `dir` (created): image_left/%06d_left.png (8-bit gray),
/// depth_left/%06d_left_depth.npy (float32 z-depth, m), flow/%06d_%06d_flow.npy + _mask.npy (with
/// opt.flow), pose_left.txt (TartanAir NED: tartanair_ned_from_optical of T_world_cam), times.txt (one
/// time in seconds per frame; shows a dropped-frame gap that TartanAir's fixed rate cannot),
/// sequence.yaml.
inline void write_sequence(SequenceGenerator& gen, const std::filesystem::path& dir, const WriteOptions& opt = {}) {
  namespace fs = std::filesystem;
  fs::create_directories(dir / "image_left");
  if (opt.depth) fs::create_directories(dir / "depth_left");
  if (opt.flow) fs::create_directories(dir / "flow");
  const int n = gen.size();
  Trajectory traj;
  std::ofstream times(dir / "times.txt");
  if (!times) throw Error("cannot write " + (dir / "times.txt").string());
  times.precision(9);
  SimFrame prev;
  for (int i = 0; i < n; ++i) {
    SimFrame f = gen.render(i);
    const std::string name = frame_name(i);
    if (!cv::imwrite((dir / "image_left" / (name + "_left.png")).string(), f.image))
      throw Error("cannot write image " + (dir / "image_left" / (name + "_left.png")).string());
    if (opt.depth) write_npy(dir / "depth_left" / (name + "_left_depth.npy"), f.depth);
    if (opt.flow && i > 0) {
      const FlowGt gt = gen.flow(prev, f);
      const std::string pn = frame_name(i - 1) + "_" + name;
      write_npy(dir / "flow" / (pn + "_flow.npy"), gt.flow);
      write_npy(dir / "flow" / (pn + "_mask.npy"), gt.mask);
    }
    traj.poses.push_back(tartanair_ned_from_optical(f.T_world_cam));
    times << std::fixed << f.time_s << "\n";
    prev = std::move(f);
    if (opt.progress) opt.progress(i + 1, n);
  }
  write_trajectory(dir / "pose_left.txt", traj, TrajectoryFormat::tartanair);
  write_sequence_yaml(dir / "sequence.yaml", gen);
  if (opt.flow_gt_stride < 1) throw Error("write_sequence: flow_gt_stride must be positive");
  for (const int k : opt.flow_gt_ks) {
    if (k < 1) throw Error("write_sequence: flow_gt_ks must be positive");
    const fs::path kdir = dir / "flow_gt" / ("k" + std::to_string(k));
    fs::create_directories(kdir);
    for (int i = 0; i + k < n; i += opt.flow_gt_stride)
      write_kitti_flow(kdir / (frame_name(i) + "_" + frame_name(i + k) + ".png"), gen.flow(i, i + k));
  }
}

}  // namespace sim
FLOWSLAM_END_NAMESPACE
