// SPDX-License-Identifier: BSD-3-Clause
// flowslam/testing: central-difference Jacobians for vector and Lie-group functions (framework-agnostic).
//
// Inputs and outputs may each be a floating-point scalar, an Eigen column vector (fixed or dynamic size), or a
// LieGroup (SO3, SE3, Sim3, or a user's own model). Lie groups are perturbed on the right, X ⊕ δ = X·Exp(δ),
// and output differences are taken as Y ⊖ Y₀ = Log(Y₀⁻¹·Y), so the numeric Jacobians are directly comparable
// with the library's right Jacobians J_out_in (Solà et al. 2018, "A micro Lie theory", eq. 41).
//
//   const Mat3d J_num = numeric_jacobian([&](const SO3d& r) { return r * p; }, r);
//   const double err = check_jacobian([&](const SO3d& r) { return r * p; }, r, J_out_x);
#pragma once

#include <algorithm>
#include <cmath>
#include <concepts>
#include <limits>
#include <type_traits>
#include <utility>

#include <Eigen/Core>

#include "flowslam/geometry/lie_concepts.hpp"

FLOWSLAM_BEGIN_NAMESPACE

namespace detail {

/// An Eigen column vector (or column-vector expression).
template <typename T>
concept EigenColumnVector = std::derived_from<T, Eigen::MatrixBase<T>> && T::ColsAtCompileTime == 1;

/// The plain (evaluated) type of T: Eigen expressions become their PlainObject.
template <typename T> struct PlainType {
  using type = std::remove_cvref_t<T>;
};
template <typename T>
  requires EigenColumnVector<std::remove_cvref_t<T>>
struct PlainType<T> {
  using type = typename std::remove_cvref_t<T>::PlainObject;
};
template <typename T> using plain_t = typename PlainType<T>::type;

/// How a numeric-Jacobian argument or result is perturbed (plus) and differenced (minus).
template <typename T> struct PerturbationTraits;

template <typename T>
  requires std::is_floating_point_v<T>
struct PerturbationTraits<T> {
  using Real = T;
  static constexpr int kDim = 1;
  static Eigen::Index dim(const T& /*x*/) { return 1; }
  template <typename D> static T plus(const T& x, const Eigen::MatrixBase<D>& d) { return x + d(0); }
  static Eigen::Matrix<T, 1, 1> minus(const T& y, const T& x) {
    Eigen::Matrix<T, 1, 1> out;
    out(0) = y - x;
    return out;
  }
};

template <typename T>
  requires EigenColumnVector<T>
struct PerturbationTraits<T> {
  using Real = typename T::Scalar;
  static constexpr int kDim = T::RowsAtCompileTime;
  static Eigen::Index dim(const T& x) { return x.size(); }
  template <typename D> static T plus(const T& x, const Eigen::MatrixBase<D>& d) { return x + d; }
  static T minus(const T& y, const T& x) { return y - x; }
};

template <typename G>
  requires LieGroup<G>
struct PerturbationTraits<G> {
  using Real = typename G::Scalar;
  static constexpr int kDim = G::kDof;
  static Eigen::Index dim(const G& /*x*/) { return G::kDof; }
  template <typename D> static G plus(const G& x, const Eigen::MatrixBase<D>& d) {
    return x * G::exp(typename G::Tangent(d));
  }
  static typename G::Tangent minus(const G& y, const G& x) { return (x.inverse() * y).log(); }
};

/// Default central-difference step: about ε^(1/3) of the real type (balances truncation and rounding).
template <typename R> inline R default_step() {
  if constexpr (std::is_same_v<R, float>) {
    return R(1e-3);
  } else {
    return R(1e-6);
  }
}

}  // namespace detail

/// Central-difference Jacobian of y = f(x): column i is (f(x ⊕ h eᵢ) ⊖ f(x) − f(x ⊕ −h eᵢ) ⊖ f(x)) / 2h.
///
/// @param f callable taking the plain type of x; returns a scalar, an Eigen column vector or a LieGroup.
/// @param x evaluation point: a scalar, an Eigen column vector, or a LieGroup element.
/// @param h step (the same for every coordinate); defaults to 1e-6 for double, 1e-3 for float.
/// @return the dim(y)×dim(x) Jacobian in x's real scalar type (fixed-size when both sizes are).
template <typename F, typename X>
auto numeric_jacobian(F&& f, const X& x,
                      typename detail::PerturbationTraits<detail::plain_t<X>>::Real h =
                          detail::default_step<typename detail::PerturbationTraits<detail::plain_t<X>>::Real>()) {
  using XP = detail::plain_t<X>;
  using XT = detail::PerturbationTraits<XP>;
  using YP = detail::plain_t<std::invoke_result_t<F&, const XP&>>;
  using YT = detail::PerturbationTraits<YP>;
  using R = typename XT::Real;
  const XP x0 = x;
  const YP y0 = f(x0);
  const Eigen::Index n = XT::dim(x0);
  const Eigen::Index m = YT::dim(y0);
  Eigen::Matrix<R, YT::kDim, XT::kDim> jac(m, n);
  Eigen::Matrix<R, XT::kDim, 1> delta(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    delta.setZero();
    delta(i) = h;
    const YP y_plus = f(XT::plus(x0, delta));
    delta(i) = -h;
    const YP y_minus = f(XT::plus(x0, delta));
    jac.col(i) = (YT::minus(y_plus, y0) - YT::minus(y_minus, y0)) / (R(2) * h);
  }
  return jac;
}

/// Largest absolute entry of J_analytic − numeric_jacobian(f, x, h); +∞ when the shapes differ or an entry is
/// not finite, so a broken Jacobian can never pass.
template <typename F, typename X, typename DerivedJ>
auto check_jacobian(F&& f, const X& x, const Eigen::MatrixBase<DerivedJ>& J_analytic,
                    typename detail::PerturbationTraits<detail::plain_t<X>>::Real h =
                        detail::default_step<typename detail::PerturbationTraits<detail::plain_t<X>>::Real>()) {
  using R = typename detail::PerturbationTraits<detail::plain_t<X>>::Real;
  const auto J_numeric = numeric_jacobian(std::forward<F>(f), x, h);
  if (J_numeric.rows() != J_analytic.rows() || J_numeric.cols() != J_analytic.cols())
    return std::numeric_limits<R>::infinity();
  R err(0);
  for (Eigen::Index j = 0; j < J_numeric.cols(); ++j)
    for (Eigen::Index i = 0; i < J_numeric.rows(); ++i) {
      const R e = std::abs(R(J_analytic(i, j)) - J_numeric(i, j));
      if (!std::isfinite(e)) return std::numeric_limits<R>::infinity();
      err = std::max(err, e);
    }
  return err;
}

FLOWSLAM_END_NAMESPACE
