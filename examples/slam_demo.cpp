// SPDX-License-Identifier: BSD-3-Clause
// flowslam_demo: the three presets end to end on the built-in synthetic sequence, compared as in the paper's Table I.
//
// What this program does. It renders the first --frames frames (default 80) of the generator's `easy_00` sequence
// (hospital-like corridors, TartanAir layout) into --out (default out/demo; kept and reused by later runs), reads it
// back with the TartanAir dataset reader and runs, sequential and deterministic, with the committed vocabulary:
//   `flowslam::OrbSlam3`    ORB-SLAM3 v1.0 monocular (ORB descriptor association),
//   `flowslam::OrbSlam3OF`  the same pipeline with the learned flow association (committed FlowGRU weights),
//   `flowslam::OrbSlam3OFU` and the flow confidence as the residual weights.
// Each estimate is aligned to the ground truth with Sim(3) (the paper's protocol, §IV) and scored by flowslam_study's
// rules (tools/flowslam_study/study_tables.hpp: '-' when a frame after the initialization is not tracked in the
// largest map). It prints Table I's row for the sequence and Table III's time per frame, writes them to tables.md,
// each preset's trajectories (TUM) and summary, its top-down plot trajectory_<preset>.png and the three side by side
// in trajectory.png.
//
// What to look at. Whether each preset tracked every frame after its initialization, ATE_T against the length of the
// path, and the time per frame: the flow presets pay for one network inference per frame (plus those of local
// mapping's keyframe pairs), which on a CPU costs far more than ORB extraction. 80 frames take about 2 minutes of CPU
// on the 2-core machine, most of it the flow presets' inferences and local mapping.
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "../tools/flowslam_study/study_runner.hpp"
#include "../tools/flowslam_study/study_tables.hpp"
#include "flowslam/io/trajectory.hpp"
#include "flowslam/viz/trajectory_plot.hpp"

#ifndef FLOWSLAM_DEFAULT_VOCABULARY
#define FLOWSLAM_DEFAULT_VOCABULARY ""
#endif

namespace {

/// The committed FlowGRU weights: models/flow/ beside the committed vocabulary's models/vocabulary/.
std::filesystem::path default_flow_weights() {
#ifdef FLOWSLAM_DEFAULT_FLOW_WEIGHTS
  return FLOWSLAM_DEFAULT_FLOW_WEIGHTS;
#else
  const std::filesystem::path voc = FLOWSLAM_DEFAULT_VOCABULARY;
  return voc.empty() ? std::filesystem::path("models/flow/flowgru_s.safetensors")
                     : voc.parent_path().parent_path() / "flow" / "flowgru_s.safetensors";
#endif
}

constexpr const char* kUsage =
    "usage: flowslam_demo [--out DIR] [--frames N] [--flow flowgru|dis|oracle] [--weights FILE] [--vocabulary FILE]\n"
    "                     [--presets orbslam3,orbslam3-of,orbslam3-of-u]\n";

}  // namespace

int main(int argc, char** argv) {
  namespace fs = std::filesystem;
  namespace study = flowslam_study;
  fs::path out = "out/demo";
  std::string vocabulary_path = FLOWSLAM_DEFAULT_VOCABULARY;
  fs::path weights = default_flow_weights();
  std::string flow = "flowgru";
  std::string preset_list = "orbslam3,orbslam3-of,orbslam3-of-u";
  int frames = 80;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--out" && i + 1 < argc) out = argv[++i];
    else if (arg == "--vocabulary" && i + 1 < argc) vocabulary_path = argv[++i];
    else if (arg == "--weights" && i + 1 < argc) weights = argv[++i];
    else if (arg == "--flow" && i + 1 < argc) flow = argv[++i];
    else if (arg == "--presets" && i + 1 < argc) preset_list = argv[++i];
    else if (arg == "--frames" && i + 1 < argc) frames = std::stoi(argv[++i]);
    else {
      std::fputs(kUsage, stderr);
      return 2;
    }
  }
  std::vector<study::Preset> presets;
  {
    std::stringstream in(preset_list);
    for (std::string p; std::getline(in, p, ',');) {
      const auto parsed = study::parse_preset(p);
      if (!parsed) {
        std::fprintf(stderr, "flowslam_demo: unknown preset '%s'\n%s", p.c_str(), kUsage);
        return 2;
      }
      presets.push_back(*parsed);
    }
  }
  const auto parsed_flow = study::parse_flow(flow);
  if (!parsed_flow || frames < 10) {
    std::fputs(kUsage, stderr);
    return 2;
  }

  try {
    // 1. Render the built-in synthetic sequence (bit-identical for its name and seed), unless already there.
    const fs::path sequence_dir = out / "easy_00";
    const flowslam::sim::SequenceSpec spec = flowslam::sim::sequence_spec("easy_00");
    study::render_cached(spec, frames, sequence_dir, true);

    // 2. Run each preset on it, as on any TartanAir sequence.
    const flowslam::AnyDataset dataset = flowslam::open_dataset(sequence_dir, "tartanair");
    study::RunSetup setup;
    setup.vocabulary = std::make_shared<const flowslam::Vocabulary>(flowslam::Vocabulary::load_binary(vocabulary_path));
    setup.flow = *parsed_flow;
    setup.flow_weights = weights;
    setup.options.max_frames = static_cast<std::size_t>(frames);
    setup.options.progress = true;
    const flowslam::Trajectory gt = flowslam::ground_truth(dataset);
    double path = 0.0;
    for (std::size_t i = 1; i < std::min<std::size_t>(gt.size(), static_cast<std::size_t>(frames)); ++i) {
      path += (gt.poses[i].translation() - gt.poses[i - 1].translation()).norm();
    }
    std::printf("flowslam demo: %zu preset(s) on the synthetic sequence easy_00 (%d frames, %.0f Hz, 640x480, %.1f m "
                "path), sequential, committed vocabulary%s\n\n",
                presets.size(), frames, spec.fps, path,
                setup.flow == study::FlowNet::flowgru ? ", flow presets with the committed FlowGRU weights"
                : setup.flow == study::FlowNet::dis   ? ", flow presets with OpenCV DIS"
                : setup.flow == study::FlowNet::oracle ? ", flow presets with the sequence's exact flow (oracle)"
                                                       : ", flow presets with FlowGRU's flow and the oracle confidence");
    std::vector<study::RunRecord> records;
    std::vector<std::string> systems;
    std::vector<cv::Mat> plots;
    for (const study::Preset preset : presets) {
      const std::string name(study::preset_name(preset));
      std::fprintf(stderr, "%s:\n", name.c_str());
      flowslam::RunSummary run;
      const study::RunRecord r = study::run_and_score("easy_00", preset, dataset, setup, 0, &run);
      records.push_back(r);
      systems.push_back(r.label());
      flowslam::write_trajectory(out / ("trajectory_" + name + ".txt"), run.trajectory,
                                 flowslam::TrajectoryFormat::tum);
      flowslam::write_trajectory(out / ("keyframes_" + name + ".txt"), run.keyframe_trajectory,
                                 flowslam::TrajectoryFormat::tum);
      std::ofstream(out / ("summary_" + name + ".json")) << flowslam::summary_json(run, r.label(), dataset.name());
      std::printf("%-22s initialized at frame %lld, tracked %zu/%zu frames (%zu untracked after init: %s), %zu "
                  "keyframes, %zu map points; %.1f ms/frame, local mapping %.0f ms/keyframe, %.0f s\n",
                  r.label().c_str(), static_cast<long long>(r.init_frame), r.tracked_frames, r.frames,
                  r.untracked_after_init, r.complete ? "complete" : "'-'", r.keyframes, r.map_points,
                  r.mean_ms_per_frame, r.mean_mapping_ms_per_keyframe, r.wall_s);
      if (run.trajectory.size() >= 3 && r.scored_frames > 0) {
        if (const auto report = study::scored_ate(gt, run.trajectory, run.rows[r.scored_frames - 1].stamp)) {
          std::printf("%-22s ATE_T %.4f m = %.2f %% of the path, ATE_R %.2f deg (fitted %.2f deg), scale %.3f\n",
                      "", report->ate_t.rmse, 100.0 * report->ate_t.rmse / path, report->ate_r_deg.rmse,
                      report->ate_r_fitted_deg.rmse, report->scale);
          flowslam::TrajectoryPlotOptions plot;
          plot.title = "flowslam demo: " + r.label() + " on easy_00, Sim(3)-aligned";
          const cv::Mat image = flowslam::plot_trajectories(*report, plot);
          cv::imwrite((out / ("trajectory_" + name + ".png")).string(), image);
          plots.push_back(image);
        }
      }
    }

    // 3. The paper's tables for this one sequence.
    study::StudyInfo info;
    info.title = "flowslam demo: easy_00, " + std::to_string(frames) + " frames";
    info.command = "flowslam_demo --frames " + std::to_string(frames) + " --flow " + flow;
    const study::StudyTables tables = study::build_tables(records, {"easy_00"}, systems);
    const std::string md = study::tables_markdown(tables, info);
    std::printf("\n%s", md.c_str());
    study::write_file_atomically(out / "tables.md", md);
    if (!plots.empty()) {
      std::vector<cv::Mat> small;
      for (const cv::Mat& p : plots) {
        cv::Mat s;
        cv::resize(p, s, cv::Size(p.cols * 2 / 3, p.rows * 2 / 3), 0, 0, cv::INTER_AREA);
        cv::copyMakeBorder(s, s, 0, 0, small.empty() ? 0 : 3, 3, cv::BORDER_CONSTANT, cv::Scalar(160, 160, 160));
        small.push_back(s);
      }
      cv::Mat montage;
      cv::hconcat(small, montage);
      cv::imwrite((out / "trajectory.png").string(), montage);
    }
    std::printf("\nwrote %s/{easy_00/, tables.md, trajectory.png, trajectory_<preset>.{txt,png}, "
                "keyframes_<preset>.txt, summary_<preset>.json}\n",
                out.string().c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "flowslam_demo: %s\n", e.what());
    return 1;
  }
  return 0;
}
