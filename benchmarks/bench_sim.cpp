// SPDX-License-Identifier: BSD-3-Clause
// bench_sim: synthetic-sequence rendering speed (frames/s at 640×480), with and without motion blur.
#include <benchmark/benchmark.h>

#include <opencv2/core.hpp>

#include "flowslam/sim/sim.hpp"

namespace sim = flowslam::sim;

namespace {

/// Renders consecutive frames of `name` (image + depth + ids, not written); blur with `subframes`.
void render_sequence(benchmark::State& state, const char* name) {
  sim::SequenceSpec s = sim::sequence_spec(name);
  const int sub = static_cast<int>(state.range(0));
  s.conditions.blur_exposure_s = sub > 1 ? 0.02 : 0.0;
  s.conditions.blur_subframes = sub;
  sim::SequenceGenerator gen(s);
  int i = 0;
  for (auto _ : state) {
    sim::SimFrame f = gen.render(i);
    benchmark::DoNotOptimize(f.image.data);
    i = (i + 7) % gen.size();
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["fps"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["threads"] = cv::getNumThreads();
}

void BM_RenderCorridors(benchmark::State& state) { render_sequence(state, "easy_00"); }
void BM_RenderOutdoor(benchmark::State& state) { render_sequence(state, "easy_02"); }
void BM_RenderForest(benchmark::State& state) { render_sequence(state, "hard_05"); }
void BM_RenderHangar45(benchmark::State& state) { render_sequence(state, "indoor_45_medium"); }

void BM_FlowGroundTruth(benchmark::State& state) {
  sim::SequenceGenerator gen(sim::sequence_spec("easy_00"));
  const sim::SimFrame a = gen.render(10), b = gen.render(11);
  for (auto _ : state) {
    sim::FlowGt gt = gen.flow(a, b);
    benchmark::DoNotOptimize(gt.flow.data);
  }
}

}  // namespace

BENCHMARK(BM_RenderCorridors)->Arg(1)->Arg(2)->Arg(4)->Arg(8)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderOutdoor)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderForest)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderHangar45)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_FlowGroundTruth)->Unit(benchmark::kMillisecond)->UseRealTime();

BENCHMARK_MAIN();
