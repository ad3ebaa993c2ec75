// SPDX-License-Identifier: BSD-3-Clause
// Tests: Map on hand-built keyframes and points — observations, replacement, descriptors, normals, covisibility, tree.
#include <cmath>
#include <cstddef>
#include <memory>
#include <utility>
#include <vector>

#include <catch2/catch.hpp>

#include "flowslam/features/descriptor.hpp"
#include "flowslam/features/keypoint.hpp"
#include "flowslam/geometry/camera/camera_variant.hpp"
#include "flowslam/geometry/camera/pinhole_radtan.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/map/frame_data.hpp"
#include "flowslam/map/keyframe.hpp"
#include "flowslam/map/map.hpp"
#include "flowslam/map/map_point.hpp"

using flowslam::AnyCamera;
using flowslam::Descriptor;
using flowslam::Features;
using flowslam::FrameData;
using flowslam::KeyFrame;
using flowslam::KeyFrameId;
using flowslam::kNone;
using flowslam::Map;
using flowslam::MapPoint;
using flowslam::MapPointId;
using flowslam::PinholeRadtan;
using flowslam::ScaleLevels;
using flowslam::SE3d;
using flowslam::Vec2f;
using flowslam::Vec3d;

namespace {

const AnyCamera kCamera = PinholeRadtan(640, 480, 320.0, 320.0, 320.0, 240.0);

/// A descriptor whose first `bits` bits are set: hamming(d(a), d(b)) = |a − b|.
Descriptor prefix_descriptor(int bits) {
  Descriptor d;
  for (int i = 0; i < bits; ++i) d.bytes[static_cast<std::size_t>(i / 8)] |= static_cast<std::uint8_t>(1u << (i % 8));
  return d;
}

/// `n` keypoints on a grid, all at `octave`, with zero descriptors.
Features grid_features(int n, int octave = 0) {
  Features f;
  for (int i = 0; i < n; ++i) {
    flowslam::Keypoint kp;
    kp.pt = Vec2f(20.0f + 20.0f * static_cast<float>(i % 30), 20.0f + 20.0f * static_cast<float>(i / 30));
    kp.octave = octave;
    kp.size = 31.0f;
    f.keypoints.push_back(kp);
    f.descriptors.push_back(Descriptor{});
  }
  return f;
}

KeyFrame make_keyframe(const SE3d& T_cam_world, Features features) {
  KeyFrame kf;
  kf.T_cam_world = T_cam_world;
  kf.data = FrameData::make(std::move(features), kCamera);
  return kf;
}

SE3d camera_at(const Vec3d& centre) { return SE3d(flowslam::SO3d(), -centre); }  // identity rotation

/// Builds maps whose covisibility weights are set exactly: each call adds `count` points, each observed once by every
/// keyframe of `kfs` at that keyframe's next free keypoint.
class MapBuilder {
 public:
  explicit MapBuilder(int keypoints_per_kf = 300) : n_(keypoints_per_kf) {}
  Map map;

  KeyFrameId add_keyframe(const Vec3d& centre) {
    const KeyFrameId id = map.add_keyframe(make_keyframe(camera_at(centre), grid_features(n_))).id;
    next_.push_back(0);
    return id;
  }
  std::vector<MapPointId> add_points(const std::vector<KeyFrameId>& kfs, int count) {
    std::vector<MapPointId> ids;
    for (int c = 0; c < count; ++c) {
      const MapPointId pid = map.create_point(Vec3d(0.0, 0.0, 5.0), kfs.front()).id;
      for (const KeyFrameId k : kfs) map.add_observation(pid, k, next_[static_cast<std::size_t>(k)]++);
      ids.push_back(pid);
    }
    return ids;
  }

 private:
  int n_;
  std::vector<int> next_;
};

}  // namespace

TEST_CASE("Map: keyframes and points get consecutive ids, add_keyframe sizes the per-keypoint vectors", "[map]") {
  Map map(3);
  CHECK(map.id() == 3);
  CHECK(map.first_keyframe() == kNone);
  const KeyFrameId k0 = map.add_keyframe(make_keyframe(SE3d(), grid_features(10))).id;
  const KeyFrameId k1 = map.add_keyframe(make_keyframe(SE3d(), grid_features(7))).id;
  CHECK(k0 == 0);
  CHECK(k1 == 1);
  CHECK(map.first_keyframe() == 0);
  CHECK(map.num_keyframes() == 2);
  CHECK(map.keyframe(k1).map_points.size() == 7);
  CHECK(map.keyframe(k1).confidence.size() == 7);
  for (const MapPointId m : map.keyframe(k1).map_points) CHECK(m == kNone);
  const MapPoint& p = map.create_point(Vec3d(1, 2, 3), k1);
  CHECK(p.id == 0);
  CHECK(p.reference_kf == k1);
  CHECK(p.first_kf == k1);
  CHECK(map.create_point(Vec3d::Zero(), k0).id == 1);
  CHECK(map.num_points() == 2);
  CHECK(map.valid(0));
  CHECK_FALSE(map.valid(kNone));
  // FrameData::make: bearings are unit rays through the pixels, undistorted = pixels on an undistorted pinhole.
  const FrameData& d = *map.keyframe(k0).data;
  REQUIRE(d.size() == 10);
  for (std::size_t i = 0; i < d.size(); ++i) {
    CHECK(d.has_bearing(i));
    CHECK(d.bearings[i].norm() == Approx(1.0).margin(1e-12));
    CHECK((d.undistorted[i] - d.pixels[i]).norm() < 1e-6);
    const Vec3d ray = d.bearings[i] / d.bearings[i].z();
    CHECK(ray.x() * 320.0 + 320.0 == Approx(d.pixels[i].x()).margin(1e-9));
    CHECK(ray.y() * 320.0 + 240.0 == Approx(d.pixels[i].y()).margin(1e-9));
  }
}

TEST_CASE("Map: add and erase observations, a point left with <= 2 observations is bad", "[map]") {
  MapBuilder b;
  const KeyFrameId k0 = b.add_keyframe(Vec3d(0, 0, 0));
  const KeyFrameId k1 = b.add_keyframe(Vec3d(1, 0, 0));
  const KeyFrameId k2 = b.add_keyframe(Vec3d(2, 0, 0));
  const KeyFrameId k3 = b.add_keyframe(Vec3d(3, 0, 0));
  Map& map = b.map;
  const MapPointId pid = map.create_point(Vec3d(0, 0, 5), k1).id;
  map.add_observation(pid, k1, 4);
  map.add_observation(pid, k0, 5);
  map.add_observation(pid, k2, 6);
  map.add_observation(pid, k3, 7);
  map.add_observation(pid, k3, 8);  // a second observation in the same keyframe is ignored
  CHECK(map.point(pid).num_observations() == 4);
  CHECK(map.point(pid).index_in(k3) == 7);
  CHECK(map.keyframe(k3).map_points[8] == kNone);
  CHECK(map.keyframe(k1).map_points[4] == pid);
  CHECK(map.point(pid).observed_by(k0));
  CHECK(map.point(pid).index_in(99) == kNone);
  CHECK(map.tracked_points(k1, 4) == 1);
  CHECK(map.tracked_points(k1, 5) == 0);

  // Erasing the reference keyframe's observation hands the reference to the first remaining observer.
  map.erase_observation(pid, k1);
  CHECK(map.keyframe(k1).map_points[4] == kNone);
  CHECK_FALSE(map.point(pid).observed_by(k1));
  CHECK(map.point(pid).reference_kf == k0);
  CHECK(map.point(pid).num_observations() == 3);
  CHECK_FALSE(map.point(pid).bad);
  map.erase_observation(pid, k1);  // not an observer any more: no effect
  CHECK(map.point(pid).num_observations() == 3);

  // 3 → 2 observations: bad, and every remaining keyframe slot is cleared.
  map.erase_observation(pid, k2);
  CHECK(map.point(pid).bad);
  CHECK(map.point(pid).observations.empty());
  CHECK(map.keyframe(k0).map_points[5] == kNone);
  CHECK(map.keyframe(k3).map_points[7] == kNone);
  CHECK_FALSE(map.valid(pid));
  CHECK(map.num_points() == 0);
  CHECK(map.resolve(pid) == kNone);

  // erase_match clears the keyframe's slot only.
  const MapPointId q = b.add_points({k0, k1, k2}, 1).front();
  const int idx = map.point(q).index_in(k2);
  map.erase_match(k2, idx);
  CHECK(map.keyframe(k2).map_points[static_cast<std::size_t>(idx)] == kNone);
  CHECK(map.point(q).observed_by(k2));
  CHECK_FALSE(map.point(q).bad);
}

TEST_CASE("Map: replace moves the observations, adds the counts, and resolve follows replaced_by", "[map]") {
  MapBuilder b;
  const KeyFrameId k0 = b.add_keyframe(Vec3d(0, 0, 0));
  const KeyFrameId k1 = b.add_keyframe(Vec3d(1, 0, 0));
  const KeyFrameId k2 = b.add_keyframe(Vec3d(2, 0, 0));
  const KeyFrameId k3 = b.add_keyframe(Vec3d(3, 0, 0));
  Map& map = b.map;
  const MapPointId p = map.create_point(Vec3d(0, 0, 5), k0).id;
  map.add_observation(p, k0, 10);
  map.add_observation(p, k1, 11);
  map.add_observation(p, k2, 12);
  const MapPointId q = map.create_point(Vec3d(0, 0, 5.1), k2).id;
  map.add_observation(q, k2, 20);  // k2 sees both: p's observation there is dropped
  map.add_observation(q, k3, 21);
  map.point(p).visible = 7;
  map.point(p).found = 5;
  map.point(q).visible = 3;
  map.point(q).found = 2;

  map.replace(p, q);
  const MapPoint& mp = map.point(p);
  const MapPoint& mq = map.point(q);
  CHECK(mp.bad);
  CHECK(mp.replaced_by == q);
  CHECK(mp.observations.empty());
  CHECK_FALSE(mq.bad);
  CHECK(mq.num_observations() == 4);
  CHECK(mq.index_in(k0) == 10);
  CHECK(mq.index_in(k1) == 11);
  CHECK(mq.index_in(k2) == 20);  // q's own observation kept
  CHECK(mq.index_in(k3) == 21);
  CHECK(map.keyframe(k0).map_points[10] == q);
  CHECK(map.keyframe(k1).map_points[11] == q);
  CHECK(map.keyframe(k2).map_points[12] == kNone);
  CHECK(map.keyframe(k2).map_points[20] == q);
  CHECK(mq.visible == 10);
  CHECK(mq.found == 7);
  CHECK(map.resolve(p) == q);
  CHECK(map.resolve(q) == q);

  // A chain p → q → r resolves to r; replacing with itself or with a bad point does nothing.
  const MapPointId r = map.create_point(Vec3d(0, 0, 6), k3).id;
  map.add_observation(r, k3, 30);
  map.add_observation(r, k1, 31);
  map.add_observation(r, k0, 32);
  map.replace(q, r);
  CHECK(map.resolve(p) == r);
  CHECK(map.resolve(q) == r);
  map.replace(r, r);
  CHECK_FALSE(map.point(r).bad);
  map.replace(r, p);
  CHECK_FALSE(map.point(r).bad);
  // k0 and k1 already see r: q's observations there are dropped, not duplicated.
  CHECK(map.point(r).num_observations() == 4);
  CHECK(map.point(r).index_in(k0) == 32);
  CHECK(map.point(r).index_in(k2) == 20);
  CHECK(map.keyframe(k0).map_points[10] == kNone);
}

TEST_CASE("Map: compute_descriptor picks the descriptor with the least median distance to the others", "[map]") {
  // Five observers with descriptors of b set prefix bits: hamming = |b_i − b_j|. With b = {0, 12, 100, 14, 10}:
  // sorted rows and their medians (index (5 − 1)/2 = 2): 0 → [0 10 12 14 100] 12; 12 → [0 2 2 12 88] 2;
  // 100 → 86; 14 → [0 2 4 14 86] 4; 10 → [0 2 4 10 90] 4. The winner (b = 12) is the second observer.
  const std::vector<int> bits = {0, 12, 100, 14, 10};
  Map map;
  std::vector<KeyFrameId> kfs;
  for (std::size_t k = 0; k < bits.size(); ++k) {
    Features f = grid_features(3);
    f.descriptors[1] = prefix_descriptor(bits[k]);
    kfs.push_back(map.add_keyframe(make_keyframe(camera_at(Vec3d(static_cast<double>(k), 0, 0)), std::move(f))).id);
  }
  const MapPointId pid = map.create_point(Vec3d(0, 0, 5), kfs[0]).id;
  for (const KeyFrameId k : kfs) map.add_observation(pid, k, 1);
  map.compute_descriptor(pid);
  CHECK(map.point(pid).descriptor.bytes == prefix_descriptor(12).bytes);

  // Two observers: the median row index is 0, both medians are 0, the first observer wins.
  const MapPointId q = map.create_point(Vec3d(0, 0, 5), kfs[2]).id;
  map.add_observation(q, kfs[3], 1);
  map.add_observation(q, kfs[2], 1);
  map.compute_descriptor(q);
  CHECK(map.point(q).descriptor.bytes == prefix_descriptor(100).bytes);
}

TEST_CASE("Map: update_normal_and_depth — mean viewing direction and the scale-invariance distances", "[map]") {
  const ScaleLevels levels(8, 1.2);
  Map map;
  Features f0 = grid_features(4, 0), f1 = grid_features(4, 0);
  f1.keypoints[2].octave = 3;  // the reference keyframe sees the point at level 3
  const KeyFrameId k0 = map.add_keyframe(make_keyframe(camera_at(Vec3d(0, 0, 0)), std::move(f0))).id;
  const KeyFrameId k1 = map.add_keyframe(make_keyframe(camera_at(Vec3d(2, 0, 0)), std::move(f1))).id;
  const Vec3d P(1, 0.5, 4);
  const MapPointId pid = map.create_point(P, k1).id;
  map.add_observation(pid, k0, 1);
  map.add_observation(pid, k1, 2);
  map.update_normal_and_depth(pid, levels);
  const MapPoint& p = map.point(pid);
  const double dist = (P - Vec3d(2, 0, 0)).norm();
  const double dmax = dist * std::pow(1.2, 3);
  CHECK(p.max_distance == Approx(dmax).epsilon(1e-12));
  CHECK(p.min_distance == Approx(dmax / std::pow(1.2, 7)).epsilon(1e-12));
  const Vec3d expected = 0.5 * ((P - Vec3d(0, 0, 0)).normalized() + (P - Vec3d(2, 0, 0)).normalized());
  CHECK((p.normal - expected).norm() < 1e-12);

  // The reference keyframe no longer observes it: the first observer is used (level 0 there).
  map.add_observation(pid, map.add_keyframe(make_keyframe(camera_at(Vec3d(0, 1, 0)), grid_features(4))).id, 0);
  map.add_observation(pid, map.add_keyframe(make_keyframe(camera_at(Vec3d(0, 2, 0)), grid_features(4))).id, 0);
  map.erase_observation(pid, k1);
  REQUIRE_FALSE(map.point(pid).bad);
  map.update_normal_and_depth(pid, levels);
  CHECK(map.point(pid).reference_kf == k0);
  CHECK(map.point(pid).max_distance == Approx(P.norm()).epsilon(1e-12));
  CHECK(map.point(pid).min_distance == Approx(P.norm() / std::pow(1.2, 7)).epsilon(1e-12));

  // ScaleLevels::predict_level (ORB-SLAM3 PredictScale): ceil(log(dmax / d) / log 1.2), clamped.
  CHECK(levels.predict_level(dmax, dmax) == 0);
  CHECK(levels.predict_level(dmax / 1.2 / 1.2 * 1.0001, dmax) == 2);
  CHECK(levels.predict_level(dmax / 1.2 / 1.2 / 1.0001, dmax) == 3);
  CHECK(levels.predict_level(dmax * 10.0, dmax) == 0);
  CHECK(levels.predict_level(dmax / 1000.0, dmax) == 7);
}

TEST_CASE("Map: update_connections — edges >= 15 shared points, fallback to the strongest, ordering, parent",
          "[map]") {
  MapBuilder b;
  const KeyFrameId k0 = b.add_keyframe(Vec3d(0, 0, 0));
  const KeyFrameId k1 = b.add_keyframe(Vec3d(1, 0, 0));
  Map& map = b.map;
  b.add_points({k0, k1}, 40);
  map.update_connections(k0);
  CHECK(map.keyframe(k0).parent == kNone);  // the first keyframe is the root
  CHECK(map.keyframe(k0).weight(k1) == 40);
  map.update_connections(k1);
  CHECK(map.keyframe(k1).parent == k0);
  CHECK(map.keyframe(k0).children.contains(k1));

  // k2: 20 with k0, 20 with k1. Tie: ordered by id, the parent is the first of the ordering.
  const KeyFrameId k2 = b.add_keyframe(Vec3d(2, 0, 0));
  b.add_points({k1, k2}, 20);
  b.add_points({k0, k2}, 20);
  map.update_connections(k2);
  const KeyFrame& kf2 = map.keyframe(k2);
  REQUIRE(kf2.ordered.size() == 2);
  CHECK(kf2.ordered[0] == std::pair<int, KeyFrameId>(20, k0));
  CHECK(kf2.ordered[1] == std::pair<int, KeyFrameId>(20, k1));
  CHECK(kf2.parent == k0);
  CHECK(map.keyframe(k0).weight(k2) == 20);  // symmetric
  CHECK(map.keyframe(k1).weight(k2) == 20);
  // k0's ordering: (40, k1) before (20, k2).
  REQUIRE(map.keyframe(k0).ordered.size() == 2);
  CHECK(map.keyframe(k0).ordered.front().second == k1);
  CHECK(map.keyframe(k0).best_covisibles(1) == std::vector<KeyFrameId>{k1});
  CHECK(map.keyframe(k0).covisibles_by_weight(21) == std::vector<KeyFrameId>{k1});
  CHECK(map.keyframe(k0).covisibles_by_weight(20) == std::vector<KeyFrameId>{k1, k2});

  // k3: 14 with k1 (below 15), 15 with k2 (exactly the threshold), 5 with k0.
  const KeyFrameId k3 = b.add_keyframe(Vec3d(3, 0, 0));
  b.add_points({k1, k3}, 14);
  b.add_points({k2, k3}, 15);
  b.add_points({k0, k3}, 5);
  map.update_connections(k3);
  CHECK(map.keyframe(k3).connections.size() == 1);
  CHECK(map.keyframe(k3).weight(k2) == 15);
  CHECK(map.keyframe(k3).weight(k1) == 0);
  CHECK(map.keyframe(k1).weight(k3) == 0);
  CHECK(map.keyframe(k2).weight(k3) == 15);
  CHECK(map.keyframe(k3).parent == k2);

  // k4: every weight below 15 → only the strongest edge (8 with k3), added both ways.
  const KeyFrameId k4 = b.add_keyframe(Vec3d(4, 0, 0));
  b.add_points({k0, k4}, 5);
  b.add_points({k3, k4}, 8);
  b.add_points({k2, k4}, 7);
  map.update_connections(k4);
  CHECK(map.keyframe(k4).connections.size() == 1);
  CHECK(map.keyframe(k4).weight(k3) == 8);
  CHECK(map.keyframe(k3).weight(k4) == 8);
  CHECK(map.keyframe(k0).weight(k4) == 0);
  CHECK(map.keyframe(k4).parent == k3);

  // The parent is fixed at the first connection: a later, stronger covisible does not take it over.
  b.add_points({k1, k4}, 30);
  map.update_connections(k4);
  CHECK(map.keyframe(k4).ordered.front() == std::pair<int, KeyFrameId>(30, k1));
  CHECK(map.keyframe(k4).parent == k3);
  CHECK(map.keyframe(k1).weight(k4) == 30);

  // Bad points do not count: 5 of the 40 k0–k1 points go bad, k0's recomputed weight drops to 35 both ways.
  for (MapPointId pid = 0; pid < 5; ++pid) map.set_bad(pid);
  map.update_connections(k0);
  CHECK(map.keyframe(k0).weight(k1) == 35);
  CHECK(map.keyframe(k1).weight(k0) == 35);
  CHECK(map.keyframe(k0).parent == kNone);
  // As ORB-SLAM3's UpdateConnections, a recomputation only adds or updates the other side's edges: k4 dropped its
  // 8-point edge to k3 (below 15 now that k1 is strong), k3 keeps its stale edge to k4 until k3 is recomputed.
  CHECK(map.keyframe(k4).weight(k3) == 0);
  CHECK(map.keyframe(k3).weight(k4) == 8);
  map.update_connections(k3);
  CHECK(map.keyframe(k3).weight(k4) == 0);  // 8 < 15, and k3's strongest is k2 (15)
  CHECK(map.keyframe(k3).weight(k2) == 15);
}

TEST_CASE("Map: set_bad_keyframe re-parents the children and pose_of recovers the erased keyframe", "[map]") {
  // Tree: k0 ← k1 ← {k2, k3}. Weights: k0–k1 20, k0–k2 20, k1–k2 25, k0–k3 30, k1–k3 45, k2–k3 40.
  MapBuilder b;
  const KeyFrameId k0 = b.add_keyframe(Vec3d(0, 0, 0));
  const KeyFrameId k1 = b.add_keyframe(Vec3d(1, 0, 0));
  Map& map = b.map;
  b.add_points({k0, k1}, 20);
  map.update_connections(k1);
  const KeyFrameId k2 = b.add_keyframe(Vec3d(2, 0, 0));
  b.add_points({k0, k2}, 20);
  const auto shared12 = b.add_points({k1, k2}, 25);
  map.update_connections(k2);
  const KeyFrameId k3 = b.add_keyframe(Vec3d(3, 0, 0));
  b.add_points({k0, k3}, 30);
  b.add_points({k1, k3}, 45);
  b.add_points({k2, k3}, 40);
  const auto shared0123 = b.add_points({k0, k1, k2, k3}, 1);
  map.update_connections(k3);
  map.keyframe(k1).T_cam_world = SE3d(flowslam::SO3d::exp(Vec3d(0.1, -0.2, 0.3)), Vec3d(0.5, -1.0, 0.25));
  REQUIRE(map.keyframe(k1).parent == k0);
  REQUIRE(map.keyframe(k2).parent == k1);
  REQUIRE(map.keyframe(k3).parent == k1);
  const SE3d T_k1 = map.keyframe(k1).T_cam_world;

  map.set_bad_keyframe(k0);  // the first keyframe is never erased
  CHECK_FALSE(map.keyframe(k0).bad);

  map.set_bad_keyframe(k1);
  CHECK(map.keyframe(k1).bad);
  CHECK(map.num_keyframes() == 3);
  CHECK(map.good_keyframes() == std::vector<KeyFrameId>{k0, k2, k3});
  // Candidates start as {k0}: k3–k0 (30) beats k2–k0 (20), so k3 → k0; then k2's best candidate is k3 (40).
  CHECK(map.keyframe(k3).parent == k0);
  CHECK(map.keyframe(k2).parent == k3);
  CHECK(map.keyframe(k0).children == std::set<KeyFrameId>{k3});
  CHECK(map.keyframe(k3).children.contains(k2));
  CHECK(map.keyframe(k1).children.empty());
  // Its edges and observations are gone; a point left with 1 observer went bad, a 4-observer point survives.
  CHECK(map.keyframe(k0).weight(k1) == 0);
  CHECK(map.keyframe(k2).weight(k1) == 0);
  CHECK(map.keyframe(k1).connections.empty());
  CHECK(map.point(shared12.front()).bad);
  CHECK_FALSE(map.point(shared0123.front()).bad);
  CHECK_FALSE(map.point(shared0123.front()).observed_by(k1));
  CHECK(map.point(shared0123.front()).num_observations() == 3);
  for (const MapPointId m : map.keyframe(k1).map_points) CHECK(m == kNone);

  // pose_of: exact while the parent is unchanged, and it follows a later correction of the parent.
  CHECK((map.pose_of(k1).matrix() - T_k1.matrix()).norm() < 1e-12);
  const SE3d T_cam1_cam0 = T_k1 * map.keyframe(k0).T_cam_world.inverse();
  map.keyframe(k0).T_cam_world = SE3d(flowslam::SO3d::exp(Vec3d(0.0, 0.05, 0.0)), Vec3d(0.3, 0.0, 0.0));
  CHECK((map.pose_of(k1).matrix() - (T_cam1_cam0 * map.keyframe(k0).T_cam_world).matrix()).norm() < 1e-12);
  CHECK((map.pose_of(k2).matrix() - map.keyframe(k2).T_cam_world.matrix()).norm() == 0.0);

  // A chain of erased keyframes: k2 (parent k3), then k3 (parent k0, no child left): k2's pose goes through k3.
  const SE3d T_k2 = map.keyframe(k2).T_cam_world;
  map.set_bad_keyframe(k2);
  CHECK(map.keyframe(k3).children.empty());
  map.set_bad_keyframe(k3);
  CHECK(map.keyframe(k0).children.empty());
  CHECK(map.good_keyframes() == std::vector<KeyFrameId>{k0});
  CHECK((map.pose_of(k2).matrix() - T_k2.matrix()).norm() < 1e-12);
  const SE3d T_cam2_cam0 = T_k2 * map.keyframe(k0).T_cam_world.inverse();
  map.keyframe(k0).T_cam_world = SE3d(flowslam::SO3d::exp(Vec3d(0.02, 0.0, -0.1)), Vec3d(0.0, 0.4, 0.1));
  CHECK((map.pose_of(k2).matrix() - (T_cam2_cam0 * map.keyframe(k0).T_cam_world).matrix()).norm() < 1e-12);
  CHECK((map.pose_of(k2).matrix() - T_k2.matrix()).norm() > 0.1);
}

TEST_CASE("Map: median_depth (lower median of the keyframe's point depths) and tracked_points", "[map]") {
  Map map;
  const SE3d T_cam_world = camera_at(Vec3d(0, 0, -1));  // depth = world z + 1
  const KeyFrameId k = map.add_keyframe(make_keyframe(T_cam_world, grid_features(10))).id;
  const KeyFrameId k2 = map.add_keyframe(make_keyframe(SE3d(), grid_features(10))).id;
  const KeyFrameId k3 = map.add_keyframe(make_keyframe(SE3d(), grid_features(10))).id;
  CHECK(map.median_depth(k) == -1.0);  // no points
  const std::vector<double> world_z = {5.0, 1.0, 3.0, 2.0, 4.0, 6.0};  // depths 6 2 4 3 5 7 → sorted 2 3 4 5 6 7
  std::vector<MapPointId> ids;
  for (std::size_t i = 0; i < world_z.size(); ++i) {
    const MapPointId pid = map.create_point(Vec3d(0.1, 0.2, world_z[i]), k).id;
    map.add_observation(pid, k, static_cast<int>(i));
    map.add_observation(pid, k2, static_cast<int>(i));
    if (i < 2) map.add_observation(pid, k3, static_cast<int>(i));
    ids.push_back(pid);
  }
  CHECK(map.median_depth(k) == Approx(4.0).epsilon(1e-12));  // index (6 − 1)/2 = 2
  CHECK(map.tracked_points(k, 1) == 6);
  CHECK(map.tracked_points(k, 2) == 6);
  CHECK(map.tracked_points(k, 3) == 2);
  CHECK(map.tracked_points(k, 4) == 0);
  map.set_bad(ids[2]);  // depth 4 gone: 2 3 5 6 7 → 5
  CHECK(map.median_depth(k) == Approx(5.0).epsilon(1e-12));
  CHECK(map.tracked_points(k, 1) == 5);
  CHECK(map.num_points() == 5);
}
