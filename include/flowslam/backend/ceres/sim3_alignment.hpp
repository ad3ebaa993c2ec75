// SPDX-License-Identifier: BSD-3-Clause
// flowslam/backend/ceres: ORB-SLAM3's OptimizeSim3 — the Sim3 between two keyframes from both projection directions.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <deque>
#include <vector>

#include <Eigen/Core>
#include <ceres/loss_function.h>
#include <ceres/problem.h>
#include <ceres/sized_cost_function.h>
#include <ceres/solver.h>

#include "flowslam/backend/ceres/ceres_backend.hpp"
#include "flowslam/backend/ceres/reprojection_cost.hpp"
#include "flowslam/backend/ceres/sim3_manifold.hpp"
#include "flowslam/core/types.hpp"
#include "flowslam/geometry/sim3.hpp"
#include "flowslam/geometry/sim3_solver.hpp"
#include "flowslam/geometry/so3.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// ORB-SLAM3 Optimizer::OptimizeSim3 schedule (spec §8.1 step 5, §9): 5 LM iterations with Huber δ = √chi2 on
/// both directions of every match; matches with χ² > chi2 in either direction are removed; fewer than 10 left → 0
/// inliers; then 10 more iterations if any match was removed, 5 otherwise, without Huber (v1.0 drops the kernel
/// of the kept edges: "Check if remove the robust adjustment improve the result"; ORB-SLAM2 keeps it); inliers =
/// χ² ≤ chi2 in both directions. LoopClosing calls it with chi2 = 10.
struct Sim3AlignmentConfig {
  double chi2 = 10.0;
  int first_iterations = 5;
  bool fix_scale = false;
  int iterations_after_outliers = 10;     ///< second pass when the first removed a match (ORB-SLAM3 nBad > 0)
  int iterations_without_outliers = 5;    ///< second pass when it removed none
  bool robust_second_pass = false;        ///< keep Huber in the second pass (ORB-SLAM2); ORB-SLAM3 v1.0 drops it
  int min_correspondences = 10;           ///< fewer kept matches after the first pass: fail with 0 inliers
};

/// What optimize_sim3 reports.
struct Sim3AlignmentResult {
  int n_inliers = 0;          ///< χ² ≤ chi2 in both directions after the second pass (0 on failure)
  std::vector<bool> inliers;  ///< one per match
};

/// Which way a Sim3ProjectionCost projects.
enum class Sim3ProjectionDirection {
  forward,  ///< π1(S12·p2_cam2) − pixel1 (ORB-SLAM3 EdgeSim3ProjectXYZ)
  inverse,  ///< π2(S12⁻¹·p1_cam1) − pixel2 (ORB-SLAM3 EdgeInverseSim3ProjectXYZ)
};

namespace detail {

/// Whitened residual of one direction and, if J_r_params is non-null, its row-major 2×8 Jacobian with respect to the
/// raw block [qx qy qz qw tx ty tz s].
///
/// Right perturbation S12·Exp(δ), δ = [ρ; φ; σ] (Solà 2018 eqs. 181 and 62, Sim3::act):
///   forward: d(S12·Exp(δ)·p)/dδ = [sR, −sR[p]×, sRp];
///   inverse: (S12·Exp(δ))⁻¹·p = Exp(−δ)·q with q = S12⁻¹·p, so d/dδ = [−I, [q]×, −q].
/// Then J_r_params = √ω J_pix_pcam · J_pcam_δ · d Log(S⁻¹·from_params(x))/dx (exact for a non-unit quaternion).
/// A non-finite projection returns kInvalidPixelError with a zero Jacobian, as the SE3 costs.
template <ReprojectionCamera Camera>
inline void evaluate_sim3_projection(const Camera& camera, Sim3ProjectionDirection direction, const double* params,
                                     const Vec3d& point, const Vec2d& pixel, double sqrt_information,
                                     double* residuals, double* J_r_params, double* depth = nullptr) {
  const Sim3d S12 = Sim3d::from_params(params);
  const bool forward = direction == Sim3ProjectionDirection::forward;
  const Vec3d p_cam = forward ? Vec3d(S12 * point) : Vec3d(S12.inverse() * point);
  if (depth != nullptr) *depth = p_cam.z();
  Eigen::Map<Vec2d> r(residuals);
  if (J_r_params == nullptr) {
    r = sqrt_information * (project_pixel(camera, p_cam) - pixel);
    if (!r.allFinite()) r.setConstant(sqrt_information * kInvalidPixelError);
    return;
  }
  Mat<double, 2, 3> J_pix_pcam;
  r = sqrt_information * (camera.project(p_cam, J_pix_pcam) - pixel);
  Eigen::Map<Eigen::Matrix<double, 2, 8, Eigen::RowMajor>> J(J_r_params);
  if (!r.allFinite() || !J_pix_pcam.allFinite()) {
    r.setConstant(sqrt_information * kInvalidPixelError);
    J.setZero();
    return;
  }
  Mat<double, 3, 7> J_pcam_tangent;
  if (forward) {
    const Mat3d sR = S12.scale() * S12.rotation_matrix();
    J_pcam_tangent.leftCols<3>() = sR;
    J_pcam_tangent.middleCols<3>(3) = -sR * SO3d::hat(point);
    J_pcam_tangent.col(6) = sR * point;
  } else {
    J_pcam_tangent.leftCols<3>() = -Mat3d::Identity();
    J_pcam_tangent.middleCols<3>(3) = SO3d::hat(p_cam);
    J_pcam_tangent.col(6) = -p_cam;
  }
  const Mat<double, 2, 7> J_r_tangent = sqrt_information * (J_pix_pcam * J_pcam_tangent);
  J = J_r_tangent * sim3_J_tangent_raw_params(params);
}

}  // namespace detail

/// One direction of one Sim3 match with the point fixed: parameter block [qx qy qz qw tx ty tz s] (Sim3Manifold),
/// residual √ω (π(S12·p2) − pixel1) or √ω (π(S12⁻¹·p1) − pixel2), ω = 1/σ²(octave). Analytic Jacobian.
///
/// Holds a pointer to the camera, which must outlive the cost (binding a temporary is refused).
template <ReprojectionCamera Camera> class Sim3ProjectionCost final : public ceres::SizedCostFunction<2, 8> {
 public:
  /// @param point p2_cam2 (forward) or p1_cam1 (inverse); @param information ω = 1/σ².
  Sim3ProjectionCost(const Camera& camera, Sim3ProjectionDirection direction, const Vec3d& point, const Vec2d& pixel,
                     double information)
      : camera_(&camera),
        direction_(direction),
        point_(point),
        pixel_(pixel),
        sqrt_information_(std::sqrt(std::max(information, 0.0))) {}
  Sim3ProjectionCost(const Camera&& camera, Sim3ProjectionDirection direction, const Vec3d& point,
                     const Vec2d& pixel, double information) = delete;

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    detail::evaluate_sim3_projection(*camera_, direction_, parameters[0], point_, pixel_, sqrt_information_,
                                     residuals, jacobians == nullptr ? nullptr : jacobians[0]);
    return true;
  }

  /// ω‖π(·) − pixel‖² at a block; `depth` (optional) gets the transformed point's z.
  [[nodiscard]] double chi2(const double* params, double* depth = nullptr) const {
    Vec2d r;
    detail::evaluate_sim3_projection(*camera_, direction_, params, point_, pixel_, sqrt_information_, r.data(),
                                     nullptr, depth);
    return r.squaredNorm();
  }

 private:
  const Camera* camera_;
  Sim3ProjectionDirection direction_;
  Vec3d point_;
  Vec2d pixel_;
  double sqrt_information_;
};

/// ORB-SLAM3 Optimizer::OptimizeSim3 (see Sim3AlignmentConfig for the schedule): only S12 is free (Sim3Manifold,
/// 6-DoF with fix_scale), the points are fixed, two whitened residuals per match with ω = 1/σ² of each keypoint.
///
/// Matches whose p2_cam2 has z < 0 are left out, as ORB-SLAM3 (`P3D2c(2) < 0`), and never count as inliers. A match
/// is an outlier when either χ² exceeds chi2 or (unlike ORB-SLAM3, which does not look) a transformed point is
/// behind its camera. Dense normal equations, one thread: deterministic.
///
/// @param S12 in: the initial guess (e.g. Sim3Solver's); out: the optimized Sim3 — left untouched when fewer than
/// min_correspondences matches survive the first pass (ORB-SLAM3 returns 0 before recovering the vertex).
template <ReprojectionCamera Camera1, ReprojectionCamera Camera2>
Sim3AlignmentResult optimize_sim3(const std::vector<Sim3Correspondence>& matches, Sim3d& S12, const Camera1& camera1,
                                  const Camera2& camera2, const Sim3AlignmentConfig& config) {
  const std::size_t n = matches.size();
  Sim3AlignmentResult result;
  result.inliers.assign(n, false);

  std::deque<Sim3ProjectionCost<Camera1>> costs12;
  std::deque<Sim3ProjectionCost<Camera2>> costs21;
  std::vector<std::size_t> index;  // match index of each cost pair
  for (std::size_t i = 0; i < n; ++i) {
    const Sim3Correspondence& m = matches[i];
    if (m.p2_cam2.z() < 0.0) continue;
    costs12.emplace_back(camera1, Sim3ProjectionDirection::forward, m.p2_cam2, m.pixel1, 1.0 / m.sigma2_1);
    costs21.emplace_back(camera2, Sim3ProjectionDirection::inverse, m.p1_cam1, m.pixel2, 1.0 / m.sigma2_2);
    index.push_back(i);
  }
  const std::size_t num_edges = index.size();

  double params[Sim3d::kNumParams];
  S12.to_params(params);
  Sim3Manifold manifold(config.fix_scale);
  ceres::HuberLoss huber(std::sqrt(config.chi2));
  const ceres::Problem::Options problem_options = detail::borrowed_problem_options();

  const auto is_outlier = [&](std::size_t k) {
    double z1 = 0.0, z2 = 0.0;
    const double chi2_12 = costs12[k].chi2(params, &z1);
    const double chi2_21 = costs21[k].chi2(params, &z2);
    return !(chi2_12 <= config.chi2) || !(chi2_21 <= config.chi2) || !(z1 > 0.0) || !(z2 > 0.0);
  };
  const auto solve = [&](const std::vector<bool>& active, ceres::LossFunction* loss, int iterations) {
    if (iterations <= 0) return;
    ceres::Problem problem(problem_options);
    problem.AddParameterBlock(params, Sim3d::kNumParams, &manifold);
    for (std::size_t k = 0; k < num_edges; ++k) {
      if (!active[k]) continue;
      problem.AddResidualBlock(&costs12[k], loss, params);
      problem.AddResidualBlock(&costs21[k], loss, params);
    }
    if (problem.NumResidualBlocks() == 0) return;
    ceres::Solver::Summary summary;
    ceres::Solve(detail::lm_options(iterations, ceres::DENSE_NORMAL_CHOLESKY), &problem, &summary);
  };

  // First pass: every match, Huber.
  std::vector<bool> active(num_edges, true);
  solve(active, &huber, config.first_iterations);
  int bad = 0;
  for (std::size_t k = 0; k < num_edges; ++k) {
    if (is_outlier(k)) {
      active[k] = false;
      ++bad;
    }
  }
  if (static_cast<int>(num_edges) - bad < config.min_correspondences) return result;

  // Second pass: the kept matches, without Huber (ORB-SLAM3 v1.0).
  const int more = bad > 0 ? config.iterations_after_outliers : config.iterations_without_outliers;
  solve(active, config.robust_second_pass ? &huber : nullptr, more);
  for (std::size_t k = 0; k < num_edges; ++k) {
    if (active[k] && !is_outlier(k)) {
      result.inliers[index[k]] = true;
      ++result.n_inliers;
    }
  }
  S12 = Sim3d::from_params(params);
  return result;
}

FLOWSLAM_END_NAMESPACE
