// SPDX-License-Identifier: BSD-3-Clause
// Tests of Sim3: group law, properties in float/double/Jet, the W matrix in every σ/θ regime, Jacobians
// against central differences and Jets, consistency with SE3 at σ = 0.
#include <cmath>
#include <vector>

#include <catch2/catch.hpp>

#include "flowslam/geometry/se3.hpp"
#include "flowslam/geometry/sim3.hpp"
#include "flowslam/testing/numeric_jacobian.hpp"
#include "test_support.hpp"

using flowslam::Sim3;
using flowslam::Sim3d;
using flowslam::SE3d;
using flowslam::SO3;
using flowslam::SO3d;
using flowslam::Vec3;
using flowslam::Vec7;
using lie_test::group_diff;
using lie_test::max_diff;
using Vec7d = Vec7<double>;

namespace {

constexpr double kPi = 3.14159265358979323846;

Vec7d tangent(const Eigen::Vector3d& rho, const Eigen::Vector3d& phi, double sigma) {
  Vec7d t;
  t << rho, phi, sigma;
  return t;
}

/// Tangents covering σ and θ at zero, tiny, around the small-angle and |z| = 1 switches, generic, and θ near π.
std::vector<Vec7d> sim3_samples(bool include_near_pi_tight) {
  const Eigen::Vector3d rho(0.9, -0.4, 1.7);
  const Eigen::Vector3d axis = Eigen::Vector3d(0.5, 0.5, -0.7).normalized();
  std::vector<Vec7d> out = {Vec7d::Zero(),
                            tangent(rho, Eigen::Vector3d::Zero(), 0.0),
                            tangent(rho, Eigen::Vector3d::Zero(), 1e-9),
                            tangent(rho, axis * 1e-9, 0.0),
                            tangent(rho, axis * 1e-9, -1e-9),
                            tangent(rho, axis * 1.2e-4, 0.3),
                            tangent(rho, axis * 1.25e-4, 1.0),
                            tangent(rho, Eigen::Vector3d::Zero(), -1.3),
                            tangent(rho, axis * 1e-9, 1.2),
                            tangent(rho, axis * 0.6, 0.8),
                            tangent(rho, axis * 0.8, 0.6),
                            tangent(rho, axis * 1.9e-2, 0.0),
                            tangent(rho, axis * 0.1414, 0.1),
                            tangent(rho, axis * 0.1415, -0.1),
                            tangent(rho, axis * 2.0, 0.0),
                            tangent(rho, axis * 2.0, 1e-8),
                            tangent(-rho, axis * 1.5, -2.0),
                            tangent(rho, axis * (kPi - 1e-3), 0.4)};
  if (include_near_pi_tight) out.push_back(tangent(rho, axis * (kPi - 1e-6), -0.2));
  for (const auto& v : lie_test::random_vectors<7>(6, 1.2, 4u)) out.push_back(v);
  return out;
}

}  // namespace

TEST_CASE("SO3, SE3 and Sim3 model the LieGroup concept for every scalar", "[lie][concept]") {
  STATIC_REQUIRE(flowslam::LieGroup<flowslam::SO3<lie_test::Jet>>);
  STATIC_REQUIRE(flowslam::LieGroup<flowslam::SE3<lie_test::Jet>>);
  STATIC_REQUIRE(flowslam::LieGroup<flowslam::Sim3<lie_test::Jet>>);
  STATIC_REQUIRE(flowslam::LieGroup<flowslam::SE3f>);
  STATIC_REQUIRE(flowslam::LieGroup<Sim3d>);
  STATIC_REQUIRE_FALSE(flowslam::LieGroup<Eigen::Vector3d>);
  STATIC_REQUIRE_FALSE(flowslam::LieGroup<double>);
  STATIC_REQUIRE(Sim3d::kDof == 7);
  STATIC_REQUIRE(Sim3d::kNumParams == 8);
  STATIC_REQUIRE(SE3d::kNumParams == 7);
}

TEMPLATE_TEST_CASE("Sim3 group properties", "[lie][sim3]", LIE_TEST_SCALARS) {
  lie_test::check_group_properties<Sim3, TestType>(sim3_samples(false));
}

TEMPLATE_TEST_CASE("Sim3 group law, inverse, action and parameter block", "[lie][sim3]", LIE_TEST_SCALARS) {
  using S = TestType;
  const double eps = lie_test::tol<S>();
  const auto r1 = SO3<S>::exp(lie_test::cast_vec<S, 3>(Eigen::Vector3d(0.3, -0.2, 0.9)));
  const auto r2 = SO3<S>::exp(lie_test::cast_vec<S, 3>(Eigen::Vector3d(-1.0, 0.4, 0.1)));
  const Vec3<S> t1(S(1.5), S(-2), S(0.25));
  const Vec3<S> t2(S(-0.5), S(0.75), S(3));
  const Sim3<S> a(S(2.5), r1, t1);
  const Sim3<S> b(S(0.4), r2, t2);
  // (s₁, R₁, t₁)(s₂, R₂, t₂) = (s₁s₂, R₁R₂, s₁R₁t₂ + t₁)
  const Sim3<S> ab = a * b;
  CHECK(lie_test::val(ab.scale()) == Approx(1.0));
  CHECK(max_diff(ab.rotation_matrix(), r1.matrix() * r2.matrix()) < 10 * eps);
  CHECK(max_diff(ab.translation(), S(2.5) * (r1 * t2) + t1) < 10 * eps);
  // inverse (1/s, Rᵀ, −Rᵀt/s)
  const Sim3<S> ai = a.inverse();
  CHECK(lie_test::val(ai.scale()) == Approx(0.4));
  CHECK(max_diff(ai.translation(), -(r1.inverse() * t1) / S(2.5)) < 10 * eps);
  // action s R p + t
  const Vec3<S> p(S(0.1), S(0.2), S(-3));
  CHECK(max_diff(a * p, S(2.5) * (r1.matrix() * p) + t1) < 10 * eps);
  CHECK(max_diff(a.matrix3x4(), a.matrix().template topRows<3>()) == 0.0);
  // layout [qx qy qz qw tx ty tz s]
  S params[8];
  a.to_params(params);
  CHECK(lie_test::val(params[3]) == Approx(lie_test::val(r1.quaternion().w())));
  CHECK(lie_test::val(params[4]) == 1.5);
  CHECK(lie_test::val(params[7]) == 2.5);
  CHECK(group_diff(Sim3<S>::from_params(params), a) < eps);
  // from_matrix recovers the scale, also from a slightly non-orthogonal block
  CHECK(lie_test::val(Sim3<S>::from_matrix(a.matrix()).scale()) == Approx(2.5));
  CHECK(group_diff(Sim3<S>::from_matrix(a.matrix()), a) < 20 * eps);
  // a rigid transform is a similarity of scale 1
  const Sim3<S> rigid(flowslam::SE3<S>(r1, t1));
  CHECK(lie_test::val(rigid.scale()) == 1.0);
  CHECK(max_diff(rigid * p, r1 * p + t1) < 10 * eps);
  // exp of a pure log-scale is that scale and nothing else
  Eigen::Matrix<S, 7, 1> tau = Eigen::Matrix<S, 7, 1>::Zero();
  tau(6) = S(0.7);
  const Sim3<S> sc = Sim3<S>::exp(tau);
  CHECK(lie_test::val(sc.scale()) == Approx(std::exp(0.7)));
  CHECK(max_diff(sc.translation(), Eigen::Vector3d::Zero()) == 0.0);
  CHECK(lie_test::val(sc.log()(6)) == Approx(0.7));
}

TEST_CASE("Sim3 W matrix matches expm of the generator in every sigma/theta regime", "[lie][sim3]") {
  const Eigen::Vector3d axis = Eigen::Vector3d(0.3, -0.8, 0.5).normalized();
  const Eigen::Vector3d rho(0.4, 1.1, -0.9);
  const std::vector<double> sigmas = {0.0, 1e-12, -1e-7, 1e-4, 0.5, -0.9, 0.999, 1.001, -1.001, 2.0, -3.0};
  const std::vector<double> thetas = {0.0, 1e-10, 1e-5, 1.2e-4, 1.25e-4, 0.5, 0.99, 1.01, 2.0, 3.1};
  for (const double sigma : sigmas) {
    for (const double theta : thetas) {
      INFO("sigma = " << sigma << ", theta = " << theta);
      const Eigen::Vector3d phi = axis * theta;
      const Vec7d tau = tangent(rho, phi, sigma);
      const Eigen::MatrixXd ref = lie_test::matrix_exp_series(Sim3d::hat(tau));
      const Eigen::Matrix3d w = flowslam::detail::sim3_w_matrix(sigma, phi);
      CHECK((w * rho - ref.topRightCorner<3, 1>()).cwiseAbs().maxCoeff() < 1e-13);
      CHECK((Sim3d::exp(tau).matrix() - ref).cwiseAbs().maxCoeff() < 1e-13);
      const Eigen::Matrix3d w_inv = flowslam::detail::sim3_w_inverse_matrix(sigma, phi);
      CHECK((w_inv * w - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-13);
      CHECK((Sim3d::exp(tau).log() - tau).cwiseAbs().maxCoeff() < 1e-12);
    }
  }
}

TEST_CASE("Sim3 at sigma = 0 agrees with SE3", "[lie][sim3]") {
  for (const auto& v : lie_test::random_vectors<6>(5, 1.5, 6u)) {
    Vec7d tau = Vec7d::Zero();
    tau.head<6>() = v;
    const Sim3d s = Sim3d::exp(tau);
    const SE3d t = SE3d::exp(v);
    CHECK((s.matrix() - t.matrix()).cwiseAbs().maxCoeff() < 1e-14);
    CHECK((Sim3d(t).log() - tau).cwiseAbs().maxCoeff() < 1e-13);
    // the (ρ, φ) block of the Sim3 Jacobians is the SE3 one (SE3 is a subgroup)
    CHECK((Sim3d::right_jacobian(tau).topLeftCorner<6, 6>() - SE3d::right_jacobian(v)).cwiseAbs().maxCoeff() < 1e-13);
    CHECK((Sim3d::right_jacobian_inverse(tau).topLeftCorner<6, 6>() - SE3d::right_jacobian_inverse(v))
              .cwiseAbs()
              .maxCoeff() < 1e-13);
    CHECK((Sim3d(t).adjoint().topLeftCorner<6, 6>() - t.adjoint()).cwiseAbs().maxCoeff() < 1e-15);
  }
}

TEST_CASE("Sim3 Jr diagonal blocks have their closed forms", "[lie][sim3][jacobian]") {
  for (const Vec7d& tau : sim3_samples(true)) {
    INFO("tau = " << tau.transpose());
    const flowslam::Mat7<double> jr = Sim3d::right_jacobian(tau);
    const Eigen::Vector3d phi = tau.segment<3>(3);
    CHECK((jr.topLeftCorner<3, 3>() - flowslam::detail::sim3_w_matrix(-tau(6), Eigen::Vector3d(-phi)))
              .cwiseAbs()
              .maxCoeff() < 1e-12);
    CHECK((jr.block<3, 3>(3, 3) - SO3d::right_jacobian(phi)).cwiseAbs().maxCoeff() < 1e-12);
    CHECK(jr(6, 6) == 1.0);
    CHECK(jr.bottomLeftCorner<4, 3>().cwiseAbs().maxCoeff() == 0.0);
  }
}

TEST_CASE("Sim3 Jacobians match central differences", "[lie][sim3][jacobian]") {
  lie_test::check_jacobians_numerically<Sim3d>(sim3_samples(false), 1e-7);
}

TEST_CASE("Sim3 Jacobians match Jet autodiff, also at zero and at identity", "[lie][sim3][jacobian][jet]") {
  lie_test::check_jacobians_with_jets<Sim3>(sim3_samples(true), 1e-9);
}

TEST_CASE("Sim3 Jet derivative of W is finite at sigma = 0, theta = 0", "[lie][sim3][jet]") {
  // d(W(σ, φ)ρ)/d(σ, φ) at 0 by Jets against central differences of the double W.
  const Eigen::Vector3d rho(1.0, -2.0, 0.5);
  using V4j = Eigen::Matrix<lie_test::Jet, 4, 1>;
  using V3j = Eigen::Matrix<lie_test::Jet, 3, 1>;
  const auto w_rho = [&](const V4j& x) -> V3j {
    return flowslam::detail::sim3_w_matrix(x(3), V3j(x.head<3>())) * lie_test::cast_vec<lie_test::Jet, 3>(rho);
  };
  const Eigen::Vector4d zero = Eigen::Vector4d::Zero();
  const Eigen::Matrix<double, 3, 4> J_ad = lie_test::jet_jacobian<3, 4>(w_rho, zero);
  CHECK(J_ad.allFinite());
  const auto w_rho_d = [&](const Eigen::Vector4d& x) -> Eigen::Vector3d {
    return flowslam::detail::sim3_w_matrix(x(3), Eigen::Vector3d(x.head<3>())) * rho;
  };
  const Eigen::Matrix<double, 3, 4> J_num = flowslam::numeric_jacobian(w_rho_d, zero);
  CHECK((J_ad - J_num).cwiseAbs().maxCoeff() < 1e-8);
  // analytically W ≈ (1 + σ/2)I + ½[φ]×, so dWρ/dφ = −½[ρ]× and dWρ/dσ = ρ/2
  CHECK((J_ad.leftCols<3>() + 0.5 * SO3d::hat(rho)).cwiseAbs().maxCoeff() < 1e-15);
  CHECK((J_ad.col(3) - 0.5 * rho).cwiseAbs().maxCoeff() < 1e-15);
}
