// SPDX-License-Identifier: BSD-3-Clause
// flowslam/pipeline: `Slam<Frontend, Weighting, Backend>` — ORB-SLAM3's monocular tracking (spec §5, §6) with local
// mapping (spec §7) and loop closing (spec §8), the association, the residual weighting and the optimizer swappable
// by policy.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "flowslam/core/error.hpp"
#include "flowslam/frontend/orb_matcher.hpp"
#include "flowslam/geometry/pnp.hpp"
#include "flowslam/io/trajectory.hpp"
#include "flowslam/pipeline/concepts.hpp"
#include "flowslam/pipeline/context.hpp"
#include "flowslam/pipeline/frame.hpp"
#include "flowslam/pipeline/initializer.hpp"
#include "flowslam/pipeline/local_mapping.hpp"
#include "flowslam/pipeline/loop_closing.hpp"
#include "flowslam/pipeline/map_search.hpp"
#include "flowslam/pipeline/optimization.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// What track() reports for one image.
struct TrackResult {
  TrackingState state = TrackingState::no_images_yet;
  std::optional<SE3d> T_world_cam;  ///< the camera pose in the active map's world, when tracked
  bool keyframe = false;            ///< a keyframe was made from this frame
  bool rejected = false;            ///< the image was refused (see message); the state is unchanged
  bool initialized = false;         ///< the initial map was created at this frame
  int keypoints = 0;
  int matches = 0;                  ///< map-point matches before the last pose optimization
  int inliers = 0;                  ///< inliers (with observations) after the last pose optimization
  double tracking_ms = 0.0;         ///< track()'s wall time, local mapping excluded (ORB-SLAM3 / the paper's Table III)
  double extract_ms = 0.0;          ///< of which feature extraction (the frontend's extract + FrameData)
  double mapping_ms = 0.0;          ///< local mapping run inside this call (sequential mode)
  double loop_closing_ms = 0.0;     ///< loop closing run inside this call (sequential mode; excluded from tracking_ms)
  std::string message;
};

/// ORB-SLAM3's monocular system with policy-selected association, weighting and optimizer.
///
/// Typical use: construct with a camera (any CameraModel through AnyCamera; resize it with AnyCamera::resized for
/// Camera.newWidth/newHeight and give the input size in `input_size`), a vocabulary and a SlamConfig; call track()
/// per image in time order; read the trajectory. Thread-safe to query between track() calls; in threaded mode the
/// accessors take the map lock.
template <FrontendPolicy Frontend, WeightingPolicy<Frontend> Weighting, BackendPolicy Backend>
class Slam {
  static_assert(!Weighting::kNeedsLearnedAssociation || Frontend::kLearnedAssociation,
                "learned confidence weighting needs a learned association: the confidence of a descriptor match means "
                "nothing (the paper, end of Sec. III) - use FlowAssociation<Net> as the frontend");

 public:
  using Context = SlamContext<Frontend, Weighting, Backend>;

  Slam(AnyCamera camera, std::shared_ptr<const Vocabulary> vocabulary, SlamConfig config = {},
       Frontend frontend = Frontend{}, Weighting weighting = Weighting{}, Backend backend = Backend{},
       std::optional<cv::Size> input_size = std::nullopt)
      : ctx_(std::move(camera), std::move(vocabulary), config, std::move(frontend), std::move(weighting),
             std::move(backend)),
        mapper_(ctx_),
        loop_closer_(ctx_, mapper_),
        input_size_(input_size.value_or(cv::Size(ctx_.camera.width(), ctx_.camera.height()))) {
    if (!ctx_.vocabulary || ctx_.vocabulary->empty()) throw Error("Slam: an empty vocabulary was given");
    if (config.loop_closing) {
      mapper_.set_keyframe_sink([this](KeyFrameId k) { loop_closer_.insert(k); });
      mapper_.set_culling_guard([this](KeyFrameId k) { return loop_closer_.protects(k); });
    }
    if (config.scheduling == Scheduling::threaded) {
      mapper_.start();
      if (config.loop_closing) loop_closer_.start();
    }
  }
  ~Slam() { shutdown(); }
  Slam(const Slam&) = delete;
  Slam& operator=(const Slam&) = delete;

  /// ORB-SLAM3 TrackMonocular: tracks one image (8-bit gray, or BGR / BGRA converted to gray) taken at `stamp`.
  /// Refuses, with a message and without changing state, an empty image, one of another size than the input size,
  /// one that is not 8-bit, and a stamp not after the previous one.
  TrackResult track(const cv::Mat& image, TimestampNs stamp) {
    const auto t0 = std::chrono::steady_clock::now();
    TrackResult result;
    if (auto why = reject_reason(image, stamp)) {
      result.rejected = true;
      result.message = *why;
      result.state = state_;
      return result;
    }
    last_stamp_ = stamp;
    cv::Mat gray = to_gray(image);
    if (gray.size() != cv::Size(ctx_.camera.width(), ctx_.camera.height())) {
      cv::resize(gray, gray, cv::Size(ctx_.camera.width(), ctx_.camera.height()));  // Camera.newWidth/newHeight
    }
    const std::int64_t id = next_frame_id_++;
    const bool initializing = state_ == TrackingState::no_images_yet || state_ == TrackingState::not_initialized;
    auto data = FrameData::make(ctx_.frontend.extract(gray, id, initializing), ctx_.camera);
    current_ = Frame(id, stamp, std::move(data));
    result.extract_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    result.keypoints = static_cast<int>(current_.size());

    std::unique_lock lock(ctx_.mutex);
    step(result);
    record_frame();
    result.state = state_;
    if (current_.has_pose && state_ == TrackingState::ok) result.T_world_cam = current_.T_cam_world.inverse();
    if (!mapper_.threaded()) {
      const auto tm = std::chrono::steady_clock::now();
      mapper_.process_pending();
      const auto tl = std::chrono::steady_clock::now();
      result.mapping_ms = std::chrono::duration<double, std::milli>(tl - tm).count();
      if (ctx_.config.loop_closing) {
        loop_closer_.process_pending();
        result.loop_closing_ms =
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - tl).count();
      }
    }
    result.tracking_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() -
                         result.mapping_ms - result.loop_closing_ms;
    return result;
  }

  /// Clears every map and the trajectory; the next image starts a new initialization.
  void reset() {
    mapper_.wait_idle();
    std::lock_guard lock(ctx_.mutex);
    mapper_.clear();
    loop_closer_.clear();
    ctx_.maps.clear();
    ctx_.maps.push_back(std::make_unique<Map>(0));
    records_.clear();
    state_ = TrackingState::no_images_yet;
    last_stamp_.reset();  // a replay of the same stamps is accepted after a reset
    first_frame_id_ = next_frame_id_;  // frame ids keep increasing (a frontend may cache by id); init_frame counts anew
    relocalizations_ = 0;
    last_relocalization_frame_ = -1000000;
    init_frame_.reset();
    ini_frame_.reset();
    velocity_.reset();
    last_ = Frame();
    current_ = Frame();
  }

  /// Finishes local mapping's and loop closing's queues (and a running global BA) and stops their threads (the
  /// destructor calls it).
  void shutdown() {
    mapper_.stop();
    loop_closer_.stop();
  }

  [[nodiscard]] TrackingState state() const { return state_; }
  /// Successful relocalizations so far.
  [[nodiscard]] int relocalizations() const { return relocalizations_; }
  /// Loops detected and corrected so far (every map of the atlas).
  [[nodiscard]] int loops_closed() const { return loop_closer_.loops_closed(); }
  /// The corrected loops, in order.
  [[nodiscard]] std::vector<LoopClosure> loop_closures() const {
    std::lock_guard lock(ctx_.mutex);
    return loop_closer_.closures();
  }
  /// Time loop closing spent in detection and correction.
  [[nodiscard]] double loop_closing_ms_total() const {
    std::lock_guard lock(ctx_.mutex);
    return loop_closer_.total_ms();
  }
  /// 0-based index (since construction or the last reset()) of the frame at which the first initial map was created.
  [[nodiscard]] std::optional<std::int64_t> init_frame() const { return init_frame_; }
  [[nodiscard]] int num_maps() const {
    std::lock_guard lock(ctx_.mutex);
    return static_cast<int>(ctx_.maps.size());
  }
  /// Calls fn(const Map&) on the active map under the map lock.
  template <class Fn>
  decltype(auto) with_map(Fn&& fn) const {
    std::lock_guard lock(ctx_.mutex);
    return fn(ctx_.map());
  }
  /// Calls fn(const std::vector<std::unique_ptr<Map>>&) on the atlas under the map lock.
  template <class Fn>
  decltype(auto) with_atlas(Fn&& fn) const {
    std::lock_guard lock(ctx_.mutex);
    return fn(ctx_.maps);
  }
  /// The current frame's keypoints and their map-point matches (kNone where none).
  [[nodiscard]] const std::vector<Keypoint>& current_keypoints() const { return current_.data->features.keypoints; }
  [[nodiscard]] const std::vector<MapPointId>& current_matches() const { return current_.map_points; }
  [[nodiscard]] const std::vector<TrackedFrame>& frame_records() const { return records_; }
  [[nodiscard]] double mapping_ms_total() const { return mapper_.total_ms(); }
  [[nodiscard]] int keyframes_processed() const { return mapper_.processed(); }
  [[nodiscard]] const Context& context() const { return ctx_; }

  /// The index of the map with the most keyframes (ORB-SLAM3 SaveTrajectoryEuRoC writes only that one).
  [[nodiscard]] int largest_map() const {
    std::lock_guard lock(ctx_.mutex);
    return largest_map_unlocked();
  }

  /// Every tracked frame of map `map` (default: the largest), T_world_cam, in stamp order.
  [[nodiscard]] Trajectory trajectory(std::optional<int> map = std::nullopt) const {
    std::lock_guard lock(ctx_.mutex);
    const int m = map.value_or(largest_map_unlocked());
    Trajectory t;
    for (const TrackedFrame& r : records_) {
      if (!r.has_pose || r.map != m) continue;
      const SE3d T_cam_world = r.T_cam_ref * ctx_.maps[static_cast<std::size_t>(m)]->pose_of(r.reference_kf);
      t.stamps_ns.push_back(r.stamp);
      t.poses.push_back(T_cam_world.inverse());
    }
    return t;
  }
  /// The good keyframes of map `map` (default: the largest), T_world_cam, by id.
  [[nodiscard]] Trajectory keyframe_trajectory(std::optional<int> map = std::nullopt) const {
    std::lock_guard lock(ctx_.mutex);
    const Map& mp = *ctx_.maps[static_cast<std::size_t>(map.value_or(largest_map_unlocked()))];
    Trajectory t;
    for (const KeyFrameId k : mp.good_keyframes()) {
      t.stamps_ns.push_back(mp.keyframe(k).stamp);
      t.poses.push_back(mp.keyframe(k).T_cam_world.inverse());
    }
    return t;
  }

 private:
  // ---- input checks --------------------------------------------------------------------------------------------
  std::optional<std::string> reject_reason(const cv::Mat& image, TimestampNs stamp) const {
    if (image.empty()) return "empty image (missing or unreadable file?)";
    if (image.depth() != CV_8U) return "image is not 8-bit (depth " + std::to_string(image.depth()) + ")";
    if (image.channels() != 1 && image.channels() != 3 && image.channels() != 4) {
      return "image has " + std::to_string(image.channels()) + " channels (1, 3 or 4 expected)";
    }
    if (image.size() != input_size_) {
      return "image is " + std::to_string(image.cols) + "x" + std::to_string(image.rows) + ", expected " +
             std::to_string(input_size_.width) + "x" + std::to_string(input_size_.height);
    }
    if (last_stamp_ && stamp <= *last_stamp_) {
      return "timestamp " + std::to_string(stamp) + " ns is not after the previous frame's " +
             std::to_string(*last_stamp_) + " ns (duplicated frame?)";
    }
    return std::nullopt;
  }
  static cv::Mat to_gray(const cv::Mat& image) {
    if (image.channels() == 1) return image;
    cv::Mat gray;
    cv::cvtColor(image, gray, image.channels() == 3 ? cv::COLOR_BGR2GRAY : cv::COLOR_BGRA2GRAY);
    return gray;
  }

  int largest_map_unlocked() const {
    int best = static_cast<int>(ctx_.maps.size()) - 1;
    std::size_t most = 0;
    for (std::size_t m = 0; m < ctx_.maps.size(); ++m) {
      if (ctx_.maps[m]->num_keyframes() > most) {
        most = ctx_.maps[m]->num_keyframes();
        best = static_cast<int>(m);
      }
    }
    return best;
  }

  // ---- the state machine (spec §6.1) ---------------------------------------------------------------------------
  void step(TrackResult& result) {
    if (state_ == TrackingState::no_images_yet) state_ = TrackingState::not_initialized;
    if (state_ == TrackingState::not_initialized) {
      monocular_initialization(result);
      last_ = current_;
      return;
    }
    Map& map = ctx_.map();
    bool ok = false;
    if (state_ == TrackingState::ok) {
      replace_in_last_frame(map);
      const bool recently_relocalized = current_.id < last_relocalization_frame_ + 2;
      if (!velocity_ || recently_relocalized) {
        ok = track_reference_keyframe(map, result);
      } else {
        ok = track_with_motion_model(map, result);
        if (!ok) ok = track_reference_keyframe(map, result);
      }
      if (ok) ok = track_local_map(map, result);
      if (!ok) {
        if (map.num_keyframes() > static_cast<std::size_t>(ctx_.config.new_map_min_keyframes)) {
          state_ = TrackingState::recently_lost;
          lost_stamp_ = current_.stamp;
        } else {
          state_ = TrackingState::lost;
        }
      }
    } else if (state_ == TrackingState::recently_lost) {
      ok = relocalize(map, result);
      if (ok) ok = track_local_map(map, result);  // with the recently-lost radius 15 and > 10 inliers
      if (ok) {
        state_ = TrackingState::ok;
        ++relocalizations_;
      } else {
        const double lost_s = static_cast<double>(current_.stamp - lost_stamp_) * 1e-9;
        if (lost_s > ctx_.config.recently_lost_timeout_s) state_ = TrackingState::lost;
      }
    }
    if (state_ == TrackingState::lost) {
      start_new_map_or_reset();
      last_ = current_;
      return;
    }
    if (ok) {
      current_.has_pose = true;
      if (last_.has_pose) velocity_ = current_.T_cam_world * last_.T_cam_world.inverse();
      else velocity_.reset();
      if (need_new_keyframe(map, result.inliers)) {
        create_new_keyframe(map);
        result.keyframe = true;
      }
      for (std::size_t i = 0; i < current_.size(); ++i) {
        if (current_.outlier[i]) {
          current_.map_points[i] = kNone;
          current_.outlier[i] = false;
        }
      }
    } else {
      current_.has_pose = false;
      velocity_.reset();
    }
    if (current_.reference_kf == kNone) current_.reference_kf = reference_kf_;
    last_ = current_;
  }

  // LOST: fewer than 10 keyframes → reset the active map; otherwise keep it and start a new one (ORB-SLAM3 Atlas).
  void start_new_map_or_reset() {
    if (mapper_.threaded()) {
      ctx_.mutex.unlock();
      mapper_.wait_idle();
      ctx_.mutex.lock();
    }
    mapper_.clear();
    loop_closer_.clear();
    const bool keep = ctx_.map().num_keyframes() >= static_cast<std::size_t>(ctx_.config.new_map_min_keyframes);
    if (keep) {
      ctx_.maps.push_back(std::make_unique<Map>(static_cast<int>(ctx_.maps.size())));
    } else {
      const int index = ctx_.map_index();
      for (TrackedFrame& r : records_) {
        if (r.map == index) r.has_pose = false;
      }
      ctx_.maps.back() = std::make_unique<Map>(index);
    }
    state_ = TrackingState::not_initialized;
    ini_frame_.reset();
    velocity_.reset();
    reference_kf_ = kNone;
    current_.has_pose = false;
    current_.reference_kf = kNone;
  }

  // ---- initialization (spec §5) --------------------------------------------------------------------------------
  void monocular_initialization(TrackResult& result) {
    const auto n_kp = static_cast<int>(current_.size());
    if (!ini_frame_) {
      if (n_kp > ctx_.config.init_min_keypoints) {
        ini_frame_ = current_;
        prev_matched_.resize(current_.size());
        for (std::size_t i = 0; i < current_.size(); ++i) prev_matched_[i] = current_.data->keypoint(i).pt;
      }
      return;
    }
    if (n_kp <= ctx_.config.init_min_keypoints) {
      ini_frame_.reset();
      return;
    }
    std::vector<int> matches12;
    const int n_matches = ctx_.frontend.initialization_matches(*ini_frame_->data, ini_frame_->id, *current_.data,
                                                               current_.id, prev_matched_, matches12);
    result.matches = n_matches;
    if (n_matches < ctx_.config.init_min_matches) {
      ini_frame_.reset();
      return;
    }
    std::vector<Vec2d> pts1, pts2;
    std::vector<std::pair<int, int>> pair_of;
    for (std::size_t i = 0; i < matches12.size(); ++i) {
      if (matches12[i] < 0) continue;
      const Vec2d& a = ini_frame_->data->undistorted[i];
      const Vec2d& b = current_.data->undistorted[static_cast<std::size_t>(matches12[i])];
      if (!a.allFinite() || !b.allFinite()) continue;
      pts1.push_back(a);
      pts2.push_back(b);
      pair_of.emplace_back(static_cast<int>(i), matches12[i]);
    }
    const auto init = initialize_two_view(pts1, pts2, ctx_.camera.K(), ctx_.config.initializer);
    if (!init) return;
    if (create_initial_map(*init, pair_of)) {
      result.initialized = true;
      result.inliers = static_cast<int>(ctx_.map().num_points());
    }
  }

  bool create_initial_map(const InitializationResult& init, const std::vector<std::pair<int, int>>& pair_of) {
    Map& map = ctx_.map();
    const ScaleLevels& levels = ctx_.levels();
    KeyFrame kf_ini;
    kf_ini.frame_id = ini_frame_->id;
    kf_ini.stamp = ini_frame_->stamp;
    kf_ini.data = ini_frame_->data;
    kf_ini.data->compute_bow(*ctx_.vocabulary);
    const KeyFrameId ini_id = map.add_keyframe(std::move(kf_ini)).id;
    KeyFrame kf_cur;
    kf_cur.frame_id = current_.id;
    kf_cur.stamp = current_.stamp;
    kf_cur.data = current_.data;
    kf_cur.data->compute_bow(*ctx_.vocabulary);
    kf_cur.T_cam_world = init.reconstruction.T_cam2_cam1;
    const KeyFrameId cur_id = map.add_keyframe(std::move(kf_cur)).id;
    for (std::size_t k = 0; k < pair_of.size(); ++k) {
      if (!init.reconstruction.triangulated[k]) continue;
      const MapPointId pid = map.create_point(init.reconstruction.points_cam1[k], cur_id).id;
      map.add_observation(pid, ini_id, pair_of[k].first);
      map.add_observation(pid, cur_id, pair_of[k].second);
      map.compute_descriptor(pid);
      map.update_normal_and_depth(pid, levels);
    }
    map.update_connections(ini_id);
    map.update_connections(cur_id);

    BundleBinding binding = global_bundle_problem(map, levels, ctx_.weighting);
    BundleConfig config;
    config.iterations = ctx_.config.init_ba_iterations;
    config.huber_delta = std::sqrt(5.99);
    const BundleResult ba = ctx_.backend.bundle_adjust(ctx_.camera, binding.problem, config, nullptr);
    apply_bundle(map, binding, ba, false);

    const double median = map.median_depth(ini_id);
    if (!(median > 0.0) || map.tracked_points(cur_id, 1) < ctx_.config.init_min_points) {
      ctx_.maps.back() = std::make_unique<Map>(ctx_.map_index());
      ini_frame_.reset();
      return false;
    }
    const double inv_median = 1.0 / median;
    KeyFrame& cur = map.keyframe(cur_id);
    cur.T_cam_world = SE3d(cur.T_cam_world.so3(), cur.T_cam_world.translation() * inv_median);
    for (const MapPoint& p : map.points()) {
      if (!p.bad) map.point(p.id).p_world *= inv_median;
    }
    for (const MapPoint& p : map.points()) {
      if (!p.bad) map.update_normal_and_depth(p.id, levels);
    }
    mapper_.insert(ini_id);
    mapper_.insert(cur_id);

    current_.T_cam_world = cur.T_cam_world;
    current_.map_points = cur.map_points;
    std::fill(current_.outlier.begin(), current_.outlier.end(), false);
    current_.has_pose = true;
    current_.reference_kf = cur_id;
    ini_frame_->T_cam_world = SE3d();
    reference_kf_ = cur_id;
    last_keyframe_frame_ = current_.id;
    velocity_.reset();
    state_ = TrackingState::ok;
    if (!init_frame_) init_frame_ = current_.id - first_frame_id_;
    // The initialization's reference frame is tracked too (it is the first keyframe).
    TrackedFrame r;
    r.frame_id = ini_frame_->id;
    r.stamp = ini_frame_->stamp;
    r.map = ctx_.map_index();
    r.reference_kf = ini_id;
    r.state = TrackingState::ok;
    r.has_pose = true;
    for (TrackedFrame& old : records_) {
      if (old.frame_id == r.frame_id) old = r;
    }
    return true;
  }

  // ---- tracking (spec §6.2–§6.4) -------------------------------------------------------------------------------
  void replace_in_last_frame(const Map& map) {
    for (MapPointId& pid : last_.map_points) {
      if (pid >= 0 && map.point(pid).bad) pid = map.resolve(pid);
    }
  }

  // Pose optimization, then drop outliers (the matches, not the points); returns inliers with observations. Tracking
  // marks the dropped points seen in this frame (not searched again in the local map); relocalization does not
  // (ORB-SLAM3 Relocalization only clears the match).
  int optimize_and_discard(Map& map, bool mark_outliers_seen = true) {
    optimize_frame_pose(current_, map, ctx_.camera, ctx_.levels(), ctx_.weighting, ctx_.backend);
    int inliers = 0;
    for (std::size_t i = 0; i < current_.size(); ++i) {
      const MapPointId pid = current_.map_points[i];
      if (pid < 0) continue;
      if (current_.outlier[i]) {
        current_.map_points[i] = kNone;
        current_.outlier[i] = false;
        if (mark_outliers_seen && map.valid(pid)) map.point(pid).last_frame_seen = current_.id;
      } else if (map.valid(pid) && map.point(pid).num_observations() > 0) {
        ++inliers;
      }
    }
    return inliers;
  }

  bool track_reference_keyframe(Map& map, TrackResult& result) {
    current_.data->compute_bow(*ctx_.vocabulary);
    const KeyFrame& ref = map.keyframe(reference_kf_);
    const auto associations = ctx_.frontend.track_reference_keyframe(ref, *current_.data, current_.id, map,
                                                                    *ctx_.vocabulary);
    result.matches = static_cast<int>(associations.size());
    if (result.matches < ctx_.config.thresholds.reference_min_matches) return false;
    current_.set_associations(associations);
    current_.T_cam_world = last_.T_cam_world;
    result.inliers = optimize_and_discard(map);
    return result.inliers >= ctx_.config.thresholds.frame_min_inliers;
  }

  bool track_with_motion_model(Map& map, TrackResult& result) {
    // UpdateLastFrame: the last frame's pose through its reference keyframe, so keyframe corrections carry through.
    if (last_.reference_kf >= 0 && !map.keyframe(last_.reference_kf).bad) {
      last_.T_cam_world = last_T_cam_ref_ * map.keyframe(last_.reference_kf).T_cam_world;
    }
    current_.T_cam_world = *velocity_ * last_.T_cam_world;
    const auto associations = ctx_.frontend.track_last_frame(last_.view(), *current_.data, current_.id,
                                                            current_.T_cam_world, ctx_.camera, map);
    result.matches = static_cast<int>(associations.size());
    if (result.matches < ctx_.config.thresholds.motion_min_matches) return false;
    current_.set_associations(associations);
    result.inliers = optimize_and_discard(map);
    return result.inliers >= ctx_.config.thresholds.frame_min_inliers;
  }

  bool track_local_map(Map& map, TrackResult& result) {
    for (MapPointId& pid : current_.map_points) {
      if (pid >= 0 && !map.valid(pid)) pid = kNone;  // erased by local mapping since they were matched
    }
    update_local_keyframes(map);
    update_local_points(map);
    search_local_points(map);
    optimize_frame_pose(current_, map, ctx_.camera, ctx_.levels(), ctx_.weighting, ctx_.backend);
    int inliers = 0;
    for (std::size_t i = 0; i < current_.size(); ++i) {
      const MapPointId pid = current_.map_points[i];
      if (pid < 0 || !map.valid(pid) || current_.outlier[i]) continue;
      ++map.point(pid).found;
      if (map.point(pid).num_observations() > 0) ++inliers;
    }
    result.inliers = inliers;
    const auto& th = ctx_.config.thresholds;
    if (current_.id < last_relocalization_frame_ + static_cast<std::int64_t>(ctx_.config.fps) &&
        inliers < th.local_map_min_inliers_after_relocalization) {
      return false;
    }
    if (state_ == TrackingState::recently_lost) return inliers > th.recently_lost_min_inliers;
    return inliers >= th.local_map_min_inliers;
  }

  // Relocalization (spec §6.5): keyframe-database candidates → SearchByBoW (0.75, ≥ 15) → EPnP RANSAC (seeded) →
  // motion-only BA, with the guided searches th 10 / ORB 100 then th 3 / ORB 64; accepted at ≥ 50 inliers. The
  // candidates are tried one after the other with a full RANSAC each (ORB-SLAM3 interleaves 5 iterations per candidate).
  bool relocalize(Map& map, TrackResult& result) {
    current_.data->compute_bow(*ctx_.vocabulary);
    const auto candidates = map.database().relocalization_candidates(
        current_.data->bow, *ctx_.vocabulary, [&](KeyFrameId k) -> const KeyFrame& { return map.keyframe(k); });
    const int min_inliers = ctx_.config.relocalization_min_inliers;
    for (const KeyFrameId k : candidates) {
      const KeyFrame& kf = map.keyframe(k);
      const auto pairs = search_by_bow(kf.data->feature_vector, kf.data->features, map.valid_mask(kf), current_.data->feature_vector,
                                       current_.data->features, {}, ctx_.config.relocalization_ratio, true);
      if (static_cast<int>(pairs.size()) < ctx_.config.relocalization_min_matches) continue;
      std::vector<Vec3d> points;
      std::vector<Vec2d> pixels;
      for (const auto& [i1, i2] : pairs) {
        points.push_back(map.point(kf.map_points[static_cast<std::size_t>(i1)]).p_world);
        pixels.push_back(current_.data->pixels[static_cast<std::size_t>(i2)]);
      }
      PnpRansacConfig pnp_config;  // ORB-SLAM3: p 0.99, 300 iterations, minInliers max(10, 0.5 N)
      pnp_config.min_inliers = std::max(10, static_cast<int>(0.5 * static_cast<double>(pairs.size())));
      const auto pnp = std::visit([&](const auto& cam) { return solve_pnp_ransac(points, pixels, cam, pnp_config); },
                                  ctx_.camera.variant());
      if (!pnp) continue;
      current_.clear_matches();
      for (const int j : pnp->inliers) {
        const auto& [i1, i2] = pairs[static_cast<std::size_t>(j)];
        current_.map_points[static_cast<std::size_t>(i2)] = kf.map_points[static_cast<std::size_t>(i1)];
      }
      current_.T_cam_world = pnp->T_cam_world;
      int good = optimize_and_discard(map, false);
      if (good < 10) continue;
      if (good < min_inliers) {
        const int extra = search_keyframe_by_projection(map, kf, *current_.data, current_.map_points,
                                                        current_.T_cam_world, ctx_.camera, ctx_.levels(), 10.0, 100);
        if (good + extra >= min_inliers) {
          good = optimize_and_discard(map, false);
          if (good > 30 && good < min_inliers) {
            const int more = search_keyframe_by_projection(map, kf, *current_.data, current_.map_points,
                                                           current_.T_cam_world, ctx_.camera, ctx_.levels(), 3.0, 64);
            if (good + more >= min_inliers) good = optimize_and_discard(map, false);
          }
        }
      }
      if (good >= min_inliers) {
        last_relocalization_frame_ = current_.id;
        reference_kf_ = k;
        current_.reference_kf = k;
        result.inliers = good;
        return true;
      }
    }
    current_.clear_matches();
    return false;
  }

  // UpdateLocalKeyFrames: voters, then 10 best covisibles / a child / the parent per keyframe up to 80 (spec §6.4).
  void update_local_keyframes(Map& map) {
    votes_.assign(map.keyframes().size(), 0);
    local_keyframes_.clear();
    for (std::size_t i = 0; i < current_.size(); ++i) {
      const MapPointId pid = current_.map_points[i];
      if (pid < 0) continue;
      for (const auto& [kid, idx] : map.point(pid).observations) {
        if (votes_[static_cast<std::size_t>(kid)]++ == 0 && !map.keyframe(kid).bad) local_keyframes_.push_back(kid);
      }
    }
    std::sort(local_keyframes_.begin(), local_keyframes_.end());
    int max_votes = 0;
    KeyFrameId best = kNone;
    for (const KeyFrameId kid : local_keyframes_) {
      map.keyframe(kid).track_reference_for_frame = current_.id;
      if (votes_[static_cast<std::size_t>(kid)] > max_votes) {
        max_votes = votes_[static_cast<std::size_t>(kid)];
        best = kid;
      }
    }
    const auto take = [&](KeyFrameId k) {
      KeyFrame& kf = map.keyframe(k);
      if (kf.bad || kf.track_reference_for_frame == current_.id) return false;
      kf.track_reference_for_frame = current_.id;
      local_keyframes_.push_back(k);
      return true;
    };
    const std::size_t n_voters = local_keyframes_.size();
    const auto max_local = static_cast<std::size_t>(ctx_.config.max_local_keyframes);
    for (std::size_t k = 0; k < n_voters && local_keyframes_.size() <= max_local; ++k) {
      const KeyFrame& kf = map.keyframe(local_keyframes_[k]);
      for (const KeyFrameId n : kf.best_covisibles(10)) {
        if (take(n)) break;
      }
      for (const KeyFrameId c : kf.children) {
        if (take(c)) break;
      }
      if (kf.parent >= 0 && take(kf.parent)) break;  // ORB-SLAM3 quirk (spec §11.4): the parent's break ends the loop
    }
    if (best != kNone) {
      reference_kf_ = best;
      current_.reference_kf = best;
    }
  }

  void update_local_points(Map& map) {
    local_points_.clear();
    for (const KeyFrameId k : local_keyframes_) {
      for (const MapPointId pid : map.keyframe(k).map_points) {
        if (!map.valid(pid)) continue;
        MapPoint& p = map.point(pid);
        if (p.local_for_frame == current_.id) continue;
        p.local_for_frame = current_.id;
        local_points_.push_back(pid);
      }
    }
  }

  // SearchLocalPoints: visible++ for matched and in-frustum points, then the projection search (th 1 / 5 / 15).
  void search_local_points(Map& map) {
    for (std::size_t i = 0; i < current_.size(); ++i) {
      const MapPointId pid = current_.map_points[i];
      if (pid < 0) continue;
      ++map.point(pid).visible;
      map.point(pid).last_frame_seen = current_.id;
    }
    in_view_.clear();
    const Vec3d center = current_.T_cam_world.inverse().translation();
    for (const MapPointId pid : local_points_) {
      MapPoint& p = map.point(pid);
      if (p.last_frame_seen == current_.id) continue;
      const auto v = in_frustum(p, current_.T_cam_world, center, ctx_.camera, *current_.data, ctx_.levels(), 0.5);
      if (!v) continue;
      ++p.visible;
      in_view_.push_back(*v);
    }
    if (in_view_.empty()) return;
    double th = ctx_.config.local_search_radius;
    if (current_.id < last_relocalization_frame_ + 2) th = ctx_.config.local_search_radius_after_relocalization;
    if (state_ == TrackingState::recently_lost) th = ctx_.config.local_search_radius_recently_lost;
    search_by_projection(map, in_view_, *current_.data, current_.map_points, ctx_.levels(), th,
                         ctx_.config.local_search_ratio);
  }

  // ---- keyframes (spec §6.7) -----------------------------------------------------------------------------------
  bool need_new_keyframe(const Map& map, int inliers) {
    if (mapper_.stop_requested()) return false;  // local mapping stopped by loop closing (ORB-SLAM3 isStopped)
    const auto n_kfs = static_cast<std::int64_t>(map.num_keyframes());
    const auto max_frames = static_cast<std::int64_t>(ctx_.config.fps);
    if (current_.id < last_relocalization_frame_ + max_frames && n_kfs > max_frames) return false;
    const int min_obs = n_kfs <= 2 ? 2 : 3;
    const int n_ref = map.tracked_points(reference_kf_, min_obs);
    const bool idle = mapper_.idle();
    const bool c1a = current_.id >= last_keyframe_frame_ + max_frames;
    const bool c1b = current_.id >= last_keyframe_frame_ + ctx_.config.min_frames_between_keyframes && idle;
    const bool c2 = inliers < ctx_.config.keyframe_ref_ratio * n_ref && inliers > ctx_.config.keyframe_min_inliers;
    if ((c1a || c1b) && c2) {
      if (idle) return true;
      mapper_.interrupt_ba();
    }
    return false;
  }

  void create_new_keyframe(Map& map) {
    KeyFrame kf;
    kf.frame_id = current_.id;
    kf.stamp = current_.stamp;
    kf.T_cam_world = current_.T_cam_world;
    kf.data = current_.data;
    kf.data->compute_bow(*ctx_.vocabulary);
    kf.map_points = current_.map_points;  // outliers included: local BA judges them (spec §6.1)
    kf.confidence = current_.confidence;
    const KeyFrameId kid = map.add_keyframe(std::move(kf)).id;
    reference_kf_ = kid;
    current_.reference_kf = kid;
    last_keyframe_frame_ = current_.id;
    mapper_.insert(kid);
  }

  // ---- trajectory bookkeeping ----------------------------------------------------------------------------------
  void record_frame() {
    TrackedFrame r;
    r.frame_id = current_.id;
    r.stamp = current_.stamp;
    r.map = ctx_.map_index();
    r.state = state_;
    r.has_pose = current_.has_pose && state_ == TrackingState::ok;
    if (r.has_pose) {
      r.reference_kf = current_.reference_kf;
      r.T_cam_ref = current_.T_cam_world * ctx_.map().keyframe(r.reference_kf).T_cam_world.inverse();
      last_T_cam_ref_ = r.T_cam_ref;
    }
    records_.push_back(r);
  }

  Context ctx_;
  LocalMapper<Frontend, Weighting, Backend> mapper_;
  LoopCloser<Frontend, Weighting, Backend> loop_closer_;
  cv::Size input_size_;
  TrackingState state_ = TrackingState::no_images_yet;
  std::int64_t next_frame_id_ = 0;
  std::int64_t first_frame_id_ = 0;  // id of the first frame since construction or the last reset()
  std::optional<TimestampNs> last_stamp_;
  Frame current_, last_;
  std::optional<Frame> ini_frame_;
  std::vector<Vec2f> prev_matched_;
  std::optional<SE3d> velocity_;
  SE3d last_T_cam_ref_;
  KeyFrameId reference_kf_ = kNone;
  std::int64_t last_keyframe_frame_ = 0;
  std::int64_t last_relocalization_frame_ = -1000000;
  TimestampNs lost_stamp_ = 0;
  std::optional<std::int64_t> init_frame_;
  int relocalizations_ = 0;
  std::vector<KeyFrameId> local_keyframes_;
  std::vector<MapPointId> local_points_;
  std::vector<int> votes_;            // per keyframe, scratch of update_local_keyframes
  std::vector<PointInView> in_view_;  // scratch of search_local_points
  std::vector<TrackedFrame> records_;
};

FLOWSLAM_END_NAMESPACE
