// SPDX-License-Identifier: BSD-3-Clause
// flowslam/backend/ceres: ceres::Manifold for the 8-parameter Sim(3) block [qx qy qz qw tx ty tz s], right perturbation.
#pragma once

#include <Eigen/Core>
#include <ceres/manifold.h>

#include "flowslam/core/types.hpp"
#include "flowslam/geometry/sim3.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

namespace detail {

/// d Log(S⁻¹·from_params(p))/dp at a raw block p (7×8), S = from_params(p): Sim3::J_tangent_params with the
/// quaternion columns divided by |q|, which makes it exact also for a block whose quaternion is not unit
/// (from_params normalises it, so the derivative along q is (1/|q|)·(I − q̂q̂ᵀ)·…, and J_tangent_params is already
/// zero along q̂).
inline Mat<double, 7, 8> sim3_J_tangent_raw_params(const double* params) {
  const Sim3d S = Sim3d::from_params(params);
  Mat<double, 7, 8> J = S.J_tangent_params();
  const double q_norm = Eigen::Map<const Eigen::Vector4d>(params).norm();
  J.leftCols<4>() /= q_norm;
  return J;
}

}  // namespace detail

/// Sim(3) as a Ceres manifold: ambient block [qx qy qz qw tx ty tz s] (Sim3::to_params), tangent δ = [ρ; φ; σ],
/// X ⊞ δ = X·Exp(δ) and Y ⊟ X = Log(X⁻¹·Y) (Solà et al. 2018 eqs. 25–26, right ⊕/⊖), as SE3Manifold.
///
/// With fix_scale the tangent is [ρ; φ] (6-DoF) and σ is held at 0: X ⊞ δ = X·Exp([ρ; φ; 0]) keeps the scale, and
/// Minus drops σ. This is g2o's VertexSim3Expmap::_fix_scale (ORB-SLAM3 stereo/RGB-D and IMU-initialized maps).
///
/// The quaternion is normalised on the way in and Plus writes a unit quaternion; Ceres' chain rule assumes
/// Plus(x, 0) = x, i.e. a block that holds a unit quaternion, which Sim3::to_params writes. Stateless apart from
/// fix_scale: one instance may serve any number of blocks (Problem::Options::manifold_ownership =
/// DO_NOT_TAKE_OWNERSHIP).
class Sim3Manifold final : public ceres::Manifold {
 public:
  static constexpr int kAmbientSize = Sim3d::kNumParams;  ///< 8
  static constexpr int kTangentSize = Sim3d::kDof;        ///< 7 (6 with fix_scale)

  explicit Sim3Manifold(bool fix_scale = false) : fix_scale_(fix_scale) {}

  [[nodiscard]] bool fix_scale() const { return fix_scale_; }
  [[nodiscard]] int AmbientSize() const override { return kAmbientSize; }
  [[nodiscard]] int TangentSize() const override { return fix_scale_ ? kTangentSize - 1 : kTangentSize; }

  /// x_plus_delta = params(from_params(x)·Exp(δ)) (σ = 0 with fix_scale).
  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override {
    (Sim3d::from_params(x) * Sim3d::exp(tangent(delta))).to_params(x_plus_delta);
    return true;
  }

  /// d Plus(x, δ)/dδ at δ = 0, 8×7 (8×6 with fix_scale) row-major (Sim3::J_params_tangent).
  bool PlusJacobian(const double* x, double* jacobian) const override {
    const Mat<double, 8, 7> J = Sim3d::from_params(x).J_params_tangent();
    if (fix_scale_) {
      Eigen::Map<Eigen::Matrix<double, kAmbientSize, kTangentSize - 1, Eigen::RowMajor>> out(jacobian);
      out = J.leftCols<6>();
    } else {
      Eigen::Map<Eigen::Matrix<double, kAmbientSize, kTangentSize, Eigen::RowMajor>> out(jacobian);
      out = J;
    }
    return true;
  }

  /// y_minus_x = Log(from_params(x)⁻¹·from_params(y)) (its first 6 entries with fix_scale).
  bool Minus(const double* y, const double* x, double* y_minus_x) const override {
    const Vec7<double> tau = (Sim3d::from_params(x).inverse() * Sim3d::from_params(y)).log();
    for (int k = 0; k < TangentSize(); ++k) y_minus_x[k] = tau(k);
    return true;
  }

  /// d Minus(y, x)/dy at y = x, 7×8 (6×8 with fix_scale) row-major (Sim3::J_tangent_params).
  bool MinusJacobian(const double* x, double* jacobian) const override {
    const Mat<double, 7, 8> J = Sim3d::from_params(x).J_tangent_params();
    if (fix_scale_) {
      Eigen::Map<Eigen::Matrix<double, kTangentSize - 1, kAmbientSize, Eigen::RowMajor>> out(jacobian);
      out = J.topRows<6>();
    } else {
      Eigen::Map<Eigen::Matrix<double, kTangentSize, kAmbientSize, Eigen::RowMajor>> out(jacobian);
      out = J;
    }
    return true;
  }

 private:
  [[nodiscard]] Vec7<double> tangent(const double* delta) const {
    Vec7<double> tau = Vec7<double>::Zero();
    for (int k = 0; k < TangentSize(); ++k) tau(k) = delta[k];
    return tau;
  }

  bool fix_scale_ = false;
};

FLOWSLAM_END_NAMESPACE
