// SPDX-License-Identifier: BSD-3-Clause
// flowslam/geometry: closed-form Sim(3)/SE(3) alignment of two point sets (Umeyama 1991) and TartanAir's variant.
#pragma once

#include <optional>

#include <Eigen/Core>
#include <Eigen/SVD>

#include "flowslam/core/types.hpp"
#include "flowslam/geometry/sim3.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// Why an alignment could not be computed.
enum class AlignmentFailure {
  too_few_points,  ///< fewer than 3 pairs (2 for a pure translation/scale problem is still undetermined in R)
  degenerate,      ///< rank(Σ) < 2: collinear or coincident points leave the rotation about the line free
};

/// Result of a closed-form alignment: the transform mapping the source points onto the target ones.
struct AlignmentResult {
  std::optional<Sim3d> T_target_source;  ///< p_target ≈ s R p_source + t; nullopt on failure
  std::optional<AlignmentFailure> failure;
  [[nodiscard]] explicit operator bool() const noexcept { return T_target_source.has_value(); }
};

/// Umeyama's least-squares similarity (with_scale) or rigid (without) transform mapping `source` onto `target`
/// (Umeyama, PAMI 1991, eqs. 34–43), with the reflection fix S = diag(1, 1, sign(det U · det V)):
///   Σ = (1/N) Σ (q_i − μ_q)(p_i − μ_p)ᵀ = U D Vᵀ,  R = U S Vᵀ,  s = tr(D S) / σ_p²,  t = μ_q − s R μ_p.
/// This is exactly what evo (`geometry.umeyama_alignment`) and rpg_trajectory_evaluation (`align_umeyama`) compute.
/// Like evo, a covariance of rank < 2 is reported as degenerate rather than returning an arbitrary rotation.
/// Hand-written rather than Eigen::umeyama because that one silently returns a rotation for degenerate data and
/// offers no rank check; the SVD itself is Eigen's JacobiSVD.
template <typename DerivedS, typename DerivedT>
[[nodiscard]] AlignmentResult umeyama_alignment(const Eigen::MatrixBase<DerivedS>& source,
                                                const Eigen::MatrixBase<DerivedT>& target, bool with_scale) {
  static_assert(DerivedS::RowsAtCompileTime == 3 && DerivedT::RowsAtCompileTime == 3,
                "umeyama_alignment takes 3×N point matrices");
  const Eigen::Index n = source.cols();
  FLOWSLAM_ASSERT(target.cols() == n, "umeyama_alignment: source and target must have the same number of points");
  if (n < 3) return {std::nullopt, AlignmentFailure::too_few_points};

  const Vec3d mu_p = source.rowwise().mean();
  const Vec3d mu_q = target.rowwise().mean();
  const Eigen::Matrix3Xd p_c = source.colwise() - mu_p;
  const Eigen::Matrix3Xd q_c = target.colwise() - mu_q;
  const double sigma2_p = p_c.squaredNorm() / static_cast<double>(n);
  const Mat3d cov = q_c * p_c.transpose() / static_cast<double>(n);

  Eigen::JacobiSVD<Mat3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  // evo's rank test: numpy.linalg.matrix_rank with its default tolerance S.max() · 3 · eps.
  const Vec3d d = svd.singularValues();
  const double rank_tol = d(0) * 3.0 * Eigen::NumTraits<double>::epsilon();
  const int rank = (d.array() > rank_tol).count();
  if (rank < 2 || sigma2_p <= 0.0) return {std::nullopt, AlignmentFailure::degenerate};

  Mat3d S = Mat3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0.0) S(2, 2) = -1.0;
  const Mat3d R = svd.matrixU() * S * svd.matrixV().transpose();
  const double s = with_scale ? (d.asDiagonal() * S).trace() / sigma2_p : 1.0;
  const Vec3d t = mu_q - s * R * mu_p;
  return {Sim3d(s, SO3d::from_matrix(R), t), std::nullopt};
}

/// The TartanAir tool's monocular ATE alignment (castacks/tartanair_tools `evaluate_ate_scale.align`, the metric
/// DROID-SLAM reports): the same rotation as Umeyama, but the scale s_T = σ_q² / tr(D S) taken the other way round
/// (the tool scales the estimate *down* onto the ground truth, then measures in estimate units times s_T), so
/// s_T ≥ s_Umeyama and its ATE is ≥ Umeyama's. Returned as the equivalent source→target similarity, so the error
/// ‖q_i − (s R p_i + t)‖ is the tool's error.
template <typename DerivedS, typename DerivedT>
[[nodiscard]] AlignmentResult tartanair_scale_alignment(const Eigen::MatrixBase<DerivedS>& source,
                                                        const Eigen::MatrixBase<DerivedT>& target) {
  auto rigid = umeyama_alignment(source, target, /*with_scale=*/false);
  if (!rigid) return rigid;
  const Eigen::Index n = source.cols();
  const Vec3d mu_p = source.rowwise().mean();
  const Vec3d mu_q = target.rowwise().mean();
  const Mat3d R = rigid.T_target_source->so3().matrix();
  const Eigen::Matrix3Xd q_c = target.colwise() - mu_q;
  const Eigen::Matrix3Xd p_c = source.colwise() - mu_p;
  // Tool: s = Σ‖q_c‖² / Σ p_c·(Rᵀ q_c) — written in its gt→est frame; ‖·‖ is rotation invariant.
  double num = q_c.squaredNorm();
  double den = 0.0;
  for (Eigen::Index i = 0; i < n; ++i) den += p_c.col(i).dot(R.transpose() * q_c.col(i));
  if (!(den > 0.0)) return {std::nullopt, AlignmentFailure::degenerate};
  const double s = num / den;
  return {Sim3d(s, SO3d::from_matrix(R), mu_q - s * R * mu_p), std::nullopt};
}

FLOWSLAM_END_NAMESPACE
