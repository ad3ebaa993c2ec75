// SPDX-License-Identifier: BSD-3-Clause
// flowslam/frontend: `FlowAssociation<Net>`, the learned 2-D association of ORB-SLAM3-OF / -OF-U as a FrontendPolicy.
#pragma once

#include <algorithm>
#include <cmath>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <span>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "flowslam/core/error.hpp"
#include "flowslam/core/types.hpp"
#include "flowslam/features/feature_grid.hpp"
#include "flowslam/features/keypoint.hpp"
#include "flowslam/features/orb_extractor.hpp"
#include "flowslam/flow/flow_estimator.hpp"
#include "flowslam/flow/flow_field.hpp"
#include "flowslam/frontend/orb_matcher.hpp"
#include "flowslam/nn/thread_pool.hpp"
#include "flowslam/pipeline/concepts.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// One flow association: source keypoint `source` is predicted at `predicted` = p + flow(p) in the target, whose
/// closest keypoint `target` lies `distance` px away; `confidence` is the flow's per-axis confidence at p.
struct FlowMatch {
  int source = -1;
  int target = -1;
  Vec2f predicted = Vec2f::Zero();
  float distance = 0.0f;
  Vec2f confidence = Vec2f::Ones();
};

/// The keypoint closest to `q` and closer than `radius` px (Euclidean, strict as GetFeaturesInArea's window) among
/// those with `usable(j)`, or -1; of equally close keypoints the first in grid order. `keypoints` are the positions
/// `grid` was built on. The candidate search of match_by_flow; `distance2`, when given, receives the squared distance.
template <class Usable>
[[nodiscard]] int closest_keypoint(const FeatureGrid& grid, std::span<const Keypoint> keypoints, const Vec2f& q,
                                   float radius, Usable&& usable, float* distance2 = nullptr) {
  int best = -1;
  float best_d2 = std::numeric_limits<float>::max();
  const float r2 = radius * radius;
  for (const std::size_t j : grid.features_in_area(q.x(), q.y(), radius)) {
    if (!usable(j)) continue;
    const float d2 = (keypoints[j].pt - q).squaredNorm();
    if (d2 < r2 && d2 < best_d2) {  // strict: the first of equally close keypoints (grid order) stays
      best_d2 = d2;
      best = static_cast<int>(j);
    }
  }
  if (distance2 != nullptr) *distance2 = best_d2;
  return best;
}
/// closest_keypoint over every keypoint.
[[nodiscard]] inline int closest_keypoint(const FeatureGrid& grid, std::span<const Keypoint> keypoints, const Vec2f& q,
                                          float radius) {
  return closest_keypoint(grid, keypoints, q, radius, [](std::size_t) { return true; });
}

/// The paper's association rule (Cioffi & Scaramuzza, §III; spec §12): the source keypoint at p is predicted at
/// p + flow(p) in the target and matched to the closest target keypoint closer than `radius` px (Euclidean, strict
/// as GetFeaturesInArea's window), else it is not visible in the target. One-to-one: when several sources pick the
/// same target keypoint, the closest prediction keeps it (ties: the lower source index) and the others are not
/// visible — they are not re-assigned to a farther keypoint. Only targets with `usable(j)` are candidates;
/// `accept(i, j)`, when given, is a geometric test of the chosen pair (local mapping's epipolar test) applied
/// before the one-to-one resolution, so a rejected pair blocks nobody. Predictions outside [0, w) × [0, h) of the
/// flow field are not visible. Sorted by source.
///
/// `source_points[k]` is the pixel of source keypoint `sources[k]`; `target_keypoints` are all the target's keypoints
/// (the positions `target_grid` was built on). The candidate search uses FeatureGrid::features_in_area (ORB-SLAM3
/// GetFeaturesInArea, a square window), then the Euclidean distance.
template <class Usable, class Accept>
[[nodiscard]] std::vector<FlowMatch> match_by_flow(std::span<const int> sources, std::span<const Vec2f> source_points,
                                                   const FlowField& flow, const FeatureGrid& target_grid,
                                                   std::span<const Keypoint> target_keypoints, float radius,
                                                   Usable&& usable, Accept&& accept) {
  FLOWSLAM_ASSERT(sources.size() == source_points.size(), "match_by_flow: one point per source index");
  if (target_grid.size() != target_keypoints.size()) {
    throw Error("match_by_flow: the target grid holds " + std::to_string(target_grid.size()) +
                " keypoints, the target has " + std::to_string(target_keypoints.size()));
  }
  std::vector<FlowMatch> best_of_target(target_keypoints.size());  // target = -1: unclaimed
  for (std::size_t k = 0; k < sources.size(); ++k) {
    const Vec2f& p = source_points[k];
    const Vec2f q = p + flow.flow_at(p);
    if (!(q.x() >= 0.0f && q.y() >= 0.0f && q.x() < static_cast<float>(flow.width) &&
          q.y() < static_cast<float>(flow.height))) {
      continue;  // NaN flow or out of the image: not visible
    }
    float best_d2 = 0.0f;
    const int best = closest_keypoint(target_grid, target_keypoints, q, radius, usable, &best_d2);
    if (best < 0 || !accept(sources[k], best)) continue;
    FlowMatch& slot = best_of_target[static_cast<std::size_t>(best)];
    const float d = std::sqrt(best_d2);
    const bool wins = slot.target < 0 || d < slot.distance || (d == slot.distance && sources[k] < slot.source);
    if (wins) slot = FlowMatch{sources[k], best, q, d, flow.confidence_at(p)};
  }
  std::vector<FlowMatch> out;
  for (const FlowMatch& m : best_of_target) {
    if (m.target >= 0) out.push_back(m);
  }
  std::sort(out.begin(), out.end(), [](const FlowMatch& a, const FlowMatch& b) { return a.source < b.source; });
  return out;
}

/// match_by_flow with every target usable and no geometric test.
[[nodiscard]] inline std::vector<FlowMatch> match_by_flow(std::span<const int> sources,
                                                          std::span<const Vec2f> source_points, const FlowField& flow,
                                                          const FeatureGrid& target_grid,
                                                          std::span<const Keypoint> target_keypoints, float radius) {
  return match_by_flow(sources, source_points, flow, target_grid, target_keypoints, radius,
                       [](std::size_t) { return true; }, [](int, int) { return true; });
}

/// Settings of FlowAssociation. Rows marked (paper) are Cioffi & Scaramuzza §III; (reading) are spec §12's readings.
struct FlowAssociationConfig {
  /// (paper) FAST at the original resolution only, 1000 features, quadtree, ORB descriptors kept for BoW.
  OrbExtractorConfig extractor = OrbExtractorConfig::original_resolution_only(1000);
  /// (reading) features × this while not initialized; 1 = the paper's single 1000 budget (ORB-SLAM3 uses 5).
  int init_feature_factor = 1;
  float match_radius = 2.0f;        ///< (paper) the closest FAST keypoint within 2 px
  int triangulation_window = 5;     ///< (paper) flow matching for keyframe pairs ≤ 5 frames apart, else BoW
  /// Cache: the network features of the last `recent_frames` frames are kept (≥ triangulation_window + 1, so that
  /// every keyframe pair inside the window finds both; more in threaded mode, where mapping lags tracking) …
  int recent_frames = 12;
  /// … and those of the `cached_keyframes` most recent frames seen as keyframes (the reference keyframe of
  /// frame-to-keyframe localization). A pair whose source is no longer cached falls back to descriptors.
  int cached_keyframes = 16;
  /// (reading) reference keyframe not cached: ORB-SLAM3's SearchByBoW (ratio 0.7, orientation check), confidence 1.
  float reference_ratio = 0.7f;
  bool check_orientation = true;
  /// Latency, not results: `extract` runs the ORB extractor on the calling thread and, on a second one, the
  /// network's encoder and then the flow from the previously extracted frame — the pair frame-to-frame tracking asks
  /// for next, memoized — so that the three overlap. Every association is the same with it off (one thread).
  bool overlap_extraction = true;
};

/// The learned association of ORB-SLAM3-OF and ORB-SLAM3-OF-U (Cioffi & Scaramuzza, "Why does Deep Learning
/// Improve Visual SLAM?", §III; spec §12), for any FlowEstimator `Net` (FlowGRUNet, the paper's network; DisFlow,
/// the classical peer).
///
/// `extract` runs the level-0 ORB extractor (every octave is 0, σ = 1; descriptors for bag of words, relocalization
/// and the local-map search) and `Net::prepare` on the frame, cached by frame id. Associations follow
/// match_by_flow's rule with the flow from the null prior (the motion-model pose is not used): frame-to-frame from
/// the last frame's non-outlier map points, frame-to-keyframe from the reference keyframe's map points,
/// initialization from the reference frame, and triangulation between keyframes ≤ `triangulation_window` frames
/// apart (earlier → later, keypoints without map points, the caller's epipolar test); older pairs use ORB-SLAM3's
/// SearchForTriangulation. Each association carries the flow confidence at its source keypoint; descriptor
/// fallbacks carry 1.
///
/// Thread safety: the cache and the network are guarded by one mutex each, so the mapping thread's
/// triangulation_matches may run beside the tracking thread's extract/track calls. With `overlap_extraction` (the
/// default) the frontend owns a 2-thread pool: `extract` runs the encoder and the flow from the previous frame on
/// it while the calling thread extracts ORB features. The Net must not be used by
/// anyone else while this frontend lives. Movable, not copyable (the features cache and the network are state).
template <FlowEstimator Net>
class FlowAssociation {
 public:
  using Config = FlowAssociationConfig;
  using NetFeatures = typename Net::FrameFeatures;
  static constexpr bool kLearnedAssociation = true;

  /// Takes shared ownership of an estimator (FlowGRUNet is neither copyable nor movable: make_shared it).
  explicit FlowAssociation(std::shared_ptr<Net> net, const Config& config = Config{})
      : config_(config),
        extractor_(config.extractor),
        init_extractor_(init_config(config)),
        levels_(1, config.extractor.scale_factor),
        state_(std::make_unique<State>(std::move(net), config.overlap_extraction)) {
    if (!state_->net) throw Error("FlowAssociation: no flow estimator given");
    if (config.extractor.n_levels != 1) throw Error("FlowAssociation: the extractor must run at level 0 only");
    if (config.triangulation_window < 0 || config.recent_frames < config.triangulation_window + 1) {
      throw Error("FlowAssociation: recent_frames must be ≥ triangulation_window + 1");
    }
  }
  /// Moves an estimator in (DisFlow).
  explicit FlowAssociation(Net net, const Config& config = Config{})
    requires std::move_constructible<Net>
      : FlowAssociation(std::make_shared<Net>(std::move(net)), config) {}
  /// A default-constructed estimator (DisFlow with its defaults).
  explicit FlowAssociation(const Config& config = Config{})
    requires std::default_initializable<Net> && std::move_constructible<Net>
      : FlowAssociation(std::make_shared<Net>(), config) {}

  FlowAssociation(FlowAssociation&&) noexcept = default;
  FlowAssociation& operator=(FlowAssociation&&) noexcept = default;
  FlowAssociation(const FlowAssociation&) = delete;
  FlowAssociation& operator=(const FlowAssociation&) = delete;

  [[nodiscard]] const Config& config() const noexcept { return config_; }
  [[nodiscard]] const ScaleLevels& levels() const noexcept { return levels_; }
  [[nodiscard]] Net& net() noexcept { return *state_->net; }

  /// Level-0 ORB features of the frame; the network features are computed and cached under `frame_id`.
  /// With `overlap_extraction`, the flow from the previously extracted frame is computed (and memoized) here too.
  [[nodiscard]] Features extract(const cv::Mat& gray, std::int64_t frame_id, bool initializing) {
    if (gray.empty() || gray.type() != CV_8UC1) throw Error("FlowAssociation::extract: expected an 8-bit gray image");
    Features features;
    const auto orb = [&] {
      features = initializing && config_.init_feature_factor > 1 ? init_extractor_.extract(gray)
                                                                 : extractor_.extract(gray);
    };
    const auto network = [&](bool then_flow) {
      std::int64_t previous = 0;
      {
        std::lock_guard lock(state_->cache_mutex);
        previous = state_->newest;
      }
      encode(gray, frame_id);
      if (then_flow && previous < frame_id) (void)flow_between(previous, frame_id);
    };
    if (!state_->pool) {
      orb();
      network(false);
      return features;
    }
    std::exception_ptr failed[2];  // ThreadPool tasks must not throw: rethrown here, the extractor's first
    state_->pool->parallel_for(2, [&](std::int64_t task, int) {
      try {
        task == 0 ? orb() : network(true);
      } catch (...) {
        failed[task] = std::current_exception();
      }
    });
    for (const std::exception_ptr& e : failed)
      if (e) std::rethrow_exception(e);
    return features;
  }

  /// Initialization (reading, spec §12): flow reference → current, the 2-px rule on every reference keypoint.
  /// matches12[i1] = i2 or −1; prev_matched[i1] = the matched keypoint's pixel (as SearchForInitialization).
  int initialization_matches(const FrameData& reference, std::int64_t reference_id, const FrameData& current,
                             std::int64_t current_id, std::vector<Vec2f>& prev_matched, std::vector<int>& matches12) {
    if (prev_matched.size() != reference.size()) {
      prev_matched.resize(reference.size());
      for (std::size_t i = 0; i < reference.size(); ++i) prev_matched[i] = reference.keypoint(i).pt;
    }
    matches12.assign(reference.size(), -1);
    {
      std::lock_guard lock(state_->cache_mutex);
      state_->init_reference = reference_id;  // kept until another reference frame is chosen
    }
    const auto flow = flow_between(reference_id, current_id);
    if (!flow) return 0;
    std::vector<int> sources(reference.size());
    for (std::size_t i = 0; i < reference.size(); ++i) sources[i] = static_cast<int>(i);
    int n = 0;
    for (const FlowMatch& m : match(reference, sources, *flow, current)) {
      matches12[static_cast<std::size_t>(m.source)] = m.target;
      prev_matched[static_cast<std::size_t>(m.source)] = current.keypoint(static_cast<std::size_t>(m.target)).pt;
      ++n;
    }
    return n;
  }

  /// Frame-to-frame tracking (paper): the last frame's non-outlier map points, flow last → current.
  std::vector<PointAssociation> track_last_frame(const FrameView& last, const FrameData& current, std::int64_t id,
                                                 const SE3d& /*T_cam_world_predicted*/, const AnyCamera& /*camera*/,
                                                 const Map& map) {
    std::vector<int> sources;
    for (std::size_t i = 0; i < last.map_points->size(); ++i) {
      if (map.valid((*last.map_points)[i]) && !(*last.outlier)[i]) sources.push_back(static_cast<int>(i));
    }
    if (sources.empty()) return {};
    const auto flow = flow_between(last.id, id);
    if (!flow) return {};
    return associations(match(*last.data, sources, *flow, current), *last.map_points);
  }

  /// Frame-to-keyframe localization (paper): the reference keyframe's map points, flow keyframe → current; when the
  /// keyframe's network features are no longer cached, ORB-SLAM3's SearchByBoW (confidence 1).
  std::vector<PointAssociation> track_reference_keyframe(const KeyFrame& reference, const FrameData& current,
                                                         std::int64_t id, const Map& map, const Vocabulary& /*voc*/) {
    note_keyframe(reference.frame_id);
    std::vector<int> sources;
    for (std::size_t i = 0; i < reference.size(); ++i) {
      if (map.valid(reference.map_points[i])) sources.push_back(static_cast<int>(i));
    }
    if (sources.empty()) return {};
    if (const auto flow = flow_between(reference.frame_id, id)) {
      return associations(match(*reference.data, sources, *flow, current), reference.map_points);
    }
    std::vector<char> usable_kf(reference.size(), 0);
    for (const int i : sources) usable_kf[static_cast<std::size_t>(i)] = 1;
    std::vector<PointAssociation> out;
    for (const auto& [i1, i2] : search_by_bow(reference.data->feature_vector, reference.data->features, usable_kf,
                                              current.feature_vector, current.features, {}, config_.reference_ratio,
                                              config_.check_orientation)) {
      out.push_back({i2, reference.map_points[static_cast<std::size_t>(i1)], Vec2f::Ones()});
    }
    return out;
  }

  /// Keyframe pairs for triangulation: when ≤ triangulation_window frames apart (paper), flow from the earlier to
  /// the later keyframe with the 2-px rule, both keypoints without a map point and `accept` true, the confidence
  /// sampled at the earlier keyframe's keypoint; otherwise ORB-SLAM3's SearchForTriangulation (confidence 1).
  std::vector<KeypointPair> triangulation_matches(const KeyFrame& kf1, const KeyFrame& kf2, const Map& map,
                                                  const Vocabulary& /*voc*/,
                                                  const std::function<bool(int, int)>& accept) {
    note_keyframe(kf1.frame_id);
    note_keyframe(kf2.frame_id);
    std::vector<char> usable1(kf1.size()), usable2(kf2.size());
    for (std::size_t i = 0; i < kf1.size(); ++i) usable1[i] = map.valid(kf1.map_points[i]) ? 0 : 1;
    for (std::size_t i = 0; i < kf2.size(); ++i) usable2[i] = map.valid(kf2.map_points[i]) ? 0 : 1;
    std::vector<KeypointPair> out;
    const std::int64_t gap = kf1.frame_id > kf2.frame_id ? kf1.frame_id - kf2.frame_id : kf2.frame_id - kf1.frame_id;
    if (gap <= config_.triangulation_window) {
      // Forward in time, from the earlier keyframe to the later one, as tracking's flows (so the pair of the last
      // tracked step is reused from the memo); indices swapped back into (kf1, kf2) order.
      const bool forward = kf1.frame_id <= kf2.frame_id;
      const KeyFrame& from = forward ? kf1 : kf2;
      const KeyFrame& to = forward ? kf2 : kf1;
      const std::vector<char>& usable_from = forward ? usable1 : usable2;
      const std::vector<char>& usable_to = forward ? usable2 : usable1;
      if (const auto flow = flow_between(from.frame_id, to.frame_id)) {
        std::vector<int> sources;
        std::vector<Vec2f> points;
        for (std::size_t i = 0; i < from.size(); ++i) {
          if (usable_from[i] == 0) continue;
          sources.push_back(static_cast<int>(i));
          points.push_back(from.data->keypoint(i).pt);
        }
        const auto accept_ordered = [&](int i_from, int i_to) {
          return forward ? accept(i_from, i_to) : accept(i_to, i_from);
        };
        for (const FlowMatch& m :
             match_by_flow(sources, points, *flow, to.data->grid, to.data->features.keypoints, config_.match_radius,
                           [&](std::size_t j) { return usable_to[j] != 0; }, accept_ordered)) {
          if (forward) out.push_back({m.source, m.target, m.confidence});
          else out.push_back({m.target, m.source, m.confidence});
        }
        std::sort(out.begin(), out.end(),
                  [](const KeypointPair& a, const KeypointPair& b) { return a.index1 < b.index1; });
        return out;
      }
    }
    for (const auto& [i1, i2] : search_for_triangulation(kf1.data->feature_vector, kf1.data->features, usable1,
                                                         kf2.data->feature_vector, kf2.data->features, usable2, accept,
                                                         false)) {
      out.push_back({i1, i2, Vec2f::Ones()});
    }
    return out;
  }

  /// Whether the network features of frame `id` are cached (tests, diagnostics).
  [[nodiscard]] bool cached(std::int64_t id) const {
    std::lock_guard lock(state_->cache_mutex);
    return state_->cache.contains(id);
  }
  /// Number of frames whose network features are cached.
  [[nodiscard]] std::size_t cache_size() const {
    std::lock_guard lock(state_->cache_mutex);
    return state_->cache.size();
  }
  /// Number of flow fields estimated so far (one per distinct ordered frame pair asked for in a row).
  [[nodiscard]] std::size_t flows_estimated() const {
    std::lock_guard lock(state_->net_mutex);
    return state_->flows;
  }

 private:
  struct State {
    State(std::shared_ptr<Net> n, bool overlap)
        : net(std::move(n)), pool(overlap ? std::make_unique<ThreadPool>(2) : nullptr) {}
    std::shared_ptr<Net> net;
    std::unique_ptr<ThreadPool> pool;  // extract's second thread (overlap_extraction), else null
    mutable std::mutex net_mutex;    // guards net, last_flow*, flows (the Net keeps scratch state)
    mutable std::mutex cache_mutex;  // guards the rest
    std::map<std::int64_t, std::shared_ptr<const NetFeatures>> cache;
    std::set<std::int64_t> keyframes;  // frame ids seen as keyframes
    std::int64_t newest = std::numeric_limits<std::int64_t>::min();
    std::int64_t init_reference = -1;
    std::int64_t last_from = -1, last_to = -1;
    std::shared_ptr<const FlowField> last_flow;
    std::size_t flows = 0;
  };

  static OrbExtractorConfig init_config(const Config& c) {
    OrbExtractorConfig e = c.extractor;
    e.n_features = c.extractor.n_features * std::max(1, c.init_feature_factor);
    return e;
  }

  // The network features of a frame, cached under its id.
  void encode(const cv::Mat& gray, std::int64_t frame_id) {
    const GrayImageView view(gray.data, gray.cols, gray.rows, static_cast<std::ptrdiff_t>(gray.step));
    std::shared_ptr<const NetFeatures> prepared;
    {
      std::lock_guard lock(state_->net_mutex);
      prepared = std::make_shared<const NetFeatures>(state_->net->prepare(view));
    }
    std::lock_guard lock(state_->cache_mutex);
    state_->cache[frame_id] = std::move(prepared);
    state_->newest = std::max(state_->newest, frame_id);
    evict_locked();
  }

  void note_keyframe(std::int64_t frame_id) {
    std::lock_guard lock(state_->cache_mutex);
    if (state_->keyframes.insert(frame_id).second) evict_locked();
  }

  // Keeps the last `recent_frames` frames, the `cached_keyframes` newest keyframes and the initialization reference.
  void evict_locked() {
    State& s = *state_;
    while (s.keyframes.size() > static_cast<std::size_t>(std::max(config_.cached_keyframes, 0))) {
      s.keyframes.erase(s.keyframes.begin());
    }
    for (auto it = s.cache.begin(); it != s.cache.end();) {
      const bool recent = it->first > s.newest - config_.recent_frames;
      if (recent || s.keyframes.contains(it->first) || it->first == s.init_reference) {
        ++it;
      } else {
        it = s.cache.erase(it);
      }
    }
  }

  // The flow from frame `from` to frame `to`, or nothing when either's features are not cached. The last field is
  // memoized (frame-to-keyframe localization after a failed frame-to-frame step often asks for the same pair).
  std::shared_ptr<const FlowField> flow_between(std::int64_t from, std::int64_t to) {
    std::shared_ptr<const NetFeatures> a, b;
    {
      std::lock_guard lock(state_->cache_mutex);
      const auto ia = state_->cache.find(from);
      const auto ib = state_->cache.find(to);
      if (ia == state_->cache.end() || ib == state_->cache.end()) return nullptr;
      a = ia->second;
      b = ib->second;
    }
    std::lock_guard lock(state_->net_mutex);
    if (state_->last_flow && state_->last_from == from && state_->last_to == to) return state_->last_flow;
    auto field = std::make_shared<FlowField>();
    state_->net->estimate(*a, *b, *field);
    ++state_->flows;
    state_->last_from = from;
    state_->last_to = to;
    state_->last_flow = field;
    return field;
  }

  std::vector<FlowMatch> match(const FrameData& source, const std::vector<int>& sources, const FlowField& flow,
                               const FrameData& target) const {
    std::vector<Vec2f> points(sources.size());
    for (std::size_t k = 0; k < sources.size(); ++k) {
      points[k] = source.keypoint(static_cast<std::size_t>(sources[k])).pt;
    }
    return match_by_flow(sources, points, flow, target.grid, target.features.keypoints, config_.match_radius);
  }

  // Map-point associations of flow matches; a map point reached twice keeps its closest match.
  static std::vector<PointAssociation> associations(const std::vector<FlowMatch>& matches,
                                                    const std::vector<MapPointId>& source_points) {
    std::map<MapPointId, const FlowMatch*> best;
    for (const FlowMatch& m : matches) {
      const MapPointId pid = source_points[static_cast<std::size_t>(m.source)];
      auto [it, inserted] = best.emplace(pid, &m);
      if (!inserted && m.distance < it->second->distance) it->second = &m;
    }
    std::vector<PointAssociation> out;
    out.reserve(best.size());
    for (const auto& [pid, m] : best) out.push_back({m->target, pid, m->confidence});
    std::sort(out.begin(), out.end(),
              [](const PointAssociation& x, const PointAssociation& y) { return x.keypoint < y.keypoint; });
    return out;
  }

  Config config_;
  OrbExtractor extractor_;
  OrbExtractor init_extractor_;
  ScaleLevels levels_;
  std::unique_ptr<State> state_;
};

FLOWSLAM_END_NAMESPACE
