// SPDX-License-Identifier: BSD-3-Clause
// flowslam/pipeline: the three policy roles of Slam<Frontend, Weighting, Backend> and what each must provide.
#pragma once

#include <atomic>
#include <concepts>
#include <cstdint>
#include <functional>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "flowslam/backend/problem.hpp"
#include "flowslam/features/keypoint.hpp"
#include "flowslam/features/vocabulary.hpp"
#include "flowslam/geometry/camera/camera_variant.hpp"
#include "flowslam/map/frame_data.hpp"
#include "flowslam/map/map.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// One 2-D association a frontend found: keypoint `keypoint` of the target frame sees map point `point`, with the
/// association's per-axis confidence in [0, 1] (1 for descriptor matches; the flow network's for learned ones).
struct PointAssociation {
  int keypoint = -1;
  MapPointId point = kNone;
  Vec2f confidence = Vec2f::Ones();
};

/// A keypoint pair between two keyframes for triangulation, with the association's confidence.
struct KeypointPair {
  int index1 = -1;
  int index2 = -1;
  Vec2f confidence = Vec2f::Ones();
};

/// A tracked frame as the frontend sees it: its features, its map-point matches and pose.
struct FrameView {
  std::int64_t id = -1;
  const FrameData* data = nullptr;
  const std::vector<MapPointId>* map_points = nullptr;
  const std::vector<bool>* outlier = nullptr;
  SE3d T_cam_world;
};

/// Frontend contract. A frontend turns images into keypoints (with ORB descriptors: bag of words, relocalization,
/// the local-map search and fusion stay descriptor-based in every variant) and finds the 2-D associations of the
/// tracking stages whose association the paper swaps: initialization (frame ↔ reference frame), frame-to-frame
/// tracking (last frame's map points into the current frame, given the motion-model pose), frame-to-keyframe
/// localization (the reference keyframe's points), and keyframe pairs for triangulation (`accept(i1, i2)` is the
/// pipeline's epipolar test, which every returned pair must pass). `extract` is called once per frame, in frame
/// order, with a unique increasing id: a learned frontend computes and caches its per-frame network features there
/// and looks them up by id later. `kLearnedAssociation` says whether its confidences come from a learned model.
/// `levels()` is the keypoint scale pyramid (octave → σ). A frontend never writes the map.
template <typename F>
concept FrontendPolicy = requires(F& f, const F& cf, const cv::Mat& gray, std::int64_t id, bool initializing,
                                  const FrameData& data, const FrameView& view, const KeyFrame& kf, const Map& map,
                                  const SE3d& T, const AnyCamera& camera, const Vocabulary& voc,
                                  std::vector<Vec2f>& prev_matched, std::vector<int>& matches12,
                                  const std::function<bool(int, int)>& accept) {
  { F::kLearnedAssociation } -> std::convertible_to<bool>;
  { f.extract(gray, id, initializing) } -> std::same_as<Features>;
  { cf.levels() } -> std::same_as<const ScaleLevels&>;
  { f.initialization_matches(data, id, data, id, prev_matched, matches12) } -> std::same_as<int>;
  { f.track_last_frame(view, data, id, T, camera, map) } -> std::same_as<std::vector<PointAssociation>>;
  { f.track_reference_keyframe(kf, data, id, map, voc) } -> std::same_as<std::vector<PointAssociation>>;
  { f.triangulation_matches(kf, kf, map, voc, accept) } -> std::same_as<std::vector<KeypointPair>>;
};

/// Weighting contract. Turns a match — the keypoint's octave and its association confidence — into the diagonal
/// information of its reprojection residual in every BA (motion-only, local, global) and the information its χ²
/// outlier test weighs the residual with (the same for ORB-SLAM3's g2o chi2), and decides whether a match
/// may create map points in local mapping. `kNeedsLearnedAssociation` marks a weighting whose input only means
/// something when the frontend's confidences are learned (the paper, end of §III).
template <typename W, typename F>
concept WeightingPolicy = requires(const W& w, int octave, const Vec2f& confidence, const ScaleLevels& levels) {
  { W::kNeedsLearnedAssociation } -> std::convertible_to<bool>;
  { w.information(octave, confidence, levels) } -> std::same_as<Vec2d>;
  { w.gate_information(octave, confidence, levels) } -> std::same_as<Vec2d>;
  { w.may_triangulate(confidence) } -> std::same_as<bool>;
};

/// Backend contract. Solves the plain-data problems of backend/problem.hpp — motion-only BA with ORB-SLAM3's
/// 4-round outlier schedule, and bundle adjustment over free and fixed poses with an abort flag — through any
/// camera model. It never sees the map or the frontend; the pipeline builds the problems and writes results back.
template <typename B>
concept BackendPolicy = requires(const B& b, const AnyCamera& camera, PoseProblem& pose, BundleProblem& bundle,
                                 const BundleConfig& config, const std::atomic<bool>* abort) {
  { b.optimize_pose(camera, pose) } -> std::same_as<int>;
  { b.bundle_adjust(camera, bundle, config, abort) } -> std::same_as<BundleResult>;
};

FLOWSLAM_END_NAMESPACE
