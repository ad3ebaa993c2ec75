// SPDX-License-Identifier: BSD-3-Clause
// flowslam/pipeline: ORB-SLAM3's local mapping (spec §7): new keyframes, point culling, triangulation, fusion,
// local BA, keyframe culling — run inline (sequential) or in its own thread; hands its keyframes to loop closing and
// pauses for it (ORB-SLAM3 RequestStop / isStopped / Release).
#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <list>
#include <mutex>
#include <optional>
#include <set>
#include <thread>
#include <vector>

#include "flowslam/frontend/orb_matcher.hpp"
#include "flowslam/geometry/triangulation.hpp"
#include "flowslam/pipeline/context.hpp"
#include "flowslam/pipeline/map_search.hpp"
#include "flowslam/pipeline/optimization.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

template <class Frontend, class Weighting, class Backend>
class LocalMapper {
 public:
  using Context = SlamContext<Frontend, Weighting, Backend>;

  explicit LocalMapper(Context& ctx) : ctx_(ctx) {}
  ~LocalMapper() { stop(); }
  LocalMapper(const LocalMapper&) = delete;
  LocalMapper& operator=(const LocalMapper&) = delete;

  /// Threaded mode: starts the mapping thread.
  void start() {
    if (thread_.joinable()) return;
    stop_ = false;
    threaded_ = true;
    thread_ = std::thread([this] { loop(); });
  }
  /// Finishes the queued keyframes and joins the thread.
  void stop() {
    {
      std::lock_guard lock(queue_mutex_);
      stop_ = true;
    }
    queue_cv_.notify_all();
    if (thread_.joinable()) thread_.join();
    {
      std::lock_guard lock(queue_mutex_);  // wait_until_stopped reads it under the lock: no lost wake-up
      threaded_ = false;
    }
    done_cv_.notify_all();
  }
  [[nodiscard]] bool threaded() const { return threaded_.load(); }

  /// Where each processed keyframe goes next (ORB-SLAM3 mpLoopCloser->InsertKeyFrame, spec §7 step 7). With a sink
  /// the keyframe database is the sink's to fill (ORB-SLAM3 adds keyframes to it in the loop-closing thread);
  /// without one local mapping adds them. Set before start().
  void set_keyframe_sink(std::function<void(KeyFrameId)> sink) { sink_ = std::move(sink); }
  /// Keyframes that keyframe culling must leave alone (ORB-SLAM3 SetNotErase: loop candidates); called under
  /// ctx.mutex. Set before start().
  void set_culling_guard(std::function<bool(KeyFrameId)> keep) { keep_ = std::move(keep); }

  /// ORB-SLAM3 RequestStop: the mapping thread parks before its next keyframe (a running local BA is aborted);
  /// tracking makes no keyframe meanwhile. Sequential mode: nothing runs between calls, so it is only a flag.
  void request_stop() {
    {
      std::lock_guard lock(queue_mutex_);
      stop_requested_ = true;
      abort_ba_ = true;
    }
    queue_cv_.notify_all();
  }
  /// ORB-SLAM3 isStopped, waited for: returns once the thread is parked (or not running). Call without ctx.mutex.
  void wait_until_stopped() {
    std::unique_lock lock(queue_mutex_);
    done_cv_.wait(lock, [this] { return parked_ || !threaded_.load(); });
  }
  /// ORB-SLAM3 Release: the thread resumes with its queue.
  void release() {
    {
      std::lock_guard lock(queue_mutex_);
      stop_requested_ = false;
    }
    queue_cv_.notify_all();
  }
  [[nodiscard]] bool stop_requested() const {
    std::lock_guard lock(queue_mutex_);
    return stop_requested_;
  }
  /// ORB-SLAM3 EmptyQueue (loop correction, local mapping stopped): the queued keyframes get ProcessNewKeyFrame only
  /// (observations, connections), so that the correction moves them too; they then go to the sink. The caller holds
  /// ctx.mutex.
  void empty_queue() {
    while (const auto next = pop_queued(false)) {
      const KeyFrameId kid = *next;
      Map& map = ctx_.map();
      if (kid >= static_cast<KeyFrameId>(map.keyframes().size()) || map.keyframe(kid).bad) continue;
      process_new_keyframe(map, kid);
      if (sink_) sink_(kid);
    }
    {
      std::lock_guard lock(queue_mutex_);
      if (queue_.empty() && !busy_) idle_ = true;
    }
    done_cv_.notify_all();
  }

  /// Queues a keyframe (threaded) — the caller holds ctx.mutex in sequential mode and calls process_pending().
  void insert(KeyFrameId kid) {
    {
      std::lock_guard lock(queue_mutex_);
      queue_.push_back(kid);
      abort_ba_ = true;
      idle_ = false;
    }
    queue_cv_.notify_all();
  }
  /// ORB-SLAM3 AcceptKeyFrames: idle between loop iterations (c1b of the keyframe decision).
  [[nodiscard]] bool idle() const { return idle_.load(); }
  /// ORB-SLAM3 InterruptBA.
  void interrupt_ba() { abort_ba_ = true; }
  /// Waits until the queue is empty and the current keyframe is done (threaded); used before a reset.
  void wait_idle() {
    if (!threaded()) return;
    std::unique_lock lock(queue_mutex_);
    done_cv_.wait(lock, [this] { return queue_.empty() && !busy_; });
  }
  /// Forgets the recent-points list (the map it refers to is being replaced). Caller holds ctx.mutex.
  void clear() { recent_points_.clear(); }

  /// Sequential mode: processes every queued keyframe now. The caller holds ctx.mutex.
  void process_pending() {
    while (const auto kid = pop_queued(true)) process(*kid, nullptr);
    idle_ = true;
  }

  [[nodiscard]] double total_ms() const { return total_ms_.load(); }
  [[nodiscard]] int processed() const { return processed_.load(); }

 private:
  // The next queued keyframe, if any; `reset_abort` clears a local-BA abort request raised by its insertion.
  std::optional<KeyFrameId> pop_queued(bool reset_abort) {
    std::lock_guard lock(queue_mutex_);
    if (queue_.empty()) return std::nullopt;
    const KeyFrameId kid = queue_.front();
    queue_.pop_front();
    if (reset_abort) abort_ba_ = false;
    return kid;
  }
  bool new_keyframes() const {
    std::lock_guard lock(queue_mutex_);
    return !queue_.empty();
  }

  void loop() {
    while (true) {
      KeyFrameId kid;
      {
        std::unique_lock lock(queue_mutex_);
        queue_cv_.wait(lock, [this] { return stop_ || !queue_.empty() || stop_requested_; });
        if (stop_requested_) {
          // Parked until released (ORB-SLAM3 Stop / isStopped): loop closing corrects the map meanwhile.
          parked_ = true;
          done_cv_.notify_all();
          queue_cv_.wait(lock, [this] { return !stop_requested_; });
          parked_ = false;
          continue;
        }
        if (queue_.empty()) {
          if (stop_) break;
          continue;
        }
        kid = queue_.front();
        queue_.pop_front();
        busy_ = true;
        idle_ = false;
        abort_ba_ = false;
      }
      {
        std::unique_lock map_lock(ctx_.mutex);
        process(kid, &map_lock);
      }
      {
        std::lock_guard lock(queue_mutex_);
        busy_ = false;
        if (queue_.empty()) idle_ = true;
      }
      done_cv_.notify_all();
    }
  }

  // One keyframe through ORB-SLAM3's local mapping steps. `map_lock`, in threaded mode, is released during the BA solve.
  void process(KeyFrameId kid, std::unique_lock<std::mutex>* map_lock) {
    const auto t0 = std::chrono::steady_clock::now();
    Map& map = ctx_.map();
    if (kid >= static_cast<KeyFrameId>(map.keyframes().size()) || map.keyframe(kid).bad) return;
    process_new_keyframe(map, kid);
    cull_map_points(map, kid);
    create_new_map_points(map, kid);
    if (!new_keyframes()) {
      search_in_neighbors(map, kid);
      if (map.num_keyframes() > 2 && !stop_requested()) local_bundle_adjustment(map, kid, map_lock);
      if (ctx_.config.keyframe_culling) cull_keyframes(map, kid);
    }
    // Atomics: the tracking thread reads them while the mapping thread runs (progress bars, summaries).
    total_ms_.store(total_ms_.load() +
                    std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    ++processed_;
    if (sink_) sink_(kid);
  }

  // ProcessNewKeyFrame: observations of the tracked points, their normals/descriptors, the connections.
  void process_new_keyframe(Map& map, KeyFrameId kid) {
    KeyFrame& kf = map.keyframe(kid);
    kf.data->compute_bow(*ctx_.vocabulary);
    for (std::size_t i = 0; i < kf.size(); ++i) {
      const MapPointId pid = kf.map_points[i];
      if (pid < 0) continue;
      if (!map.valid(pid)) {
        kf.map_points[i] = kNone;
        continue;
      }
      if (!map.point(pid).observed_by(kid)) {
        map.add_observation(pid, kid, static_cast<int>(i));
        map.update_normal_and_depth(pid, ctx_.levels());
        map.compute_descriptor(pid);
      } else if (map.point(pid).index_in(kid) != static_cast<int>(i)) {
        kf.map_points[i] = kNone;  // the point is already seen at another keypoint of this keyframe
      } else {
        recent_points_.push_back(pid);  // created with this keyframe (initial map)
      }
    }
    map.update_connections(kid);
    if (!sink_) map.database().add(map.keyframe(kid));  // with loop closing: added by the loop closer (spec §8.1)
  }

  // MapPointCulling (mono nThObs = 2): found/visible < 0.25, or ≤ 2 observations 2 keyframes after creation;
  // trusted (dropped from the list) after 3 keyframes.
  void cull_map_points(Map& map, KeyFrameId kid) {
    for (auto it = recent_points_.begin(); it != recent_points_.end();) {
      MapPoint& p = map.point(*it);
      if (p.bad) {
        it = recent_points_.erase(it);
      } else if (p.found_ratio() < 0.25) {
        map.set_bad(p.id);
        it = recent_points_.erase(it);
      } else if (kid - p.first_kf >= 2 && p.num_observations() <= 2) {
        map.set_bad(p.id);
        it = recent_points_.erase(it);
      } else if (kid - p.first_kf >= 3) {
        it = recent_points_.erase(it);
      } else {
        ++it;
      }
    }
  }

  // CreateNewMapPoints (spec §7.3): triangulation against the 30 best covisibles.
  void create_new_map_points(Map& map, KeyFrameId kid) {
    const ScaleLevels& levels = ctx_.levels();
    const Mat3d K = ctx_.camera.K();
    const std::vector<KeyFrameId> neighbours =
        map.keyframe(kid).best_covisibles(static_cast<std::size_t>(ctx_.config.triangulation_neighbours));
    for (std::size_t n = 0; n < neighbours.size(); ++n) {
      if (n > 0 && new_keyframes()) return;
      KeyFrame& kf1 = map.keyframe(kid);
      KeyFrame& kf2 = map.keyframe(neighbours[n]);
      if (kf2.bad) continue;
      const Vec3d c1 = kf1.camera_center();
      const double baseline = (kf2.camera_center() - c1).norm();
      const double median = map.median_depth(kf2.id);
      if (!(median > 0.0) || baseline / median < 0.01) continue;
      const Mat3d F12 = fundamental_from_poses(kf1.T_cam_world, kf2.T_cam_world, K, K);
      const Vec3d epipole_cam2 = kf2.T_cam_world * c1;
      const bool epipole_valid = epipole_cam2.z() > 0.0;
      const Vec2d epipole = (K * epipole_cam2).hnormalized();
      const auto accept = [&](int i1, int i2) {
        const Vec2d& x1 = kf1.data->undistorted[static_cast<std::size_t>(i1)];
        const Vec2d& x2 = kf2.data->undistorted[static_cast<std::size_t>(i2)];
        if (!x1.allFinite() || !x2.allFinite()) return false;
        const int oct2 = kf2.data->octave(static_cast<std::size_t>(i2));
        if (epipole_valid && (x2 - epipole).squaredNorm() < 100.0 * levels.s(oct2)) return false;
        return epipolar_distance_ok(x1, x2, F12, levels.sig2(oct2));
      };
      const auto pairs = ctx_.frontend.triangulation_matches(kf1, kf2, map, *ctx_.vocabulary, accept);
      for (const KeypointPair& m : pairs) {
        if (!ctx_.weighting.may_triangulate(m.confidence)) continue;
        const auto i1 = static_cast<std::size_t>(m.index1), i2 = static_cast<std::size_t>(m.index2);
        if (kf1.map_points[i1] >= 0 || kf2.map_points[i2] >= 0) continue;
        if (!kf1.data->has_bearing(i1) || !kf2.data->has_bearing(i2)) continue;
        const double cos_parallax =
            ray_cos_parallax(kf1.T_cam_world, kf2.T_cam_world, kf1.data->bearings[i1], kf2.data->bearings[i2]);
        if (!(cos_parallax > 0.0 && cos_parallax < kMaxCosParallaxMapping)) continue;
        const auto p = triangulate_dlt(kf1.T_cam_world, kf2.T_cam_world, kf1.data->bearings[i1], kf2.data->bearings[i2]);
        if (!p) continue;
        if (!reprojection_ok(kf1, i1, *p) || !reprojection_ok(kf2, i2, *p)) continue;
        const double dist1 = (*p - c1).norm(), dist2 = (*p - kf2.camera_center()).norm();
        if (dist1 == 0.0 || dist2 == 0.0) continue;
        const double ratio_dist = dist2 / dist1;
        const double ratio_octave = levels.s(kf1.data->octave(i1)) / levels.s(kf2.data->octave(i2));
        constexpr double kRatioFactor = 1.5 * 1.2;  // ORB-SLAM3: 1.5 × scale factor
        if (ratio_dist * kRatioFactor < ratio_octave || ratio_dist > ratio_octave * kRatioFactor) continue;
        MapPoint& mp = map.create_point(*p, kid);
        const MapPointId pid = mp.id;
        map.add_observation(pid, kid, m.index1);
        map.add_observation(pid, kf2.id, m.index2);
        kf1.confidence[i1] = m.confidence;
        kf2.confidence[i2] = m.confidence;
        map.compute_descriptor(pid);
        map.update_normal_and_depth(pid, levels);
        recent_points_.push_back(pid);
      }
    }
  }

  // Reprojection gate of new points: e² ≤ 5.991 σ²(octave) in each keyframe.
  bool reprojection_ok(const KeyFrame& kf, std::size_t i, const Vec3d& p_world) const {
    const auto uv = ctx_.camera.project_checked(kf.T_cam_world * p_world);
    if (!uv) return false;
    return (*uv - kf.data->pixels[i]).squaredNorm() <= kChi2Mono * ctx_.levels().sig2(kf.data->octave(i));
  }

  // SearchInNeighbors (spec §7.4): fuse both ways with 30 + 20 neighbours.
  void search_in_neighbors(Map& map, KeyFrameId kid) {
    std::vector<KeyFrameId> targets;
    std::set<KeyFrameId> in_targets{kid};
    for (const KeyFrameId k : map.keyframe(kid).best_covisibles(static_cast<std::size_t>(ctx_.config.fusion_neighbours))) {
      if (map.keyframe(k).bad || !in_targets.insert(k).second) continue;
      targets.push_back(k);
    }
    const std::size_t first = targets.size();
    for (std::size_t t = 0; t < first; ++t) {
      for (const KeyFrameId k :
           map.keyframe(targets[t]).best_covisibles(static_cast<std::size_t>(ctx_.config.fusion_second_neighbours))) {
        if (map.keyframe(k).bad || !in_targets.insert(k).second) continue;
        targets.push_back(k);
      }
    }
    const ScaleLevels& levels = ctx_.levels();
    for (const KeyFrameId t : targets) {
      const std::vector<MapPointId> points = map.keyframe(kid).map_points;
      fuse(map, t, points, ctx_.camera, levels);
    }
    std::vector<MapPointId> candidates;
    std::set<MapPointId> seen;
    for (const KeyFrameId t : targets) {
      for (const MapPointId pid : map.keyframe(t).map_points) {
        if (map.valid(pid) && seen.insert(pid).second) candidates.push_back(pid);
      }
    }
    fuse(map, kid, candidates, ctx_.camera, levels);
    for (const MapPointId pid : map.keyframe(kid).map_points) {
      if (!map.valid(pid)) continue;
      map.compute_descriptor(pid);
      map.update_normal_and_depth(pid, levels);
    }
    map.update_connections(kid);
  }

  // Local BA (v1.0): 10 iterations with Huber √5.991, then the outlier observations are erased.
  void local_bundle_adjustment(Map& map, KeyFrameId kid, std::unique_lock<std::mutex>* map_lock) {
    BundleBinding binding = local_bundle_problem(map, kid, ctx_.levels(), ctx_.weighting);
    if (binding.problem.observations.empty()) return;
    BundleConfig config;
    config.iterations = ctx_.config.local_ba_iterations;
    if (map_lock != nullptr) map_lock->unlock();
    const BundleResult result = ctx_.backend.bundle_adjust(ctx_.camera, binding.problem, config, &abort_ba_);
    if (map_lock != nullptr) map_lock->lock();
    apply_bundle(map, binding, result, true);
  }

  // KeyFrameCulling (v1.0): erase covisibles whose points are > 90 % seen by > 3 other keyframes at the same or a
  // finer scale.
  void cull_keyframes(Map& map, KeyFrameId kid) {
    const ScaleLevels& levels = ctx_.levels();
    (void)levels;
    std::vector<KeyFrameId> covisibles;
    for (const auto& [w, k] : map.keyframe(kid).ordered) covisibles.push_back(k);
    const int max_checks = abort_ba_ ? 20 : ctx_.config.keyframe_culling_max;
    int checked = 0;
    for (const KeyFrameId k : covisibles) {
      if (++checked > max_checks) break;
      if (k == map.first_keyframe() || map.keyframe(k).bad || (keep_ && keep_(k))) continue;
      const KeyFrame& kf = map.keyframe(k);
      int n_points = 0, redundant = 0;
      for (std::size_t i = 0; i < kf.size(); ++i) {
        const MapPointId pid = kf.map_points[i];
        if (!map.valid(pid)) continue;
        ++n_points;
        const MapPoint& p = map.point(pid);
        if (p.num_observations() <= 3) continue;
        const int level = kf.data->octave(i);
        int others = 0;
        for (const auto& [other, idx] : p.observations) {
          if (other == k) continue;
          if (map.keyframe(other).data->octave(static_cast<std::size_t>(idx)) <= level + 1 && ++others > 3) break;
        }
        if (others > 3) ++redundant;
      }
      if (redundant > ctx_.config.keyframe_redundancy * n_points) map.set_bad_keyframe(k);
    }
  }

  Context& ctx_;
  std::list<MapPointId> recent_points_;
  std::deque<KeyFrameId> queue_;
  mutable std::mutex queue_mutex_;
  std::condition_variable queue_cv_, done_cv_;
  std::thread thread_;
  std::atomic<bool> threaded_{false};
  std::function<void(KeyFrameId)> sink_;
  std::function<bool(KeyFrameId)> keep_;
  bool stop_ = false;
  bool busy_ = false;
  bool stop_requested_ = false;  // ORB-SLAM3 mbStopRequested (guarded by queue_mutex_)
  bool parked_ = false;          // ORB-SLAM3 mbStopped
  std::atomic<bool> idle_{true};
  std::atomic<bool> abort_ba_{false};
  std::atomic<double> total_ms_{0.0};
  std::atomic<int> processed_{0};
};

FLOWSLAM_END_NAMESPACE
