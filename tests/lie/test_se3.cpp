// SPDX-License-Identifier: BSD-3-Clause
// Tests of SE3: group properties in float/double/Jet, Jacobians against central differences, Jets and the
// series Σ(−ad)ᵏ/(k+1)!, constructors and the parameter-block layout.
#include <cmath>
#include <vector>

#include <catch2/catch.hpp>

#include "flowslam/geometry/se3.hpp"
#include "flowslam/testing/numeric_jacobian.hpp"
#include "test_support.hpp"

using flowslam::SE3;
using flowslam::SE3d;
using flowslam::SO3;
using flowslam::SO3d;
using flowslam::Vec3;
using flowslam::Vec6d;
using lie_test::group_diff;
using lie_test::max_diff;

namespace {

constexpr double kPi = 3.14159265358979323846;

Vec6d tangent(const Eigen::Vector3d& rho, const Eigen::Vector3d& phi) {
  Vec6d t;
  t << rho, phi;
  return t;
}

/// Tangents covering φ = 0 (with and without ρ), tiny φ, both sides of the small-angle switches of double
/// and float, generic values, and φ near π.
std::vector<Vec6d> se3_samples(bool include_near_pi_tight) {
  const Eigen::Vector3d rho(0.7, -1.4, 2.2);
  const Eigen::Vector3d axis = Eigen::Vector3d(-0.6, 0.2, 0.75).normalized();
  std::vector<Vec6d> out = {Vec6d::Zero(),
                            tangent(rho, Eigen::Vector3d::Zero()),
                            tangent(rho, axis * 1e-9),
                            tangent(rho, axis * 1.2e-4),
                            tangent(rho, axis * 1.25e-4),
                            tangent(rho, axis * 1.8e-2),
                            tangent(rho, axis * 1.9e-2),
                            tangent(rho, axis * 0.1414),
                            tangent(rho, axis * 0.1415),
                            tangent(rho, axis * 0.7071),
                            tangent(rho, axis * 0.7072),
                            tangent(-rho, axis * 0.8),
                            tangent(rho, axis * (kPi - 1e-3))};
  if (include_near_pi_tight) out.push_back(tangent(rho, axis * (kPi - 1e-6)));
  for (const auto& v : lie_test::random_vectors<6>(6, 1.5, 2u)) out.push_back(v);
  return out;
}

}  // namespace

TEMPLATE_TEST_CASE("SE3 group properties", "[lie][se3]", LIE_TEST_SCALARS) {
  lie_test::check_group_properties<SE3, TestType>(se3_samples(false));
}

TEMPLATE_TEST_CASE("SE3 constructors, accessors and parameter block", "[lie][se3]", LIE_TEST_SCALARS) {
  using S = TestType;
  const double eps = lie_test::tol<S>();
  const auto r = SO3<S>::exp(lie_test::cast_vec<S, 3>(Eigen::Vector3d(0.3, -0.2, 0.9)));
  const Vec3<S> t(S(1.5), S(-2), S(0.25));
  const SE3<S> a(r, t);
  CHECK(group_diff(SE3<S>(r.matrix(), t), a) < 10 * eps);
  CHECK(group_diff(SE3<S>(r.quaternion(), t), a) < eps);
  CHECK(group_diff(SE3<S>::from_matrix(a.matrix()), a) < 10 * eps);
  CHECK(max_diff(a.rotation_matrix(), r.matrix()) < eps);
  CHECK(max_diff(a.translation(), t) == 0.0);
  CHECK(max_diff(a.matrix3x4(), a.matrix().template topRows<3>()) == 0.0);
  CHECK(max_diff(a.matrix().row(3), Eigen::RowVector4d(0, 0, 0, 1)) == 0.0);
  // T·p = R p + t
  const Vec3<S> p(S(0.1), S(0.2), S(-3));
  CHECK(max_diff(a * p, r.matrix() * p + t) < 10 * eps);
  // layout [qx qy qz qw tx ty tz]
  S params[7];
  a.to_params(params);
  CHECK(lie_test::val(params[3]) == Approx(lie_test::val(r.quaternion().w())));
  CHECK(lie_test::val(params[4]) == 1.5);
  CHECK(lie_test::val(params[6]) == 0.25);
  CHECK(group_diff(SE3<S>::from_params(params), a) < eps);
  // exp of a pure translation is that translation; exp of a pure rotation has no translation
  Eigen::Matrix<S, 6, 1> tau = Eigen::Matrix<S, 6, 1>::Zero();
  tau.template head<3>() = t;
  CHECK(max_diff(SE3<S>::exp(tau).translation(), t) == 0.0);
  tau.setZero();
  tau(4) = S(0.4);
  CHECK(max_diff(SE3<S>::exp(tau).translation(), Eigen::Vector3d::Zero()) == 0.0);
  // mutable accessors
  SE3<S> b = a;
  b.translation() = Vec3<S>::Zero();
  CHECK(max_diff(b * p, r * p) < 10 * eps);
}

TEST_CASE("SE3 from a slightly non-orthogonal rotation matrix", "[lie][se3]") {
  const SO3d r = SO3d::exp(Eigen::Vector3d(0.5, 0.1, -0.3));
  const Eigen::Matrix3d m = r.matrix() + 1e-4 * Eigen::Matrix3d::Random();
  const SE3d t(m, Eigen::Vector3d(1, 2, 3));
  const Eigen::Matrix3d rt = t.rotation_matrix();
  CHECK((rt.transpose() * rt - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-12);
  CHECK((rt - r.matrix()).cwiseAbs().maxCoeff() < 5e-4);
}

TEST_CASE("SE3 Jacobians match central differences", "[lie][se3][jacobian]") {
  lie_test::check_jacobians_numerically<SE3d>(se3_samples(false), 1e-7);
}

TEST_CASE("SE3 Jacobians match Jet autodiff, also at zero and at identity", "[lie][se3][jacobian][jet]") {
  lie_test::check_jacobians_with_jets<SE3>(se3_samples(true), 1e-9);
}

TEST_CASE("SE3 closed-form Jr equals the series sum of (-ad)^k/(k+1)!", "[lie][se3][jacobian]") {
  for (const Vec6d& tau : se3_samples(true)) {
    INFO("tau = " << tau.transpose());
    const flowslam::Mat6d minus_ad = -SE3d::small_adjoint(tau);
    flowslam::Mat6d sum = flowslam::Mat6d::Identity();
    flowslam::Mat6d term = flowslam::Mat6d::Identity();
    for (int k = 1; k < 60; ++k) {
      term = term * minus_ad / double(k + 1);
      sum += term;
    }
    CHECK((SE3d::right_jacobian(tau) - sum).cwiseAbs().maxCoeff() < 1e-12);
    // Ad_{Exp τ} = exp(ad_τ)
    CHECK((SE3d::exp(tau).adjoint() - lie_test::matrix_exp_series(SE3d::small_adjoint(tau))).cwiseAbs().maxCoeff() <
          1e-11);
  }
}

TEST_CASE("SE3 small adjoint is the Lie bracket", "[lie][se3]") {
  const auto v = lie_test::random_vectors<6>(2, 1.0, 9u);
  const Eigen::Matrix4d a = SE3d::hat(v[0]);
  const Eigen::Matrix4d b = SE3d::hat(v[1]);
  const Eigen::Matrix4d bracket = a * b - b * a;
  CHECK((SE3d::vee(bracket) - SE3d::small_adjoint(v[0]) * v[1]).cwiseAbs().maxCoeff() < 1e-14);
}
