// SPDX-License-Identifier: BSD-3-Clause
// Tests of solve_pnp_ransac: exact data, noise with 30 % outliers, determinism, failure cases.
#include <algorithm>
#include <cmath>
#include <random>
#include <span>
#include <type_traits>
#include <vector>

#include <catch2/catch.hpp>

#include "flowslam/geometry/camera/camera_variant.hpp"
#include "flowslam/geometry/camera/kannala_brandt.hpp"
#include "flowslam/geometry/camera/pinhole_radtan.hpp"
#include "flowslam/geometry/pnp.hpp"
#include "flowslam/geometry/se3.hpp"

using namespace flowslam;

namespace {

PinholeRadtan euroc_camera() {
  return PinholeRadtan(752, 480, 458.654, 457.296, 367.215, 248.375,
                       {.k1 = -0.28340811, .k2 = 0.07395907, .p1 = 0.00019359, .p2 = 1.76187114e-05});
}
KannalaBrandt fisheye_camera() {
  return KannalaBrandt(752, 480, 355.0, 354.0, 371.0, 245.0, {.k1 = -0.04, .k2 = 0.012, .k3 = -0.006, .k4 = 0.001});
}

/// World points seen by a camera at T_cam_world, their (noisy) pixels, and a fraction of outliers whose
/// pixels are replaced by random ones. is_inlier marks the true matches.
struct PnpScene {
  SE3d T_cam_world;
  std::vector<Vec3d> points_world;
  std::vector<Vec2d> pixels;
  std::vector<bool> is_inlier;
};

template <typename Camera>
PnpScene make_pnp_scene(const Camera& cam, int n, double noise_px, double outlier_fraction, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, cam.width() - 1.0), v(0.0, cam.height() - 1.0), depth(2.0, 12.0);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, noise_px);
  PnpScene s;
  s.T_cam_world = SE3d(SO3d::exp(Vec3d(0.3, -1.2, 0.4)), Vec3d(0.5, -1.0, 2.0));
  const SE3d T_world_cam = s.T_cam_world.inverse();
  for (int i = 0; i < n; ++i) {
    const Vec2d px(u(rng), v(rng));
    const Vec3d p_cam = depth(rng) * *cam.unproject(px);
    s.points_world.push_back(T_world_cam * p_cam);
    const bool outlier = unit(rng) < outlier_fraction;
    s.is_inlier.push_back(!outlier);
    s.pixels.push_back(outlier ? Vec2d(u(rng), v(rng)) : Vec2d(px + Vec2d(noise(rng), noise(rng))));
  }
  return s;
}

double rotation_error_deg(const SE3d& a, const SE3d& b) {
  return (a.so3().inverse() * b.so3()).log().norm() * 180.0 / M_PI;
}
double centre_error(const SE3d& a, const SE3d& b) {
  return (a.inverse().translation() - b.inverse().translation()).norm();
}

}  // namespace

TEMPLATE_TEST_CASE("solve_pnp_ransac is exact on noise-free data", "[geometry][pnp]", PinholeRadtan, KannalaBrandt) {
  const TestType cam = [] {
    if constexpr (std::is_same_v<TestType, PinholeRadtan>) return euroc_camera();
    else return fisheye_camera();
  }();
  const PnpScene s = make_pnp_scene(cam, 80, 0.0, 0.0, 1);
  const auto res = solve_pnp_ransac(s.points_world, s.pixels, cam);
  REQUIRE(res.has_value());
  CHECK(rotation_error_deg(res->T_cam_world, s.T_cam_world) < 1e-6);
  CHECK(centre_error(res->T_cam_world, s.T_cam_world) < 1e-6);
  CHECK(res->inliers.size() == 80);
}

TEMPLATE_TEST_CASE("solve_pnp_ransac with noise and 30 % outliers", "[geometry][pnp]", PinholeRadtan,
                   KannalaBrandt) {
  const TestType cam = [] {
    if constexpr (std::is_same_v<TestType, PinholeRadtan>) return euroc_camera();
    else return fisheye_camera();
  }();
  const PnpScene s = make_pnp_scene(cam, 200, 0.7, 0.3, 2);
  const int n_true = static_cast<int>(std::count(s.is_inlier.begin(), s.is_inlier.end(), true));
  REQUIRE(n_true > 120);
  REQUIRE(n_true < 160);
  const auto res = solve_pnp_ransac(s.points_world, s.pixels, cam);
  REQUIRE(res.has_value());
  CHECK(rotation_error_deg(res->T_cam_world, s.T_cam_world) < 0.2);
  CHECK(centre_error(res->T_cam_world, s.T_cam_world) < 0.05);
  int true_found = 0, false_found = 0;
  for (const int i : res->inliers) (s.is_inlier[static_cast<std::size_t>(i)] ? true_found : false_found)++;
  CHECK(true_found >= 0.95 * n_true);
  CHECK(false_found <= 2);
  CHECK(std::is_sorted(res->inliers.begin(), res->inliers.end()));

  // Without the LM refinement, EPnP on the inliers is still close.
  PnpRansacConfig raw;
  raw.refine = false;
  const auto res_raw = solve_pnp_ransac(s.points_world, s.pixels, cam, raw);
  REQUIRE(res_raw.has_value());
  CHECK(rotation_error_deg(res_raw->T_cam_world, s.T_cam_world) < 0.5);
}

TEST_CASE("solve_pnp_ransac is deterministic", "[geometry][pnp]") {
  const PinholeRadtan cam = euroc_camera();
  const PnpScene s = make_pnp_scene(cam, 150, 1.0, 0.3, 3);
  PnpRansacConfig config;
  config.seed = 42;
  const auto a = solve_pnp_ransac(s.points_world, s.pixels, cam, config);
  const auto b = solve_pnp_ransac(s.points_world, s.pixels, cam, config);
  REQUIRE(a.has_value());
  REQUIRE(b.has_value());
  CHECK((a->T_cam_world.matrix() - b->T_cam_world.matrix()).cwiseAbs().maxCoeff() == 0.0);
  CHECK(a->inliers == b->inliers);
  // Another seed draws other minimal sets but finds the same pose.
  config.seed = 7;
  const auto c = solve_pnp_ransac(s.points_world, s.pixels, cam, config);
  REQUIRE(c.has_value());
  CHECK(rotation_error_deg(c->T_cam_world, s.T_cam_world) < 0.3);
  // Through AnyCamera: visit once, then run the monomorphic solver.
  const AnyCamera any = cam;
  const auto d = any.visit([&](const auto& model) { return solve_pnp_ransac(s.points_world, s.pixels, model, config); });
  REQUIRE(d.has_value());
  CHECK((d->T_cam_world.matrix() - c->T_cam_world.matrix()).cwiseAbs().maxCoeff() == 0.0);
}

TEST_CASE("solve_pnp_ransac fails cleanly", "[geometry][pnp]") {
  const PinholeRadtan cam = euroc_camera();
  const PnpScene s = make_pnp_scene(cam, 60, 0.0, 1.0, 4);  // every pixel random
  PnpRansacConfig config;
  config.min_inliers = 15;
  CHECK_FALSE(solve_pnp_ransac(s.points_world, s.pixels, cam, config).has_value());
  // Too few matches, and mismatched inputs.
  const PnpScene ok = make_pnp_scene(cam, 4, 0.0, 0.0, 5);
  CHECK_FALSE(solve_pnp_ransac(ok.points_world, ok.pixels, cam).has_value());
  CHECK_FALSE(solve_pnp_ransac(std::span(s.points_world).first(10), std::span(s.pixels).first(9), cam).has_value());
  // min_inliers above the number of matches.
  const PnpScene clean = make_pnp_scene(cam, 30, 0.0, 0.0, 6);
  config.min_inliers = 31;
  CHECK_FALSE(solve_pnp_ransac(clean.points_world, clean.pixels, cam, config).has_value());
  config.min_inliers = 30;
  CHECK(solve_pnp_ransac(clean.points_world, clean.pixels, cam, config).has_value());
}
