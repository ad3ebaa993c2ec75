// SPDX-License-Identifier: BSD-3-Clause
// flowslam_demo_eval: the evaluation half of a monocular SLAM study, end to end on the built-in synthetic sequence.
//
// The problem. A monocular system returns its trajectory in its own world frame and at an unknown scale, at its own
// frame times, with drift, and sometimes with gaps where tracking was lost. Scoring it the way the paper does
// (Cioffi & Scaramuzza, §IV: ATE after a 7-DoF Umeyama alignment, rpg_trajectory_evaluation's protocol) needs the
// association of time stamps, the Sim(3) alignment, the absolute and relative errors, and the coverage.
//
// What this program does. It renders the first 120 frames of the generator's `easy_00` sequence (hospital-like
// corridors, TartanAir layout: images, depth, NED poses, sequence.yaml) into --out (default out/demo_eval), reads it
// back with the TartanAir dataset reader, and builds a monocular-like estimate from the ground truth it read: another
// world frame, scale 0.42, a slow scale and heading drift, noise, and a 2 s tracking gap. It writes both as TUM files,
// evaluates them exactly as `flowslam_eval groundtruth.txt estimate.txt` does, prints the table, and writes
// report.json and trajectory.png. (The estimate becomes the SLAM pipeline's output once the presets exist.)
//
// What to look at. The recovered scale (≈ 1/0.42 = 2.38), the ATE_T in GT metres, the coverage below 100 % because
// of the gap, and the picture: the aligned estimate drifts away from the ground truth at both ends.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "flowslam/eval/evaluate.hpp"
#include "flowslam/io/dataset/open_dataset.hpp"
#include "flowslam/io/trajectory.hpp"
#include "flowslam/sim/sim.hpp"
#include "flowslam/viz/trajectory_plot.hpp"

namespace {

using namespace flowslam;

constexpr int kFrames = 120;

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
  const std::filesystem::path sequence_dir = out / "easy_00";
  std::filesystem::create_directories(sequence_dir);

  // 1. Render the built-in synthetic sequence (bit-identical for its name and seed).
  sim::SequenceSpec spec = sim::sequence_spec("easy_00");
  spec.frames = kFrames;
  sim::SequenceGenerator generator(spec);
  sim::WriteOptions write_options;
  write_options.progress = [](int done, int total) {
    if (done == total || done % 20 == 0) std::fprintf(stderr, "\rrendering easy_00: %d/%d frames", done, total);
    if (done == total) std::fputc('\n', stderr);
  };
  sim::write_sequence(generator, sequence_dir, write_options);

  // 2. Read it back as any TartanAir sequence: GT poses converted from NED to the optical frame.
  const AnyDataset dataset = open_dataset(sequence_dir, "tartanair");
  Trajectory gt;
  for (const FrameRecord& f : dataset.frames()) {
    if (!f.T_world_cam) continue;
    gt.stamps_ns.push_back(f.t_ns);
    gt.poses.push_back(*f.T_world_cam);
  }

  // 3. A monocular-like estimate: S_est_gt maps GT into the estimator's own frame and scale; drift grows with time.
  std::mt19937 rng(2024);
  std::normal_distribution<double> noise(0.0, 0.01);
  const Sim3d S_est_gt(0.42, SO3d::exp(Vec3d(0.4, -0.3, 2.1)), Vec3d(3.0, -1.0, 0.5));
  const Vec3d p0 = gt.poses.front().translation();
  const double duration = 1e-9 * static_cast<double>(gt.stamps_ns.back() - gt.stamps_ns.front());
  Trajectory est;
  for (std::size_t i = 0; i < gt.size(); ++i) {
    const double ts = 1e-9 * static_cast<double>(gt.stamps_ns[i] - gt.stamps_ns.front());
    if (ts > 0.55 * duration && ts < 0.55 * duration + 2.0) continue;  // tracking lost for 2 s
    // 2 %/10 s scale growth and 1°/10 s heading drift about the camera's vertical (optical y) axis.
    const double scale_drift = 1.0 + 0.002 * ts;
    const SO3d heading = SO3d::exp(Vec3d(0, 0.0017 * ts, 0));
    const Vec3d p = heading * (scale_drift * (gt.poses[i].translation() - p0)) + p0 +
                    Vec3d(noise(rng), noise(rng), noise(rng));
    est.stamps_ns.push_back(gt.stamps_ns[i]);
    est.poses.emplace_back(S_est_gt.so3() * heading * gt.poses[i].so3(), S_est_gt * p);
  }
  write_trajectory(out / "groundtruth.txt", gt, TrajectoryFormat::tum);
  write_trajectory(out / "estimate.txt", est, TrajectoryFormat::tum);

  // 4. Read the files back and evaluate exactly as `flowslam_eval groundtruth.txt estimate.txt` does.
  const Trajectory gt_file = read_trajectory(out / "groundtruth.txt", TrajectoryFormat::tum);
  const Trajectory est_file = read_trajectory(out / "estimate.txt", TrajectoryFormat::tum);
  const EvaluationReport report = evaluate_trajectory(gt_file, est_file, EvaluationConfig{});
  std::printf("flowslam evaluation demo on the synthetic sequence easy_00: %zu GT poses (%.0f Hz), %zu estimated\n\n",
              gt_file.size(), spec.fps, est_file.size());
  std::fputs(to_table(report).c_str(), stdout);
  std::printf("\nrecovered scale %.4f (true 1/0.42 = %.4f)\n", report.scale, 1.0 / 0.42);

  std::ofstream(out / "report.json") << to_json(report);
  TrajectoryPlotOptions plot;
  plot.title = "flowslam demo: easy_00, monocular-like estimate, Sim(3)-aligned";
  cv::imwrite((out / "trajectory.png").string(), plot_trajectories(report, plot));
  std::printf("wrote %s/{easy_00/, groundtruth.txt, estimate.txt, report.json, trajectory.png}\n", out.string().c_str());
  return std::abs(report.scale * 0.42 - 1.0) < 0.05 ? 0 : 1;
}
