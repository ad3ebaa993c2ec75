// SPDX-License-Identifier: BSD-3-Clause
// flowslam/backend/ceres: ceres::Manifold for the 7-parameter SE(3) block [qx qy qz qw tx ty tz], right perturbation.
#pragma once

#include <Eigen/Core>
#include <ceres/manifold.h>

#include "flowslam/core/types.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// SE(3) as a Ceres manifold: ambient block [qx qy qz qw tx ty tz] (SE3::to_params), tangent δ = [ρ; φ],
/// X ⊞ δ = X·Exp(δ) and Y ⊟ X = Log(X⁻¹·Y) (Solà et al. 2018 eqs. 25–26, right ⊕/⊖).
///
/// The quaternion is normalised on the way in (SE3::from_params) and Plus writes a unit quaternion. Ceres' chain
/// rule (cost Jacobian × PlusJacobian) assumes Plus(x, 0) = x, i.e. a block that holds a unit quaternion, which
/// SE3::to_params writes. Stateless: one instance may serve any number of blocks
/// (pass it with Problem::Options::manifold_ownership = DO_NOT_TAKE_OWNERSHIP).
class SE3Manifold final : public ceres::Manifold {
 public:
  static constexpr int kAmbientSize = SE3d::kNumParams;  ///< 7
  static constexpr int kTangentSize = SE3d::kDof;        ///< 6

  [[nodiscard]] int AmbientSize() const override { return kAmbientSize; }
  [[nodiscard]] int TangentSize() const override { return kTangentSize; }

  /// x_plus_delta = params(from_params(x)·Exp(δ)).
  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override {
    const SE3d X = SE3d::from_params(x);
    (X * SE3d::exp(Vec6d(Eigen::Map<const Vec6d>(delta)))).to_params(x_plus_delta);
    return true;
  }

  /// d Plus(x, δ)/dδ at δ = 0, 7×6 row-major (SE3::J_params_tangent).
  bool PlusJacobian(const double* x, double* jacobian) const override {
    Eigen::Map<Eigen::Matrix<double, kAmbientSize, kTangentSize, Eigen::RowMajor>> J(jacobian);
    J = SE3d::from_params(x).J_params_tangent();
    return true;
  }

  /// y_minus_x = Log(from_params(x)⁻¹·from_params(y)).
  bool Minus(const double* y, const double* x, double* y_minus_x) const override {
    const SE3d X = SE3d::from_params(x);
    const SE3d Y = SE3d::from_params(y);
    Eigen::Map<Vec6d> tau(y_minus_x);
    tau = (X.inverse() * Y).log();
    return true;
  }

  /// d Minus(y, x)/dy at y = x, 6×7 row-major (SE3::J_tangent_params).
  bool MinusJacobian(const double* x, double* jacobian) const override {
    Eigen::Map<Eigen::Matrix<double, kTangentSize, kAmbientSize, Eigen::RowMajor>> J(jacobian);
    J = SE3d::from_params(x).J_tangent_params();
    return true;
  }
};

FLOWSLAM_END_NAMESPACE
