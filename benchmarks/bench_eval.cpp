// SPDX-License-Identifier: BSD-3-Clause
// Evaluation speed: associating 20,000 GT poses with 1,400 estimates (the target: ≤ 5 ms; rpg's Python
// O(N·M) association takes ~10 s), and a whole evaluation of such a pair.
#include <cmath>
#include <vector>

#include <benchmark/benchmark.h>

#include "flowslam/eval/evaluate.hpp"

namespace {

using namespace flowslam;

/// 20,000 GT stamps at 200 Hz (EuRoC-like) and 1,400 estimate stamps at ~20 Hz with jitter, as double seconds.
struct Stamps {
  std::vector<double> gt_s, est_s;
  std::vector<TimestampNs> gt_ns, est_ns;
  Stamps() {
    const TimestampNs t0 = 1'403'715'523'912'143'000;
    for (int j = 0; j < 20000; ++j) gt_ns.push_back(t0 + j * 5'000'000LL);
    for (int i = 0; i < 1400; ++i) {
      est_ns.push_back(t0 + i * 71'400'000LL + (i * 7919 % 3000) * 1000LL);
    }
    for (const auto t : gt_ns) gt_s.push_back(static_cast<double>(t) / 1e9);
    for (const auto t : est_ns) est_s.push_back(static_cast<double>(t) / 1e9);
  }
};
const Stamps& stamps() {
  static const Stamps s;
  return s;
}

void BM_AssociateRpg_20000gt_1400est(benchmark::State& state) {
  const auto& s = stamps();
  for (auto _ : state) {
    const Association a = associate_rpg(s.est_s, s.gt_s);
    benchmark::DoNotOptimize(a.est_index.data());
  }
}
BENCHMARK(BM_AssociateRpg_20000gt_1400est)->Unit(benchmark::kMillisecond);

void BM_AssociateRpgExactNs_20000gt_1400est(benchmark::State& state) {
  const auto& s = stamps();
  for (auto _ : state) {
    const Association a = associate_rpg(s.est_ns, s.gt_ns);
    benchmark::DoNotOptimize(a.est_index.data());
  }
}
BENCHMARK(BM_AssociateRpgExactNs_20000gt_1400est)->Unit(benchmark::kMillisecond);

void BM_AssociateEvo_20000gt_1400est(benchmark::State& state) {
  const auto& s = stamps();
  for (auto _ : state) {
    const Association a = associate_evo(s.est_s, s.gt_s);
    benchmark::DoNotOptimize(a.est_index.data());
  }
}
BENCHMARK(BM_AssociateEvo_20000gt_1400est)->Unit(benchmark::kMillisecond);

void BM_EvaluateSim3_20000gt_1400est(benchmark::State& state) {
  const auto& s = stamps();
  Trajectory gt, est;
  gt.stamps_ns = s.gt_ns;
  est.stamps_ns = s.est_ns;
  for (std::size_t j = 0; j < s.gt_ns.size(); ++j) {
    const double a = 1e-3 * static_cast<double>(j);
    gt.poses.emplace_back(SO3d::exp(Vec3d(0.1 * std::sin(a), a, 0.0)), Vec3d(std::sin(a), std::cos(0.7 * a), 0.1 * a));
  }
  for (std::size_t i = 0; i < s.est_ns.size(); ++i) {
    est.poses.push_back(gt.poses[std::min<std::size_t>(gt.size() - 1, i * 1428 / 100)]);
  }
  for (auto _ : state) {
    const EvaluationReport r = evaluate_trajectory(gt, est, EvaluationConfig{});
    benchmark::DoNotOptimize(r.ate_t.rmse);
  }
}
BENCHMARK(BM_EvaluateSim3_20000gt_1400est)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
