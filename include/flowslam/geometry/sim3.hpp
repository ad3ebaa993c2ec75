// SPDX-License-Identifier: BSD-3-Clause
// flowslam/geometry: Sim(3), similarity transforms (scale, rotation, translation), templated on the scalar.
//
// Group law (s₁, R₁, t₁)(s₂, R₂, t₂) = (s₁s₂, R₁R₂, s₁R₁t₂ + t₁), action p ↦ sRp + t, as in ORB-SLAM3's
// Sim3 loop closing. Tangent ordering τ = [ρ; φ; σ] with σ = log s. The exp/log "W" matrix follows from
// W = ∫₀¹ e^{uσ} Exp(uφ) du (Eade, "Lie Groups for Computer Vision", §6; Strasdat 2012 PhD thesis §2.4),
// written with z = σ + iθ as W = aI + b[φ]× + c[φ]×²,
//   a = (e^σ − 1)/σ,   b = Im((e^z − 1)/z)/θ,   c = (a − Re((e^z − 1)/z))/θ²,
// evaluated by a power series in z for |z| < 1 (no 0/0 at σ → 0 or θ → 0) and by closed forms elsewhere.
#pragma once

#include <cmath>
#include <cstddef>
#include <limits>
#include <type_traits>

#include <Eigen/Core>

#include "flowslam/core/error.hpp"
#include "flowslam/core/types.hpp"
#include "flowslam/geometry/lie_concepts.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/geometry/so3.hpp"

FLOWSLAM_BEGIN_NAMESPACE

namespace detail {

/// Terms kept in the power series of the Sim(3) helpers: the n-th term is below n/(n+1)! for |z| < 1.
template <typename S> inline constexpr int kSim3SeriesTerms = std::is_same_v<real_scalar_t<S>, float> ? 12 : 20;

/// Coefficients of W(σ, φ) = aI + b[φ]× + c[φ]×² (see the file comment).
template <typename S> struct Sim3WCoeffs {
  S a, b, c;
};

/// (e^σ − 1)/σ = Σ σⁿ/(n+1)!, by its series for |σ| < 1.
template <typename S> inline S sim3_coeff_a(const S& sigma) {
  using std::abs;
  using std::exp;
  if (abs(sigma) >= S(1)) return (exp(sigma) - S(1)) / sigma;
  S a(0);
  S term(1);  // σⁿ/(n+1)!
  for (int n = 0; n < kSim3SeriesTerms<S>; ++n) {
    a += term;
    term *= sigma / S(n + 2);
  }
  return a;
}

template <typename S> inline Sim3WCoeffs<S> sim3_w_coeffs(const S& sigma, const S& theta_sq) {
  using std::cos;
  using std::exp;
  using std::sin;
  using std::sqrt;
  const S r_sq = sigma * sigma + theta_sq;
  Sim3WCoeffs<S> w{S(0), S(0), S(0)};
  if (r_sq < S(1)) {
    // (e^z − 1)/z = Σ zⁿ/(n+1)!; with zⁿ = Pₙ + iθQₙ and σⁿ − Pₙ = θ²Rₙ (polynomials in σ and θ²):
    // Pₙ₊₁ = σPₙ − θ²Qₙ, Qₙ₊₁ = Pₙ + σQₙ, Rₙ₊₁ = σRₙ + Qₙ; then a, b, c = Σ (σⁿ, Qₙ, Rₙ)/(n+1)!.
    S p(1), q(0), r(0), sig_pow(1), inv_fact(1);
    for (int n = 0; n < kSim3SeriesTerms<S>; ++n) {
      w.a += sig_pow * inv_fact;
      w.b += q * inv_fact;
      w.c += r * inv_fact;
      const S p_next = sigma * p - theta_sq * q;
      const S q_next = p + sigma * q;
      r = sigma * r + q;
      p = p_next;
      q = q_next;
      sig_pow *= sigma;
      inv_fact /= S(n + 2);
    }
    return w;
  }
  if (theta_sq < S(small_angle_sq<S>())) {
    // θ → 0 with |σ| ≳ 1: b = g₁ − θ²g₃/6, c = g₂/2 − θ²g₄/24 with gₖ = ∫₀¹ uᵏ e^{σu} du,
    // g₀ = (e^σ − 1)/σ, gₖ = (e^σ − k gₖ₋₁)/σ (stable for |σ| ≳ 1).
    const S es = exp(sigma);
    const S g0 = (es - S(1)) / sigma;
    const S g1 = (es - g0) / sigma;
    const S g2 = (es - S(2) * g1) / sigma;
    const S g3 = (es - S(3) * g2) / sigma;
    const S g4 = (es - S(4) * g3) / sigma;
    w.a = g0;
    w.b = g1 - theta_sq * g3 / S(6);
    w.c = S(0.5) * g2 - theta_sq * g4 / S(24);
    return w;
  }
  const S theta = sqrt(theta_sq);
  const S es = exp(sigma);
  const S st = sin(theta);
  const S ct = cos(theta);
  w.a = sim3_coeff_a(sigma);
  const S im = (es * (sigma * st - theta * ct) + theta) / r_sq;   // ∫₀¹ e^{σu} sin(θu) du
  const S re = (es * (sigma * ct + theta * st) - sigma) / r_sq;  // ∫₀¹ e^{σu} cos(θu) du
  w.b = im / theta;
  w.c = (w.a - re) / theta_sq;
  return w;
}

/// W(σ, φ) as a matrix.
template <typename S> inline Mat3<S> sim3_w_matrix(const S& sigma, const Vec3<S>& phi) {
  const Sim3WCoeffs<S> w = sim3_w_coeffs(sigma, phi.squaredNorm());
  const Mat3<S> f = SO3<S>::hat(phi);
  return w.a * Mat3<S>::Identity() + w.b * f + w.c * (f * f);
}

/// W⁻¹ = xI + y[φ]× + z[φ]×² with, using [φ]×³ = −θ²[φ]× and d = a − θ²c, D = d² + θ²b²:
/// x = 1/a, y = −b/D, z = (b² − cd)/(aD). D = |(e^z − 1)/z|² > 0 for θ < 2π.
template <typename S> inline Mat3<S> sim3_w_inverse_matrix(const S& sigma, const Vec3<S>& phi) {
  const S theta_sq = phi.squaredNorm();
  const Sim3WCoeffs<S> w = sim3_w_coeffs(sigma, theta_sq);
  const S d = w.a - theta_sq * w.c;
  const S den = d * d + theta_sq * w.b * w.b;
  const Mat3<S> f = SO3<S>::hat(phi);
  return Mat3<S>::Identity() / w.a - (w.b / den) * f + ((w.b * w.b - w.c * d) / (w.a * den)) * (f * f);
}

/// max |m_ij| of the value parts (for series stopping rules).
template <typename Derived> inline auto max_abs_value(const Eigen::MatrixBase<Derived>& m) {
  using std::abs;
  real_scalar_t<typename Derived::Scalar> out(0);
  for (Eigen::Index j = 0; j < m.cols(); ++j)
    for (Eigen::Index i = 0; i < m.rows(); ++i) {
      const auto v = abs(scalar_value(m(i, j)));
      if (v > out) out = v;
    }
  return out;
}

}  // namespace detail

/// Similarity transform S = (s, R, t) acting as S·p = sRp + t; right perturbation S·Exp(δ).
///
/// Tangent τ = [ρ; φ; σ] ∈ ℝ⁷ with Exp(τ) = (e^σ, Exp(φ), W(σ, φ) ρ). Invariant: s > 0.
/// Parameter block (Ceres, from_params/to_params): [qx qy qz qw tx ty tz s], i.e. the SE3 block followed by
/// the scale itself (not its log; 8 scalars, 7 dof).
template <typename S> class Sim3 {
 public:
  using Scalar = S;
  static constexpr int kDof = 7;
  static constexpr int kNumParams = 8;
  using Tangent = Vec7<S>;
  using Point = Vec3<S>;
  using Adjoint = Mat7<S>;
  using Jacobian = Mat7<S>;
  using Matrix = Mat4<S>;

  /// Identity.
  Sim3() : s_(S(1)), so3_(), t_(Vec3<S>::Zero()) {}
  Sim3(const S& s, const SO3<S>& r, const Vec3<S>& t) : s_(s), so3_(r), t_(t) { check_scale(); }
  /// R is projected onto SO(3) (see SO3::from_matrix).
  Sim3(const S& s, const Mat3<S>& r, const Vec3<S>& t) : s_(s), so3_(SO3<S>::from_matrix(r)), t_(t) {
    check_scale();
  }
  /// The rigid transform T as a similarity of scale 1.
  explicit Sim3(const SE3<S>& t_rigid) : s_(S(1)), so3_(t_rigid.so3()), t_(t_rigid.translation()) {}

  /// From a 4×4 matrix [sR t; 0 1]: s = ‖sR‖_F/√3, then R = (sR)/s projected onto SO(3).
  static Sim3 from_matrix(const Mat4<S>& m) {
    using std::sqrt;
    const Mat3<S> sr = m.template topLeftCorner<3, 3>();
    const S s = sqrt(sr.squaredNorm() / S(3));
    return Sim3(s, Mat3<S>(sr / s), Vec3<S>(m.template topRightCorner<3, 1>()));
  }
  /// View of a raw parameter block [qx qy qz qw tx ty tz s] (quaternion normalised on the way in).
  static Sim3 from_params(const S* q_xyzw_t_s) {
    return Sim3(q_xyzw_t_s[7], SO3<S>::from_params(q_xyzw_t_s), Vec3<S>(q_xyzw_t_s[4], q_xyzw_t_s[5], q_xyzw_t_s[6]));
  }
  /// Writes [qx qy qz qw tx ty tz s].
  void to_params(S* q_xyzw_t_s) const {
    so3_.to_params(q_xyzw_t_s);
    q_xyzw_t_s[4] = t_.x();
    q_xyzw_t_s[5] = t_.y();
    q_xyzw_t_s[6] = t_.z();
    q_xyzw_t_s[7] = s_;
  }

  /// d params(S·Exp(δ))/dδ at δ = 0 (8×7), for ceres::Manifold::PlusJacobian: q rows from φ (as SO3), t rows
  /// from ρ (sR), the s row from σ (s).
  [[nodiscard]] Mat<S, 8, 7> J_params_tangent() const {
    Mat<S, 8, 7> j = Mat<S, 8, 7>::Zero();
    j.template block<4, 3>(0, 3) = so3_.J_params_tangent();
    j.template block<3, 3>(4, 0) = s_ * so3_.matrix();
    j(7, 6) = s_;
    return j;
  }
  /// d Log(S⁻¹·from_params(p))/dp at p = params(S) (7×8), for ceres::Manifold::MinusJacobian.
  [[nodiscard]] Mat<S, 7, 8> J_tangent_params() const {
    Mat<S, 7, 8> j = Mat<S, 7, 8>::Zero();
    j.template block<3, 3>(0, 4) = so3_.matrix().transpose() / s_;
    j.template block<3, 4>(3, 0) = so3_.J_tangent_params();
    j(6, 7) = S(1) / s_;
    return j;
  }

  [[nodiscard]] const S& scale() const { return s_; }
  [[nodiscard]] const SO3<S>& so3() const { return so3_; }
  SO3<S>& so3() { return so3_; }
  [[nodiscard]] const Vec3<S>& translation() const { return t_; }
  Vec3<S>& translation() { return t_; }
  [[nodiscard]] Mat3<S> rotation_matrix() const { return so3_.matrix(); }
  [[nodiscard]] const Eigen::Quaternion<S>& quaternion() const { return so3_.quaternion(); }
  /// 4×4 matrix [sR t; 0 1].
  [[nodiscard]] Mat4<S> matrix() const {
    Mat4<S> m = Mat4<S>::Identity();
    m.template topLeftCorner<3, 3>() = s_ * so3_.matrix();
    m.template topRightCorner<3, 1>() = t_;
    return m;
  }
  /// 3×4 matrix [sR t].
  [[nodiscard]] Mat<S, 3, 4> matrix3x4() const { return matrix().template topRows<3>(); }

  /// Exp([ρ; φ; σ]) = (e^σ, Exp(φ), W(σ, φ) ρ). @param[out] J_exp_tangent optional 7×7, Jr(τ).
  template <typename JExp = std::nullptr_t> static Sim3 exp(const Tangent& tau, JExp J_exp_tangent = nullptr) {
    using std::exp;
    const Vec3<S> rho = tau.template head<3>();
    const Vec3<S> phi = tau.template segment<3>(3);
    const S sigma = tau(6);
    if constexpr (detail::kWantJacobian<JExp>) *J_exp_tangent = right_jacobian(tau);
    return Sim3(exp(sigma), SO3<S>::exp(phi), Vec3<S>(detail::sim3_w_matrix(sigma, phi) * rho), kNoCheck);
  }

  /// Log(S) = [W⁻¹(σ, φ) t; φ; σ] with φ = Log(R), σ = log s. @param[out] J_log_x optional 7×7, Jr⁻¹(Log S).
  template <typename JLog = std::nullptr_t> [[nodiscard]] Tangent log(JLog J_log_x = nullptr) const {
    using std::log;
    const Vec3<S> phi = so3_.log();
    const S sigma = log(s_);
    Tangent tau;
    tau.template head<3>() = detail::sim3_w_inverse_matrix(sigma, phi) * t_;
    tau.template segment<3>(3) = phi;
    tau(6) = sigma;
    if constexpr (detail::kWantJacobian<JLog>) *J_log_x = right_jacobian_inverse(tau);
    return tau;
  }

  /// S⁻¹ = (1/s, Rᵀ, −Rᵀt/s). @param[out] J_inv_x optional 7×7, −Ad_S ([Solà] eq. 62).
  template <typename JInv = std::nullptr_t> [[nodiscard]] Sim3 inverse(JInv J_inv_x = nullptr) const {
    if constexpr (detail::kWantJacobian<JInv>) *J_inv_x = -adjoint();
    const SO3<S> r_inv = so3_.inverse();
    const S s_inv = S(1) / s_;
    return Sim3(s_inv, r_inv, Vec3<S>(-s_inv * (r_inv * t_)), kNoCheck);
  }

  /// this·b = (s_a s_b, R_a R_b, s_a R_a t_b + t_a). @param[out] J_out_a optional, Ad_b⁻¹;
  /// @param[out] J_out_b optional, I ([Solà] eqs. 63–64).
  template <typename JA = std::nullptr_t, typename JB = std::nullptr_t>
  [[nodiscard]] Sim3 compose(const Sim3& b, JA J_out_a = nullptr, JB J_out_b = nullptr) const {
    if constexpr (detail::kWantJacobian<JA>) *J_out_a = b.inverse().adjoint();
    if constexpr (detail::kWantJacobian<JB>) *J_out_b = Mat7<S>::Identity();
    return Sim3(s_ * b.s_, so3_ * b.so3_, Vec3<S>(s_ * (so3_ * b.t_) + t_), kNoCheck);
  }

  /// S·p = sRp + t. @param[out] J_out_x optional 3×7, [sR, −sR[p]×, sRp]; @param[out] J_out_p optional 3×3, sR.
  template <typename Derived, typename JX = std::nullptr_t, typename JP = std::nullptr_t>
  [[nodiscard]] Point act(const Eigen::MatrixBase<Derived>& p, JX J_out_x = nullptr, JP J_out_p = nullptr) const {
    static_assert(Derived::RowsAtCompileTime == 3 && Derived::ColsAtCompileTime == 1, "act expects a 3-vector");
    const Point pp = p.template cast<S>();
    const Point srp = s_ * (so3_ * pp);
    if constexpr (detail::kWantJacobian<JX> || detail::kWantJacobian<JP>) {
      const Mat3<S> sr = s_ * so3_.matrix();
      if constexpr (detail::kWantJacobian<JX>) {
        J_out_x->template leftCols<3>() = sr;
        J_out_x->template middleCols<3>(3) = -sr * SO3<S>::hat(pp);
        J_out_x->col(6) = srp;
      }
      if constexpr (detail::kWantJacobian<JP>) *J_out_p = sr;
    }
    return srp + t_;
  }

  [[nodiscard]] Sim3 operator*(const Sim3& b) const { return compose(b); }
  template <typename Derived> [[nodiscard]] Point operator*(const Eigen::MatrixBase<Derived>& p) const {
    return act(p);
  }

  /// Ad_S = [sR, [t]×R, −t; 0, R, 0; 0, 0, 1], so that S·Exp(δ) = Exp(Ad_S δ)·S (from S·δ^·S⁻¹).
  [[nodiscard]] Adjoint adjoint() const {
    const Mat3<S> r = so3_.matrix();
    Adjoint ad = Adjoint::Zero();
    ad.template block<3, 3>(0, 0) = s_ * r;
    ad.template block<3, 3>(0, 3) = SO3<S>::hat(t_) * r;
    ad.template block<3, 1>(0, 6) = -t_;
    ad.template block<3, 3>(3, 3) = r;
    ad(6, 6) = S(1);
    return ad;
  }

  /// τ^ = [[φ]× + σI, ρ; 0, 0] (4×4).
  static Mat4<S> hat(const Tangent& tau) {
    Mat4<S> m = Mat4<S>::Zero();
    m.template topLeftCorner<3, 3>() =
        SO3<S>::hat(tau.template segment<3>(3)) + tau(6) * Mat3<S>::Identity();
    m.template topRightCorner<3, 1>() = tau.template head<3>();
    return m;
  }
  static Tangent vee(const Mat4<S>& m) {
    Tangent tau;
    tau.template head<3>() = m.template topRightCorner<3, 1>();
    tau.template segment<3>(3) = SO3<S>::vee(m.template topLeftCorner<3, 3>());
    tau(6) = m.template topLeftCorner<3, 3>().trace() / S(3);
    return tau;
  }

  /// ad_τ = [[φ]× + σI, [ρ]×, −ρ; 0, [φ]×, 0; 0, 0, 0]: vee([τ^, δ^]) = ad_τ δ.
  static Adjoint small_adjoint(const Tangent& tau) {
    const Vec3<S> rho = tau.template head<3>();
    const Mat3<S> f = SO3<S>::hat(tau.template segment<3>(3));
    Adjoint ad = Adjoint::Zero();
    ad.template block<3, 3>(0, 0) = f + tau(6) * Mat3<S>::Identity();
    ad.template block<3, 3>(0, 3) = SO3<S>::hat(rho);
    ad.template block<3, 1>(0, 6) = -rho;
    ad.template block<3, 3>(3, 3) = f;
    return ad;
  }

  /// Jr(τ) = Σₖ (−ad_τ)ᵏ/(k+1)! ([Solà] eq. 76 with Ad = exp(ad)), summed until the terms fall below ε.
  /// No closed form is used here for the coupling blocks (the diagonal blocks equal W(−σ, −φ), Jr(φ), 1);
  /// the series is accurate for |σ| + θ up to about 10 and slows down (up to 60 terms) beyond.
  static Jacobian right_jacobian(const Tangent& tau) {
    using R = detail::real_scalar_t<S>;
    constexpr int kMaxTerms = 60;
    const Adjoint minus_ad = -small_adjoint(tau);
    Jacobian sum = Jacobian::Identity();
    Jacobian term = Jacobian::Identity();
    for (int k = 1; k < kMaxTerms; ++k) {
      term = (term * minus_ad) / S(k + 1);
      sum += term;
      if (detail::max_abs_value(term) <= std::numeric_limits<R>::epsilon() * detail::max_abs_value(sum)) break;
    }
    return sum;
  }
  /// Jr⁻¹(τ) by block-triangular inversion of Jr = [A, B; 0, D]: A⁻¹ = W⁻¹(−σ, −φ) and D⁻¹ = diag(Jr⁻¹(φ), 1)
  /// in closed form, −A⁻¹BD⁻¹ from the series B.
  static Jacobian right_jacobian_inverse(const Tangent& tau) {
    const Vec3<S> phi = tau.template segment<3>(3);
    const Jacobian jr = right_jacobian(tau);
    const Mat3<S> a_inv = detail::sim3_w_inverse_matrix<S>(-tau(6), Vec3<S>(-phi));
    Mat4<S> d_inv = Mat4<S>::Identity();
    d_inv.template topLeftCorner<3, 3>() = SO3<S>::right_jacobian_inverse(phi);
    Jacobian j = Jacobian::Zero();
    j.template block<3, 3>(0, 0) = a_inv;
    j.template block<3, 4>(0, 3) = -a_inv * jr.template block<3, 4>(0, 3) * d_inv;
    j.template block<4, 4>(3, 3) = d_inv;
    return j;
  }

  /// Jl(τ) = Jr(−τ) ([Solà] eq. 145 in general form).
  static Jacobian left_jacobian(const Tangent& tau) { return right_jacobian(-tau); }
  static Jacobian left_jacobian_inverse(const Tangent& tau) { return right_jacobian_inverse(-tau); }

  template <typename T> [[nodiscard]] Sim3<T> cast() const {
    return Sim3<T>(T(s_), so3_.template cast<T>(), t_.template cast<T>());
  }

 private:
  struct NoCheck {};
  static constexpr NoCheck kNoCheck{};
  Sim3(const S& s, const SO3<S>& r, const Vec3<S>& t, NoCheck) : s_(s), so3_(r), t_(t) {}
  void check_scale() const { FLOWSLAM_ASSERT(detail::scalar_value(s_) > 0, "Sim3 scale must be positive"); }

  S s_;
  SO3<S> so3_;
  Vec3<S> t_;
};

using Sim3d = Sim3<double>;
using Sim3f = Sim3<float>;

static_assert(LieGroup<Sim3d>);
static_assert(LieGroup<Sim3f>);

FLOWSLAM_END_NAMESPACE
