// SPDX-License-Identifier: BSD-3-Clause
// Tests: the OrbSlam3 preset on real TartanAir hospital P000 (189 frames; skipped where ../shared/data is absent).
#include "helpers.hpp"  // presets.hpp first (glog's CHECK), then Catch2

#include <algorithm>

#include "flowslam/io/dataset/open_dataset.hpp"
#include "support/data.hpp"

using namespace flowslam;

TEST_CASE("OrbSlam3 on real TartanAir hospital P000 (189 frames, sequential)", "[pipeline][real-data]") {
  FLOWSLAM_REQUIRE_DATA(dir, "tartanair_hospital_P000_189");
  const AnyDataset dataset = open_dataset(dir);
  REQUIRE(dataset.size() == 189);
  REQUIRE(dataset.has_ground_truth());
  const CameraCalibration& calib = dataset.camera();
  SlamConfig config;
  config.fps = calib.fps;
  OrbMatchingConfig orb;
  orb.extractor = OrbExtractorConfig::from(dataset.settings().orb);
  OrbSlam3 slam(make_camera(calib), flowslam::testing::vocabulary(), config, OrbMatching(orb), {}, {},
                cv::Size(calib.width, calib.height));
  const RunSummary s = run_sequence(slam, dataset);

  REQUIRE(s.init_frame.has_value());
  const auto init = static_cast<std::size_t>(*s.init_frame);
  std::size_t after = 0, tracked_after = 0, rejected = 0;
  for (const FrameRow& r : s.rows) {
    rejected += r.rejected ? 1 : 0;
    if (r.index <= init) continue;
    ++after;
    tracked_after += r.state == TrackingState::ok ? 1 : 0;
  }
  const double fraction = static_cast<double>(tracked_after) / static_cast<double>(after);
  REQUIRE(s.ate.has_value());
  const auto early = evaluate_against(dataset, s.trajectory, 25, 100);
  REQUIRE(early.has_value());
  // The low-texture stretch where ORB-SLAM3 struggles (frames 110–145): our states and inliers there.
  int min_inliers = 1 << 30;
  std::size_t ok_stretch = 0;
  for (std::size_t i = 110; i < 146; ++i) {
    ok_stretch += s.rows[i].state == TrackingState::ok ? 1 : 0;
    min_inliers = std::min(min_inliers, s.rows[i].inliers);
  }
  const auto stretch = evaluate_against(dataset, s.trajectory, 110, 146);
  WARN("hospital P000: init frame " << init << ", tracked " << s.tracked_frames << "/" << s.frames
       << " (after init " << tracked_after << "/" << after << "), maps " << s.maps << ", keyframes " << s.keyframes
       << ", points " << s.map_points << ", ATE_T " << s.ate->ate_t.rmse << " m (scale " << s.ate->scale
       << ", ATE_R " << s.ate->ate_r_deg.rmse << " deg), ATE_T frames 25-100 " << early->ate_t.rmse
       << " m, frames 110-145: " << ok_stretch << "/36 OK, min inliers " << min_inliers << ", ATE_T there "
       << (stretch ? stretch->ate_t.rmse : -1.0) << " m; mean tracking " << s.mean_tracking_ms << " ms/frame, mapping "
       << s.mean_mapping_ms_per_keyframe << " ms/keyframe");

  CHECK(rejected == 0);
  CHECK(init <= 30);  // issue #4: by frame 30 (ORB-SLAM3 v1.0 here: 25; measured 25 with TartanAir's true grey)
  CHECK(fraction >= 0.95);
  CHECK(s.maps == 1);
  CHECK(s.ate->ate_t.rmse <= 0.59);     // issue #4: <= ORB-SLAM3's median 0.59 m (measured 0.162 m)
  CHECK(early->ate_t.rmse <= 0.05);     // issue #4: <= 0.05 m over frames 25–100
  CHECK(s.trajectory.size() == s.tracked_frames);
  CHECK(s.keyframes >= 10);
  CHECK(s.map_points >= 1000);
}
