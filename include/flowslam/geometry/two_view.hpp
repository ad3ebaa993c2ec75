// SPDX-License-Identifier: BSD-3-Clause
// flowslam/geometry: two-view geometry for monocular initialization (ORB-SLAM3 TwoViewReconstruction).
//
// Conventions. Points are undistorted pixels (CameraModel::undistort_points) of the ideal pinhole K,
// pts1[i] ↔ pts2[i]. F21 and H21 map view 1 to view 2: x2ᵀ F21 x1 = 0 and x2 ∝ H21 x1. Motions are
// T_cam2_cam1 (X2 = R21 X1 + t21), with unit-norm translation (monocular scale is unknown).
// Estimators, scores and the hypothesis checks follow ORB-SLAM3's TwoViewReconstruction.cc (see
// docs/reference/orbslam3-monocular-spec.md §5.1); the RANSAC loop itself belongs to the initializer.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <optional>
#include <span>
#include <vector>

#include <Eigen/Core>
#include <Eigen/LU>
#include <Eigen/SVD>

#include "flowslam/core/types.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/geometry/triangulation.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// χ² 95 % quantile with 1 degree of freedom: the point-to-epipolar-line test (ORB-SLAM3 CheckFundamental).
inline constexpr double kChi2OneDof95 = 3.841;
/// χ² 95 % quantile with 2 degrees of freedom: the homography transfer test, and the score offset of
/// both models, which makes the H and F scores comparable (ORB-SLAM3 CheckHomography / CheckFundamental).
inline constexpr double kChi2TwoDof95 = 5.991;

namespace detail {

/// ORB-SLAM3's normalization (TwoViewReconstruction::Normalize), a per-axis variant of Hartley's
/// (H&Z §4.4.4): zero mean and unit mean absolute deviation per axis. Returns T with x_n = T x, or
/// nullopt when all points share a coordinate.
inline std::optional<Mat3d> normalize_points(std::span<const Vec2d> pts, std::vector<Vec2d>& out) {
  const double n = static_cast<double>(pts.size());
  Vec2d mean = Vec2d::Zero();
  for (const Vec2d& p : pts) mean += p;
  mean /= n;
  Vec2d dev = Vec2d::Zero();
  for (const Vec2d& p : pts) dev += (p - mean).cwiseAbs();
  dev /= n;
  if (!(dev.x() > 0.0) || !(dev.y() > 0.0) || !dev.allFinite()) return std::nullopt;
  const Vec2d s = dev.cwiseInverse();
  out.resize(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) out[i] = (pts[i] - mean).cwiseProduct(s);
  Mat3d T = Mat3d::Identity();
  T(0, 0) = s.x();
  T(1, 1) = s.y();
  T(0, 2) = -mean.x() * s.x();
  T(1, 2) = -mean.y() * s.y();
  return T;
}

/// Right singular vector of the smallest singular value of A (N × 9, N ≥ 8), reshaped row-major to 3×3.
inline Mat3d null_vector_3x3(const Eigen::Matrix<double, Eigen::Dynamic, 9>& A) {
  const Eigen::JacobiSVD<Eigen::Matrix<double, Eigen::Dynamic, 9>> svd(A, Eigen::ComputeFullV);
  const Eigen::Matrix<double, 9, 1> h = svd.matrixV().col(8);
  Mat3d M;
  M << h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8];
  return M;
}

inline Mat3d normalized_frobenius(const Mat3d& M) { return M / M.norm(); }

}  // namespace detail

/// Fundamental matrix F21 by the normalized 8-point algorithm (H&Z Alg. 11.1; ORB-SLAM3 ComputeF21):
/// normalization, SVD of the N × 9 system, rank 2 enforced by zeroing the smallest singular value,
/// denormalization. Needs N ≥ 8; returns nullopt for fewer points or a degenerate configuration.
/// The result has unit Frobenius norm.
inline std::optional<Mat3d> compute_fundamental(std::span<const Vec2d> pts1, std::span<const Vec2d> pts2) {
  if (pts1.size() != pts2.size() || pts1.size() < 8) return std::nullopt;
  std::vector<Vec2d> n1, n2;
  const auto T1 = detail::normalize_points(pts1, n1);
  const auto T2 = detail::normalize_points(pts2, n2);
  if (!T1 || !T2) return std::nullopt;
  Eigen::Matrix<double, Eigen::Dynamic, 9> A(static_cast<Eigen::Index>(n1.size()), 9);
  for (std::size_t i = 0; i < n1.size(); ++i) {
    const double u1 = n1[i].x(), v1 = n1[i].y(), u2 = n2[i].x(), v2 = n2[i].y();
    A.row(static_cast<Eigen::Index>(i)) << u2 * u1, u2 * v1, u2, v2 * u1, v2 * v1, v2, u1, v1, 1.0;
  }
  const Mat3d F_pre = detail::null_vector_3x3(A);
  Eigen::JacobiSVD<Mat3d> svd(F_pre, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Vec3d sigma = svd.singularValues();
  sigma[2] = 0.0;
  const Mat3d F_n = svd.matrixU() * sigma.asDiagonal() * svd.matrixV().transpose();
  const Mat3d F = T2->transpose() * F_n * *T1;
  if (!F.allFinite() || !(F.norm() > 0.0)) return std::nullopt;
  return detail::normalized_frobenius(F);
}

/// Homography H21 (x2 ∝ H21 x1) by the normalized DLT (H&Z Alg. 4.2; ORB-SLAM3 ComputeH21), from
/// N ≥ 4 correspondences (4 is the minimal set; ORB-SLAM3's RANSAC feeds 8). Unit Frobenius norm;
/// nullopt for fewer points or a degenerate configuration.
inline std::optional<Mat3d> compute_homography(std::span<const Vec2d> pts1, std::span<const Vec2d> pts2) {
  if (pts1.size() != pts2.size() || pts1.size() < 4) return std::nullopt;
  std::vector<Vec2d> n1, n2;
  const auto T1 = detail::normalize_points(pts1, n1);
  const auto T2 = detail::normalize_points(pts2, n2);
  if (!T1 || !T2) return std::nullopt;
  // At least 9 rows so that the SVD's V is always the full 9 × 9 basis (a zero row changes nothing).
  const Eigen::Index rows = std::max<Eigen::Index>(static_cast<Eigen::Index>(2 * n1.size()), 9);
  Eigen::Matrix<double, Eigen::Dynamic, 9> A = Eigen::Matrix<double, Eigen::Dynamic, 9>::Zero(rows, 9);
  for (std::size_t i = 0; i < n1.size(); ++i) {
    const double u1 = n1[i].x(), v1 = n1[i].y(), u2 = n2[i].x(), v2 = n2[i].y();
    const auto r = static_cast<Eigen::Index>(2 * i);
    A.row(r) << 0.0, 0.0, 0.0, -u1, -v1, -1.0, v2 * u1, v2 * v1, v2;
    A.row(r + 1) << u1, v1, 1.0, 0.0, 0.0, 0.0, -u2 * u1, -u2 * v1, -u2;
  }
  const Mat3d H_n = detail::null_vector_3x3(A);
  const Mat3d H = T2->inverse() * H_n * *T1;
  if (!H.allFinite() || !(std::abs(H.determinant()) > 0.0)) return std::nullopt;
  return detail::normalized_frobenius(H);
}

/// The four motions (R, t) of an essential matrix E21 = [t]× R (H&Z §9.6.2; ORB-SLAM3 DecomposeE),
/// as T_cam2_cam1 with unit t, in ORB-SLAM3's order: (R1, t), (R2, t), (R1, −t), (R2, −t) with
/// R1 = U W Vᵀ, R2 = U Wᵀ Vᵀ (sign-fixed to det = +1) and t = U's third column.
inline std::array<SE3d, 4> decompose_essential(const Mat3d& E) {
  const Eigen::JacobiSVD<Mat3d> svd(E, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Mat3d& U = svd.matrixU();
  const Mat3d& V = svd.matrixV();
  const Vec3d t = U.col(2).normalized();
  Mat3d W;
  W << 0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0;
  Mat3d R1 = U * W * V.transpose();
  if (R1.determinant() < 0.0) R1 = -R1;
  Mat3d R2 = U * W.transpose() * V.transpose();
  if (R2.determinant() < 0.0) R2 = -R2;
  return {SE3d(R1, t), SE3d(R2, t), SE3d(R1, Vec3d(-t)), SE3d(R2, Vec3d(-t))};
}

/// One motion hypothesis of a homography: T_cam2_cam1 (unit t) and the plane normal n in camera 1,
/// signed so that K⁻¹ H21 K ∝ R + t nᵀ / d with d > 0.
struct HomographyMotion {
  SE3d T_cam2_cam1;
  Vec3d n_cam1;
};

/// The eight motion hypotheses of H21 by Faugeras & Lustman's SVD method (1988), as ORB-SLAM3's
/// ReconstructH enumerates them: with K⁻¹ H K = U diag(d1, d2, d3) Vᵀ, four for d' = d2, then four for
/// d' = −d2 (the sign ambiguity of H; cameras on opposite sides of the plane), each over the signs of
/// (x1, x3). Returns nullopt when the singular values are (nearly) equal, d1/d2 < 1.00001 or
/// d2/d3 < 1.00001, as ORB-SLAM3 does (e.g. pure rotation). cv::decomposeHomographyMat returns the
/// first four (Malis & Vargas 2007); the cheirality check (select_pose_by_cheirality) picks among all.
inline std::optional<std::array<HomographyMotion, 8>> decompose_homography(const Mat3d& H21, const Mat3d& K) {
  const Mat3d A = K.inverse() * H21 * K;
  const Eigen::JacobiSVD<Mat3d> svd(A, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Mat3d& U = svd.matrixU();
  const Mat3d& V = svd.matrixV();
  const double s = U.determinant() * V.determinant();
  const Vec3d d = svd.singularValues();
  const double d1 = d[0], d2 = d[1], d3 = d[2];
  if (!(d1 / d2 >= 1.00001) || !(d2 / d3 >= 1.00001)) return std::nullopt;

  const double a1 = std::sqrt((d1 * d1 - d2 * d2) / (d1 * d1 - d3 * d3));
  const double a3 = std::sqrt((d2 * d2 - d3 * d3) / (d1 * d1 - d3 * d3));
  constexpr std::array<double, 4> kE1{1.0, 1.0, -1.0, -1.0}, kE3{1.0, -1.0, 1.0, -1.0};
  std::array<HomographyMotion, 8> out;
  for (int branch = 0; branch < 2; ++branch) {
    const double dp = branch == 0 ? d2 : -d2;  // d'
    for (int i = 0; i < 4; ++i) {
      const double x1 = kE1[i] * a1, x3 = kE3[i] * a3;
      Mat3d Rp = Mat3d::Zero();
      Vec3d tp;
      if (branch == 0) {
        // D = d2 R' + t' n'ᵀ, R' a rotation about y by θ.
        const double st = (d1 - d3) * x1 * x3 / d2, ct = (d2 * d2 + d1 * d3) / ((d1 + d3) * d2);
        Rp << ct, 0.0, -st, 0.0, 1.0, 0.0, st, 0.0, ct;
        tp << (d1 - d3) * x1, 0.0, -(d1 - d3) * x3;
      } else {
        // D = −d2 R' + t' n'ᵀ, R' a reflection-composed rotation (det +1).
        const double sp = (d1 + d3) * x1 * x3 / d2, cp = (d1 * d3 - d2 * d2) / ((d1 - d3) * d2);
        Rp << cp, 0.0, sp, 0.0, -1.0, 0.0, sp, 0.0, -cp;
        tp << (d1 + d3) * x1, 0.0, (d1 + d3) * x3;
      }
      // A = U D Vᵀ = s d' R + t nᵀ with R = s U R' Vᵀ, t = U t', n = V n'.
      const Mat3d R = s * U * Rp * V.transpose();
      const Vec3d t = U * tp;
      const Vec3d n = (s * dp > 0.0 ? 1.0 : -1.0) * (V * Vec3d(x1, 0.0, x3));
      out[static_cast<std::size_t>(4 * branch + i)] = {SE3d(R, Vec3d(t.normalized())), n.normalized()};
    }
  }
  return out;
}

/// Inlier mask and score of a model hypothesis (ORB-SLAM3 CheckHomography / CheckFundamental).
struct ModelScore {
  double score = 0.0;
  std::vector<bool> inliers;
  int num_inliers = 0;
};

/// Symmetric transfer score of H21 (ORB-SLAM3 CheckHomography): for each match, the squared transfer
/// errors d²(x1, H12 x2) and d²(x2, H21 x1) over σ² are tested against χ²₂ = 5.991; a match is an inlier
/// when both pass, and each passing direction adds 5.991 − χ² to the score.
inline ModelScore score_homography(const Mat3d& H21, std::span<const Vec2d> pts1, std::span<const Vec2d> pts2,
                                   double sigma = 1.0) {
  const Mat3d H12 = H21.inverse();
  const double inv_sigma2 = 1.0 / (sigma * sigma);
  ModelScore out;
  out.inliers.assign(pts1.size(), false);
  for (std::size_t i = 0; i < pts1.size(); ++i) {
    bool in = true;
    const Vec3d x2in1 = H12 * Vec3d(pts2[i].x(), pts2[i].y(), 1.0);
    const double chi2_1 = (pts1[i] - x2in1.head<2>() / x2in1.z()).squaredNorm() * inv_sigma2;
    if (!(chi2_1 <= kChi2TwoDof95)) in = false;
    else out.score += kChi2TwoDof95 - chi2_1;
    const Vec3d x1in2 = H21 * Vec3d(pts1[i].x(), pts1[i].y(), 1.0);
    const double chi2_2 = (pts2[i] - x1in2.head<2>() / x1in2.z()).squaredNorm() * inv_sigma2;
    if (!(chi2_2 <= kChi2TwoDof95)) in = false;
    else out.score += kChi2TwoDof95 - chi2_2;
    out.inliers[i] = in;
    out.num_inliers += in ? 1 : 0;
  }
  return out;
}

/// Symmetric epipolar score of F21 (ORB-SLAM3 CheckFundamental): the squared distances of x2 to the line
/// F21 x1 and of x1 to F21ᵀ x2, over σ², are tested against χ²₁ = 3.841; each passing side adds
/// 5.991 − χ² (the 2-DoF offset, so that F and H scores compare), and a match is an inlier when both pass.
inline ModelScore score_fundamental(const Mat3d& F21, std::span<const Vec2d> pts1, std::span<const Vec2d> pts2,
                                    double sigma = 1.0) {
  const double inv_sigma2 = 1.0 / (sigma * sigma);
  ModelScore out;
  out.inliers.assign(pts1.size(), false);
  for (std::size_t i = 0; i < pts1.size(); ++i) {
    bool in = true;
    const Vec3d x1(pts1[i].x(), pts1[i].y(), 1.0), x2(pts2[i].x(), pts2[i].y(), 1.0);
    const Vec3d l2 = F21 * x1;  // epipolar line of x1 in image 2
    const double chi2_1 = std::pow(l2.dot(x2), 2) / l2.head<2>().squaredNorm() * inv_sigma2;
    if (!(chi2_1 <= kChi2OneDof95)) in = false;
    else out.score += kChi2TwoDof95 - chi2_1;
    const Vec3d l1 = F21.transpose() * x2;  // epipolar line of x2 in image 1
    const double chi2_2 = std::pow(l1.dot(x1), 2) / l1.head<2>().squaredNorm() * inv_sigma2;
    if (!(chi2_2 <= kChi2OneDof95)) in = false;
    else out.score += kChi2TwoDof95 - chi2_2;
    out.inliers[i] = in;
    out.num_inliers += in ? 1 : 0;
  }
  return out;
}

/// Outcome of ORB-SLAM3's CheckRT for one motion hypothesis.
struct CheiralityCheck {
  int num_good = 0;            ///< inliers that pass (finite, in front unless low parallax, reprojection)
  double parallax_deg = 0.0;   ///< parallax of the hypothesis: the cosines sorted ascending, element min(50, n−1)
  std::vector<Vec3d> points_cam1;  ///< triangulated points in camera 1 (valid where `good`)
  std::vector<bool> triangulated;  ///< passed and has cos parallax < kMaxCosParallaxInitialization
};

/// ORB-SLAM3 TwoViewReconstruction::CheckRT: triangulates every inlier (linear DLT), rejects non-finite
/// points, requires positive depth in both cameras unless cos parallax ≥ 0.99998, and requires the squared
/// reprojection error in each image (pinhole K) to be ≤ th2 (ORB-SLAM3 passes 4σ²).
inline CheiralityCheck check_cheirality(const SE3d& T_cam2_cam1, const Mat3d& K, std::span<const Vec2d> pts1,
                                        std::span<const Vec2d> pts2, const std::vector<bool>& inliers, double th2) {
  const Mat3d Kinv = K.inverse();
  const Mat<double, 3, 4> P1 = Mat<double, 3, 4>::Identity();
  const Mat<double, 3, 4> P2 = T_cam2_cam1.matrix3x4();
  const Vec3d O2 = T_cam2_cam1.inverse().translation();
  const auto reproj2 = [&](const Vec3d& p_cam, const Vec2d& px) {
    const Vec3d q = K * p_cam;
    return (q.head<2>() / q.z() - px).squaredNorm();
  };
  CheiralityCheck out;
  out.points_cam1.assign(pts1.size(), Vec3d::Zero());
  out.triangulated.assign(pts1.size(), false);
  std::vector<double> cos_parallax;
  for (std::size_t i = 0; i < pts1.size(); ++i) {
    if (i < inliers.size() && !inliers[i]) continue;
    const Vec3d r1 = Kinv * Vec3d(pts1[i].x(), pts1[i].y(), 1.0);
    const Vec3d r2 = Kinv * Vec3d(pts2[i].x(), pts2[i].y(), 1.0);
    const Vec4d X = detail::triangulate_dlt_homogeneous(P1, P2, r1, r2);
    const Vec3d p1 = X.head<3>() / X[3];
    if (!p1.allFinite()) continue;
    const Vec3d n1 = p1, n2 = p1 - O2;
    const double c = n1.dot(n2) / (n1.norm() * n2.norm());
    const bool low_parallax = !(c < kMaxCosParallaxInitialization);
    const Vec3d p2 = T_cam2_cam1 * p1;
    if ((p1.z() <= 0.0 || p2.z() <= 0.0) && !low_parallax) continue;
    if (!(reproj2(p1, pts1[i]) <= th2) || !(reproj2(p2, pts2[i]) <= th2)) continue;
    cos_parallax.push_back(c);
    out.points_cam1[i] = p1;
    ++out.num_good;
    out.triangulated[i] = !low_parallax;
  }
  if (!cos_parallax.empty()) {
    std::sort(cos_parallax.begin(), cos_parallax.end());
    const std::size_t idx = std::min<std::size_t>(50, cos_parallax.size() - 1);
    out.parallax_deg = std::acos(std::clamp(cos_parallax[idx], -1.0, 1.0)) * 180.0 / std::numbers::pi;
  }
  return out;
}

/// Which of ORB-SLAM3's acceptance rules select_pose_by_cheirality applies.
enum class TwoViewModel {
  fundamental,  ///< ReconstructF: best ≥ max(0.9 N, min_triangulated), at most one hypothesis > 0.7 best, parallax > min
  homography,   ///< ReconstructH: second best < 0.75 best, parallax ≥ min, best > min_triangulated, best > 0.9 N
};

/// ORB-SLAM3's thresholds for accepting a two-view reconstruction (TwoViewReconstruction.cc, §5.1).
struct TwoViewConfig {
  double sigma = 1.0;              ///< keypoint noise (px); CheckRT uses th2 = 4σ²
  double min_parallax_deg = 1.0;   ///< minParallax
  int min_triangulated = 50;       ///< minTriangulated
  double min_good_fraction = 0.9;  ///< of the N model inliers
  double fundamental_similar_ratio = 0.7;    ///< ReconstructF: hypotheses with nGood > 0.7 maxGood are "similar"
  double homography_second_best_ratio = 0.75;  ///< ReconstructH: second best must be < 0.75 best
};

/// An accepted two-view reconstruction: the motion, the points in camera 1 and which are triangulated.
struct TwoViewReconstruction {
  SE3d T_cam2_cam1;                ///< unit-norm translation
  std::vector<Vec3d> points_cam1;  ///< valid where `triangulated`
  std::vector<bool> triangulated;
  int num_good = 0;
  double parallax_deg = 0.0;
  int hypothesis = -1;  ///< index into the candidates
};

/// Runs check_cheirality on every candidate motion and applies ORB-SLAM3's acceptance rule for `model`
/// (ReconstructF for the 4 essential-matrix motions, ReconstructH for the 8 homography motions).
/// N is the number of true entries of `inliers` (all matches when `inliers` is empty). Returns nullopt
/// when the best hypothesis is ambiguous, has too few good points, or too little parallax.
inline std::optional<TwoViewReconstruction> select_pose_by_cheirality(std::span<const SE3d> candidates,
                                                                      TwoViewModel model, const Mat3d& K,
                                                                      std::span<const Vec2d> pts1,
                                                                      std::span<const Vec2d> pts2,
                                                                      const std::vector<bool>& inliers,
                                                                      const TwoViewConfig& config = {}) {
  if (candidates.empty() || pts1.size() != pts2.size()) return std::nullopt;
  const int n_inliers = inliers.empty() ? static_cast<int>(pts1.size())
                                        : static_cast<int>(std::count(inliers.begin(), inliers.end(), true));
  const double th2 = 4.0 * config.sigma * config.sigma;
  std::vector<CheiralityCheck> checks;
  checks.reserve(candidates.size());
  for (const SE3d& T : candidates) checks.push_back(check_cheirality(T, K, pts1, pts2, inliers, th2));

  int best = 0;
  int second_good = 0;
  for (int i = 1; i < static_cast<int>(checks.size()); ++i) {
    if (checks[i].num_good > checks[best].num_good) {
      second_good = checks[best].num_good;
      best = i;
    } else if (checks[i].num_good > second_good) {
      second_good = checks[i].num_good;
    }
  }
  const CheiralityCheck& b = checks[static_cast<std::size_t>(best)];
  bool accept = false;
  if (model == TwoViewModel::fundamental) {
    const int min_good = std::max(static_cast<int>(config.min_good_fraction * n_inliers), config.min_triangulated);
    const auto similar = std::count_if(checks.begin(), checks.end(), [&](const CheiralityCheck& c) {
      return c.num_good > config.fundamental_similar_ratio * b.num_good;
    });
    accept = b.num_good >= min_good && similar <= 1 && b.parallax_deg > config.min_parallax_deg;
  } else {
    accept = second_good < config.homography_second_best_ratio * b.num_good &&
             b.parallax_deg >= config.min_parallax_deg && b.num_good > config.min_triangulated &&
             b.num_good > config.min_good_fraction * n_inliers;
  }
  if (!accept) return std::nullopt;
  return TwoViewReconstruction{candidates[static_cast<std::size_t>(best)], b.points_cam1, b.triangulated,
                               b.num_good, b.parallax_deg, best};
}

/// ORB-SLAM3 ReconstructF: E21 = Kᵀ F21 K, its four motions, select_pose_by_cheirality (fundamental rule).
inline std::optional<TwoViewReconstruction> reconstruct_from_fundamental(const Mat3d& F21, const Mat3d& K,
                                                                         std::span<const Vec2d> pts1,
                                                                         std::span<const Vec2d> pts2,
                                                                         const std::vector<bool>& inliers,
                                                                         const TwoViewConfig& config = {}) {
  const auto motions = decompose_essential(K.transpose() * F21 * K);
  return select_pose_by_cheirality(motions, TwoViewModel::fundamental, K, pts1, pts2, inliers, config);
}

/// ORB-SLAM3 ReconstructH: the eight Faugeras motions, select_pose_by_cheirality (homography rule).
inline std::optional<TwoViewReconstruction> reconstruct_from_homography(const Mat3d& H21, const Mat3d& K,
                                                                        std::span<const Vec2d> pts1,
                                                                        std::span<const Vec2d> pts2,
                                                                        const std::vector<bool>& inliers,
                                                                        const TwoViewConfig& config = {}) {
  const auto motions = decompose_homography(H21, K);
  if (!motions) return std::nullopt;
  std::array<SE3d, 8> poses;
  for (std::size_t i = 0; i < 8; ++i) poses[i] = (*motions)[i].T_cam2_cam1;
  return select_pose_by_cheirality(poses, TwoViewModel::homography, K, pts1, pts2, inliers, config);
}

FLOWSLAM_END_NAMESPACE
