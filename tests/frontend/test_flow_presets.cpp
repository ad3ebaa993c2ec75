// SPDX-License-Identifier: BSD-3-Clause
// Tests: the flow presets end to end (FlowAssociation<DisFlow> with uniform and learned-confidence weighting) beside
// OrbSlam3, on the first frames of the synthetic tartan-like easy_00 rendered in memory; OF with the oracle flow.
// Ceres (through presets.hpp) pulls in glog, whose CHECK replaces Catch2's: include it first, then Catch2.
#include "flowslam/pipeline/presets.hpp"
#undef CHECK

#include <catch2/catch.hpp>

#include <chrono>
#include <cstddef>
#include <filesystem>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "flowslam/eval/evaluate.hpp"
#include "flowslam/features/vocabulary.hpp"
#include "flowslam/io/camera_factory.hpp"
#include "flowslam/sim/oracle_confidence.hpp"
#include "flowslam/sim/oracle_flow.hpp"
#include "flowslam/sim/sequence.hpp"
#include "flowslam/sim/suites.hpp"
#include "flowslam/sim/writer.hpp"

using namespace flowslam;

namespace {

constexpr int kFrames = 60;

std::shared_ptr<const Vocabulary> vocabulary() {
  static const auto voc = std::make_shared<const Vocabulary>(Vocabulary::load_binary(
      (std::filesystem::path(FLOWSLAM_SOURCE_DIR) / "models" / "vocabulary" / "flowslam_orb_k10_L5.bin").string()));
  return voc;
}

/// The first kFrames frames of easy_00 (gray images, stamps, GT), rendered once per process.
struct Segment {
  std::vector<cv::Mat> images;
  std::vector<TimestampNs> stamps;
  Trajectory gt;
  double fps = 0.0;
  CameraCalibration calibration;
};
const Segment& easy_00() {
  static const Segment seg = [] {
    const sim::SequenceSpec spec = sim::sequence_spec("easy_00");
    sim::SequenceGenerator gen(spec);
    Segment s;
    s.fps = spec.fps;
    s.calibration = sim::sequence_settings(spec).camera;
    for (int i = 0; i < kFrames && i < gen.size(); ++i) {
      s.images.push_back(gen.render(i).image);
      s.stamps.push_back(gen.stamp_ns(i));
      s.gt.stamps_ns.push_back(gen.stamp_ns(i));
      s.gt.poses.push_back(gen.pose(i));
    }
    return s;
  }();
  return seg;
}

/// DIS with the forward-backward confidence (a real per-pixel confidence for OF-U); the ultrafast preset keeps
/// the test in seconds (PRESET_MEDIUM triples the local-mapping time: ~6 flows per keyframe, two DIS calls each).
DisFlow dis() { return DisFlow(DisFlowOptions{cv::DISOpticalFlow::PRESET_ULTRAFAST, true}); }

template <class S>
std::unique_ptr<S> make_slam(const Segment& seg, Scheduling scheduling = Scheduling::sequential) {
  const AnyCamera camera = make_camera(seg.calibration);
  if constexpr (std::is_same_v<S, OrbSlam3>) {
    SlamConfig config;
    config.fps = seg.fps;
    config.scheduling = scheduling;
    return std::make_unique<S>(camera, vocabulary(), config);
  } else {
    SlamConfig config = flow_variant_config();
    config.fps = seg.fps;
    config.scheduling = scheduling;
    return std::make_unique<S>(camera, vocabulary(), config, FlowAssociation<DisFlow>(dis()));
  }
}

struct Figures {
  std::optional<std::int64_t> init_frame;
  std::size_t after_init = 0, tracked_after = 0, keyframes_made = 0, maps = 0, map_points = 0;
  double ate_t = -1.0, path = 0.0, seconds = 0.0;
  double below_one = 0.0;  ///< fraction of the keyframes' point observations with a confidence < 1
  double mean_matches = 0.0;  ///< frame-to-frame (or frame-to-keyframe) matches per tracked frame after the first two
};

template <class S>
Figures run(S& slam, const Segment& seg) {
  Figures f;
  const auto t0 = std::chrono::steady_clock::now();
  int tracked = 0;
  for (std::size_t i = 0; i < seg.images.size(); ++i) {
    const TrackResult r = slam.track(seg.images[i], seg.stamps[i]);
    f.keyframes_made += r.keyframe;
    if (i >= 2 && r.state == TrackingState::ok) f.mean_matches += r.matches, ++tracked;
  }
  if (tracked > 0) f.mean_matches /= tracked;
  slam.shutdown();
  f.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  f.init_frame = slam.init_frame();
  f.maps = static_cast<std::size_t>(slam.num_maps());
  if (f.init_frame) {
    for (const TrackedFrame& r : slam.frame_records()) {
      if (r.frame_id <= *f.init_frame) continue;
      ++f.after_init;
      f.tracked_after += r.has_pose ? 1 : 0;
    }
  }
  const Trajectory est = slam.trajectory();
  if (est.size() >= 3) {
    EvaluationConfig config;
    config.time_arithmetic = TimeArithmetic::exact;
    f.ate_t = evaluate_trajectory(seg.gt, est, config).ate_t.rmse;
    for (std::size_t i = 1; i < seg.gt.size(); ++i) {
      if (seg.gt.stamps_ns[i - 1] >= est.stamps_ns.front() && seg.gt.stamps_ns[i] <= est.stamps_ns.back()) {
        f.path += (seg.gt.poses[i].translation() - seg.gt.poses[i - 1].translation()).norm();
      }
    }
  }
  slam.with_map([&](const Map& map) {
    std::size_t obs = 0, low = 0;
    for (const KeyFrameId k : map.good_keyframes()) {
      const KeyFrame& kf = map.keyframe(k);
      for (std::size_t i = 0; i < kf.size(); ++i) {
        if (!map.valid(kf.map_points[i])) continue;
        ++obs;
        low += kf.confidence[i].minCoeff() < 1.0f ? 1 : 0;
      }
    }
    f.map_points = map.num_points();
    f.below_one = obs > 0 ? static_cast<double>(low) / static_cast<double>(obs) : 0.0;
    return 0;
  });
  return f;
}

template <class S>
std::string describe(const Figures& f) {
  std::string name = std::is_same_v<S, OrbSlam3> ? "OrbSlam3" : std::is_same_v<S, OrbSlam3OFWith<DisFlow>> ? "OF(DIS)" : "OF-U(DIS)";
  return name + ": init " + std::to_string(f.init_frame.value_or(-1)) + ", tracked " + std::to_string(f.tracked_after) +
         "/" + std::to_string(f.after_init) + ", keyframes " + std::to_string(f.keyframes_made) + ", maps " +
         std::to_string(f.maps) + ", points " + std::to_string(f.map_points) + ", ATE_T " + std::to_string(f.ate_t) +
         " m over " + std::to_string(f.path) + " m, conf<1 " + std::to_string(f.below_one) + ", " +
         std::to_string(f.seconds) + " s";
}

}  // namespace

static_assert(FrontendPolicy<FlowAssociation<FlowGRUNet>>);
static_assert(std::is_same_v<OrbSlam3OF, Slam<FlowAssociation<FlowGRUNet>, UniformWeighting, CeresBackend>>);
static_assert(std::is_same_v<OrbSlam3OFU, Slam<FlowAssociation<FlowGRUNet>, LearnedConfidenceWeighting, CeresBackend>>);

TEST_CASE("flow_variant_config: frame-to-frame and frame-to-keyframe tracking fail below 7 inliers",
          "[frontend][presets]") {
  const SlamConfig c = flow_variant_config();
  CHECK(c.thresholds.frame_min_inliers == 7);
  CHECK(c.thresholds.local_map_min_inliers == SlamConfig{}.thresholds.local_map_min_inliers);
  SlamConfig threaded;
  threaded.scheduling = Scheduling::threaded;
  CHECK(flow_variant_config(threaded).scheduling == Scheduling::threaded);
}

TEMPLATE_TEST_CASE("the three presets on easy_00: initialize early, track every frame after, ATE below 0.2 % of the path",
                   "[frontend][presets][integration]", OrbSlam3, OrbSlam3OFWith<DisFlow>, OrbSlam3OFUWith<DisFlow>) {
  const Segment& seg = easy_00();
  REQUIRE(seg.images.size() == static_cast<std::size_t>(kFrames));
  auto slam = make_slam<TestType>(seg);
  const Figures f = run(*slam, seg);
  WARN(describe<TestType>(f));
  REQUIRE(f.init_frame);
  CHECK(*f.init_frame <= 5);
  CHECK(f.tracked_after == f.after_init);
  CHECK(f.maps == 1);
  CHECK(f.keyframes_made >= 3);
  REQUIRE(f.path > 0.0);
  CHECK(f.ate_t < 0.002 * f.path);  // measured 0.04–0.05 % (2.4–2.9 mm over 5.7 m)
  if constexpr (std::is_same_v<TestType, OrbSlam3>) {
    CHECK(f.below_one == 0.0);  // descriptor matches carry confidence 1
  } else {
    // The flow associations carry DIS's forward-backward confidence into the keyframes (OF stores it too, unused).
    CHECK(f.below_one > 0.3);
    CHECK(slam->context().frontend.cache_size() <= 12 + 16 + 1);
  }
}

TEMPLATE_TEST_CASE("the three presets relocalize after a kidnap to an earlier place within 10 frames",
                   "[frontend][presets][relocalization][integration]", OrbSlam3, OrbSlam3OFWith<DisFlow>,
                   OrbSlam3OFUWith<DisFlow>) {
  // Frames 0–59 of easy_00, then frames 20–39 again (the camera jumps back 4 m, to a place of the map); the stamps
  // go on increasing. Issue 7: relocalized within 10 frames of the kidnap, into the same map, at the pose it had
  // when it first saw those images.
  const Segment& seg = easy_00();
  constexpr std::size_t kKidnapAt = 60, kBackTo = 20, kAfter = 20;
  auto slam = make_slam<TestType>(seg);
  const TimestampNs dt = seg.stamps[1] - seg.stamps[0];
  std::vector<TrackResult> after;
  for (std::size_t i = 0; i < kKidnapAt; ++i) slam->track(seg.images[i], seg.stamps[i]);
  REQUIRE(slam->state() == TrackingState::ok);
  for (std::size_t k = 0; k < kAfter; ++k) {
    after.push_back(slam->track(seg.images[kBackTo + k], seg.stamps.back() + static_cast<TimestampNs>(k + 1) * dt));
  }
  slam->shutdown();
  std::ostringstream states;
  std::size_t first_ok = after.size();
  for (std::size_t k = 0; k < after.size(); ++k) {
    states << ' ' << kKidnapAt + k << ':' << to_string(after[k].state) << '/' << after[k].inliers;
    if (after[k].state == TrackingState::ok && first_ok == after.size()) first_ok = k;
  }
  WARN("after the kidnap at frame " << kKidnapAt << " (frame:state/inliers):" << states.str() << "; relocalizations "
                                    << slam->relocalizations() << ", maps " << slam->num_maps());
  REQUIRE(first_ok < 10);
  for (std::size_t k = first_ok; k < after.size(); ++k) CHECK(after[k].state == TrackingState::ok);
  CHECK(slam->num_maps() == 1);
  // The relocalized poses are those the same images had the first time, within 2 % of the path.
  const Trajectory est = slam->trajectory();
  double path = 0.0;
  for (std::size_t i = 1; i < kKidnapAt; ++i) {
    path += (seg.gt.poses[i].translation() - seg.gt.poses[i - 1].translation()).norm();
  }
  const auto pose_at = [&](TimestampNs t) -> std::optional<SE3d> {
    for (std::size_t i = 0; i < est.size(); ++i) {
      if (est.stamps_ns[i] == t) return est.poses[i];
    }
    return std::nullopt;
  };
  // The map's scale: the estimated path over the ground-truth one on the first visit.
  double est_path = 0.0;
  std::optional<SE3d> previous;
  for (std::size_t i = 0; i < kKidnapAt; ++i) {
    const auto p = pose_at(seg.stamps[i]);
    if (p && previous) est_path += (p->translation() - previous->translation()).norm();
    if (p) previous = p;
  }
  REQUIRE(est_path > 0.0);
  int compared = 0;
  for (std::size_t k = first_ok; k < after.size(); ++k) {
    const auto again = pose_at(seg.stamps.back() + static_cast<TimestampNs>(k + 1) * dt);
    const auto first = pose_at(seg.stamps[kBackTo + k]);
    if (!again || !first) continue;
    ++compared;
    CHECK((again->translation() - first->translation()).norm() < 0.02 * est_path);
  }
  CHECK(compared >= 5);
}

namespace {
/// The flow variant's config at easy_00's rate and easy_00's spec over the test's frames, for the oracle ablations.
std::pair<SlamConfig, sim::SequenceSpec> oracle_setup(const Segment& seg) {
  SlamConfig config = flow_variant_config();
  config.fps = seg.fps;
  sim::SequenceSpec spec = sim::sequence_spec("easy_00");
  spec.frames = kFrames;
  return {config, spec};
}
}  // namespace

TEST_CASE("OF with the oracle flow (sim::OracleFlow) on easy_00: every frame tracked, more matches than with DIS",
          "[frontend][presets][oracle][integration]") {
  // The ablation of flowslam_study --flow oracle: the association fed the sequence's exact flow.
  const Segment& seg = easy_00();
  const auto [config, spec] = oracle_setup(seg);
  OrbSlam3OFWith<sim::OracleFlow> oracle(make_camera(seg.calibration), vocabulary(), config,
                                         FlowAssociation<sim::OracleFlow>(std::make_shared<sim::OracleFlow>(spec)));
  const Figures f = run(oracle, seg);
  auto with_dis = make_slam<OrbSlam3OFWith<DisFlow>>(seg);
  const Figures d = run(*with_dis, seg);
  WARN("oracle: init " << f.init_frame.value_or(-1) << ", tracked " << f.tracked_after << "/" << f.after_init
                       << ", maps " << f.maps << ", ATE_T " << f.ate_t << " m over " << f.path << " m, mean matches "
                       << f.mean_matches << " (DIS ultrafast " << d.mean_matches << ")");
  REQUIRE(f.init_frame);
  CHECK(*f.init_frame <= 5);
  CHECK(f.tracked_after == f.after_init);
  CHECK(f.maps == 1);
  CHECK(f.mean_matches > d.mean_matches);
  REQUIRE(f.path > 0.0);
  CHECK(f.ate_t < 0.002 * f.path);
}

TEST_CASE("OF-U with the oracle confidence (sim::OracleConfidence) on easy_00: DIS's flow, every frame tracked",
          "[frontend][presets][oracle][integration]") {
  // The ablation of flowslam_study --flow flowgru-oracle-correct, with DIS as the network: its flow, the confidence
  // from its true error; the wrong matches then carry confidence 0 and create no map points.
  const Segment& seg = easy_00();
  const auto [config, spec] = oracle_setup(seg);
  using Net = sim::OracleConfidence<DisFlow>;
  auto net = std::make_shared<Net>(std::make_shared<DisFlow>(dis()), spec, sim::OracleConfidenceKind::correct);
  OrbSlam3OFUWith<Net> slam(make_camera(seg.calibration), vocabulary(), config, FlowAssociation<Net>(net));
  const Figures f = run(slam, seg);
  WARN("oracle confidence: init " << f.init_frame.value_or(-1) << ", tracked " << f.tracked_after << "/" << f.after_init
                                  << ", maps " << f.maps << ", ATE_T " << f.ate_t << " m over " << f.path
                                  << " m, confidence < 1 at " << f.below_one << " of the keyframes' observations");
  REQUIRE(f.init_frame);
  CHECK(*f.init_frame <= 5);
  CHECK(f.tracked_after == f.after_init);
  CHECK(f.maps == 1);
  REQUIRE(f.path > 0.0);
  CHECK(f.ate_t < 0.01 * f.path);
}
