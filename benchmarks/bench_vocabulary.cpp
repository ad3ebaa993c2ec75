// SPDX-License-Identifier: BSD-3-Clause
// bench_vocabulary: the committed vocabulary (models/vocabulary): binary and text load, transform of 1000 ORB
// descriptors (BowVector + FeatureVector), L1 score.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "flowslam/features/orb_extractor.hpp"
#include "flowslam/features/vocabulary.hpp"
#include "flowslam/sim/sequence.hpp"
#include "flowslam/sim/suites.hpp"

namespace fs = std::filesystem;
using flowslam::Vocabulary;

namespace {

const std::string kModel = (fs::path(FLOWSLAM_SOURCE_DIR) / "models" / "vocabulary" / "flowslam_orb_k10_L5.bin").string();

bool have_model(benchmark::State& state) {
  if (fs::exists(kModel)) return true;
  state.SkipWithError(("committed vocabulary absent: " + kModel).c_str());
  return false;
}

const Vocabulary& model() {
  static const Vocabulary voc = Vocabulary::load_binary(kModel);
  return voc;
}

/// The ORB descriptors (1000-feature budget) of two frames of a synthetic sequence (a benchmark seed, neither a
/// suite's nor the trainer's).
const std::vector<std::vector<flowslam::Descriptor>>& frames() {
  static const std::vector<std::vector<flowslam::Descriptor>> d = [] {
    flowslam::sim::SequenceGenerator gen(flowslam::sim::sequence_spec("easy_01", 0xBE7C0001ULL));
    flowslam::OrbExtractor orb;
    std::vector<std::vector<flowslam::Descriptor>> out;
    for (int i : {30, 33}) {
      auto f = orb.extract(gen.render(i).image).descriptors;
      f.resize(std::min<std::size_t>(f.size(), 1000));
      out.push_back(std::move(f));
    }
    return out;
  }();
  return d;
}

void BM_LoadBinary(benchmark::State& state) {
  if (!have_model(state)) return;
  for (auto _ : state) {
    Vocabulary v = Vocabulary::load_binary(kModel);
    benchmark::DoNotOptimize(v.size());
  }
  state.counters["words"] = static_cast<double>(model().size());
  state.counters["MB"] = static_cast<double>(fs::file_size(kModel)) / 1e6;
}

void BM_LoadText(benchmark::State& state) {
  if (!have_model(state)) return;
  const std::string txt = (fs::temp_directory_path() / "flowslam_bench_vocabulary.txt").string();
  model().save_text(txt);
  for (auto _ : state) {
    Vocabulary v = Vocabulary::load_text(txt);
    benchmark::DoNotOptimize(v.size());
  }
  state.counters["MB"] = static_cast<double>(fs::file_size(txt)) / 1e6;
  fs::remove(txt);
}

/// transform(descriptors, bow, fv, levelsup): levelsup 3 gives depth-2 nodes on this L = 5 tree (ORB-SLAM3: 4 on L = 6).
void BM_Transform(benchmark::State& state) {
  if (!have_model(state)) return;
  const Vocabulary& voc = model();
  const auto& d = frames()[0];
  const int levelsup = static_cast<int>(state.range(0));
  for (auto _ : state) {
    flowslam::BowVector bow;
    flowslam::FeatureVector fv;
    voc.transform(d, bow, fv, levelsup);
    benchmark::DoNotOptimize(bow.size());
  }
  state.counters["descriptors"] = static_cast<double>(d.size());
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(d.size()));
}

void BM_Score(benchmark::State& state) {
  if (!have_model(state)) return;
  const Vocabulary& voc = model();
  const flowslam::BowVector a = voc.transform(frames()[0]);
  const flowslam::BowVector b = voc.transform(frames()[1]);
  for (auto _ : state) benchmark::DoNotOptimize(voc.score(a, b));
  state.counters["score"] = voc.score(a, b);
  state.counters["words_a"] = static_cast<double>(a.size());
  state.counters["words_b"] = static_cast<double>(b.size());
}

}  // namespace

BENCHMARK(BM_LoadBinary)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_LoadText)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Transform)->Arg(3)->Arg(0)->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_Score)->Unit(benchmark::kMicrosecond)->UseRealTime();

BENCHMARK_MAIN();
