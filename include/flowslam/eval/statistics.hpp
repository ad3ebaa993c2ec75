// SPDX-License-Identifier: BSD-3-Clause
// flowslam/eval: summary statistics of an error series, as evo and rpg_trajectory_evaluation report them.
#pragma once

#include <algorithm>
#include <cmath>
#include <span>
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

FLOWSLAM_END_NAMESPACE
