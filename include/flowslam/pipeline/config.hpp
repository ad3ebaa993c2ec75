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
  sequential,  ///< local mapping, then loop closing, run to completion inside track() after each new keyframe:
               ///< deterministic
  threaded,    ///< local mapping and loop closing in their own threads, as ORB-SLAM3 (keyframe insertion then depends
               ///< on timing)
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

/// Loop closing (spec §8.1 place recognition, §8.2 correction, §9), ORB-SLAM3 v1.0's values.
struct LoopClosingConfig {
  int min_keyframes = 12;             ///< no detection while the map has fewer keyframes
  int candidates = 3;                 ///< DetectNBestCandidates(KF, 3)
  int covisibles = 10;                ///< a candidate's window: itself and its 10 best covisibles
  float bow_ratio = 0.9f;             ///< SearchByBoW(current, window keyframe) ratio (orientation check on)
  int bow_min_matches = 20;           ///< union of the window's BoW-matched points
  int ransac_min_inliers = 15;        ///< Sim3Solver RANSAC (0.99, > 15, 300); ORB-SLAM2: 20
  int ransac_iterations = 300;
  double projection_radius = 8.0;     ///< first Sim(3) projection search, Hamming ≤ 1.5 TH_LOW
  int projection_min_matches = 50;
  double sim3_chi2 = 10.0;            ///< OptimizeSim3 gate
  int sim3_min_inliers = 20;
  double refined_radius = 5.0;        ///< projection with the optimized Sim(3), Hamming ≤ TH_LOW
  int refined_min_matches = 80;       ///< ORB-SLAM2: 40
  double confirmation_radius = 3.0;   ///< FindMatchesByProjection, Hamming ≤ 1.5 TH_LOW
  int confirmation_min_matches = 30;  ///< per covisible of the current keyframe (spatial) or per new keyframe
  int coincidences = 3;               ///< confirmations that make a detection
  int temporal_min_inliers = 50;      ///< DetectAndReffineSim3FromLastKF: OptimizeSim3 > 50
  int temporal_min_matches = 100;     ///< then ≥ 100 projection matches
  int temporal_max_failures = 2;      ///< consecutive failed keyframes that discard a stored candidate
  /// Deviation (ORB-SLAM3 has no such test): a verified loop whose correction moves the current keyframe by more than
  /// this fraction of the keyframe path since the matched keyframe is refused (periodic textures, see
  /// docs/loop_closing.md); 0 accepts every verified loop.
  double max_correction_ratio = 0.03;
  double fuse_radius = 4.0;           ///< SearchAndFuse(th 4)
  int essential_min_weight = 100;     ///< covisibility edges of the essential graph
  int essential_iterations = 20;
  int global_ba_iterations = 10;      ///< loop global BA, no robust kernel
  bool global_ba = true;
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

  // Loop closing (spec §8, §11): the third thread in threaded mode, inline after local mapping in sequential mode.
  bool loop_closing = true;
  LoopClosingConfig loop{};
};

FLOWSLAM_END_NAMESPACE
