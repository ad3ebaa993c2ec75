// SPDX-License-Identifier: BSD-3-Clause
// Shared helpers of the Lie-group tests: scalar types, tolerances, samples, Jet autodiff Jacobians.
#pragma once

#include <algorithm>
#include <cmath>
#include <random>
#include <type_traits>
#include <vector>

#include <catch2/catch.hpp>
#include <ceres/jet.h>

#include <Eigen/Core>

#include "flowslam/geometry/lie_concepts.hpp"
#include "flowslam/testing/numeric_jacobian.hpp"

namespace lie_test {

using Jet = ceres::Jet<double, 6>;

/// The scalar types every group is template-tested with (TEMPLATE_TEST_CASE argument list).
#define LIE_TEST_SCALARS float, double, lie_test::Jet

/// Value part of a scalar, as double.
template <typename S> double val(const S& x) { return static_cast<double>(flowslam::detail::scalar_value(x)); }

/// Value parts of a matrix, as doubles.
template <typename Derived> Eigen::MatrixXd vals(const Eigen::MatrixBase<Derived>& m) {
  Eigen::MatrixXd out(m.rows(), m.cols());
  for (Eigen::Index j = 0; j < m.cols(); ++j)
    for (Eigen::Index i = 0; i < m.rows(); ++i) out(i, j) = val(m(i, j));
  return out;
}

/// max |a − b| over the value parts.
template <typename A, typename B> double max_diff(const Eigen::MatrixBase<A>& a, const Eigen::MatrixBase<B>& b) {
  return (vals(a) - vals(b)).cwiseAbs().maxCoeff();
}

/// Distance between two group elements: max entry of the difference of their matrices.
template <typename G> double group_diff(const G& a, const G& b) { return max_diff(a.matrix(), b.matrix()); }

/// Round-off tolerance of a scalar type for quantities of order one.
template <typename S> double tol() { return std::is_same_v<S, float> ? 2e-5 : 1e-12; }

/// A tangent from double coefficients, in the scalar type S.
template <typename S, int N> Eigen::Matrix<S, N, 1> cast_vec(const Eigen::Matrix<double, N, 1>& v) {
  Eigen::Matrix<S, N, 1> out;
  for (int i = 0; i < N; ++i) out(i) = S(v(i));
  return out;
}

/// Deterministic random vectors with entries in [−scale, scale].
template <int N> std::vector<Eigen::Matrix<double, N, 1>> random_vectors(int count, double scale, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-scale, scale);
  std::vector<Eigen::Matrix<double, N, 1>> out(static_cast<std::size_t>(count));
  for (auto& v : out)
    for (int i = 0; i < N; ++i) v(i) = u(rng);
  return out;
}

/// Jacobian of g: ℝᴺ → ℝᴹ at x by forward-mode autodiff with ceres::Jet<double, 6>, six columns per pass.
/// g is a generic callable taking Eigen::Matrix<Jet, N, 1> and returning Eigen::Matrix<Jet, M, 1>.
template <int M, int N, typename Fn> Eigen::Matrix<double, M, N> jet_jacobian(Fn&& g, const Eigen::Matrix<double, N, 1>& x) {
  Eigen::Matrix<double, M, N> jac;
  for (int c0 = 0; c0 < N; c0 += 6) {
    Eigen::Matrix<Jet, N, 1> xj;
    for (int i = 0; i < N; ++i) {
      xj(i) = Jet(x(i));
      if (i >= c0 && i < c0 + 6) xj(i).v(i - c0) = 1.0;
    }
    const Eigen::Matrix<Jet, M, 1> y = g(xj);
    for (int k = 0; k < std::min(6, N - c0); ++k)
      for (int r = 0; r < M; ++r) jac(r, c0 + k) = y(r).v(k);
  }
  return jac;
}

/// Every derivative part of a Jet vector is finite.
template <typename Derived> bool all_derivatives_finite(const Eigen::MatrixBase<Derived>& y) {
  for (Eigen::Index i = 0; i < y.size(); ++i)
    if (!std::isfinite(y(i).a) || !y(i).v.allFinite()) return false;
  return true;
}

/// exp of a square matrix by its Taylor series (reference for the closed forms; fine for norms up to ~5).
template <typename Derived> Eigen::MatrixXd matrix_exp_series(const Eigen::MatrixBase<Derived>& a) {
  const Eigen::MatrixXd m = a;
  Eigen::MatrixXd sum = Eigen::MatrixXd::Identity(m.rows(), m.cols());
  Eigen::MatrixXd term = sum;
  for (int k = 1; k < 80; ++k) {
    term = term * m / double(k);
    sum += term;
  }
  return sum;
}

/// X·p through the matrix representation (3×3 for SO3, homogeneous 4×4 otherwise).
template <typename G> typename G::Point act_by_matrix(const G& x, const typename G::Point& p) {
  const typename G::Matrix m = x.matrix();
  if constexpr (G::Matrix::RowsAtCompileTime == 3) {
    return m * p;
  } else {
    return m.template topLeftCorner<3, 3>() * p + m.template topRightCorner<3, 1>();
  }
}

/// The algebraic properties every group must have, in scalar S, on the given tangent samples (double
/// coefficients; rotation angles below π so that log(exp(τ)) = τ).
template <template <typename> class GT, typename S>
void check_group_properties(const std::vector<typename GT<double>::Tangent>& taus) {
  using G = GT<S>;
  using Gd = GT<double>;
  constexpr int kDof = G::kDof;
  const double eps = tol<S>();
  const auto points = random_vectors<3>(static_cast<int>(taus.size()), 3.0, 7u);
  for (std::size_t i = 0; i < taus.size(); ++i) {
    INFO("sample " << i << ": tau = " << taus[i].transpose());
    const auto tau = cast_vec<S, kDof>(taus[i]);
    const auto tau2 = cast_vec<S, kDof>(taus[(i + 1) % taus.size()]);
    const auto tau3 = cast_vec<S, kDof>(taus[(i + 2) % taus.size()]);
    const G x = G::exp(tau);
    const G y = G::exp(tau2);
    const G z = G::exp(tau3);
    const typename G::Point p = cast_vec<S, 3>(points[i]);

    // exp/log round trips
    CHECK(max_diff(x.log(), tau) < 20 * eps);
    CHECK(group_diff(G::exp(x.log()), x) < 20 * eps);
    // group axioms and inverse
    CHECK(group_diff(x * G(), x) < eps);
    CHECK(group_diff(G() * x, x) < eps);
    CHECK(group_diff(x * x.inverse(), G()) < 20 * eps);
    CHECK(group_diff(x.inverse() * x, G()) < 20 * eps);
    CHECK(group_diff(x.inverse().inverse(), x) < 20 * eps);
    CHECK(group_diff((x * y) * z, x * (y * z)) < 50 * eps);
    CHECK(group_diff((x * y).inverse(), y.inverse() * x.inverse()) < 50 * eps);
    // adjoint identity X·Exp(δ) = Exp(Ad_X δ)·X
    const typename G::Tangent delta = S(0.3) * tau2;
    CHECK(group_diff(x * G::exp(delta), G::exp(typename G::Tangent(x.adjoint() * delta)) * x) < 50 * eps);
    // Ad of a product and of an inverse
    CHECK(max_diff((x * y).adjoint(), x.adjoint() * y.adjoint()) < 50 * eps);
    CHECK(max_diff(x.inverse().adjoint() * x.adjoint(), Eigen::MatrixXd::Identity(kDof, kDof)) < 50 * eps);
    // matrix() is consistent with act, compose, inverse; hat/vee; exp(τ) = expm(τ^)
    CHECK(max_diff(x * p, act_by_matrix(x, p)) < 20 * eps);
    CHECK(max_diff(x.act(p), x * p) == 0.0);
    CHECK(max_diff((x * y).matrix(), x.matrix() * y.matrix()) < 50 * eps);
    CHECK(max_diff(x.inverse().matrix(), vals(x.matrix()).inverse()) < 50 * eps);
    CHECK(max_diff(x.inverse() * (x * p), p) < 50 * eps);
    CHECK(max_diff(G::vee(G::hat(tau)), tau) < eps);
    CHECK(max_diff(x.matrix(), matrix_exp_series(vals(G::hat(tau)))) < 20 * eps);
    // interpolation: endpoints and a midpoint that splits a⁻¹b into two equal halves
    CHECK(group_diff(interpolate(x, y, S(0)), x) < 20 * eps);
    CHECK(group_diff(interpolate(x, y, S(1)), y) < 100 * eps);
    const G mid = interpolate(x, y, S(0.5));
    CHECK(group_diff(x.inverse() * mid, mid.inverse() * y) < 100 * eps);
    // parameter block round trip and cast
    S params[G::kNumParams];
    x.to_params(params);
    CHECK(group_diff(G::from_params(params), x) < 10 * eps);
    const Gd xd = Gd::exp(taus[i]);
    CHECK(group_diff(xd.template cast<S>(), x) < 20 * eps);
    CHECK(group_diff(G::from_matrix(x.matrix()), x) < 20 * eps);
  }
}

/// Every analytic Jacobian of the group against central differences (double).
template <typename G> void check_jacobians_numerically(const std::vector<typename G::Tangent>& taus, double tolerance) {
  static_assert(std::is_same_v<typename G::Scalar, double>);
  using Tangent = typename G::Tangent;
  using Point = typename G::Point;
  constexpr int kDof = G::kDof;
  using MatDD = Eigen::Matrix<double, kDof, kDof>;
  using Mat3D = Eigen::Matrix<double, 3, kDof>;
  const auto points = random_vectors<3>(static_cast<int>(taus.size()), 3.0, 11u);
  for (std::size_t i = 0; i < taus.size(); ++i) {
    INFO("sample " << i << ": tau = " << taus[i].transpose());
    const Tangent& tau = taus[i];
    const G x = G::exp(tau);
    const G y = G::exp(taus[(i + 1) % taus.size()]);
    const Point p = points[i];

    MatDD J_exp_tangent;
    const G x_with_j = G::exp(tau, &J_exp_tangent);
    CHECK(flowslam::check_jacobian([](const Tangent& t) { return G::exp(t); }, tau, J_exp_tangent) < tolerance);
    MatDD J_log_x;
    const Tangent tau_log = x.log(&J_log_x);
    CHECK(flowslam::check_jacobian([](const G& g) { return g.log(); }, x, J_log_x) < tolerance);
    CHECK(max_diff(J_log_x * G::right_jacobian(tau_log), MatDD::Identity()) < tolerance);
    CHECK(max_diff(G::right_jacobian_inverse(tau), G::right_jacobian(tau).inverse()) < tolerance);
    // Jl(τ) = Ad_{Exp τ} Jr(τ) ([Solà] eq. 82) and Jl(τ) = Jr(−τ)
    CHECK(max_diff(G::left_jacobian(tau), x.adjoint() * G::right_jacobian(tau)) < tolerance);
    CHECK(max_diff(G::left_jacobian(tau), G::right_jacobian(typename G::Tangent(-tau))) < tolerance);
    MatDD J_inv_x;
    const G x_inv = x.inverse(&J_inv_x);
    CHECK(group_diff(x_inv, x.inverse()) == 0.0);
    CHECK(flowslam::check_jacobian([](const G& g) { return g.inverse(); }, x, J_inv_x) < tolerance);
    MatDD J_out_a;
    MatDD J_out_b;
    const G xy = x.compose(y, &J_out_a, &J_out_b);
    CHECK(group_diff(xy, x * y) == 0.0);
    CHECK(flowslam::check_jacobian([&](const G& g) { return g * y; }, x, J_out_a) < tolerance);
    CHECK(flowslam::check_jacobian([&](const G& g) { return x * g; }, y, J_out_b) < tolerance);
    Mat3D J_out_x;
    Eigen::Matrix3d J_out_p;
    const Point xp = x.act(p, &J_out_x, &J_out_p);
    CHECK(max_diff(xp, x * p) == 0.0);
    CHECK(flowslam::check_jacobian([&](const G& g) { return g * p; }, x, J_out_x) < tolerance);
    CHECK(flowslam::check_jacobian([&](const Point& q) { return x * q; }, p, J_out_p) < tolerance);
    // parameter-block Jacobians (what a ceres::Manifold needs)
    using Params = Eigen::Matrix<double, G::kNumParams, 1>;
    Params params;
    x.to_params(params.data());
    const auto params_of = [&](const Tangent& d) {
      Params out;
      (x * G::exp(d)).to_params(out.data());
      return out;
    };
    CHECK(flowslam::check_jacobian(params_of, Tangent::Zero().eval(), x.J_params_tangent()) < tolerance);
    const auto tangent_of = [&](const Params& q) { return (x.inverse() * G::from_params(q.data())).log(); };
    CHECK(flowslam::check_jacobian(tangent_of, params, x.J_tangent_params()) < tolerance);
    CHECK(max_diff(x.J_tangent_params() * x.J_params_tangent(), MatDD::Identity()) < 1e-14);
    // an optional Jacobian does not change the value
    CHECK(group_diff(x_with_j, x) == 0.0);
  }
}

/// The Jacobians of exp, log and act against Jet autodiff (the derivative parts must be finite and correct
/// also at τ = 0 and at the identity, where the closed forms would divide by zero).
template <template <typename> class GT> void check_jacobians_with_jets(const std::vector<typename GT<double>::Tangent>& taus,
                                                                     double tolerance) {
  using Gd = GT<double>;
  using Gj = GT<Jet>;
  constexpr int kDof = Gd::kDof;
  using TangentJ = typename Gj::Tangent;
  using MatDD = Eigen::Matrix<double, kDof, kDof>;
  const typename Gd::Tangent zero = Gd::Tangent::Zero();
  const Eigen::Vector3d p(0.4, -1.3, 2.1);
  for (std::size_t i = 0; i < taus.size(); ++i) {
    INFO("sample " << i << ": tau = " << taus[i].transpose());
    const typename Gd::Tangent& tau = taus[i];
    const Gj x = Gd::exp(tau).template cast<Jet>();
    // d Log(Exp(τ)⁻¹ Exp(τ + δ)) / dδ = Jr(τ), differentiating exp itself at τ
    const auto exp_fn = [&](const TangentJ& d) -> TangentJ {
      return (x.inverse() * Gj::exp(TangentJ(cast_vec<Jet, kDof>(tau) + d))).log();
    };
    const MatDD J_exp_ad = jet_jacobian<kDof, kDof>(exp_fn, zero);
    CHECK(max_diff(J_exp_ad, Gd::right_jacobian(tau)) < tolerance);
    // d Log(X·Exp(δ)) / dδ = Jr⁻¹(Log X)
    const auto log_fn = [&](const TangentJ& d) -> TangentJ { return (x * Gj::exp(d)).log(); };
    CHECK(max_diff(jet_jacobian<kDof, kDof>(log_fn, zero), Gd::right_jacobian_inverse(tau)) < tolerance);
    // d (X·Exp(δ))·p / dδ = J_out_x
    Eigen::Matrix<double, 3, kDof> J_out_x;
    const typename Gd::Point xp = Gd::exp(tau).act(p, &J_out_x);
    CHECK(max_diff(xp, x * cast_vec<Jet, 3>(Eigen::Vector3d(p))) < tolerance);
    const auto act_fn = [&](const TangentJ& d) -> Eigen::Matrix<Jet, 3, 1> {
      return (x * Gj::exp(d)) * cast_vec<Jet, 3>(Eigen::Vector3d(p));
    };
    CHECK(max_diff(jet_jacobian<3, kDof>(act_fn, zero), J_out_x) < tolerance);
    CHECK(max_diff(x * p, xp) < tolerance);  // a Jet group acts on a double point
    // Jets straight through exp at τ and through log at X: finite derivatives
    const auto exp_direct = [](const TangentJ& t) -> TangentJ { return Gj::exp(t).log(); };
    const MatDD J_round_trip = jet_jacobian<kDof, kDof>(exp_direct, tau);
    CHECK(J_round_trip.allFinite());
    CHECK(max_diff(J_round_trip, MatDD::Identity()) < tolerance);
  }
}

}  // namespace lie_test
