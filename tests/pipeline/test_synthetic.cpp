// SPDX-License-Identifier: BSD-3-Clause
// Tests: the OrbSlam3 preset end to end on synthetic sequences (sim/) — accuracy, map structure, determinism,
// threading, fisheye, bad input, resized cameras. Sequential mode turns nearly every frame into a keyframe and
// local mapping costs ~0.2–0.4 s per keyframe, so segments are short and one easy_00 run is shared by several cases.
#include "helpers.hpp"  // presets.hpp first (glog's CHECK), then Catch2

#include <algorithm>
#include <array>
#include <cstdlib>
#include <numbers>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "flowslam/geometry/camera/kannala_brandt.hpp"

using namespace flowslam;
using flowslam::testing::figures;
using flowslam::testing::make_slam;
using flowslam::testing::RunFigures;
using flowslam::testing::sim_segment;
using flowslam::testing::SimRun;
using flowslam::testing::SimSegment;

namespace {

constexpr double kRadToDeg = 180.0 / std::numbers::pi;

/// The first `n` frames of a segment.
template <class T>
std::vector<T> head(const std::vector<T>& v, std::size_t n) {
  return std::vector<T>(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(std::min(n, v.size())));
}

/// One sequential OrbSlam3 run over the first 100 frames of easy_00, shared by the cases below.
struct SharedRun {
  std::unique_ptr<OrbSlam3> slam;
  SimRun run;
  RunFigures fig;
};
const SharedRun& easy00_run() {
  static const SharedRun shared = [] {
    const SimSegment& seg = sim_segment("easy_00", 100);
    SharedRun s;
    s.slam = make_slam(seg.camera(), seg.fps);
    s.run = flowslam::testing::feed(*s.slam, seg.images, seg.stamps);
    s.fig = figures(*s.slam, s.run.trajectory, seg.stamps, seg.T_world_cam);
    return s;
  }();
  return shared;
}

std::string describe(const RunFigures& f) {
  std::ostringstream o;
  o << "init frame " << (f.init_frame ? *f.init_frame : -1) << ", tracked after init " << f.tracked_after << "/"
    << f.after_init << ", ATE_T " << f.ate_t << " m over a " << f.path_length << " m path ("
    << 100.0 * f.ate_t / f.path_length << " %), scale " << f.scale << ", matched " << f.matched;
  return o.str();
}

double rotation_angle_deg(const SE3d& a, const SE3d& b) { return (a.so3().inverse() * b.so3()).log().norm() * kRadToDeg; }
double direction_angle_deg(const Vec3d& a, const Vec3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * kRadToDeg;
}

/// [qx qy qz qw tx ty tz] of a pose.
std::array<double, 7> params(const SE3d& T) {
  std::array<double, 7> p{};
  T.to_params(p.data());
  return p;
}

/// True when both trajectories hold the same stamps and every pose coefficient is bit-identical.
bool bit_identical(const Trajectory& a, const Trajectory& b) {
  if (a.stamps_ns != b.stamps_ns || a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (params(a.poses[i]) != params(b.poses[i])) return false;
  }
  return true;
}

}  // namespace

TEST_CASE("OrbSlam3 on synthetic easy_00 (100 frames): initialization, tracking, Sim(3) ATE", "[pipeline][synthetic]") {
  const SharedRun& s = easy00_run();
  const RunFigures& f = s.fig;
  WARN("easy_00, 100 frames, sequential: " << describe(f) << "; run " << s.run.seconds << " s");
  // Issue #4: initializes within the first 30 frames, >= 95 % of the frames after it tracked, ATE_T <= 1 % of the path.
  REQUIRE(f.init_frame.has_value());
  CHECK(*f.init_frame < 30);
  CHECK(f.tracked_fraction >= 0.95);
  REQUIRE(f.ate_t >= 0.0);
  CHECK(f.path_length > 5.0);
  CHECK(f.ate_t <= 0.01 * f.path_length);
  CHECK(f.matched == s.run.trajectory.size());
  // Every tracked frame reported a pose; the trajectory covers every tracked frame of the (only) map.
  std::size_t ok = 0;
  for (const TrackResult& r : s.run.results) {
    CHECK_FALSE(r.rejected);
    if (r.state == TrackingState::ok) {
      ++ok;
      CHECK(r.T_world_cam.has_value());
    }
  }
  CHECK(s.slam->num_maps() == 1);
  CHECK(s.run.trajectory.size() == ok + 1);  // + the initialization's reference frame (tracked, not reported OK)
}

TEST_CASE("OrbSlam3 on easy_00: the initial map's motion (after the initial BA) matches the ground truth",
          "[pipeline][synthetic]") {
  // The brief's two-view targets (rotation < 0.5 deg, translation direction < 2 deg), checked on the pose the
  // pipeline reports at the initialization frame, relative to the initialization's reference frame (the world).
  const SharedRun& s = easy00_run();
  const SimSegment& seg = sim_segment("easy_00", 100);
  REQUIRE(s.fig.init_frame.has_value());
  const auto init = static_cast<std::size_t>(*s.fig.init_frame);
  REQUIRE(s.run.results[init].initialized);
  REQUIRE(s.run.results[init].T_world_cam.has_value());
  // The reference frame is the first frame with a record whose stamp is the trajectory's first.
  const TimestampNs ref_stamp = s.run.trajectory.stamps_ns.front();
  std::size_t ref = 0;
  while (ref < seg.size() && seg.stamps[ref] != ref_stamp) ++ref;
  REQUIRE(ref < init);
  const SE3d gt_rel = seg.T_world_cam[ref].inverse() * seg.T_world_cam[init];  // T_ref_cur
  const SE3d est_rel = *s.run.results[init].T_world_cam;                         // world = reference camera
  const double rot = rotation_angle_deg(est_rel, gt_rel);
  const double dir = direction_angle_deg(est_rel.translation(), gt_rel.translation());
  WARN("initial pair frames " << ref << "-" << init << ": rotation error " << rot << " deg, direction error " << dir
                              << " deg, GT baseline " << gt_rel.translation().norm() << " m");
  CHECK(rot < 0.5);
  CHECK(dir < 2.0);
}

TEST_CASE("OrbSlam3 on easy_00: map structure — keyframes, points, covisibility, spanning tree",
          "[pipeline][synthetic]") {
  const SharedRun& s = easy00_run();
  s.slam->with_map([](const Map& map) {
    CHECK(map.num_keyframes() >= 10);
    CHECK(map.num_points() >= 1000);
    const std::size_t one_sided = flowslam::testing::check_map_structure(map);
    // Weights agree wherever both sides hold the edge (checked above). ORB-SLAM3's UpdateConnections never removes
    // the other side's edge when a keyframe drops one (fewer than 15 shared points at a recomputation), so a few
    // one-sided edges are expected; they must stay rare.
    std::size_t edges = 0;
    for (const KeyFrameId k : map.good_keyframes()) edges += map.keyframe(k).connections.size();
    WARN("keyframes " << map.num_keyframes() << ", points " << map.num_points() << ", covisibility edges " << edges
                      << ", one-sided " << one_sided);
    CHECK(one_sided * 20 <= edges);
    // Each good keyframe is connected (the first two share the initial map).
    for (const KeyFrameId k : map.good_keyframes()) CHECK_FALSE(map.keyframe(k).connections.empty());
    // Good points have >= 2 observations by good keyframes and a valid distance range. Their descriptor is one of
    // their observations' unless the observation that gave it was erased since (ORB-SLAM3's EraseObservation does
    // not recompute it either): that stays rare.
    std::size_t bad_points = 0, stale_descriptors = 0, good_points = 0;
    for (const MapPoint& p : map.points()) {
      if (p.bad) continue;
      ++good_points;
      bool found_descriptor = false;
      for (const auto& [kid, idx] : p.observations) {
        if (map.keyframe(kid).data->features.descriptors[static_cast<std::size_t>(idx)].bytes == p.descriptor.bytes) {
          found_descriptor = true;
        }
      }
      stale_descriptors += found_descriptor ? 0 : 1;
      if (p.num_observations() < 2 || !(p.max_distance > p.min_distance)) {
        ++bad_points;
        WARN("point " << p.id << ": observations " << p.num_observations() << ", dmin " << p.min_distance << " dmax "
                      << p.max_distance << ", first kf " << p.first_kf << ", ref kf " << p.reference_kf);
      }
    }
    WARN("good points " << good_points << ", with a stale descriptor " << stale_descriptors);
    CHECK(bad_points == 0);
    CHECK(stale_descriptors * 100 <= good_points);
    return 0;
  });
  // The keyframe trajectory lists the good keyframes.
  const Trajectory kfs = s.slam->keyframe_trajectory();
  CHECK(kfs.size() == s.slam->with_map([](const Map& m) { return m.num_keyframes(); }));
}

TEST_CASE("OrbSlam3 sequential mode is deterministic: two runs on 60 frames give bit-identical trajectories",
          "[pipeline][synthetic][determinism]") {
  const SimSegment& seg = sim_segment("easy_00", 100);
  const auto images = head(seg.images, 60);
  const auto stamps = head(seg.stamps, 60);
  auto a = make_slam(seg.camera(), seg.fps);
  const SimRun ra = flowslam::testing::feed(*a, images, stamps);
  auto b = make_slam(seg.camera(), seg.fps);
  const SimRun rb = flowslam::testing::feed(*b, images, stamps);
  REQUIRE(ra.trajectory.size() > 50);
  CHECK(bit_identical(ra.trajectory, rb.trajectory));
  CHECK(bit_identical(a->keyframe_trajectory(), b->keyframe_trajectory()));
  // Per frame: the same reported pose, the same counts and the same keyframe decisions. The shared 100-frame run
  // agrees with both on its first 60 frames (the online pose of frame i depends only on frames <= i).
  const SharedRun& s = easy00_run();
  bool same_frames = true;
  for (std::size_t i = 0; i < 60; ++i) {
    for (const auto* other : {&rb.results[i], &s.run.results[i]}) {
      const TrackResult& x = ra.results[i];
      same_frames = same_frames && x.state == other->state && x.keyframe == other->keyframe &&
                    x.keypoints == other->keypoints && x.matches == other->matches && x.inliers == other->inliers &&
                    x.T_world_cam.has_value() == other->T_world_cam.has_value() &&
                    (!x.T_world_cam || params(*x.T_world_cam) == params(*other->T_world_cam));
    }
  }
  CHECK(same_frames);
  CHECK(a->with_map([](const Map& m) { return m.num_points(); }) == b->with_map([](const Map& m) { return m.num_points(); }));
}

TEST_CASE("OrbSlam3 threaded mode: initializes, tracks, shuts down cleanly, reset() then a second run works",
          "[pipeline][synthetic][threaded]") {
  const SimSegment& seg = sim_segment("easy_00", 100);
  const auto images = head(seg.images, 60);
  const auto stamps = head(seg.stamps, 60);
  auto slam = make_slam(seg.camera(), seg.fps, Scheduling::threaded);
  const SimRun run = flowslam::testing::feed(*slam, images, stamps, /*finish=*/false);
  const RunFigures f = figures(*slam, run.trajectory, stamps, head(seg.T_world_cam, 60));
  WARN("easy_00, 60 frames, threaded: " << describe(f) << "; keyframes processed " << slam->keyframes_processed());
  REQUIRE(f.init_frame.has_value());
  CHECK(*f.init_frame < 30);
  CHECK(f.tracked_fraction >= 0.90);
  CHECK(f.ate_t <= 0.01 * f.path_length);
  for (const TrackResult& r : run.results) CHECK(r.mapping_ms == 0.0);  // local mapping ran in its own thread

  // reset(): maps and trajectory cleared, the next frames initialize a new map.
  slam->reset();
  CHECK(slam->state() == TrackingState::no_images_yet);
  CHECK_FALSE(slam->init_frame().has_value());
  CHECK(slam->frame_records().empty());
  CHECK(slam->trajectory().empty());
  CHECK(slam->num_maps() == 1);
  CHECK(slam->with_map([](const Map& m) { return m.num_keyframes() + m.num_points(); }) == 0);
  // A second run continues the clock (stamps after the first run's) on the same images.
  std::vector<TimestampNs> later;
  for (const TimestampNs t : head(seg.stamps, 30)) later.push_back(t + stamps.back() + 1'000'000'000);
  const SimRun second = flowslam::testing::feed(*slam, head(seg.images, 30), later, /*finish=*/false);
  std::size_t rejected = 0, ok = 0;
  for (const TrackResult& r : second.results) {
    rejected += r.rejected ? 1 : 0;
    ok += r.state == TrackingState::ok ? 1 : 0;
  }
  CHECK(rejected == 0);
  CHECK(slam->init_frame().has_value());
  CHECK(ok >= 25);
  CHECK(second.trajectory.size() >= 26);
  slam->shutdown();
  slam->shutdown();  // idempotent
  CHECK(slam->keyframes_processed() > 0);
}

TEST_CASE("OrbSlam3 reset(): replaying the same sequence (the same stamps) after a reset", "[pipeline][synthetic]") {
  // A user who resets and replays the sequence from its start (ORB-SLAM3's Reset() accepts it) gets every frame
  // rejected: reset() keeps the previous stamp, so the replayed stamps are "not after the previous frame's".
  // Also init_frame() after a reset counts frame ids since construction, not frames since the reset.
  const SimSegment& seg = sim_segment("easy_00", 100);
  auto slam = make_slam(seg.camera(), seg.fps);
  flowslam::testing::feed(*slam, head(seg.images, 12), head(seg.stamps, 12), false);
  REQUIRE(slam->init_frame().has_value());
  const std::int64_t first_init = *slam->init_frame();
  slam->reset();
  const SimRun again = flowslam::testing::feed(*slam, head(seg.images, 12), head(seg.stamps, 12), false);
  std::size_t rejected = 0;
  for (const TrackResult& r : again.results) rejected += r.rejected ? 1 : 0;
  CHECK(rejected == 0);
  REQUIRE(slam->init_frame().has_value());
  CHECK(*slam->init_frame() == first_init);
}

namespace {

/// A Kannala–Brandt camera and the pinhole source it is resampled from: the fisheye (640×480, f = 400,
/// k1 = −0.02, k2 = 0.005; half-FOV 57 deg to the corners, where it compresses radii to 0.64 of a pinhole's) sees
/// only rays inside the wider pinhole render (960×720, f = 360), so every fisheye pixel has a source.
struct FisheyeRig {
  KannalaBrandt fisheye{640, 480, 400.0, 400.0, 320.0, 240.0, KannalaBrandtDistortion{-0.02, 0.005, 0.0, 0.0}};
  sim::CameraIntrinsics source{960, 720, 360.0, 360.0, 480.0, 360.0};
  cv::Mat map_x, map_y;
  bool covered = true;

  FisheyeRig() : map_x(480, 640, CV_32F), map_y(480, 640, CV_32F) {
    for (int v = 0; v < 480; ++v) {
      for (int u = 0; u < 640; ++u) {
        const auto ray = fisheye.unproject(Vec2d(u, v));
        if (!ray || ray->z() <= 0.0) {
          covered = false;
          continue;
        }
        const Vec2d src = source.project(*ray);
        map_x.at<float>(v, u) = static_cast<float>(src.x());
        map_y.at<float>(v, u) = static_cast<float>(src.y());
        if (src.x() < 0.0 || src.y() < 0.0 || src.x() > source.width - 1 || src.y() > source.height - 1) covered = false;
      }
    }
  }
};

}  // namespace

TEST_CASE("OrbSlam3 through a Kannala-Brandt (fisheye) camera: fpv-like indoor_forward_easy, 80 frames",
          "[pipeline][synthetic][fisheye]") {
  // sim/ renders pinhole images only (every fpv-like sequence uses a 640×480 f = 280 pinhole): the fisheye images are
  // resampled from a wider pinhole render of the same poses through KannalaBrandt::unproject.
  const FisheyeRig rig;
  REQUIRE(rig.covered);
  sim::SequenceSpec spec = sim::sequence_spec("indoor_forward_easy");
  spec.camera = rig.source;
  sim::SequenceGenerator gen(spec);
  const int n = 80;
  std::vector<cv::Mat> images;
  std::vector<TimestampNs> stamps;
  std::vector<SE3d> gt;
  for (int i = 0; i < n; ++i) {
    cv::Mat fish;
    cv::remap(gen.render(i).image, fish, rig.map_x, rig.map_y, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    images.push_back(fish);
    stamps.push_back(gen.stamp_ns(i));
    gt.push_back(gen.pose(i));
  }
  auto slam = make_slam(AnyCamera(rig.fisheye), spec.fps);
  const SimRun run = flowslam::testing::feed(*slam, images, stamps);
  const RunFigures f = figures(*slam, run.trajectory, stamps, gt);
  WARN("indoor_forward_easy through KannalaBrandt, 80 frames: " << describe(f) << ", maps " << slam->num_maps()
                                                                << "; run " << run.seconds << " s");
  REQUIRE(f.init_frame.has_value());
  CHECK(*f.init_frame < 30);
  CHECK(f.tracked_fraction >= 0.95);
  CHECK(f.ate_t <= 0.01 * f.path_length);
  slam->with_map([](const Map& map) {
    flowslam::testing::check_map_structure(map);
    return 0;
  });
}

namespace {

/// A sequential run over easy_00 frames 0–49 with bad input injected: six refused images after frame 14, frame 15 as
/// BGR, a duplicate of frame 19 (later stamp), and a black frame at 21 (stamp of frame 21) instead of frame 21.
struct BadInputRun {
  std::unique_ptr<OrbSlam3> slam;
  TrackResult before_any;                 ///< an empty image before the first frame
  std::vector<TrackResult> refused;       ///< after frame 14
  std::vector<std::size_t> records_after_refused;
  std::size_t records_before_refused = 0;
  std::vector<TrackResult> good;          ///< frames 0–20 (index = frame), duplicate excluded
  TrackResult duplicate, black;
  std::size_t current_keypoints = 0, current_matches = 0, current_matched = 0;  ///< after frame 20
  std::size_t keyframes_before_black = 0;
  std::vector<TrackResult> after;         ///< frames 22–49
};

const BadInputRun& bad_input_run() {
  static const BadInputRun shared = [] {
    const SimSegment& seg = sim_segment("easy_00", 100);
    BadInputRun b;
    b.slam = make_slam(seg.camera(), seg.fps);
    OrbSlam3& slam = *b.slam;
    b.before_any = slam.track(cv::Mat(), seg.stamps[0]);
    for (std::size_t i = 0; i < 15; ++i) b.good.push_back(slam.track(seg.images[i], seg.stamps[i]));
    b.records_before_refused = slam.frame_records().size();
    const TimestampNs next = seg.stamps[15];
    cv::Mat small, deep, bgr;
    cv::resize(seg.images[15], small, cv::Size(320, 240));
    seg.images[15].convertTo(deep, CV_16U, 256.0);
    const cv::Mat two_channels(480, 640, CV_8UC2, cv::Scalar(0, 0));
    const std::vector<std::pair<cv::Mat, TimestampNs>> refused = {
        {cv::Mat(), next},     {small, next}, {deep, next}, {seg.images[15], seg.stamps[14]},
        {seg.images[15], seg.stamps[14] - 1}, {two_channels, next}};
    for (const auto& [image, stamp] : refused) {
      b.refused.push_back(slam.track(image, stamp));
      b.records_after_refused.push_back(slam.frame_records().size());
    }
    cv::cvtColor(seg.images[15], bgr, cv::COLOR_GRAY2BGR);
    b.good.push_back(slam.track(bgr, seg.stamps[15]));
    for (std::size_t i = 16; i < 20; ++i) b.good.push_back(slam.track(seg.images[i], seg.stamps[i]));
    b.duplicate = slam.track(seg.images[19], seg.stamps[19] + 1'000'000);
    b.good.push_back(slam.track(seg.images[20], seg.stamps[20]));
    b.current_keypoints = slam.current_keypoints().size();
    b.current_matches = slam.current_matches().size();
    b.current_matched = static_cast<std::size_t>(
        std::count_if(slam.current_matches().begin(), slam.current_matches().end(), [](MapPointId m) { return m >= 0; }));
    b.keyframes_before_black = slam.with_map([](const Map& m) { return m.num_keyframes(); });
    b.black = slam.track(cv::Mat::zeros(480, 640, CV_8U), seg.stamps[21]);
    for (std::size_t i = 22; i < 50; ++i) b.after.push_back(slam.track(seg.images[i], seg.stamps[i]));
    slam.shutdown();
    return b;
  }();
  return shared;
}

}  // namespace

TEST_CASE("OrbSlam3 bad input: refused with a clear message and the state unchanged, tracking continues",
          "[pipeline][synthetic][bad-input]") {
  const BadInputRun& b = bad_input_run();
  // Before any image: refused too, the state stays no_images_yet.
  CHECK(b.before_any.rejected);
  CHECK(b.before_any.state == TrackingState::no_images_yet);
  REQUIRE(b.good.size() == 21);
  REQUIRE(b.good[14].state == TrackingState::ok);
  const std::vector<std::string> words = {"empty image", "320x240, expected 640x480", "not 8-bit",
                                          "not after",   "not after",                 "2 channels"};
  REQUIRE(b.refused.size() == words.size());
  for (std::size_t k = 0; k < words.size(); ++k) {
    const TrackResult& r = b.refused[k];
    INFO("refused image " << k << ": " << r.message);
    CHECK(r.rejected);
    CHECK(r.state == TrackingState::ok);
    CHECK_FALSE(r.T_world_cam.has_value());
    CHECK_FALSE(r.keyframe);
    CHECK(r.keypoints == 0);
    CHECK(r.message.find(words[k]) != std::string::npos);
    CHECK(b.records_after_refused[k] == b.records_before_refused);  // no frame recorded
  }
  // The next good frames track (frame 15 given as BGR is converted); the current keypoints and matches are exposed.
  for (std::size_t i = 15; i < b.good.size(); ++i) {
    CHECK_FALSE(b.good[i].rejected);
    CHECK(b.good[i].state == TrackingState::ok);
  }
  CHECK(b.current_keypoints == b.current_matches);
  CHECK(b.current_matched > 100);
  // A duplicated frame (the same image again, a later stamp) keeps tracking.
  CHECK_FALSE(b.duplicate.rejected);
  CHECK(b.duplicate.state == TrackingState::ok);
  CHECK(b.duplicate.inliers > 100);
}

TEST_CASE("OrbSlam3 bad input: a black frame in the middle of tracking is reported lost, then relocalized",
          "[pipeline][synthetic][bad-input]") {
  const BadInputRun& b = bad_input_run();
  REQUIRE(b.keyframes_before_black > 10);  // > new_map_min_keyframes: RECENTLY_LOST, not a map reset
  CHECK_FALSE(b.black.rejected);
  CHECK(b.black.keypoints == 0);
  CHECK(b.black.state == TrackingState::recently_lost);
  CHECK_FALSE(b.black.T_world_cam.has_value());
  std::size_t first_ok = b.after.size();
  std::ostringstream states;
  for (std::size_t k = 0; k < b.after.size(); ++k) {
    CHECK_FALSE(b.after[k].rejected);
    states << ' ' << 22 + k << ':' << to_string(b.after[k].state) << '/' << b.after[k].matches << '/'
           << b.after[k].inliers;
    if (b.after[k].state == TrackingState::ok && first_ok == b.after.size()) first_ok = k;
  }
  WARN("after the black frame at 21 (frame:state/matches/inliers):" << states.str() << "; relocalizations "
                                                                     << b.slam->relocalizations());
  CHECK(first_ok < 3);                 // relocalized within 3 frames (measured: at frame 22)
  for (std::size_t k = b.after.size() - 20; k < b.after.size(); ++k) CHECK(b.after[k].state == TrackingState::ok);
  CHECK(b.slam->num_maps() == 1);      // relocalized into the same map
  CHECK(b.slam->relocalizations() >= 1);
}

TEST_CASE("OrbSlam3 after a relocalization the next frames keep tracking (no relapse into RECENTLY_LOST)",
          "[pipeline][synthetic][bad-input]") {
  // Was [!mayfail]: the keyframe database's raw shared-word count made the two 5×-feature initial keyframes the only
  // relocalization candidates, so the tracker relocalized against keyframe 0 and the next frame's
  // TrackReferenceKeyFrame (60 BoW matches, 3 inliers) relapsed into RECENTLY_LOST. With the shared words counted as a
  // fraction of the larger word set (map/keyframe_database.hpp) it relocalizes once and tracks every frame after.
  const BadInputRun& b = bad_input_run();
  std::size_t first_ok = b.after.size();
  for (std::size_t k = 0; k < b.after.size(); ++k) {
    if (b.after[k].state == TrackingState::ok && first_ok == b.after.size()) first_ok = k;
  }
  REQUIRE(first_ok < b.after.size());
  for (std::size_t k = first_ok; k < b.after.size(); ++k) {
    INFO("frame " << 22 + k << ": matches " << b.after[k].matches << ", inliers " << b.after[k].inliers);
    CHECK(b.after[k].state == TrackingState::ok);
  }
  CHECK(b.slam->relocalizations() == 1);
}

TEST_CASE("OrbSlam3 with Camera.newWidth/newHeight: a resized camera, input images of the original size",
          "[pipeline][synthetic][resize]") {
  const SimSegment& seg = sim_segment("easy_00", 100);
  const AnyCamera resized = seg.camera().resized(480, 360);
  REQUIRE(resized.width() == 480);
  REQUIRE(resized.K()(0, 0) == Approx(240.0));
  auto slam = make_slam(resized, seg.fps, Scheduling::sequential, cv::Size(640, 480));
  // An image of the camera's (resized) size is refused: the input size is the original one.
  cv::Mat small;
  cv::resize(seg.images[0], small, cv::Size(480, 360));
  const TrackResult refused = slam->track(small, seg.stamps[0]);
  CHECK(refused.rejected);
  CHECK(refused.message.find("expected 640x480") != std::string::npos);
  const SimRun run = flowslam::testing::feed(*slam, head(seg.images, 40), head(seg.stamps, 40));
  const RunFigures f = figures(*slam, run.trajectory, head(seg.stamps, 40), head(seg.T_world_cam, 40));
  WARN("easy_00 at 480x360 from 640x480 input, 40 frames: " << describe(f));
  REQUIRE(f.init_frame.has_value());
  CHECK(*f.init_frame < 30);
  CHECK(f.tracked_fraction >= 0.95);
  CHECK(f.ate_t <= 0.01 * f.path_length);
  // Keypoints live in the resized image.
  for (const Keypoint& kp : slam->current_keypoints()) {
    CHECK(kp.pt.x() < 480.0f);
    CHECK(kp.pt.y() < 360.0f);
  }
}
