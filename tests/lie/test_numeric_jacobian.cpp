// SPDX-License-Identifier: BSD-3-Clause
// Tests of the numeric-Jacobian kit itself: vector, scalar, dynamic-size and Lie-group inputs and outputs,
// and that check_jacobian rejects a wrong Jacobian.
#include <cmath>
#include <limits>

#include <catch2/catch.hpp>

#include "flowslam/geometry/se3.hpp"
#include "flowslam/geometry/so3.hpp"
#include "flowslam/testing/numeric_jacobian.hpp"

using flowslam::check_jacobian;
using flowslam::numeric_jacobian;
using flowslam::SE3d;
using flowslam::SO3d;
using flowslam::SO3f;

TEST_CASE("numeric_jacobian of vector functions", "[lie][numeric_jacobian]") {
  Eigen::Matrix<double, 2, 3> a;
  a << 1, -2, 3, 0.5, 4, -1;
  const Eigen::Vector3d x(0.3, -0.7, 1.1);
  // linear map: exact up to rounding, fixed-size result
  const Eigen::Matrix<double, 2, 3> j_lin = numeric_jacobian([&](const Eigen::Vector3d& v) { return a * v; }, x);
  CHECK((j_lin - a).cwiseAbs().maxCoeff() < 1e-9);
  // nonlinear: f(v) = (sin v₀ · v₁, v₂²)
  const auto f = [](const Eigen::Vector3d& v) { return Eigen::Vector2d(std::sin(v(0)) * v(1), v(2) * v(2)); };
  Eigen::Matrix<double, 2, 3> j_f;
  j_f << std::cos(x(0)) * x(1), std::sin(x(0)), 0, 0, 0, 2 * x(2);
  CHECK(check_jacobian(f, x, j_f) < 1e-9);
  // a wrong Jacobian is caught, a mis-shaped one gives +∞
  Eigen::Matrix<double, 2, 3> j_wrong = j_f;
  j_wrong(1, 2) += 1e-3;
  CHECK(check_jacobian(f, x, j_wrong) > 5e-4);
  CHECK(check_jacobian(f, x, Eigen::Matrix3d::Identity()) == std::numeric_limits<double>::infinity());
  // scalar in, scalar out, and dynamic sizes
  const auto j_scalar = numeric_jacobian([](double t) { return t * t * t; }, 2.0);
  CHECK(j_scalar(0, 0) == Approx(12.0).epsilon(1e-9));
  const Eigen::VectorXd xd = x;
  const Eigen::MatrixXd j_dyn = numeric_jacobian([&](const Eigen::VectorXd& v) { return Eigen::VectorXd(a * v); }, xd);
  CHECK(j_dyn.rows() == 2);
  CHECK(j_dyn.cols() == 3);
  CHECK((j_dyn - a).cwiseAbs().maxCoeff() < 1e-9);
  // Eigen expressions as argument and result
  const Eigen::Matrix<double, 2, 3> j_expr =
      numeric_jacobian([&](const Eigen::Vector3d& v) { return a * v + Eigen::Vector2d::Ones(); }, 2.0 * x);
  CHECK((j_expr - a).cwiseAbs().maxCoeff() < 1e-9);
}

TEST_CASE("numeric_jacobian with Lie-group inputs and outputs", "[lie][numeric_jacobian]") {
  const SO3d r = SO3d::exp(Eigen::Vector3d(0.4, -0.3, 1.2));
  const Eigen::Vector3d p(1.0, 2.0, -0.5);
  // group in, vector out: d(R·Exp(δ)·p)/dδ = −R[p]×
  const Eigen::Matrix3d j_in = numeric_jacobian([&](const SO3d& g) { return g * p; }, r);
  CHECK((j_in + r.matrix() * SO3d::hat(p)).cwiseAbs().maxCoeff() < 1e-9);
  // vector in, group out: d Log(Exp(0)⁻¹ Exp(δ))/dδ = I
  const Eigen::Matrix3d j_out = numeric_jacobian([](const Eigen::Vector3d& w) { return SO3d::exp(w); },
                                                 Eigen::Vector3d::Zero().eval());
  CHECK((j_out - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-9);
  // group in, group out: J of the inverse is −Ad
  const SE3d t = SE3d::exp((flowslam::Vec6d() << 1, -2, 0.5, 0.3, 0.2, -0.4).finished());
  const flowslam::Mat6d j_inv = numeric_jacobian([](const SE3d& g) { return g.inverse(); }, t);
  CHECK((j_inv + t.adjoint()).cwiseAbs().maxCoeff() < 1e-8);
  CHECK(check_jacobian([](const SE3d& g) { return g.inverse(); }, t, flowslam::Mat6d(-t.adjoint())) < 1e-8);
  CHECK(check_jacobian([](const SE3d& g) { return g.inverse(); }, t, flowslam::Mat6d(t.adjoint())) > 0.1);
  // float works with its own default step
  const SO3f rf = r.cast<float>();
  const Eigen::Vector3f pf = p.cast<float>();
  Eigen::Matrix3f j_f;
  const Eigen::Vector3f rp = rf.act(pf, &j_f);
  CHECK(check_jacobian([&](const SO3f& g) { return g * pf; }, rf, j_f) < 1e-3f);
  CHECK((rp - rf * pf).norm() == 0.0f);
}
