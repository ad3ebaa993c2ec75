// SPDX-License-Identifier: BSD-3-Clause
// flowslam/pipeline: ORB-SLAM3 v1.0's loop closing (spec §8.1 place recognition, §8.2 CorrectLoop, §9 essential graph
// and global BA) — inline after local mapping (sequential) or in its own thread with a global-BA thread (threaded).
//
// Detection follows ORB-SLAM3 v1.0 (LoopClosing::NewDetectCommonRegions, loop half), not ORB-SLAM2's group
// consistency: the candidates come from KeyFrameDatabase::loop_candidates (no minimum score), each is verified
// geometrically at once (BoW matches → Sim(3) RANSAC → projection → OptimizeSim3 → projection) and confirmed by up to
// 3 covisibles of the current keyframe, or by the following keyframes (the temporal check). The verification is what
// makes it robust on our sequences: in sequential mode nearly every frame is a keyframe, so ORB-SLAM2's rule "3
// consecutive keyframes with a consistent candidate group" would be met within 3 frames by any recurring BoW
// candidate, while ORB-SLAM3's needs ≥ 80 projection matches of the whole candidate window under one Sim(3), then 3
// independent confirmations — a false loop needs a consistent 3-D structure, not only similar words.
//
// Map merging (ORB-SLAM3's merge candidates in other maps of the atlas) is not implemented: the database is per map,
// loops are searched in the active map only.
#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <thread>
#include <unordered_map>
#include <unordered_set>
#include <utility>
#include <variant>
#include <vector>

#include "flowslam/backend/pose_graph.hpp"
#include "flowslam/backend/problem.hpp"
#include "flowslam/frontend/orb_matcher.hpp"
#include "flowslam/frontend/sim3_matching.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/geometry/sim3.hpp"
#include "flowslam/geometry/sim3_solver.hpp"
#include "flowslam/map/map.hpp"
#include "flowslam/pipeline/context.hpp"
#include "flowslam/pipeline/local_mapping.hpp"
#include "flowslam/pipeline/optimization.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

namespace detail {
template <class T>
inline constexpr bool kNoLoopClosingSolver = false;
}  // namespace detail

/// How a Backend solves loop closing's two Sim(3) problems: ORB-SLAM3 OptimizeSim3 (one Sim(3), both projection
/// directions per match, Huber, chi² gate) and OptimizeEssentialGraph (a Sim(3) pose graph). Specialize it for a
/// backend with
///
///     template <class Camera>
///     static int optimize_sim3(const Backend&, const std::vector<Sim3Correspondence>&, Sim3d& S12, const Camera&,
///                              double chi2, bool fix_scale, std::vector<bool>& inliers);   // returns the inliers
///     static void optimize_pose_graph(const Backend&, Sim3PoseGraph&, int iterations, bool fix_scale);
///
/// The Ceres one is in pipeline/loop_closing_ceres.hpp, which presets.hpp includes (so that this header and the
/// pipeline need no Ceres include).
template <class Backend>
struct LoopClosingSolver {
  static_assert(detail::kNoLoopClosingSolver<Backend>,
                "no LoopClosingSolver for this backend: include flowslam/pipeline/loop_closing_ceres.hpp (presets.hpp "
                "does) for CeresBackend, or specialize LoopClosingSolver<Backend>");
};

/// One corrected loop, as reported by Slam::loop_closures().
struct LoopClosure {
  KeyFrameId current_kf = kNone;  ///< the keyframe that closed the loop
  KeyFrameId matched_kf = kNone;  ///< the earlier keyframe it was matched to
  std::int64_t frame_id = -1;     ///< the current keyframe's frame
  TimestampNs stamp = 0;
  double scale = 1.0;             ///< scale of the correction of the current keyframe (S_corrected · S_old⁻¹)
  double shift = 0.0;             ///< how far the current keyframe's centre moved [map units]
  double correction_ratio = 0.0;  ///< shift / keyframe path length between the two keyframes
  int matches = 0;                ///< loop-side points matched to the current keyframe
  int fused = 0;                  ///< points replaced by SearchAndFuse
  int corrected_keyframes = 0;    ///< the current keyframe and its covisibles
  int essential_edges = 0;
  bool global_ba = false;         ///< the global BA's result was applied
};

/// ORB-SLAM3's LoopClosing for one Slam: receives the keyframes local mapping processed, adds them to the keyframe
/// database, detects loops and corrects them. In threaded mode it runs its own thread and starts the global BA in a
/// further thread, which a new loop (or a new map) aborts; local mapping is paused (request_stop / release) while the
/// map is corrected. In sequential mode everything runs inline in process_pending().
template <class Frontend, class Weighting, class Backend>
class LoopCloser {
 public:
  using Context = SlamContext<Frontend, Weighting, Backend>;
  using Mapper = LocalMapper<Frontend, Weighting, Backend>;
  using Solver = LoopClosingSolver<Backend>;

  LoopCloser(Context& ctx, Mapper& mapper) : ctx_(ctx), mapper_(mapper) {}
  ~LoopCloser() { stop(); }
  LoopCloser(const LoopCloser&) = delete;
  LoopCloser& operator=(const LoopCloser&) = delete;

  /// Threaded mode: starts the loop-closing thread.
  void start() {
    if (thread_.joinable()) return;
    stop_ = false;
    threaded_ = true;
    thread_ = std::thread([this] { run(); });
  }
  /// Finishes the queued keyframes, waits for a running global BA (ORB-SLAM3 Shutdown waits for it) and joins.
  void stop() {
    {
      std::lock_guard lock(queue_mutex_);
      stop_ = true;
    }
    queue_cv_.notify_all();
    if (thread_.joinable()) thread_.join();
    join_global_ba(false);
    threaded_ = false;
  }
  [[nodiscard]] bool threaded() const { return threaded_.load(); }

  /// ORB-SLAM3 InsertKeyFrame (local mapping's sink). The caller holds ctx.mutex.
  void insert(KeyFrameId kid) {
    {
      std::lock_guard lock(queue_mutex_);
      queue_.push_back({kid, epoch_.load()});
    }
    queue_cv_.notify_all();
  }

  /// Sequential mode: detection and, on a loop, correction and global BA for every queued keyframe. The caller holds
  /// ctx.mutex; local mapping has emptied its queue.
  void process_pending() {
    while (true) {
      Item item;
      {
        std::lock_guard lock(queue_mutex_);
        if (queue_.empty()) break;
        item = queue_.front();
        queue_.pop_front();
      }
      if (item.epoch != epoch_.load()) continue;
      const auto t0 = std::chrono::steady_clock::now();
      Map& map = ctx_.map();
      if (detect(map, item.kid)) {
        mapper_.request_stop();  // nothing runs between calls in sequential mode: a flag (no keyframe meanwhile)
        mapper_.empty_queue();
        correct_loop(map);
        mapper_.release();
        if (ctx_.config.loop.global_ba) {
          BundleBinding binding = global_bundle_problem(map, ctx_.levels(), ctx_.weighting);
          ctx_.backend.bundle_adjust(ctx_.camera, binding.problem, global_ba_config(), nullptr);
          apply_global_ba(map, binding);
          closures_.back().global_ba = true;
        }
      }
      total_ms_ += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    }
  }

  /// The active map is being replaced (new map, reset): forgets the queue and the stored candidate, and aborts a
  /// running global BA (its result is dropped). The caller holds ctx.mutex.
  void clear() {
    {
      std::lock_guard lock(queue_mutex_);
      queue_.clear();
      ++epoch_;
    }
    gba_abort_ = true;
    reset_candidate();
  }

  /// Keyframes that keyframe culling must keep (ORB-SLAM3 SetNotErase): the one being examined and those of the
  /// stored candidate. The caller holds ctx.mutex.
  [[nodiscard]] bool protects(KeyFrameId k) const {
    return k == examined_kf_ || k == candidate_.matched_kf || k == candidate_.last_current_kf;
  }

  [[nodiscard]] int loops_closed() const { return loops_closed_.load(); }
  /// The corrected loops. The caller holds ctx.mutex (Slam::loop_closures does).
  [[nodiscard]] const std::vector<LoopClosure>& closures() const { return closures_; }
  /// Time spent in detection and correction (global BA excluded in threaded mode). The caller holds ctx.mutex.
  [[nodiscard]] double total_ms() const { return total_ms_; }

 private:
  struct Item {
    KeyFrameId kid = kNone;
    std::uint64_t epoch = 0;
  };

  /// ORB-SLAM3's stored loop candidate (mpLoopMatchedKF, mpLoopLastCurrentKF, mg2oLoopSlw, mnLoopNumCoincidences,
  /// mnLoopNumNotFound, mvpLoopMPs, mvpLoopMatchedMPs).
  struct Candidate {
    int coincidences = 0;
    int not_found = 0;
    KeyFrameId matched_kf = kNone;
    KeyFrameId last_current_kf = kNone;
    Sim3d S_cam_world;                   ///< last_current_kf in the matched side's world
    std::vector<MapPointId> window;      ///< the points of the matched keyframe's window (fused on correction)
    std::vector<MapPointId> matched;     ///< per keypoint of last_current_kf: its loop-side point
  };

  void reset_candidate() { candidate_ = Candidate{}; }

  [[nodiscard]] BundleConfig global_ba_config() const {
    BundleConfig config;  // spec §9: loop GBA 10 iterations, bRobust = false
    config.iterations = ctx_.config.loop.global_ba_iterations;
    config.robust = false;
    return config;
  }

  // ---- threads ---------------------------------------------------------------------------------------------------
  void run() {
    while (true) {
      Item item;
      {
        std::unique_lock lock(queue_mutex_);
        queue_cv_.wait(lock, [this] { return stop_ || !queue_.empty(); });
        if (queue_.empty()) break;  // stop_ and nothing left
        item = queue_.front();
        queue_.pop_front();
      }
      bool detected = false;
      {
        std::unique_lock map_lock(ctx_.mutex);
        if (item.epoch != epoch_.load()) continue;
        const auto t0 = std::chrono::steady_clock::now();
        detected = detect(ctx_.map(), item.kid);
        total_ms_ += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      }
      if (detected) correct_threaded(item.epoch);
    }
  }

  // CorrectLoop's thread protocol: abort a running GBA, stop local mapping, correct under the map lock, release local
  // mapping, start the GBA thread.
  void correct_threaded(std::uint64_t epoch) {
    join_global_ba(true);
    mapper_.request_stop();
    mapper_.wait_until_stopped();
    std::optional<BundleBinding> binding;
    std::size_t closure = 0;
    {
      std::unique_lock map_lock(ctx_.mutex);
      const auto t0 = std::chrono::steady_clock::now();
      Map& map = ctx_.map();
      const bool valid = epoch == epoch_.load() && candidate_.last_current_kf >= 0 && candidate_.matched_kf >= 0 &&
                         !map.keyframe(candidate_.last_current_kf).bad && !map.keyframe(candidate_.matched_kf).bad;
      if (valid) {
        mapper_.empty_queue();
        correct_loop(map);
        closure = closures_.size() - 1;
        if (ctx_.config.loop.global_ba) binding = global_bundle_problem(map, ctx_.levels(), ctx_.weighting);
      } else {
        reset_candidate();
      }
      total_ms_ += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    }
    mapper_.release();
    if (!binding) return;
    gba_abort_ = false;
    gba_thread_ = std::thread([this, b = std::move(*binding), epoch, closure]() mutable {
      ctx_.backend.bundle_adjust(ctx_.camera, b.problem, global_ba_config(), &gba_abort_);
      if (gba_abort_) return;
      // RunGlobalBundleAdjustment: stop local mapping, then update the map through the spanning tree.
      mapper_.request_stop();
      mapper_.wait_until_stopped();
      {
        std::lock_guard map_lock(ctx_.mutex);
        if (!gba_abort_ && epoch == epoch_.load()) {
          apply_global_ba(ctx_.map(), b);
          if (closure < closures_.size()) closures_[closure].global_ba = true;
        }
      }
      mapper_.release();
    });
  }

  // Joins the global-BA thread, aborting it first when `abort` (ORB-SLAM3: a new loop stops a running GBA).
  void join_global_ba(bool abort) {
    if (!gba_thread_.joinable()) return;
    if (abort) gba_abort_ = true;
    gba_thread_.join();
  }

  // ---- detection (spec §8.1; ORB-SLAM3 NewDetectCommonRegions, loop half) ------------------------------------------
  // Returns true when the stored candidate reached `coincidences` confirmations with kid as its current keyframe. Adds
  // the keyframe to the database at the end (ORB-SLAM3 does, so relocalization and loops never match it to itself).
  bool detect(Map& map, KeyFrameId kid) {
    if (kid < 0 || kid >= static_cast<KeyFrameId>(map.keyframes().size()) || map.keyframe(kid).bad) return false;
    KeyFrame& kf = map.keyframe(kid);
    kf.data->compute_bow(*ctx_.vocabulary);
    const auto& cfg = ctx_.config.loop;
    if (map.num_keyframes() < static_cast<std::size_t>(cfg.min_keyframes)) {
      map.database().add(kf);
      return false;
    }
    examined_kf_ = kid;
    bool detected = false;
    bool found_in_kf = false;
    if (candidate_.coincidences > 0) {
      // Temporal check: the stored Sim(3) carried to this keyframe by its relative pose to the last current one.
      if (candidate_.matched_kf < 0 || map.keyframe(candidate_.matched_kf).bad) {
        reset_candidate();
      } else {
        const SE3d T_cur_last = kf.T_cam_world * map.pose_of(candidate_.last_current_kf).inverse();
        Sim3d S_cam_world = Sim3d(T_cur_last) * candidate_.S_cam_world;
        std::vector<MapPointId> window, matched;
        if (refine_from_last(map, kf, map.keyframe(candidate_.matched_kf), S_cam_world, window, matched)) {
          found_in_kf = true;
          ++candidate_.coincidences;
          candidate_.last_current_kf = kid;
          candidate_.S_cam_world = S_cam_world;
          candidate_.window = std::move(window);
          candidate_.matched = std::move(matched);
          candidate_.not_found = 0;
          detected = candidate_.coincidences >= cfg.coincidences;
        } else if (++candidate_.not_found >= cfg.temporal_max_failures) {
          reset_candidate();
        }
      }
    }
    if (!found_in_kf) {
      std::set<KeyFrameId> connected{kid};
      for (const auto& [w, other] : kf.ordered) connected.insert(other);
      const auto candidates = map.database().loop_candidates(
          kf.data->bow, *ctx_.vocabulary, [&](KeyFrameId k) -> const KeyFrame& { return map.keyframe(k); },
          [&](KeyFrameId k) { return connected.contains(k); }, static_cast<std::size_t>(cfg.candidates));
      if (!candidates.empty()) detected = detect_from_bow(map, kf, candidates, connected);
    }
    map.database().add(kf);
    examined_kf_ = kNone;
    return detected;
  }

  // ORB-SLAM3 DetectCommonRegionsFromBoW: verifies each candidate, keeps the one with the most refined projection
  // matches as the stored candidate (with its covisible confirmations as coincidences).
  bool detect_from_bow(const Map& map, const KeyFrame& kf, const std::vector<KeyFrameId>& candidates,
                       const std::set<KeyFrameId>& connected) {
    const auto& cfg = ctx_.config.loop;
    const ScaleLevels& levels = ctx_.levels();
    const std::size_t n_cov = static_cast<std::size_t>(cfg.covisibles);
    const std::vector<char> usable_current = map.valid_mask(kf);
    int best_matches = 0;
    Candidate best;
    std::uint64_t attempt = 0;
    for (const KeyFrameId c : candidates) {
      ++attempt;
      if (map.keyframe(c).bad) continue;
      std::vector<KeyFrameId> window{c};
      for (const KeyFrameId k : map.keyframe(c).best_covisibles(n_cov)) window.push_back(k);
      const bool near = std::any_of(window.begin(), window.end(), [&](KeyFrameId k) { return connected.contains(k); });
      if (near) continue;  // the candidate's window touches the current keyframe's neighbourhood
      // SearchByBoW (ratio 0.9, orientation check, < TH_LOW) against every window keyframe; the union of the points.
      std::vector<MapPointId> bow_matched(kf.size(), kNone);
      std::vector<KeyFrameId> bow_source(kf.size(), kNone);
      std::unordered_set<MapPointId> seen;
      int n_bow = 0, most = 0;
      KeyFrameId most_kf = c;
      std::vector<std::vector<std::pair<int, int>>> pairs(window.size());
      for (std::size_t w = 0; w < window.size(); ++w) {
        const KeyFrame& kw = map.keyframe(window[w]);
        if (kw.bad) continue;
        pairs[w] = search_by_bow(kf.data->feature_vector, kf.data->features, usable_current, kw.data->feature_vector,
                                 kw.data->features, map.valid_mask(kw), cfg.bow_ratio, true, kHammingThLow - 1);
        if (static_cast<int>(pairs[w].size()) > most) {
          most = static_cast<int>(pairs[w].size());
          most_kf = window[w];
        }
      }
      for (std::size_t w = 0; w < window.size(); ++w) {
        for (const auto& [i1, i2] : pairs[w]) {
          const MapPointId q = map.keyframe(window[w]).map_points[static_cast<std::size_t>(i2)];
          if (!map.valid(q) || !seen.insert(q).second) continue;
          ++n_bow;
          bow_matched[static_cast<std::size_t>(i1)] = q;
          bow_source[static_cast<std::size_t>(i1)] = window[w];
        }
      }
      if (n_bow < cfg.bow_min_matches) continue;

      // Sim3Solver between the current keyframe and the window keyframe with the most BoW matches (scale free).
      const KeyFrame& km = map.keyframe(most_kf);
      const auto ransac_input = ransac_correspondences(map, kf, km, bow_matched, bow_source);
      Sim3RansacConfig ransac;
      ransac.min_inliers = cfg.ransac_min_inliers;
      ransac.max_iterations = cfg.ransac_iterations;
      ransac.fix_scale = false;  // monocular
      ransac.seed = static_cast<std::uint64_t>(kf.id) * 16u + attempt;
      const Sim3RansacResult r = std::visit(
          [&](const auto& cam) { return sim3_ransac(ransac_input, cam, cam, ransac); }, ctx_.camera.variant());
      if (!r.S12) continue;

      // Projection of the window of km with the Sim(3) (radius 8, Hamming ≤ 75), ≥ 50.
      Sim3d S_cm = *r.S12;
      const Sim3d S_mw(km.T_cam_world);
      const std::vector<MapPointId> km_points = window_points(map, km);
      std::vector<MapPointId> matched(kf.size(), kNone);
      int n = search_by_projection_sim3(map, kf, S_cm * S_mw, km_points, matched, ctx_.camera, levels,
                                        cfg.projection_radius, 1.5);
      if (n < cfg.projection_min_matches) continue;
      // OptimizeSim3 (chi² 10), ≥ 20 inliers. ORB-SLAM3 passes the candidate keyframe here while S_cm refers to km;
      // km is used (the Sim(3)'s second camera).
      if (optimize_sim3(map, kf, km, matched, S_cm) < cfg.sim3_min_inliers) continue;
      // Projection with the optimized Sim(3) (radius 5, Hamming ≤ 50), ≥ 80.
      const Sim3d S_cw = S_cm * S_mw;
      std::fill(matched.begin(), matched.end(), kNone);
      n = search_by_projection_sim3(map, kf, S_cw, km_points, matched, ctx_.camera, levels, cfg.refined_radius, 1.0);
      if (n < cfg.refined_min_matches) continue;
      if (!plausible_correction(map, kf, most_kf, S_cw)) continue;
      // Confirmations: up to 3 of the current keyframe's 10 best covisibles see the window under their Sim(3).
      int confirmations = 0;
      for (const KeyFrameId j : kf.best_covisibles(n_cov)) {
        if (confirmations >= cfg.coincidences) break;
        const KeyFrame& kj = map.keyframe(j);
        if (kj.bad) continue;
        const Sim3d S_jw = Sim3d(kj.T_cam_world * kf.T_cam_world.inverse()) * S_cw;
        std::vector<MapPointId> w_j, m_j;
        if (find_matches_by_projection(map, kj, km, S_jw, w_j, m_j) >= cfg.confirmation_min_matches) ++confirmations;
      }
      if (n > best_matches) {
        best_matches = n;
        best.coincidences = confirmations;
        best.matched_kf = most_kf;
        best.last_current_kf = kf.id;
        best.S_cam_world = S_cw;
        best.matched = matched;
        best.window = map.unique_points(projection_window(map, kf, km));
      }
    }
    if (best_matches == 0) return false;
    candidate_ = std::move(best);
    return candidate_.coincidences >= cfg.coincidences;
  }

  // ORB-SLAM3 DetectAndReffineSim3FromLastKF: ≥ 30 projection matches (radius 3), OptimizeSim3 > 50 inliers, then
  // ≥ 100 matches under the optimized Sim(3). Deviation: ORB-SLAM3 re-projects with gScw's rotation and translation
  // and scale 1 (discarding the optimization and the monocular scale); the optimized Sim(3) is used here.
  bool refine_from_last(const Map& map, const KeyFrame& kf, const KeyFrame& km, Sim3d& S_cam_world,
                        std::vector<MapPointId>& window, std::vector<MapPointId>& matched) {
    const auto& cfg = ctx_.config.loop;
    if (find_matches_by_projection(map, kf, km, S_cam_world, window, matched) < cfg.confirmation_min_matches) {
      return false;
    }
    const Sim3d S_mw(km.T_cam_world);
    Sim3d S_cm = S_cam_world * S_mw.inverse();
    if (optimize_sim3(map, kf, km, matched, S_cm) <= cfg.temporal_min_inliers) return false;
    const Sim3d S_estimate = S_cm * S_mw;
    if (find_matches_by_projection(map, kf, km, S_estimate, window, matched) < cfg.temporal_min_matches) return false;
    if (!plausible_correction(map, kf, km.id, S_estimate)) return false;
    S_cam_world = S_estimate;
    return true;
  }

  // Deviation from ORB-SLAM3 (which accepts any verified Sim(3)): the correction may move kf's centre by at most
  // max_correction_ratio of the keyframe path between the matched keyframe and kf (keyframes in id order, map
  // units). A periodic texture seen from the same height — a tiled floor — admits a verified Sim(3) that puts the
  // camera onto an earlier keyframe's place a whole number of periods away (100+ consistent projection matches on the
  // floor alone); monocular drift stays far below such jumps on a loop.
  [[nodiscard]] bool plausible_correction(const Map& map, const KeyFrame& kf, KeyFrameId matched,
                                          const Sim3d& S_cam_world) const {
    const double max_ratio = ctx_.config.loop.max_correction_ratio;
    if (!(max_ratio > 0.0)) return true;
    return correction_ratio(map, kf, matched, S_cam_world) <= max_ratio;
  }
  [[nodiscard]] static double correction_ratio(const Map& map, const KeyFrame& kf, KeyFrameId matched,
                                               const Sim3d& S_cam_world) {
    const double shift = (se3_of_sim3(S_cam_world).inverse().translation() - kf.camera_center()).norm();
    double path = 0.0;
    std::optional<Vec3d> previous;
    for (KeyFrameId k = std::min(matched, kf.id); k <= std::max(matched, kf.id); ++k) {
      const KeyFrame& other = map.keyframe(k);
      if (other.bad) continue;
      const Vec3d c = other.camera_center();
      if (previous) path += (c - *previous).norm();
      previous = c;
    }
    return path > 0.0 ? shift / path : std::numeric_limits<double>::infinity();
  }

  // ORB-SLAM3 FindMatchesByProjection: the window of km (projection_window) projected into kf with S_cam_world
  // (radius 3, Hamming ≤ 75). Fills `window` with the window's points and `matched` (per keypoint of kf); returns
  // the matches.
  int find_matches_by_projection(const Map& map, const KeyFrame& kf, const KeyFrame& km, const Sim3d& S_cam_world,
                                 std::vector<MapPointId>& window, std::vector<MapPointId>& matched) const {
    window = map.unique_points(projection_window(map, kf, km));
    matched.assign(kf.size(), kNone);
    return search_by_projection_sim3(map, kf, S_cam_world, window, matched, ctx_.camera, ctx_.levels(),
                                     ctx_.config.loop.confirmation_radius, 1.5);
  }

  // FindMatchesByProjection's keyframes: km's 10 best covisibles and km itself, topped up with their covisibles not
  // connected to kf when km has fewer than 10.
  std::vector<KeyFrameId> projection_window(const Map& map, const KeyFrame& kf, const KeyFrame& km) const {
    const std::size_t n_cov = static_cast<std::size_t>(ctx_.config.loop.covisibles);
    std::vector<KeyFrameId> kfs = km.best_covisibles(n_cov);
    const std::size_t initial = kfs.size();
    kfs.push_back(km.id);
    std::set<KeyFrameId> in_window(kfs.begin(), kfs.end());
    if (initial < n_cov) {
      for (std::size_t i = 0; i < initial; ++i) {
        std::size_t inserted = 0;
        for (const KeyFrameId k : map.keyframe(kfs[i]).best_covisibles(n_cov)) {
          if (inserted >= n_cov) break;
          if (in_window.contains(k) || kf.connections.contains(k) || k == kf.id) continue;
          in_window.insert(k);
          kfs.push_back(k);
          ++inserted;
        }
      }
    }
    return kfs;
  }

  // The points of km and its best covisibles (DetectCommonRegionsFromBoW's vpMapPoints).
  std::vector<MapPointId> window_points(const Map& map, const KeyFrame& km) const {
    std::vector<KeyFrameId> kfs = km.best_covisibles(static_cast<std::size_t>(ctx_.config.loop.covisibles));
    kfs.push_back(km.id);
    return map.unique_points(kfs);
  }

  // Sim3Solver's input (ORB-SLAM3 Sim3Solver constructor): for each current keypoint with its own point X1 and a
  // matched point X2 (observed in `source[i]`), both points in the cameras of kf and km, the pixels their projections
  // (FromCameraToImage), σ² of the keypoints' octaves (the 9.210 σ² inlier gates).
  std::vector<Sim3Correspondence> ransac_correspondences(const Map& map, const KeyFrame& kf, const KeyFrame& km,
                                                         const std::vector<MapPointId>& matched,
                                                         const std::vector<KeyFrameId>& source) const {
    const ScaleLevels& levels = ctx_.levels();
    std::vector<Sim3Correspondence> out;
    for (std::size_t i = 0; i < kf.size(); ++i) {
      const MapPointId q = matched[i], own = kf.map_points[i];
      if (q < 0 || !map.valid(q) || !map.valid(own) || source[i] < 0) continue;
      const int i2 = map.point(q).index_in(source[i]);
      if (i2 < 0) continue;
      Sim3Correspondence c;
      c.p1_cam1 = kf.T_cam_world * map.point(own).p_world;
      c.p2_cam2 = km.T_cam_world * map.point(q).p_world;
      const auto uv1 = ctx_.camera.project_checked(c.p1_cam1);
      const auto uv2 = ctx_.camera.project_checked(c.p2_cam2);
      if (!uv1 || !uv2) continue;
      c.pixel1 = *uv1;
      c.pixel2 = *uv2;
      c.sigma2_1 = levels.sig2(kf.data->octave(i));
      c.sigma2_2 = levels.sig2(map.keyframe(source[i]).data->octave(static_cast<std::size_t>(i2)));
      out.push_back(c);
    }
    return out;
  }

  // ORB-SLAM3 OptimizeSim3(kf, km, matches, S_cm, th2 = 10, bAllPoints = true): both points fixed in their cameras,
  // the current keypoint as the first observation, km's keypoint of the point as the second (or, when km does not
  // observe it, its projection at the predicted octave — ORB-SLAM3 writes normalized coordinates there, a known slip).
  // Refines S_cm; returns the inliers.
  int optimize_sim3(const Map& map, const KeyFrame& kf, const KeyFrame& km, const std::vector<MapPointId>& matched,
                    Sim3d& S_cm) const {
    const ScaleLevels& levels = ctx_.levels();
    const Vec3d center_m = km.camera_center();
    std::vector<Sim3Correspondence> input;
    for (std::size_t i = 0; i < kf.size(); ++i) {
      const MapPointId q = matched[i], own = kf.map_points[i];
      if (q < 0 || !map.valid(q) || !map.valid(own)) continue;
      const MapPoint& p2 = map.point(q);
      Sim3Correspondence c;
      c.p1_cam1 = kf.T_cam_world * map.point(own).p_world;
      c.p2_cam2 = km.T_cam_world * p2.p_world;
      if (!(c.p2_cam2.z() > 0.0)) continue;
      c.pixel1 = kf.data->pixels[i];
      c.sigma2_1 = levels.sig2(kf.data->octave(i));
      const int i2 = p2.index_in(km.id);
      if (i2 >= 0) {
        c.pixel2 = km.data->pixels[static_cast<std::size_t>(i2)];
        c.sigma2_2 = levels.sig2(km.data->octave(static_cast<std::size_t>(i2)));
      } else {
        const auto uv = ctx_.camera.project_checked(c.p2_cam2);
        if (!uv) continue;
        c.pixel2 = *uv;
        c.sigma2_2 = levels.sig2(levels.predict_level((p2.p_world - center_m).norm(), p2.max_distance));
      }
      input.push_back(c);
    }
    if (input.size() < 10) return 0;  // OptimizeSim3 fails below 10 matches after its first pass (spec §9)
    std::vector<bool> inliers;
    return std::visit(
        [&](const auto& cam) {
          return Solver::optimize_sim3(ctx_.backend, input, S_cm, cam, ctx_.config.loop.sim3_chi2, false, inliers);
        },
        ctx_.camera.variant());
  }

  // ---- correction (spec §8.2; ORB-SLAM3 CorrectLoop) ---------------------------------------------------------------
  // The caller holds ctx.mutex, local mapping is stopped and its queue emptied.
  void correct_loop(Map& map) {
    const auto& cfg = ctx_.config.loop;
    const ScaleLevels& levels = ctx_.levels();
    const KeyFrameId cur = candidate_.last_current_kf;
    const KeyFrameId loop_kf = candidate_.matched_kf;
    LoopClosure record;
    record.current_kf = cur;
    record.matched_kf = loop_kf;
    record.frame_id = map.keyframe(cur).frame_id;
    record.stamp = map.keyframe(cur).stamp;

    // Propagate the Sim(3) through the current keyframe's covisibility neighbourhood: S_iw = T_ic · S_cw.
    map.update_connections(cur);
    std::vector<KeyFrameId> connected;
    for (const auto& [w, k] : map.keyframe(cur).ordered) {
      if (!map.keyframe(k).bad) connected.push_back(k);
    }
    connected.push_back(cur);
    std::map<KeyFrameId, Sim3d> corrected, non_corrected;
    const SE3d T_world_cur = map.keyframe(cur).T_cam_world.inverse();
    for (const KeyFrameId k : connected) {
      const SE3d& T_kw = map.keyframe(k).T_cam_world;
      corrected[k] = k == cur ? candidate_.S_cam_world : Sim3d(T_kw * T_world_cur) * candidate_.S_cam_world;
      non_corrected[k] = Sim3d(T_kw);
    }
    {
      const Sim3d correction = corrected[cur] * non_corrected[cur].inverse();
      record.scale = correction.scale();
      record.shift = (se3_of_sim3(corrected[cur]).inverse().translation() - T_world_cur.translation()).norm();
      record.correction_ratio = correction_ratio(map, map.keyframe(cur), loop_kf, corrected[cur]);
    }
    for (const auto& [k, S] : corrected) map.keyframe(k).T_cam_world = se3_of_sim3(S);
    // Move their points with the uncorrected pose and back with the corrected one (each point once).
    std::unordered_map<MapPointId, KeyFrameId> corrected_reference;  // ORB-SLAM3 mnCorrectedReference
    for (const auto& [k, S_corrected] : corrected) {
      const Sim3d S_world_k = S_corrected.inverse();
      const Sim3d& S_kw = non_corrected.at(k);
      for (const MapPointId pid : map.keyframe(k).map_points) {
        if (!map.valid(pid) || corrected_reference.contains(pid)) continue;
        MapPoint& p = map.point(pid);
        p.p_world = S_world_k * (S_kw * p.p_world);
        corrected_reference[pid] = k;
        map.update_normal_and_depth(pid, levels);
      }
      map.update_connections(k);
    }
    // The loop-side points matched to the current keyframe replace its points (or are added).
    KeyFrame& kc = map.keyframe(cur);
    for (std::size_t i = 0; i < candidate_.matched.size() && i < kc.size(); ++i) {
      const MapPointId loop_mp = map.resolve(candidate_.matched[i]);
      if (loop_mp < 0) continue;
      ++record.matches;
      const MapPointId cur_mp = kc.map_points[i];
      if (map.valid(cur_mp)) {
        if (cur_mp != loop_mp) map.replace(cur_mp, loop_mp);
      } else if (!map.point(loop_mp).observed_by(cur)) {
        map.add_observation(loop_mp, cur, static_cast<int>(i));
      }
      map.compute_descriptor(loop_mp);
    }
    // SearchAndFuse: the loop window's points into every corrected keyframe (th 4); duplicates replaced.
    for (const auto& [k, S] : corrected) {
      const std::vector<MapPointId> replace =
          fuse_by_sim3(map, k, S, candidate_.window, ctx_.camera, levels, cfg.fuse_radius);
      for (std::size_t j = 0; j < replace.size(); ++j) {
        if (replace[j] < 0 || !map.valid(replace[j]) || !map.valid(candidate_.window[j])) continue;
        map.replace(replace[j], candidate_.window[j]);
        map.compute_descriptor(candidate_.window[j]);
        ++record.fused;
      }
    }
    // New loop connections: links created by the fusion, without the earlier neighbours and the corrected set.
    std::map<KeyFrameId, std::set<KeyFrameId>> loop_connections;
    const std::set<KeyFrameId> corrected_set(connected.begin(), connected.end());
    for (const KeyFrameId k : connected) {
      std::set<KeyFrameId> previous;
      for (const auto& [w, other] : map.keyframe(k).ordered) previous.insert(other);
      map.update_connections(k);
      std::set<KeyFrameId>& links = loop_connections[k];
      for (const auto& [other, w] : map.keyframe(k).connections) {
        if (!previous.contains(other) && !corrected_set.contains(other)) links.insert(other);
      }
    }
    record.corrected_keyframes = static_cast<int>(connected.size());
    record.essential_edges =
        optimize_essential_graph(map, loop_kf, cur, non_corrected, corrected, loop_connections, corrected_reference);
    // The loop edge.
    map.keyframe(loop_kf).loop_edges.insert(cur);
    map.keyframe(cur).loop_edges.insert(loop_kf);
    closures_.push_back(record);
    ++loops_closed_;
    reset_candidate();
  }

  // ORB-SLAM3 OptimizeEssentialGraph (spec §9): a Sim(3) vertex per keyframe (the corrected ones at their corrected
  // Sim(3), the map's first keyframe fixed), edges Ω = I₇ — the new loop connections (weight ≥ 100, the
  // current ↔ matched pair always), the spanning tree, the loop edges, covisibility ≥ 100 — measured with the
  // uncorrected poses; 20 iterations; then every point moves with its reference keyframe (or the keyframe that
  // corrected it). Returns the number of edges.
  int optimize_essential_graph(Map& map, KeyFrameId loop_kf, KeyFrameId cur,
                               const std::map<KeyFrameId, Sim3d>& non_corrected,
                               const std::map<KeyFrameId, Sim3d>& corrected,
                               const std::map<KeyFrameId, std::set<KeyFrameId>>& loop_connections,
                               const std::unordered_map<MapPointId, KeyFrameId>& corrected_reference) {
    const int min_weight = ctx_.config.loop.essential_min_weight;
    const std::size_t n_kf = map.keyframes().size();
    std::vector<int> vertex(n_kf, -1);
    std::vector<Sim3d> S_initial(n_kf);  // ORB-SLAM3 vScw
    Sim3PoseGraph graph;
    for (const KeyFrameId k : map.good_keyframes()) {
      const auto it = corrected.find(k);
      const auto v = static_cast<std::size_t>(k);
      S_initial[v] = it != corrected.end() ? it->second : Sim3d(map.keyframe(k).T_cam_world);
      vertex[v] = graph.add_vertex(S_initial[v], k == map.first_keyframe());
    }
    const auto measured = [&](KeyFrameId k) -> Sim3d {  // the pose an edge is measured with
      const auto it = non_corrected.find(k);
      return it != non_corrected.end() ? it->second : S_initial[static_cast<std::size_t>(k)];
    };
    std::set<std::pair<KeyFrameId, KeyFrameId>> inserted;
    // Loop connections (ORB-SLAM3 measures them with the corrected poses vScw).
    for (const auto& [k, links] : loop_connections) {
      if (vertex[static_cast<std::size_t>(k)] < 0) continue;
      const Sim3d S_world_k = S_initial[static_cast<std::size_t>(k)].inverse();
      for (const KeyFrameId j : links) {
        if (vertex[static_cast<std::size_t>(j)] < 0) continue;
        if ((k != cur || j != loop_kf) && map.keyframe(k).weight(j) < min_weight) continue;
        graph.add_edge(vertex[static_cast<std::size_t>(j)], vertex[static_cast<std::size_t>(k)],
                       S_initial[static_cast<std::size_t>(j)] * S_world_k);
        inserted.emplace(std::min(k, j), std::max(k, j));
      }
    }
    for (const KeyFrameId k : map.good_keyframes()) {
      const KeyFrame& kf = map.keyframe(k);
      const Sim3d S_world_k = measured(k).inverse();
      const int vk = vertex[static_cast<std::size_t>(k)];
      // Spanning tree.
      if (kf.parent >= 0 && vertex[static_cast<std::size_t>(kf.parent)] >= 0) {
        graph.add_edge(vertex[static_cast<std::size_t>(kf.parent)], vk, measured(kf.parent) * S_world_k);
      }
      // Loop edges.
      for (const KeyFrameId l : kf.loop_edges) {
        if (l < k && vertex[static_cast<std::size_t>(l)] >= 0) {
          graph.add_edge(vertex[static_cast<std::size_t>(l)], vk, measured(l) * S_world_k);
        }
      }
      // Covisibility ≥ 100.
      for (const KeyFrameId n : kf.covisibles_by_weight(min_weight)) {
        if (n == kf.parent || kf.children.contains(n) || n >= k || vertex[static_cast<std::size_t>(n)] < 0) continue;
        if (inserted.contains({std::min(k, n), std::max(k, n)})) continue;
        graph.add_edge(vertex[static_cast<std::size_t>(n)], vk, measured(n) * S_world_k);
      }
    }
    Solver::optimize_pose_graph(ctx_.backend, graph, ctx_.config.loop.essential_iterations, false);

    // SE3 pose recovering [R t/s], then the points through their reference keyframe.
    std::vector<Sim3d> S_world_corrected(n_kf);
    for (const KeyFrameId k : map.good_keyframes()) {
      const Sim3d& S = graph.S_cam_world[static_cast<std::size_t>(vertex[static_cast<std::size_t>(k)])];
      S_world_corrected[static_cast<std::size_t>(k)] = S.inverse();
      map.keyframe(k).T_cam_world = se3_of_sim3(S);
    }
    const ScaleLevels& levels = ctx_.levels();
    for (const MapPoint& p0 : map.points()) {
      if (p0.bad) continue;
      const auto it = corrected_reference.find(p0.id);
      const KeyFrameId r = it != corrected_reference.end() ? it->second : p0.reference_kf;
      if (r < 0 || vertex[static_cast<std::size_t>(r)] < 0) continue;
      MapPoint& p = map.point(p0.id);
      p.p_world = S_world_corrected[static_cast<std::size_t>(r)] * (S_initial[static_cast<std::size_t>(r)] * p.p_world);
      map.update_normal_and_depth(p.id, levels);
    }
    return static_cast<int>(graph.edges.size());
  }

  // ORB-SLAM3 RunGlobalBundleAdjustment's update: the optimized keyframes take their pose, keyframes created since are
  // carried through the spanning tree from the root (T_child,new = T_child · T_parent⁻¹ · T_parent,new); optimized
  // points take their position, the others move with their reference keyframe. Deviation: normals and distances are
  // recomputed (ORB-SLAM3 leaves them until the next observation). The caller holds ctx.mutex.
  void apply_global_ba(Map& map, const BundleBinding& b) {
    const std::size_t n_kf = map.keyframes().size();
    std::vector<std::optional<SE3d>> optimized(n_kf), before(n_kf);
    for (std::size_t i = 0; i < b.keyframes.size(); ++i) {
      const auto k = static_cast<std::size_t>(b.keyframes[i]);
      if (k < n_kf && !map.keyframe(b.keyframes[i]).bad) optimized[k] = b.problem.T_cam_world[i];
    }
    std::deque<KeyFrameId> todo{map.first_keyframe()};
    std::vector<char> visited(n_kf, 0);
    while (!todo.empty()) {
      const KeyFrameId k = todo.front();
      todo.pop_front();
      if (k < 0 || visited[static_cast<std::size_t>(k)] != 0) continue;
      visited[static_cast<std::size_t>(k)] = 1;
      KeyFrame& kf = map.keyframe(k);
      if (!optimized[static_cast<std::size_t>(k)]) optimized[static_cast<std::size_t>(k)] = kf.T_cam_world;
      const SE3d T_world_k = kf.T_cam_world.inverse();
      for (const KeyFrameId c : kf.children) {
        const KeyFrame& child = map.keyframe(c);
        if (child.bad) continue;
        auto& child_pose = optimized[static_cast<std::size_t>(c)];
        if (!child_pose) child_pose = child.T_cam_world * T_world_k * *optimized[static_cast<std::size_t>(k)];
        todo.push_back(c);
      }
      before[static_cast<std::size_t>(k)] = kf.T_cam_world;
      kf.T_cam_world = *optimized[static_cast<std::size_t>(k)];
    }
    std::vector<char> in_ba(map.points().size(), 0);
    for (std::size_t i = 0; i < b.points.size(); ++i) {
      MapPoint& p = map.point(b.points[i]);
      if (p.bad) continue;
      p.p_world = b.problem.points_world[i];
      in_ba[static_cast<std::size_t>(p.id)] = 1;
    }
    const ScaleLevels& levels = ctx_.levels();
    for (const MapPoint& p0 : map.points()) {
      if (p0.bad) continue;
      MapPoint& p = map.point(p0.id);
      const KeyFrameId r = p.reference_kf;
      if (in_ba[static_cast<std::size_t>(p.id)] == 0 && r >= 0 && before[static_cast<std::size_t>(r)]) {
        p.p_world = map.keyframe(r).T_cam_world.inverse() * (*before[static_cast<std::size_t>(r)] * p.p_world);
      }
      map.update_normal_and_depth(p.id, levels);
    }
  }

  Context& ctx_;
  Mapper& mapper_;
  Candidate candidate_;
  KeyFrameId examined_kf_ = kNone;
  std::vector<LoopClosure> closures_;
  double total_ms_ = 0.0;
  std::atomic<int> loops_closed_{0};

  std::deque<Item> queue_;
  mutable std::mutex queue_mutex_;
  std::condition_variable queue_cv_;
  std::thread thread_;
  std::atomic<bool> threaded_{false};
  bool stop_ = false;
  std::atomic<std::uint64_t> epoch_{0};

  std::thread gba_thread_;
  std::atomic<bool> gba_abort_{false};
};

FLOWSLAM_END_NAMESPACE
