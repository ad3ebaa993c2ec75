// SPDX-License-Identifier: BSD-3-Clause
// flowslam/eval: pairing estimated poses with ground-truth poses (rpg/TUM, evo, or by row).
#pragma once

#include <algorithm>
#include <cstdint>
#include <span>
#include <string>
#include <tuple>
#include <vector>

#include "flowslam/core/error.hpp"
#include "flowslam/core/types.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// How estimate and ground-truth poses are paired (docs/evaluation.md, reference/trajectory-evaluation.md §1).
enum class AssociationMethod {
  rpg,  ///< rpg/TUM: every pair with |Δt| < max_diff (0.02 s), accepted greedily one-to-one by (|Δt|, est, gt)
  evo,  ///< evo: nearest neighbour from the shorter trajectory, |Δt| ≤ max_diff (0.01 s), not one-to-one
  row,  ///< row i ↔ row i; the row counts must be equal (TartanAir, KITTI)
};

inline constexpr double kRpgMaxDiffS = 0.02;  // rpg `load_stamped_dataset` default
inline constexpr double kEvoMaxDiffS = 0.01;  // evo `--t_max_diff` default

/// The arithmetic of time differences.
///  - `peer`: double seconds as the peer tools hold them (Trajectory::stamps_s), |Δt| in double: reproduces evo and
///    rpg exactly, including how their rounding resolves exact ties (one pair of evo's fr2_desk files resolves so).
///  - `exact`: integer nanoseconds; exact ties break by the lower index, as the tie-break rule says.
enum class TimeArithmetic { peer, exact };

/// Index pairs (est_index[k], gt_index[k]), ordered by the estimate index.
struct Association {
  std::vector<std::size_t> est_index;
  std::vector<std::size_t> gt_index;
  [[nodiscard]] std::size_t size() const noexcept { return est_index.size(); }
};

/// rpg/TUM association (with `Stamp` = double seconds or integer ns): all (i, j) with |t_est_i − t_gt_j| < max_diff, sorted by (|Δt|, i, j), accepted greedily
/// when neither i nor j is taken yet, then ordered by i. Both stamp lists must be sorted ascending (the readers
/// guarantee it). Integer nanoseconds make exact ties (EuRoC V102) break deterministically: lower estimate index,
/// then lower ground-truth index. O((N + M) · w log) where w is the number of GT stamps within the window, instead of
/// the reference script's O(N·M).
template <typename Stamp>
[[nodiscard]] Association associate_rpg(std::span<const Stamp> est, std::span<const Stamp> gt, Stamp max_diff) {
  struct Candidate {
    Stamp diff;
    std::uint32_t i;
    std::uint32_t j;
  };
  std::vector<Candidate> candidates;
  candidates.reserve(est.size() * 4);
  std::size_t lo = 0;
  for (std::size_t i = 0; i < est.size(); ++i) {
    // The window test is a superset; the exact |Δt| < max_diff test is the peer's own expression.
    while (lo < gt.size() && gt[lo] < est[i] - 2 * max_diff) ++lo;
    for (std::size_t j = lo; j < gt.size() && gt[j] < est[i] + 2 * max_diff; ++j) {
      const Stamp d = est[i] > gt[j] ? est[i] - gt[j] : gt[j] - est[i];
      if (!(d < max_diff)) continue;
      candidates.push_back({d, static_cast<std::uint32_t>(i), static_cast<std::uint32_t>(j)});
    }
  }
  std::sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) {
    return std::tie(a.diff, a.i, a.j) < std::tie(b.diff, b.i, b.j);
  });
  std::vector<std::int64_t> gt_of_est(est.size(), -1);
  std::vector<char> gt_taken(gt.size(), 0);
  for (const Candidate& c : candidates) {
    if (gt_of_est[c.i] >= 0 || gt_taken[c.j] != 0) continue;
    gt_of_est[c.i] = c.j;
    gt_taken[c.j] = 1;
  }
  Association a;
  for (std::size_t i = 0; i < est.size(); ++i) {
    if (gt_of_est[i] < 0) continue;
    a.est_index.push_back(i);
    a.gt_index.push_back(static_cast<std::size_t>(gt_of_est[i]));
  }
  return a;
}

/// evo association (`sync.associate_trajectories`): for every stamp of the shorter trajectory (the estimate when
/// the lengths are equal), the nearest stamp of the longer one, kept when |Δt| ≤ max_diff; on a tie the earlier stamp
/// wins (numpy argmin). Not one-to-one. Result ordered by the shorter trajectory's index.
template <typename Stamp>
[[nodiscard]] Association associate_evo(std::span<const Stamp> est, std::span<const Stamp> gt, Stamp max_diff) {
  // evo: traj_2 (estimate) is "longer" only when strictly longer than the reference.
  const bool est_longer = est.size() > gt.size();
  const auto shorter = est_longer ? gt : est;
  const auto longer = est_longer ? est : gt;
  Association a;
  if (longer.empty()) return a;
  for (std::size_t k = 0; k < shorter.size(); ++k) {
    const Stamp t = shorter[k];
    const auto abs_diff = [t](Stamp s) { return s > t ? s - t : t - s; };
    const auto it = std::lower_bound(longer.begin(), longer.end(), t);
    std::size_t best = static_cast<std::size_t>(it - longer.begin());
    if (best == longer.size()) {
      best = longer.size() - 1;
    } else if (best > 0 && abs_diff(longer[best - 1]) <= abs_diff(longer[best])) {
      --best;  // a tie goes to the earlier stamp
    }
    while (best > 0 && longer[best - 1] == longer[best]) --best;  // argmin: the first of repeated stamps
    if (abs_diff(longer[best]) > max_diff) continue;
    a.est_index.push_back(est_longer ? best : k);
    a.gt_index.push_back(est_longer ? k : best);
  }
  return a;
}

/// Convenience overloads on vectors of integer ns or double seconds, with the peers' default thresholds.
inline Association associate_rpg(const std::vector<TimestampNs>& est, const std::vector<TimestampNs>& gt,
                                 TimestampNs max_diff_ns = 20'000'000) {
  return associate_rpg(std::span<const TimestampNs>(est), std::span<const TimestampNs>(gt), max_diff_ns);
}
inline Association associate_rpg(const std::vector<double>& est, const std::vector<double>& gt,
                                 double max_diff_s = kRpgMaxDiffS) {
  return associate_rpg(std::span<const double>(est), std::span<const double>(gt), max_diff_s);
}
inline Association associate_evo(const std::vector<TimestampNs>& est, const std::vector<TimestampNs>& gt,
                                 TimestampNs max_diff_ns = 10'000'000) {
  return associate_evo(std::span<const TimestampNs>(est), std::span<const TimestampNs>(gt), max_diff_ns);
}
inline Association associate_evo(const std::vector<double>& est, const std::vector<double>& gt,
                                 double max_diff_s = kEvoMaxDiffS) {
  return associate_evo(std::span<const double>(est), std::span<const double>(gt), max_diff_s);
}

/// Row pairing; the TartanAir tool refuses files of different lengths (POSEFILE_LENGTH_ILLEGAL), and so do we.
[[nodiscard]] inline Association associate_by_row(std::size_t n_est, std::size_t n_gt) {
  if (n_est != n_gt) {
    throw Error("row association needs equal pose counts, got " + std::to_string(n_est) + " estimated and " +
                std::to_string(n_gt) + " ground-truth poses");
  }
  Association a;
  a.est_index.resize(n_est);
  a.gt_index.resize(n_est);
  for (std::size_t i = 0; i < n_est; ++i) a.est_index[i] = a.gt_index[i] = i;
  return a;
}

FLOWSLAM_END_NAMESPACE
