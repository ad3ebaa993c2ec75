// SPDX-License-Identifier: BSD-3-Clause
// flowslam/geometry: SO(3), rotations as unit quaternions, templated on the scalar (float, double, ceres::Jet).
//
// Formulas: Solà et al. 2018 "A micro Lie theory for state estimation in robotics" [Solà] §IV-B and
// App. B; Barfoot 2017 "State Estimation for Robotics" [Barfoot] §7.1. Right-perturbation convention,
// see lie_concepts.hpp.
#pragma once

#include <cmath>
#include <cstddef>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/SVD>

#include "flowslam/core/types.hpp"
#include "flowslam/geometry/lie_concepts.hpp"

FLOWSLAM_BEGIN_NAMESPACE

namespace detail {

// Scalar coefficients of the SO(3) and SE(3) Jacobians as functions of θ². Below series_angle_sq() they are
// evaluated by their Taylor series through θ⁸ (exact to ε there), above it by closed forms written to avoid
// cancellation (1 − cos θ = 2 sin²(θ/2)). The series keep Jet derivatives finite and exact at θ = 0, and the
// closed forms are only used where their rounding error, relative to the terms they multiply, stays at ε.

/// θ² below which the five-term series are used: the first omitted term, ≈ θ¹⁰/13!, is below ε there.
template <typename S> inline real_scalar_t<S> series_angle_sq() {
  return std::is_same_v<real_scalar_t<S>, float> ? real_scalar_t<S>(0.5) : real_scalar_t<S>(0.02);
}

/// c₀ + c₁x + c₂x² + c₃x³ + c₄x⁴ (Horner), x = θ².
template <typename S>
inline S poly_theta_sq(const S& x, double c0, double c1, double c2, double c3, double c4) {
  return S(c0) + x * (S(c1) + x * (S(c2) + x * (S(c3) + x * S(c4))));
}

/// (1 − cos θ)/θ² = Σ (−1)ᵏ θ²ᵏ/(2k+2)!.
template <typename S> inline S so3_coeff_1mcos(const S& theta_sq) {
  using std::sin;
  using std::sqrt;
  if (theta_sq < S(series_angle_sq<S>()))
    return poly_theta_sq(theta_sq, 1.0 / 2, -1.0 / 24, 1.0 / 720, -1.0 / 40320, 1.0 / 3628800);
  const S half_sin = sin(S(0.5) * sqrt(theta_sq));
  return S(2) * half_sin * half_sin / theta_sq;
}

/// (θ − sin θ)/θ³ = Σ (−1)ᵏ θ²ᵏ/(2k+3)!.
template <typename S> inline S so3_coeff_tmsin(const S& theta_sq) {
  using std::sin;
  using std::sqrt;
  if (theta_sq < S(series_angle_sq<S>()))
    return poly_theta_sq(theta_sq, 1.0 / 6, -1.0 / 120, 1.0 / 5040, -1.0 / 362880, 1.0 / 39916800);
  const S theta = sqrt(theta_sq);
  return (theta - sin(theta)) / (theta_sq * theta);
}

/// 1/θ² − cot(θ/2)/(2θ) = 1/12 + θ²/720 + θ⁴/30240 + θ⁶/1209600 + θ⁸/47900160 + …, the [ω]×² coefficient of
/// Jr⁻¹. The cot form stays finite at θ = π, where (1 + cos θ)/(2θ sin θ) of [Solà] eq. 144 is 0/0.
template <typename S> inline S so3_coeff_inv(const S& theta_sq) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  if (theta_sq < S(series_angle_sq<S>()))
    return poly_theta_sq(theta_sq, 1.0 / 12, 1.0 / 720, 1.0 / 30240, 1.0 / 1209600, 1.0 / 47900160);
  const S theta = sqrt(theta_sq);
  const S half = S(0.5) * theta;
  return S(1) / theta_sq - cos(half) / (S(2) * theta * sin(half));
}

}  // namespace detail

/// Rotation group SO(3), stored as a unit quaternion (Eigen::Quaternion, coefficients [x y z w]).
///
/// Invariant: the quaternion has unit norm (every constructor normalises). Its sign is free; log() always
/// returns the shortest rotation, |ω| ≤ π. Tangent: ω ∈ ℝ³ (axis·angle), right perturbation R·Exp(δ).
/// Parameter block (Ceres, from_params/to_params): [qx qy qz qw], Eigen's quaternion storage order.
template <typename S> class SO3 {
 public:
  using Scalar = S;
  static constexpr int kDof = 3;
  static constexpr int kNumParams = 4;
  using Tangent = Vec3<S>;
  using Point = Vec3<S>;
  using Adjoint = Mat3<S>;
  using Jacobian = Mat3<S>;
  using Quaternion = Eigen::Quaternion<S>;
  using Matrix = Mat3<S>;

  /// Identity.
  SO3() : q_(Quaternion::Identity()) {}
  /// From any non-zero quaternion (normalised here).
  explicit SO3(const Quaternion& q) : q_(q.normalized()) {}

  /// From a 3×3 rotation matrix; a slightly non-orthogonal one (drift, rounding, text files) is projected
  /// onto the nearest rotation in Frobenius norm, R = U·diag(1, 1, det(UVᵀ))·Vᵀ (Horn 1988, via Eigen's
  /// JacobiSVD). For Jet scalars Eigen's quaternion-from-matrix is used and normalised instead.
  static SO3 from_matrix(const Mat3<S>& m) {
    if constexpr (std::is_floating_point_v<S>) {
      const Eigen::JacobiSVD<Mat3<S>> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
      Mat3<S> u = svd.matrixU();
      const Mat3<S> v = svd.matrixV();
      if ((u * v.transpose()).determinant() < S(0)) u.col(2) = -u.col(2);
      return SO3(Quaternion(Mat3<S>(u * v.transpose())));
    } else {
      return SO3(Quaternion(m));
    }
  }

  /// View of a raw parameter block [qx qy qz qw] (normalised on the way in).
  static SO3 from_params(const S* q_xyzw) { return SO3(Quaternion(q_xyzw[3], q_xyzw[0], q_xyzw[1], q_xyzw[2])); }
  /// Writes [qx qy qz qw].
  void to_params(S* q_xyzw) const {
    q_xyzw[0] = q_.x();
    q_xyzw[1] = q_.y();
    q_xyzw[2] = q_.z();
    q_xyzw[3] = q_.w();
  }

  /// d params(R·Exp(δ))/dδ at δ = 0 (4×3), for ceres::Manifold::PlusJacobian:
  /// ½[q_w I + [q_v]×; −q_vᵀ] (the quaternion product q ⊗ [δ/2, 1]).
  [[nodiscard]] Mat<S, 4, 3> J_params_tangent() const {
    Mat<S, 4, 3> j;
    j.template topRows<3>() = S(0.5) * (q_.w() * Mat3<S>::Identity() + hat(q_.vec()));
    j.row(3) = S(-0.5) * q_.vec().transpose();
    return j;
  }
  /// d Log(R⁻¹·from_params(p))/dp at p = params(R) (3×4), for ceres::Manifold::MinusJacobian:
  /// 2[q_w I − [q_v]×, −q_v]; a left inverse of J_params_tangent(), zero along q itself (normalisation).
  [[nodiscard]] Mat<S, 3, 4> J_tangent_params() const {
    Mat<S, 3, 4> j;
    j.template leftCols<3>() = S(2) * (q_.w() * Mat3<S>::Identity() - hat(q_.vec()));
    j.col(3) = S(-2) * q_.vec();
    return j;
  }

  [[nodiscard]] const Quaternion& quaternion() const { return q_; }
  [[nodiscard]] Mat3<S> matrix() const { return q_.toRotationMatrix(); }

  /// Exp(ω) = [sin(θ/2)·ω/θ, cos(θ/2)] ([Solà] eq. 101), Taylor series below the small-angle threshold.
  /// @param[out] J_exp_tangent optional 3×3, Jr(ω) ([Solà] eq. 143).
  template <typename JExp = std::nullptr_t> static SO3 exp(const Tangent& omega, JExp J_exp_tangent = nullptr) {
    using std::cos;
    using std::sin;
    using std::sqrt;
    const S theta_sq = omega.squaredNorm();
    S imag_factor;  // sin(θ/2)/θ
    S real;         // cos(θ/2)
    if (theta_sq < S(detail::small_angle_sq<S>())) {
      imag_factor = S(0.5) - theta_sq / S(48) + theta_sq * theta_sq / S(3840);
      real = S(1) - theta_sq / S(8) + theta_sq * theta_sq / S(384);
    } else {
      const S theta = sqrt(theta_sq);
      const S half = S(0.5) * theta;
      imag_factor = sin(half) / theta;
      real = cos(half);
    }
    if constexpr (detail::kWantJacobian<JExp>) *J_exp_tangent = right_jacobian(omega);
    return SO3(Quaternion(real, imag_factor * omega.x(), imag_factor * omega.y(), imag_factor * omega.z()),
               kNoNormalize);
  }

  /// Log(R) = 2·atan2(|v|, w)·v/|v| for q = [v, w] with w ≥ 0, so |ω| ≤ π ([Solà] eq. 105); robust at θ ≈ π
  /// (atan2, no acos) and Taylor-expanded at identity.
  /// @param[out] J_log_x optional 3×3, Jr⁻¹(ω) ([Solà] eq. 144).
  template <typename JLog = std::nullptr_t> [[nodiscard]] Tangent log(JLog J_log_x = nullptr) const {
    using std::atan2;
    using std::sqrt;
    S w = q_.w();
    Vec3<S> v = q_.vec();
    if (w < S(0)) {  // q and −q are the same rotation; w ≥ 0 picks θ ∈ [0, π]
      w = -w;
      v = -v;
    }
    const S n_sq = v.squaredNorm();
    S factor;  // ω = factor·v
    if (n_sq < S(detail::small_angle_sq<S>())) {
      // 2·atan(n/w)/n = (2/w)(1 − n²/(3w²) + n⁴/(5w⁴) − …); here w ≈ 1.
      const S r = n_sq / (w * w);
      factor = S(2) / w * (S(1) - r / S(3) + r * r / S(5));
    } else {
      const S n = sqrt(n_sq);
      factor = S(2) * atan2(n, w) / n;
    }
    const Tangent omega = factor * v;
    if constexpr (detail::kWantJacobian<JLog>) *J_log_x = right_jacobian_inverse(omega);
    return omega;
  }

  /// R⁻¹ = Rᵀ. @param[out] J_inv_x optional 3×3, −Ad_R = −R ([Solà] eq. 62).
  template <typename JInv = std::nullptr_t> [[nodiscard]] SO3 inverse(JInv J_inv_x = nullptr) const {
    if constexpr (detail::kWantJacobian<JInv>) *J_inv_x = -matrix();
    return SO3(q_.conjugate(), kNoNormalize);
  }

  /// this·b. @param[out] J_out_a optional, Ad_b⁻¹ = bᵀ; @param[out] J_out_b optional, I ([Solà] eqs. 63–64).
  template <typename JA = std::nullptr_t, typename JB = std::nullptr_t>
  [[nodiscard]] SO3 compose(const SO3& b, JA J_out_a = nullptr, JB J_out_b = nullptr) const {
    if constexpr (detail::kWantJacobian<JA>) *J_out_a = b.matrix().transpose();
    if constexpr (detail::kWantJacobian<JB>) *J_out_b = Mat3<S>::Identity();
    // Renormalising keeps long products on the manifold; cheap next to the product itself.
    return SO3(q_ * b.q_);
  }

  /// R·p. @param[out] J_out_x optional 3×3, −R[p]×; @param[out] J_out_p optional 3×3, R ([Solà] eqs. 66–67).
  template <typename Derived, typename JX = std::nullptr_t, typename JP = std::nullptr_t>
  [[nodiscard]] Point act(const Eigen::MatrixBase<Derived>& p, JX J_out_x = nullptr, JP J_out_p = nullptr) const {
    static_assert(Derived::RowsAtCompileTime == 3 && Derived::ColsAtCompileTime == 1, "act expects a 3-vector");
    const Point pp = p.template cast<S>();
    if constexpr (detail::kWantJacobian<JX> || detail::kWantJacobian<JP>) {
      const Mat3<S> r = matrix();
      if constexpr (detail::kWantJacobian<JX>) *J_out_x = -r * hat(pp);
      if constexpr (detail::kWantJacobian<JP>) *J_out_p = r;
    }
    return q_ * pp;
  }

  [[nodiscard]] SO3 operator*(const SO3& b) const { return compose(b); }
  template <typename Derived> [[nodiscard]] Point operator*(const Eigen::MatrixBase<Derived>& p) const {
    return act(p);
  }

  /// Ad_R = R: R·Exp(δ) = Exp(R δ)·R ([Solà] eq. 126).
  [[nodiscard]] Adjoint adjoint() const { return matrix(); }

  /// [ω]×, the skew-symmetric matrix with [ω]× p = ω × p.
  static Mat3<S> hat(const Tangent& w) {
    Mat3<S> m;
    m << S(0), -w.z(), w.y(), w.z(), S(0), -w.x(), -w.y(), w.x(), S(0);
    return m;
  }
  /// Inverse of hat (reads the lower triangle; no skew-symmetry check).
  static Tangent vee(const Mat3<S>& m) { return Tangent(m(2, 1), m(0, 2), m(1, 0)); }

  /// Jr(ω) = I − (1 − cos θ)/θ² [ω]× + (θ − sin θ)/θ³ [ω]×² ([Solà] eq. 143, [Barfoot] eq. 7.77 with φ → −φ).
  static Jacobian right_jacobian(const Tangent& omega) {
    const S theta_sq = omega.squaredNorm();
    const Mat3<S> w = hat(omega);
    return Mat3<S>::Identity() - detail::so3_coeff_1mcos(theta_sq) * w + detail::so3_coeff_tmsin(theta_sq) * (w * w);
  }
  /// Jr⁻¹(ω) = I + ½[ω]× + (1/θ² − cot(θ/2)/(2θ)) [ω]×² ([Solà] eq. 144).
  static Jacobian right_jacobian_inverse(const Tangent& omega) {
    const S theta_sq = omega.squaredNorm();
    const Mat3<S> w = hat(omega);
    return Mat3<S>::Identity() + S(0.5) * w + detail::so3_coeff_inv(theta_sq) * (w * w);
  }
  /// Jl(ω) = Jr(−ω) ([Solà] eq. 145); also the V matrix of SE(3) exp.
  static Jacobian left_jacobian(const Tangent& omega) { return right_jacobian(-omega); }
  /// Jl⁻¹(ω) = Jr⁻¹(−ω) ([Solà] eq. 146).
  static Jacobian left_jacobian_inverse(const Tangent& omega) { return right_jacobian_inverse(-omega); }

  /// The same rotation in another scalar type (e.g. double → ceres::Jet).
  template <typename T> [[nodiscard]] SO3<T> cast() const { return SO3<T>(q_.template cast<T>()); }

 private:
  struct NoNormalize {};
  static constexpr NoNormalize kNoNormalize{};
  SO3(const Quaternion& q, NoNormalize) : q_(q) {}

  Quaternion q_;
};

using SO3d = SO3<double>;
using SO3f = SO3<float>;

static_assert(LieGroup<SO3d>);
static_assert(LieGroup<SO3f>);

FLOWSLAM_END_NAMESPACE
