// SPDX-License-Identifier: BSD-3-Clause
// flowslam/map: a keyframe (ORB-SLAM3 KeyFrame, spec §4.2).
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <set>
#include <utility>
#include <vector>

#include "flowslam/core/types.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/map/frame_data.hpp"
#include "flowslam/map/map_point.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// A keyframe: the frame's features (shared with the frame it was made from), its pose, its map points, and its
/// place in the covisibility graph and the spanning tree.
struct KeyFrame {
  KeyFrameId id = kNone;
  std::int64_t frame_id = -1;
  TimestampNs stamp = 0;
  SE3d T_cam_world;
  std::shared_ptr<FrameData> data;
  std::vector<MapPointId> map_points;  ///< per keypoint, kNone where none
  std::vector<Vec2f> confidence;       ///< per keypoint: the confidence of the association that found it (1 by descriptor)
  bool bad = false;

  std::map<KeyFrameId, int> connections;                  ///< covisibility weights (shared map points)
  std::vector<std::pair<int, KeyFrameId>> ordered;        ///< (weight, id), weight descending then id ascending
  KeyFrameId parent = kNone;
  std::set<KeyFrameId> children;
  std::set<KeyFrameId> loop_edges;
  bool first_connection = true;
  SE3d T_cam_parent;  ///< set when erased: its pose relative to its parent (trajectory recovery, spec §4.2)

  // Per-keyframe markers of ORB-SLAM3's searches (which frame / keyframe last used it).
  std::int64_t track_reference_for_frame = -1;
  KeyFrameId fuse_target_for_kf = kNone;

  [[nodiscard]] Vec3d camera_center() const { return T_cam_world.inverse().translation(); }
  [[nodiscard]] std::size_t size() const noexcept { return map_points.size(); }
  /// The best `n` covisible keyframes (ORB-SLAM3 GetBestCovisibilityKeyFrames).
  [[nodiscard]] std::vector<KeyFrameId> best_covisibles(std::size_t n) const {
    std::vector<KeyFrameId> out;
    for (std::size_t i = 0; i < ordered.size() && i < n; ++i) out.push_back(ordered[i].second);
    return out;
  }
  /// All covisible keyframes with weight ≥ w (ORB-SLAM3 GetCovisiblesByWeight).
  [[nodiscard]] std::vector<KeyFrameId> covisibles_by_weight(int w) const {
    std::vector<KeyFrameId> out;
    for (const auto& [w_other, other] : ordered) {
      if (w_other < w) break;
      out.push_back(other);
    }
    return out;
  }
  [[nodiscard]] int weight(KeyFrameId other) const {
    const auto it = connections.find(other);
    return it == connections.end() ? 0 : it->second;
  }
};

FLOWSLAM_END_NAMESPACE
