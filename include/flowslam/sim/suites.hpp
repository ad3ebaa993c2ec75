// SPDX-License-Identifier: BSD-3-Clause
// flowslam/sim: the named suites — `tartan-like` (easy_00…easy_07, hard_00…hard_06; TartanAir ME/MH
// roles) and `fpv-like` (the paper's UZH-FPV selection).
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "flowslam/core/error.hpp"
#include "flowslam/sim/random.hpp"
#include "flowslam/sim/sequence.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE
namespace sim {

inline constexpr std::string_view kTartanLikeSuite = "tartan-like";
inline constexpr std::string_view kFpvLikeSuite = "fpv-like";

namespace detail {

/// Sizes the scene so that the nominal run covers `coverage` of the loop (> 1: a revisit).
inline void size_path(SequenceSpec& s, double coverage) {
  const double travel = s.motion.speed * s.nominal_frames / s.fps;
  s.scene.path_length = std::max(20.0, travel / coverage);
  s.scene.camera_height = s.motion.height;
  s.scene.dynamic_s0 = 2.0;
  s.scene.dynamic_s1 = std::max(6.0, travel * 0.9);
  s.revisit = coverage > 1.0;
}

inline SequenceSpec tartan_base(const std::string& name, SceneKind kind, bool hard) {
  SequenceSpec s;
  s.name = name;
  s.suite = std::string(kTartanLikeSuite);
  s.fps = 10.0;
  s.camera = CameraIntrinsics{640, 480, 320.0, 320.0, 320.0, 240.0};
  s.scene.kind = kind;
  MotionParams& m = s.motion;
  if (!hard) {
    m.profile = MotionProfile::smooth;
    m.speed = 1.0;
    m.speed_variation = 0.3;
    m.speed_freq_hz = 0.05;
    m.height = 1.4;
    m.height_amp = 0.15;
    m.lateral_amp = 0.3;
    m.wander_freq_hz = 0.06;
    m.yaw_amp_deg = 12.0;
    m.pitch_amp_deg = 5.0;
    m.roll_amp_deg = 3.0;
    m.rot_freq_hz = 0.06;
    m.heading_window = 1.5;
  } else {
    m.profile = MotionProfile::aggressive;
    m.speed = 2.2;
    m.speed_variation = 0.6;
    m.speed_freq_hz = 0.15;
    m.height = 1.4;
    m.height_amp = 0.4;
    m.lateral_amp = 0.5;
    m.wander_freq_hz = 0.15;
    m.yaw_amp_deg = 35.0;
    m.pitch_amp_deg = 15.0;
    m.roll_amp_deg = 15.0;
    m.rot_freq_hz = 0.25;
    m.heading_window = 0.8;
  }
  s.scene.clearance = m.lateral_amp + 0.45;
  return s;
}

inline SequenceSpec fpv_base(const std::string& name, bool indoor, bool down45, double speed) {
  SequenceSpec s;
  s.name = name;
  s.suite = std::string(kFpvLikeSuite);
  s.fps = 30.0;
  s.camera = CameraIntrinsics{640, 480, 280.0, 280.0, 320.0, 240.0};
  s.scene.kind = indoor ? SceneKind::hall : SceneKind::outdoor;
  s.scene.scale = indoor ? 1.6 : 1.0;
  MotionParams& m = s.motion;
  m.profile = MotionProfile::racing;
  m.speed = speed;
  m.speed_variation = 0.35;
  m.speed_freq_hz = 0.3;
  m.height = down45 ? 0.9 : 1.0;
  m.height_amp = 0.25;
  m.lateral_amp = 0.6;
  m.wander_freq_hz = 0.3;
  m.pitch_deg = down45 ? 45.0 : 20.0;
  m.yaw_amp_deg = 20.0;
  m.pitch_amp_deg = 10.0;
  m.roll_amp_deg = 20.0;
  m.rot_freq_hz = 1.2;
  m.bank_gain = 0.8;
  m.heading_window = 1.5;
  s.scene.clearance = m.lateral_amp + 0.8;
  return s;
}

inline std::vector<SequenceSpec> make_tartan_like() {
  std::vector<SequenceSpec> v;
  auto add = [&](SequenceSpec s, double coverage, std::string desc) {
    size_path(s, coverage);
    s.description = std::move(desc);
    v.push_back(std::move(s));
  };
  add(tartan_base("easy_00", SceneKind::corridors, false), 0.8, "hospital-like corridors, smooth");
  {
    auto s = tartan_base("easy_01", SceneKind::hall, false);
    s.motion.speed = 1.3;
    add(s, 0.8, "hall with crates and shelves, smooth");
  }
  {
    auto s = tartan_base("easy_02", SceneKind::outdoor, false);
    s.motion.speed = 1.6;
    s.motion.height = 1.7;
    add(s, 0.8, "outdoor town/park, smooth");
  }
  {
    auto s = tartan_base("easy_03", SceneKind::forest, false);
    s.motion.speed = 1.2;
    add(s, 0.8, "forest, smooth");
  }
  {
    auto s = tartan_base("easy_04", SceneKind::corridors, false);
    s.scene.dynamic_objects = 5;
    add(s, 0.8, "corridors with independently moving bodies (ME004-like)");
  }
  {
    auto s = tartan_base("easy_05", SceneKind::outdoor, false);
    s.motion.speed = 1.4;
    s.conditions.exposure_gain = 0.45;
    s.conditions.read_noise = 2.0;
    s.conditions.shot_noise = 0.3;
    add(s, 0.8, "outdoor at dusk: dim with sensor noise");
  }
  {
    auto s = tartan_base("easy_06", SceneKind::hall, false);
    s.scene.repetitive = true;
    add(s, 0.8, "hall with repetitive wall and floor patterns");
  }
  {
    auto s = tartan_base("easy_07", SceneKind::corridors, false);
    s.motion.speed = 1.4;  // the smallest corridor ring is ~30 m: 42 m of travel closes the loop
    s.conditions.illumination_change_frame = 150;
    add(s, 1.2, "corridor loop with an abrupt illumination change at frame 150 (ME007-like); revisits its start");
  }
  {
    auto s = tartan_base("hard_00", SceneKind::corridors, true);
    s.conditions.exposure_gain = 0.12;
    s.conditions.read_noise = 3.0;
    s.conditions.shot_noise = 0.6;
    add(s, 0.8, "near darkness with sensor noise, aggressive (MH000-like)");
  }
  add(tartan_base("hard_01", SceneKind::hall, true), 0.8, "hall, aggressive");
  {
    auto s = tartan_base("hard_02", SceneKind::outdoor, true);
    s.motion.speed = 3.0;
    s.motion.height = 1.8;
    add(s, 0.8, "outdoor, aggressive");
  }
  {
    auto s = tartan_base("hard_03", SceneKind::corridors, true);
    s.conditions.blur_exposure_s = 0.03;
    s.conditions.blur_subframes = 6;
    add(s, 0.8, "corridors, aggressive, motion blur (30 ms exposure)");
  }
  {
    auto s = tartan_base("hard_04", SceneKind::hall, true);
    s.scene.dynamic_objects = 6;
    add(s, 0.8, "hall with moving bodies, aggressive");
  }
  {
    auto s = tartan_base("hard_05", SceneKind::forest, true);
    s.scene.repetitive = true;
    s.motion.speed = 2.0;
    add(s, 0.8, "dense repetitive vegetation, aggressive (MH005-like)");
  }
  {
    auto s = tartan_base("hard_06", SceneKind::corridors, true);
    s.scene.low_texture = true;
    add(s, 0.8, "low-texture corridors, aggressive");
  }
  return v;
}

inline std::vector<SequenceSpec> make_fpv_like() {
  std::vector<SequenceSpec> v;
  auto add = [&](SequenceSpec s, double coverage, std::string desc) {
    size_path(s, coverage);
    s.description = std::move(desc);
    v.push_back(std::move(s));
  };
  auto blur = [](SequenceSpec& s, double exposure) {
    s.conditions.blur_exposure_s = exposure;
    s.conditions.blur_subframes = 4;
  };
  add(fpv_base("indoor_forward_easy", true, false, 6.0), 1.2, "hangar, forward camera, easy; revisits its start");
  {
    auto s = fpv_base("indoor_forward_medium", true, false, 8.0);
    s.motion.yaw_amp_deg = 25.0;
    add(s, 0.8, "hangar, forward camera, medium");
  }
  {
    auto s = fpv_base("indoor_forward_hard", true, false, 10.0);
    s.motion.yaw_amp_deg = 30.0;
    s.motion.roll_amp_deg = 30.0;
    blur(s, 0.006);
    add(s, 0.8, "hangar, forward camera, hard, motion blur");
  }
  add(fpv_base("indoor_45_easy", true, true, 5.0), 0.8, "hangar, 45-deg-down camera close to the floor, easy");
  {
    auto s = fpv_base("indoor_45_medium", true, true, 7.0);
    s.conditions.drop_start = 150;
    s.conditions.drop_count = 3;
    add(s, 0.8, "hangar, 45-deg-down, medium, 100 ms dropped-frame gap at frame 150 (In.45.9-like)");
  }
  {
    auto s = fpv_base("indoor_45_hard", true, true, 9.0);
    s.motion.height = 0.8;
    s.conditions.drop_start = 120;
    s.conditions.drop_count = 3;
    blur(s, 0.006);
    add(s, 0.8, "hangar, 45-deg-down, hard, motion blur, 100 ms gap at frame 120 (In.45.14-like)");
  }
  add(fpv_base("outdoor_forward_easy", false, false, 9.0), 0.8, "outdoor field, forward camera, easy");
  add(fpv_base("outdoor_forward_medium", false, false, 12.0), 0.8, "outdoor field, forward camera, medium");
  {
    auto s = fpv_base("outdoor_forward_hard", false, false, 15.0);
    blur(s, 0.005);
    add(s, 0.8, "outdoor field, forward camera, hard, motion blur");
  }
  add(fpv_base("outdoor_45", false, true, 10.0), 0.8, "outdoor field, 45-deg-down camera");
  return v;
}

}  // namespace detail

/// The suite names.
[[nodiscard]] inline std::vector<std::string> suite_names() {
  return {std::string(kTartanLikeSuite), std::string(kFpvLikeSuite)};
}

/// All sequences of a suite, each with its default seed (FNV-1a of its name). Throws for an unknown suite.
[[nodiscard]] inline std::vector<SequenceSpec> suite(std::string_view name) {
  std::vector<SequenceSpec> v;
  if (name == kTartanLikeSuite) v = detail::make_tartan_like();
  else if (name == kFpvLikeSuite) v = detail::make_fpv_like();
  else throw Error("unknown suite '" + std::string(name) + "' (known: tartan-like, fpv-like)");
  for (auto& s : v) s.seed = hash_string(s.name);
  return v;
}

/// The named sequence of either suite; `seed` replaces its default seed. Throws for an unknown name.
[[nodiscard]] inline SequenceSpec sequence_spec(std::string_view name, std::optional<std::uint64_t> seed = std::nullopt) {
  for (const auto& sn : suite_names())
    for (auto& s : suite(sn))
      if (s.name == name) {
        if (seed) s.seed = *seed;
        return s;
      }
  throw Error("unknown sequence '" + std::string(name) + "' (see flowslam_render --list)");
}

}  // namespace sim
FLOWSLAM_END_NAMESPACE
