// SPDX-License-Identifier: BSD-3-Clause
// flowslam/backend/ceres: analytic whitened reprojection costs (pose + point, pose only) for any camera model.
#pragma once

#include <cmath>
#include <concepts>

#include <Eigen/Core>
#include <ceres/sized_cost_function.h>

#include "flowslam/core/types.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/geometry/so3.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// What a camera type must offer the reprojection costs: the pixel and its analytic 2×3 Jacobian
/// (flowslam::AnyCamera and every CameraModel do).
template <typename C>
concept ReprojectionCamera = requires(const C& camera, const Vec3d& p_cam, Mat<double, 2, 3>& J_pix_pcam) {
  { camera.project(p_cam, J_pix_pcam) } -> std::convertible_to<Vec2d>;
};

/// Pixel error (per axis, before whitening) that stands in for a projection the camera cannot evaluate
/// (non-finite pixel or Jacobian, e.g. a pinhole point exactly in the z = 0 plane): a large finite residual
/// with a zero Jacobian, so the block is constant there and the χ² gate marks it as an outlier.
inline constexpr double kInvalidPixelError = 1e4;

namespace detail {

/// The pixel only: the camera's scalar-generic project<double> when it has one (no Jacobian work), else the
/// Jacobian overload.
template <ReprojectionCamera Camera> inline Vec2d project_pixel(const Camera& camera, const Vec3d& p_cam) {
  if constexpr (requires { camera.template project<double>(p_cam); }) {
    return camera.template project<double>(p_cam);
  } else {
    Mat<double, 2, 3> J_pix_pcam;
    return camera.project(p_cam, J_pix_pcam);
  }
}

/// R(q/|q|) for a raw (not necessarily unit) quaternion [qx qy qz qw], with s = 2/|q|² folded into the usual
/// unit-quaternion formula: no square root, unlike normalising first (this runs once per residual evaluation).
inline Mat3d rotation_from_raw_quaternion(const double* q, double s) {
  const double x = q[0], y = q[1], z = q[2], w = q[3];
  Mat3d R;
  R << 1.0 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y),  //
      s * (x * y + w * z), 1.0 - s * (x * x + z * z), s * (y * z - w * x),   //
      s * (x * z - w * y), s * (y * z + w * x), 1.0 - s * (x * x + y * y);
  return R;
}

/// Whitened reprojection residual r = √Ω ⊙ (π(R(q̂)·p_world + t) − pixel) for the pose block [qx qy qz qw tx ty
/// tz] (q̂ = q/|q|, as SE3::from_params) and, when the pointers are non-null, the row-major Jacobians J_r_pose
/// (2×7, w.r.t. the raw block) and J_r_point (2×3, w.r.t. p_world).
///
/// J_r_pose = J_r_τ · d Log(T⁻¹·from_params(x))/dx, with J_r_τ = √Ω J_pix_pcam [R, −R[p]×] (Solà 2018 eq. 181):
/// the translation columns reduce to √Ω J_pix_pcam and the quaternion columns to −√Ω J_pix_pcam R[p]× ·
/// SO3::J_tangent_params()/|q| = −√Ω J_pix_pcam R[p]× · (2/|q|²)[q_w I − [q_v]×, −q_v] (exact also for a
/// non-unit block). Points behind the camera are evaluated anyway (the solver's χ² logic rejects them); a
/// non-finite result is replaced by kInvalidPixelError with zero Jacobians, so no NaN ever reaches Ceres.
template <ReprojectionCamera Camera>
inline void evaluate_reprojection(const Camera& camera, const double* pose_params, const Vec3d& p_world,
                                  const Vec2d& pixel, const Vec2d& sqrt_information, double* residuals,
                                  double* J_r_pose, double* J_r_point) {
  const double* q = pose_params;
  const double s = 2.0 / (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  const Mat3d R = rotation_from_raw_quaternion(q, s);
  const Vec3d p_cam = R * p_world + Eigen::Map<const Vec3d>(pose_params + 4);
  Eigen::Map<Vec2d> r(residuals);
  if (J_r_pose == nullptr && J_r_point == nullptr) {
    r = sqrt_information.cwiseProduct(project_pixel(camera, p_cam) - pixel);
    if (!r.allFinite()) r = sqrt_information * kInvalidPixelError;
    return;
  }
  Mat<double, 2, 3> J_pix_pcam;
  r = sqrt_information.cwiseProduct(camera.project(p_cam, J_pix_pcam) - pixel);
  const Mat<double, 2, 3> J_r_pcam = sqrt_information.asDiagonal() * J_pix_pcam;
  const bool valid = r.allFinite() && J_r_pcam.allFinite();
  if (!valid) r = sqrt_information * kInvalidPixelError;
  if (J_r_pose != nullptr) {
    Eigen::Map<Eigen::Matrix<double, 2, 7, Eigen::RowMajor>> J(J_r_pose);
    if (valid) {
      const Mat<double, 2, 3> J_r_R = J_r_pcam * R;
      const Mat<double, 2, 3> J_r_phi = -J_r_R * SO3d::hat(p_world);
      Mat<double, 3, 4> J_phi_q;
      J_phi_q << q[3], q[2], -q[1], -q[0],  //
          -q[2], q[3], q[0], -q[1],          //
          q[1], -q[0], q[3], -q[2];
      J.leftCols<4>() = s * (J_r_phi * J_phi_q);
      J.rightCols<3>() = J_r_pcam;
      if (J_r_point != nullptr) {
        Eigen::Map<Eigen::Matrix<double, 2, 3, Eigen::RowMajor>> J_point(J_r_point);
        J_point = J_r_R;
      }
      return;
    }
    J.setZero();
  }
  if (J_r_point != nullptr) {
    Eigen::Map<Eigen::Matrix<double, 2, 3, Eigen::RowMajor>> J(J_r_point);
    if (valid) {
      J = J_r_pcam * R;
    } else {
      J.setZero();
    }
  }
}

/// √Ω of a diagonal information (negative entries are treated as 0).
inline Vec2d sqrt_information(const Vec2d& information) { return information.cwiseMax(0.0).cwiseSqrt(); }

/// Σ gate_factor_a · r_a² of a whitened residual r: rᵀr (g2o's chi2) when gate_factor is 1.
inline double gated_chi2(const Vec2d& r, const Vec2d& gate_factor) {
  return r.cwiseAbs2().dot(gate_factor);
}

}  // namespace detail

/// Reprojection of a free point by a free pose: parameter blocks [qx qy qz qw tx ty tz] (SE3Manifold) and
/// p_world (3), residual √Ω ⊙ (π(T_cam_world·p_world) − pixel) (ORB-SLAM3 EdgeSE3ProjectXYZ, spec §9).
///
/// Holds a pointer to the camera, which must outlive the cost (binding a temporary is refused).
template <ReprojectionCamera Camera> class ReprojectionCost final : public ceres::SizedCostFunction<2, 7, 3> {
 public:
  /// @param information diagonal Ω of the pixel error (ORB-SLAM3: 1/σ²(octave) on both axes).
  /// @param gate_factor per-axis factor of Ω in chi2() only (ReprojectionObservation::gate_factor); 1: g2o's chi2.
  ReprojectionCost(const Camera& camera, const Vec2d& pixel, const Vec2d& information,
                   const Vec2d& gate_factor = Vec2d::Ones())
      : camera_(&camera),
        pixel_(pixel),
        sqrt_information_(detail::sqrt_information(information)),
        gate_factor_(gate_factor) {}
  ReprojectionCost(const Camera&& camera, const Vec2d& pixel, const Vec2d& information,
                   const Vec2d& gate_factor = Vec2d::Ones()) = delete;

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    detail::evaluate_reprojection(*camera_, parameters[0], Vec3d(Eigen::Map<const Vec3d>(parameters[1])), pixel_,
                                  sqrt_information_, residuals, jacobians == nullptr ? nullptr : jacobians[0],
                                  jacobians == nullptr ? nullptr : jacobians[1]);
    return true;
  }

  /// The outlier test's χ² = Σ gate_factor_a · r_a² with r = √Ω ⊙ (π(T·p) − pixel), at a pose block and a point.
  [[nodiscard]] double chi2(const double* pose_params, const Vec3d& p_world) const {
    Vec2d r;
    detail::evaluate_reprojection(*camera_, pose_params, p_world, pixel_, sqrt_information_, r.data(), nullptr,
                                  nullptr);
    return detail::gated_chi2(r, gate_factor_);
  }

  [[nodiscard]] const Vec2d& pixel() const { return pixel_; }
  [[nodiscard]] const Vec2d& sqrt_information() const { return sqrt_information_; }

 private:
  const Camera* camera_;
  Vec2d pixel_;
  Vec2d sqrt_information_;
  Vec2d gate_factor_;
};

/// Reprojection of a fixed point by a free pose (motion-only BA, ORB-SLAM3 EdgeSE3ProjectXYZOnlyPose): one
/// parameter block [qx qy qz qw tx ty tz], the point stored in the cost.
///
/// Holds a pointer to the camera, which must outlive the cost (binding a temporary is refused).
template <ReprojectionCamera Camera> class PoseReprojectionCost final : public ceres::SizedCostFunction<2, 7> {
 public:
  PoseReprojectionCost(const Camera& camera, const Vec3d& p_world, const Vec2d& pixel, const Vec2d& information,
                       const Vec2d& gate_factor = Vec2d::Ones())
      : camera_(&camera),
        p_world_(p_world),
        pixel_(pixel),
        sqrt_information_(detail::sqrt_information(information)),
        gate_factor_(gate_factor) {}
  PoseReprojectionCost(const Camera&& camera, const Vec3d& p_world, const Vec2d& pixel, const Vec2d& information,
                       const Vec2d& gate_factor = Vec2d::Ones()) = delete;

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    detail::evaluate_reprojection(*camera_, parameters[0], p_world_, pixel_, sqrt_information_, residuals,
                                  jacobians == nullptr ? nullptr : jacobians[0], nullptr);
    return true;
  }

  /// The outlier test's χ² = Σ gate_factor_a · r_a² with r = √Ω ⊙ (π(T·p) − pixel), at a pose block.
  [[nodiscard]] double chi2(const double* pose_params) const {
    Vec2d r;
    detail::evaluate_reprojection(*camera_, pose_params, p_world_, pixel_, sqrt_information_, r.data(), nullptr,
                                  nullptr);
    return detail::gated_chi2(r, gate_factor_);
  }

  [[nodiscard]] const Vec3d& point_world() const { return p_world_; }
  [[nodiscard]] const Vec2d& pixel() const { return pixel_; }
  [[nodiscard]] const Vec2d& sqrt_information() const { return sqrt_information_; }

 private:
  const Camera* camera_;
  Vec3d p_world_;
  Vec2d pixel_;
  Vec2d sqrt_information_;
  Vec2d gate_factor_;
};

FLOWSLAM_END_NAMESPACE
