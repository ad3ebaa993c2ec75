// SPDX-License-Identifier: BSD-3-Clause
// flowslam/eval: trajectory alignment and the absolute trajectory error (ATE_T, ATE_R, orientation-fitted ATE_R).
#pragma once

#include <cmath>
#include <numbers>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "flowslam/core/error.hpp"
#include "flowslam/core/types.hpp"
#include "flowslam/eval/statistics.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/geometry/sim3.hpp"
#include "flowslam/geometry/umeyama.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// How the estimate is brought onto the ground truth before the ATE is measured.
enum class AlignmentMethod {
  sim3,            ///< Umeyama similarity on the positions (the default for monocular runs; rpg, evo `-as`, the paper)
  se3,             ///< Umeyama rigid transform (s ≡ 1; evo `-a`, rpg `se3`)
  none,            ///< identity
  tartanair_sim3,  ///< the TartanAir tool's scale formula (DROID-SLAM's reported `ate_score`), see geometry/umeyama.hpp
};

/// `n_align` < 0 fits the alignment on all pairs; N > 0 on the first N associated pairs only (evo `--n_to_align`,
/// rpg `align_num_frames`). SE(3) with N = 1 aligns the first poses (rpg's rule: R = R_gt0 R_est0ᵀ).
struct AlignmentConfig {
  AlignmentMethod method = AlignmentMethod::sim3;
  long n_align = -1;
};

/// The paired poses of one evaluation: est[k] ↔ gt[k].
struct PairedPoses {
  std::vector<SE3d> est;
  std::vector<SE3d> gt;
  /// Optional raw 3×3 blocks from KITTI files (Trajectory::file_rotations), paired like the poses; empty otherwise.
  std::vector<Mat3d> est_file_rotations;
  std::vector<Mat3d> gt_file_rotations;
  [[nodiscard]] std::size_t size() const noexcept { return est.size(); }
};

/// Aligns the paired estimate onto the ground truth: returns T_gt_est (p_gt ≈ s R p_est + t). Throws flowslam::Error
/// when the alignment is undetermined (fewer than 3 pairs, or collinear/coincident positions).
[[nodiscard]] inline Sim3d align_trajectory(const PairedPoses& pairs, const AlignmentConfig& config) {
  const std::size_t n_all = pairs.size();
  if (config.method == AlignmentMethod::none) return Sim3d();
  const std::size_t n = config.n_align > 0 ? std::min<std::size_t>(n_all, static_cast<std::size_t>(config.n_align))
                                           : n_all;
  if (n == 0) throw Error("alignment: no associated pose pairs");
  if (config.method == AlignmentMethod::se3 && n == 1) {
    const Mat3d R = pairs.gt[0].so3().matrix() * pairs.est[0].so3().matrix().transpose();
    return Sim3d(1.0, SO3d::from_matrix(R), pairs.gt[0].translation() - R * pairs.est[0].translation());
  }
  Eigen::Matrix3Xd p_est(3, static_cast<Eigen::Index>(n));
  Eigen::Matrix3Xd p_gt(3, static_cast<Eigen::Index>(n));
  for (std::size_t k = 0; k < n; ++k) {
    p_est.col(static_cast<Eigen::Index>(k)) = pairs.est[k].translation();
    p_gt.col(static_cast<Eigen::Index>(k)) = pairs.gt[k].translation();
  }
  const AlignmentResult r = config.method == AlignmentMethod::tartanair_sim3
                                ? tartanair_scale_alignment(p_est, p_gt)
                                : umeyama_alignment(p_est, p_gt, config.method == AlignmentMethod::sim3);
  if (!r) {
    throw Error(std::string("alignment: ") +
                (r.failure == AlignmentFailure::too_few_points
                     ? "fewer than 3 associated poses"
                     : "degenerate positions (collinear or coincident): the rotation is undetermined") +
                " (" + std::to_string(n) + " pairs used)");
  }
  return *r.T_target_source;
}

/// The rotation angle of R in degrees, ∈ [0, 180], computed robustly as atan2(‖vee(R − Rᵀ)‖/2, (tr R − 1)/2).
[[nodiscard]] inline double rotation_angle_deg(const Mat3d& R) {
  const Vec3d v(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
  return std::atan2(0.5 * v.norm(), 0.5 * (R.trace() - 1.0)) * 180.0 / std::numbers::pi;
}

/// Per-pair absolute errors after alignment.
struct AbsoluteErrors {
  std::vector<double> trans;    ///< ‖p_gt − (s R p̂ + t)‖ [GT units]
  std::vector<double> rot_deg;  ///< ∠(R_gtᵀ · R · R̂) [deg]
};

[[nodiscard]] inline AbsoluteErrors absolute_errors(const PairedPoses& pairs, const Sim3d& T_gt_est) {
  AbsoluteErrors e;
  e.trans.reserve(pairs.size());
  e.rot_deg.reserve(pairs.size());
  const Mat3d R = T_gt_est.so3().matrix();
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    const Vec3d p_aligned = T_gt_est * pairs.est[k].translation();
    e.trans.push_back((pairs.gt[k].translation() - p_aligned).norm());
    e.rot_deg.push_back(
        rotation_angle_deg(pairs.gt[k].so3().matrix().transpose() * R * pairs.est[k].so3().matrix()));
  }
  return e;
}

/// The world rotation R that best explains the orientations: argmin_R Σ ∠(R_gt,kᵀ R R̂_k)², i.e. the geodesic
/// (Karcher) mean of A_k = R_gt,k R̂_kᵀ, started from the chordal mean and refined by Gauss–Newton on SO(3).
/// Position-only alignment cannot fix the roll about a nearly straight path; this rotation can (docs/evaluation.md).
[[nodiscard]] inline Mat3d fit_rotation_to_orientations(const PairedPoses& pairs) {
  Mat3d sum = Mat3d::Zero();
  std::vector<SO3d> A;
  A.reserve(pairs.size());
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    A.push_back(pairs.gt[k].so3() * pairs.est[k].so3().inverse());
    sum += A.back().matrix();
  }
  SO3d R = SO3d::from_matrix(sum);  // chordal L2 mean: the projection of Σ A_k onto SO(3)
  for (int it = 0; it < 50; ++it) {
    Vec3d delta = Vec3d::Zero();
    for (const SO3d& Ak : A) delta += (R.inverse() * Ak).log();
    delta /= static_cast<double>(A.size());
    R = R * SO3d::exp(delta);
    if (delta.norm() < 1e-13) break;
  }
  return R.matrix();
}

/// ATE_R with the rotation fitted to the orientations (see fit_rotation_to_orientations), per pair [deg].
[[nodiscard]] inline std::vector<double> orientation_fitted_rot_errors_deg(const PairedPoses& pairs) {
  std::vector<double> errors;
  if (pairs.size() == 0) return errors;
  const Mat3d R = fit_rotation_to_orientations(pairs);
  errors.reserve(pairs.size());
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    errors.push_back(rotation_angle_deg(pairs.gt[k].so3().matrix().transpose() * R * pairs.est[k].so3().matrix()));
  }
  return errors;
}

FLOWSLAM_END_NAMESPACE
