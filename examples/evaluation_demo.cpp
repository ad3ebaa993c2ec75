// SPDX-License-Identifier: BSD-3-Clause
// flowslam_demo_eval: the evaluation half of a monocular SLAM study, end to end on generated data.
//
// The problem. A monocular system returns its trajectory in its own world frame and at an unknown scale, at its own
// frame times, with drift, and sometimes with gaps where tracking was lost. Scoring it the way the paper does
// (Cioffi & Scaramuzza, §IV: ATE after a 7-DoF Umeyama alignment, rpg_trajectory_evaluation's protocol) needs the
// association of time stamps, the Sim(3) alignment, the absolute and relative errors, and the coverage.
//
// What this program does. It generates a 60 s hand-held-like ground truth at 200 Hz (EuRoC's GT rate), and a
// monocular-like estimate at 20 Hz: another world frame, scale 0.42, a slow scale and heading drift, 2 ms time-stamp
// jitter and a 4 s tracking gap. It writes both as TUM files, evaluates them exactly as flowslam_eval does, prints the
// table, and writes report.json and trajectory.png into --out (default out/demo_eval).
//
// What to look at. The recovered scale (≈ 1/0.42 = 2.38), the ATE_T in GT metres, the coverage below 100 % because
// of the gap, and the picture: the aligned estimate drifts away from the ground truth at both ends.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "flowslam/eval/evaluate.hpp"
#include "flowslam/io/trajectory.hpp"
#include "flowslam/viz/trajectory_plot.hpp"

namespace {

using namespace flowslam;

constexpr double kDuration = 60.0;            // s
constexpr TimestampNs kGtPeriod = 5'000'000;  // 200 Hz
constexpr TimestampNs kEstPeriod = 50'000'000;  // 20 Hz
constexpr TimestampNs kT0 = 1'403'636'580'013'555'456;

/// A hand-held walk around a room: a rounded rectangle with bobbing height, looking along the path.
SE3d ground_truth_at(double t) {
  const double a = 2.0 * std::numbers::pi * t / kDuration;
  const Vec3d p(4.0 * std::cos(a) + 0.6 * std::cos(3.0 * a), 2.5 * std::sin(a), 1.5 + 0.05 * std::sin(9.0 * a));
  const double yaw = a + std::numbers::pi / 2.0 + 0.15 * std::sin(5.0 * a);
  const SO3d R = SO3d::exp(Vec3d(0, 0, yaw)) * SO3d::exp(Vec3d(0.05 * std::sin(7.0 * a), 0.04 * std::cos(4.0 * a), 0));
  return SE3d(R, p);
}

}  // namespace

int main(int argc, char** argv) {
  std::filesystem::path out = "out/demo_eval";
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--out" && i + 1 < argc) {
      out = argv[++i];
    } else {
      std::fprintf(stderr, "usage: flowslam_demo_eval [--out DIR]\n");
      return 2;
    }
  }
  std::filesystem::create_directories(out);

  // Ground truth: 200 Hz.
  Trajectory gt;
  for (TimestampNs t = 0; t <= static_cast<TimestampNs>(kDuration * 1e9); t += kGtPeriod) {
    gt.stamps_ns.push_back(kT0 + t);
    gt.poses.push_back(ground_truth_at(static_cast<double>(t) * 1e-9));
  }

  // Estimate: S_est_gt maps GT into the estimator's own frame and scale; drift grows with time.
  std::mt19937 rng(2024);
  std::uniform_int_distribution<TimestampNs> jitter(-2'000'000, 2'000'000);
  std::normal_distribution<double> noise(0.0, 0.004);
  const Sim3d S_est_gt(0.42, SO3d::exp(Vec3d(0.4, -0.3, 2.1)), Vec3d(3.0, -1.0, 0.5));
  Trajectory est;
  for (TimestampNs t = 0; t <= static_cast<TimestampNs>(kDuration * 1e9); t += kEstPeriod) {
    const double ts = static_cast<double>(t) * 1e-9;
    if (ts > 31.0 && ts < 35.0) continue;  // tracking lost for 4 s
    const SE3d T = ground_truth_at(ts);
    // Drift: 0.4 %/10 s scale growth and 0.3°/10 s heading drift about the gravity axis, centred on the start.
    const double scale_drift = 1.0 + 0.0004 * ts;
    const SO3d heading = SO3d::exp(Vec3d(0, 0, 0.0005 * ts));
    const Vec3d p_drift = heading * (scale_drift * (T.translation() - gt.poses.front().translation())) +
                          gt.poses.front().translation() + Vec3d(noise(rng), noise(rng), noise(rng));
    est.stamps_ns.push_back(kT0 + t + jitter(rng));
    est.poses.emplace_back(S_est_gt.so3() * heading * T.so3(), S_est_gt * p_drift);
  }

  write_trajectory(out / "groundtruth.txt", gt, TrajectoryFormat::tum);
  write_trajectory(out / "estimate.txt", est, TrajectoryFormat::tum);

  // Read them back and evaluate exactly as `flowslam_eval groundtruth.txt estimate.txt` does.
  const Trajectory gt_file = read_trajectory(out / "groundtruth.txt", TrajectoryFormat::tum);
  const Trajectory est_file = read_trajectory(out / "estimate.txt", TrajectoryFormat::tum);
  const EvaluationReport report = evaluate_trajectory(gt_file, est_file, EvaluationConfig{});
  std::printf("flowslam evaluation demo: %zu GT poses (200 Hz), %zu estimated poses (20 Hz, 4 s gap)\n\n",
              gt_file.size(), est_file.size());
  std::fputs(to_table(report).c_str(), stdout);
  std::printf("\nrecovered scale %.4f (true 1/0.42 = %.4f)\n", report.scale, 1.0 / 0.42);

  std::ofstream(out / "report.json") << to_json(report);
  TrajectoryPlotOptions plot;
  plot.title = "flowslam evaluation demo: monocular-like estimate, Sim(3)-aligned";
  cv::imwrite((out / "trajectory.png").string(), plot_trajectories(report, plot));
  std::printf("wrote %s/{groundtruth.txt, estimate.txt, report.json, trajectory.png}\n", out.string().c_str());
  return std::abs(report.scale * 0.42 - 1.0) < 0.05 ? 0 : 1;
}
