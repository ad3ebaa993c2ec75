// SPDX-License-Identifier: BSD-3-Clause
// flowslam/pipeline: the frame being tracked (ORB-SLAM3 Frame) and the per-frame trajectory record.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "flowslam/core/types.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/map/frame_data.hpp"
#include "flowslam/map/map_point.hpp"
#include "flowslam/pipeline/concepts.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// ORB-SLAM3's tracking states (spec §6.1, visual only).
enum class TrackingState { no_images_yet, not_initialized, ok, recently_lost, lost };

[[nodiscard]] inline const char* to_string(TrackingState s) {
  switch (s) {
    case TrackingState::no_images_yet: return "no_images_yet";
    case TrackingState::not_initialized: return "not_initialized";
    case TrackingState::ok: return "ok";
    case TrackingState::recently_lost: return "recently_lost";
    case TrackingState::lost: return "lost";
  }
  return "?";
}

/// A frame: shared features, its map-point matches, the confidence of each match, and its pose once tracked.
struct Frame {
  std::int64_t id = -1;
  TimestampNs stamp = 0;
  std::shared_ptr<FrameData> data;
  std::vector<MapPointId> map_points;
  std::vector<bool> outlier;
  std::vector<Vec2f> confidence;
  SE3d T_cam_world;
  bool has_pose = false;
  KeyFrameId reference_kf = kNone;

  Frame() = default;
  Frame(std::int64_t frame_id, TimestampNs t, std::shared_ptr<FrameData> d)
      : id(frame_id), stamp(t), data(std::move(d)), map_points(data->size(), kNone), outlier(data->size(), false),
        confidence(data->size(), Vec2f::Ones()) {}

  [[nodiscard]] std::size_t size() const noexcept { return map_points.size(); }
  [[nodiscard]] FrameView view() const { return FrameView{id, data.get(), &map_points, &outlier, T_cam_world}; }
  void clear_matches() {
    std::fill(map_points.begin(), map_points.end(), kNone);
    std::fill(outlier.begin(), outlier.end(), false);
    std::fill(confidence.begin(), confidence.end(), Vec2f::Ones());
  }
  void set_associations(const std::vector<PointAssociation>& associations) {
    clear_matches();
    for (const PointAssociation& a : associations) {
      map_points[static_cast<std::size_t>(a.keypoint)] = a.point;
      confidence[static_cast<std::size_t>(a.keypoint)] = a.confidence;
    }
  }
};

/// What the trajectory keeps of each frame (ORB-SLAM3 mlRelativeFramePoses, mlpReferences, mlbLost; spec §10):
/// the pose relative to the reference keyframe, so later keyframe corrections carry through.
struct TrackedFrame {
  std::int64_t frame_id = -1;
  TimestampNs stamp = 0;
  int map = -1;                    ///< index into the atlas
  KeyFrameId reference_kf = kNone;
  SE3d T_cam_ref;
  TrackingState state = TrackingState::no_images_yet;
  bool has_pose = false;           ///< tracked OK (the initialization frame included)
};

FLOWSLAM_END_NAMESPACE
