// SPDX-License-Identifier: BSD-3-Clause
// flowslam/map: one map — keyframes, map points, covisibility graph, spanning tree (ORB-SLAM3 Map, spec §4).
#pragma once

#include <algorithm>
#include <cstdint>
#include <deque>
#include <limits>
#include <set>
#include <unordered_set>
#include <utility>
#include <vector>

#include "flowslam/core/error.hpp"
#include "flowslam/map/keyframe.hpp"
#include "flowslam/map/keyframe_database.hpp"
#include "flowslam/map/map_point.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// ORB-SLAM3's covisibility edge threshold: keyframes sharing ≥ 15 points are connected (spec §4.2).
inline constexpr int kCovisibilityMinWeight = 15;

/// Keyframes and points live in deques indexed by id (references stay valid as the map grows); erased entities
/// are flagged `bad` and kept, so ids never dangle. The first keyframe is never erased and is fixed in every BA.
/// Not synchronized: the pipeline guards a map with its own mutex.
class Map {
 public:
  explicit Map(int id = 0) : id_(id) {}

  [[nodiscard]] int id() const noexcept { return id_; }
  [[nodiscard]] KeyFrame& keyframe(KeyFrameId id) { return keyframes_.at(static_cast<std::size_t>(id)); }
  [[nodiscard]] const KeyFrame& keyframe(KeyFrameId id) const { return keyframes_.at(static_cast<std::size_t>(id)); }
  [[nodiscard]] MapPoint& point(MapPointId id) { return points_.at(static_cast<std::size_t>(id)); }
  [[nodiscard]] const MapPoint& point(MapPointId id) const { return points_.at(static_cast<std::size_t>(id)); }
  [[nodiscard]] const std::deque<KeyFrame>& keyframes() const noexcept { return keyframes_; }
  [[nodiscard]] const std::deque<MapPoint>& points() const noexcept { return points_; }
  [[nodiscard]] KeyFrameId first_keyframe() const noexcept { return keyframes_.empty() ? kNone : 0; }
  [[nodiscard]] std::size_t num_keyframes() const noexcept { return num_good_keyframes_; }
  [[nodiscard]] std::size_t num_points() const {
    return static_cast<std::size_t>(std::count_if(points_.begin(), points_.end(), [](const MapPoint& p) { return !p.bad; }));
  }
  /// Ids of the keyframes not erased, increasing.
  [[nodiscard]] std::vector<KeyFrameId> good_keyframes() const {
    std::vector<KeyFrameId> out;
    for (const KeyFrame& kf : keyframes_) {
      if (!kf.bad) out.push_back(kf.id);
    }
    return out;
  }
  /// The map's bag-of-words index (relocalization; loop detection later).
  [[nodiscard]] KeyFrameDatabase& database() noexcept { return database_; }
  [[nodiscard]] const KeyFrameDatabase& database() const noexcept { return database_; }

  /// A map point id is usable when it names a point that is not bad.
  [[nodiscard]] bool valid(MapPointId id) const { return id >= 0 && !point(id).bad; }
  /// Per keypoint of `kf`: 1 where it observes a valid point (the `usable` masks of SearchByBoW).
  [[nodiscard]] std::vector<char> valid_mask(const KeyFrame& kf) const {
    std::vector<char> mask(kf.size(), 0);
    for (std::size_t i = 0; i < kf.size(); ++i) mask[i] = valid(kf.map_points[i]) ? 1 : 0;
    return mask;
  }
  /// The valid points observed by the keyframes `kfs` (erased keyframes skipped), each once, in first-seen order.
  [[nodiscard]] std::vector<MapPointId> unique_points(const std::vector<KeyFrameId>& kfs) const {
    std::vector<MapPointId> out;
    std::unordered_set<MapPointId> seen;
    for (const KeyFrameId k : kfs) {
      if (keyframe(k).bad) continue;
      for (const MapPointId pid : keyframe(k).map_points) {
        if (valid(pid) && seen.insert(pid).second) out.push_back(pid);
      }
    }
    return out;
  }

  KeyFrame& add_keyframe(KeyFrame kf) {
    kf.id = static_cast<KeyFrameId>(keyframes_.size());
    if (kf.map_points.size() != kf.data->size()) kf.map_points.assign(kf.data->size(), kNone);
    if (kf.confidence.size() != kf.data->size()) kf.confidence.assign(kf.data->size(), Vec2f::Ones());
    keyframes_.push_back(std::move(kf));
    ++num_good_keyframes_;
    return keyframes_.back();
  }

  MapPoint& create_point(const Vec3d& p_world, KeyFrameId reference) {
    MapPoint p;
    p.id = static_cast<MapPointId>(points_.size());
    p.p_world = p_world;
    p.reference_kf = reference;
    p.first_kf = reference;
    points_.push_back(p);
    return points_.back();
  }

  void add_observation(MapPointId pid, KeyFrameId kid, int index) {
    MapPoint& p = point(pid);
    KeyFrame& kf = keyframe(kid);
    if (p.observations.contains(kid)) return;
    p.observations[kid] = index;
    kf.map_points[static_cast<std::size_t>(index)] = pid;
  }

  /// Removes the observation; a point left with ≤ 2 observations is set bad (ORB-SLAM3 EraseObservation).
  void erase_observation(MapPointId pid, KeyFrameId kid) {
    MapPoint& p = point(pid);
    const auto it = p.observations.find(kid);
    if (it == p.observations.end()) return;
    KeyFrame& kf = keyframe(kid);
    if (kf.map_points[static_cast<std::size_t>(it->second)] == pid) kf.map_points[static_cast<std::size_t>(it->second)] = kNone;
    p.observations.erase(it);
    if (p.reference_kf == kid && !p.observations.empty()) p.reference_kf = p.observations.begin()->first;
    if (p.num_observations() <= 2) set_bad(pid);
  }

  /// Erases the keyframe's match of keypoint `index` only (the point's observation of it stays untouched).
  void erase_match(KeyFrameId kid, int index) { keyframe(kid).map_points[static_cast<std::size_t>(index)] = kNone; }

  void set_bad(MapPointId pid) {
    MapPoint& p = point(pid);
    if (p.bad) return;
    p.bad = true;
    for (const auto& [kid, idx] : p.observations) {
      KeyFrame& kf = keyframe(kid);
      if (kf.map_points[static_cast<std::size_t>(idx)] == pid) kf.map_points[static_cast<std::size_t>(idx)] = kNone;
    }
    p.observations.clear();
  }

  /// Moves every observation of `pid` to `by` (unless `by` is already seen in that keyframe), adds the visible and
  /// found counts, and sets `pid` bad with replaced_by = by (ORB-SLAM3 MapPoint::Replace). The caller recomputes
  /// by's descriptor.
  void replace(MapPointId pid, MapPointId by) {
    if (pid == by || pid < 0 || by < 0) return;
    MapPoint& p = point(pid);
    MapPoint& q = point(by);
    if (p.bad || q.bad) return;
    const auto obs = p.observations;
    p.observations.clear();
    p.bad = true;
    p.replaced_by = by;
    for (const auto& [kid, idx] : obs) {
      KeyFrame& kf = keyframe(kid);
      if (!q.observations.contains(kid)) {
        kf.map_points[static_cast<std::size_t>(idx)] = by;
        q.observations[kid] = idx;
      } else if (kf.map_points[static_cast<std::size_t>(idx)] == pid) {
        kf.map_points[static_cast<std::size_t>(idx)] = kNone;
      }
    }
    q.found += p.found;
    q.visible += p.visible;
  }

  /// Follows replaced_by to the surviving point (kNone when it ends at a bad point).
  [[nodiscard]] MapPointId resolve(MapPointId pid) const {
    for (int hops = 0; pid >= 0 && hops < 64; ++hops) {
      const MapPoint& p = point(pid);
      if (!p.bad) return pid;
      pid = p.replaced_by;
    }
    return kNone;
  }

  /// ORB-SLAM3 ComputeDistinctiveDescriptors: the observed descriptor with the least median distance to the others.
  void compute_descriptor(MapPointId pid) {
    MapPoint& p = point(pid);
    if (p.bad || p.observations.empty()) return;
    std::vector<const Descriptor*> descs;
    for (const auto& [kid, idx] : p.observations) {
      const KeyFrame& kf = keyframe(kid);
      if (!kf.bad) descs.push_back(&kf.data->features.descriptors[static_cast<std::size_t>(idx)]);
    }
    if (descs.empty()) return;
    const std::size_t n = descs.size();
    std::vector<int> dist(n * n, 0);
    for (std::size_t i = 0; i < n; ++i) {
      for (std::size_t j = i + 1; j < n; ++j) {
        dist[i * n + j] = dist[j * n + i] = hamming_distance(*descs[i], *descs[j]);
      }
    }
    int best_median = std::numeric_limits<int>::max();
    std::size_t best = 0;
    std::vector<int> row(n);
    for (std::size_t i = 0; i < n; ++i) {
      std::copy(dist.begin() + static_cast<std::ptrdiff_t>(i * n), dist.begin() + static_cast<std::ptrdiff_t>((i + 1) * n), row.begin());
      std::sort(row.begin(), row.end());
      const int median = row[(n - 1) / 2];  // ORB-SLAM3: vDists[0.5 * (N − 1)]
      if (median < best_median) {
        best_median = median;
        best = i;
      }
    }
    p.descriptor = *descs[best];
  }

  /// ORB-SLAM3 UpdateNormalAndDepth: mean viewing direction and the scale-invariance distances from the reference
  /// keyframe (dmax = |P − C_ref| · s(level), dmin = dmax / s(n − 1)).
  void update_normal_and_depth(MapPointId pid, const ScaleLevels& levels) {
    MapPoint& p = point(pid);
    if (p.bad || p.observations.empty()) return;
    Vec3d normal = Vec3d::Zero();
    int n = 0;
    for (const auto& [kid, idx] : p.observations) {
      const Vec3d d = p.p_world - keyframe(kid).camera_center();
      if (d.norm() > 0.0) normal += d.normalized();
      ++n;
    }
    KeyFrameId ref = p.reference_kf;
    if (!p.observations.contains(ref)) ref = p.observations.begin()->first;
    const KeyFrame& rkf = keyframe(ref);
    const double dist = (p.p_world - rkf.camera_center()).norm();
    const int level = rkf.data->octave(static_cast<std::size_t>(p.observations.at(ref)));
    p.max_distance = dist * levels.s(level);
    p.min_distance = p.max_distance / levels.s(levels.n_levels - 1);
    p.normal = n > 0 ? Vec3d(normal / n) : Vec3d::Zero();
  }

  /// ORB-SLAM3 UpdateConnections: covisibility weights from shared points; edges ≥ 15 (or only the strongest when
  /// none reaches 15); on the first connection the strongest becomes the spanning-tree parent.
  void update_connections(KeyFrameId kid) {
    KeyFrame& kf = keyframe(kid);
    std::map<KeyFrameId, int> counter;
    for (const MapPointId pid : kf.map_points) {
      if (pid < 0 || point(pid).bad) continue;
      for (const auto& [other, idx] : point(pid).observations) {
        if (other != kid && !keyframe(other).bad) ++counter[other];
      }
    }
    if (counter.empty()) return;
    int max_weight = 0;
    KeyFrameId max_kf = kNone;
    std::vector<std::pair<int, KeyFrameId>> pairs;
    for (const auto& [other, w] : counter) {
      if (w > max_weight) {
        max_weight = w;
        max_kf = other;
      }
      if (w >= kCovisibilityMinWeight) {
        pairs.emplace_back(w, other);
        add_connection(other, kid, w);
      }
    }
    if (pairs.empty()) {
      pairs.emplace_back(max_weight, max_kf);
      add_connection(max_kf, kid, max_weight);
    }
    kf.connections.clear();
    for (const auto& [w, other] : pairs) kf.connections[other] = w;
    sort_connections(kf);
    if (kf.first_connection && kid != first_keyframe()) {
      kf.parent = kf.ordered.front().second;
      keyframe(kf.parent).children.insert(kid);
      kf.first_connection = false;
    }
  }

  /// Erases a keyframe (ORB-SLAM3 KeyFrame::SetBadFlag): removes its connections and observations and re-parents its
  /// children to the candidate they share the most points with (spec §4.2). The first keyframe is never erased.
  void set_bad_keyframe(KeyFrameId kid) {
    if (kid == first_keyframe()) return;
    KeyFrame& kf = keyframe(kid);
    if (kf.bad) return;
    for (const auto& [other, w] : kf.connections) erase_connection(other, kid);
    for (std::size_t i = 0; i < kf.map_points.size(); ++i) {
      if (kf.map_points[i] >= 0) erase_observation(kf.map_points[i], kid);
    }
    kf.connections.clear();
    kf.ordered.clear();

    std::set<KeyFrameId> candidates;
    if (kf.parent >= 0) candidates.insert(kf.parent);
    std::set<KeyFrameId> children = kf.children;
    while (!children.empty()) {
      int best_w = -1;
      KeyFrameId best_child = kNone, best_parent = kNone;
      for (const KeyFrameId c : children) {
        const KeyFrame& child = keyframe(c);
        if (child.bad) continue;
        for (const auto& [w, other] : child.ordered) {
          if (candidates.contains(other) && w > best_w) {
            best_w = w;
            best_child = c;
            best_parent = other;
          }
        }
      }
      if (best_child == kNone) break;
      keyframe(best_child).parent = best_parent;
      keyframe(best_parent).children.insert(best_child);
      candidates.insert(best_child);
      children.erase(best_child);
    }
    for (const KeyFrameId c : children) {
      if (kf.parent >= 0) {
        keyframe(c).parent = kf.parent;
        keyframe(kf.parent).children.insert(c);
      }
    }
    if (kf.parent >= 0) {
      keyframe(kf.parent).children.erase(kid);
      kf.T_cam_parent = kf.T_cam_world * keyframe(kf.parent).T_cam_world.inverse();
    }
    kf.children.clear();
    database_.erase(kf);
    kf.bad = true;
    --num_good_keyframes_;
  }

  /// World-to-camera pose of a keyframe, recovered through the parent chain when it was erased (spec §10).
  [[nodiscard]] SE3d pose_of(KeyFrameId kid) const {
    SE3d T_cam_ref;  // identity
    for (int hops = 0; hops < 100000; ++hops) {
      const KeyFrame& kf = keyframe(kid);
      if (!kf.bad || kf.parent < 0) return T_cam_ref * kf.T_cam_world;
      T_cam_ref = T_cam_ref * kf.T_cam_parent;
      kid = kf.parent;
    }
    return keyframe(kid).T_cam_world;
  }

  /// ORB-SLAM3 ComputeSceneMedianDepth(2): the median camera-frame depth of the keyframe's points.
  [[nodiscard]] double median_depth(KeyFrameId kid) const {
    const KeyFrame& kf = keyframe(kid);
    std::vector<double> z;
    for (const MapPointId pid : kf.map_points) {
      if (pid >= 0 && !point(pid).bad) z.push_back((kf.T_cam_world * point(pid).p_world).z());
    }
    if (z.empty()) return -1.0;
    std::sort(z.begin(), z.end());
    return z[(z.size() - 1) / 2];
  }

  /// ORB-SLAM3 TrackedMapPoints(minObs): the keyframe's points with at least min_obs observations.
  [[nodiscard]] int tracked_points(KeyFrameId kid, int min_obs) const {
    int n = 0;
    for (const MapPointId pid : keyframe(kid).map_points) {
      if (pid >= 0 && !point(pid).bad && point(pid).num_observations() >= min_obs) ++n;
    }
    return n;
  }

 private:
  void add_connection(KeyFrameId kid, KeyFrameId other, int w) {
    KeyFrame& kf = keyframe(kid);
    kf.connections[other] = w;
    sort_connections(kf);
  }
  void erase_connection(KeyFrameId kid, KeyFrameId other) {
    KeyFrame& kf = keyframe(kid);
    if (kf.connections.erase(other) > 0) sort_connections(kf);
  }
  static void sort_connections(KeyFrame& kf) {
    kf.ordered.clear();
    for (const auto& [other, w] : kf.connections) kf.ordered.emplace_back(w, other);
    std::sort(kf.ordered.begin(), kf.ordered.end(),
              [](const auto& a, const auto& b) { return a.first != b.first ? a.first > b.first : a.second < b.second; });
  }

  int id_ = 0;
  std::deque<KeyFrame> keyframes_;
  std::deque<MapPoint> points_;
  std::size_t num_good_keyframes_ = 0;
  KeyFrameDatabase database_;
};

FLOWSLAM_END_NAMESPACE
