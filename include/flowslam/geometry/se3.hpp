// SPDX-License-Identifier: BSD-3-Clause
// flowslam/geometry: SE(3), rigid-body transforms (unit quaternion + translation), templated on the scalar.
//
// Formulas: Solà et al. 2018 "A micro Lie theory" [Solà] §IV-D and App. D; Barfoot 2017 "State
// Estimation for Robotics" [Barfoot] §7.1.5. Tangent ordering τ = [ρ; φ] (translation part first).
#pragma once

#include <cstddef>

#include <Eigen/Core>

#include "flowslam/core/types.hpp"
#include "flowslam/geometry/lie_concepts.hpp"
#include "flowslam/geometry/so3.hpp"

FLOWSLAM_BEGIN_NAMESPACE

namespace detail {

/// Q(ρ, φ) of the SE(3) left Jacobian ([Barfoot] eq. 7.86, [Solà] eq. 180):
/// Q = ½P + c₁(ΦP + PΦ + ΦPΦ) + c₂(Φ²P + PΦ² − 3ΦPΦ) + c₃(ΦPΦ² + Φ²PΦ), P = [ρ]×, Φ = [φ]×, with
/// c₁ = (θ − sin θ)/θ³, c₂ = (θ²/2 + cos θ − 1)/θ⁴ = Σ (−1)ᵏθ²ᵏ/(2k+4)!,
/// c₃ = (2θ − 3 sin θ + θ cos θ)/(2θ⁵) = Σ (−1)ᵏ(k+1)θ²ᵏ/(2k+5)! (series below series_angle_sq()).
template <typename S> inline Mat3<S> se3_q_matrix(const Vec3<S>& rho, const Vec3<S>& phi) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  const S theta_sq = phi.squaredNorm();
  S c2;
  S c3;
  if (theta_sq < S(series_angle_sq<S>())) {
    c2 = poly_theta_sq(theta_sq, 1.0 / 24, -1.0 / 720, 1.0 / 40320, -1.0 / 3628800, 1.0 / 479001600);
    c3 = poly_theta_sq(theta_sq, 1.0 / 120, -1.0 / 2520, 1.0 / 120960, -1.0 / 9979200, 1.0 / 1245404160);
  } else {
    const S theta = sqrt(theta_sq);
    const S half_sin = sin(S(0.5) * theta);
    const S one_minus_cos = S(2) * half_sin * half_sin;
    c2 = (S(0.5) * theta_sq - one_minus_cos) / (theta_sq * theta_sq);
    c3 = (S(3) * (theta - sin(theta)) - theta * one_minus_cos) / (S(2) * theta_sq * theta_sq * theta);
  }
  const S c1 = so3_coeff_tmsin(theta_sq);
  const Mat3<S> p = SO3<S>::hat(rho);
  const Mat3<S> f = SO3<S>::hat(phi);
  const Mat3<S> fp = f * p;
  const Mat3<S> pf = p * f;
  const Mat3<S> fpf = fp * f;
  return S(0.5) * p + c1 * (fp + pf + fpf) + c2 * (f * fp + pf * f - S(3) * fpf) + c3 * (fpf * f + f * fpf);
}

/// The 6×6 block-upper-triangular [D, U; 0, D] shared by SE(3)'s adjoint, small adjoint and right Jacobians.
template <typename S> inline Mat6<S> se3_block_matrix(const Mat3<S>& diagonal, const Mat3<S>& upper) {
  Mat6<S> m;
  m.template topLeftCorner<3, 3>() = diagonal;
  m.template topRightCorner<3, 3>() = upper;
  m.template bottomLeftCorner<3, 3>().setZero();
  m.template bottomRightCorner<3, 3>() = diagonal;
  return m;
}

}  // namespace detail

/// Rigid-body transform T = (R, t) acting as T·p = R p + t; right perturbation T·Exp(δ).
///
/// Tangent τ = [ρ; φ] ∈ ℝ⁶ with Exp(τ) = (Exp(φ), Jl(φ) ρ). Parameter block (Ceres, from_params/to_params):
/// [qx qy qz qw tx ty tz], i.e. Eigen's quaternion storage followed by the translation (7 scalars, 6 dof).
template <typename S> class SE3 {
 public:
  using Scalar = S;
  static constexpr int kDof = 6;
  static constexpr int kNumParams = 7;
  using Tangent = Vec6<S>;
  using Point = Vec3<S>;
  using Adjoint = Mat6<S>;
  using Jacobian = Mat6<S>;
  using Matrix = Mat4<S>;

  /// Identity.
  SE3() : so3_(), t_(Vec3<S>::Zero()) {}
  SE3(const SO3<S>& r, const Vec3<S>& t) : so3_(r), t_(t) {}
  /// R is projected onto SO(3) (see SO3::from_matrix).
  SE3(const Mat3<S>& r, const Vec3<S>& t) : so3_(SO3<S>::from_matrix(r)), t_(t) {}
  /// q is normalised.
  SE3(const Eigen::Quaternion<S>& q, const Vec3<S>& t) : so3_(q), t_(t) {}

  /// From a 4×4 homogeneous matrix (the bottom row is ignored; the rotation block is projected).
  static SE3 from_matrix(const Mat4<S>& m) {
    return SE3(Mat3<S>(m.template topLeftCorner<3, 3>()), Vec3<S>(m.template topRightCorner<3, 1>()));
  }
  /// View of a raw parameter block [qx qy qz qw tx ty tz] (quaternion normalised on the way in).
  static SE3 from_params(const S* q_xyzw_t) {
    return SE3(SO3<S>::from_params(q_xyzw_t), Vec3<S>(q_xyzw_t[4], q_xyzw_t[5], q_xyzw_t[6]));
  }
  /// Writes [qx qy qz qw tx ty tz].
  void to_params(S* q_xyzw_t) const {
    so3_.to_params(q_xyzw_t);
    q_xyzw_t[4] = t_.x();
    q_xyzw_t[5] = t_.y();
    q_xyzw_t[6] = t_.z();
  }

  /// d params(T·Exp(δ))/dδ at δ = 0 (7×6), for ceres::Manifold::PlusJacobian: [0, J_q; R, 0].
  [[nodiscard]] Mat<S, 7, 6> J_params_tangent() const {
    Mat<S, 7, 6> j = Mat<S, 7, 6>::Zero();
    j.template block<4, 3>(0, 3) = so3_.J_params_tangent();
    j.template block<3, 3>(4, 0) = so3_.matrix();
    return j;
  }
  /// d Log(T⁻¹·from_params(p))/dp at p = params(T) (6×7), for ceres::Manifold::MinusJacobian: [0, Rᵀ; J_q⁻, 0].
  [[nodiscard]] Mat<S, 6, 7> J_tangent_params() const {
    Mat<S, 6, 7> j = Mat<S, 6, 7>::Zero();
    j.template block<3, 3>(0, 4) = so3_.matrix().transpose();
    j.template block<3, 4>(3, 0) = so3_.J_tangent_params();
    return j;
  }

  [[nodiscard]] const SO3<S>& so3() const { return so3_; }
  SO3<S>& so3() { return so3_; }
  [[nodiscard]] const Vec3<S>& translation() const { return t_; }
  Vec3<S>& translation() { return t_; }
  [[nodiscard]] Mat3<S> rotation_matrix() const { return so3_.matrix(); }
  [[nodiscard]] const Eigen::Quaternion<S>& quaternion() const { return so3_.quaternion(); }
  /// 4×4 homogeneous matrix [R t; 0 1].
  [[nodiscard]] Mat4<S> matrix() const {
    Mat4<S> m = Mat4<S>::Identity();
    m.template topLeftCorner<3, 3>() = so3_.matrix();
    m.template topRightCorner<3, 1>() = t_;
    return m;
  }
  /// 3×4 matrix [R t].
  [[nodiscard]] Mat<S, 3, 4> matrix3x4() const {
    Mat<S, 3, 4> m;
    m.template leftCols<3>() = so3_.matrix();
    m.col(3) = t_;
    return m;
  }

  /// Exp([ρ; φ]) = (Exp(φ), Jl(φ) ρ) ([Solà] eq. 172). @param[out] J_exp_tangent optional 6×6, Jr(τ).
  template <typename JExp = std::nullptr_t> static SE3 exp(const Tangent& tau, JExp J_exp_tangent = nullptr) {
    const Vec3<S> rho = tau.template head<3>();
    const Vec3<S> phi = tau.template tail<3>();
    if constexpr (detail::kWantJacobian<JExp>) *J_exp_tangent = right_jacobian(tau);
    return SE3(SO3<S>::exp(phi), Vec3<S>(SO3<S>::left_jacobian(phi) * rho));
  }

  /// Log(T) = [Jl⁻¹(φ) t; φ], φ = Log(R) ([Solà] eq. 173). @param[out] J_log_x optional 6×6, Jr⁻¹(Log T).
  template <typename JLog = std::nullptr_t> [[nodiscard]] Tangent log(JLog J_log_x = nullptr) const {
    const Vec3<S> phi = so3_.log();
    Tangent tau;
    tau.template head<3>() = SO3<S>::left_jacobian_inverse(phi) * t_;
    tau.template tail<3>() = phi;
    if constexpr (detail::kWantJacobian<JLog>) *J_log_x = right_jacobian_inverse(tau);
    return tau;
  }

  /// T⁻¹ = (Rᵀ, −Rᵀ t). @param[out] J_inv_x optional 6×6, −Ad_T ([Solà] eq. 62).
  template <typename JInv = std::nullptr_t> [[nodiscard]] SE3 inverse(JInv J_inv_x = nullptr) const {
    if constexpr (detail::kWantJacobian<JInv>) *J_inv_x = -adjoint();
    const SO3<S> r_inv = so3_.inverse();
    return SE3(r_inv, Vec3<S>(-(r_inv * t_)));
  }

  /// this·b = (R_a R_b, R_a t_b + t_a). @param[out] J_out_a optional, Ad_b⁻¹; @param[out] J_out_b optional,
  /// I ([Solà] eqs. 63–64).
  template <typename JA = std::nullptr_t, typename JB = std::nullptr_t>
  [[nodiscard]] SE3 compose(const SE3& b, JA J_out_a = nullptr, JB J_out_b = nullptr) const {
    if constexpr (detail::kWantJacobian<JA>) *J_out_a = b.inverse().adjoint();
    if constexpr (detail::kWantJacobian<JB>) *J_out_b = Mat6<S>::Identity();
    return SE3(so3_ * b.so3_, Vec3<S>(so3_ * b.t_ + t_));
  }

  /// T·p = R p + t. @param[out] J_out_x optional 3×6, [R, −R[p]×]; @param[out] J_out_p optional 3×3, R
  /// ([Solà] eqs. 181–182).
  template <typename Derived, typename JX = std::nullptr_t, typename JP = std::nullptr_t>
  [[nodiscard]] Point act(const Eigen::MatrixBase<Derived>& p, JX J_out_x = nullptr, JP J_out_p = nullptr) const {
    static_assert(Derived::RowsAtCompileTime == 3 && Derived::ColsAtCompileTime == 1, "act expects a 3-vector");
    const Point pp = p.template cast<S>();
    if constexpr (detail::kWantJacobian<JX> || detail::kWantJacobian<JP>) {
      const Mat3<S> r = so3_.matrix();
      if constexpr (detail::kWantJacobian<JX>) {
        J_out_x->template leftCols<3>() = r;
        J_out_x->template rightCols<3>() = -r * SO3<S>::hat(pp);
      }
      if constexpr (detail::kWantJacobian<JP>) *J_out_p = r;
    }
    return so3_ * pp + t_;
  }

  [[nodiscard]] SE3 operator*(const SE3& b) const { return compose(b); }
  template <typename Derived> [[nodiscard]] Point operator*(const Eigen::MatrixBase<Derived>& p) const {
    return act(p);
  }

  /// Ad_T = [R, [t]× R; 0, R], so that T·Exp(δ) = Exp(Ad_T δ)·T ([Solà] eq. 178).
  [[nodiscard]] Adjoint adjoint() const {
    const Mat3<S> r = so3_.matrix();
    return detail::se3_block_matrix<S>(r, SO3<S>::hat(t_) * r);
  }

  /// τ^ = [[φ]× ρ; 0 0] (4×4).
  static Mat4<S> hat(const Tangent& tau) {
    Mat4<S> m = Mat4<S>::Zero();
    m.template topLeftCorner<3, 3>() = SO3<S>::hat(tau.template tail<3>());
    m.template topRightCorner<3, 1>() = tau.template head<3>();
    return m;
  }
  static Tangent vee(const Mat4<S>& m) {
    Tangent tau;
    tau.template head<3>() = m.template topRightCorner<3, 1>();
    tau.template tail<3>() = SO3<S>::vee(m.template topLeftCorner<3, 3>());
    return tau;
  }

  /// ad_τ = [[φ]×, [ρ]×; 0, [φ]×]: vee([τ^, δ^]) = ad_τ δ ([Solà] eq. 178 with Ad = exp(ad)).
  static Adjoint small_adjoint(const Tangent& tau) {
    return detail::se3_block_matrix<S>(SO3<S>::hat(tau.template tail<3>()), SO3<S>::hat(tau.template head<3>()));
  }

  /// Jr(τ) = [Jr(φ), Q(−ρ, −φ); 0, Jr(φ)] ([Solà] eq. 179a).
  static Jacobian right_jacobian(const Tangent& tau) {
    const Vec3<S> rho = tau.template head<3>();
    const Vec3<S> phi = tau.template tail<3>();
    return detail::se3_block_matrix<S>(SO3<S>::right_jacobian(phi), detail::se3_q_matrix<S>(-rho, -phi));
  }
  /// Jr⁻¹(τ) = [Jr⁻¹(φ), −Jr⁻¹(φ) Q(−ρ, −φ) Jr⁻¹(φ); 0, Jr⁻¹(φ)] (block inverse of eq. 179a).
  static Jacobian right_jacobian_inverse(const Tangent& tau) {
    const Vec3<S> rho = tau.template head<3>();
    const Vec3<S> phi = tau.template tail<3>();
    const Mat3<S> jr_inv = SO3<S>::right_jacobian_inverse(phi);
    return detail::se3_block_matrix<S>(jr_inv, -jr_inv * detail::se3_q_matrix<S>(-rho, -phi) * jr_inv);
  }
  /// Jl(τ) = Jr(−τ) ([Solà] eq. 179b).
  static Jacobian left_jacobian(const Tangent& tau) { return right_jacobian(-tau); }
  static Jacobian left_jacobian_inverse(const Tangent& tau) { return right_jacobian_inverse(-tau); }

  template <typename T> [[nodiscard]] SE3<T> cast() const {
    return SE3<T>(so3_.template cast<T>(), t_.template cast<T>());
  }

 private:
  SO3<S> so3_;
  Vec3<S> t_;
};

using SE3d = SE3<double>;
using SE3f = SE3<float>;

static_assert(LieGroup<SE3d>);
static_assert(LieGroup<SE3f>);

FLOWSLAM_END_NAMESPACE
