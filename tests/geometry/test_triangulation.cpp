// SPDX-License-Identifier: BSD-3-Clause
// Tests of two-view triangulation (DLT, midpoint) and the parallax cosines.
#include <cmath>
#include <random>
#include <vector>

#include <catch2/catch.hpp>

#include "flowslam/geometry/se3.hpp"
#include "flowslam/geometry/triangulation.hpp"

using namespace flowslam;

namespace {

/// A camera at `centre` looking at `target` (z towards the target, x roughly along world x).
SE3d look_at(const Vec3d& centre, const Vec3d& target) {
  const Vec3d z = (target - centre).normalized();
  Vec3d x = Vec3d::UnitX() - Vec3d::UnitX().dot(z) * z;
  if (x.norm() < 1e-6) x = Vec3d::UnitY() - Vec3d::UnitY().dot(z) * z;
  x.normalize();
  const Vec3d y = z.cross(x);
  Mat3d R_world_cam;
  R_world_cam << x, y, z;
  return SE3d(R_world_cam, centre).inverse();
}

struct TwoCameras {
  SE3d T_cam1_world, T_cam2_world;
};

TwoCameras random_cameras(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Vec3d target(u(rng), u(rng), 5.0 + u(rng));
  // Baselines of 0.9–2.1 m.
  return {look_at(Vec3d(u(rng), u(rng), u(rng)) * 0.3, target),
          look_at(Vec3d(1.5 + 0.3 * u(rng), 0.3 * u(rng), 0.3 * u(rng)), target)};
}

}  // namespace

TEST_CASE("the parallax constants are ORB-SLAM3's", "[geometry][triangulation]") {
  STATIC_REQUIRE(kMaxCosParallaxMapping == 0.9998);
  STATIC_REQUIRE(kMaxCosParallaxInitialization == 0.99998);
}

TEST_CASE("DLT and midpoint triangulation are exact on noise-free rays", "[geometry][triangulation]") {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 50; ++trial) {
    const auto [T1, T2] = random_cameras(rng);
    const Vec3d p_world(u(rng), u(rng), 5.0 + 2.0 * u(rng));
    const Vec3d p1 = T1 * p_world, p2 = T2 * p_world;
    REQUIRE(p1.z() > 0.0);
    REQUIRE(p2.z() > 0.0);
    // Unit bearings, bearings of arbitrary scale and normalized points all give the point.
    for (const auto& X : {triangulate_dlt(T1, T2, p1.normalized(), p2.normalized()),
                          triangulate_dlt(T1, T2, Vec3d(3.0 * p1), Vec3d(0.2 * p2)),
                          triangulate_dlt(T1, T2, Vec2d(p1.head<2>() / p1.z()), Vec2d(p2.head<2>() / p2.z())),
                          triangulate_midpoint(T1, T2, p1.normalized(), p2.normalized()),
                          triangulate_midpoint(T1, T2, Vec2d(p1.head<2>() / p1.z()), Vec2d(p2.head<2>() / p2.z()))}) {
      REQUIRE(X.has_value());
      CHECK((*X - p_world).norm() < 1e-9 * p_world.norm());
    }
    // Both parallax cosines describe the same angle on exact data.
    CHECK(ray_cos_parallax(T1, T2, p1, p2) == Approx(point_cos_parallax(T1, T2, p_world)).margin(1e-12));
  }
}

TEST_CASE("triangulation under pixel noise stays close to the truth", "[geometry][triangulation]") {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> noise(0.0, 1.0 / 500.0);  // 1 px at f = 500
  double sum_dlt = 0.0, sum_mid = 0.0;
  constexpr int kTrials = 200;
  for (int trial = 0; trial < kTrials; ++trial) {
    const auto [T1, T2] = random_cameras(rng);
    const Vec3d p_world(u(rng), u(rng), 5.0 + u(rng));
    const Vec3d p1 = T1 * p_world, p2 = T2 * p_world;
    const Vec2d x1 = p1.head<2>() / p1.z() + Vec2d(noise(rng), noise(rng));
    const Vec2d x2 = p2.head<2>() / p2.z() + Vec2d(noise(rng), noise(rng));
    const auto dlt = triangulate_dlt(T1, T2, x1, x2);
    const auto mid = triangulate_midpoint(T1, T2, x1, x2);
    REQUIRE(dlt.has_value());
    REQUIRE(mid.has_value());
    sum_dlt += (*dlt - p_world).norm();
    sum_mid += (*mid - p_world).norm();
    CHECK((*dlt - *mid).norm() < 0.2);
  }
  // ~1.5 m baseline at 5 m: 1 px noise gives depth errors of D² σ / (f b) ≈ 3 cm.
  CHECK(sum_dlt / kTrials < 0.06);
  CHECK(sum_mid / kTrials < 0.06);
}

TEST_CASE("triangulation rejects points behind a camera and parallel rays", "[geometry][triangulation]") {
  const SE3d T1;                                               // at the origin, looking along +z
  const SE3d T2(Mat3d::Identity(), Vec3d(-1.0, 0.0, 0.0));     // centre at x = +1
  const Vec3d p_world(0.3, -0.2, 4.0);
  const Vec3d r1 = T1 * p_world, r2 = T2 * p_world;
  REQUIRE(triangulate_dlt(T1, T2, r1, r2).has_value());
  REQUIRE(triangulate_midpoint(T1, T2, r1, r2).has_value());
  // A point behind both cameras: the reversed rays meet there.
  CHECK_FALSE(triangulate_dlt(T1, T2, Vec3d(-r1), Vec3d(-r2)).has_value());
  CHECK_FALSE(triangulate_midpoint(T1, T2, Vec3d(-r1), Vec3d(-r2)).has_value());
  // Behind camera 3 only, given as normalized points (the z = 1 ray points away from the point).
  const SE3d T3 = look_at(Vec3d(3.0, 0.0, 4.0), Vec3d(10.0, 0.0, 4.0));
  const Vec3d r3 = T3 * p_world;
  REQUIRE(r3.z() < 0.0);
  const Vec2d x1 = r1.head<2>() / r1.z(), x3 = r3.head<2>() / r3.z();
  CHECK_FALSE(triangulate_dlt(T1, T3, x1, x3).has_value());
  CHECK_FALSE(triangulate_midpoint(T1, T3, x1, x3).has_value());
  CHECK(triangulate_dlt(T1, T3, r1, r3).has_value());  // the true bearings see it in front
  // Parallel rays from distinct centres meet at infinity.
  CHECK_FALSE(triangulate_dlt(T1, T2, Vec3d(0.1, 0.0, 1.0), Vec3d(0.1, 0.0, 1.0)).has_value());
  CHECK_FALSE(triangulate_midpoint(T1, T2, Vec3d(0.1, 0.0, 1.0), Vec3d(0.1, 0.0, 1.0)).has_value());
  CHECK(ray_cos_parallax(T1, T2, Vec3d(0.1, 0.0, 1.0), Vec3d(0.1, 0.0, 1.0)) == Approx(1.0));
}

TEST_CASE("triangulation accepts fisheye rays beyond 90 degrees", "[geometry][triangulation]") {
  const SE3d T1;
  const SE3d T2(Mat3d::Identity(), Vec3d(0.0, 0.0, 1.0));  // camera 2 one metre behind camera 1 (centre z = −1)
  const Vec3d p_world(3.0, 0.5, -0.4);                      // 97° off camera 1's axis: z < 0 in camera 1
  const Vec3d b1 = (T1 * p_world).normalized(), b2 = (T2 * p_world).normalized();
  REQUIRE(b1.z() < 0.0);
  const auto X = triangulate_dlt(T1, T2, b1, b2);
  REQUIRE(X.has_value());
  CHECK((*X - p_world).norm() < 1e-9);
  const auto M = triangulate_midpoint(T1, T2, b1, b2);
  REQUIRE(M.has_value());
  CHECK((*M - p_world).norm() < 1e-9);
}

TEST_CASE("parallax cosine of a symmetric configuration", "[geometry][triangulation]") {
  // Centres at x = ±b looking along z, point on the axis at depth D: cos θ = (D² − b²) / (D² + b²).
  const double b = 0.25, D = 4.0;
  const SE3d T1(Mat3d::Identity(), Vec3d(b, 0.0, 0.0)), T2(Mat3d::Identity(), Vec3d(-b, 0.0, 0.0));
  const Vec3d p_world(0.0, 0.0, D);
  const double expected = (D * D - b * b) / (D * D + b * b);
  CHECK(point_cos_parallax(T1, T2, p_world) == Approx(expected).epsilon(1e-14));
  CHECK(ray_cos_parallax(T1, T2, T1 * p_world, T2 * p_world) == Approx(expected).epsilon(1e-14));
  // Rotating camera 2 about its centre does not change the parallax of its ray.
  const SE3d R2 = SE3d(SO3d::exp(Vec3d(0.1, -0.3, 0.2)), Vec3d::Zero()) * T2;
  CHECK(ray_cos_parallax(T1, R2, T1 * p_world, R2 * p_world) == Approx(expected).epsilon(1e-14));
  // ORB-SLAM3's mapping gate: the parallax passes at 4 m with a 0.5 m baseline, fails at 40 m.
  CHECK(point_cos_parallax(T1, T2, p_world) < kMaxCosParallaxMapping);
  CHECK_FALSE(point_cos_parallax(T1, T2, Vec3d(0.0, 0.0, 40.0)) < kMaxCosParallaxMapping);
}
