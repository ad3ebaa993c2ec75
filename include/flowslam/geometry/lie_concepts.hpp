// SPDX-License-Identifier: BSD-3-Clause
// flowslam/geometry: the LieGroup concept, generic Lie-group helpers and the scalar traits they share.
//
// Conventions (Solà, Deray, Atchuthan 2018, "A micro Lie theory for state estimation in robotics",
// arXiv:1812.01537, cited below as [Solà]):
// - Right perturbations: X ⊕ δ = X · Exp(δ), Y ⊖ X = Log(X⁻¹ · Y)   ([Solà] eqs. 25–26).
// - Jacobians are "right" Jacobians, J_out_in = d(out ⊖ out₀)/d(in ⊕ δ) at δ = 0 ([Solà] eq. 41), named
//   J_<out>_<in>: e.g. J_out_x of `X.act(p)` w.r.t. X, J_exp_tangent = Jr(τ).
// - Optional Jacobian outputs follow basalt: a template parameter defaulting to std::nullptr_t and a
//   pointer argument defaulting to nullptr, tested with `if constexpr`, so an omitted Jacobian costs
//   nothing. Pass the address of any writable Eigen matrix of the right size (`&J`).
#pragma once

#include <cmath>
#include <concepts>
#include <cstddef>
#include <limits>
#include <type_traits>

#include <Eigen/Core>

#include "flowslam/core/types.hpp"

FLOWSLAM_BEGIN_NAMESPACE

namespace detail {

/// The floating-point type under a scalar: S itself for float/double, `S::Scalar` for ceres::Jet-like types.
template <typename S> struct RealScalar {
  using type = S;
};
template <typename S>
  requires(!std::is_floating_point_v<S> && requires { typename S::Scalar; })
struct RealScalar<S> {
  using type = typename S::Scalar;
};
template <typename S> using real_scalar_t = typename RealScalar<S>::type;

/// The value part of a scalar (x for float/double, x.a for a ceres::Jet); used for branch decisions only.
template <typename S> inline real_scalar_t<S> scalar_value(const S& x) {
  if constexpr (std::is_floating_point_v<S>) {
    return x;
  } else {
    return x.a;
  }
}

/// Below this squared angle exp/log switch to their Taylor series: sqrt(ε) of the real type, where the series
/// truncated after the θ⁴ term are exact to ε. The series keep Jet derivatives finite at θ = 0 (no sqrt(0),
/// no 0/0); the closed forms used above it have no cancellation.
template <typename S> inline real_scalar_t<S> small_angle_sq() {
  using R = real_scalar_t<S>;
  return std::sqrt(std::numeric_limits<R>::epsilon());
}

/// True when an optional Jacobian argument was passed (basalt-style optional outputs).
template <typename J> inline constexpr bool kWantJacobian = !std::is_same_v<std::decay_t<J>, std::nullptr_t>;

}  // namespace detail

/// A matrix Lie group in the flowslam style (the contract that SO3, SE3 and Sim3 satisfy).
///
/// Requires the types Scalar, Tangent (a kDof vector), Point (the acted-on vector), Adjoint (kDof×kDof),
/// and exp/log/inverse/compose/act/adjoint/hat/vee. Semantic requirements checked by the test-suite, not by
/// the concept: exp(log(X)) = X, X·Exp(δ) = Exp(Ad_X δ)·X, every Jacobian consistent with central differences.
template <typename G>
concept LieGroup = requires(const G& x, const typename G::Tangent& tau, const typename G::Point& p) {
  typename G::Scalar;
  typename G::Tangent;
  typename G::Point;
  typename G::Adjoint;
  requires std::same_as<std::remove_cv_t<decltype(G::kDof)>, int>;
  requires G::Tangent::RowsAtCompileTime == G::kDof;
  { G() } -> std::same_as<G>;
  { G::exp(tau) } -> std::same_as<G>;
  { x.log() } -> std::same_as<typename G::Tangent>;
  { x.inverse() } -> std::same_as<G>;
  { x.compose(x) } -> std::same_as<G>;
  { x * x } -> std::same_as<G>;
  { x.act(p) } -> std::same_as<typename G::Point>;
  { x * p } -> std::same_as<typename G::Point>;
  { x.adjoint() } -> std::same_as<typename G::Adjoint>;
  { G::vee(G::hat(tau)) } -> std::same_as<typename G::Tangent>;
};

/// Right-plus X ⊕ δ = X · Exp(δ) ([Solà] eq. 25).
template <LieGroup G> inline G rplus(const G& x, const typename G::Tangent& delta) { return x * G::exp(delta); }

/// Right-minus Y ⊖ X = Log(X⁻¹ · Y) ([Solà] eq. 26).
template <LieGroup G> inline typename G::Tangent rminus(const G& y, const G& x) { return (x.inverse() * y).log(); }

/// Geodesic interpolation a · Exp(t · Log(a⁻¹ b)): t = 0 gives a, t = 1 gives b (the shorter way round).
template <LieGroup G> inline G interpolate(const G& a, const G& b, const typename G::Scalar& t) {
  return a * G::exp(t * (a.inverse() * b).log());
}

FLOWSLAM_END_NAMESPACE
