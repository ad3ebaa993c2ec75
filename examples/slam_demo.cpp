// SPDX-License-Identifier: BSD-3-Clause
// flowslam_demo: the ORB-SLAM3 preset end to end on the built-in synthetic sequence, scored as the paper scores it.
//
// What this program does. It renders the first 120 frames of the generator's `easy_00` sequence (hospital-like
// corridors, TartanAir layout) into --out (default out/demo), reads it back with the TartanAir dataset reader, runs
// `flowslam::OrbSlam3` (ORB-SLAM3 v1.0 monocular: tracking + local mapping, sequential and deterministic) on it with
// the committed vocabulary, writes the all-frame and keyframe trajectories (TUM), aligns the estimate to the ground
// truth with Sim(3) (the paper's protocol, §IV) and prints the report; trajectory.png is the top-down view.
//
// What to look at. The initialization frame, the fraction of frames tracked, the recovered scale (monocular: the map
// has median depth 1 at initialization), and ATE_T against the length of the path.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "flowslam/io/camera_factory.hpp"
#include "flowslam/pipeline/presets.hpp"
#include "flowslam/pipeline/runner.hpp"
#include "flowslam/sim/sim.hpp"
#include "flowslam/viz/trajectory_plot.hpp"

#ifndef FLOWSLAM_DEFAULT_VOCABULARY
#define FLOWSLAM_DEFAULT_VOCABULARY ""
#endif

int main(int argc, char** argv) {
  using namespace flowslam;
  std::filesystem::path out = "out/demo";
  std::string vocabulary_path = FLOWSLAM_DEFAULT_VOCABULARY;
  int frames = 120;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--out" && i + 1 < argc) out = argv[++i];
    else if (arg == "--vocabulary" && i + 1 < argc) vocabulary_path = argv[++i];
    else if (arg == "--frames" && i + 1 < argc) frames = std::stoi(argv[++i]);
    else {
      std::fprintf(stderr, "usage: flowslam_demo [--out DIR] [--vocabulary FILE] [--frames N]\n");
      return 2;
    }
  }
  const std::filesystem::path sequence_dir = out / "easy_00";
  std::filesystem::create_directories(sequence_dir);

  // 1. Render the built-in synthetic sequence (bit-identical for its name and seed).
  sim::SequenceSpec spec = sim::sequence_spec("easy_00");
  spec.frames = frames;
  sim::SequenceGenerator generator(spec);
  sim::WriteOptions write_options;
  write_options.depth = false;
  write_options.progress = [](int done, int total) {
    if (done == total || done % 20 == 0) std::fprintf(stderr, "\rrendering easy_00: %d/%d frames", done, total);
    if (done == total) std::fputc('\n', stderr);
  };
  sim::write_sequence(generator, sequence_dir, write_options);

  // 2. Run the ORB-SLAM3 preset on it, as on any TartanAir sequence.
  const AnyDataset dataset = open_dataset(sequence_dir, "tartanair");
  auto vocabulary = std::make_shared<const Vocabulary>(Vocabulary::load_binary(vocabulary_path));
  SlamConfig config;
  config.fps = dataset.camera().fps;
  OrbSlam3 slam(make_camera(dataset.camera()), vocabulary, config);
  RunOptions options;
  options.progress = true;
  const RunSummary run = run_sequence(slam, dataset, options);
  write_trajectory(out / "trajectory.txt", run.trajectory, TrajectoryFormat::tum);
  write_trajectory(out / "keyframes.txt", run.keyframe_trajectory, TrajectoryFormat::tum);
  std::ofstream(out / "summary.json") << summary_json(run, "orbslam3", dataset.name());

  // 3. Score it.
  std::printf("flowslam demo: OrbSlam3 on the synthetic sequence easy_00 (%zu frames, %.0f Hz, 640x480)\n\n",
              run.frames, spec.fps);
  std::printf("initialized at frame %lld, tracked %zu/%zu frames, %zu keyframes, %zu map points, %d map(s)\n",
              static_cast<long long>(run.init_frame.value_or(-1)), run.tracked_frames, run.frames, run.keyframes,
              run.map_points, run.maps);
  std::printf("mean tracking %.1f ms/frame (%.1f ms with image loading), local mapping %.0f ms/keyframe\n\n",
              run.mean_tracking_ms, run.mean_ms_per_frame, run.mean_mapping_ms_per_keyframe);
  if (!run.ate) {
    std::printf("too few tracked frames to evaluate\n");
    return 1;
  }
  std::fputs(to_table(*run.ate).c_str(), stdout);
  double path = 0.0;
  const Trajectory gt = ground_truth(dataset);
  for (std::size_t i = 1; i < gt.size(); ++i) path += (gt.poses[i].translation() - gt.poses[i - 1].translation()).norm();
  std::printf("\nATE_T %.3f m = %.2f %% of the %.1f m path\n", run.ate->ate_t.rmse, 100.0 * run.ate->ate_t.rmse / path,
              path);
  TrajectoryPlotOptions plot;
  plot.title = "flowslam demo: OrbSlam3 on easy_00, Sim(3)-aligned";
  cv::imwrite((out / "trajectory.png").string(), plot_trajectories(*run.ate, plot));
  std::printf("wrote %s/{easy_00/, trajectory.txt, keyframes.txt, summary.json, trajectory.png}\n", out.string().c_str());
  return 0;
}
