// SPDX-License-Identifier: BSD-3-Clause
// Tests: FlowAssociation's 2-px nearest-keypoint rule, one-to-one, confidence propagation, its FrontendPolicy calls
// (a scripted flow estimator), the triangulation window fallback, the features cache, and the two flow weightings.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <functional>
#include <filesystem>
#include <memory>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "flowslam/features/vocabulary.hpp"
#include "flowslam/flow/dis_flow.hpp"
#include "flowslam/frontend/flow_association.hpp"
#include "flowslam/geometry/camera/pinhole_radtan.hpp"
#include "flowslam/pipeline/optimization.hpp"
#include "flowslam/pipeline/weighting.hpp"

using namespace flowslam;

namespace {

/// A constant flow field (dx, dy) with per-axis confidence (c_x(x, y), c_y(x, y)) = (x / w, y / h).
FlowField constant_flow(int w, int h, float dx, float dy, bool ramp_confidence = true) {
  FlowField f;
  f.resize(w, h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x);
      f.flow[i] = dx;
      f.flow[f.plane() + i] = dy;
      f.confidence[i] = ramp_confidence ? static_cast<float>(x) / static_cast<float>(w) : 1.0f;
      f.confidence[f.plane() + i] = ramp_confidence ? static_cast<float>(y) / static_cast<float>(h) : 1.0f;
    }
  }
  return f;
}

std::vector<Keypoint> keypoints_at(const std::vector<Vec2f>& pts) {
  std::vector<Keypoint> kps(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) kps[i].pt = pts[i];
  return kps;
}

struct Target {
  std::vector<Keypoint> keypoints;
  FeatureGrid grid;
  explicit Target(const std::vector<Vec2f>& pts)
      : keypoints(keypoints_at(pts)), grid(ImageBounds::from_size(640, 480), keypoints) {}
};

/// A flow estimator whose "network" knows the integer shift of every frame: frame k (in prepare order) is the
/// base texture shifted by shifts[k]; the flow a → b is shifts[b] − shifts[a], confidence (0.8, 0.6).
struct ScriptedFlow {
  struct FrameFeatures {
    int index = -1;
    int width = 0, height = 0;
  };
  std::shared_ptr<std::vector<Vec2f>> shifts = std::make_shared<std::vector<Vec2f>>();
  int prepared = 0;
  int estimated = 0;

  FrameFeatures prepare(const GrayImageView& gray) { return {prepared++, gray.width, gray.height}; }
  FlowField estimate(const FrameFeatures& a, const FrameFeatures& b) {
    FlowField f;
    estimate(a, b, f);
    return f;
  }
  void estimate(const FrameFeatures& a, const FrameFeatures& b, FlowField& out) {
    ++estimated;
    const Vec2f d = (*shifts)[static_cast<std::size_t>(b.index)] - (*shifts)[static_cast<std::size_t>(a.index)];
    out = constant_flow(a.width, a.height, d.x(), d.y(), false);
    std::fill(out.confidence.begin(), out.confidence.begin() + static_cast<std::ptrdiff_t>(out.plane()), 0.8f);
    std::fill(out.confidence.begin() + static_cast<std::ptrdiff_t>(out.plane()), out.confidence.end(), 0.6f);
  }
};
static_assert(FlowEstimator<ScriptedFlow>);
static_assert(FrontendPolicy<FlowAssociation<ScriptedFlow>>);
static_assert(FrontendPolicy<FlowAssociation<DisFlow>>);
static_assert(FlowAssociation<DisFlow>::kLearnedAssociation);

/// A blurred random texture, 720×560, from which 640×480 crops are taken (so shifted frames have the same corners).
cv::Mat base_texture() {
  static const cv::Mat tex = [] {
    cv::Mat t(560, 720, CV_8UC1);
    cv::RNG rng(7);
    rng.fill(t, cv::RNG::UNIFORM, 0, 256);
    cv::GaussianBlur(t, t, cv::Size(0, 0), 2.0);
    cv::normalize(t, t, 0, 255, cv::NORM_MINMAX);
    return t;
  }();
  return tex;
}
/// The frame whose pixel (x, y) shows texture (x + 40 − s_x, y + 40 − s_y): content moves by +s.
cv::Mat shifted_frame(const Vec2f& s) {
  return base_texture()(cv::Rect(40 - static_cast<int>(s.x()), 40 - static_cast<int>(s.y()), 640, 480)).clone();
}

AnyCamera test_camera() { return AnyCamera(PinholeRadtan(640, 480, 500.0, 500.0, 320.0, 240.0)); }

const Vocabulary& vocabulary() {
  static const Vocabulary voc = Vocabulary::load_binary(
      (std::filesystem::path(FLOWSLAM_SOURCE_DIR) / "models" / "vocabulary" / "flowslam_orb_k10_L5.bin").string());
  return voc;
}

/// The default settings with extract on one thread (the estimator's call counts below assume no overlap).
FlowAssociationConfig one_thread() {
  FlowAssociationConfig c;
  c.overlap_extraction = false;
  return c;
}

/// A FlowAssociation<ScriptedFlow> that has extracted frames 0 … n−1 shifted by `shifts` (frame ids 0 … n−1).
struct Scripted {
  ScriptedFlow net;
  std::unique_ptr<FlowAssociation<ScriptedFlow>> frontend;
  std::vector<std::shared_ptr<FrameData>> frames;

  explicit Scripted(const std::vector<Vec2f>& shifts, FlowAssociationConfig config = one_thread()) {
    *net.shifts = shifts;
    auto owned = std::make_shared<ScriptedFlow>(net);
    frontend = std::make_unique<FlowAssociation<ScriptedFlow>>(owned, config);
    for (std::size_t k = 0; k < shifts.size(); ++k) {
      frames.push_back(FrameData::make(
          frontend->extract(shifted_frame(shifts[k]), static_cast<std::int64_t>(k), false), test_camera()));
    }
  }
  ScriptedFlow& estimator() { return frontend->net(); }
};

/// Keypoint of `b` at a + d (within 0.01 px), or −1.
int keypoint_near(const FrameData& b, const Vec2f& p) {
  for (std::size_t j = 0; j < b.size(); ++j) {
    if ((b.keypoint(j).pt - p).norm() < 0.01f) return static_cast<int>(j);
  }
  return -1;
}

}  // namespace

TEST_CASE("match_by_flow: the closest keypoint within 2 px of keypoint + flow, else not visible", "[frontend][flow]") {
  const FlowField flow = constant_flow(640, 480, 3.5f, -1.25f);
  // Source k predicts at (100k + 3.5, 100 − 1.25) = (100k + 3.5, 98.75).
  const std::vector<Vec2f> src_pts{{100.0f, 100.0f}, {200.0f, 100.0f}, {300.0f, 100.0f}, {400.0f, 100.0f},
                                   {500.0f, 100.0f}, {600.0f, 100.0f}};
  const std::vector<int> sources{0, 1, 2, 3, 4, 5};
  const Target target({
      {103.5f + 1.0f, 98.75f},         // 0: 1.0 px from source 0's prediction → match
      {203.5f + 2.5f, 98.75f},         // 1: 2.5 px from source 1's → not visible
      {303.5f + 1.5f, 98.75f},         // 2: 1.5 px from source 2's …
      {303.5f, 98.75f - 0.5f},         // 3: … 0.5 px: the closer wins
      {403.5f + 1.6f, 98.75f + 1.6f},  // 4: inside the 2-px square but 2.26 px away → not visible (Euclidean)
      {503.5f + 1.99f, 98.75f},        // 5: 1.99 px → match (closer than 2 px)
      {603.5f + 2.0f, 98.75f},         // 6: exactly 2 px → not visible (strict, as GetFeaturesInArea)
  });
  const auto m = match_by_flow(sources, src_pts, flow, target.grid, target.keypoints, 2.0f);
  REQUIRE(m.size() == 3);
  CHECK(m[0].source == 0);
  CHECK(m[0].target == 0);
  CHECK(m[0].distance == Approx(1.0f));
  CHECK(m[0].predicted.isApprox(Vec2f(103.5f, 98.75f)));
  CHECK(m[1].source == 2);
  CHECK(m[1].target == 3);
  CHECK(m[1].distance == Approx(0.5f));
  CHECK(m[2].source == 4);
  CHECK(m[2].target == 5);
  // A larger radius finds source 1's, 3's and 5's keypoints too.
  const auto wide = match_by_flow(sources, src_pts, flow, target.grid, target.keypoints, 3.0f);
  CHECK(wide.size() == 6);
}

TEST_CASE("match_by_flow is one-to-one: the closest prediction keeps a keypoint, the others are not visible",
          "[frontend][flow]") {
  const FlowField flow = constant_flow(640, 480, 0.0f, 0.0f);
  // Sources 0 and 1 both predict next to keypoint 0; source 1 is closer. Keypoint 1 is 1.9 px from source 0 but
  // source 0 is not re-assigned to it. Sources 2 and 3 are equally close to keypoint 2: the lower index keeps it.
  const std::vector<Vec2f> src_pts{{50.0f, 50.0f}, {51.0f, 50.0f}, {200.0f, 199.0f}, {200.0f, 201.0f}};
  const std::vector<int> sources{0, 1, 2, 3};
  const Target target({{51.2f, 50.0f}, {50.0f, 48.1f}, {200.0f, 200.0f}});
  const auto m = match_by_flow(sources, src_pts, flow, target.grid, target.keypoints, 2.0f);
  REQUIRE(m.size() == 2);
  CHECK(m[0].source == 1);
  CHECK(m[0].target == 0);
  CHECK(m[0].distance == Approx(0.2f));
  CHECK(m[1].source == 2);  // the tie at 1 px: the lower source index
  CHECK(m[1].target == 2);
  // Source 0's closest keypoint (keypoint 0, 1.2 px) went to source 1; keypoint 1 (1.9 px) stays unmatched.
  // Without source 1, source 0 gets keypoint 0.
  const std::vector<Vec2f> alone_pts{src_pts[0]};
  const std::vector<int> alone{0};
  const auto m0 = match_by_flow(alone, alone_pts, flow, target.grid, target.keypoints, 2.0f);
  REQUIRE(m0.size() == 1);
  CHECK(m0[0].target == 0);
  CHECK(m0[0].distance == Approx(1.2f));
}

TEST_CASE("match_by_flow: the confidence is the flow's at the source keypoint, usable and accept filter",
          "[frontend][flow]") {
  // Confidence ramps (x / 640, y / 480); the flow moves by (+100, +50), so source and target confidences differ.
  const FlowField flow = constant_flow(640, 480, 100.0f, 50.0f);
  const std::vector<Vec2f> src_pts{{64.0f, 48.0f}, {320.5f, 240.25f}, {600.0f, 100.0f}, {10.0f, 10.0f}};
  const std::vector<int> sources{7, 8, 9, 10};  // arbitrary source indices are reported back
  const Target target({{164.0f, 98.0f}, {420.5f, 290.25f}, {110.0f, 60.0f}, {111.0f, 60.0f}});
  const auto m = match_by_flow(sources, src_pts, flow, target.grid, target.keypoints, 2.0f);
  // Source 9 predicts at x = 700, outside the image: not visible.
  REQUIRE(m.size() == 3);
  CHECK(m[0].source == 7);
  CHECK(m[0].confidence.x() == Approx(64.0f / 640.0f));
  CHECK(m[0].confidence.y() == Approx(48.0f / 480.0f));
  CHECK(m[1].source == 8);
  CHECK(m[1].confidence.x() == Approx(320.5f / 640.0f));  // bilinear between pixel centres
  CHECK(m[1].confidence.y() == Approx(240.25f / 480.0f));
  CHECK(m[2].source == 10);
  CHECK(m[2].target == 2);
  // usable: keypoint 2 taken → the next closest (keypoint 3, 1 px) is found instead.
  const auto m2 = match_by_flow(sources, src_pts, flow, target.grid, target.keypoints, 2.0f,
                                [](std::size_t j) { return j != 2; }, [](int, int) { return true; });
  REQUIRE(m2.size() == 3);
  CHECK(m2[2].target == 3);
  // accept rejects source 7's pair: it is dropped, the others stay.
  const auto m3 = match_by_flow(sources, src_pts, flow, target.grid, target.keypoints, 2.0f,
                                [](std::size_t) { return true; }, [](int s, int) { return s != 7; });
  REQUIRE(m3.size() == 2);
  CHECK(m3[0].source == 8);
  // A size mismatch between grid and keypoints is an error.
  const std::vector<Keypoint> fewer(target.keypoints.begin(), target.keypoints.begin() + 2);
  CHECK_THROWS_AS(match_by_flow(sources, src_pts, flow, target.grid, fewer, 2.0f), Error);
}

TEST_CASE("FlowAssociation: level-0 features, ScaleLevels(1), network features cached by frame id",
          "[frontend][flow]") {
  Scripted s({{0, 0}, {3, 1}, {5, -2}});
  const auto& fa = *s.frontend;
  CHECK(fa.levels().n_levels == 1);
  CHECK(fa.levels().s(0) == 1.0);
  REQUIRE(s.frames[0]->size() > 500);
  CHECK(s.frames[0]->size() <= 1010);  // the quadtree may exceed the budget by a few (ORB-SLAM3 too)
  for (const Keypoint& k : s.frames[0]->features.keypoints) REQUIRE(k.octave == 0);
  CHECK(s.frames[0]->features.descriptors.size() == s.frames[0]->size());
  CHECK(s.estimator().prepared == 3);
  CHECK(fa.cache_size() == 3);
  CHECK(fa.cached(0));
  CHECK(fa.cached(2));
  CHECK_FALSE(fa.cached(3));
  FlowAssociationConfig bad;
  bad.extractor.n_levels = 8;
  CHECK_THROWS_AS(FlowAssociation<ScriptedFlow>(std::make_shared<ScriptedFlow>(), bad), Error);
  CHECK_THROWS_AS(FlowAssociation<ScriptedFlow>(std::shared_ptr<ScriptedFlow>()), Error);
}

TEST_CASE("FlowAssociation: initialization, frame-to-frame and frame-to-keyframe associations follow the flow",
          "[frontend][flow]") {
  const std::vector<Vec2f> shifts{{0, 0}, {3, 1}, {6, 2}};
  Scripted s(shifts);
  FlowAssociation<ScriptedFlow>& fa = *s.frontend;
  const FrameData& f0 = *s.frames[0];
  const FrameData& f1 = *s.frames[1];
  const FrameData& f2 = *s.frames[2];

  SECTION("initialization: matches12 and prev_matched agree, every match is a shifted corner") {
    std::vector<Vec2f> prev_matched;
    std::vector<int> matches12;
    const int n = fa.initialization_matches(f0, 0, f2, 2, prev_matched, matches12);
    REQUIRE(matches12.size() == f0.size());
    REQUIRE(prev_matched.size() == f0.size());
    // The quadtree cells do not move with the content, so ~60 % of the corners recur after a 6-px shift.
    CHECK(n > static_cast<int>(f0.size() / 2));
    int counted = 0, exact = 0;
    for (std::size_t i = 0; i < f0.size(); ++i) {
      if (matches12[i] < 0) {
        CHECK(prev_matched[i] == f0.keypoint(i).pt);
        continue;
      }
      ++counted;
      const Vec2f q = f2.keypoint(static_cast<std::size_t>(matches12[i])).pt;
      CHECK(prev_matched[i] == q);
      CHECK((q - (f0.keypoint(i).pt + shifts[2])).norm() <= 2.0f);
      exact += (q - (f0.keypoint(i).pt + shifts[2])).norm() < 0.01f ? 1 : 0;
    }
    CHECK(counted == n);
    CHECK(exact > n * 9 / 10);  // the same corner, found again
    CHECK(s.estimator().estimated == 1);
  }

  // A map with one keyframe from frame 0 whose keypoints all see points.
  Map map(0);
  KeyFrame kf;
  kf.frame_id = 0;
  kf.data = s.frames[0];
  kf.data->compute_bow(vocabulary());
  const KeyFrameId k0 = map.add_keyframe(std::move(kf)).id;
  for (std::size_t i = 0; i < f0.size(); ++i) {
    const MapPointId pid = map.create_point(Vec3d(0, 0, 5), k0).id;
    map.add_observation(pid, k0, static_cast<int>(i));
  }

  SECTION("frame-to-frame: the last frame's non-outlier points, confidence from the flow") {
    // Frame 1 as the "last frame": the shifted corners of frame 0 carry frame 0's points.
    std::vector<MapPointId> last_points(f1.size(), kNone);
    std::vector<bool> outlier(f1.size(), false);
    int with_point = 0;
    for (std::size_t i = 0; i < f0.size(); ++i) {
      const int j = keypoint_near(f1, f0.keypoint(i).pt + shifts[1]);
      if (j < 0) continue;
      last_points[static_cast<std::size_t>(j)] = map.keyframe(k0).map_points[i];
      ++with_point;
    }
    REQUIRE(with_point > 300);
    // Mark the first matched one an outlier: it must not be associated.
    std::size_t first = 0;
    while (last_points[first] == kNone) ++first;
    outlier[first] = true;
    const FrameView last{1, &f1, &last_points, &outlier, SE3d()};
    const auto assoc = fa.track_last_frame(last, f2, 2, SE3d(), test_camera(), map);
    CHECK(static_cast<int>(assoc.size()) > with_point * 7 / 10);
    std::vector<int> seen(f2.size(), 0);
    for (const PointAssociation& a : assoc) {
      CHECK(a.point != last_points[first]);
      CHECK(a.confidence.isApprox(Vec2f(0.8f, 0.6f)));
      CHECK(++seen[static_cast<std::size_t>(a.keypoint)] == 1);
      // The associated keypoint of frame 2 is within 2 px of the point's frame-0 corner + shift 2.
      const int i0 = map.point(a.point).index_in(k0);
      REQUIRE(i0 >= 0);
      CHECK((f2.keypoint(static_cast<std::size_t>(a.keypoint)).pt - (f0.keypoint(static_cast<std::size_t>(i0)).pt +
                                                                     shifts[2])).norm() <= 2.0f);
    }
  }

  SECTION("frame-to-keyframe: flow from the reference keyframe; BoW with confidence 1 once it is evicted") {
    s.frames[2]->compute_bow(vocabulary());
    const int before = s.estimator().estimated;
    const auto assoc = fa.track_reference_keyframe(map.keyframe(k0), f2, 2, map, vocabulary());
    CHECK(s.estimator().estimated == before + 1);
    CHECK(assoc.size() > f0.size() / 2);
    for (const PointAssociation& a : assoc) CHECK(a.confidence.isApprox(Vec2f(0.8f, 0.6f)));

    // Frames 3 … 20 arrive; frame 0 was noted as a keyframe, so it stays; a frame never seen as a keyframe goes.
    for (int k = 3; k <= 20; ++k) {
      s.estimator().shifts->push_back(Vec2f(0, 0));
      (void)fa.extract(shifted_frame(Vec2f(0, 0)), k, false);
    }
    CHECK(fa.cached(0));
    CHECK_FALSE(fa.cached(1));
    CHECK(fa.cached(20));
    CHECK(fa.cached(9));        // the last 12 frames: 9 … 20
    CHECK_FALSE(fa.cached(8));
    CHECK(fa.cache_size() == 13);

    // With only 0 keyframes cached the reference keyframe is evicted: SearchByBoW, confidence 1.
    FlowAssociationConfig few = one_thread();
    few.cached_keyframes = 0;
    Scripted t(shifts, few);
    s.frames[2]->compute_bow(vocabulary());
    for (int k = 3; k <= 20; ++k) {
      t.estimator().shifts->push_back(Vec2f(0, 0));
      (void)t.frontend->extract(shifted_frame(Vec2f(0, 0)), k, false);
    }
    REQUIRE_FALSE(t.frontend->cached(0));
    const int est_before = t.estimator().estimated;
    const auto bow = t.frontend->track_reference_keyframe(map.keyframe(k0), f2, 2, map, vocabulary());
    CHECK(t.estimator().estimated == est_before);
    CHECK(bow.size() > 50);
    for (const PointAssociation& a : bow) CHECK(a.confidence == Vec2f::Ones());
  }
}

TEST_CASE("FlowAssociation: overlap_extraction computes the frame-to-frame flow during extract, same associations",
          "[frontend][flow]") {
  const std::vector<Vec2f> shifts{{0, 0}, {3, 1}, {6, 2}};
  FlowAssociationConfig overlap;
  REQUIRE(overlap.overlap_extraction);  // the default
  Scripted a(shifts, overlap);
  Scripted b(shifts);  // one thread
  // During extract: the flows 0 → 1 and 1 → 2 (each frame from the one extracted before it); without: none yet.
  CHECK(a.estimator().prepared == 3);
  CHECK(a.estimator().estimated == 2);
  CHECK(b.estimator().estimated == 0);
  // Frame 1 as the last frame and a keyframe, every keypoint carrying a point (the same keypoints in both: same
  // images).
  Map map(0);
  KeyFrame kf;
  kf.frame_id = 1;
  kf.data = b.frames[1];
  const KeyFrameId k1 = map.add_keyframe(std::move(kf)).id;
  REQUIRE(a.frames[1]->size() == b.frames[1]->size());
  std::vector<MapPointId> last_points(b.frames[1]->size(), kNone);
  for (std::size_t i = 0; i < last_points.size(); ++i) {
    last_points[i] = map.create_point(Vec3d(0, 0, 5), k1).id;
    map.add_observation(last_points[i], k1, static_cast<int>(i));
  }
  const std::vector<bool> outlier(last_points.size(), false);
  const auto track = [&](Scripted& s) {
    const FrameView last{1, s.frames[1].get(), &last_points, &outlier, SE3d()};
    return s.frontend->track_last_frame(last, *s.frames[2], 2, SE3d(), test_camera(), map);
  };
  const auto with = track(a);
  const auto without = track(b);
  CHECK(a.estimator().estimated == 2);  // the memoized 1 → 2
  CHECK(b.estimator().estimated == 1);
  REQUIRE(with.size() == without.size());
  CHECK(with.size() > last_points.size() / 2);
  for (std::size_t k = 0; k < with.size(); ++k) {
    CHECK(with[k].keypoint == without[k].keypoint);
    CHECK(with[k].point == without[k].point);
    CHECK(with[k].confidence == without[k].confidence);
  }
}

TEST_CASE("FlowAssociation: triangulation pairs by flow within the 5-frame window, by BoW beyond it",
          "[frontend][flow]") {
  std::vector<Vec2f> shifts;
  for (int k = 0; k <= 6; ++k) shifts.emplace_back(static_cast<float>(k), 0.0f);
  Scripted s(shifts);
  FlowAssociation<ScriptedFlow>& fa = *s.frontend;
  Map map(0);
  const auto add = [&](int frame) {
    KeyFrame kf;
    kf.frame_id = frame;
    kf.data = s.frames[static_cast<std::size_t>(frame)];
    kf.data->compute_bow(vocabulary());
    return map.add_keyframe(std::move(kf)).id;
  };
  const KeyFrameId k0 = add(0), k5 = add(5), k6 = add(6);
  // Keypoint 0 of frame 6 already has a point: it is never paired.
  const MapPointId pid = map.create_point(Vec3d(0, 0, 5), k6).id;
  map.add_observation(pid, k6, 0);
  int accept_calls = 0;
  const std::function<bool(int, int)> accept = [&](int, int i2) {
    ++accept_calls;
    return i2 % 2 == 0;  // a stand-in for the epipolar test
  };

  SECTION("6 → 0 (6 frames apart): SearchForTriangulation, confidence 1, no flow") {
    const int before = s.estimator().estimated;
    const auto pairs = fa.triangulation_matches(map.keyframe(k6), map.keyframe(k0), map, vocabulary(), accept);
    CHECK(s.estimator().estimated == before);
    REQUIRE(!pairs.empty());
    for (const KeypointPair& p : pairs) {
      CHECK(p.confidence == Vec2f::Ones());
      CHECK(p.index2 % 2 == 0);
      CHECK(p.index1 != 0);
    }
  }
  SECTION("6 → 5 (1 frame apart) and 5 → 0 (5 apart): flow, the flow's confidence, accept applied, one-to-one") {
    for (const auto& [a, b] : {std::pair{k6, k5}, std::pair{k5, k0}}) {
      const int before = s.estimator().estimated;
      accept_calls = 0;
      const auto pairs = fa.triangulation_matches(map.keyframe(a), map.keyframe(b), map, vocabulary(), accept);
      CHECK(s.estimator().estimated == before + 1);
      CHECK(accept_calls > 0);
      REQUIRE(pairs.size() > 100);
      std::vector<int> used(map.keyframe(b).size(), 0);
      const Vec2f d = shifts[static_cast<std::size_t>(map.keyframe(b).frame_id)] -
                      shifts[static_cast<std::size_t>(map.keyframe(a).frame_id)];
      for (const KeypointPair& p : pairs) {
        CHECK(p.confidence.isApprox(Vec2f(0.8f, 0.6f)));
        CHECK(p.index2 % 2 == 0);
        CHECK(!(a == k6 && p.index1 == 0));
        CHECK(++used[static_cast<std::size_t>(p.index2)] == 1);
        const Vec2f q = map.keyframe(a).data->keypoint(static_cast<std::size_t>(p.index1)).pt + d;
        CHECK((map.keyframe(b).data->keypoint(static_cast<std::size_t>(p.index2)).pt - q).norm() <= 2.0f);
      }
    }
  }
  SECTION("a window of 0 sends every pair to BoW") {
    FlowAssociationConfig c = one_thread();
    c.triangulation_window = 0;
    Scripted t(shifts, c);
    const int before = t.estimator().estimated;
    const auto pairs = t.frontend->triangulation_matches(map.keyframe(k6), map.keyframe(k5), map, vocabulary(), accept);
    CHECK(t.estimator().estimated == before);
    for (const KeypointPair& p : pairs) CHECK(p.confidence == Vec2f::Ones());
  }
}

TEST_CASE("FlowAssociation<DisFlow> recovers a real image shift", "[frontend][flow]") {
  FlowAssociation<DisFlow> fa(DisFlow(DisFlowOptions{cv::DISOpticalFlow::PRESET_MEDIUM, true}));
  const Vec2f shift(4.0f, -3.0f);
  const auto a = FrameData::make(fa.extract(shifted_frame(Vec2f(0, 0)), 0, true), test_camera());
  const auto b = FrameData::make(fa.extract(shifted_frame(shift), 1, true), test_camera());
  std::vector<Vec2f> prev;
  std::vector<int> m12;
  const int n = fa.initialization_matches(*a, 0, *b, 1, prev, m12);
  CHECK(n > static_cast<int>(a->size()) / 2);
  int exact = 0;
  for (std::size_t i = 0; i < m12.size(); ++i) {
    if (m12[i] >= 0) exact += (b->keypoint(static_cast<std::size_t>(m12[i])).pt - (a->keypoint(i).pt + shift)).norm() < 0.01f;
  }
  CHECK(exact > n * 9 / 10);
}

TEST_CASE("UniformWeighting and LearnedConfidenceWeighting: information and the triangulation gate",
          "[frontend][weighting]") {
  const ScaleLevels levels(8, 1.2);
  const UniformWeighting u;
  STATIC_REQUIRE_FALSE(UniformWeighting::kNeedsLearnedAssociation);
  CHECK(u.information(0, Vec2f(0.2f, 0.9f), levels) == Vec2d(1.0, 1.0));
  CHECK(u.information(5, Vec2f(0.2f, 0.9f), levels) == Vec2d(1.0, 1.0));  // octave ignored
  CHECK(u.may_triangulate(Vec2f(0.0f, 0.0f)));

  const LearnedConfidenceWeighting w;
  STATIC_REQUIRE(LearnedConfidenceWeighting::kNeedsLearnedAssociation);
  const Vec2d info = w.information(3, Vec2f(0.25f, 0.75f), levels);
  CHECK(info.x() == Approx(0.25));
  CHECK(info.y() == Approx(0.75));
  CHECK(w.information(0, Vec2f::Ones(), levels) == Vec2d(1.0, 1.0));  // descriptor matches: weight 1
  CHECK(w.information(0, Vec2f(0.0f, 1e-6f), levels) == Vec2d(1e-3, 1e-3));  // floor
  CHECK(w.information(0, Vec2f(std::nanf(""), 0.5f), levels).x() == 1e-3);  // NaN → floor
  CHECK(w.may_triangulate(Vec2f(0.31f, 0.9f)));
  CHECK_FALSE(w.may_triangulate(Vec2f(0.3f, 0.9f)));  // strictly above 0.3
  CHECK_FALSE(w.may_triangulate(Vec2f(0.9f, 0.29f)));  // min over the axes
  LearnedConfidenceWeighting strict;
  strict.min_triangulation_confidence = 0.5f;
  CHECK_FALSE(strict.may_triangulate(Vec2f(0.45f, 0.9f)));
  // The pyramid weighting still depends on the octave (the flow frontend makes every octave 0).
  CHECK(PyramidLevelWeighting{}.information(1, Vec2f::Ones(), levels).x() == Approx(1.0 / 1.44));

  // The χ² gate: ORB-SLAM3's and OF's test the cost's information (g2o's chi2); OF-U's tests OF's information 1 by
  // default, so weighted_information's gate factor is 1/c, and the weighted information with gate_on_confidence.
  CHECK(PyramidLevelWeighting{}.gate_information(2, Vec2f(0.2f, 0.9f), levels) ==
        PyramidLevelWeighting{}.information(2, Vec2f(0.2f, 0.9f), levels));
  CHECK(u.gate_information(0, Vec2f(0.2f, 0.9f), levels) == Vec2d(1.0, 1.0));
  CHECK(w.gate_information(0, Vec2f(0.25f, 0.75f), levels) == Vec2d(1.0, 1.0));
  const auto [w_info, w_gate] = weighted_information(w, 0, Vec2f(0.25f, 0.5f), levels);
  CHECK(w_info.x() == Approx(0.25));
  CHECK(w_gate.x() == Approx(4.0));
  CHECK(w_gate.y() == Approx(2.0));
  CHECK(weighted_information(u, 0, Vec2f(0.25f, 0.5f), levels).second == Vec2d(1.0, 1.0));
  LearnedConfidenceWeighting literal;
  literal.gate_on_confidence = true;
  CHECK(literal.gate_information(0, Vec2f(0.25f, 0.75f), levels).x() == Approx(0.25));
  CHECK(weighted_information(literal, 0, Vec2f(0.25f, 0.75f), levels).second == Vec2d(1.0, 1.0));
}
