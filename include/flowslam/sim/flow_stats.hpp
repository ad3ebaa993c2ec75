// SPDX-License-Identifier: BSD-3-Clause
// flowslam/sim: flow-magnitude statistics of a sequence (percentiles and tail fractions, as in Fig. 4
// of "Why does Deep Learning Improve Visual SLAM?").
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "flowslam/sim/ground_truth.hpp"
#include "flowslam/sim/sequence.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE
namespace sim {

/// Pooled statistics of |flow| over the valid pixels of several frame pairs.
struct FlowStats {
  static constexpr std::array<double, 5> kThresholds = {5.0, 10.0, 20.0, 40.0, 80.0};
  int pairs = 0;
  std::int64_t valid_pixels = 0;
  double valid_fraction = 0.0;  ///< valid / all pixels of the pairs
  double p50 = 0.0, p75 = 0.0, p95 = 0.0, mean = 0.0;
  std::array<double, 5> frac_above{};  ///< fraction of valid pixels with |flow| > 5, 10, 20, 40, 80 px

  /// One JSON object (no trailing newline).
  [[nodiscard]] std::string to_json() const {
    std::ostringstream os;
    os.precision(4);
    os << "{\"pairs\": " << pairs << ", \"valid_fraction\": " << valid_fraction << ", \"p50\": " << p50
       << ", \"p75\": " << p75 << ", \"p95\": " << p95 << ", \"mean\": " << mean;
    for (std::size_t k = 0; k < kThresholds.size(); ++k)
      os << ", \"frac_gt_" << static_cast<int>(kThresholds[k]) << "\": " << frac_above[k];
    os << "}";
    return os.str();
  }
};

/// Accumulates flow fields into a fine histogram (1/32 px bins up to 2048 px) so that percentiles are
/// deterministic and memory stays constant.
class FlowStatsAccumulator {
 public:
  static constexpr double kBin = 1.0 / 32.0;
  static constexpr int kBins = 2048 * 32;

  FlowStatsAccumulator() : hist_(static_cast<std::size_t>(kBins) + 1, 0) {}

  void add(const FlowGt& gt) {
    ++pairs_;
    total_ += static_cast<std::int64_t>(gt.mask.total());
    for (int r = 0; r < gt.mask.rows; ++r) {
      const auto* f = gt.flow.ptr<cv::Vec2f>(r);
      const std::uint8_t* m = gt.mask.ptr<std::uint8_t>(r);
      for (int c = 0; c < gt.mask.cols; ++c) {
        if (!m[c]) continue;
        const double mag = std::hypot(static_cast<double>(f[c][0]), static_cast<double>(f[c][1]));
        sum_ += mag;
        ++valid_;
        for (std::size_t k = 0; k < FlowStats::kThresholds.size(); ++k)
          if (mag > FlowStats::kThresholds[k]) ++above_[k];
        ++hist_[static_cast<std::size_t>(std::min<double>(kBins, mag / kBin))];
      }
    }
  }

  [[nodiscard]] FlowStats stats() const {
    FlowStats s;
    s.pairs = pairs_;
    s.valid_pixels = valid_;
    s.valid_fraction = total_ > 0 ? static_cast<double>(valid_) / static_cast<double>(total_) : 0.0;
    if (valid_ == 0) return s;
    s.mean = sum_ / static_cast<double>(valid_);
    for (std::size_t k = 0; k < above_.size(); ++k) s.frac_above[k] = static_cast<double>(above_[k]) / static_cast<double>(valid_);
    auto pct = [&](double q) {
      const auto target = static_cast<std::int64_t>(std::ceil(q * static_cast<double>(valid_)));
      std::int64_t acc = 0;
      for (std::size_t b = 0; b < hist_.size(); ++b) {
        acc += hist_[b];
        if (acc >= target) return (static_cast<double>(b) + 0.5) * kBin;
      }
      return kBins * kBin;
    };
    s.p50 = pct(0.50);
    s.p75 = pct(0.75);
    s.p95 = pct(0.95);
    return s;
  }

 private:
  std::vector<std::int64_t> hist_;
  std::array<std::int64_t, 5> above_{};
  std::int64_t valid_ = 0, total_ = 0;
  double sum_ = 0.0;
  int pairs_ = 0;
};

/// Flow statistics of pairs (i, i + k) for i = 0, stride, 2·stride, … (static-scene GT, valid pixels).
[[nodiscard]] inline FlowStats flow_statistics(SequenceGenerator& gen, int stride = 10, int k = 1,
                                               const std::function<void(int, int)>& progress = {}) {
  FlowStatsAccumulator acc;
  const int n = gen.size();
  int done = 0;
  const int total = n > k ? (n - k - 1) / stride + 1 : 0;
  for (int i = 0; i + k < n; i += stride) {
    acc.add(gen.flow(i, i + k));
    if (progress) progress(++done, total);
  }
  return acc.stats();
}

}  // namespace sim
FLOWSLAM_END_NAMESPACE
