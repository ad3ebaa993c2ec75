// SPDX-License-Identifier: BSD-3-Clause
// flowslam_study: every preset on every sequence of a suite or folder; the paper's Tables I–III (docs/study.md).
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "flowslam/io/trajectory.hpp"
#include "flowslam/pipeline/presets.hpp"
#include "flowslam/pipeline/runner.hpp"
#include "flowslam/sim/sim.hpp"
#include "study_runner.hpp"
#include "study_tables.hpp"

#ifndef FLOWSLAM_DEFAULT_VOCABULARY
#define FLOWSLAM_DEFAULT_VOCABULARY ""
#endif
#ifndef FLOWSLAM_DEFAULT_FLOW_WEIGHTS
#define FLOWSLAM_DEFAULT_FLOW_WEIGHTS "models/flow/flowgru_s.safetensors"
#endif

// The three presets (and their DIS-flow and oracle-flow variants), explicitly instantiated: every member of each pipeline compiles
// here once, whether or not this program calls it (issue #6).
template class flowslam::Slam<flowslam::OrbMatching, flowslam::PyramidLevelWeighting, flowslam::CeresBackend>;
template class flowslam::Slam<flowslam::FlowAssociation<flowslam::FlowGRUNet>, flowslam::UniformWeighting,
                              flowslam::CeresBackend>;
template class flowslam::Slam<flowslam::FlowAssociation<flowslam::FlowGRUNet>, flowslam::LearnedConfidenceWeighting,
                              flowslam::CeresBackend>;
template class flowslam::Slam<flowslam::FlowAssociation<flowslam::DisFlow>, flowslam::UniformWeighting,
                              flowslam::CeresBackend>;
template class flowslam::Slam<flowslam::FlowAssociation<flowslam::DisFlow>, flowslam::LearnedConfidenceWeighting,
                              flowslam::CeresBackend>;
template class flowslam::Slam<flowslam::FlowAssociation<flowslam::sim::OracleFlow>, flowslam::UniformWeighting,
                              flowslam::CeresBackend>;
template class flowslam::Slam<flowslam::FlowAssociation<flowslam::sim::OracleFlow>,
                              flowslam::LearnedConfidenceWeighting, flowslam::CeresBackend>;

namespace {

namespace fs = std::filesystem;
namespace study = flowslam_study;

/// This binary, in every record it writes.
constexpr const char* kBuild = __DATE__ " " __TIME__;

constexpr const char* kUsage = R"(usage: flowslam_study --suite SUITE|DIR[,...] --presets P[,...] --out DIR [options]

Runs every preset on every sequence and writes the paper's Table I/II (ATE_T / ATE_R, orientation-fitted ATE_R) and
Table III (mean ms per frame) to DIR/tables.md and DIR/study.json, one record per run under DIR/runs/. A run whose
record exists is not run again, so a killed study resumes where it stopped.

  --suite LIST           comma-separated, repeatable: tartan-like, fpv-like (synthetic, rendered on demand) or a
                         dataset folder (any folder flowslam_run accepts: TartanAir, EuRoC, TUM, KITTI, UZH-FPV, images)
  --presets LIST         orbslam3, orbslam3-of, orbslam3-of-u (default: all three)
  --sequences LIST       only these sequences (suite names such as easy_00, or dataset folder names)
  --flow NAME            flow network of the -of presets: flowgru (default, the paper's), dis (OpenCV DIS),
                         oracle (the synthetic sequences' exact flow, an ablation; suite sequences only) or
                         flowgru-oracle-confidence / flowgru-oracle-correct (FlowGRU's flow with the confidence
                         its true error calls for: exp(-|error|/1.661 px) per axis / 1 where the error is below
                         2 px, else 0; ablations for OF-U, suite sequences only)
  --weights FILE         FlowGRU weights (default: the committed models/flow/flowgru_s.safetensors)
  --prior-weights FILE   a coarser FlowGRU whose flow seeds the --weights network on every pair (a cascade)
  --droid-fnet FILE      DROID's feature encoder, for a --weights network that matches with it (models/flow_droid;
                         default: ../shared/data/weights/droid_encoders/droid_fnet.safetensors beside the source)
  --vocabulary FILE      bag-of-words vocabulary (default: the committed models/vocabulary file)
  --threaded             local mapping and loop closing in their own threads (default: sequential, deterministic)
  --runs N               threaded mode: N runs per preset and sequence, averaged (the paper: 3); sequential: 1
  --realtime             feed frames at their time stamps, as ORB-SLAM3's examples do (threaded mode)
  --no-loop-closing      no loop detection / correction
  --no-overlap           flow presets: extract on one thread (by default the network's encoder and the flow from
                         the previous frame run on a second thread while the ORB extractor runs)
  --gate-on-confidence   orbslam3-of-u: the χ² outlier test on the confidence-weighted residual (g2o's chi2 read
                         literally: gates of 2.45/√c px); by default it tests at OF's information 1 (2.45 px)
  --max-frames N         the first N frames of each sequence (a suite sequence is rendered that long)
  --out DIR              the study folder (tables, records, per-run summaries and trajectories)
  --cache DIR            where suite sequences are rendered (default: DIR/cache)
  --list                 print the sequences that would run and exit
  --quiet                no per-frame progress bar (the one-line report per run stays)
  -h, --help             this text
)";

[[noreturn]] void usage_error(const std::string& message) {
  std::fprintf(stderr, "flowslam_study: %s\n\n%s", message.c_str(), kUsage);
  std::exit(2);
}

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

std::shared_ptr<const flowslam::Vocabulary> load_vocabulary(const std::string& path) {
  if (path.empty()) usage_error("no vocabulary: pass --vocabulary FILE");
  return std::make_shared<const flowslam::Vocabulary>(flowslam::Vocabulary::load_file(path));
}

/// A sequence of the study: a suite sequence (rendered into the cache) or a dataset folder.
struct Item {
  std::string name;
  std::optional<flowslam::sim::SequenceSpec> spec;
  fs::path dir;
};

/// The progress line of a run found recorded: which file, and the build that made it when not this one.
std::string resumed_note(const fs::path& file, const study::RunRecord& r) {
  std::string note = "done before (" + file.string();
  if (r.build != kBuild) note += ", by build " + (r.build.empty() ? std::string("unrecorded") : r.build);
  return note + ")";
}

std::string one_line(const study::RunRecord& r, double wall_s) {
  char b[512];
  std::snprintf(b, sizeof b,
                "init %s, %zu/%zu tracked, untracked after init %zu%s%s, %d map(s), ATE_T %s, %.1f ms/frame, "
                "%.0f s: %s",
                r.init_frame >= 0 ? std::to_string(r.init_frame).c_str() : "never", r.tracked_frames, r.frames,
                r.untracked_after_init,
                r.first_untracked >= 0 ? (" from frame " + std::to_string(r.first_untracked)).c_str() : "",
                r.gap_frame >= 0 ? (" (scored before the gap at " + std::to_string(r.gap_frame) + ")").c_str() : "",
                r.maps, r.ate_t ? (std::to_string(*r.ate_t) + " m").c_str() : "-", r.mean_ms_per_frame, wall_s,
                r.complete ? (r.truncated ? "complete*" : "complete") : "-");
  return b;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> suites, preset_names, only;
  std::optional<fs::path> out, cache;
  std::string flow = "flowgru", weights = FLOWSLAM_DEFAULT_FLOW_WEIGHTS, prior_weights, vocabulary = FLOWSLAM_DEFAULT_VOCABULARY;
  int runs = 1;
  bool runs_given = false, quiet = false, list_only = false;
  study::RunSetup setup;
  std::string command;
  for (int i = 0; i < argc; ++i) command += (i > 0 ? " " : "") + std::string(i == 0 ? "flowslam_study" : argv[i]);
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage_error(a + " needs a value");
      return argv[++i];
    };
    auto positive = [&](const std::string& v) {
      try {
        std::size_t pos = 0;
        const long x = std::stol(v, &pos);
        if (pos != v.size() || x <= 0) throw std::invalid_argument(v);
        return x;
      } catch (const std::exception&) {
        usage_error(a + " needs a positive integer, got '" + v + "'");
      }
    };
    if (a == "-h" || a == "--help") {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (a == "--suite") {
      for (const auto& s : split_list(value())) suites.push_back(s);
    } else if (a == "--presets") preset_names = split_list(value());
    else if (a == "--sequences") only = split_list(value());
    else if (a == "--flow") flow = value();
    else if (a == "--weights") weights = value();
    else if (a == "--prior-weights") prior_weights = value();
    else if (a == "--droid-fnet") setup.flow_options.droid_fnet = value();
    else if (a == "--vocabulary") vocabulary = value();
    else if (a == "--threaded") setup.threaded = true;
    else if (a == "--runs") {
      runs = static_cast<int>(positive(value()));
      runs_given = true;
    } else if (a == "--realtime") setup.options.realtime = true;
    else if (a == "--no-loop-closing") setup.loop_closing = false;
    else if (a == "--no-overlap") setup.overlap_extraction = false;
    else if (a == "--gate-on-confidence") setup.gate_on_confidence = true;
    else if (a == "--max-frames") setup.options.max_frames = static_cast<std::size_t>(positive(value()));
    else if (a == "--out") out = value();
    else if (a == "--cache") cache = value();
    else if (a == "--list") list_only = true;
    else if (a == "--quiet") quiet = true;
    else usage_error("unknown argument '" + a + "'");
  }
  if (suites.empty()) usage_error("no --suite given");
  if (!out && !list_only) usage_error("no --out DIR given");
  if (preset_names.empty()) preset_names = {"orbslam3", "orbslam3-of", "orbslam3-of-u"};
  std::vector<study::Preset> presets;
  for (const auto& p : preset_names) {
    const auto parsed = study::parse_preset(p);
    if (!parsed) usage_error("unknown preset '" + p + "' (available: orbslam3, orbslam3-of, orbslam3-of-u)");
    presets.push_back(*parsed);
  }
  const auto parsed_flow = study::parse_flow(flow);
  if (!parsed_flow) {
    usage_error("unknown --flow '" + flow +
                "' (available: flowgru, dis, oracle, flowgru-oracle-confidence, flowgru-oracle-correct)");
  }
  setup.flow = *parsed_flow;
  setup.flow_weights = weights;
  setup.flow_prior_weights = prior_weights;
  if (!setup.threaded && runs > 1) {
    std::fprintf(stderr, "flowslam_study: sequential mode is deterministic: 1 run per sequence (--runs %d ignored)\n",
                 runs);
    runs = 1;
  }
  if (setup.threaded && !runs_given) runs = 3;  // the paper's three runs
  if (!cache && out) cache = *out / "cache";

  // The sequences, in suite order.
  std::vector<Item> items;
  try {
    for (const std::string& s : suites) {
      std::error_code ec;
      if (s == flowslam::sim::kTartanLikeSuite || s == flowslam::sim::kFpvLikeSuite) {
        for (auto& spec : flowslam::sim::suite(s)) {
          Item it;
          it.name = spec.name;
          it.dir = (cache ? *cache : fs::path("cache")) / spec.name;
          it.spec = std::move(spec);
          items.push_back(std::move(it));
        }
      } else if (fs::is_directory(s, ec)) {
        Item it;
        it.dir = s;
        it.name = fs::path(s).lexically_normal().filename().string();
        if (it.name.empty()) it.name = fs::path(s).lexically_normal().parent_path().filename().string();
        items.push_back(std::move(it));
      } else {
        usage_error("--suite '" + s + "' is neither tartan-like, fpv-like nor a folder");
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "flowslam_study: %s\n", e.what());
    return 1;
  }
  if (!only.empty()) {
    for (const auto& name : only) {
      if (std::none_of(items.begin(), items.end(), [&](const Item& it) { return it.name == name; }))
        usage_error("--sequences: no sequence '" + name + "' in the suites given");
    }
    std::erase_if(items, [&](const Item& it) { return std::find(only.begin(), only.end(), it.name) == only.end(); });
  }
  if (list_only) {
    for (const Item& it : items) {
      std::printf("%-24s %s\n", it.name.c_str(), it.spec ? it.spec->description.c_str() : it.dir.string().c_str());
    }
    return 0;
  }

  std::vector<std::string> sequence_names, systems;
  for (const Item& it : items) sequence_names.push_back(it.name);
  for (const study::Preset p : presets) systems.push_back(study::record_key("", p, setup, 0).label());
  study::StudyInfo info;
  info.title = "flowslam study: " + [&] {
    std::string s;
    for (std::size_t i = 0; i < suites.size(); ++i) s += (i > 0 ? ", " : "") + fs::path(suites[i]).filename().string();
    return s;
  }();
  info.command = command;
  info.mode = study::record_key("", study::Preset::orbslam3, setup, 0).mode;
  info.runs = runs;
  setup.options.progress = !quiet && isatty(fileno(stderr)) != 0;

  std::vector<study::RunRecord> records;
  const auto write_tables = [&] {
    std::vector<study::RunRecord> sorted = records;
    const auto rank = [](const std::vector<std::string>& v, const std::string& x) {
      return std::find(v.begin(), v.end(), x) - v.begin();
    };
    std::stable_sort(sorted.begin(), sorted.end(), [&](const study::RunRecord& a, const study::RunRecord& b) {
      const auto ka = std::make_tuple(rank(sequence_names, a.sequence), rank(systems, a.label()), a.run);
      const auto kb = std::make_tuple(rank(sequence_names, b.sequence), rank(systems, b.label()), b.run);
      return ka < kb;
    });
    const study::StudyTables tables = study::build_tables(sorted, sequence_names, systems);
    study::write_file_atomically(*out / "tables.md", study::tables_markdown(tables, info));
    study::write_file_atomically(*out / "study.json", study::tables_json(tables, info));
  };

  int failures = 0;
  const std::size_t total = items.size() * presets.size() * static_cast<std::size_t>(runs);
  std::size_t index = 0;
  std::shared_ptr<const flowslam::Vocabulary> voc;
  try {
    fs::create_directories(*out);
    for (const Item& it : items) {
      std::optional<flowslam::AnyDataset> dataset;
      for (const study::Preset preset : presets) {
        for (int run = 0; run < runs; ++run) {
          ++index;
          study::RunRecord key = study::record_key(it.name, preset, setup, run);
          const fs::path record_file = study::record_path(*out, key);
          std::printf("[%zu/%zu] %s %s %s run %d/%d: ", index, total, it.name.c_str(), key.label().c_str(),
                      key.mode.c_str(), run + 1, runs);
          std::fflush(stdout);
          try {
            // A suite sequence's length is known before rendering: a finished study resumes without its cache.
            const int spec_frames = !it.spec ? 0
                                    : setup.options.max_frames > 0
                                        ? std::min(it.spec->frames, static_cast<int>(setup.options.max_frames))
                                        : it.spec->frames;
            if (it.spec) {
              if (const auto done = study::load_checkpoint(record_file, static_cast<std::size_t>(spec_frames))) {
                std::printf("%s\n", resumed_note(record_file, *done).c_str());
                records.push_back(*done);
                continue;
              }
            }
            if (!dataset) {
              if (it.spec && study::render_cached(*it.spec, spec_frames, it.dir, setup.options.progress)) {
                std::printf("(rendered %d frames into %s) ", spec_frames, it.dir.string().c_str());
              }
              dataset.emplace(flowslam::open_dataset(it.dir));
            }
            const std::size_t n = setup.options.max_frames > 0 ? std::min(setup.options.max_frames, dataset->size())
                                                               : dataset->size();
            if (const auto done = study::load_checkpoint(record_file, n)) {
              std::printf("%s\n", resumed_note(record_file, *done).c_str());
              records.push_back(*done);
              continue;
            }
            if (!voc) voc = load_vocabulary(vocabulary);
            setup.vocabulary = voc;
            flowslam::RunSummary summary;
            study::RunRecord r = study::run_and_score(it.name, preset, *dataset, setup, run, &summary);
            r.build = kBuild;
            const fs::path stem = record_file.parent_path() / (key.mode + "_run" + std::to_string(run));
            fs::create_directories(record_file.parent_path());
            flowslam::write_trajectory(stem.string() + "_trajectory.txt", summary.trajectory,
                                       flowslam::TrajectoryFormat::tum);
            study::write_file_atomically(stem.string() + "_summary.json",
                                         flowslam::summary_json(summary, key.label(), dataset->name()));
            study::write_file_atomically(stem.string() + "_frames.csv", flowslam::frames_csv(summary));
            study::write_file_atomically(record_file, study::record_json(r));  // last: the checkpoint
            records.push_back(r);
            std::printf("%s\n", one_line(r, r.wall_s).c_str());
          } catch (const std::exception& e) {
            ++failures;
            std::printf("error: %s\n", e.what());
          }
          std::fflush(stdout);
          write_tables();
        }
      }
    }
    write_tables();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "flowslam_study: %s\n", e.what());
    return 1;
  }
  std::printf("wrote %s and %s (%zu runs recorded, %d failed)\n", (*out / "tables.md").string().c_str(),
              (*out / "study.json").string().c_str(), records.size(), failures);
  return failures > 0 ? 1 : 0;
}
