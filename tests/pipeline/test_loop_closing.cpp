// SPDX-License-Identifier: BSD-3-Clause
// Tests: loop closing (issue 7) — the database's loop query, the Sim(3)-guided searches, local mapping's stop/resume
// protocol, and the OrbSlam3 preset on synthetic sequences with a revisit (easy_07, indoor_forward_easy: a loop is
// closed and halves the ATE_T) and without one (easy_00: no loop). Keyframes every 2nd frame at least
// (min_frames_between_keyframes = 2) keep the runs to seconds: sequential mode otherwise makes a keyframe of nearly
// every frame.
#include "helpers.hpp"  // presets.hpp first (glog's CHECK), then Catch2

#include <chrono>
#include <cstdint>
#include <deque>
#include <random>
#include <set>
#include <sstream>
#include <thread>

#include "flowslam/frontend/sim3_matching.hpp"
#include "flowslam/geometry/camera/pinhole_radtan.hpp"
#include "flowslam/map/keyframe_database.hpp"
#include "flowslam/pipeline/loop_closing.hpp"

using namespace flowslam;
using flowslam::testing::figures;
using flowslam::testing::RunFigures;
using flowslam::testing::sim_segment;
using flowslam::testing::SimRun;
using flowslam::testing::SimSegment;

namespace {

// ---- the keyframe database's loop query --------------------------------------------------------------------------

/// A keyframe holding only a bag of words and a covisibility order (what loop_candidates reads).
KeyFrame bow_keyframe(KeyFrameId id, const std::vector<WordId>& words) {
  KeyFrame kf;
  kf.id = id;
  kf.data = std::make_shared<FrameData>();
  for (const WordId w : words) kf.data->bow[w] = 1.0 / static_cast<double>(words.size());
  kf.data->has_bow = true;
  return kf;
}
void connect(std::deque<KeyFrame>& kfs, KeyFrameId a, KeyFrameId b, int weight) {
  for (const auto& [x, y] : {std::pair{a, b}, std::pair{b, a}}) {
    KeyFrame& kf = kfs[static_cast<std::size_t>(x)];
    kf.connections[y] = weight;
    kf.ordered.clear();
    for (const auto& [o, w] : kf.connections) kf.ordered.emplace_back(w, o);
    std::sort(kf.ordered.begin(), kf.ordered.end(), [](const auto& l, const auto& r) {
      return l.first != r.first ? l.first > r.first : l.second < r.second;
    });
  }
}

// ---- a two-keyframe scene for the Sim(3) searches ----------------------------------------------------------------

Descriptor random_descriptor(std::mt19937_64& rng) {
  Descriptor d;
  for (auto& b : d.bytes) b = static_cast<std::uint8_t>(rng() & 0xFFu);
  return d;
}

/// N points seen by two keyframes of one Map, each keyframe with its own copy of every point: kf1 (id 0) holds the
/// points in world A, kf2 (id 1) holds them in world B = D(A), D a Sim(3) of scale 1.5 (the loop side of a map that
/// drifted). Distractor keypoints with random descriptors surround the projections.
struct TwoViewScene {
  AnyCamera camera = PinholeRadtan(640, 480, 400.0, 400.0, 320.0, 240.0);
  ScaleLevels levels{8, 1.2};
  Map map;
  std::vector<Vec3d> X;                 // world A
  Sim3d D;                              // world B = D · world A
  SE3d T1, T2;                          // keyframe poses in world A
  SE3d T2_B;                            // keyframe 2's pose in world B
  std::vector<int> index1, index2;      // keypoint of point i in kf1 / kf2
  std::vector<MapPointId> A, B;         // point i's id on each side
  Sim3d S12;                            // p_cam1 = S12 · p_cam2 (kf2's camera in world B)
  Sim3d S1B;                            // kf1's pose in world B (world B → camera 1)

  explicit TwoViewScene(std::size_t n = 150, bool kf1_holds_all = true) {
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> ux(-3.0, 3.0), uy(-2.0, 2.0), uz(5.0, 9.0);
    T1 = SE3d();
    T2 = SE3d(SO3d::exp(Vec3d(0.02, -0.05, 0.01)), Vec3d(-0.3, 0.05, 0.1));
    D = Sim3d(1.5, SO3d::exp(Vec3d(0.3, -0.2, 0.5)), Vec3d(4.0, -2.0, 1.0));
    // p_cam' = s · p_cam in world B: T2_B = [R2 Rᵀ, s t2 − R2 Rᵀ t].
    const Mat3d R2Rt = T2.rotation_matrix() * D.rotation_matrix().transpose();
    T2_B = SE3d(R2Rt, Vec3d(D.scale() * T2.translation() - R2Rt * D.translation()));
    S12 = Sim3d(T1 * T2.inverse()) * Sim3d(1.0 / D.scale(), SO3d(), Vec3d::Zero());
    S1B = Sim3d(T1) * D.inverse();
    Features f1, f2;
    std::vector<Descriptor> desc;
    for (std::size_t i = 0; X.size() < n && i < 10 * n; ++i) {
      const Vec3d p(ux(rng), uy(rng), uz(rng));
      const auto u1 = camera.project_checked(T1 * p), u2 = camera.project_checked(T2 * p);
      if (!u1 || !u2 || u1->x() < 20 || u1->x() > 620 || u1->y() < 20 || u1->y() > 460 || u2->x() < 20 ||
          u2->x() > 620 || u2->y() < 20 || u2->y() > 460) {
        continue;
      }
      // Keep projections 12 px apart in both images, so that each search has one right answer.
      bool crowded = false;
      for (const Vec3d& q : X) {
        crowded = crowded || (*camera.project_checked(T1 * q) - *u1).norm() < 12.0 ||
                  (*camera.project_checked(T2 * q) - *u2).norm() < 12.0;
      }
      if (crowded) continue;
      X.push_back(p);
      desc.push_back(random_descriptor(rng));
      const auto add = [&](Features& f, const Vec2d& uv) {
        Keypoint kp;
        kp.pt = uv.cast<float>();
        kp.size = 31.0f;
        f.keypoints.push_back(kp);
        f.descriptors.push_back(desc.back());
        return static_cast<int>(f.size()) - 1;
      };
      index1.push_back(add(f1, *u1));
      index2.push_back(add(f2, *u2));
    }
    // Distractors: random descriptors, random places.
    std::uniform_real_distribution<double> uu(0.0, 640.0), uv(0.0, 480.0);
    for (int k = 0; k < 200; ++k) {
      for (Features* f : {&f1, &f2}) {
        Keypoint kp;
        kp.pt = Vec2f(static_cast<float>(uu(rng)), static_cast<float>(uv(rng)));
        f->keypoints.push_back(kp);
        f->descriptors.push_back(random_descriptor(rng));
      }
    }
    KeyFrame k1, k2;
    k1.T_cam_world = T1;
    k1.data = FrameData::make(f1, camera);
    k2.T_cam_world = T2_B;
    k2.data = FrameData::make(f2, camera);
    map.add_keyframe(std::move(k1));
    map.add_keyframe(std::move(k2));
    for (std::size_t i = 0; i < X.size(); ++i) {
      if (kf1_holds_all || i % 2 == 0) {
        const MapPointId a = map.create_point(X[i], 0).id;
        map.add_observation(a, 0, index1[i]);
        A.push_back(a);
      } else {
        A.push_back(kNone);
      }
      const MapPointId b = map.create_point(D * X[i], 1).id;
      map.add_observation(b, 1, index2[i]);
      B.push_back(b);
    }
    for (const MapPoint& p : map.points()) {
      map.compute_descriptor(p.id);
      map.update_normal_and_depth(p.id, levels);
    }
  }
  [[nodiscard]] std::vector<MapPointId> B_points() const { return B; }
};

/// A Sim(3) that moves every projection by tens of pixels: the true one with its translation shifted.
Sim3d shifted(const Sim3d& S, const Vec3d& dt) { return Sim3d(S.scale(), S.so3(), Vec3d(S.translation() + dt)); }

// ---- end-to-end runs ---------------------------------------------------------------------------------------------

struct LoopRun {
  std::unique_ptr<OrbSlam3> slam;
  SimRun run;
  RunFigures fig;
};

LoopRun run_segment(const SimSegment& seg, bool loop_closing, Scheduling scheduling = Scheduling::sequential) {
  SlamConfig config;
  config.fps = seg.fps;
  config.scheduling = scheduling;
  config.loop_closing = loop_closing;
  config.min_frames_between_keyframes = 2;  // the test's run time (see the file comment)
  LoopRun r;
  r.slam = std::make_unique<OrbSlam3>(seg.camera(), flowslam::testing::vocabulary(), config);
  r.run = flowslam::testing::feed(*r.slam, seg.images, seg.stamps);
  r.fig = figures(*r.slam, r.run.trajectory, seg.stamps, seg.T_world_cam);
  return r;
}

std::string describe(const LoopRun& r) {
  std::ostringstream o;
  o << "loops " << r.slam->loops_closed() << ", tracked " << r.run.trajectory.size() << " frames, ATE_T " << r.fig.ate_t
    << " m over " << r.fig.path_length << " m, " << r.slam->keyframes_processed() << " keyframes, " << r.run.seconds
    << " s";
  for (const LoopClosure& c : r.slam->loop_closures()) {
    o << "\n  loop: keyframe " << c.current_kf << " (frame " << c.frame_id << ") <-> " << c.matched_kf << ", scale "
      << c.scale << ", shift " << c.shift << " (" << 100.0 * c.correction_ratio << " % of the path), " << c.matches
      << " matches, " << c.fused << " fused, " << c.corrected_keyframes << " corrected keyframes, "
      << c.essential_edges << " essential edges, global BA " << (c.global_ba ? "applied" : "not applied");
  }
  return o.str();
}

bool bit_identical(const Trajectory& a, const Trajectory& b) {
  if (a.stamps_ns != b.stamps_ns) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    std::array<double, 7> pa{}, pb{};
    a.poses[i].to_params(pa.data());
    b.poses[i].to_params(pb.data());
    if (pa != pb) return false;
  }
  return true;
}

/// The frame index (0-based in the segment) of a keyframe of the largest map.
std::int64_t frame_of(const OrbSlam3& slam, KeyFrameId k, const SimSegment& seg) {
  const TimestampNs stamp = slam.with_map([&](const Map& m) { return m.keyframe(k).stamp; });
  return std::find(seg.stamps.begin(), seg.stamps.end(), stamp) - seg.stamps.begin();
}

/// The checks every closed loop must pass on a sequence that revisits its start: the matched keyframe was made near
/// the start, the current one late, the loop edge is in both keyframes, the global BA ran, the map is well formed.
void check_loops(const OrbSlam3& slam, const SimSegment& seg, std::int64_t revisit_from) {
  for (const LoopClosure& c : slam.loop_closures()) {
    CHECK(frame_of(slam, c.matched_kf, seg) < 40);
    CHECK(frame_of(slam, c.current_kf, seg) >= revisit_from);
    CHECK(c.correction_ratio <= SlamConfig{}.loop.max_correction_ratio);
    CHECK(c.matches >= SlamConfig{}.loop.refined_min_matches / 2);  // after a refinement that needed ≥ 80 (or 100)
    CHECK(c.global_ba);
    slam.with_map([&](const Map& m) {
      CHECK(m.keyframe(c.current_kf).loop_edges.contains(c.matched_kf));
      CHECK(m.keyframe(c.matched_kf).loop_edges.contains(c.current_kf));
      return 0;
    });
  }
  slam.with_map([](const Map& m) { return flowslam::testing::check_map_structure(m); });
}

}  // namespace

// ORB-SLAM3 DetectNBestCandidates: no covisibles, > 0.8 × the most shared words (as a fraction of the larger word set:
// keyframe_database.hpp's deviation), scores accumulated over 10 covisibles, the best 3.
TEST_CASE("KeyFrameDatabase::loop_candidates (DetectNBestCandidates)", "[loop_closing][database]") {
  const auto voc = flowslam::testing::vocabulary();
  std::deque<KeyFrame> kfs;
  // Query words 0..9. Keyframes: 0 shares 10 (a covisible of the query: excluded), 1 shares 9, 2 shares 8 and 3
  // shares 9 (2 and 3 covisible: one group), 4 shares 7 (not more than 0.8 × 9 of 10, the most among the others
  // being 9 of 10: not scored), 5 shares 10 but is bad, 6 shares 9 of its 20 words (0.45: not scored, as the 5×-feature
  // initial keyframes sharing many words by their size alone), 7 shares 9.
  const std::vector<WordId> query_words{0, 1, 2, 3, 4, 5, 6, 7, 8, 9};
  kfs.push_back(bow_keyframe(0, {0, 1, 2, 3, 4, 5, 6, 7, 8, 9}));
  kfs.push_back(bow_keyframe(1, {0, 1, 2, 3, 4, 5, 6, 7, 8, 20}));
  kfs.push_back(bow_keyframe(2, {0, 1, 2, 3, 4, 5, 6, 7, 21, 22}));
  kfs.push_back(bow_keyframe(3, {1, 2, 3, 4, 5, 6, 7, 8, 9, 23}));
  kfs.push_back(bow_keyframe(4, {0, 1, 2, 3, 4, 5, 6, 24, 25, 26}));
  kfs.push_back(bow_keyframe(5, {0, 1, 2, 3, 4, 5, 6, 7, 8, 9}));
  kfs.push_back(bow_keyframe(6, {0, 1, 2, 3, 4, 5, 6, 7, 8, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40}));
  kfs.push_back(bow_keyframe(7, {1, 2, 3, 4, 5, 6, 7, 8, 9, 41}));
  kfs[5].bad = true;
  connect(kfs, 2, 3, 40);
  KeyFrameDatabase db;
  for (const KeyFrame& kf : kfs) db.add(kf);
  const BowVector query = bow_keyframe(99, query_words).data->bow;
  const auto access = [&](KeyFrameId k) -> const KeyFrame& { return kfs[static_cast<std::size_t>(k)]; };
  const auto excluded = [](KeyFrameId k) { return k == 0; };

  const auto all = db.loop_candidates(query, *voc, access, excluded, 10);
  const std::set<KeyFrameId> got(all.begin(), all.end());
  CHECK_FALSE(got.contains(0));  // excluded
  CHECK_FALSE(got.contains(4));  // too few common words
  CHECK_FALSE(got.contains(5));  // bad
  CHECK_FALSE(got.contains(6));  // 9 shared words of 20
  // 2 and 3 form one group represented by the better of the two (3: 9 common words); 1 and 7 stand alone.
  CHECK(got == std::set<KeyFrameId>{1, 3, 7});
  // Accumulated: the group {2, 3} scores s2 + s3 and comes first; 1 and 7 score the same (ties by id).
  CHECK(all == std::vector<KeyFrameId>{3, 1, 7});
  // The best 2 only, in the same order.
  CHECK(db.loop_candidates(query, *voc, access, excluded, 2) == std::vector<KeyFrameId>{3, 1});
  // Nothing shares a word: no candidate.
  CHECK(db.loop_candidates(bow_keyframe(98, {100, 101}).data->bow, *voc, access, excluded).empty());
  // Erased keyframes are not returned.
  db.erase(kfs[3]);
  const auto after = db.loop_candidates(query, *voc, access, excluded, 10);
  CHECK(std::find(after.begin(), after.end(), 3) == after.end());
  CHECK(std::find(after.begin(), after.end(), 2) != after.end());
}

// The loop side's points are found in the current keyframe under the true Sim(3), not under a wrong one.
TEST_CASE("search_by_projection_sim3 (SearchByProjection with a Sim(3))", "[loop_closing][sim3_matching]") {
  TwoViewScene s;
  const KeyFrame& kf1 = s.map.keyframe(0);
  const std::size_t n = s.X.size();
  REQUIRE(n >= 100);
  std::vector<MapPointId> matched(kf1.size(), kNone);
  const int found = search_by_projection_sim3(s.map, kf1, s.S1B, s.B, matched, s.camera, s.levels, 5.0, 1.0);
  CHECK(found == static_cast<int>(n));
  int right = 0;
  for (std::size_t i = 0; i < n; ++i) right += matched[static_cast<std::size_t>(s.index1[i])] == s.B[i] ? 1 : 0;
  CHECK(right == static_cast<int>(n));
  // Matched points and keypoints are skipped by a second call; the source keyframe is reported.
  std::vector<KeyFrameId> source;
  const std::vector<KeyFrameId> from(n, 1);
  CHECK(search_by_projection_sim3(s.map, kf1, s.S1B, s.B, matched, s.camera, s.levels, 5.0, 1.0, from, &source) == 0);
  // A Sim(3) that moves the projections by ≈ 25–40 px finds (almost) nothing at radius 5.
  std::vector<MapPointId> wrong(kf1.size(), kNone);
  const Sim3d S_wrong = shifted(s.S1B, Vec3d(0.6, 0.0, 0.0));
  const int found_wrong = search_by_projection_sim3(s.map, kf1, S_wrong, s.B, wrong, s.camera, s.levels, 5.0, 1.0);
  CHECK(found_wrong < static_cast<int>(n) / 10);
  // At radius 8 with Hamming ≤ 75 under the true Sim(3), the first half pre-matched: only the other half is new,
  // and the source keyframe of each new match is written.
  std::vector<MapPointId> half(kf1.size(), kNone);
  for (std::size_t i = 0; i < n / 2; ++i) half[static_cast<std::size_t>(s.index1[i])] = s.B[i];
  source.clear();
  const int more = search_by_projection_sim3(s.map, kf1, s.S1B, s.B, half, s.camera, s.levels, 8.0, 1.5, from, &source);
  CHECK(more == static_cast<int>(n - n / 2));
  for (std::size_t i = n / 2; i < n; ++i) CHECK(source[static_cast<std::size_t>(s.index1[i])] == 1);
}

// ORB-SLAM2's two-way Sim(3) search finds every pair under the true Sim(3) (scale 1.5), almost none under a wrong one.
TEST_CASE("search_by_sim3 (SearchBySim3)", "[loop_closing][sim3_matching]") {
  TwoViewScene s;
  const KeyFrame& kf1 = s.map.keyframe(0);
  const KeyFrame& kf2 = s.map.keyframe(1);
  const std::size_t n = s.X.size();
  std::vector<MapPointId> matches12(kf1.size(), kNone);
  const int found = search_by_sim3(s.map, kf1, kf2, matches12, s.S12, s.camera, s.levels, 7.5);
  CHECK(found == static_cast<int>(n));
  int right = 0;
  for (std::size_t i = 0; i < n; ++i) right += matches12[static_cast<std::size_t>(s.index1[i])] == s.B[i] ? 1 : 0;
  CHECK(right == static_cast<int>(n));
  // Already matched pairs stay and are not counted again.
  CHECK(search_by_sim3(s.map, kf1, kf2, matches12, s.S12, s.camera, s.levels, 7.5) == 0);
  std::vector<MapPointId> wrong(kf1.size(), kNone);
  CHECK(search_by_sim3(s.map, kf1, kf2, wrong, shifted(s.S12, Vec3d(0.8, 0.0, 0.0)), s.camera, s.levels, 7.5) <
        static_cast<int>(n) / 10);
  // se3_of_sim3 keeps the image of every point: [R, t/s] projects as [sR, t].
  const Sim3d S = s.S1B;
  const Vec3d p = s.D * s.X[0];
  CHECK((*s.camera.project_checked(se3_of_sim3(S) * p) - *s.camera.project_checked(S * p)).norm() < 1e-9);
}

// A free keypoint gets the loop point's observation; a keypoint holding a point returns it for replacement.
TEST_CASE("fuse_by_sim3 (Fuse with a Sim(3))", "[loop_closing][sim3_matching]") {
  TwoViewScene s(120, /*kf1_holds_all=*/false);  // kf1 holds the even points only
  const std::size_t n = s.X.size();
  const std::vector<MapPointId> replace = fuse_by_sim3(s.map, 0, s.S1B, s.B, s.camera, s.levels, 4.0);
  REQUIRE(replace.size() == n);
  int replaced = 0, added = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const KeyFrame& kf1 = s.map.keyframe(0);
    if (i % 2 == 0) {
      replaced += replace[i] == s.A[i] ? 1 : 0;                                     // held: to be replaced
      CHECK(kf1.map_points[static_cast<std::size_t>(s.index1[i])] == s.A[i]);      // untouched by the call
    } else {
      CHECK(replace[i] == kNone);
      added += s.map.point(s.B[i]).index_in(0) == s.index1[i] ? 1 : 0;             // observation added
      CHECK(kf1.map_points[static_cast<std::size_t>(s.index1[i])] == s.B[i]);
    }
  }
  CHECK(replaced == static_cast<int>((n + 1) / 2));
  CHECK(added == static_cast<int>(n / 2));
  // Points the keyframe already holds are skipped: a second call changes nothing and replaces only the even ones.
  const std::vector<MapPointId> again = fuse_by_sim3(s.map, 0, s.S1B, s.B, s.camera, s.levels, 4.0);
  for (std::size_t i = 1; i < n; i += 2) CHECK(again[i] == kNone);
}

// ORB-SLAM3 RequestStop / isStopped / Release.
TEST_CASE("LocalMapper stop/resume protocol", "[loop_closing][mapping]") {
  const SimSegment& seg = sim_segment("easy_00", 2);
  using Context = SlamContext<OrbMatching, PyramidLevelWeighting, CeresBackend>;
  SlamConfig config;
  config.fps = seg.fps;
  Context ctx(seg.camera(), flowslam::testing::vocabulary(), config, OrbMatching{}, PyramidLevelWeighting{},
              CeresBackend{});
  LocalMapper<OrbMatching, PyramidLevelWeighting, CeresBackend> mapper(ctx);
  SECTION("sequential: a flag, nothing waits") {
    mapper.request_stop();
    CHECK(mapper.stop_requested());
    mapper.wait_until_stopped();  // returns at once: no thread
    mapper.release();
    CHECK_FALSE(mapper.stop_requested());
  }
  SECTION("threaded: parks before the next keyframe, keeps its queue, resumes on release") {
    mapper.start();
    REQUIRE(mapper.threaded());
    mapper.request_stop();
    mapper.wait_until_stopped();
    mapper.insert(1000);  // no such keyframe: the thread only pops it
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    CHECK_FALSE(mapper.idle());  // still queued: the thread is parked
    mapper.release();
    mapper.wait_idle();
    CHECK(mapper.idle());
    mapper.stop();
    CHECK_FALSE(mapper.threaded());
    mapper.wait_until_stopped();  // no thread: returns at once
  }
}

// easy_07: tartan-like corridor ring that revisits its start. A loop is closed and halves the ATE_T; sequential runs
// stay bit-identical.
TEST_CASE("Loop closing on easy_07", "[loop_closing][synthetic]") {
  const SimSegment& seg = sim_segment("easy_07", 260);
  const LoopRun on = run_segment(seg, true);
  const LoopRun off = run_segment(seg, false);
  INFO("with loop closing: " << describe(on));
  INFO("without: " << describe(off));
  CHECK(off.slam->loops_closed() == 0);
  REQUIRE(on.slam->loops_closed() >= 1);
  CHECK(on.run.trajectory.size() == seg.size());
  CHECK(on.fig.ate_t <= 0.5 * off.fig.ate_t);
  check_loops(*on.slam, seg, 200);  // the ring closes after ≈ 250 frames; the end sees the start from ≈ 220 on
  WARN("easy_07: ATE_T " << on.fig.ate_t << " m with loop closing, " << off.fig.ate_t << " m without\n"
                         << describe(on));

  // Deterministic: a second sequential run (detection, pose graph and global BA included) is bit-identical.
  const LoopRun again = run_segment(seg, true);
  CHECK(again.slam->loops_closed() == on.slam->loops_closed());
  CHECK(bit_identical(again.run.trajectory, on.run.trajectory));
}

// indoor_forward_easy: fpv-like hangar (tiled floor) that revisits its start. A loop is closed and halves the ATE_T.
TEST_CASE("Loop closing on indoor_forward_easy", "[loop_closing][synthetic]") {
  const SimSegment& seg = sim_segment("indoor_forward_easy", 240);
  const LoopRun on = run_segment(seg, true);
  const LoopRun off = run_segment(seg, false);
  INFO("with loop closing: " << describe(on));
  INFO("without: " << describe(off));
  REQUIRE(on.slam->loops_closed() >= 1);
  CHECK(on.fig.ate_t <= 0.5 * off.fig.ate_t);
  check_loops(*on.slam, seg, 190);
  WARN("indoor_forward_easy: ATE_T " << on.fig.ate_t << " m with loop closing, " << off.fig.ate_t << " m without\n"
                                     << describe(on));
}

// easy_00 covers 80 % of its ring: no revisit, no loop.
TEST_CASE("Loop closing on easy_00: no false positive", "[loop_closing][synthetic]") {
  const SimSegment& seg = sim_segment("easy_00", 200);
  const LoopRun on = run_segment(seg, true);
  INFO(describe(on));
  CHECK(on.slam->loops_closed() == 0);
  CHECK(on.slam->loop_closures().empty());
  CHECK(on.run.trajectory.size() == seg.size());
}

// Tracking, local mapping and loop closing in three threads: start, track, shut down cleanly.
TEST_CASE("Loop closing in threaded mode", "[loop_closing][threaded]") {
  const SimSegment& seg = sim_segment("easy_00", 200);
  std::vector<cv::Mat> images(seg.images.begin(), seg.images.begin() + 60);
  std::vector<TimestampNs> stamps(seg.stamps.begin(), seg.stamps.begin() + 60);
  SlamConfig config;
  config.fps = seg.fps;
  config.scheduling = Scheduling::threaded;
  OrbSlam3 slam(seg.camera(), flowslam::testing::vocabulary(), config);
  const SimRun run = flowslam::testing::feed(slam, images, stamps);
  for (const TrackResult& r : run.results) CHECK(r.loop_closing_ms == 0.0);  // loop closing ran in its own thread
  CHECK(slam.loops_closed() == 0);
  CHECK(run.trajectory.size() >= 50);
  CHECK(slam.keyframes_processed() >= 2);
  slam.with_map([](const Map& m) { return flowslam::testing::check_map_structure(m); });
}
