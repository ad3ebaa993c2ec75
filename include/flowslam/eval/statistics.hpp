// SPDX-License-Identifier: BSD-3-Clause
// flowslam/eval: summary statistics of an error series, as evo and rpg_trajectory_evaluation report them.
#pragma once

#include <algorithm>
#include <cmath>
#include <span>
#include <utility>
#include <vector>

#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// rmse, mean, median (numpy: mean of the two middle values for even N), population std (numpy's ddof = 0), min,
/// max and the count of an error series. All zero for an empty series.
struct ErrorStatistics {
  double rmse = 0.0;
  double mean = 0.0;
  double median = 0.0;
  double std = 0.0;
  double min = 0.0;
  double max = 0.0;
  std::size_t n = 0;
};

[[nodiscard]] inline ErrorStatistics compute_statistics(std::span<const double> errors) {
  ErrorStatistics s;
  s.n = errors.size();
  if (errors.empty()) return s;
  double sum = 0.0;
  double sum_sq = 0.0;
  for (const double e : errors) {
    sum += e;
    sum_sq += e * e;
  }
  const auto n = static_cast<double>(errors.size());
  s.mean = sum / n;
  s.rmse = std::sqrt(sum_sq / n);
  double var = 0.0;
  for (const double e : errors) var += (e - s.mean) * (e - s.mean);
  s.std = std::sqrt(var / n);
  std::vector<double> sorted(errors.begin(), errors.end());
  std::sort(sorted.begin(), sorted.end());
  s.min = sorted.front();
  s.max = sorted.back();
  const std::size_t mid = sorted.size() / 2;
  s.median = sorted.size() % 2 == 1 ? sorted[mid] : 0.5 * (sorted[mid - 1] + sorted[mid]);
  return s;
}

/// The probability that a random element of `higher` exceeds a random element of `lower`, ties counting half: the
/// area under the ROC curve of a score that should rank `higher` first (Mann–Whitney U / (n_higher · n_lower), by the
/// rank sum with mean ranks for ties). 0.5 is no ranking, 1 a perfect one; NaN when either side is empty. flowslam_flow
/// ranks the association's right matches against its wrong ones by their confidence with it.
[[nodiscard]] inline double ranking_auc(std::span<const float> higher, std::span<const float> lower) {
  if (higher.empty() || lower.empty()) return std::nan("");
  std::vector<std::pair<float, bool>> all;  // (score, from `higher`)
  all.reserve(higher.size() + lower.size());
  for (const float c : higher) all.emplace_back(c, true);
  for (const float c : lower) all.emplace_back(c, false);
  std::sort(all.begin(), all.end());
  double rank_sum = 0.0;  // of `higher`, 1-based ranks
  for (std::size_t i = 0; i < all.size();) {
    std::size_t j = i;
    while (j < all.size() && all[j].first == all[i].first) ++j;
    const double mean_rank = 0.5 * static_cast<double>(i + 1 + j);
    for (std::size_t t = i; t < j; ++t) rank_sum += all[t].second ? mean_rank : 0.0;
    i = j;
  }
  const auto n_higher = static_cast<double>(higher.size());
  const auto n_lower = static_cast<double>(lower.size());
  return (rank_sum - n_higher * (n_higher + 1.0) / 2.0) / (n_higher * n_lower);
}

FLOWSLAM_END_NAMESPACE
