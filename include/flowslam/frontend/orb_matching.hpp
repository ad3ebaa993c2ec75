// SPDX-License-Identifier: BSD-3-Clause
// flowslam/frontend: `OrbMatching`, ORB-SLAM3's descriptor association as a FrontendPolicy.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include <opencv2/core.hpp>

#include "flowslam/features/orb_extractor.hpp"
#include "flowslam/frontend/orb_matcher.hpp"
#include "flowslam/pipeline/concepts.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// Settings of OrbMatching (ORB-SLAM3 spec §2, §3, §6.2, §6.3).
struct OrbMatchingConfig {
  OrbExtractorConfig extractor{};
  int init_feature_factor = 5;          ///< 5× nFeatures while not initialized (spec §2.5; ORB-SLAM2: 2×)
  float init_window = 100.0f;           ///< SearchForInitialization window (px)
  float init_ratio = 0.9f;              ///< SearchForInitialization ratio
  float motion_radius = 15.0f;          ///< TrackWithMotionModel th (mono), radius th·s(octave)
  int motion_min_matches = 20;          ///< < 20 → retry with 2·th, still < 20 → fail
  float reference_ratio = 0.7f;         ///< TrackReferenceKeyFrame SearchByBoW ratio
  bool check_orientation = true;        ///< the rotation-histogram check where ORB-SLAM3 applies it
};

/// ORB-SLAM3's association: ORB on 8 levels, SearchForInitialization, SearchByProjection from the last frame with
/// the motion-model pose, SearchByBoW against the reference keyframe, SearchForTriangulation between keyframes.
class OrbMatching {
 public:
  using Config = OrbMatchingConfig;
  static constexpr bool kLearnedAssociation = false;

  explicit OrbMatching(const Config& config = Config{})
      : config_(config),
        extractor_(config.extractor),
        init_extractor_(init_config(config)),
        levels_(config.extractor.n_levels, config.extractor.scale_factor) {}
  OrbMatching(const OrbMatching& o) : OrbMatching(o.config_) {}
  OrbMatching& operator=(const OrbMatching& o) {
    if (this != &o) *this = OrbMatching(o.config_);
    return *this;
  }
  OrbMatching(OrbMatching&&) noexcept = default;
  OrbMatching& operator=(OrbMatching&&) noexcept = default;

  [[nodiscard]] const Config& config() const noexcept { return config_; }
  [[nodiscard]] const ScaleLevels& levels() const noexcept { return levels_; }

  [[nodiscard]] Features extract(const cv::Mat& gray, std::int64_t /*frame_id*/, bool initializing) {
    return initializing && config_.init_feature_factor > 1 ? init_extractor_.extract(gray) : extractor_.extract(gray);
  }

  int initialization_matches(const FrameData& reference, std::int64_t /*reference_id*/, const FrameData& current,
                             std::int64_t /*current_id*/, std::vector<Vec2f>& prev_matched, std::vector<int>& matches12) {
    return search_for_initialization(reference.features, current.features, current.grid, prev_matched, matches12,
                                     config_.init_window, config_.init_ratio, config_.check_orientation);
  }

  /// TrackWithMotionModel's SearchByProjection(F, lastF, th = 15), retried at 30 when < 20 matches (spec §6.3).
  std::vector<PointAssociation> track_last_frame(const FrameView& last, const FrameData& current, std::int64_t /*id*/,
                                            const SE3d& T_cam_world_predicted, const AnyCamera& camera, const Map& map) {
    auto out = project_last_frame(last, current, T_cam_world_predicted, camera, map, config_.motion_radius);
    if (static_cast<int>(out.size()) < config_.motion_min_matches) {
      out = project_last_frame(last, current, T_cam_world_predicted, camera, map, 2.0f * config_.motion_radius);
    }
    return out;
  }

  /// TrackReferenceKeyFrame's SearchByBoW(refKF, F), ratio 0.7, orientation check (spec §6.2). Both BoW computed.
  std::vector<PointAssociation> track_reference_keyframe(const KeyFrame& reference, const FrameData& current,
                                                    std::int64_t /*id*/, const Map& map, const Vocabulary& /*voc*/) {
    const std::vector<char> usable_kf = map.valid_mask(reference);
    const std::vector<char> usable_frame(current.size(), 1);
    std::vector<PointAssociation> out;
    for (const auto& [i1, i2] : search_by_bow(reference.data->feature_vector, reference.data->features, usable_kf,
                                              current.feature_vector, current.features, usable_frame,
                                              config_.reference_ratio, config_.check_orientation)) {
      out.push_back({i2, reference.map_points[static_cast<std::size_t>(i1)], Vec2f::Ones()});
    }
    return out;
  }

  /// CreateNewMapPoints' SearchForTriangulation: same vocabulary node, both keypoints without a map point, no ratio,
  /// no orientation check, the caller's epipolar test (spec §3, §7).
  std::vector<KeypointPair> triangulation_matches(const KeyFrame& kf1, const KeyFrame& kf2, const Map& map,
                                                  const Vocabulary& /*voc*/, const std::function<bool(int, int)>& accept) {
    std::vector<char> usable1(kf1.size()), usable2(kf2.size());
    for (std::size_t i = 0; i < kf1.size(); ++i) usable1[i] = map.valid(kf1.map_points[i]) ? 0 : 1;
    for (std::size_t i = 0; i < kf2.size(); ++i) usable2[i] = map.valid(kf2.map_points[i]) ? 0 : 1;
    std::vector<KeypointPair> out;
    for (const auto& [i1, i2] : search_for_triangulation(kf1.data->feature_vector, kf1.data->features, usable1,
                                                         kf2.data->feature_vector, kf2.data->features, usable2, accept,
                                                         false)) {
      out.push_back({i1, i2, Vec2f::Ones()});
    }
    return out;
  }

 private:
  static OrbExtractorConfig init_config(const Config& c) {
    OrbExtractorConfig e = c.extractor;
    e.n_features = c.extractor.n_features * std::max(1, c.init_feature_factor);
    return e;
  }

  std::vector<PointAssociation> project_last_frame(const FrameView& last, const FrameData& current, const SE3d& T_cw,
                                              const AnyCamera& camera, const Map& map, float th) const {
    std::vector<PointAssociation> out;
    std::vector<MapPointId> taken(current.size(), kNone);
    RotationHistogram histogram;
    for (std::size_t i = 0; i < last.map_points->size(); ++i) {
      const MapPointId pid = (*last.map_points)[i];
      if (!map.valid(pid) || (*last.outlier)[i]) continue;
      const Vec3d p_cam = T_cw * map.point(pid).p_world;
      const auto uv = camera.project_checked(p_cam);
      if (!uv || !current.in_image(*uv)) continue;
      const int last_octave = last.data->octave(i);
      const float radius = th * static_cast<float>(levels_.s(last_octave));
      const auto candidates = current.grid.features_in_area(static_cast<float>(uv->x()), static_cast<float>(uv->y()),
                                                            radius, last_octave - 1, last_octave + 1);
      if (candidates.empty()) continue;
      const DescriptorMatch m = best_two_matches(map.point(pid).descriptor, current.features, candidates,
                                                 [&](std::size_t j) { return taken[j] != kNone; });
      if (m.index < 0 || m.distance > kHammingThHigh) continue;
      taken[static_cast<std::size_t>(m.index)] = pid;
      if (config_.check_orientation) {
        histogram.add(last.data->keypoint(i).angle, current.keypoint(static_cast<std::size_t>(m.index)).angle,
                      m.index);
      }
    }
    if (config_.check_orientation) {
      for (const int j : histogram.rejected()) taken[static_cast<std::size_t>(j)] = kNone;
    }
    for (std::size_t j = 0; j < taken.size(); ++j) {
      if (taken[j] != kNone) out.push_back({static_cast<int>(j), taken[j], Vec2f::Ones()});
    }
    return out;
  }

  Config config_;
  OrbExtractor extractor_;
  OrbExtractor init_extractor_;
  ScaleLevels levels_;
};

static_assert(FrontendPolicy<OrbMatching>);

FLOWSLAM_END_NAMESPACE
