// SPDX-License-Identifier: BSD-3-Clause
// flowslam/map: a map point (ORB-SLAM3 MapPoint, spec §4.1).
#pragma once

#include <cstdint>
#include <map>

#include "flowslam/core/types.hpp"
#include "flowslam/features/descriptor.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

inline constexpr std::int64_t kNone = -1;  ///< "no keyframe", "no map point"

/// A 3-D point of the map with its observations (one keypoint per keyframe in monocular).
struct MapPoint {
  MapPointId id = kNone;
  Vec3d p_world = Vec3d::Zero();
  std::map<KeyFrameId, int> observations;  ///< keyframe → keypoint index; ordered, so iteration is deterministic
  KeyFrameId reference_kf = kNone;         ///< the keyframe that created it (next observer once that is erased)
  KeyFrameId first_kf = kNone;             ///< ORB-SLAM3 mnFirstKFid
  int visible = 1;                         ///< in the frustum of a tracked frame (ORB-SLAM3 mnVisible)
  int found = 1;                           ///< inlier of a tracked frame's local-map pose optimization (mnFound)
  bool bad = false;
  MapPointId replaced_by = kNone;
  Descriptor descriptor{};            ///< the observed descriptor with the smallest median distance to the others
  Vec3d normal = Vec3d::Zero();       ///< mean unit viewing direction (camera centre → point)
  double min_distance = 0.0;          ///< dmax / s(n_levels − 1)
  double max_distance = 0.0;          ///< |P − C_ref| · s(level in the reference keyframe)
  std::int64_t last_frame_seen = -1;  ///< ORB-SLAM3 mnLastFrameSeen (avoids re-adding to a frame's search)
  std::int64_t local_for_frame = -1;  ///< the frame whose local map holds it (ORB-SLAM3 mnTrackReferenceForFrame)

  [[nodiscard]] int num_observations() const noexcept { return static_cast<int>(observations.size()); }
  [[nodiscard]] double found_ratio() const noexcept { return static_cast<double>(found) / visible; }
  [[nodiscard]] bool observed_by(KeyFrameId kf) const { return observations.contains(kf); }
  [[nodiscard]] int index_in(KeyFrameId kf) const {
    const auto it = observations.find(kf);
    return it == observations.end() ? kNone : it->second;
  }
};

FLOWSLAM_END_NAMESPACE
