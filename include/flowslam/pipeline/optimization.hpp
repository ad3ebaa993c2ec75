// SPDX-License-Identifier: BSD-3-Clause
// flowslam/pipeline: builds the backend's problems from the map and writes the results back (spec §6.6, §9).
#pragma once

#include <atomic>
#include <map>
#include <set>
#include <utility>
#include <vector>

#include "flowslam/backend/problem.hpp"
#include "flowslam/map/map.hpp"
#include "flowslam/pipeline/concepts.hpp"
#include "flowslam/pipeline/frame.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// A match's cost information and its χ² test's gate_factor (ReprojectionObservation): gate_information / information.
template <class Weighting>
std::pair<Vec2d, Vec2d> weighted_information(const Weighting& weighting, int octave, const Vec2f& confidence,
                                             const ScaleLevels& levels) {
  const Vec2d info = weighting.information(octave, confidence, levels);
  return {info, weighting.gate_information(octave, confidence, levels).cwiseQuotient(info)};
}

/// Motion-only BA of `frame` over its matched points (ORB-SLAM3 PoseOptimization): writes the pose and the outlier
/// flags, returns the number of inliers (0 and nothing changed with fewer than 3 matches).
template <class Weighting, class Backend>
int optimize_frame_pose(Frame& frame, const Map& map, const AnyCamera& camera, const ScaleLevels& levels,
                        const Weighting& weighting, const Backend& backend) {
  PoseProblem problem;
  problem.T_cam_world = frame.T_cam_world;
  std::vector<std::size_t> index;
  for (std::size_t i = 0; i < frame.size(); ++i) {
    const MapPointId pid = frame.map_points[i];
    if (!map.valid(pid)) continue;
    const auto [info, gate] = weighted_information(weighting, frame.data->octave(i), frame.confidence[i], levels);
    problem.add(map.point(pid).p_world, frame.data->pixels[i], info, gate);
    index.push_back(i);
  }
  if (index.size() < 3) return 0;
  const int inliers = backend.optimize_pose(camera, problem);
  frame.T_cam_world = problem.T_cam_world;
  for (std::size_t k = 0; k < index.size(); ++k) frame.outlier[index[k]] = problem.outlier[k];
  return inliers;
}

/// The poses and points of a bundle adjustment and where they came from, for writing back.
struct BundleBinding {
  BundleProblem problem;
  std::vector<KeyFrameId> keyframes;  ///< per pose
  std::vector<MapPointId> points;     ///< per point
  std::vector<std::pair<MapPointId, KeyFrameId>> observations;  ///< per observation
};

/// Adds every observation of `points` by keyframes in `pose_of` (keyframe → pose index) to the binding.
template <class Weighting>
void add_observations(BundleBinding& b, const Map& map, const std::map<KeyFrameId, int>& pose_of,
                      const std::vector<MapPointId>& points, const ScaleLevels& levels, const Weighting& weighting) {
  for (const MapPointId pid : points) {
    const int point_index = b.problem.add_point(map.point(pid).p_world);
    b.points.push_back(pid);
    for (const auto& [kid, idx] : map.point(pid).observations) {
      const auto it = pose_of.find(kid);
      if (it == pose_of.end()) continue;
      const KeyFrame& kf = map.keyframe(kid);
      const auto i = static_cast<std::size_t>(idx);
      const auto [info, gate] = weighted_information(weighting, kf.data->octave(i), kf.confidence[i], levels);
      b.problem.observations.push_back({it->second, point_index, kf.data->pixels[i], info, gate});
      b.observations.emplace_back(pid, kid);
    }
  }
}

/// ORB-SLAM3 v1.0 LocalBundleAdjustment's problem: the keyframe and its covisibles free (the map's first keyframe
/// fixed), every other keyframe observing the local points fixed. Empty problem when there is nothing to fix.
template <class Weighting>
BundleBinding local_bundle_problem(const Map& map, KeyFrameId kid, const ScaleLevels& levels, const Weighting& weighting) {
  BundleBinding b;
  std::vector<KeyFrameId> local{kid};
  for (const auto& [w, other] : map.keyframe(kid).ordered) {
    if (!map.keyframe(other).bad) local.push_back(other);
  }
  std::set<KeyFrameId> local_set(local.begin(), local.end());
  std::vector<MapPointId> points;
  std::set<MapPointId> seen;
  for (const KeyFrameId k : local) {
    for (const MapPointId pid : map.keyframe(k).map_points) {
      if (map.valid(pid) && seen.insert(pid).second) points.push_back(pid);
    }
  }
  std::set<KeyFrameId> fixed;
  for (const MapPointId pid : points) {
    for (const auto& [other, idx] : map.point(pid).observations) {
      if (!local_set.contains(other) && !map.keyframe(other).bad) fixed.insert(other);
    }
  }
  std::map<KeyFrameId, int> pose_of;
  int n_fixed = 0;
  for (const KeyFrameId k : local) {
    const bool is_fixed = k == map.first_keyframe();
    n_fixed += is_fixed ? 1 : 0;
    pose_of[k] = b.problem.add_pose(map.keyframe(k).T_cam_world, is_fixed);
    b.keyframes.push_back(k);
  }
  for (const KeyFrameId k : fixed) {
    pose_of[k] = b.problem.add_pose(map.keyframe(k).T_cam_world, true);
    b.keyframes.push_back(k);
    ++n_fixed;
  }
  if (n_fixed == 0) return BundleBinding{};  // ORB-SLAM3: "0 fixed KF ... LBA aborted"
  add_observations(b, map, pose_of, points, levels, weighting);
  return b;
}

/// Global BA problem over every good keyframe (the first fixed) and point.
template <class Weighting>
BundleBinding global_bundle_problem(const Map& map, const ScaleLevels& levels, const Weighting& weighting) {
  BundleBinding b;
  std::map<KeyFrameId, int> pose_of;
  for (const KeyFrameId k : map.good_keyframes()) {
    pose_of[k] = b.problem.add_pose(map.keyframe(k).T_cam_world, k == map.first_keyframe());
    b.keyframes.push_back(k);
  }
  std::vector<MapPointId> points;
  for (const MapPoint& p : map.points()) {
    if (!p.bad) points.push_back(p.id);
  }
  add_observations(b, map, pose_of, points, levels, weighting);
  return b;
}

/// Writes optimized poses and points back (skipping entities erased meanwhile) and, when `erase_outliers`, removes
/// the observations the result flags (ORB-SLAM3 local BA: chi2 > 5.991 or negative depth).
inline void apply_bundle(Map& map, const BundleBinding& b, const BundleResult& result, bool erase_outliers) {
  for (std::size_t i = 0; i < b.keyframes.size(); ++i) {
    if (b.problem.pose_fixed[i]) continue;
    KeyFrame& kf = map.keyframe(b.keyframes[i]);
    if (!kf.bad) kf.T_cam_world = b.problem.T_cam_world[i];
  }
  for (std::size_t i = 0; i < b.points.size(); ++i) {
    MapPoint& p = map.point(b.points[i]);
    if (!p.bad) p.p_world = b.problem.points_world[i];
  }
  if (!erase_outliers) return;
  for (std::size_t o = 0; o < b.observations.size() && o < result.outlier.size(); ++o) {
    if (!result.outlier[o]) continue;
    const auto [pid, kid] = b.observations[o];
    if (map.point(pid).bad) continue;
    const int idx = map.point(pid).index_in(kid);
    if (idx >= 0) map.erase_match(kid, idx);
    map.erase_observation(pid, kid);
  }
}

FLOWSLAM_END_NAMESPACE
