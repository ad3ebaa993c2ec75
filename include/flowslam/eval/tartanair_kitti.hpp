// SPDX-License-Identifier: BSD-3-Clause
// flowslam/eval: the TartanAir tool's "KITTI" score (rotation deg/m and translation ratio over 5…40 m segments).
#pragma once

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include "flowslam/core/error.hpp"
#include "flowslam/eval/rpe.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// The TartanAir tool's `kitti_score` (castacks/tartanair_tools 841584a, `TartanAirEvaluator.evaluate_one_trajectory`):
///  1. both trajectories are moved so that their first pose is the identity (`shift0`);
///  2. the estimate's positions are multiplied by 1 / mean(‖Δp_est‖ / ‖Δp_gt‖) over the steps with ‖Δp_gt‖ > 1e-4
///     (`rescale`; skipped without scale);
///  3. for every start frame and every length L ∈ {5, 10, …, 40} m of GT path, the first frame whose GT distance
///     exceeds d_start + L (strictly); E = (T_est,rel)⁻¹ T_gt,rel; r = arccos(½(tr R_E − 1)), t = ‖t_E‖;
///  4. r/L and t/L are averaged per length, then over the lengths that have segments.
/// Rows are paired by index. Units: deg/m and a ratio (not %), as the tool reports them.
struct TartanAirKittiScore {
  double rot_deg_per_m = 0.0;
  double trans_ratio = 0.0;
  double rescale = 1.0;  ///< the scale of step 2 (the tool prints it as "Scale")
  std::size_t n_lengths = 0;
};

[[nodiscard]] inline TartanAirKittiScore tartanair_kitti_score(const std::vector<SE3d>& gt_in,
                                                               const std::vector<SE3d>& est_in, bool with_scale) {
  if (gt_in.size() != est_in.size()) throw Error("TartanAir KITTI score: the trajectories must have equal lengths");
  const std::size_t n = gt_in.size();
  TartanAirKittiScore score;
  if (n < 2) return score;
  std::vector<SE3d> gt(n), est(n);
  for (std::size_t k = 0; k < n; ++k) {
    gt[k] = gt_in.front().inverse() * gt_in[k];
    est[k] = est_in.front().inverse() * est_in[k];
  }
  if (with_scale) {
    double sum = 0.0;
    std::size_t count = 0;
    for (std::size_t k = 1; k < n; ++k) {
      const double speed_gt = (gt[k].translation() - gt[k - 1].translation()).norm();
      if (!(speed_gt > 1e-4)) continue;
      sum += (est[k].translation() - est[k - 1].translation()).norm() / speed_gt;
      ++count;
    }
    if (count == 0 || !(sum > 0.0)) throw Error("TartanAir KITTI score: the ground truth does not move");
    score.rescale = static_cast<double>(count) / sum;
    for (auto& T : est) T = SE3d(T.so3(), score.rescale * T.translation());
  }
  const std::vector<double> dist = distances_from_start(gt);

  double rot_sum_over_lengths = 0.0, trans_sum_over_lengths = 0.0;
  for (const double L : {5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0}) {
    double r_sum = 0.0, t_sum = 0.0;
    std::size_t count = 0;
    for (std::size_t first = 0; first < n; ++first) {
      const auto it = std::upper_bound(dist.begin() + static_cast<std::ptrdiff_t>(first), dist.end(), dist[first] + L);
      if (it == dist.end()) continue;
      const auto last = static_cast<std::size_t>(it - dist.begin());
      const SE3d E = (est[first].inverse() * est[last]).inverse() * (gt[first].inverse() * gt[last]);
      const double c = std::clamp(0.5 * (E.rotation_matrix().trace() - 1.0), -1.0, 1.0);
      r_sum += std::acos(c) / L;
      t_sum += E.translation().norm() / L;
      ++count;
    }
    if (count == 0) continue;
    rot_sum_over_lengths += r_sum / static_cast<double>(count) * 180.0 / std::numbers::pi;
    trans_sum_over_lengths += t_sum / static_cast<double>(count);
    ++score.n_lengths;
  }
  if (score.n_lengths > 0) {
    score.rot_deg_per_m = rot_sum_over_lengths / static_cast<double>(score.n_lengths);
    score.trans_ratio = trans_sum_over_lengths / static_cast<double>(score.n_lengths);
  }
  return score;
}

FLOWSLAM_END_NAMESPACE
