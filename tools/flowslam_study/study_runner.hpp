// SPDX-License-Identifier: BSD-3-Clause
// flowslam_study: a preset by name run on a dataset, suite sequences rendered into a cache (shared with flowslam_demo;
// flowslam_run builds its system with run_preset too).
#pragma once

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>

#include "flowslam/io/camera_factory.hpp"
#include "flowslam/io/dataset/open_dataset.hpp"
#include "flowslam/pipeline/presets.hpp"
#include "flowslam/pipeline/runner.hpp"
#include "flowslam/sim/oracle_confidence.hpp"
#include "flowslam/sim/oracle_flow.hpp"
#include "flowslam/sim/sim.hpp"
#include "study_tables.hpp"

// The programs' CMake definition: DROID's encoder in the shared data beside the source tree.
#ifndef FLOWSLAM_DEFAULT_DROID_FNET
#define FLOWSLAM_DEFAULT_DROID_FNET "../shared/data/weights/droid_encoders/droid_fnet.safetensors"
#endif

namespace flowslam_study {

enum class Preset { orbslam3, orbslam3_of, orbslam3_of_u };
/// The -of presets' flow: the paper's network, OpenCV DIS (a classical peer), or the synthetic sequence's exact flow
/// (sim::OracleFlow, an ablation: what the association reaches with a perfect network), or FlowGRU's flow with the
/// confidence its true error calls for (sim::OracleConfidence, an ablation: what OF-U reaches with a perfect confidence:
/// the Laplace reading exp(−|e|/b0), or 1 where the flow is right to 2 px and 0 elsewhere).
enum class FlowNet { flowgru, dis, oracle, oracle_confidence, oracle_correct };

/// "orbslam3", "orbslam3-of", "orbslam3-of-u" (flowslam_run's --preset names).
[[nodiscard]] inline std::string_view preset_name(Preset p) {
  switch (p) {
    case Preset::orbslam3: return "orbslam3";
    case Preset::orbslam3_of: return "orbslam3-of";
    case Preset::orbslam3_of_u: return "orbslam3-of-u";
  }
  return "?";
}
[[nodiscard]] inline std::optional<Preset> parse_preset(std::string_view s) {
  for (const Preset p : {Preset::orbslam3, Preset::orbslam3_of, Preset::orbslam3_of_u})
    if (preset_name(p) == s) return p;
  return std::nullopt;
}
[[nodiscard]] inline std::string_view flow_name(FlowNet f) {
  switch (f) {
    case FlowNet::flowgru: return "flowgru";
    case FlowNet::dis: return "dis";
    case FlowNet::oracle: return "oracle";
    case FlowNet::oracle_confidence: return "flowgru-oracle-confidence";
    case FlowNet::oracle_correct: return "flowgru-oracle-correct";
  }
  return "?";
}
[[nodiscard]] inline std::optional<FlowNet> parse_flow(std::string_view s) {
  for (const FlowNet f :
       {FlowNet::flowgru, FlowNet::dis, FlowNet::oracle, FlowNet::oracle_confidence, FlowNet::oracle_correct})
    if (flow_name(f) == s) return f;
  return std::nullopt;
}

/// FlowGRU's default options, with DROID's encoder at its default place (read only by a network that matches with it).
[[nodiscard]] inline flowslam::FlowGRUOptions default_flow_options() {
  flowslam::FlowGRUOptions o;
  o.droid_fnet = FLOWSLAM_DEFAULT_DROID_FNET;
  return o;
}

/// What every run of a study shares.
struct RunSetup {
  std::shared_ptr<const flowslam::Vocabulary> vocabulary;
  std::filesystem::path flow_weights;  ///< FlowGRU weights (FlowNet::flowgru)
  std::filesystem::path flow_prior_weights;  ///< optional coarser FlowGRU seeding it (make_flow_gru); empty: none
  flowslam::FlowGRUOptions flow_options = default_flow_options();  ///< the networks' options (droid_fnet, where needed)
  FlowNet flow = FlowNet::flowgru;
  bool threaded = false;
  bool loop_closing = true;
  bool overlap_extraction = true;  ///< FlowAssociationConfig::overlap_extraction (--no-overlap: off)
  bool gate_on_confidence = false;  ///< LearnedConfidenceWeighting::gate_on_confidence (--gate-on-confidence: on)
  flowslam::RunOptions options;
};

/// Runs `preset` on `dataset` as flowslam_run does: ORB-SLAM3's defaults with the settings' extractor for `orbslam3`;
/// for the flow presets FlowAssociation<Net> (the settings' feature budget and FAST thresholds at level 0 only) and
/// the paper's 7-inlier tracking threshold (flow_variant_config). A fresh system (and network) per run.
[[nodiscard]] inline flowslam::RunSummary run_preset(Preset preset, const flowslam::AnyDataset& dataset,
                                                     const RunSetup& setup) {
  const flowslam::CameraCalibration& calib = dataset.camera();
  const flowslam::AnyCamera camera = flowslam::make_camera(calib);
  flowslam::SlamConfig config;
  config.fps = calib.fps;
  config.scheduling = setup.threaded ? flowslam::Scheduling::threaded : flowslam::Scheduling::sequential;
  config.loop_closing = setup.loop_closing;
  const cv::Size input(calib.width, calib.height);
  if (preset == Preset::orbslam3) {
    flowslam::OrbMatchingConfig orb;
    orb.extractor = flowslam::OrbExtractorConfig::from(dataset.settings().orb);
    flowslam::OrbSlam3 slam(camera, setup.vocabulary, config, flowslam::OrbMatching(orb), {}, {}, input);
    return flowslam::run_sequence(slam, dataset, setup.options);
  }
  const flowslam::SlamConfig flow_config = flowslam::flow_variant_config(config);
  flowslam::FlowAssociationConfig fa;
  fa.extractor = flowslam::OrbExtractorConfig::from(dataset.settings().orb);
  fa.extractor.n_levels = 1;
  fa.overlap_extraction = setup.overlap_extraction;
  const auto run_with = [&]<class Net>(std::shared_ptr<Net> net) {
    if (preset == Preset::orbslam3_of) {
      flowslam::OrbSlam3OFWith<Net> slam(camera, setup.vocabulary, flow_config, flowslam::FlowAssociation<Net>(net, fa),
                                         {}, {}, input);
      return flowslam::run_sequence(slam, dataset, setup.options);
    }
    flowslam::LearnedConfidenceWeighting weighting;
    weighting.gate_on_confidence = setup.gate_on_confidence;
    flowslam::OrbSlam3OFUWith<Net> slam(camera, setup.vocabulary, flow_config, flowslam::FlowAssociation<Net>(net, fa),
                                        weighting, {}, input);
    return flowslam::run_sequence(slam, dataset, setup.options);
  };
  if (setup.flow == FlowNet::dis) {
    return run_with(std::make_shared<flowslam::DisFlow>(
        flowslam::DisFlowOptions{cv::DISOpticalFlow::PRESET_MEDIUM, true}));
  }
  const auto network = [&] {
    return std::shared_ptr<flowslam::FlowGRUNet>(
        flowslam::make_flow_gru(setup.flow_weights, setup.flow_prior_weights, setup.flow_options));
  };
  if (setup.flow == FlowNet::oracle || setup.flow == FlowNet::oracle_confidence ||
      setup.flow == FlowNet::oracle_correct) {
    const std::string flag = "--flow " + std::string(flow_name(setup.flow));
    std::optional<flowslam::sim::SequenceSpec> spec = flowslam::sim::read_sequence_spec(dataset.root());
    if (!spec) {
      throw flowslam::Error(flag + " needs a synthetic suite sequence (a folder whose sequence.yaml names it, "
                            "as flowslam_render and flowslam_study write it); '" + dataset.root().string() +
                            "' is not one");
    }
    if (setup.options.faults.kidnap_at >= 0) {
      throw flowslam::Error(flag + " follows the frames in order: it cannot be combined with a kidnap");
    }
    if (setup.flow == FlowNet::oracle) return run_with(std::make_shared<flowslam::sim::OracleFlow>(std::move(*spec)));
    const auto kind = setup.flow == FlowNet::oracle_correct ? flowslam::sim::OracleConfidenceKind::correct
                                                            : flowslam::sim::OracleConfidenceKind::laplace;
    return run_with(
        std::make_shared<flowslam::sim::OracleConfidence<flowslam::FlowGRUNet>>(network(), std::move(*spec), kind));
  }
  return run_with(network());
}

/// The record's identity (sequence, preset, flow, mode, run) for a run of `preset` under `setup`.
[[nodiscard]] inline RunRecord record_key(const std::string& sequence, Preset preset, const RunSetup& setup, int run) {
  RunRecord r;
  r.sequence = sequence;
  r.preset = std::string(preset_name(preset));
  r.flow = preset == Preset::orbslam3 ? std::string() : std::string(flow_name(setup.flow));
  // A different system, so a different record (and table column) when a study folder is resumed.
  if (preset == Preset::orbslam3_of_u && setup.gate_on_confidence) r.flow += "-gate-on-c";
  r.mode = !setup.threaded ? "sequential" : setup.options.realtime ? "threaded-realtime" : "threaded";
  r.run = run;
  return r;
}

/// Runs one preset once and scores it (make_record); `summary` receives the full RunSummary when not null.
[[nodiscard]] inline RunRecord run_and_score(const std::string& sequence, Preset preset,
                                             const flowslam::AnyDataset& dataset, const RunSetup& setup, int run,
                                             flowslam::RunSummary* summary = nullptr) {
  const auto t0 = std::chrono::steady_clock::now();
  flowslam::RunSummary s = run_preset(preset, dataset, setup);
  RunRecord r = make_record(s, flowslam::ground_truth(dataset), record_key(sequence, preset, setup, run));
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (summary != nullptr) *summary = std::move(s);
  return r;
}

/// Renders the first `frames` frames of a suite sequence into `dir` (TartanAir layout, no depth), unless `dir`
/// already holds a finished rendering with at least that many frames: sequence.yaml is written last, and the
/// rendering goes to `dir`.partial first, renamed when done, so a killed study never leaves a half sequence.
/// Returns true when it rendered.
inline bool render_cached(flowslam::sim::SequenceSpec spec, int frames, const std::filesystem::path& dir,
                          bool progress) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_regular_file(dir / "sequence.yaml", ec)) {
    int n = 0;
    for (const auto& e : fs::directory_iterator(dir / "image_left", ec)) n += e.path().extension() == ".png" ? 1 : 0;
    if (n >= frames) return false;
  }
  spec.frames = frames;
  const fs::path partial = dir.string() + ".partial";
  fs::remove_all(partial, ec);
  flowslam::sim::SequenceGenerator generator(spec);
  flowslam::sim::WriteOptions write_options;
  write_options.depth = false;
  const std::string name = spec.name;
  if (progress) {
    write_options.progress = [name](int done, int total) {
      if (done == total || done % 20 == 0) {
        std::fprintf(stderr, "\rrendering %s: %d/%d frames", name.c_str(), done, total);
      }
      if (done == total) std::fputc('\n', stderr);
    };
  }
  flowslam::sim::write_sequence(generator, partial, write_options);
  fs::remove_all(dir, ec);
  fs::create_directories(dir.parent_path());
  fs::rename(partial, dir);
  return true;
}

}  // namespace flowslam_study
