// SPDX-License-Identifier: BSD-3-Clause
// Tests of SO3: group properties in float/double/Jet, Jacobians against central differences and Jets,
// the small-angle and near-π regimes, projection of non-orthogonal matrices.
#include <cmath>
#include <vector>

#include <catch2/catch.hpp>

#include "flowslam/geometry/so3.hpp"
#include "flowslam/testing/numeric_jacobian.hpp"
#include "test_support.hpp"

using flowslam::SO3;
using flowslam::SO3d;
using flowslam::Vec3;
using lie_test::max_diff;
using lie_test::group_diff;
using lie_test::Jet;

namespace {

constexpr double kPi = 3.14159265358979323846;

/// Unit axis times angle.
Eigen::Vector3d axis_angle(const Eigen::Vector3d& axis, double angle) { return axis.normalized() * angle; }

/// Rotation vectors covering zero, tiny angles, both sides of the small-angle switch of double (θ² = √ε,
/// θ ≈ 1.22e-4) and of float (θ ≈ 1.86e-2), generic angles and angles close to π.
std::vector<Eigen::Vector3d> so3_samples(bool include_near_pi_tight) {
  const Eigen::Vector3d axis(0.3, -0.5, 0.8);
  std::vector<Eigen::Vector3d> out = {Eigen::Vector3d::Zero(),
                                      axis_angle(axis, 1e-9),
                                      axis_angle(axis, 1.2e-4),
                                      axis_angle(axis, 1.25e-4),
                                      axis_angle(axis, 1.8e-2),
                                      axis_angle(axis, 1.9e-2),
                                      axis_angle(axis, 0.1414),
                                      axis_angle(axis, 0.1415),
                                      axis_angle(axis, 0.7071),
                                      axis_angle(axis, 0.7072),
                                      axis_angle(Eigen::Vector3d::UnitX(), 0.7),
                                      axis_angle(axis, kPi - 1e-3)};
  if (include_near_pi_tight) out.push_back(axis_angle(axis, kPi - 1e-6));
  for (const auto& v : lie_test::random_vectors<3>(6, 1.5, 1u)) out.push_back(v);
  return out;
}

}  // namespace

TEMPLATE_TEST_CASE("SO3 group properties", "[lie][so3]", LIE_TEST_SCALARS) {
  lie_test::check_group_properties<SO3, TestType>(so3_samples(false));
}

TEMPLATE_TEST_CASE("SO3 log returns the shortest rotation and handles theta near pi", "[lie][so3]",
                   LIE_TEST_SCALARS) {
  using S = TestType;
  const double eps = lie_test::tol<S>();
  const Eigen::Vector3d axis = Eigen::Vector3d(1.0, 2.0, -0.5).normalized();
  // |ω| = π + 0.2 is the same rotation as −(π − 0.2)·axis.
  const auto r = SO3<S>::exp(lie_test::cast_vec<S, 3>(Eigen::Vector3d(axis * (kPi + 0.2))));
  const Vec3<S> w = r.log();
  CHECK(max_diff(w, Eigen::Vector3d(-axis * (kPi - 0.2))) < 50 * eps);
  // q and −q give the same log
  const SO3<S> r_neg(Eigen::Quaternion<S>(-r.quaternion().coeffs()));
  CHECK(max_diff(r_neg.log(), w) < 10 * eps);
  // exactly π (w = 0): |log| = π and exp(log) reproduces the rotation
  const SO3<S> half_turn(Eigen::Quaternion<S>(S(0), S(axis.x()), S(axis.y()), S(axis.z())));
  CHECK(std::abs(lie_test::val(half_turn.log().norm()) - kPi) < 10 * eps);
  CHECK(group_diff(SO3<S>::exp(half_turn.log()), half_turn) < 20 * eps);
  // half turns built from (slightly noisy) matrices: R = 2aaᵀ − I
  for (const auto& a : lie_test::random_vectors<3>(5, 1.0, 3u)) {
    const Eigen::Vector3d n = a.normalized();
    const Eigen::Matrix3d m = 2.0 * n * n.transpose() - Eigen::Matrix3d::Identity();
    const auto rm = SO3<S>::from_matrix(m.cast<S>());
    const Vec3<S> wm = rm.log();
    CHECK(std::abs(lie_test::val(wm.norm()) - kPi) < 100 * eps);
    CHECK(lie_test::val(wm.norm()) <= kPi + 10 * eps);
    CHECK(group_diff(SO3<S>::exp(wm), rm) < 100 * eps);
  }
}

TEMPLATE_TEST_CASE("SO3 basic API", "[lie][so3]", LIE_TEST_SCALARS) {
  using S = TestType;
  const double eps = lie_test::tol<S>();
  // constructor from a quaternion normalises
  const Eigen::Quaternion<S> q(S(2), S(0.4), S(-1), S(0.2));
  const SO3<S> r(q);
  CHECK(std::abs(lie_test::val(r.quaternion().norm()) - 1.0) < eps);
  CHECK(group_diff(SO3<S>(Eigen::Quaternion<S>(q.coeffs() * S(3))), r) < eps);
  // parameter block [qx qy qz qw]
  S params[4];
  r.to_params(params);
  CHECK(lie_test::val(params[3]) == Approx(lie_test::val(r.quaternion().w())));
  CHECK(lie_test::val(params[0]) == Approx(lie_test::val(r.quaternion().x())));
  // hat(a)·b = a × b
  const Vec3<S> a(S(0.1), S(-2), S(0.7));
  const Vec3<S> b(S(1.5), S(0.3), S(-0.4));
  CHECK(max_diff(SO3<S>::hat(a) * b, a.cross(b)) < eps);
  // rotation about z
  const auto rz = SO3<S>::exp(Vec3<S>(S(0), S(0), S(kPi / 2)));
  CHECK(max_diff(rz * Vec3<S>(S(1), S(0), S(0)), Eigen::Vector3d(0, 1, 0)) < 10 * eps);
  // interpolation about one axis, and the short way across ±π
  const auto r0 = SO3<S>::exp(Vec3<S>(S(0), S(0), S(0.2)));
  const auto r1 = SO3<S>::exp(Vec3<S>(S(0), S(0), S(1.0)));
  CHECK(max_diff(flowslam::interpolate(r0, r1, S(0.5)).log(), Eigen::Vector3d(0, 0, 0.6)) < 20 * eps);
  CHECK(max_diff(flowslam::interpolate(r0, r1, S(0.25)).log(), Eigen::Vector3d(0, 0, 0.4)) < 20 * eps);
  const auto ra = SO3<S>::exp(Vec3<S>(S(0), S(0), S(kPi - 0.1)));
  const auto rb = SO3<S>::exp(Vec3<S>(S(0), S(0), S(-kPi + 0.1)));
  const Vec3<S> w_mid = flowslam::interpolate(ra, rb, S(0.5)).log();
  CHECK(std::abs(lie_test::val(w_mid.norm()) - kPi) < 50 * eps);  // through π, not through 0
}

TEST_CASE("SO3 from_matrix projects slightly non-orthogonal matrices", "[lie][so3]") {
  for (const auto& w : lie_test::random_vectors<3>(5, 1.5, 5u)) {
    const SO3d r = SO3d::exp(w);
    const Eigen::Matrix3d noise = 1e-3 * Eigen::Matrix3d::Random();
    const Eigen::Matrix3d m = r.matrix() + noise;
    const SO3d p = SO3d::from_matrix(m);
    const Eigen::Matrix3d rp = p.matrix();
    CHECK((rp.transpose() * rp - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-12);
    CHECK(rp.determinant() == Approx(1.0));
    CHECK((rp - r.matrix()).cwiseAbs().maxCoeff() < 5e-3);
    // it is the nearest rotation: the symmetric part of Rᵀ M is what remains (polar decomposition M = R·P)
    const Eigen::Matrix3d pm = rp.transpose() * m;
    CHECK((pm - pm.transpose()).cwiseAbs().maxCoeff() < 1e-12);
    // an exact rotation comes back unchanged
    CHECK((SO3d::from_matrix(r.matrix()).matrix() - r.matrix()).cwiseAbs().maxCoeff() < 1e-14);
  }
  // a uniform scale is removed too
  const SO3d r = SO3d::exp(Eigen::Vector3d(0.3, 0.2, -0.1));
  CHECK((SO3d::from_matrix(1.01 * r.matrix()).matrix() - r.matrix()).cwiseAbs().maxCoeff() < 1e-14);
}

TEST_CASE("SO3 Jacobians match central differences", "[lie][so3][jacobian]") {
  lie_test::check_jacobians_numerically<SO3d>(so3_samples(false), 1e-8);
}

TEST_CASE("SO3 Jacobians match Jet autodiff, also at zero and at identity", "[lie][so3][jacobian][jet]") {
  lie_test::check_jacobians_with_jets<SO3>(so3_samples(true), 1e-9);
}

TEST_CASE("SO3 Jet derivatives of exp at zero and log at identity are finite and exact", "[lie][so3][jet]") {
  using Vj = Eigen::Matrix<Jet, 3, 1>;
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  // Exp(ω)·p: derivative −[p]× at ω = 0
  const Eigen::Vector3d p(1.0, -2.0, 0.5);
  const auto act = [&](const Vj& w) -> Vj { return SO3<Jet>::exp(w) * lie_test::cast_vec<Jet, 3>(p); };
  const Eigen::Matrix3d J_act = lie_test::jet_jacobian<3, 3>(act, zero);
  CHECK((J_act + SO3d::hat(p)).cwiseAbs().maxCoeff() < 1e-15);
  // quaternion vector part: dq_v/dω = I/2 at 0; log: d Log(q(v)) / dv = 2I at identity
  const auto qvec = [](const Vj& w) -> Vj { return SO3<Jet>::exp(w).quaternion().vec(); };
  CHECK((lie_test::jet_jacobian<3, 3>(qvec, zero) - 0.5 * Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() <
        1e-15);
  const auto log_of_vec = [](const Vj& v) -> Vj {
    return SO3<Jet>(Eigen::Quaternion<Jet>(Jet(1.0), v.x(), v.y(), v.z())).log();
  };
  const Eigen::Matrix3d J_log = lie_test::jet_jacobian<3, 3>(log_of_vec, zero);
  CHECK((J_log - 2.0 * Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-15);
  // Jr itself evaluated with Jets at 0: finite derivatives
  const auto jr_col = [](const Vj& w) -> Vj { return SO3<Jet>::right_jacobian(w).col(0); };
  Vj w0 = lie_test::cast_vec<Jet, 3>(zero);
  for (int i = 0; i < 3; ++i) w0(i).v(i) = 1.0;
  CHECK(lie_test::all_derivatives_finite(jr_col(w0)));
  CHECK(lie_test::all_derivatives_finite(act(w0)));
}

TEST_CASE("SO3 closed forms and Taylor branches agree at the switches", "[lie][so3]") {
  const Eigen::Vector3d axis = Eigen::Vector3d(0.2, 0.9, -0.4).normalized();
  // exp/log switch at θ² = √ε, Jacobian-coefficient switch at θ² = 0.02
  for (const double theta_switch : {std::sqrt(std::sqrt(std::numeric_limits<double>::epsilon())), std::sqrt(0.02)}) {
    INFO("theta_switch = " << theta_switch);
    const Eigen::Vector3d below = axis * theta_switch * (1 - 1e-14);
    const Eigen::Vector3d above = axis * theta_switch * (1 + 1e-14);
    // the two sides differ only by the 2e-14 relative change of θ (a wrong branch would show far above)
    CHECK((SO3d::right_jacobian(below) - SO3d::right_jacobian(above)).cwiseAbs().maxCoeff() < 1e-14);
    CHECK((SO3d::right_jacobian_inverse(below) - SO3d::right_jacobian_inverse(above)).cwiseAbs().maxCoeff() < 1e-14);
    CHECK((SO3d::exp(below).matrix() - SO3d::exp(above).matrix()).cwiseAbs().maxCoeff() < 1e-14);
    CHECK((SO3d::exp(below).log() - below).cwiseAbs().maxCoeff() < 3e-16 * theta_switch);
    CHECK((SO3d::exp(above).log() - above).cwiseAbs().maxCoeff() < 3e-16 * theta_switch);
  }
  // Jr⁻¹ stays finite and correct at θ = π, where (1 + cos θ)/(2θ sin θ) would be 0/0
  const Eigen::Vector3d w_pi = axis * kPi;
  const Eigen::Matrix3d jr_inv = SO3d::right_jacobian_inverse(w_pi);
  CHECK(jr_inv.allFinite());
  CHECK((jr_inv * SO3d::right_jacobian(w_pi) - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-14);
}
