// SPDX-License-Identifier: BSD-3-Clause
// flowslam/pipeline: the descriptor searches every preset keeps — the local-map search by projection and fusion
// (ORB-SLAM3 isInFrustum, SearchByProjection(F, localMPs), Fuse; spec §3, §6.4, §7).
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <vector>

#include "flowslam/frontend/orb_matcher.hpp"
#include "flowslam/geometry/camera/camera_variant.hpp"
#include "flowslam/map/map.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// A map point that passed isInFrustum: where it projects, at which predicted octave, and its viewing cosine.
struct PointInView {
  MapPointId point = kNone;
  Vec2d pixel = Vec2d::Zero();
  int level = 0;
  double view_cos = 1.0;
};

/// A viewing-cosine limit that accepts every viewing angle.
inline constexpr double kNoViewingAngleLimit = -std::numeric_limits<double>::infinity();

/// ORB-SLAM3 Frame::isInFrustum: positive depth (a valid projection), inside the image, distance within
/// [0.8 dmin, 1.2 dmax], viewing angle to the mean normal with cos ≥ `view_cos_limit` (0.5 = 60°).
/// `center` is the camera centre, −Rᵀt of T_cam_world (passed in: it is the same for every point of a search).
[[nodiscard]] inline std::optional<PointInView> in_frustum(const MapPoint& p, const SE3d& T_cam_world,
                                                           const Vec3d& center, const AnyCamera& camera,
                                                           const FrameData& data, const ScaleLevels& levels,
                                                           double view_cos_limit = 0.5) {
  const Vec3d p_cam = T_cam_world * p.p_world;
  const auto uv = camera.project_checked(p_cam);
  if (!uv || !data.in_image(*uv)) return std::nullopt;
  const Vec3d po = p.p_world - center;
  const double dist = po.norm();
  if (dist < 0.8 * p.min_distance || dist > 1.2 * p.max_distance) return std::nullopt;
  const double view_cos = po.dot(p.normal) / dist;
  if (view_cos < view_cos_limit) return std::nullopt;
  return PointInView{p.id, *uv, levels.predict_level(dist, p.max_distance), view_cos};
}

/// ORB-SLAM3 SearchByProjection(F, vpMapPoints, th, ratio): radius th·(2.5 if view cos > 0.998 else 4)·s(level),
/// octaves level−1 … level, keypoints already holding an observed point skipped, best ≤ TH_HIGH, ratio test only
/// when best and second best share an octave. Writes the matches into `frame_points`; returns their number.
inline int search_by_projection(const Map& map, const std::vector<PointInView>& in_view, const FrameData& data,
                                std::vector<MapPointId>& frame_points, const ScaleLevels& levels, double th,
                                double ratio = 0.8) {
  int matches = 0;
  for (const PointInView& v : in_view) {
    const MapPoint& p = map.point(v.point);
    const double r = th * (v.view_cos > 0.998 ? 2.5 : 4.0) * levels.s(v.level);
    const auto candidates = data.grid.features_in_area(static_cast<float>(v.pixel.x()), static_cast<float>(v.pixel.y()),
                                                       static_cast<float>(r), v.level - 1, v.level);
    if (candidates.empty()) continue;
    const DescriptorMatch m = best_two_matches(p.descriptor, data.features, candidates, [&](std::size_t j) {
      const MapPointId q = frame_points[j];
      return q >= 0 && map.valid(q) && map.point(q).num_observations() > 0;
    });
    if (m.index < 0 || m.distance > kHammingThHigh) continue;
    if (m.octave == m.second_octave && m.distance > ratio * m.second_distance) continue;
    frame_points[static_cast<std::size_t>(m.index)] = v.point;
    ++matches;
  }
  return matches;
}

/// ORB-SLAM3 SearchByProjection(F, KF, alreadyFound, th, ORBdist) (relocalization refinement): projects the keyframe's
/// points not yet matched in the frame with the frame's pose, radius th·s(predicted level), octaves level−1 … level+1,
/// best ≤ orb_distance, rotation check. Writes into `frame_points`; returns the number of new matches.
inline int search_keyframe_by_projection(const Map& map, const KeyFrame& kf, const FrameData& data,
                                         std::vector<MapPointId>& frame_points, const SE3d& T_cam_world,
                                         const AnyCamera& camera, const ScaleLevels& levels, double th,
                                         int orb_distance) {
  const Vec3d center = T_cam_world.inverse().translation();
  std::vector<MapPointId> found;
  for (const MapPointId pid : frame_points) {
    if (pid >= 0) found.push_back(pid);
  }
  std::sort(found.begin(), found.end());
  RotationHistogram histogram;
  std::vector<std::pair<int, MapPointId>> added;
  for (std::size_t i = 0; i < kf.size(); ++i) {
    const MapPointId pid = kf.map_points[i];
    if (!map.valid(pid) || std::binary_search(found.begin(), found.end(), pid)) continue;
    const MapPoint& p = map.point(pid);
    // isInFrustum without its viewing-angle test (ORB-SLAM3's keyframe variant checks none).
    const auto view = in_frustum(p, T_cam_world, center, camera, data, levels, kNoViewingAngleLimit);
    if (!view) continue;
    const int level = view->level;
    const double r = th * levels.s(level);
    const auto candidates = data.grid.features_in_area(static_cast<float>(view->pixel.x()),
                                                       static_cast<float>(view->pixel.y()), static_cast<float>(r),
                                                       level - 1, level + 1);
    if (candidates.empty()) continue;
    const DescriptorMatch m = best_two_matches(p.descriptor, data.features, candidates,
                                               [&](std::size_t j) { return frame_points[j] >= 0; });
    if (m.index < 0 || m.distance > orb_distance) continue;
    frame_points[static_cast<std::size_t>(m.index)] = pid;
    histogram.add(kf.data->keypoint(i).angle, data.keypoint(static_cast<std::size_t>(m.index)).angle, m.index);
    added.emplace_back(m.index, pid);
  }
  int n = static_cast<int>(added.size());
  for (const int j : histogram.rejected()) {
    frame_points[static_cast<std::size_t>(j)] = kNone;
    --n;
  }
  return n;
}

/// ORB-SLAM3 ORBmatcher::Fuse(KF, vpMapPoints, th = 3): projects each point into the keyframe (depth, bounds,
/// distance interval, viewing angle < 60°), searches radius th·s(level) at octaves level−1 … level with the
/// reprojection gate e²/σ² ≤ 5.99, and on a best ≤ TH_LOW either adds the observation or, when the keypoint
/// already has a point, keeps the one with more observations (Replace). Returns the number of fused points.
inline int fuse(Map& map, KeyFrameId kid, const std::vector<MapPointId>& points, const AnyCamera& camera,
                const ScaleLevels& levels, double th = 3.0) {
  int fused = 0;
  const Vec3d center = map.keyframe(kid).camera_center();
  for (const MapPointId pid0 : points) {
    const MapPointId pid = map.resolve(pid0);
    if (pid < 0) continue;
    KeyFrame& kf = map.keyframe(kid);
    if (map.point(pid).observed_by(kid)) continue;
    const auto view = in_frustum(map.point(pid), kf.T_cam_world, center, camera, *kf.data, levels, 0.5);
    if (!view) continue;
    const double r = th * levels.s(view->level);
    const auto candidates = kf.data->grid.features_in_area(static_cast<float>(view->pixel.x()),
                                                           static_cast<float>(view->pixel.y()), static_cast<float>(r),
                                                           view->level - 1, view->level);
    int best = 256, best_idx = -1;
    for (const std::size_t j : candidates) {
      const int level = kf.data->octave(j);
      if (level < view->level - 1 || level > view->level) continue;
      const double e2 = (kf.data->pixels[j] - view->pixel).squaredNorm();
      if (e2 * levels.inv_sigma2[static_cast<std::size_t>(level)] > 5.99) continue;
      const int d = hamming_distance(map.point(pid).descriptor, kf.data->features.descriptors[j]);
      if (d < best) {
        best = d;
        best_idx = static_cast<int>(j);
      }
    }
    if (best_idx < 0 || best > kHammingThLow) continue;
    const MapPointId existing = kf.map_points[static_cast<std::size_t>(best_idx)];
    if (existing >= 0 && map.valid(existing)) {
      if (map.point(existing).num_observations() > map.point(pid).num_observations()) {
        map.replace(pid, existing);
        map.compute_descriptor(existing);
      } else {
        map.replace(existing, pid);
        map.compute_descriptor(pid);
      }
    } else {
      map.add_observation(pid, kid, best_idx);
    }
    ++fused;
  }
  return fused;
}

FLOWSLAM_END_NAMESPACE
