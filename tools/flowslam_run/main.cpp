// SPDX-License-Identifier: BSD-3-Clause
// flowslam_run: runs a preset on a sequence, writes its trajectories and a JSON summary (issue #4, docs/pipeline.md).
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <string>

#include "../flowslam_study/study_runner.hpp"  // run_preset: the presets built as flowslam_study builds them
#include "flowslam/io/dataset/open_dataset.hpp"
#include "flowslam/io/trajectory.hpp"
#include "flowslam/pipeline/runner.hpp"

#ifndef FLOWSLAM_DEFAULT_VOCABULARY
#define FLOWSLAM_DEFAULT_VOCABULARY ""
#endif
#ifndef FLOWSLAM_DEFAULT_FLOW_WEIGHTS
#define FLOWSLAM_DEFAULT_FLOW_WEIGHTS "models/flow/flowgru_s.safetensors"
#endif

namespace {

constexpr const char* kUsage = R"(usage: flowslam_run DATASET [options]

Runs a SLAM preset on the sequence DATASET (TartanAir, EuRoC, TUM, KITTI, UZH-FPV or an image folder).

  --format NAME          auto (default), tartanair, euroc, tum, kitti, uzh_fpv, image_folder
  --preset NAME          orbslam3 (default), orbslam3-of, orbslam3-of-u (learned association / + uncertainty)
  --flow NAME            flow network of the -of presets: flowgru (default, the paper's), dis (OpenCV DIS,
                         medium preset, forward-backward confidence), oracle (a synthetic sequence's exact flow,
                         an ablation: DATASET must be a flowslam_render / flowslam_study rendering) or
                         flowgru-oracle-confidence / flowgru-oracle-correct (FlowGRU's flow, its confidence from
                         the exact flow: exp(-|error|/1.661 px) per axis / 1 where the error is below 2 px, else 0;
                         ablations for OF-U, on such a rendering only)
  --weights FILE         FlowGRU weights (default: the committed models/flow/flowgru_s.safetensors)
  --prior-weights FILE   a coarser FlowGRU whose flow seeds the --weights network on every pair (a cascade, e.g.
                         --weights models/flow_fine/flowgru_s_fine.safetensors --prior-weights
                         models/flow/flowgru_s.safetensors)
  --droid-fnet FILE      DROID's feature encoder, for a --weights network that matches with it (models/flow_droid;
                         default: ../shared/data/weights/droid_encoders/droid_fnet.safetensors beside the source)
  --settings YAML        ORB-SLAM3 settings file (camera, Camera.newWidth/newHeight, ORBextractor.*)
  --vocabulary FILE      bag-of-words vocabulary: flowslam binary (.fsvoc) or DBoW2 text (ORBvoc.txt)
                         (default: the committed models/vocabulary file)
  --threaded             local mapping and loop closing in their own threads (default: sequential, deterministic)
  --no-loop-closing      no loop detection / correction (ORB-SLAM3 without its loop-closing thread)
  --no-overlap           flow presets: extract on one thread (by default the network's encoder and the flow from
                         the previous frame run on a second thread while the ORB extractor runs)
  --gate-on-confidence   orbslam3-of-u: the χ² outlier test on the confidence-weighted residual (g2o's chi2 read
                         literally: gates of 2.45/√c px); by default it tests at OF's information 1 (2.45 px)
  --realtime             feed frames at their time stamps (sleep until due), as ORB-SLAM3's examples do
  --max-frames N         stop after N frames
  --blackout START:COUNT replace frames START..START+COUNT-1 by black images (fault injection)
  --kidnap AT:TO         from frame AT on, show frame TO, TO+1, ... (TO < AT: a kidnap to an earlier place; no ATE)
  --out FILE             all-frame trajectory (TUM, T_world_cam; tracked frames of the largest map)
  --keyframes-out FILE   keyframe trajectory (TUM)
  --json FILE            JSON summary (frames, tracked_frames, init_frame, keyframes, map_points, maps,
                         relocalizations, loops_closed, times, ATE)
  --frames-csv FILE      one row per frame: state, matches, inliers, keyframe flag, times
  --quiet                no progress bar
  -h, --help             this text
)";

[[noreturn]] void usage_error(const std::string& message) {
  std::fprintf(stderr, "flowslam_run: %s\n\n%s", message.c_str(), kUsage);
  std::exit(2);
}

std::shared_ptr<const flowslam::Vocabulary> load_vocabulary(const std::string& path) {
  if (path.empty()) usage_error("no vocabulary: pass --vocabulary FILE");
  return std::make_shared<const flowslam::Vocabulary>(flowslam::Vocabulary::load_file(path));
}

void write_text(const std::string& path, const std::string& text) {
  std::ofstream f(path);
  if (!f) throw flowslam::Error("cannot write '" + path + "'");
  f << text;
}

}  // namespace

int main(int argc, char** argv) {
  std::optional<std::string> dataset_path, settings, out, kf_out, json, csv;
  std::string format = "auto", preset = "orbslam3", vocabulary = FLOWSLAM_DEFAULT_VOCABULARY;
  std::string flow = "flowgru";
  bool quiet = false;
  // What the run is built from: the same construction as every run of flowslam_study (study_runner.hpp, run_preset).
  flowslam_study::RunSetup setup;
  setup.flow_weights = FLOWSLAM_DEFAULT_FLOW_WEIGHTS;
  flowslam::RunOptions& options = setup.options;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage_error(a + " needs a value");
      return argv[++i];
    };
    if (a == "-h" || a == "--help") {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (a == "--format") format = value();
    else if (a == "--preset") preset = value();
    else if (a == "--flow") flow = value();
    else if (a == "--weights") setup.flow_weights = value();
    else if (a == "--prior-weights") setup.flow_prior_weights = value();
    else if (a == "--droid-fnet") setup.flow_options.droid_fnet = value();
    else if (a == "--settings") settings = value();
    else if (a == "--vocabulary") vocabulary = value();
    else if (a == "--threaded") setup.threaded = true;
    else if (a == "--no-loop-closing") setup.loop_closing = false;
    else if (a == "--no-overlap") setup.overlap_extraction = false;
    else if (a == "--gate-on-confidence") setup.gate_on_confidence = true;
    else if (a == "--realtime") options.realtime = true;
    else if (a == "--quiet") quiet = true;
    else if (a == "--max-frames") options.max_frames = static_cast<std::size_t>(std::stoul(value()));
    else if (a == "--blackout") {
      const std::string v = value();
      const auto colon = v.find(':');
      if (colon == std::string::npos) usage_error("--blackout takes START:COUNT");
      options.faults.blackout_start = std::stoi(v.substr(0, colon));
      options.faults.blackout_count = std::stoi(v.substr(colon + 1));
    } else if (a == "--kidnap") {
      const std::string v = value();
      const auto colon = v.find(':');
      if (colon == std::string::npos) usage_error("--kidnap takes AT:TO");
      options.faults.kidnap_at = std::stoi(v.substr(0, colon));
      options.faults.kidnap_to = std::stoi(v.substr(colon + 1));
      if (options.faults.kidnap_to < 0 || options.faults.kidnap_to >= options.faults.kidnap_at) {
        usage_error("--kidnap AT:TO needs 0 <= TO < AT");
      }
    } else if (a == "--out") out = value();
    else if (a == "--keyframes-out") kf_out = value();
    else if (a == "--json") json = value();
    else if (a == "--frames-csv") csv = value();
    else if (!a.empty() && a[0] == '-') usage_error("unknown option " + a);
    else if (!dataset_path) dataset_path = a;
    else usage_error("more than one dataset given");
  }
  if (!dataset_path) usage_error("no dataset given");
  if (!flowslam_study::parse_preset(preset)) {
    usage_error("unknown preset '" + preset + "' (available: orbslam3, orbslam3-of, orbslam3-of-u)");
  }
  if (!flowslam_study::parse_flow(flow)) {
    usage_error("unknown --flow '" + flow +
                "' (available: flowgru, dis, oracle, flowgru-oracle-confidence, flowgru-oracle-correct)");
  }
  options.progress = !quiet;
  try {
    const auto dataset = flowslam::open_dataset(*dataset_path, format,
                                                settings ? std::optional<std::filesystem::path>(*settings) : std::nullopt);
    for (const auto& w : dataset.warnings()) std::fprintf(stderr, "flowslam_run: %s\n", w.c_str());
    setup.vocabulary = load_vocabulary(vocabulary);
    setup.flow = *flowslam_study::parse_flow(flow);
    const flowslam::RunSummary s = flowslam_study::run_preset(*flowslam_study::parse_preset(preset), dataset, setup);
    if (out) flowslam::write_trajectory(*out, s.trajectory, flowslam::TrajectoryFormat::tum);
    if (kf_out) flowslam::write_trajectory(*kf_out, s.keyframe_trajectory, flowslam::TrajectoryFormat::tum);
    const std::string summary =
        flowslam::summary_json(s, preset == "orbslam3" ? preset : preset + " (" + flow + ")", dataset.name());
    if (json) write_text(*json, summary);
    if (csv) write_text(*csv, flowslam::frames_csv(s));
    std::fputs(summary.c_str(), stdout);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "flowslam_run: %s\n", e.what());
    return 1;
  }
  return 0;
}
