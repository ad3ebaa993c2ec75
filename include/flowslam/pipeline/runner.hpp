// SPDX-License-Identifier: BSD-3-Clause
// flowslam/pipeline: runs a Slam over a dataset and summarizes it (what flowslam_run, the study and the tests share).
#pragma once

#include <chrono>
#include <cstdio>
#include <functional>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "flowslam/eval/evaluate.hpp"
#include "flowslam/io/dataset/open_dataset.hpp"
#include "flowslam/pipeline/frame.hpp"
#include "flowslam/pipeline/slam.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// One row of `--frames-csv`: the data behind the paper's per-frame figures.
struct FrameRow {
  std::size_t index = 0;
  TimestampNs stamp = 0;
  TrackingState state = TrackingState::no_images_yet;
  bool rejected = false;
  bool keyframe = false;
  int keypoints = 0, matches = 0, inliers = 0;
  double load_ms = 0.0, extract_ms = 0.0, tracking_ms = 0.0, mapping_ms = 0.0, loop_closing_ms = 0.0;
  std::string message;
};

/// Fault injection for the bad-input and relocalization tests.
struct RunFaults {
  int blackout_start = -1;  ///< frames [start, start + count) are replaced by black images
  int blackout_count = 0;
  /// A kidnap: from frame `kidnap_at` on, frame i shows the image of frame kidnap_to + (i − kidnap_at) (an earlier
  /// place, so relocalization must recognize it; the stamps go on increasing). No ATE is computed for such a run.
  int kidnap_at = -1;
  int kidnap_to = 0;
};

struct RunOptions {
  std::size_t max_frames = 0;  ///< 0: all
  bool progress = false;       ///< a progress bar on stderr
  /// Feed the frames at their time stamps, as ORB-SLAM3's examples do (they sleep until the next frame is due): in
  /// threaded mode this gives local mapping the time it has on a live camera, which drives keyframe insertion.
  bool realtime = false;
  RunFaults faults{};
};

/// What flowslam_run reports (issue #4's JSON summary).
struct RunSummary {
  std::size_t frames = 0;
  std::size_t tracked_frames = 0;  ///< state OK, the initialization frames included
  std::optional<std::int64_t> init_frame;
  std::size_t keyframes = 0;       ///< good keyframes of the largest map
  std::size_t map_points = 0;      ///< good points of the largest map
  int maps = 0;
  int relocalizations = 0;
  int loops_closed = 0;
  std::vector<LoopClosure> loop_closures;  ///< each corrected loop (keyframes, frame, correction)
  double mean_ms_per_frame = 0.0;  ///< image loading + tracking (local mapping excluded)
  double mean_tracking_ms = 0.0;
  double mean_mapping_ms_per_keyframe = 0.0;
  std::optional<EvaluationReport> ate;  ///< Sim(3) over every tracked frame of the largest map, when GT exists
  Trajectory trajectory;                ///< every tracked frame of the largest map (T_world_cam)
  Trajectory keyframe_trajectory;
  std::vector<FrameRow> rows;
};

/// The dataset's ground truth as a Trajectory (frames without GT skipped).
[[nodiscard]] inline Trajectory ground_truth(const AnyDataset& dataset) {
  Trajectory gt;
  for (const auto& f : dataset.frames()) {
    if (!f.T_world_cam) continue;
    gt.stamps_ns.push_back(f.t_ns);
    gt.poses.push_back(*f.T_world_cam);
  }
  return gt;
}

/// Sim(3)-aligned ATE of `est` against the dataset's GT, optionally on GT frames [start, end) only.
[[nodiscard]] inline std::optional<EvaluationReport> evaluate_against(const AnyDataset& dataset, const Trajectory& est,
                                                                      std::optional<std::size_t> start = std::nullopt,
                                                                      std::optional<std::size_t> end = std::nullopt) {
  Trajectory gt = ground_truth(dataset);
  if (gt.size() < 3 || est.size() < 3) return std::nullopt;
  if (start || end) {
    const std::size_t b = std::min(start.value_or(0), gt.size()), e = std::min(end.value_or(gt.size()), gt.size());
    gt = slice_trajectory(gt, b, e);
    Trajectory cut;
    for (std::size_t i = 0; i < est.size(); ++i) {
      if (!gt.stamps_ns.empty() && est.stamps_ns[i] >= gt.stamps_ns.front() && est.stamps_ns[i] <= gt.stamps_ns.back()) {
        cut.stamps_ns.push_back(est.stamps_ns[i]);
        cut.poses.push_back(est.poses[i]);
      }
    }
    if (cut.size() < 3) return std::nullopt;
    EvaluationConfig config;
    config.time_arithmetic = TimeArithmetic::exact;
    return evaluate_trajectory(gt, cut, config);
  }
  EvaluationConfig config;
  config.time_arithmetic = TimeArithmetic::exact;
  try {
    return evaluate_trajectory(gt, est, config);
  } catch (const Error&) {
    return std::nullopt;
  }
}

/// Feeds every frame of `dataset` to `slam` (images loaded lazily, their loading timed), then summarizes.
/// A frame whose image cannot be read is passed on as an empty image, which track() rejects with a message.
template <class SlamT>
RunSummary run_sequence(SlamT& slam, const AnyDataset& dataset, const RunOptions& options = {}) {
  RunSummary s;
  const std::size_t n = options.max_frames > 0 ? std::min(options.max_frames, dataset.size()) : dataset.size();
  const RunFaults& faults = options.faults;
  // A kidnap shows earlier images at the later frames' stamps: every image index stays below the frame index.
  if (faults.kidnap_at >= 0 && (faults.kidnap_to < 0 || faults.kidnap_to >= faults.kidnap_at)) {
    throw Error("kidnap: the target frame must come before the kidnap frame");
  }
  double sum_frame_ms = 0.0, sum_track_ms = 0.0;
  std::size_t timed = 0;
  const auto run_start = std::chrono::steady_clock::now();
  for (std::size_t i = 0; i < n; ++i) {
    FrameRow row;
    row.index = i;
    row.stamp = dataset.frames()[i].t_ns;
    if (options.realtime) {
      std::this_thread::sleep_until(run_start + std::chrono::nanoseconds(row.stamp - dataset.frames().front().t_ns));
    }
    const auto t0 = std::chrono::steady_clock::now();
    cv::Mat image;
    try {
      const bool kidnapped = faults.kidnap_at >= 0 && static_cast<int>(i) >= faults.kidnap_at;
      image = dataset.load_image(kidnapped ? i - static_cast<std::size_t>(faults.kidnap_at - faults.kidnap_to) : i);
    } catch (const Error& e) {
      row.message = e.what();
    }
    const int bs = faults.blackout_start;
    if (bs >= 0 && static_cast<int>(i) >= bs && static_cast<int>(i) < bs + faults.blackout_count &&
        !image.empty()) {
      image = cv::Mat::zeros(image.size(), image.type());
    }
    row.load_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const TrackResult r = slam.track(image, row.stamp);
    row.state = r.state;
    row.rejected = r.rejected;
    row.keyframe = r.keyframe;
    row.keypoints = r.keypoints;
    row.matches = r.matches;
    row.inliers = r.inliers;
    row.tracking_ms = r.tracking_ms;
    row.extract_ms = r.extract_ms;
    row.mapping_ms = r.mapping_ms;
    row.loop_closing_ms = r.loop_closing_ms;
    if (!r.message.empty()) row.message = row.message.empty() ? r.message : row.message + "; " + r.message;
    if (!r.rejected) {
      sum_frame_ms += row.load_ms + row.tracking_ms;
      sum_track_ms += row.tracking_ms;
      ++timed;
    }
    s.rows.push_back(row);
    if (options.progress) {
      const int width = 40;
      const int filled = static_cast<int>(width * (i + 1) / n);
      std::fprintf(stderr, "\r[%s%s] %zu/%zu %-14s kf %zu", std::string(static_cast<std::size_t>(filled), '#').c_str(),
                   std::string(static_cast<std::size_t>(width - filled), '.').c_str(), i + 1, n, to_string(r.state),
                   static_cast<std::size_t>(slam.keyframes_processed()));
      if (i + 1 == n) std::fprintf(stderr, "\n");
    }
  }
  slam.shutdown();
  s.frames = n;
  s.init_frame = slam.init_frame();
  s.maps = slam.num_maps();
  s.relocalizations = slam.relocalizations();
  s.loops_closed = slam.loops_closed();
  s.loop_closures = slam.loop_closures();
  const int largest = slam.largest_map();
  s.trajectory = slam.trajectory(largest);
  s.keyframe_trajectory = slam.keyframe_trajectory(largest);
  for (const TrackedFrame& r : slam.frame_records()) s.tracked_frames += r.has_pose ? 1 : 0;
  slam.with_atlas([&](const auto& maps) {
    const Map& m = *maps[static_cast<std::size_t>(largest)];
    s.keyframes = m.num_keyframes();
    s.map_points = m.num_points();
    return 0;
  });
  s.mean_ms_per_frame = timed > 0 ? sum_frame_ms / static_cast<double>(timed) : 0.0;
  s.mean_tracking_ms = timed > 0 ? sum_track_ms / static_cast<double>(timed) : 0.0;
  s.mean_mapping_ms_per_keyframe =
      slam.keyframes_processed() > 0 ? slam.mapping_ms_total() / slam.keyframes_processed() : 0.0;
  if (dataset.has_ground_truth() && faults.kidnap_at < 0) s.ate = evaluate_against(dataset, s.trajectory);
  return s;
}

/// The JSON summary of flowslam_run.
[[nodiscard]] inline std::string summary_json(const RunSummary& s, const std::string& preset, const std::string& dataset) {
  std::ostringstream o;
  o.precision(10);
  o << "{\n  \"preset\": \"" << preset << "\",\n  \"dataset\": \"" << dataset << "\",\n";
  o << "  \"frames\": " << s.frames << ",\n  \"tracked_frames\": " << s.tracked_frames << ",\n";
  o << "  \"init_frame\": " << (s.init_frame ? std::to_string(*s.init_frame) : "null") << ",\n";
  o << "  \"keyframes\": " << s.keyframes << ",\n  \"map_points\": " << s.map_points << ",\n  \"maps\": " << s.maps
    << ",\n  \"relocalizations\": " << s.relocalizations << ",\n  \"loops_closed\": " << s.loops_closed << ",\n";
  o << "  \"loop_closures\": [";
  for (std::size_t i = 0; i < s.loop_closures.size(); ++i) {
    const LoopClosure& c = s.loop_closures[i];
    o << (i > 0 ? ", " : "") << "{\"frame\": " << c.frame_id << ", \"current_kf\": " << c.current_kf
      << ", \"matched_kf\": " << c.matched_kf << ", \"scale\": " << c.scale << ", \"shift\": " << c.shift
      << ", \"matches\": " << c.matches << ", \"fused\": " << c.fused << ", \"global_ba\": "
      << (c.global_ba ? "true" : "false") << "}";
  }
  o << "],\n";
  o << "  \"mean_ms_per_frame\": " << s.mean_ms_per_frame << ",\n  \"mean_tracking_ms\": " << s.mean_tracking_ms
    << ",\n  \"mean_mapping_ms_per_keyframe\": " << s.mean_mapping_ms_per_keyframe;
  if (s.ate) {
    o << ",\n  \"ate_t_rmse\": " << s.ate->ate_t.rmse << ",\n  \"ate_r_rmse_deg\": " << s.ate->ate_r_deg.rmse
      << ",\n  \"ate_r_fitted_rmse_deg\": " << s.ate->ate_r_fitted_deg.rmse << ",\n  \"scale\": " << s.ate->scale
      << ",\n  \"ate_matched_frames\": " << s.ate->n_matched;
  }
  o << "\n}\n";
  return o.str();
}

/// The `--frames-csv` table.
[[nodiscard]] inline std::string frames_csv(const RunSummary& s) {
  std::ostringstream o;
  o << "index,stamp_ns,state,rejected,keyframe,keypoints,matches,inliers,load_ms,extract_ms,tracking_ms,mapping_ms,"
       "loop_closing_ms,message\n";
  for (const FrameRow& r : s.rows) {
    std::string msg = r.message;
    for (char& c : msg) {
      if (c == ',' || c == '\n') c = ' ';
    }
    o << r.index << ',' << r.stamp << ',' << to_string(r.state) << ',' << (r.rejected ? 1 : 0) << ','
      << (r.keyframe ? 1 : 0) << ',' << r.keypoints << ',' << r.matches << ',' << r.inliers << ',' << r.load_ms << ','
      << r.extract_ms << ',' << r.tracking_ms << ',' << r.mapping_ms << ',' << r.loop_closing_ms << ',' << msg << '\n';
  }
  return o.str();
}

FLOWSLAM_END_NAMESPACE
