// SPDX-License-Identifier: BSD-3-Clause
// Tests of the Ceres building blocks: SE3Manifold (Plus/Minus, Jacobians) and the analytic reprojection costs
// against ceres::AutoDiffCostFunction and central differences, for pinhole-radtan and Kannala-Brandt cameras.
#include <cmath>
#include <random>
#include <vector>

// Ceres pulls in glog, whose CHECK macro would silently replace Catch2's: the Ceres headers come first, glog's
// CHECK is dropped, then Catch2 defines its own.
#include <ceres/autodiff_cost_function.h>

#include "flowslam/backend/ceres/reprojection_cost.hpp"
#include "flowslam/backend/ceres/se3_manifold.hpp"
#undef CHECK
#include <catch2/catch.hpp>

#include "flowslam/geometry/camera/camera_variant.hpp"
#include "flowslam/geometry/camera/kannala_brandt.hpp"
#include "flowslam/geometry/camera/pinhole_radtan.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/testing/numeric_jacobian.hpp"

using namespace flowslam;

namespace {

using Vec7d = Vec7<double>;
using RowMajor27 = Eigen::Matrix<double, 2, 7, Eigen::RowMajor>;
using RowMajor23 = Eigen::Matrix<double, 2, 3, Eigen::RowMajor>;

/// ORB-SLAM3 Examples/Monocular/EuRoC.yaml.
PinholeRadtan euroc_camera() {
  return PinholeRadtan(752, 480, 458.654, 457.296, 367.215, 248.375,
                       {.k1 = -0.28340811, .k2 = 0.07395907, .p1 = 0.00019359, .p2 = 1.76187114e-05});
}
/// ORB-SLAM3 Examples/Monocular/TUM-VI.yaml (KannalaBrandt8).
KannalaBrandt tumvi_camera() {
  return KannalaBrandt(512, 512, 190.978477, 190.973307, 254.931706, 256.897442,
                       {.k1 = 0.0034823894022493434, .k2 = 0.0007150348452162257, .k3 = -0.0020532361418706202,
                        .k4 = 0.00020293673591811182});
}

template <typename C> C example_camera();
template <> PinholeRadtan example_camera<PinholeRadtan>() { return euroc_camera(); }
template <> KannalaBrandt example_camera<KannalaBrandt>() { return tumvi_camera(); }

SE3d random_pose(std::mt19937& rng, double angle, double dist) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  return SE3d::exp((Vec6d() << dist * u(rng), dist * u(rng), dist * u(rng), angle * u(rng), angle * u(rng),
                    angle * u(rng))
                       .finished());
}

/// A world point that lands well inside the image of `camera` at pose T (depth 1.5–6 m, up to ~35° off axis).
template <typename C> Vec3d visible_point(std::mt19937& rng, const SE3d& T_cam_world, const C& camera) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (;;) {
    const Vec3d p_cam(0.7 * u(rng), 0.7 * u(rng), 1.0);
    const Vec3d p_c = p_cam * (3.75 + 2.25 * u(rng));
    const auto px = camera.project_checked(p_c);
    if (px && px->x() > 10 && px->y() > 10 && px->x() < camera.width() - 10 && px->y() < camera.height() - 10)
      return T_cam_world.inverse() * p_c;
  }
}

/// The same whitened residual, written for Jets with camera.project<T>.
template <typename C> struct AutoDiffReprojection {
  const C* camera;
  Vec2d pixel;
  Vec2d sqrt_info;
  template <typename T> bool operator()(const T* pose, const T* point, T* residual) const {
    const SE3<T> T_cam_world = SE3<T>::from_params(pose);
    const Vec3<T> p_cam = T_cam_world * Vec3<T>(point[0], point[1], point[2]);
    const Vec2<T> px = camera->template project<T>(p_cam);
    residual[0] = T(sqrt_info.x()) * (px.x() - T(pixel.x()));
    residual[1] = T(sqrt_info.y()) * (px.y() - T(pixel.y()));
    return true;
  }
};

template <typename C> struct AutoDiffPoseReprojection {
  const C* camera;
  Vec3d p_world;
  Vec2d pixel;
  Vec2d sqrt_info;
  template <typename T> bool operator()(const T* pose, T* residual) const {
    const T point[3] = {T(p_world.x()), T(p_world.y()), T(p_world.z())};
    return AutoDiffReprojection<C>{camera, pixel, sqrt_info}(pose, point, residual);
  }
};

Vec7d params_of(const SE3d& T) {
  Vec7d x;
  T.to_params(x.data());
  return x;
}

Mat<double, 7, 6> plus_jacobian(const Vec7d& x) {
  Eigen::Matrix<double, 7, 6, Eigen::RowMajor> J;
  SE3Manifold().PlusJacobian(x.data(), J.data());
  return J;
}

}  // namespace

TEST_CASE("SE3Manifold: Plus/Minus are consistent and match X·Exp(δ), Log(X⁻¹Y)", "[backend][manifold]") {
  std::mt19937 rng(7);
  const SE3Manifold manifold;
  CHECK(manifold.AmbientSize() == 7);
  CHECK(manifold.TangentSize() == 6);
  for (int trial = 0; trial < 50; ++trial) {
    const SE3d X = random_pose(rng, 2.5, 3.0);
    const Vec6d delta = random_pose(rng, 0.8, 0.5).log();
    const Vec7d x = params_of(X);

    Vec7d x_plus;
    REQUIRE(manifold.Plus(x.data(), delta.data(), x_plus.data()));
    const SE3d expected = X * SE3d::exp(delta);
    CHECK((SE3d::from_params(x_plus.data()).matrix() - expected.matrix()).cwiseAbs().maxCoeff() < 1e-12);
    CHECK(std::abs(x_plus.head<4>().norm() - 1.0) < 1e-14);

    Vec6d back;
    REQUIRE(manifold.Minus(x_plus.data(), x.data(), back.data()));
    CHECK((back - delta).cwiseAbs().maxCoeff() < 1e-10);

    const Vec7d y = params_of(random_pose(rng, 2.5, 3.0));
    Vec6d y_minus_x;
    REQUIRE(manifold.Minus(y.data(), x.data(), y_minus_x.data()));
    Vec7d x_plus_back;
    REQUIRE(manifold.Plus(x.data(), y_minus_x.data(), x_plus_back.data()));
    CHECK((SE3d::from_params(x_plus_back.data()).matrix() - SE3d::from_params(y.data()).matrix()).cwiseAbs().maxCoeff() <
          1e-10);

    const Vec6d zero = Vec6d::Zero();
    Vec7d x_same;
    REQUIRE(manifold.Plus(x.data(), zero.data(), x_same.data()));
    CHECK((x_same - x).cwiseAbs().maxCoeff() < 1e-15);
  }
}

TEST_CASE("SE3Manifold: Plus/Minus Jacobians match central differences", "[backend][manifold][jacobian]") {
  std::mt19937 rng(11);
  const SE3Manifold manifold;
  for (int trial = 0; trial < 30; ++trial) {
    const Vec7d x = params_of(random_pose(rng, 3.0, 2.0));

    const Mat<double, 7, 6> J_plus = plus_jacobian(x);
    const auto plus = [&](const Vec6d& d) {
      Vec7d out;
      manifold.Plus(x.data(), d.data(), out.data());
      return out;
    };
    CHECK(check_jacobian(plus, Vec6d::Zero().eval(), J_plus) < 1e-8);

    Eigen::Matrix<double, 6, 7, Eigen::RowMajor> J_minus;
    REQUIRE(manifold.MinusJacobian(x.data(), J_minus.data()));
    const auto minus = [&](const Vec7d& y) {
      Vec6d out;
      manifold.Minus(y.data(), x.data(), out.data());
      return out;
    };
    CHECK(check_jacobian(minus, x, Mat<double, 6, 7>(J_minus)) < 1e-8);
    // Minus undoes Plus to first order.
    CHECK((Mat<double, 6, 7>(J_minus) * J_plus - Mat6d::Identity()).cwiseAbs().maxCoeff() < 1e-12);
  }
}

TEMPLATE_TEST_CASE("ReprojectionCost: analytic Jacobians match AutoDiff and central differences",
                   "[backend][cost][jacobian]", PinholeRadtan, KannalaBrandt) {
  const TestType camera = example_camera<TestType>();
  const AnyCamera any_camera(camera);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const SE3Manifold manifold;
  int checked = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const SE3d T = random_pose(rng, 3.0, 2.0);
    const Vec3d p_world = visible_point(rng, T, camera);
    const Vec2d pixel = camera.template project<double>(T * p_world) + Vec2d(3.0 * u(rng), 3.0 * u(rng));
    const Vec2d info(1.0 / (1.2 * 1.2), 0.5 + 0.5 * (u(rng) + 1.0));
    const Vec2d sqrt_info = info.cwiseSqrt();

    Vec7d x = params_of(T);
    if (trial % 4 == 3) x.head<4>() *= 1.3;  // a non-unit block: the costs normalise like from_params
    Vec3d point = p_world;
    const double* params[2] = {x.data(), point.data()};

    const ReprojectionCost<TestType> cost(camera, pixel, info);
    const ReprojectionCost<AnyCamera> any_cost(any_camera, pixel, info);
    ceres::AutoDiffCostFunction<AutoDiffReprojection<TestType>, 2, 7, 3> autodiff(
        new AutoDiffReprojection<TestType>{&camera, pixel, sqrt_info});

    Vec2d r, r_any, r_ad, r_only;
    RowMajor27 J_pose, J_pose_any, J_pose_ad;
    RowMajor23 J_point, J_point_any, J_point_ad;
    double* jac[2] = {J_pose.data(), J_point.data()};
    double* jac_any[2] = {J_pose_any.data(), J_point_any.data()};
    double* jac_ad[2] = {J_pose_ad.data(), J_point_ad.data()};
    REQUIRE(cost.Evaluate(params, r.data(), jac));
    REQUIRE(any_cost.Evaluate(params, r_any.data(), jac_any));
    REQUIRE(autodiff.Evaluate(params, r_ad.data(), jac_ad));
    REQUIRE(cost.Evaluate(params, r_only.data(), nullptr));

    const Vec2d r_expected = sqrt_info.cwiseProduct(camera.template project<double>(SE3d::from_params(x.data()) *
                                                                                    p_world) -
                                                    pixel);
    CHECK((r - r_expected).cwiseAbs().maxCoeff() < 1e-12);
    CHECK((r_only - r).cwiseAbs().maxCoeff() < 1e-9);  // project<double> vs the Jacobian overload
    CHECK((r_any - r).cwiseAbs().maxCoeff() == 0.0);
    CHECK((r_ad - r).cwiseAbs().maxCoeff() < 1e-10);
    CHECK(std::abs(cost.chi2(x.data(), p_world) - r.squaredNorm()) < 1e-9);

    const double scale = 1.0 + J_pose_ad.cwiseAbs().maxCoeff();
    CHECK((J_pose - J_pose_ad).cwiseAbs().maxCoeff() < 1e-9 * scale);
    CHECK((J_point - J_point_ad).cwiseAbs().maxCoeff() < 1e-9 * scale);
    CHECK((J_pose_any - J_pose).cwiseAbs().maxCoeff() == 0.0);
    CHECK((J_point_any - J_point).cwiseAbs().maxCoeff() == 0.0);

    // Central differences on the raw 7-vector, on the point, and on the tangent through the manifold.
    const auto residual_of_params = [&](const Vec7d& xp) {
      Vec2d out;
      const double* p[2] = {xp.data(), point.data()};
      cost.Evaluate(p, out.data(), nullptr);
      return out;
    };
    const auto residual_of_point = [&](const Vec3d& pp) {
      Vec2d out;
      const double* p[2] = {x.data(), pp.data()};
      cost.Evaluate(p, out.data(), nullptr);
      return out;
    };
    const SE3d X = SE3d::from_params(x.data());
    const auto residual_of_pose = [&](const SE3d& Tp) {
      Vec7d xp = params_of(Tp);
      return residual_of_params(xp);
    };
    const Mat<double, 2, 6> J_tangent = Mat<double, 2, 7>(J_pose) * plus_jacobian(x);
    const double tol = 1e-6 * scale;
    CHECK(check_jacobian(residual_of_params, x, Mat<double, 2, 7>(J_pose)) < tol);
    CHECK(check_jacobian(residual_of_point, p_world, Mat<double, 2, 3>(J_point)) < tol);
    // Through the manifold (its chain rule assumes a unit block, as SE3::to_params writes and Plus keeps).
    if (trial % 4 != 3) {
      CHECK(check_jacobian(residual_of_pose, X, J_tangent) < tol);
      CHECK((J_tangent - Mat<double, 2, 7>(J_pose_ad) * plus_jacobian(x)).cwiseAbs().maxCoeff() < 1e-9 * scale);
    }
    ++checked;
  }
  CHECK(checked == 40);
}

TEMPLATE_TEST_CASE("PoseReprojectionCost: analytic Jacobian matches AutoDiff and central differences",
                   "[backend][cost][jacobian]", PinholeRadtan, KannalaBrandt) {
  const TestType camera = example_camera<TestType>();
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 40; ++trial) {
    const SE3d T = random_pose(rng, 3.0, 2.0);
    const Vec3d p_world = visible_point(rng, T, camera);
    const Vec2d pixel = camera.template project<double>(T * p_world) + Vec2d(2.0 * u(rng), 2.0 * u(rng));
    const Vec2d info(0.7, 0.7);
    const Vec7d x = params_of(T);
    const double* params[1] = {x.data()};

    const PoseReprojectionCost<TestType> cost(camera, p_world, pixel, info);
    ceres::AutoDiffCostFunction<AutoDiffPoseReprojection<TestType>, 2, 7> autodiff(
        new AutoDiffPoseReprojection<TestType>{&camera, p_world, pixel, info.cwiseSqrt()});
    Vec2d r, r_ad;
    RowMajor27 J, J_ad;
    double* jac[1] = {J.data()};
    double* jac_ad[1] = {J_ad.data()};
    REQUIRE(cost.Evaluate(params, r.data(), jac));
    REQUIRE(autodiff.Evaluate(params, r_ad.data(), jac_ad));
    const double scale = 1.0 + J_ad.cwiseAbs().maxCoeff();
    CHECK((r - r_ad).cwiseAbs().maxCoeff() < 1e-10);
    CHECK((J - J_ad).cwiseAbs().maxCoeff() < 1e-9 * scale);
    CHECK(std::abs(cost.chi2(x.data()) - r.squaredNorm()) < 1e-9);

    const auto residual_of_pose = [&](const SE3d& Tp) {
      const Vec7d xp = params_of(Tp);
      const double* p[1] = {xp.data()};
      Vec2d out;
      cost.Evaluate(p, out.data(), nullptr);
      return out;
    };
    const Mat<double, 2, 6> J_tangent = Mat<double, 2, 7>(J) * plus_jacobian(x);
    CHECK(check_jacobian(residual_of_pose, T, J_tangent) < 1e-6 * scale);
  }
}

TEST_CASE("Reprojection costs stay finite behind the camera and at the camera centre", "[backend][cost]") {
  const PinholeRadtan camera = euroc_camera();
  const Vec2d pixel(300.0, 200.0);
  const Vec2d info(1.0, 1.0);
  const Vec7d x = params_of(SE3d());
  const double* params[1] = {x.data()};
  for (const Vec3d& p_world : {Vec3d(0.2, -0.1, -2.0), Vec3d(0.3, 0.1, 0.0), Vec3d(0.0, 0.0, 0.0)}) {
    const PoseReprojectionCost<PinholeRadtan> cost(camera, p_world, pixel, info);
    Vec2d r;
    RowMajor27 J;
    double* jac[1] = {J.data()};
    REQUIRE(cost.Evaluate(params, r.data(), jac));
    CHECK(r.allFinite());
    CHECK(J.allFinite());
    CHECK(std::isfinite(cost.chi2(x.data())));
  }
  // The z = 0 plane cannot be projected: the stand-in residual is large (an outlier) with a zero Jacobian.
  const PoseReprojectionCost<PinholeRadtan> cost(camera, Vec3d(0.3, 0.1, 0.0), pixel, info);
  CHECK(cost.chi2(x.data()) == Approx(2.0 * kInvalidPixelError * kInvalidPixelError));
}
