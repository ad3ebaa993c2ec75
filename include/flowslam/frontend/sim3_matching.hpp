// SPDX-License-Identifier: BSD-3-Clause
// flowslam/frontend: the Sim(3)-guided searches of loop closing (ORB-SLAM2/3 ORBmatcher SearchBySim3,
// SearchByProjection(KF, Scw, …), Fuse(KF, Scw, …); spec §8.1, §8.2).
#pragma once

#include <algorithm>
#include <cstddef>
#include <limits>
#include <optional>
#include <span>
#include <unordered_set>
#include <vector>

#include "flowslam/core/types.hpp"
#include "flowslam/features/descriptor.hpp"
#include "flowslam/geometry/camera/camera_variant.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/geometry/sim3.hpp"
#include "flowslam/map/map.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// The rigid camera pose of a Sim(3) world-to-camera transform: [R, t / s] (ORB-SLAM3's "Sim3:[sR t;0 1] ->
/// SE3:[R t/s;0 1]"). Both give the same image of every world point; the SE3 is what keyframes store.
[[nodiscard]] inline SE3d se3_of_sim3(const Sim3d& S_cam_world) {
  return SE3d(S_cam_world.so3(), Vec3d(S_cam_world.translation() / S_cam_world.scale()));
}

namespace detail {

/// Where a map point lands in a keyframe seen from `T_cam_world`, with ORB-SLAM3's visibility tests of the Sim(3)
/// searches: positive depth, inside the image, distance from `center` within the point's scale-invariance interval
/// [0.8 dmin, 1.2 dmax] and, when `check_view_angle`, viewing angle to the mean normal < 60°.
struct Sim3Projection {
  Vec2d pixel = Vec2d::Zero();
  int level = 0;
};
[[nodiscard]] inline std::optional<Sim3Projection> project_for_search(const MapPoint& p, const SE3d& T_cam_world,
                                                                      const Vec3d& center, const AnyCamera& camera,
                                                                      const FrameData& data, const ScaleLevels& levels,
                                                                      bool check_view_angle) {
  const Vec3d p_cam = T_cam_world * p.p_world;
  if (!(p_cam.z() > 0.0)) return std::nullopt;
  const auto uv = camera.project_checked(p_cam);
  if (!uv || !data.in_image(*uv)) return std::nullopt;
  const Vec3d po = p.p_world - center;
  const double dist = po.norm();
  if (dist < 0.8 * p.min_distance || dist > 1.2 * p.max_distance) return std::nullopt;
  if (check_view_angle && po.dot(p.normal) < 0.5 * dist) return std::nullopt;
  return Sim3Projection{*uv, levels.predict_level(dist, p.max_distance)};
}

/// The keypoint at octave level−1 … level, within radius `r` of `pixel`, with the smallest Hamming distance to
/// `descriptor` (first wins ties); skip(j) leaves candidate j out. Returns (index, distance), index −1 when none.
template <class Skip>
[[nodiscard]] std::pair<int, int> closest_descriptor(const Descriptor& descriptor, const FrameData& data,
                                                     const Vec2d& pixel, double r, int level, Skip&& skip) {
  const auto candidates = data.grid.features_in_area(static_cast<float>(pixel.x()), static_cast<float>(pixel.y()),
                                                     static_cast<float>(r), level - 1, level);
  int best = std::numeric_limits<int>::max(), best_idx = -1;
  for (const std::size_t j : candidates) {
    const int octave = data.octave(j);
    if (octave < level - 1 || octave > level || skip(j)) continue;
    const int d = hamming_distance(descriptor, data.features.descriptors[j]);
    if (d < best) {
      best = d;
      best_idx = static_cast<int>(j);
    }
  }
  return {best_idx, best};
}

}  // namespace detail

/// ORB-SLAM2 ORBmatcher::SearchBySim3(KF1, KF2, vpMatches12, s12, R12, t12, th): with p_cam1 = S12 · p_cam2, each
/// unmatched point of kf1 is mapped into kf2 (S12⁻¹) and each unmatched point of kf2 into kf1 (S12); a point is
/// searched when it has positive depth, lies inside the image and its camera-frame distance is in its
/// scale-invariance interval; radius th·s(predicted level), octaves level−1 … level, best Hamming ≤ TH_HIGH (100).
/// Only the pairs found both ways are kept (the "agreement" check). `matches12` (one entry per kf1 keypoint, kNone
/// where none) holds the matches found so far — their keypoints are skipped on both sides — and receives the new ones.
/// Returns the number of new matches. Deviation: ORB-SLAM2 tests the distance in the other keyframe's camera (scaled
/// by s12) against the point's own interval; here it is divided by the Sim(3)'s scale first, so that a loop with
/// scale drift keeps its points (identical for s12 = 1).
inline int search_by_sim3(const Map& map, const KeyFrame& kf1, const KeyFrame& kf2, std::vector<MapPointId>& matches12,
                          const Sim3d& S12, const AnyCamera& camera, const ScaleLevels& levels, double th = 7.5) {
  const std::size_t n1 = kf1.size(), n2 = kf2.size();
  matches12.resize(n1, kNone);
  std::vector<char> matched1(n1, 0), matched2(n2, 0);
  for (std::size_t i = 0; i < n1; ++i) {
    const MapPointId q = matches12[i];
    if (q < 0) continue;
    matched1[i] = 1;
    const int i2 = map.point(q).index_in(kf2.id);
    if (i2 >= 0 && static_cast<std::size_t>(i2) < n2) matched2[static_cast<std::size_t>(i2)] = 1;
  }
  const Sim3d S21 = S12.inverse();
  // One direction: points of `from` (camera a) mapped with S_b_a into `to` (camera b); camera-frame distances
  // (ORB-SLAM2 compares |p_cam| with the point's own distance interval).
  const auto search = [&](const KeyFrame& from, const KeyFrame& to, const std::vector<char>& matched_from,
                          const Sim3d& S_to_from) {
    std::vector<int> match(from.size(), -1);
    for (std::size_t i = 0; i < from.size(); ++i) {
      const MapPointId pid = from.map_points[i];
      if (pid < 0 || matched_from[i] != 0 || !map.valid(pid)) continue;
      const MapPoint& p = map.point(pid);
      const Vec3d p_to = S_to_from * (from.T_cam_world * p.p_world);
      if (!(p_to.z() > 0.0)) continue;
      const auto uv = camera.project_checked(p_to);
      if (!uv || !to.data->in_image(*uv)) continue;
      const double dist = p_to.norm() / S_to_from.scale();  // in the point's own map units (see below)
      if (dist < 0.8 * p.min_distance || dist > 1.2 * p.max_distance) continue;
      const int level = levels.predict_level(dist, p.max_distance);
      const auto [idx, d] = detail::closest_descriptor(p.descriptor, *to.data, *uv, th * levels.s(level), level,
                                                       [](std::size_t) { return false; });
      if (idx >= 0 && d <= kHammingThHigh) match[i] = idx;
    }
    return match;
  };
  const std::vector<int> match1 = search(kf1, kf2, matched1, S21);
  const std::vector<int> match2 = search(kf2, kf1, matched2, S12);
  int found = 0;
  for (std::size_t i1 = 0; i1 < n1; ++i1) {
    const int i2 = match1[i1];
    if (i2 < 0 || match2[static_cast<std::size_t>(i2)] != static_cast<int>(i1)) continue;
    matches12[i1] = kf2.map_points[static_cast<std::size_t>(i2)];
    ++found;
  }
  return found;
}

/// ORB-SLAM3 ORBmatcher::SearchByProjection(KF, Scw, vpPoints, vpMatched, th, ratioHamming): projects `points`
/// (world frame) into `kf` seen from the Sim(3) pose `S_cam_world` (as its SE3 [R, t/s]); a point already in
/// `matched` or bad is skipped; visibility as isInFrustum (depth, image, [0.8 dmin, 1.2 dmax], < 60°); radius
/// th·s(predicted level), octaves level−1 … level, keypoints already in `matched` skipped, best Hamming ≤
/// ratio_hamming·TH_LOW, no ratio test. `matched` has one entry per keypoint of kf (kNone where none; resized if
/// needed) and receives the new matches; `matched_source`, when given, receives points_source[i] of each match (the
/// keyframe a point was taken from, ORB-SLAM3's vpMatchedKF). Returns the number of new matches.
inline int search_by_projection_sim3(const Map& map, const KeyFrame& kf, const Sim3d& S_cam_world,
                                     std::span<const MapPointId> points, std::vector<MapPointId>& matched,
                                     const AnyCamera& camera, const ScaleLevels& levels, double th,
                                     double ratio_hamming, std::span<const KeyFrameId> points_source = {},
                                     std::vector<KeyFrameId>* matched_source = nullptr) {
  matched.resize(kf.size(), kNone);
  if (matched_source != nullptr) matched_source->resize(kf.size(), kNone);
  const SE3d T_cam_world = se3_of_sim3(S_cam_world);
  const Vec3d center = T_cam_world.inverse().translation();
  std::unordered_set<MapPointId> already(matched.begin(), matched.end());
  already.erase(kNone);
  const double max_distance = ratio_hamming * kHammingThLow;
  int found = 0;
  for (std::size_t k = 0; k < points.size(); ++k) {
    const MapPointId pid = points[k];
    if (!map.valid(pid) || already.contains(pid)) continue;
    const MapPoint& p = map.point(pid);
    const auto proj = detail::project_for_search(p, T_cam_world, center, camera, *kf.data, levels, true);
    if (!proj) continue;
    const auto [idx, d] = detail::closest_descriptor(p.descriptor, *kf.data, proj->pixel, th * levels.s(proj->level),
                                                     proj->level, [&](std::size_t j) { return matched[j] >= 0; });
    if (idx < 0 || static_cast<double>(d) > max_distance) continue;
    matched[static_cast<std::size_t>(idx)] = pid;
    if (matched_source != nullptr && k < points_source.size()) {
      (*matched_source)[static_cast<std::size_t>(idx)] = points_source[k];
    }
    ++found;
  }
  return found;
}

/// ORB-SLAM3 ORBmatcher::Fuse(KF, Scw, vpPoints, th, vpReplacePoint) (loop fusion, th 4): projects `points` into
/// keyframe `kid` seen from `S_cam_world` (visibility as search_by_projection_sim3; points the keyframe held when the
/// call began, and bad ones, skipped); radius th·s(level), octaves level−1 … level, best Hamming ≤ TH_LOW (50). A
/// match on a free keypoint adds the observation at once; a match on a keypoint holding a good point returns that
/// point in replace[i], for the caller to replace by points[i] (ORB-SLAM3 replaces after the search, under the map
/// lock). Returns replace (one entry per point, kNone where nothing is to replace).
inline std::vector<MapPointId> fuse_by_sim3(Map& map, KeyFrameId kid, const Sim3d& S_cam_world,
                                            std::span<const MapPointId> points, const AnyCamera& camera,
                                            const ScaleLevels& levels, double th = 4.0) {
  std::vector<MapPointId> replace(points.size(), kNone);
  const SE3d T_cam_world = se3_of_sim3(S_cam_world);
  const Vec3d center = T_cam_world.inverse().translation();
  const KeyFrame& kf0 = map.keyframe(kid);
  std::unordered_set<MapPointId> already;
  for (const MapPointId pid : kf0.map_points) {
    if (map.valid(pid)) already.insert(pid);
  }
  for (std::size_t k = 0; k < points.size(); ++k) {
    const MapPointId pid = points[k];
    if (!map.valid(pid) || already.contains(pid)) continue;
    const KeyFrame& kf = map.keyframe(kid);
    const MapPoint& p = map.point(pid);
    const auto proj = detail::project_for_search(p, T_cam_world, center, camera, *kf.data, levels, true);
    if (!proj) continue;
    const auto [idx, d] = detail::closest_descriptor(p.descriptor, *kf.data, proj->pixel, th * levels.s(proj->level),
                                                     proj->level, [](std::size_t) { return false; });
    if (idx < 0 || d > kHammingThLow) continue;
    const MapPointId in_kf = kf.map_points[static_cast<std::size_t>(idx)];
    if (in_kf >= 0) {
      if (map.valid(in_kf)) replace[k] = in_kf;
    } else if (!map.point(pid).observed_by(kid)) {
      map.add_observation(pid, kid, idx);
    }
  }
  return replace;
}

FLOWSLAM_END_NAMESPACE
