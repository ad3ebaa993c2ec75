// SPDX-License-Identifier: BSD-3-Clause
// Tests of Sim3Manifold, the two-direction Sim3 projection costs (against AutoDiff and central differences, pinhole
// and Kannala–Brandt) and ORB-SLAM3's OptimizeSim3 schedule (optimize_sim3).
#include <cmath>
#include <random>
#include <vector>

// Ceres pulls in glog, whose CHECK macro would silently replace Catch2's: the Ceres headers come first, glog's
// CHECK is dropped, then Catch2 defines its own.
#include <ceres/autodiff_cost_function.h>

#include "flowslam/backend/ceres/sim3_alignment.hpp"
#include "flowslam/backend/ceres/sim3_manifold.hpp"
#undef CHECK
#include <catch2/catch.hpp>

#include "flowslam/geometry/camera/camera_variant.hpp"
#include "flowslam/geometry/camera/kannala_brandt.hpp"
#include "flowslam/geometry/camera/pinhole_radtan.hpp"
#include "flowslam/geometry/sim3.hpp"
#include "flowslam/geometry/sim3_solver.hpp"
#include "flowslam/testing/numeric_jacobian.hpp"
#include "sim3_scene.hpp"

using namespace flowslam;
using namespace flowslam::backend_test;

namespace {

using Vec8d = Eigen::Matrix<double, 8, 1>;
using Vec7d = Vec7<double>;
using RowMajor28 = Eigen::Matrix<double, 2, 8, Eigen::RowMajor>;

/// Wrong matches here land ≥ 25 px from the truth in image 1 (clear outliers for OptimizeSim3's χ² 10).
constexpr double kOutlierOffsetPx = 25.0;

Sim3d random_sim3(std::mt19937& rng, double angle, double dist, double log_scale) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  return Sim3d::exp((Vec7d() << dist * u(rng), dist * u(rng), dist * u(rng), angle * u(rng), angle * u(rng),
                     angle * u(rng), log_scale * u(rng))
                        .finished());
}

Vec8d params_of(const Sim3d& S) {
  Vec8d x;
  S.to_params(x.data());
  return x;
}

/// The same whitened residual written for Jets with Sim3<T> and camera.project<T>.
template <typename C> struct AutoDiffSim3Projection {
  const C* camera;
  bool forward;
  Vec3d point;
  Vec2d pixel;
  double sqrt_info;
  template <typename T> bool operator()(const T* x, T* residual) const {
    const Sim3<T> S12 = Sim3<T>::from_params(x);
    const Vec3<T> p = point.cast<T>();
    const Vec3<T> p_cam = forward ? Vec3<T>(S12 * p) : Vec3<T>(S12.inverse() * p);
    const Vec2<T> u = camera->template project<T>(p_cam);
    residual[0] = T(sqrt_info) * (u.x() - T(pixel.x()));
    residual[1] = T(sqrt_info) * (u.y() - T(pixel.y()));
    return true;
  }
};

}  // namespace

TEST_CASE("Sim3Manifold: Plus/Minus are consistent and match S·Exp(δ), Log(S⁻¹T)", "[backend][sim3][manifold]") {
  std::mt19937 rng(7);
  const Sim3Manifold manifold;
  CHECK(manifold.AmbientSize() == 8);
  CHECK(manifold.TangentSize() == 7);
  for (int trial = 0; trial < 50; ++trial) {
    const Sim3d X = random_sim3(rng, 2.5, 3.0, 1.0);
    const Vec7d delta = random_sim3(rng, 0.8, 0.5, 0.4).log();
    const Vec8d x = params_of(X);

    Vec8d x_plus = Vec8d::Zero();
    REQUIRE(manifold.Plus(x.data(), delta.data(), x_plus.data()));
    const Sim3d expected = X * Sim3d::exp(delta);
    CHECK((Sim3d::from_params(x_plus.data()).matrix() - expected.matrix()).cwiseAbs().maxCoeff() < 1e-11);
    CHECK(std::abs(x_plus.head<4>().norm() - 1.0) < 1e-14);

    Vec7d back = Vec7d::Zero();
    REQUIRE(manifold.Minus(x_plus.data(), x.data(), back.data()));
    CHECK((back - delta).cwiseAbs().maxCoeff() < 1e-10);

    const Vec7d zero = Vec7d::Zero();
    Vec8d x_same = Vec8d::Zero();
    REQUIRE(manifold.Plus(x.data(), zero.data(), x_same.data()));
    CHECK((x_same - x).cwiseAbs().maxCoeff() < 1e-15);
  }
}

TEST_CASE("Sim3Manifold: Plus/Minus Jacobians match central differences (free and fixed scale)",
          "[backend][sim3][manifold][jacobian]") {
  std::mt19937 rng(11);
  for (const bool fix_scale : {false, true}) {
    const Sim3Manifold manifold(fix_scale);
    const int dof = fix_scale ? 6 : 7;
    CHECK(manifold.TangentSize() == dof);
    for (int trial = 0; trial < 30; ++trial) {
      const Vec8d x = params_of(random_sim3(rng, 3.0, 2.0, 1.0));
      Eigen::Matrix<double, 8, Eigen::Dynamic, Eigen::RowMajor> J_plus(8, dof);
      REQUIRE(manifold.PlusJacobian(x.data(), J_plus.data()));
      const auto plus = [&](const Eigen::VectorXd& d) {
        Vec8d out;
        manifold.Plus(x.data(), d.data(), out.data());
        return out;
      };
      CHECK(check_jacobian(plus, Eigen::VectorXd::Zero(dof).eval(), Eigen::MatrixXd(J_plus)) < 1e-8);

      Eigen::Matrix<double, Eigen::Dynamic, 8, Eigen::RowMajor> J_minus(dof, 8);
      REQUIRE(manifold.MinusJacobian(x.data(), J_minus.data()));
      const auto minus = [&](const Vec8d& y) {
        Eigen::VectorXd out(dof);
        manifold.Minus(y.data(), x.data(), out.data());
        return out;
      };
      CHECK(check_jacobian(minus, x, Eigen::MatrixXd(J_minus)) < 1e-8);
      CHECK((Eigen::MatrixXd(J_minus) * Eigen::MatrixXd(J_plus) - Eigen::MatrixXd::Identity(dof, dof))
                .cwiseAbs()
                .maxCoeff() < 1e-12);
    }
    // With a fixed scale Plus keeps s bit for bit.
    const Sim3d X = random_sim3(rng, 1.0, 1.0, 1.0);
    const Vec8d x = params_of(X);
    const Vec7d delta = (Vec7d() << 0.1, -0.2, 0.3, 0.05, 0.02, -0.04, 0.5).finished();
    Vec8d out;
    manifold.Plus(x.data(), delta.data(), out.data());
    if (fix_scale) {
      CHECK(out(7) == x(7));
    } else {
      CHECK(std::abs(out(7) / x(7) - std::exp(0.5)) < 1e-12);
    }
  }
}

TEMPLATE_TEST_CASE("Sim3ProjectionCost: analytic Jacobians match AutoDiff and central differences",
                   "[backend][sim3][cost][jacobian]", PinholeRadtan, KannalaBrandt) {
  const TestType camera = example_camera<TestType>();
  const AnyCamera any_camera(camera);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Sim3Manifold manifold;
  int checked = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const bool forward = trial % 2 == 0;
    const Sim3d S12 = random_sim3(rng, 0.3, 0.3, 1.0);
    // A point that the projecting camera sees well.
    Vec3d p_cam;
    do {
      p_cam = Vec3d(0.7 * u(rng), 0.7 * u(rng), 1.0) * (3.0 + 2.0 * u(rng));
    } while (!in_image(camera, p_cam));
    const Vec3d point = forward ? Vec3d(S12.inverse() * p_cam) : Vec3d(S12 * p_cam);
    const Vec2d pixel = camera.template project<double>(p_cam) + Vec2d(3.0 * u(rng), 3.0 * u(rng));
    const double info = 1.0 / std::pow(1.2, 2 * (trial % 5));
    const Sim3ProjectionDirection dir = forward ? Sim3ProjectionDirection::forward : Sim3ProjectionDirection::inverse;

    Vec8d x = params_of(S12);
    if (trial % 4 == 3) x.head<4>() *= 1.3;  // a non-unit block: the costs normalise like from_params
    const double* params[1] = {x.data()};

    const Sim3ProjectionCost<TestType> cost(camera, dir, point, pixel, info);
    const Sim3ProjectionCost<AnyCamera> any_cost(any_camera, dir, point, pixel, info);
    ceres::AutoDiffCostFunction<AutoDiffSim3Projection<TestType>, 2, 8> autodiff(
        new AutoDiffSim3Projection<TestType>{&camera, forward, point, pixel, std::sqrt(info)});

    Vec2d r, r_any, r_ad, r_only;
    RowMajor28 J, J_any, J_ad;
    double* jac[1] = {J.data()};
    double* jac_any[1] = {J_any.data()};
    double* jac_ad[1] = {J_ad.data()};
    REQUIRE(cost.Evaluate(params, r.data(), jac));
    REQUIRE(any_cost.Evaluate(params, r_any.data(), jac_any));
    REQUIRE(autodiff.Evaluate(params, r_ad.data(), jac_ad));
    REQUIRE(cost.Evaluate(params, r_only.data(), nullptr));

    const double scale = 1.0 + J_ad.cwiseAbs().maxCoeff();
    CHECK((r - r_ad).cwiseAbs().maxCoeff() < 1e-9);
    CHECK((r_only - r).cwiseAbs().maxCoeff() < 1e-12);
    CHECK((r_any - r).cwiseAbs().maxCoeff() < 1e-12);
    CHECK((J - J_ad).cwiseAbs().maxCoeff() < 1e-9 * scale);
    CHECK((J_any - J).cwiseAbs().maxCoeff() < 1e-9 * scale);
    CHECK(std::abs(cost.chi2(x.data()) - r.squaredNorm()) < 1e-9 * (1.0 + r.squaredNorm()));

    // Central differences on the raw block.
    const auto residual_of_params = [&](const Vec8d& y) {
      const double* p[1] = {y.data()};
      Vec2d out;
      cost.Evaluate(p, out.data(), nullptr);
      return out;
    };
    CHECK(check_jacobian(residual_of_params, x, Mat<double, 2, 8>(J)) < 1e-5 * scale);

    // On the manifold: J · PlusJacobian = d r(S·Exp(δ))/dδ.
    if (trial % 4 != 3) {
      Eigen::Matrix<double, 8, 7, Eigen::RowMajor> J_plus;
      manifold.PlusJacobian(x.data(), J_plus.data());
      const auto residual_of_sim3 = [&](const Sim3d& S) { return residual_of_params(params_of(S)); };
      CHECK(check_jacobian(residual_of_sim3, S12, Mat<double, 2, 7>(J * J_plus)) < 1e-5 * scale);
    }
    ++checked;
  }
  CHECK(checked == 40);
}

TEMPLATE_TEST_CASE("optimize_sim3: converges from a perturbed S12 and rejects the outliers", "[backend][sim3][opt]",
                   PinholeRadtan, KannalaBrandt) {
  const TestType camera = example_camera<TestType>();
  for (const double scale : {0.6, 2.5}) {
    std::mt19937 rng(40 + static_cast<unsigned>(scale * 10));
    const Sim3d S12_true(scale, SO3d::exp(Vec3d(0.08, -0.12, 0.05)), Vec3d(0.25, -0.1, 0.15));
    const Scene scene = make_scene(rng, camera, camera, S12_true, 120, 0.25, 0.3, 0.001, kOutlierOffsetPx);

    // A start as rough as a minimal RANSAC model: 1.5° off, 5 cm, 4 % in scale.
    Sim3d S12 = S12_true * Sim3d::exp((Vec7d() << 0.03, -0.04, 0.02 * scale, 0.015, -0.02, 0.01, 0.04).finished());
    const Sim3AlignmentResult r = optimize_sim3(scene.matches, S12, camera, camera, Sim3AlignmentConfig{});
    INFO("scale " << scale);
    CHECK(r.inliers.size() == scene.matches.size());
    int true_inliers = 0, found = 0, wrong = 0;
    for (std::size_t i = 0; i < r.inliers.size(); ++i) {
      if (scene.is_inlier[i]) ++true_inliers;
      if (r.inliers[i] && scene.is_inlier[i]) ++found;
      if (r.inliers[i] && !scene.is_inlier[i]) ++wrong;
    }
    CHECK(true_inliers == 90);
    CHECK(wrong == 0);
    CHECK(found == true_inliers);
    CHECK(r.n_inliers == found);
    // Near the truth (the scale is weakly observed: a 0.3 m baseline at 2–6 m depth)...
    CHECK(rotation_error_deg(S12, S12_true) < 0.1);
    CHECK(std::abs(S12.scale() / scale - 1.0) < 0.01);
    CHECK((S12.translation() - S12_true.translation()).norm() < 0.01);
    // ...and at the least-squares optimum: started from the truth itself, it lands on the same S12.
    Sim3d S12_from_truth = S12_true;
    const Sim3AlignmentResult r_truth = optimize_sim3(scene.matches, S12_from_truth, camera, camera, {});
    CHECK(r_truth.inliers == r.inliers);
    CHECK(rotation_error_deg(S12, S12_from_truth) < 1e-3);
    CHECK(std::abs(S12.scale() / S12_from_truth.scale() - 1.0) < 1e-4);
    CHECK((S12.translation() - S12_from_truth.translation()).norm() < 1e-4);
  }
}

TEST_CASE("optimize_sim3: mixed cameras through AnyCamera, and fix_scale keeps the scale",
          "[backend][sim3][opt]") {
  const PinholeRadtan pinhole = euroc_camera();
  const KannalaBrandt fisheye = tumvi_camera();
  const AnyCamera camera1(pinhole);
  const AnyCamera camera2(fisheye);
  std::mt19937 rng(77);
  const Sim3d S12_true(1.0, SO3d::exp(Vec3d(-0.05, 0.1, 0.02)), Vec3d(-0.2, 0.05, 0.1));
  const Scene scene = make_scene(rng, pinhole, fisheye, S12_true, 80, 0.2, 0.3, 0.001, kOutlierOffsetPx);

  Sim3d S12 = S12_true * Sim3d::exp((Vec7d() << 0.02, 0.03, -0.02, -0.01, 0.015, 0.01, 0.0).finished());
  Sim3AlignmentConfig config;
  config.fix_scale = true;
  const Sim3AlignmentResult r = optimize_sim3(scene.matches, S12, camera1, camera2, config);
  CHECK(S12.scale() == 1.0);
  CHECK(r.n_inliers == 64);
  CHECK(rotation_error_deg(S12, S12_true) < 0.1);
  CHECK((S12.translation() - S12_true.translation()).norm() < 0.01);

  // The same start with the scale free moves it (but stays close: the truth has s = 1).
  Sim3d S12_free = S12_true * Sim3d::exp((Vec7d() << 0.02, 0.03, -0.02, -0.01, 0.015, 0.01, 0.0).finished());
  const Sim3AlignmentResult r_free = optimize_sim3(scene.matches, S12_free, camera1, camera2, Sim3AlignmentConfig{});
  CHECK(S12_free.scale() != 1.0);
  CHECK(std::abs(S12_free.scale() - 1.0) < 0.005);
  CHECK(r_free.n_inliers == 64);
}

TEST_CASE("optimize_sim3: fewer than 10 matches left after the first pass fails and leaves S12 alone",
          "[backend][sim3][opt]") {
  const PinholeRadtan camera = euroc_camera();
  std::mt19937 rng(9);
  const Sim3d S12_true(1.4, SO3d::exp(Vec3d(0.02, 0.05, -0.03)), Vec3d(0.1, 0.0, 0.2));
  // 14 matches, 6 wrong: 8 < 10 survive.
  const Scene scene = make_scene(rng, camera, camera, S12_true, 14, 6.0 / 14.0, 0.3, 0.001, kOutlierOffsetPx);
  Sim3d S12 = S12_true * Sim3d::exp((Vec7d() << 0.01, 0.01, 0.0, 0.005, 0.0, 0.0, 0.01).finished());
  const Sim3d start = S12;
  const Sim3AlignmentResult r = optimize_sim3(scene.matches, S12, camera, camera, Sim3AlignmentConfig{});
  CHECK(r.n_inliers == 0);
  CHECK(r.inliers == std::vector<bool>(14, false));
  CHECK(S12.matrix() == start.matrix());

  // With min_correspondences 8 it goes through and keeps exactly the 8 good ones.
  Sim3AlignmentConfig config;
  config.min_correspondences = 8;
  const Sim3AlignmentResult r8 = optimize_sim3(scene.matches, S12, camera, camera, config);
  CHECK(r8.n_inliers == 8);
  for (std::size_t i = 0; i < r8.inliers.size(); ++i) CHECK(r8.inliers[i] == scene.is_inlier[i]);
}

TEST_CASE("optimize_sim3: matches with p2 behind camera 2 are left out, as ORB-SLAM3", "[backend][sim3][opt]") {
  const PinholeRadtan camera = euroc_camera();
  std::mt19937 rng(19);
  const Sim3d S12_true(0.9, SO3d::exp(Vec3d(0.02, 0.05, -0.03)), Vec3d(0.1, 0.0, 0.2));
  Scene scene = make_scene(rng, camera, camera, S12_true, 30, 0.0, 0.0, 0.0);
  scene.matches[3].p2_cam2.z() = -scene.matches[3].p2_cam2.z();
  Sim3d S12 = S12_true;
  const Sim3AlignmentResult r = optimize_sim3(scene.matches, S12, camera, camera, Sim3AlignmentConfig{});
  CHECK(r.n_inliers == 29);
  CHECK_FALSE(r.inliers[3]);
  // Exact data: the optimum is the truth.
  CHECK(rotation_error_deg(S12, S12_true) < 1e-6);
  CHECK(std::abs(S12.scale() - 0.9) < 1e-9);
}
