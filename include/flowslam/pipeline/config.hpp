// SPDX-License-Identifier: BSD-3-Clause
// flowslam/pipeline: the pipeline's settings, with ORB-SLAM3 v1.0's values as defaults (spec §5–§7).
#pragma once

#include <cstdint>

#include "flowslam/backend/problem.hpp"
#include "flowslam/pipeline/initializer.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// How tracking and local mapping share the machine.
enum class Scheduling {
  sequential,  ///< local mapping runs to completion inside track() after each new keyframe: deterministic
  threaded,    ///< local mapping in its own thread, as ORB-SLAM3 (keyframe insertion then depends on timing)
};

/// The inlier thresholds the paper's variants change (spec §6.2–§6.4, §12).
struct TrackingThresholds {
  int frame_min_inliers = 10;           ///< TrackWithMotionModel / TrackReferenceKeyFrame (the flow variants: 7)
  int motion_min_matches = 20;          ///< TrackWithMotionModel: matches needed before pose optimization
  int reference_min_matches = 15;       ///< TrackReferenceKeyFrame: SearchByBoW matches needed
  int local_map_min_inliers = 30;       ///< TrackLocalMap (mono)
  int local_map_min_inliers_after_relocalization = 50;  ///< within fps frames of a relocalization
  int recently_lost_min_inliers = 10;   ///< TrackLocalMap while RECENTLY_LOST: > 10
};

struct SlamConfig {
  Scheduling scheduling = Scheduling::sequential;
  double fps = 30.0;  ///< Camera.fps: mMaxFrames = fps, the 3-s recently-lost timeout is in stamps
  TrackingThresholds thresholds{};

  // Initialization (spec §5).
  int init_min_keypoints = 100;  ///< a reference frame needs > 100 keypoints
  int init_min_matches = 100;    ///< SearchForInitialization needs ≥ 100 matches
  int init_min_points = 50;      ///< the initial map needs ≥ 50 points (ORB-SLAM2: 100)
  int init_ba_iterations = 20;
  InitializerConfig initializer{};

  // Tracking (spec §6).
  int max_local_keyframes = 80;
  double local_search_radius = 1.0;                 ///< th of SearchLocalPoints
  double local_search_radius_after_relocalization = 5.0;
  double local_search_radius_recently_lost = 15.0;
  double local_search_ratio = 0.8;
  double recently_lost_timeout_s = 3.0;
  int new_map_min_keyframes = 10;   ///< LOST with ≥ this many keyframes starts a new map; fewer resets the map
  double keyframe_ref_ratio = 0.9;  ///< thRefRatio (mono)
  int keyframe_min_inliers = 15;
  int min_frames_between_keyframes = 0;  ///< mMinFrames

  // Relocalization (spec §6.5).
  float relocalization_ratio = 0.75f;      ///< SearchByBoW ratio against each candidate
  int relocalization_min_matches = 15;     ///< fewer BoW matches → candidate discarded
  int relocalization_min_inliers = 50;     ///< accepted at ≥ 50 inliers after the guided searches

  // Local mapping (spec §7).
  int triangulation_neighbours = 30;  ///< ORB-SLAM2: 20
  int fusion_neighbours = 30;
  int fusion_second_neighbours = 20;  ///< ORB-SLAM2: 5
  int local_ba_iterations = 10;
  bool keyframe_culling = true;
  double keyframe_redundancy = 0.9;
  int keyframe_culling_max = 100;
};

FLOWSLAM_END_NAMESPACE
