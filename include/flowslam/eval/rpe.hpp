// SPDX-License-Identifier: BSD-3-Clause
// flowslam/eval: relative errors — evo's RPE and rpg_trajectory_evaluation's sub-trajectory relative error.
#pragma once

#include <algorithm>
#include <cmath>
#include <numbers>
#include <span>
#include <utility>
#include <vector>

#include "flowslam/core/error.hpp"
#include "flowslam/eval/ate.hpp"
#include "flowslam/eval/statistics.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

// ---- evo's RPE ------------------------------------------------------------------------------------------------

enum class RpeDeltaUnit { frames, meters };

/// evo_rpe settings: `delta` in frames or metres of the *estimate's* path (evo's default pairs source),
/// consecutive non-overlapping pairs unless `all_pairs`; `rel_tol` is evo's tolerance for all-pairs metres.
/// `scale` multiplies the estimate's relative translations (1 = evo without `-s`).
struct RpeConfig {
  double delta = 1.0;
  RpeDeltaUnit unit = RpeDeltaUnit::frames;
  bool all_pairs = false;
  double rel_tol = 0.1;
  double scale = 1.0;
};

/// evo `filters.id_pairs_from_delta` (frames: `filter_pairs_by_index`; metres: `filter_pairs_by_path`).
[[nodiscard]] inline std::vector<std::pair<std::size_t, std::size_t>> rpe_pairs(std::span<const SE3d> poses,
                                                                                const RpeConfig& config) {
  std::vector<std::pair<std::size_t, std::size_t>> pairs;
  const std::size_t n = poses.size();
  if (n == 0) return pairs;
  if (config.unit == RpeDeltaUnit::frames) {
    const auto d = static_cast<std::size_t>(config.delta);
    if (d == 0 || static_cast<double>(d) != config.delta) throw Error("RPE: delta in frames must be a positive integer");
    if (config.all_pairs) {
      for (std::size_t i = 0; i + d < n; ++i) pairs.emplace_back(i, i + d);
    } else {
      for (std::size_t i = 0; i + d < n; i += d) pairs.emplace_back(i, i + d);
    }
    return pairs;
  }
  if (config.all_pairs) {
    // For every start, the end whose path length from the start is closest to delta, within ± delta · rel_tol.
    std::vector<double> path(n, 0.0);
    for (std::size_t i = 1; i < n; ++i) {
      path[i] = path[i - 1] + (poses[i].translation() - poses[i - 1].translation()).norm();
    }
    const double tol = config.delta * config.rel_tol;
    for (std::size_t i = 0; i < n; ++i) {
      const double target = path[i] + config.delta;
      const auto it = std::lower_bound(path.begin() + static_cast<std::ptrdiff_t>(i), path.end(), target);
      std::size_t best = n;
      double best_res = tol;
      for (auto c : {it - 1, it}) {
        if (c < path.begin() + static_cast<std::ptrdiff_t>(i) || c >= path.end()) continue;
        const double res = std::abs(*c - target);
        if (res <= best_res) {
          best_res = res;
          best = static_cast<std::size_t>(c - path.begin());
        }
      }
      if (best < n) pairs.emplace_back(i, best);
    }
    return pairs;
  }
  // Consecutive: ids are the poses at which the accumulated path first reaches delta, then restarts from zero.
  std::vector<std::size_t> ids;
  double current = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    if (i > 0) current += (poses[i].translation() - poses[i - 1].translation()).norm();
    if (current >= config.delta) {
      ids.push_back(i);
      current = 0.0;
    }
  }
  for (std::size_t k = 1; k < ids.size(); ++k) pairs.emplace_back(ids[k - 1], ids[k]);
  return pairs;
}

struct RelativeErrors {
  std::vector<double> trans;    ///< ‖t(E)‖
  std::vector<double> rot_deg;  ///< ∠R(E) [deg]
};

namespace detail {
/// The 4×4 matrix of pose k, with the file's own rotation block where one was kept.
inline Mat4d pose_matrix(const std::vector<SE3d>& poses, const std::vector<Mat3d>& file_rotations, std::size_t k) {
  Mat4d T = poses[k].matrix();
  if (!file_rotations.empty()) T.topLeftCorner<3, 3>() = file_rotations[k];
  return T;
}
/// evo's `lie.se3_inverse`: [Rᵀ | −Rᵀ t], exact for a rotation and what evo applies to raw file matrices.
inline Mat4d se3_inverse_transpose(const Mat4d& T) {
  Mat4d inv = Mat4d::Identity();
  inv.topLeftCorner<3, 3>() = T.topLeftCorner<3, 3>().transpose();
  inv.topRightCorner<3, 1>() = -inv.topLeftCorner<3, 3>() * T.topRightCorner<3, 1>();
  return inv;
}
}  // namespace detail

/// evo RPE: E = (Q_i⁻¹ Q_j)⁻¹ (P_i⁻¹ P_j) over the pairs taken from the estimate, Q = ground truth, P = estimate.
/// Computed on 4×4 matrices as evo does, so raw KITTI rotation blocks (PairedPoses::*_file_rotations) are honoured.
[[nodiscard]] inline RelativeErrors relative_pose_errors(const PairedPoses& paired, const RpeConfig& config) {
  using detail::pose_matrix;
  using detail::se3_inverse_transpose;
  RelativeErrors e;
  for (const auto& [i, j] : rpe_pairs(paired.est, config)) {
    Mat4d P_ij = se3_inverse_transpose(pose_matrix(paired.est, paired.est_file_rotations, i)) *
                 pose_matrix(paired.est, paired.est_file_rotations, j);
    P_ij.topRightCorner<3, 1>() *= config.scale;
    const Mat4d Q_ij = se3_inverse_transpose(pose_matrix(paired.gt, paired.gt_file_rotations, i)) *
                       pose_matrix(paired.gt, paired.gt_file_rotations, j);
    const Mat4d E = se3_inverse_transpose(Q_ij) * P_ij;
    e.trans.push_back(E.topRightCorner<3, 1>().norm());
    e.rot_deg.push_back(rotation_angle_deg(SO3d::from_matrix(E.topLeftCorner<3, 3>()).matrix()));
  }
  return e;
}

// ---- rpg's relative error over sub-trajectory lengths ----------------------------------------------------------

/// rpg_trajectory_evaluation's default sub-trajectory lengths: 10, 20, 30, 40, 50 % of the ground-truth path.
inline constexpr double kRpgLengthFractions[] = {0.1, 0.2, 0.3, 0.4, 0.5};

/// Path length along a pose sequence (Σ‖p_{k+1} − p_k‖, summed in order as numpy's cumsum does).
[[nodiscard]] inline std::vector<double> distances_from_start(std::span<const SE3d> poses) {
  std::vector<double> d(poses.size(), 0.0);
  for (std::size_t k = 1; k < poses.size(); ++k) {
    const Vec3d v = poses[k].translation() - poses[k - 1].translation();
    d[k] = d[k - 1] + std::sqrt(v.x() * v.x() + v.y() * v.y() + v.z() * v.z());
  }
  return d;
}

/// rpg's `truncate(pct · length, 2)` lengths.
[[nodiscard]] inline std::vector<double> rpg_default_lengths(double gt_path_length) {
  std::vector<double> lengths;
  for (const double f : kRpgLengthFractions) lengths.push_back(std::trunc(f * gt_path_length * 100.0) / 100.0);
  return lengths;
}

/// Relative errors at one sub-trajectory length.
struct SubTrajectoryErrors {
  double length = 0.0;
  std::vector<double> trans;        ///< [m]
  std::vector<double> trans_perc;   ///< ‖t_err‖ / length · 100
  std::vector<double> rot_deg;      ///< [deg], arccos formula
};

/// rpg `compute_relative_error` (method "initial_pose", Tcm = I, tolerance 0.2 · length), on the associated pairs:
///  - cumulative ground-truth distances d_k; for each start k the end c_k ≥ k whose d is closest to d_k + L within
///    the tolerance (strictly closer wins, so the first of equals), starts without one dropped;
///  - like the reference, the list of found ends is then zipped with start indices 0, 1, 2, … (the two agree unless a
///    start in the middle has no end, which cannot happen on a monotone path longer than L);
///  - T_err = (T_gt,k⁻¹ T_gt,c)⁻¹ · (T_est,k⁻¹ T_est,c) with the estimate's relative translation times `scale`;
///    its translation norm and rotation angle are frame-independent, so rpg's final change of frame is omitted.
/// Fewer than 2 samples give an empty result (rpg: "Too few samples! Will not compute.").
/// `gt_distances` = distances_from_start(paired.gt), computed once by the caller for all lengths.
[[nodiscard]] inline SubTrajectoryErrors rpg_relative_errors(const PairedPoses& paired,
                                                             const std::vector<double>& gt_distances, double length,
                                                             double scale) {
  SubTrajectoryErrors out;
  out.length = length;
  const std::vector<double>& dist = gt_distances;
  const double max_diff = 0.2 * length;
  const std::size_t n = dist.size();
  std::vector<std::size_t> ends;
  for (std::size_t k = 0; k < n; ++k) {
    const double target = dist[k] + length;
    const auto first = dist.begin() + static_cast<std::ptrdiff_t>(k);
    const auto it = std::lower_bound(first, dist.end(), target);
    std::size_t best = n;
    double best_err = max_diff;
    if (it != first) {
      // The first index holding the largest value below the target (a plateau keeps its first index).
      const auto below = std::lower_bound(first, it, *(it - 1));
      const double err = std::abs(*below - target);
      if (err < best_err) {
        best_err = err;
        best = static_cast<std::size_t>(below - dist.begin());
      }
    }
    if (it != dist.end()) {
      const double err = std::abs(*it - target);
      if (err < best_err) best = static_cast<std::size_t>(it - dist.begin());
    }
    if (best < n) ends.push_back(best);
  }
  if (ends.size() < 2) return out;
  for (std::size_t k = 0; k < ends.size(); ++k) {
    const std::size_t c = ends[k];
    SE3d T_c1_c2 = paired.est[k].inverse() * paired.est[c];
    T_c1_c2 = SE3d(T_c1_c2.so3(), scale * T_c1_c2.translation());
    const SE3d T_m1_m2 = paired.gt[k].inverse() * paired.gt[c];
    const SE3d E = T_m1_m2.inverse() * T_c1_c2;
    const double tn = E.translation().norm();
    out.trans.push_back(tn);
    out.trans_perc.push_back(tn / length * 100.0);
    const double c_angle = std::clamp((E.so3().matrix().trace() - 1.0) / 2.0, -1.0, 1.0);
    out.rot_deg.push_back(std::acos(c_angle) * 180.0 / std::numbers::pi);
  }
  return out;
}

FLOWSLAM_END_NAMESPACE
