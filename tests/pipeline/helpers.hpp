// SPDX-License-Identifier: BSD-3-Clause
// Pipeline test support: the committed vocabulary, rendered synthetic segments (cached), runs and their figures.
#pragma once

// Ceres (through presets.hpp) pulls in glog, whose CHECK replaces Catch2's: include it first, then Catch2.
#include "flowslam/pipeline/presets.hpp"
#undef CHECK

#include <catch2/catch.hpp>

#include <chrono>
#include <cmath>
#include <cstddef>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "flowslam/eval/evaluate.hpp"
#include "flowslam/features/vocabulary.hpp"
#include "flowslam/io/camera_factory.hpp"
#include "flowslam/io/trajectory.hpp"
#include "flowslam/pipeline/runner.hpp"
#include "flowslam/sim/sequence.hpp"
#include "flowslam/sim/suites.hpp"
#include "flowslam/sim/writer.hpp"

namespace flowslam::testing {

/// The committed vocabulary (models/vocabulary), loaded once.
inline std::shared_ptr<const Vocabulary> vocabulary() {
  static const auto voc = std::make_shared<const Vocabulary>(Vocabulary::load_binary(FLOWSLAM_VOCABULARY_PATH));
  return voc;
}

/// A rendered segment of a synthetic sequence: gray images, stamps, GT poses and the camera of its settings.
struct SimSegment {
  std::string name;
  std::vector<cv::Mat> images;
  std::vector<TimestampNs> stamps;
  std::vector<SE3d> T_world_cam;
  double fps = 0.0;
  CameraCalibration calibration;

  [[nodiscard]] std::size_t size() const noexcept { return images.size(); }
  [[nodiscard]] AnyCamera camera() const { return make_camera(calibration); }
};

/// The first `n` frames of the named sequence, rendered once per process (rendering dominates otherwise).
inline const SimSegment& sim_segment(const std::string& name, int n) {
  static std::map<std::pair<std::string, int>, SimSegment> cache;
  const auto key = std::make_pair(name, n);
  if (const auto it = cache.find(key); it != cache.end()) return it->second;
  const sim::SequenceSpec spec = sim::sequence_spec(name);
  sim::SequenceGenerator gen(spec);
  SimSegment s;
  s.name = name;
  s.fps = spec.fps;
  s.calibration = sim::sequence_settings(spec).camera;
  for (int i = 0; i < n && i < gen.size(); ++i) {
    s.images.push_back(gen.render(i).image);
    s.stamps.push_back(gen.stamp_ns(i));
    s.T_world_cam.push_back(gen.pose(i));
  }
  return cache.emplace(key, std::move(s)).first->second;
}

/// A Slam on the segment's camera with the segment's frame rate.
inline std::unique_ptr<OrbSlam3> make_slam(const AnyCamera& camera, double fps,
                                           Scheduling scheduling = Scheduling::sequential,
                                           std::optional<cv::Size> input_size = std::nullopt) {
  SlamConfig config;
  config.fps = fps;
  config.scheduling = scheduling;
  return std::make_unique<OrbSlam3>(camera, vocabulary(), config, OrbMatching{}, PyramidLevelWeighting{},
                                    CeresBackend{}, input_size);
}

/// Every TrackResult of a run.
struct SimRun {
  std::vector<TrackResult> results;
  Trajectory trajectory;  ///< slam.trajectory() after the run (tracked frames of the largest map)
  double seconds = 0.0;
};

/// Feeds frames [0, n) of `images` (stamps `stamps`) to `slam`; shutdown() at the end when `finish`.
inline SimRun feed(OrbSlam3& slam, const std::vector<cv::Mat>& images, const std::vector<TimestampNs>& stamps,
                   bool finish = true) {
  SimRun run;
  const auto t0 = std::chrono::steady_clock::now();
  for (std::size_t i = 0; i < images.size(); ++i) run.results.push_back(slam.track(images[i], stamps[i]));
  if (finish) slam.shutdown();
  run.trajectory = slam.trajectory();
  run.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return run;
}

/// Figures of a run against its ground truth.
struct RunFigures {
  std::optional<std::int64_t> init_frame;
  std::size_t after_init = 0;    ///< frames after the initialization frame
  std::size_t tracked_after = 0;  ///< of those, with a pose in the final records (state OK)
  double tracked_fraction = 0.0;
  double ate_t = -1.0;           ///< Sim(3) ATE_T RMSE over the tracked frames [m]
  double path_length = 0.0;      ///< GT path length over the tracked frames [m]
  double scale = 0.0;
  std::size_t matched = 0;
};

/// GT as a Trajectory.
inline Trajectory gt_trajectory(const std::vector<TimestampNs>& stamps, const std::vector<SE3d>& poses) {
  Trajectory t;
  t.stamps_ns = stamps;
  t.poses = poses;
  return t;
}

inline RunFigures figures(const OrbSlam3& slam, const Trajectory& est, const std::vector<TimestampNs>& stamps,
                          const std::vector<SE3d>& gt_poses) {
  RunFigures f;
  f.init_frame = slam.init_frame();
  if (f.init_frame) {
    for (const TrackedFrame& r : slam.frame_records()) {
      if (r.frame_id <= *f.init_frame) continue;
      ++f.after_init;
      f.tracked_after += r.has_pose ? 1 : 0;
    }
    f.tracked_fraction = f.after_init > 0 ? static_cast<double>(f.tracked_after) / static_cast<double>(f.after_init) : 0.0;
  }
  if (est.size() >= 3) {
    EvaluationConfig config;
    config.time_arithmetic = TimeArithmetic::exact;
    const EvaluationReport rep = evaluate_trajectory(gt_trajectory(stamps, gt_poses), est, config);
    f.ate_t = rep.ate_t.rmse;
    f.scale = rep.scale;
    f.matched = rep.n_matched;
    // GT path length over the span of the tracked frames.
    std::size_t b = 0, e = stamps.size();
    while (b < stamps.size() && stamps[b] < est.stamps_ns.front()) ++b;
    while (e > b && stamps[e - 1] > est.stamps_ns.back()) --e;
    for (std::size_t i = b + 1; i < e; ++i) f.path_length += (gt_poses[i].translation() - gt_poses[i - 1].translation()).norm();
  }
  return f;
}

/// Structural checks of a map: the spanning tree is a tree rooted at the first keyframe, parent/children agree,
/// observations and keyframe slots agree, and covisibility weights agree wherever both sides hold the edge.
/// Returns the number of one-sided edges (ORB-SLAM3's UpdateConnections leaves the other side's dropped edge stale).
inline std::size_t check_map_structure(const Map& map) {
  const auto good = map.good_keyframes();
  REQUIRE(!good.empty());
  CHECK(good.front() == map.first_keyframe());
  CHECK(map.keyframe(map.first_keyframe()).parent == kNone);
  std::size_t one_sided = 0, tree_errors = 0, cycle_errors = 0, child_errors = 0, weight_errors = 0, slot_errors = 0;
  for (const KeyFrameId k : good) {
    const KeyFrame& kf = map.keyframe(k);
    if (k != map.first_keyframe()) {
      if (kf.parent < 0 || map.keyframe(kf.parent).bad || !map.keyframe(kf.parent).children.contains(k)) ++tree_errors;
      // Walking up the parents reaches the root in fewer steps than there are keyframes (no cycle).
      KeyFrameId up = k;
      std::size_t steps = 0;
      while (up != map.first_keyframe() && up >= 0 && steps <= good.size()) {
        up = map.keyframe(up).parent;
        ++steps;
      }
      if (up != map.first_keyframe()) ++cycle_errors;
    }
    for (const KeyFrameId c : kf.children) {
      if (map.keyframe(c).bad || map.keyframe(c).parent != k) ++child_errors;
    }
    for (const auto& [other, w] : kf.connections) {
      if (map.keyframe(other).bad) continue;
      const int back = map.keyframe(other).weight(k);
      if (back == 0) ++one_sided;
      else if (back != w) ++weight_errors;
    }
    for (std::size_t i = 0; i < kf.map_points.size(); ++i) {
      const MapPointId pid = kf.map_points[i];
      if (pid >= 0 && !map.point(pid).bad) {
        // Every slot of a good point is one of its observations at that index (the converse may not hold: a
        // keyframe may have dropped the match only).
        if (map.point(pid).index_in(k) != static_cast<int>(i)) ++slot_errors;
      }
    }
  }
  for (const MapPoint& p : map.points()) {
    if (p.bad) continue;
    for (const auto& [k, idx] : p.observations) {
      if (map.keyframe(k).bad) ++tree_errors;
      (void)idx;
    }
  }
  CHECK(tree_errors == 0);
  CHECK(cycle_errors == 0);
  CHECK(child_errors == 0);
  CHECK(weight_errors == 0);
  CHECK(slot_errors == 0);
  return one_sided;
}

}  // namespace flowslam::testing
